# Stack: turn the gripper above cube A (push with a zero displacement: a reach with a yaw)
# so that its fingers open across the line to cube B and cannot strike it, open, grasp A,
# carry it over B (lift-hover-lower), set it down, let go.
description: turn over cube A, grasp it, place it on cube B, release
steps:
  - primitive: push
    params:
      src: "xy(cubeA, 0.85)"
      yaw: "grip_yaw(cubeA_yaw, pi / 2, cubeB - cubeA)"
      delta: "[0, 0, 0]"
  - primitive: release
  - primitive: grasp
    params: {pos: "cubeA + [0, 0, -0.005]", yaw: "grip_yaw(cubeA_yaw, pi / 2, cubeB - cubeA)"}
  - primitive: reach
    params: {pos: "cubeB + [0, 0, 0.055]"}
  - primitive: release
