# Door's reach: a direct absolute move to (x, y, z), no lift or hover.
name: reach_osc
description: Move the end effector straight to a point, gripper held.
params:
  - {name: pos, kind: position, bounds: reach}
step_cap: 15
affordance: reach
program:
  - {op: move_to, target: pos, path: direct, gripper: hold, tol: 0.02}
