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
      Sized for a laptop CPU (2 cores): smaller batch, faster learning rate and Polyak
      rate, a shorter high-entropy phase and fewer gradient steps per atomic step.
    overrides:
      agent:
        batch_size: 256
        buffer_size: 200000
        lr: 3.0e-4
        tau: 5.0e-3
        high_entropy: {epochs: 10}
      train:
        epochs: 40
        warmup_steps: 3000
        expl_steps_per_epoch: 1500
        train_steps_per_epoch: 300
        checkpoint_every: 2
      eval: {every: 4, episodes: 10, final_episodes: 20}
  paper:
    description: The spec's own settings (the paper's hyperparameter table).
    overrides: {}
