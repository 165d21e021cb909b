# PPO on SWM-v0 against random external torques (RL-Zoo style: the env id, then the
# hyperparameters; unknown keys are errors; defaults in baselines/train.py DEFAULTS).
# swm-gym train --config configs/ppo_swm.yaml --out out/ppo
SWM-v0:
  agent: ppo            # the agent is the whole inclination controller (full observation)
  env_kwargs: {disturbance: mixed, disturbance_max: 0.05}
  n_envs: 16
  n_timesteps: 6.0e+6
  policy: MlpPolicy
  learning_rate: 3.0e-4
  learning_rate_schedule: linear   # a constant rate collapsed at 2.25M steps (docs/results.md)
  target_kl: 0.02
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  normalize_obs: true  # the raw rates (spin 20 +- 50 rad/s) saturated the tanh net: 1.4-1.6 deg plateau
  policy_kwargs: {net_arch: [256, 256], log_std_init: -1.5, activation_fn: tanh}
  seed: 1
  eval_freq: 250000
  eval_episodes: 8
  eval_seed: 100000
  checkpoint_freq: 500000
