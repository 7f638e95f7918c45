# The original's grasp: across at the travel height while turning (path lift_cross), and the
# gripper closed from the moment the point is reached: its REACHED state (2 steps) already
# closes, then GRASPED closes for 3 more, 5 closing steps where primitives/grasp.yaml holds
# the gripper open for the 2 reach steps and closes for 3 (the gripper needs 4 to close).
# A labelled option, outside the table's numbers, used with the original's push:
# --set 'library.dirs=[primitives/original,primitives/lift_cross]' (docs/fidelity.md).
name: grasp
description: Reach a point at a yaw with the gripper open, then close it.
params:
  - {name: pos, kind: position, bounds: grasp}
  - {name: yaw, kind: yaw}
step_cap: 20
affordance: grasp
program:
  - {op: move_to, target: pos, yaw: yaw, path: lift_cross, gripper: open, tol: 0.02, yaw_tol: 0.20}
  - {op: move_to, target: pos, yaw: yaw, gripper: closed, steps: 2}
  - {op: gripper, gripper: closed, steps: 3}
