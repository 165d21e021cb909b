# A residual PPO agent on the open loop `ol` (the model feed-forward) on SWM-v1's nominal task,
# with the previous action and the error integral in its observation (0.50x the plain
# residual's error in the ablation: docs/rl.md, "The ablation that chose them"); corrections up
# to 0.5 N m, exploration on that range (std 0.37 x 0.5 N m).
# swm-gym train --config configs/ppo_v1_residual_ol.yaml --out out/ppo_v1_residual_ol
SWM-v1:
  agent: residual
  residual_base: ol
  residual_scale: 0.1
  features: [prev_action, error_integral]
  env_kwargs: {disturbance: mixed, disturbance_max: 0.2}
  n_envs: 16
  n_timesteps: 1.5e+6
  learning_rate: 3.0e-4
  learning_rate_schedule: linear
  target_kl: 0.02
  n_steps: 256
  batch_size: 1024
  n_epochs: 5
  gamma: 0.98
  gae_lambda: 0.95
  normalize_obs: true
  policy_kwargs: {net_arch: [128, 128], log_std_init: -1.0, activation_fn: tanh}
  seed: 1
  eval_suite: standard
  eval_suite_only: [amp_0.2, steps_0.5, targets_15deg]
  eval_episodes: 2
  eval_seed: 100000
  eval_freq: 500000
  checkpoint_freq: 500000
