# Cleanup: push the jello to the corner target first (two pushes: one push moves at most
# 25 cm per axis and the box turns a little under the gripper), then carry the spam to the
# bin. Jello first: the wrist is still at its reset yaw for the pushes, and the spam is
# grasped last so the push cannot knock it out of the gripper. The spam (6 x 3.3 cm) fits
# the 8 cm opening either way, so the grasp takes the face pair nearest the current yaw
# (period pi/2): the wrist turns at most 45 degrees and grasp's 20 steps suffice.
# Each push: reach the source point behind the jello (the jello's half-diagonal 0.066 m
# plus 2 cm, opposite the push direction; two reach calls, since one covers ~30 cm in its
# 15 steps), then push by the remaining offset (clipped to the push primitive's 0.25 m
# range) plus 5 cm for the gap to the box face.
description: push the jello to the corner (twice), grasp the spam, carry it over the bin, release
steps:
  - primitive: reach
    params:
      pos: "xy(jello - 0.086 * clip((corner_target - jello) * [1, 1, 0], -0.25, 0.25) / norm(clip((corner_target - jello) * [1, 1, 0], -0.25, 0.25)), 0.815)"
    repeat: 2
  - primitive: push
    params:
      src: "xy(jello - 0.086 * clip((corner_target - jello) * [1, 1, 0], -0.25, 0.25) / norm(clip((corner_target - jello) * [1, 1, 0], -0.25, 0.25)), 0.815)"
      yaw: "-pi / 2"
      delta: "clip((corner_target - jello) * [1, 1, 0] + 0.05 * clip((corner_target - jello) * [1, 1, 0], -0.25, 0.25) / norm(clip((corner_target - jello) * [1, 1, 0], -0.25, 0.25)), -0.25, 0.25)"
  - primitive: reach
    params:
      pos: "xy(jello - 0.086 * clip((corner_target - jello) * [1, 1, 0], -0.25, 0.25) / norm(clip((corner_target - jello) * [1, 1, 0], -0.25, 0.25)), 0.815)"
    repeat: 2
  - primitive: push
    params:
      src: "xy(jello - 0.086 * clip((corner_target - jello) * [1, 1, 0], -0.25, 0.25) / norm(clip((corner_target - jello) * [1, 1, 0], -0.25, 0.25)), 0.815)"
      yaw: "-pi / 2"
      delta: "clip((corner_target - jello) * [1, 1, 0] + 0.05 * clip((corner_target - jello) * [1, 1, 0], -0.25, 0.25) / norm(clip((corner_target - jello) * [1, 1, 0], -0.25, 0.25)), -0.25, 0.25)"
  - primitive: reach            # hover over the spam: grasp's 20 steps then suffice
    params: {pos: "spam + [0, 0, 0.12]"}
    repeat: 2
  - primitive: grasp            # fingers across whichever face pair needs the least turn
    params: {pos: "spam", yaw: "grip_yaw(spam_yaw, pi / 2)"}
  - primitive: reach            # over the bin, above its walls (two calls: ~35 cm)
    params: {pos: "bin + [0, 0, 0.15]"}
    repeat: 2
  - primitive: release
