extends: defaults.yaml
name: pick_place_can
description: Pick up the soda can and place it into its target bin (robosuite PickPlaceCan).
task:
  env: PickPlaceCan
workspace:
  bounds:
    reach: {low: [-0.15, -0.50, 0.82], high: [0.15, 0.50, 1.02]}
    grasp: {low: [-0.15, -0.50, 0.82], high: [0.15, 0.50, 0.88]}
    push:  {low: [-0.15, -0.50, 0.82], high: [0.15, 0.50, 0.88]}
  position_limits: {low: [-0.15, -0.50, 0.75], high: [0.15, 0.50, 1.15]}
  lift_height: 1.0
affordances:
  groups:
    grasp: {keypoints: [{object: can}]}
    reach:
      keypoints: [{object: bin2, offset: [0.0, 0.0, 0.20]}]
      threshold: [0.15, 0.25, 0.06]
