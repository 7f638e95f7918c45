# Our own PickPlaceCan sketch, from search round 11 (MAPLE + 20 plan demos in the warm-up,
# agent.gamma 0.95, cpu budget, seed 100; BEYOND THE PAPER: the source run had plan
# demonstrations; bench/results/search/r11/). Its final evaluation solved 8 of 20 episodes;
# this is their medoid, each cut after the call that solved the task:
#   maple sketch runs/search/r11/pick_place_can/maple_demos/seed_100 --json
# (release -> grasp -> reach x3 -> release; total edit distance 17 to the other seven).
# The walk takes every entry as a step (reach x3 is three reach steps), each repeated up to
# 5 times until its affordance score is high.
#   maple run specs/transfer/pick_place_bread.yaml --sketch specs/transfer/sketches/pick_place_can_demos_r11.yaml
sketch: [release, grasp, reach, reach, reach, release]
