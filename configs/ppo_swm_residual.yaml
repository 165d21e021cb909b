# Residual PPO: action = pid's action + residual_scale * agent's action (full observation).
# swm-gym train --config configs/ppo_swm_residual.yaml --out out/ppo_residual
SWM-v0:
  agent: residual
  residual_base: pid
  residual_scale: 0.1   # x torque_scale 5 N m: corrections up to 0.5 N m
  env_kwargs: {disturbance: mixed, disturbance_max: 0.05}
  n_envs: 16
  n_timesteps: 1.0e+6
  learning_rate: 3.0e-4
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  policy_kwargs: {net_arch: [128, 128], log_std_init: -2.0, activation_fn: tanh}
  seed: 2
  eval_freq: 200000
  eval_episodes: 8
  eval_seed: 100000
  checkpoint_freq: 250000
