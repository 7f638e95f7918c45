extends: defaults.yaml
name: lift
description: Lift a cube above the table (robosuite Lift).
task:
  env: Lift
affordances:
  groups:
    grasp: {keypoints: [{object: cube}]}
    reach: {keypoints: [{object: table_center, offset: [0.0, 0.0, 0.10]}]}
