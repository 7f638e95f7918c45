# Lift: grasp the cube at its centre, aligned with its faces, then lift it 12 cm.
description: grasp the cube, lift it
steps:
  - primitive: grasp
    params: {pos: "cube + [0, 0, -0.005]", yaw: "grip_yaw(cube_yaw, pi / 2)"}
  - primitive: reach
    params: {pos: "xy(cube, 0.95)"}
