# A residual PPO agent on `pid-kalman` (v1's best non-optimizing full-state controller) on
# SWM-v1's nominal task, as the ablation chose it (docs/rl.md, "The ablation that chose
# them"): the base's action and integrator in the observation, exploration an eighth of the
# default (std 0.05 x its 0.5 N m range) and the reward's error scale at 0.05 deg, near the
# error the agent reaches (at 0.5 deg the reward is flat there). At 1.5 M steps it is 1.027x
# its base's error, at 5 M steps 0.994x [0.989, 0.999]; at this config's 20 M steps (40 min on
# one core beside the test suite: the issue's per-seed budget) 0.999x [0.992, 1.007], a tie:
# the return and the validation error are flat from 2.5 M steps (docs/rl.md).
# swm-gym train --config configs/ppo_v1_residual.yaml --out out/ppo_v1_residual
SWM-v1:
  agent: residual
  residual_base: pid-kalman
  residual_scale: 0.1
  features: [base_action, base_integrator]
  env_kwargs: {disturbance: mixed, disturbance_max: 0.2, error_scale_deg: 0.05}
  n_envs: 16
  n_timesteps: 2.0e+7
  learning_rate: 3.0e-4
  learning_rate_schedule: linear
  target_kl: 0.02
  n_steps: 256
  batch_size: 1024
  n_epochs: 5
  gamma: 0.98
  gae_lambda: 0.95
  normalize_obs: true
  policy_kwargs: {net_arch: [128, 128], log_std_init: -3.0, activation_fn: tanh}
  seed: 1
  eval_scenario: random_torques_v1
  eval_episodes: 4
  eval_seed: 100000
  eval_freq: 2500000
  checkpoint_freq: 2500000
  tensorboard: false
  progress_bar: false
