# The generalist agents' seeds (issue 15): no search, the hyperparameters of the training
# config; every seed validated through the harness on the v0 standard suite's SWM-v0 scenarios
# (4 episodes from seed 100000 each: neither training's seeds nor the test suite's).
# swm-gym sweep --config configs/sweep_generalist_residual.yaml --seeds 5 --out out/sweep_generalist_residual
sweep:
  train: ppo_generalist_residual.yaml
  search: grid
  search_space: {}
  first_seed: 1
  validation: {suite: standard_v0, episodes: 4, seed: 100000}
  metric: rms_error_penalized_deg
  cpus_per_trial: 1
  # on the same validation episodes, for the table: the classical best of the group and
  # the agent of the same kind trained at the nominal point
  references: [pid-scheduled, lqr, pid, ppo-residual]
