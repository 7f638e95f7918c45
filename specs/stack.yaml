extends: defaults.yaml
name: stack
description: Stack the small cube A on the larger cube B (robosuite Stack).
task:
  env: Stack
affordances:
  groups:
    grasp: {keypoints: [{object: cubeA}]}
    reach: {keypoints: [{object: cubeB}]}
budgets:
  cpu:
    description: >-
      Stack labels a reach "near cube B" within a 2 cm x 2 cm x 6 cm box around it (the
      reach group's affordance threshold; beyond the paper's per-task thresholds, whose
      reach box is wider), discounts 0.9 per call where the budget says 0.95 (Atomic and DAC
      keep the budget's 0.99 per atomic step), and runs 300k atomic steps at 1 gradient step
      per 3 (195 epochs of 500 updates), as PegInsertion and NutAssemblyRound do. Why: under
      cpu the greedy policy held cube A over cube B and never released (release in 0-1% of
      its held-stage calls while the training policy's releases stacked 71-86% of the time);
      the per-call margin of releasing now is ~0.7 whatever gamma is, and gamma 0.9 halves
      the scale of Q and of the critic's errors that margin is read against. Search seed
      100: 40% final under cpu (round 47), 70% with the box at 300k (round 60), 100% with
      gamma 0.9 too, 80-100% from 128k steps (round 63; docs/cpu_budget.md rounds 60-64).
      Chosen on search seed 100 alone; every later seed is reported as it comes.
    overrides:
      affordances: {groups: {reach: {threshold: [0.02, 0.02, 0.06]}}}
      agent: {gamma: 0.9}
      train: {epochs: 195, train_steps_per_epoch: 500}
