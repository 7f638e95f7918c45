# The paper's transfer target (section "Transfer to Semantically Similar Task Variants"):
# PickPlaceCan's bins, workspace and primitives, with a loaf of bread for the can and the
# bread's own quadrant of bin 2 as the goal. Not one of the eight tasks of the table, so it
# lives outside specs/ (a bare `maple sweep` runs the table's eight).
extends: ../pick_place_can.yaml
name: pick_place_bread
description: Pick up the loaf of bread and place it into its target bin (robosuite PickPlaceBread).
task:
  env: PickPlaceBread
affordances:
  groups:
    grasp: {keypoints: [{object: bread}]}
