# pick_place_can_table_s1.yaml with its repeated grasp as one entry: grasp -> reach x3 ->
# release. Not the paper's extraction rule (the medoid as it is); a diagnostic variant
# (issue #15): under the medoid's grasp x2, the walk calls a second grasp after a first
# that held and scored high, and from a held loaf that grasp can drop it (traced with
# bench/pick_place_trace.py on PickPlaceBread seed 0, docs/results.md). The walk repeats a
# grasp itself until its affordance is high, so one entry keeps the retry and drops the
# forced second call.
#   maple run specs/transfer/pick_place_bread.yaml --sketch specs/transfer/sketches/pick_place_can_table_s1_one_grasp.yaml
sketch: [grasp, reach, reach, reach, release]
