# The paper's gripper release: drive the gripper open for exactly four control steps.
name: release
description: Open the gripper (four control steps), holding position.
params: []
step_cap: 4
affordance: null
program:
  - {op: gripper, gripper: open, steps: 4}
