# Reference reach: lift to lift_height, cross at it, lower onto (x, y, z); gripper and
# orientation held; success when within 0.02 m in 3D.
name: reach
description: Move the end effector to a point by lift-hover-lower, gripper held.
params:
  - {name: pos, kind: position, bounds: reach}
step_cap: 15
affordance: reach
program:
  - {op: move_to, target: pos, path: lift_hover, gripper: hold, tol: 0.02}
