# Door: move straight over the latch handle, grasp its bar, turn the handle down with
# atomic steps along its arc (unlatching it), then pull the door open toward the robot.
description: grasp the handle, turn it down, pull the door open
steps:
  - primitive: reach_osc
    params: {pos: "vec(handle[0], handle[1], 1.12)"}
  - primitive: grasp
    params: {pos: "vec(handle[0], handle[1], 1.07)", yaw: "0.0"}
  - primitive: atomic
    params: {action: "[0.4, 0, -1, 1]"}
    repeat: 7
  - primitive: atomic
    params: {action: "[-0.3, 1, 0, 1]"}
    repeat: 12
