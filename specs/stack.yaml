extends: defaults.yaml
name: stack
description: Stack the small cube A on the larger cube B (robosuite Stack).
task:
  env: Stack
affordances:
  groups:
    grasp: {keypoints: [{object: cubeA}]}
    reach: {keypoints: [{object: cubeB}]}
