# primitives/push.yaml with path lift_cross: across at the travel height while turning to the
# yaw (the original's order) instead of once the yaw is reached. A labelled option, outside
# the table's numbers: --set 'library.dirs=[primitives/lift_cross]' (docs/fidelity.md).
# Reference push: reach the source point (gripper closed, at yaw), then move by
# clip(delta) * (0.25, 0.25, 0.05) m; success within 0.02 m of the push target.
name: push
description: Reach a source point with the gripper closed, then push by a displacement.
params:
  - {name: src, kind: position, bounds: push}
  - {name: yaw, kind: yaw}
  - {name: delta, kind: delta, scale: [0.25, 0.25, 0.05]}
step_cap: 20
affordance: push
program:
  - {op: move_to, target: src, yaw: yaw, path: lift_cross, gripper: closed, tol: 0.02, yaw_tol: 0.20}
  - {op: move_to, target: src, offset: delta, yaw: yaw, path: direct, gripper: closed, tol: 0.02}
