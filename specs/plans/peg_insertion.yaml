# PegInsertion, the paper's learned sketch: grasp the handle, align with reach, insert with
# atomic calls. Points: `peg` is the shaft centre (the p of the alignment geometry),
# `peg_handle` the grasp point, `hole` the hole's centre; the hole runs along world -y.
# - atomic calls toward the point above the handle, turning the wrist to the grasp yaw on
#   the way (up to 90 degrees: grasp's 20 steps would not cover the turn and the descent);
# - grasp the handle with the fingers across the peg (period pi: either side);
# - lift clear of the table, then turn the peg to yaw -pi/2 (pointing at the hole) while
#   rising to z 0.98, above the block's top (0.955): atomic calls, one control step each,
#   since reach holds the orientation; one atomic step turns the wrist ~0.15 rad;
# - reach: put the gripper where the shaft centre lands 20 cm in front of the hole's centre
#   (its tip 4.5 cm from the opening); the gripper then sits at the reach keypoint
#   hole + (0, 0.30, 0); a second call finishes a reach its 15 steps cut short;
# - atomic: fine alignment (the hole leaves 1 cm of clearance on each side), then push the
#   shaft in, correcting x and z on the way, to 2 cm short of the hole's centre (the
#   gripper then stays 4 cm clear of the block's face).
description: grasp the peg's handle, turn and lift it, reach the hole's axis, insert with atomic steps
steps:
  - primitive: atomic
    params: {action: "toward(xy(peg_handle, 0.95)) + vec(0, 0, 0, clip((grip_yaw(peg_yaw + pi / 2, pi) - eef_yaw) / 0.5, -1, 1), 0)"}
    repeat: 8
  - primitive: grasp
    params: {pos: "peg_handle", yaw: "grip_yaw(peg_yaw + pi / 2, pi)"}
  - primitive: atomic
    params: {action: "vec(0, 0, 1, 0, 1)"}
    repeat: 2
  - primitive: atomic
    params: {action: "vec(0, 0, clip((0.98 - eef[2]) / 0.05, -1, 1), clip((peg_yaw + pi / 2) / 0.5, -1, 1), 1)"}
    repeat: 9
  - primitive: reach
    params: {pos: "eef + hole + [0, 0.20, 0] - peg"}
    repeat: 2
  - primitive: atomic
    params: {action: "toward(eef + hole + [0, 0.20, 0] - peg, 1) + vec(0, 0, 0, clip((peg_yaw + pi / 2) / 0.5, -1, 1), 0)"}
    repeat: 3
  - primitive: atomic
    params: {action: "toward(eef + hole + [0, 0.02, 0] - peg, 1)"}
    repeat: 12
