name: pick_place_bread
description: Pick up the loaf of bread and place it into its target bin (robosuite
  PickPlaceBread).
baseline: maple
task:
  env: PickPlaceBread
  module: null
  kwargs: {}
  robot: Panda
  controller: position_yaw
  control_freq: 10
  control_loop: fast
  horizon: 150
  reward_scale: 5.0
  reward_shaping: true
  initialization_noise: 0.02
  gripper: true
  observations:
  - robot0_eef_pos
  - robot0_eef_quat
  - robot0_gripper_qpos
  - robot0_gripper_qvel
  - object-state
workspace:
  bounds:
    reach:
      low:
      - -0.15
      - -0.5
      - 0.82
      high:
      - 0.15
      - 0.5
      - 1.02
    grasp:
      low:
      - -0.15
      - -0.5
      - 0.82
      high:
      - 0.15
      - 0.5
      - 0.88
    push:
      low:
      - -0.15
      - -0.5
      - 0.82
      high:
      - 0.15
      - 0.5
      - 0.88
  position_limits:
    low:
    - -0.15
    - -0.5
    - 0.75
    high:
    - 0.15
    - 0.5
    - 1.15
  lift_height: 1.0
  yaw_range:
  - -3.09
  - -0.05
library:
  names:
  - atomic
  - reach
  - grasp
  - push
  - release
  exclude: []
  dirs: []
affordances:
  scale: 15.0
  sharpness: 10.0
  groups:
    reach:
      keypoints:
      - object: bin2
        point: null
        offset:
        - 0.0
        - 0.0
        - 0.2
        fix:
        - null
        - null
        - null
      threshold:
      - 0.15
      - 0.25
      - 0.06
    grasp:
      keypoints:
      - object: bread
        point: null
        offset:
        - 0.0
        - 0.0
        - 0.0
        fix:
        - null
        - null
        - null
      threshold: 0.03
    push:
      keypoints: []
      threshold:
      - 0.12
      - 0.12
      - 0.04
agent:
  method: maple
  hidden_sizes:
  - 256
  - 256
  lr: 0.001
  alpha_lr: 0.003
  init_alpha: 1.0
  batch_size: 256
  buffer_size: 400000
  tau: 0.005
  gamma: 0.95
  reward_scale: 1.0
  task_entropy_factor: 0.75
  param_entropy_target: null
  high_entropy:
    epochs: 20
    task_factor: 0.97
    param_target: 0.0
  dac:
    options: 4
    hidden_sizes:
    - 64
    - 64
    lr: 0.0003
    adam_eps: 1.0e-05
    rollout: 2048
    epochs: 5
    minibatch: 64
    clip: 0.2
    gae_lambda: 0.95
    entropy_weight: 0.01
    grad_clip: 0.5
  sketch:
    primitives: []
    repeats: 5
    affordance_high: 0.9
    atomic_calls: 10
  backup_entropy: false
  n_critics: 2
  critic_layer_norm: true
  mask_unused_params: true
  clip_target: false
  logits_clamp: 10.0
  logits_clamp_mode: relative
  log_std_bounds:
  - -20.0
  - 2.0
  init_w: 0.001
  max_calls: 150
train:
  epochs: 130
  warmup_steps: 3000
  expl_steps_per_epoch: 1500
  train_steps_per_epoch: 150
  checkpoint_every: 5
  demos:
    episodes: 0
    plan: null
eval:
  every: 5
  episodes: 10
  final_episodes: 20
logging:
  mcap: true
  atomic_poses: true
  train_episodes_every: 1
  segment_epochs: 1
  video:
    evaluations: final
    episodes: 1
    width: 256
    height: 256
    camera: agentview
seed: 0
device: auto
