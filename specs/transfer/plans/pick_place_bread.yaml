# PickPlaceBread: PickPlaceCan's plan with the loaf (4.8 x 4 x 4.8 cm in its body frame,
# not round like the can): hover over it, grasp it with the fingers across its narrow side,
# carry it at the travel height, lower it over its quadrant of bin 2, let go.
# Measured: 60% over 20 seeds (maple rollout ... --episodes 20 --seed 1). The failures are
# grasps that close on nothing (primitive_success false, affordance 1.0); a turn to the grasp
# yaw before the grasp (push with a zero displacement) did not help (40-55%). Not diagnosed.
description: grasp the bread, carry it to its bin, release
steps:
  - primitive: reach
    params: {pos: "xy(bread, 1.0)"}
  - primitive: grasp
    params: {pos: "bread", yaw: "grip_yaw(bread_yaw + pi / 2, pi)"}
  - primitive: reach
    params: {pos: "vec(bread_target[0], 0.0, 1.0)"}
  - primitive: reach
    params: {pos: "vec(bread_target[0], bread_target[1] - 0.02, 1.0)"}
    repeat: 2
  - primitive: reach
    params: {pos: "vec(bread_target[0], bread_target[1] - 0.02, 0.92)"}
  - primitive: release
