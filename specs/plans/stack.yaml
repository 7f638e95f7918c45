# Stack: grasp cube A, carry it over cube B (lift-hover-lower), set it down, let go.
description: grasp cube A, place it on cube B, release
steps:
  - primitive: grasp
    params: {pos: "cubeA + [0, 0, -0.005]", yaw: "grip_yaw(cubeA_yaw, pi / 2)"}
  - primitive: reach
    params: {pos: "cubeB + [0, 0, 0.055]"}
  - primitive: release
