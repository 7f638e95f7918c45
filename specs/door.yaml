extends: defaults.yaml
name: door
description: Turn the latched handle and open the door (robosuite Door).
task:
  env: Door
  kwargs: {use_latch: true}
  controller: position          # atomic action [dx, dy, dz, grip]; orientation held
workspace:
  bounds:
    reach: {low: [-0.25, -0.25, 0.90], high: [0.05, 0.05, 1.20]}
    grasp: {low: [-0.25, -0.25, 0.90], high: [0.05, 0.05, 1.20]}
    push:  {low: [-0.25, -0.25, 0.90], high: [0.05, 0.05, 1.20]}
  position_limits: {low: [-0.25, -0.25, 0.90], high: [0.05, 0.05, 1.20]}
  lift_height: 1.15
library:
  names: [atomic, grasp, reach_osc, push, release]
affordances:
  groups:
    grasp: {keypoints: [{object: handle}], threshold: 0.06}
    reach: {keypoints: none}
