# One atomic control step: the policy's action passed straight to the controller.
name: atomic
description: One control step of the atomic action (dx, dy, dz[, dyaw][, grip]).
params:
  - {name: action, kind: atomic}
step_cap: 1
affordance: null
program:
  - {op: atomic, action: action}
