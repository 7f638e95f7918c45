# The sketch the paper extracted from its PickPlaceCan runs ("Task Sketch Transfer
# Experiments": the solved sketch with the lowest Levenshtein distance to the others was
# {Grasp, Reach, Release}). Not one of ours: ours, from the table's PickPlaceCan run, is
# pick_place_can_table_s1.yaml (grasp x2 -> reach x3 -> release).
#   maple run specs/transfer/pick_place_bread.yaml --sketch specs/transfer/sketches/pick_place_can_paper.yaml
sketch: [grasp, reach, release]
