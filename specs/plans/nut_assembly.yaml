# NutAssemblyRound: a first grasp 2 cm above the handle turns the gripper to the handle's
# yaw at the travel height and closes on air (no contact that could drag the hand), open,
# grasp the handle, carry the nut so that its centre is over the round peg, align it on
# the nut's own position with atomic steps, lower it and let go.
description: turn over the handle, grasp it, place the nut on the round peg, release
steps:
  - primitive: grasp
    params:
      pos: "xy(round_nut_handle, 0.85)"
      yaw: "grip_yaw(atan2(round_nut_handle[1] - round_nut[1], round_nut_handle[0] - round_nut[0]), pi)"
  - primitive: release
  - primitive: grasp
    params:
      pos: "xy(round_nut_handle, 0.83)"
      yaw: "grip_yaw(atan2(round_nut_handle[1] - round_nut[1], round_nut_handle[0] - round_nut[0]), pi)"
  - primitive: reach
    params: {pos: "xy(round_peg + round_nut_handle - round_nut, 0.95)"}
  - primitive: atomic
    params: {action: "toward(xy(eef + round_peg - round_nut, 0.92))"}
    repeat: 6
  - primitive: release
