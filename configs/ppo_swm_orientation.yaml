# Orientation-only PPO: the observer's measurements (angles with 0.01 deg noise, no rates),
# the last 4 observations stacked.
# swm-gym train --config configs/ppo_swm_orientation.yaml --out out/ppo_orientation
SWM-v0:
  agent: orientation
  frame_stack: 4
  env_kwargs: {disturbance: mixed, disturbance_max: 0.05}
  n_envs: 16
  n_timesteps: 4.0e+6
  learning_rate: 3.0e-4
  learning_rate_schedule: linear   # a constant rate collapsed at 2.25M steps (docs/results.md)
  target_kl: 0.02
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  policy_kwargs: {net_arch: [256, 256], log_std_init: -1.5, activation_fn: tanh}
  seed: 3
  eval_freq: 250000
  eval_episodes: 8
  eval_seed: 100000
  checkpoint_freq: 500000
