# PickPlaceCan: hover over the can, grasp it in bin 1, carry it across at the travel height (one reach call
# cannot cover the distance within its 15-step cap: the plan chains them), lower it over
# its quadrant of bin 2 and let go.
description: grasp the can, carry it to its bin, release
steps:
  - primitive: reach            # hover over the can first: grasp's 20 steps then suffice
    params: {pos: "xy(can, 1.0)"}
  - primitive: grasp
    params: {pos: "can", yaw: "eef_yaw"}
  - primitive: reach
    params: {pos: "vec(can_target[0], 0.0, 1.0)"}
  - primitive: reach
    params: {pos: "vec(can_target[0], can_target[1] - 0.02, 1.0)"}
    repeat: 2
  - primitive: reach
    params: {pos: "vec(can_target[0], can_target[1] - 0.02, 0.92)"}
  - primitive: release
