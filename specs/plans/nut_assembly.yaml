# NutAssemblyRound: turn the gripper to the nut's handle above it (push with a zero
# displacement: reach with a yaw), open, grasp the handle, carry the nut so that its centre
# is over the round peg, align it finely with atomic steps, lower it and let go.
description: turn over the handle, grasp it, place the nut on the round peg, release
steps:
  - primitive: push
    params:
      src: "xy(round_nut_handle, 0.85)"
      yaw: "grip_yaw(atan2(round_nut_handle[1] - round_nut[1], round_nut_handle[0] - round_nut[0]), pi)"
      delta: "[0, 0, 0]"
  - primitive: release
  - primitive: grasp
    params:
      pos: "xy(round_nut_handle, 0.83)"
      yaw: "grip_yaw(atan2(round_nut_handle[1] - round_nut[1], round_nut_handle[0] - round_nut[0]), pi)"
  - primitive: reach
    params: {pos: "xy(round_peg + round_nut_handle - round_nut, 0.95)"}
  - primitive: atomic
    params: {action: "toward(xy(eef + round_peg - round_nut, 0.93))"}
    repeat: 4
  - primitive: release
