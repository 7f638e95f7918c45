# Named training budgets, applied after the baseline's overrides: `maple run SPEC --budget B`.
# A budget's `baselines:` map gives overrides for one baseline only, applied after its
# `overrides` and after a task's own `budgets:` overrides (general before specific;
# docs/training.md, Budgets; schema: maple_cli/spec/schema.py BudgetSpec).
# paper: the spec's own settings (the paper's). quick: what `maple run specs/lift.yaml` uses.
budgets:
  smoke:
    description: >-
      A complete tiny run for checks (warm-up, one epoch, one evaluation, a checkpoint,
      logs): well under a minute on real Lift. Learns nothing. No video (a frame costs
      ~80-150 ms on a CPU: --set logging.video.evaluations=final films the final episode).
    overrides:
      agent: {batch_size: 64, buffer_size: 10000}
      logging: {video: {evaluations: none}}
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
      learning rate 1e-3 and Polyak rate 5e-3, 1 gradient step per 6 atomic steps (paper:
      1 per 3), a 3000-step warm-up, the high-initial-entropy phase for the first 15 of
      40 epochs (paper: 200 of 1000). 63k atomic steps, about 10 min here (21 min with
      task.control_loop: robosuite). Measured (seed 0,
      bench/results/learn_lift/learn_lift.json): maple first >= 80% at 54k steps (90%),
      final 75% over 20 episodes; atomic 0% at 52k steps, final 60%.
    # Why lr 1e-3: the temperatures move about lr (in log alpha) per Adam step, and the
    # paper's schedule gives them 200k steps; this budget has 10k. At lr 3e-4 the task
    # policy collapsed onto the unpenalised primitives (atomic, release) before alpha_task
    # could hold its target, and alpha_param fell too slowly for the grasp head to narrow
    # (its mean sat on the cube, its std stayed ~0.9, so grasps kept paying the
    # affordance penalty). Measured: bench/results/superseded/learn_lift_v1.json (lr 3e-4,
    # phase on), learn_lift_v2.json (+ reward_scale 0.1), learn_lift_v3.json (phase off).
    # With the temperatures on their own rate (agent.alpha_lr 1e-3), lr 3e-4 reached >= 80%
    # on seed 0 (90% final; 5% without alpha_lr) but not on seeds 1 and 2, and lr 3e-5 stayed at 0%
    # (bench/results/lr_study/learn_lift_lr*_alr1e-3.json), so quick keeps lr 1e-3.
    overrides:
      agent:
        hidden_sizes: [128, 128]
        batch_size: 256
        buffer_size: 200000
        lr: 1.0e-3
        tau: 5.0e-3
        high_entropy: {epochs: 15}
      train:
        epochs: 40
        warmup_steps: 3000
        expl_steps_per_epoch: 1500
        train_steps_per_epoch: 250
        checkpoint_every: 2
      eval: {every: 3, episodes: 10, final_episodes: 20}
  cpu:
    description: >-
      The table's budget (issue #14; search in docs/cpu_budget.md): MAPLE on one core of this
      2-core machine in under two hours. 256x256 networks (paper), batch 256, lr 1e-3, the
      temperatures at 3e-3, Polyak 5e-3, 1 gradient step per 2 atomic steps, a 3000-step
      warm-up, the high-initial-entropy phase for the first 20 of 130 epochs, no entropy
      bonus in the critic's target (agent.backup_entropy false), layer norm in the critics,
      a task-entropy target of 0.75 log k after the phase (paper 0.5), and a discount of
      0.95 per call for the baselines whose calls are primitives (about 0.995 per atomic
      step); atomic and dac keep the paper's 0.99, their call being one atomic step.
      Since 2026-12-24 the critics also see only the parameters a primitive uses
      (agent.mask_unused_params) and the task logits are clamped relative to their largest
      (agent.logits_clamp_mode relative): search rounds 40-48. 200k atomic steps; measured
      with two runs side by side: MAPLE 96-124 min per run, Atomic 49-59. Results per task
      and seed: bench/results/table and docs/results.md (the MAPLE cells run before
      2026-12-24 ran without the two options; their spec.yaml says so). A task may change
      this budget in its own spec (`budgets: cpu:`): PegInsertion does (300k steps at 1
      update per 3, its own task-entropy target; round 55), NutAssemblyRound too (the
      same steps; rounds 56-59), and Stack (the same steps, a 2 cm reach box, 0.9 per
      call; rounds 60-64).
    # Why backup_entropy false: holding the task entropy near its maximum in the phase takes
    # alpha_task ~17, the bonus then inflates Q to ~1000 per call, and washing that out
    # after the phase takes ~140k updates at gamma 0.99 and tau 5e-3: the task policy
    # collapsed onto atomic/release on the critic's leftovers (search/r1). Without it, Q
    # stays on the task's scale (search/r2).
    # Why gamma 0.95, task_entropy_factor 0.75 and critic_layer_norm: PickPlaceCan learned
    # from scratch only with the three (rounds 9, 16, 19-21); Lift and Door keep 100% with
    # them (round 25). gamma is per call: 0.95 per atomic step would give atomic and dac a
    # ~20-step horizon, which the paper does not do, hence the per-baseline entries.
    # Why mask_unused_params and logits_clamp_mode relative: a head's unused (padded)
    # entries let the critic rank primitives by its errors there (release got +8 over its
    # target on Stack, round 40); the mask alone froze the task network on PegInsertion
    # seed 101 (round 44: every logit past the absolute clamp, no gradient), the relative
    # clamp removes that. Search seeds, mean success over epochs 25-125 (final): Stack 100
    # 20.5% (40%; box alone 27.1%, 20%), Stack 101 21.0% (30%; box alone 2.4%, 35%),
    # PegInsertion 100 11.4% (45%, mask alone; before 0%, 0%), 101 2.4% (0%); PickPlaceCan
    # 101 35.7% (85%; before 23.8%, 70%; round 49); Lift and Door 100% (no cost, round 48).
    # Atomic is unaffected: one primitive, no padding.
    overrides:
      agent:
        hidden_sizes: [256, 256]
        batch_size: 256
        buffer_size: 400000
        lr: 1.0e-3
        alpha_lr: 3.0e-3
        tau: 5.0e-3
        backup_entropy: false
        critic_layer_norm: true
        task_entropy_factor: 0.75
        gamma: 0.95
        mask_unused_params: true
        logits_clamp_mode: relative
        high_entropy: {epochs: 20}
      train:
        epochs: 130
        warmup_steps: 3000
        expl_steps_per_epoch: 1500
        train_steps_per_epoch: 750
        checkpoint_every: 5
      eval: {every: 5, episodes: 10, final_episodes: 20}
    baselines:
      atomic: {agent: {gamma: 0.99}}
      dac: {agent: {gamma: 0.99}}
  paper:
    description: The spec's own settings (the paper's hyperparameter table).
    overrides: {}
