# Named training budgets, applied after the baseline's overrides: `maple run SPEC --budget B`.
# paper: the spec's own settings (the paper's). quick: what `maple run specs/lift.yaml` uses.
budgets:
  smoke:
    description: >-
      A complete tiny run for checks (warm-up, one epoch, one evaluation, a checkpoint,
      logs): well under a minute on real Lift. Learns nothing.
    overrides:
      agent: {batch_size: 64, buffer_size: 10000}
      train:
        epochs: 1
        warmup_steps: 150
        expl_steps_per_epoch: 150
        train_steps_per_epoch: 20
        checkpoint_every: 1
      eval: {every: 1, episodes: 1, final_episodes: 1}
  quick:
    description: >-
      Sized for a laptop CPU (2 cores, one torch thread): 128x128 networks, batch 256,
      learning rate 3e-4 and Polyak rate 5e-3 (the paper's 3e-5 and 1e-3 need far more
      updates), 1 gradient step per 6 atomic steps (paper: 1 per 3), a 3000-step warm-up,
      no high-initial-entropy phase (see below). 48k atomic steps in all.
    # Why no high-entropy phase: it is a schedule for the paper's 200k gradient steps, in
    # which the temperatures (log alpha moves about lr per Adam step) have time to follow
    # their targets. Compressed into 2.5k steps they cannot: the task policy collapsed
    # onto the unpenalised primitives (atomic, release) while the parameter policy stayed
    # wide (std ~0.9) although the grasp head's mean sat on the cube, so grasps kept
    # paying the affordance penalty. Measured: bench/results/learn_lift_v1.json (phase on)
    # and learn_lift_v2.json (phase on, reward_scale 0.1).
    overrides:
      agent:
        hidden_sizes: [128, 128]
        batch_size: 256
        buffer_size: 200000
        lr: 3.0e-4
        tau: 5.0e-3
        high_entropy: {epochs: 0}
      train:
        epochs: 30
        warmup_steps: 3000
        expl_steps_per_epoch: 1500
        train_steps_per_epoch: 250
        checkpoint_every: 2
      eval: {every: 3, episodes: 10, final_episodes: 20}
  paper:
    description: The spec's own settings (the paper's hyperparameter table).
    overrides: {}
