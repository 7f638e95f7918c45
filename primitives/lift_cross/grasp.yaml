# primitives/grasp.yaml with path lift_cross: across at the travel height while turning to the
# yaw (the original's order) instead of once the yaw is reached. A labelled option, outside
# the table's numbers: --set 'library.dirs=[primitives/lift_cross]' (docs/fidelity.md).
# Reference grasp: open gripper, reach (lift-hover-lower) to (x, y, z) at yaw, two more reach
# steps, then close for three steps.
name: grasp
description: Reach a point at a yaw with the gripper open, then close it.
params:
  - {name: pos, kind: position, bounds: grasp}
  - {name: yaw, kind: yaw}
step_cap: 20
affordance: grasp
program:
  - {op: move_to, target: pos, yaw: yaw, path: lift_cross, gripper: open, tol: 0.02, yaw_tol: 0.20}
  - {op: move_to, target: pos, yaw: yaw, gripper: open, steps: 2}
  - {op: gripper, gripper: closed, steps: 3}
