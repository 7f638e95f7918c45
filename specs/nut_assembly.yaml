extends: defaults.yaml
name: nut_assembly
description: Fit the round nut onto the round peg (robosuite NutAssemblyRound).
task:
  env: NutAssemblyRound
affordances:
  groups:
    grasp: {keypoints: [{object: round_nut}], threshold: 0.06}
    reach: {keypoints: [{object: round_peg, fix: [null, null, 0.95]}]}
