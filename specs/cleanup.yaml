extends: defaults.yaml
name: cleanup
description: Store the spam box in the bin and push the jello box to the corner (ours).
task:
  env: Cleanup
affordances:
  groups:
    grasp: {keypoints: [{object: spam}]}
    push: {keypoints: [{object: jello}]}
    reach: {keypoints: [{object: bin, offset: [0.0, 0.0, 0.15]}]}
