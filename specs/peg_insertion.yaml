extends: defaults.yaml
name: peg_insertion
description: Grasp the peg by its handle and insert it into the block's hole (ours).
task:
  env: PegInsertion
workspace:
  position_limits: {low: [-0.30, -0.30, 0.75], high: [0.15, 0.30, 1.00]}
affordances:
  groups:
    grasp: {keypoints: [{object: peg_handle}]}
    reach: {keypoints: [{object: hole, offset: [0.0, 0.30, 0.0]}]}
agent:
  task_entropy_factor: 0.375
budgets:
  cpu:
    description: >-
      PegInsertion keeps its own task-entropy target (0.375 log k, the original's, where the
      cpu budget sets 0.75) and runs 300k atomic steps, the issue's cap, at the paper's 1
      gradient step per 3 atomic steps: the same 97.5k updates as the budget's 130 epochs,
      so about the same time (the updates are most of it). Why: every run that learned the
      task found its first insertion late (88k-155k steps, or at 195k: round 52), and at
      200k most seeds had not (docs/cpu_budget.md rounds 30, 42, 52, 55). Search seed 101:
      0% at 200k under cpu (round 46), 35% with 0.375 alone (round 52), with both
      changes 100% final, 80-100% from 158k (round 55); seed 100 20%. Table seeds 0-2
      under it: 100%, 95%, 80% (seeds 0-1: 0%, 0% under cpu's 130 epochs).
    overrides:
      agent: {task_entropy_factor: 0.375}
      train: {epochs: 195, train_steps_per_epoch: 500}
