# Shared defaults of every task spec (the paper's hyperparameters and the original code's
# constants). Task specs name this file with `extends: defaults.yaml` and override only
# what differs. `abstract: true`: this file is validated but never run on its own.
abstract: true

task:
  robot: Panda
  controller: position_yaw      # atomic action [dx, dy, dz, dyaw, grip]
  control_freq: 10              # Hz; 0.05 m and 0.5 rad per unit of atomic action
  horizon: 150                  # episode budget in atomic steps
  reward_scale: 5.0
  reward_shaping: true
  initialization_noise: 0.02

workspace:
  bounds:
    reach: {low: [-0.30, -0.30, 0.80], high: [0.15, 0.30, 0.95]}
    grasp: {low: [-0.30, -0.30, 0.80], high: [0.15, 0.30, 0.85]}
    push:  {low: [-0.30, -0.30, 0.80], high: [0.15, 0.30, 0.85]}
  position_limits: {low: [-0.30, -0.30, 0.75], high: [0.15, 0.30, 1.15]}
  lift_height: 0.95
  yaw_range: [-3.09, -0.05]

library:
  names: [atomic, reach, grasp, push, release]

affordances:
  scale: 15.0                   # = lambda 3 x reward_scale 5
  sharpness: 10.0
  groups:
    reach: {keypoints: none, threshold: 0.06}
    grasp: {keypoints: none, threshold: 0.03}
    push:  {keypoints: [], threshold: [0.12, 0.12, 0.04]}

agent:
  method: maple
  hidden_sizes: [256, 256]
  lr: 3.0e-5
  batch_size: 1024
  buffer_size: 1000000
  tau: 1.0e-3
  gamma: 0.99
  reward_scale: 1.0
  task_entropy_factor: 0.5
  param_entropy_target: null    # -max_a d_a
  high_entropy: {epochs: 200, task_factor: 0.97, param_target: 0.0}

train:
  epochs: 1000
  warmup_steps: 30000
  expl_steps_per_epoch: 3000
  train_steps_per_epoch: 1000
  checkpoint_every: 10

eval:
  every: 10
  episodes: 20
  final_episodes: 20

logging:
  mcap: true
  atomic_poses: true
  train_episodes_every: 1
  segment_epochs: 1

seed: 0
device: auto
