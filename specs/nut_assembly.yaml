extends: defaults.yaml
name: nut_assembly
description: Fit the round nut onto the round peg (robosuite NutAssemblyRound).
task:
  env: NutAssemblyRound
affordances:
  groups:
    grasp: {keypoints: [{object: round_nut}], threshold: 0.06}
    reach: {keypoints: [{object: round_peg, fix: [null, null, 0.95]}]}
budgets:
  cpu:
    description: >-
      NutAssemblyRound runs 300k atomic steps, the issue's cap, at the paper's 1 gradient
      step per 3 atomic steps (195 epochs of 500 updates): the same 97.5k updates as the
      budget's 130 epochs, so about the same time. Why: the seeds that learn late were still
      rising at 204k (table seeds 0-1: 55%, 55% under cpu's 130 epochs). Search seed 100:
      95% under both (round 57); seed 101: 65% under cpu's 130 epochs (at most 70% on the
      way), 90% under this (first 80% at 143k steps, 90-100% from 259k; rounds 58-59,
      docs/cpu_budget.md).
    overrides:
      train: {epochs: 195, train_steps_per_epoch: 500}
