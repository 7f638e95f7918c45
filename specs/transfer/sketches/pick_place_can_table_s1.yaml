# Our own PickPlaceCan sketch from the task table's MAPLE seed 1 (no demonstrations; the `cpu`
# budget as of 2026-12-24; 90% final, bench/results/table/pick_place_can/maple/seed_1/). Its
# final evaluation solved 18 of 20 episodes; this is their medoid, each cut after the call
# that solved the task (total edit distance 27 to the other seventeen):
#   maple sketch bench/results/table/pick_place_can/maple/seed_1 --json
# The paper's PickPlaceCan sketch is {grasp, reach, release}; ours repeats the first two.
# The walk takes every entry as a step, each repeated up to 5 times until its affordance
# score is high.
#   maple run specs/transfer/pick_place_bread.yaml --sketch specs/transfer/sketches/pick_place_can_table_s1.yaml
sketch: [grasp, grasp, reach, reach, reach, release]
