# NutAssemblyRound: grasp the nut by its handle, carry it so that the nut's centre is over
# the round peg, align it finely with atomic steps, lower it and let go.
description: grasp the round nut's handle, place the nut on the round peg, release
steps:
  - primitive: reach
    params: {pos: "xy(round_nut_handle, 0.95)"}
  - primitive: grasp
    params:
      pos: "xy(round_nut_handle, 0.83)"
      yaw: "grip_yaw(atan2(round_nut_handle[1] - round_nut[1], round_nut_handle[0] - round_nut[0]), pi)"
  - primitive: reach
    params: {pos: "xy(round_peg + round_nut_handle - round_nut, 0.95)"}
  - primitive: atomic
    params: {action: "toward(xy(round_peg + round_nut_handle - round_nut, 0.93))"}
    repeat: 4
  - primitive: release
