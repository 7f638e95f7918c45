# The sketch the paper extracted from its PickPlaceCan runs ("Task Sketch Transfer
# Experiments": the solved sketch with the lowest Levenshtein distance to the others was
# {Grasp, Reach, Release}). Not one of ours: a stand-in until a PickPlaceCan run of this
# project solves the task and `maple sketch RUN --json` gives its own.
#   maple run specs/transfer/pick_place_bread.yaml --sketch specs/transfer/sketches/pick_place_can_paper.yaml
sketch: [grasp, reach, release]
