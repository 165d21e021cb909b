# The SWM-v1 generalist orientation-only PPO agent (issue 31): no search, the
# hyperparameters of the training config; every seed validated through the harness on the
# standard suite (4 episodes per scenario from seed 100000: neither training's seeds nor the
# test suite's 2000000).
# swm-gym sweep --config configs/sweep_v1_generalist_orientation.yaml --seeds 5 --out out/sweep_v1_generalist_orientation
sweep:
  train: ppo_v1_generalist_orientation.yaml
  search: grid
  search_space: {}
  first_seed: 1
  validation: {suite: standard, episodes: 4, seed: 100000}
  metric: rms_error_penalized_deg
  cpus_per_trial: 1
  # on the same validation episodes, for the table: the group's classical controllers
  references: [pid-kalman-observer, pid-scheduled-observer, pid-observer]
