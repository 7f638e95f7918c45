extends: defaults.yaml
name: peg_insertion
description: Grasp the peg by its handle and insert it into the block's hole (ours).
task:
  env: PegInsertion
workspace:
  position_limits: {low: [-0.30, -0.30, 0.75], high: [0.15, 0.30, 1.00]}
affordances:
  groups:
    grasp: {keypoints: [{object: peg_handle}]}
    reach: {keypoints: [{object: hole, offset: [0.0, 0.30, 0.0]}]}
agent:
  task_entropy_factor: 0.375
