# The methods of the paper's comparison, as overrides of any task spec.
# `maple run SPEC --baseline NAME` and `maple sweep --baselines all` read this file.
baselines:
  maple:
    description: MAPLE, the hierarchical policy over the full library with affordances.
    overrides: {}
  atomic:
    description: Plain SAC on the atomic action (library = [atomic]), no affordance term.
    overrides:
      library: {names: [atomic]}
      affordances: {scale: 0.0}
  flat:
    description: Primitive and parameters sampled independently (one parameter head).
    overrides:
      agent: {method: flat}
  open_loop:
    description: The task policy sees only the call index within the episode.
    overrides:
      agent: {method: open_loop}
  dac:
    description: >-
      DAC (Zhang and Whiteson 2019), the paper's options baseline: 4 options over the atomic
      action, PPO on both augmented MDPs, the DAC authors' hyperparameters (agent.dac).
    overrides:
      library: {names: [atomic]}
      affordances: {scale: 0.0}
      agent: {method: dac}
  non_atomic:
    description: MAPLE with the atomic primitive removed from the library.
    overrides:
      library: {exclude: [atomic]}
  # Ablations (paper, "Ablation Study"; run on PickPlaceCan there).
  no_aff:
    description: MAPLE without the affordance term (affordances.scale 0).
    overrides:
      affordances: {scale: 0.0}
  no_reach:
    description: MAPLE with the reach primitive removed from the library.
    overrides:
      library: {exclude: [reach]}
  no_grasp:
    description: MAPLE with the grasp primitive removed from the library.
    overrides:
      library: {exclude: [grasp]}
