extends: defaults.yaml
name: wipe
description: Wipe the markers off the table without pressing too hard (robosuite Wipe).
task:
  env: Wipe
  controller: position          # atomic action [dx, dy, dz]; the wiping tool has no dof
  gripper: false
  horizon: 300
workspace:
  bounds:
    reach: {low: [-0.10, -0.30, 0.75], high: [0.20, 0.30, 1.00]}
    grasp: {low: [-0.10, -0.30, 0.80], high: [0.20, 0.30, 0.85]}
    push:  {low: [-0.10, -0.30, 0.80], high: [0.20, 0.30, 0.85]}
  position_limits: {low: [-0.10, -0.30, 0.75], high: [0.20, 0.30, 1.00]}
library:
  names: [atomic, reach, push]
affordances:
  groups:
    reach: {keypoints: [{object: unwiped_centroid}], threshold: [0.15, 0.25, 0.03]}
    push: {keypoints: [{object: unwiped_centroid}], threshold: [0.15, 0.25, 0.03]}
    grasp: {keypoints: [], threshold: [0.15, 0.25, 0.03]}
agent:
  max_calls: 300
