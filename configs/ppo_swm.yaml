# PPO on SWM-v0 against random external torques (RL-Zoo style: the env id, then the
# hyperparameters; unknown keys are errors; defaults in baselines/train.py DEFAULTS).
# swm-gym train --config configs/ppo_swm.yaml --out out/ppo
SWM-v0:
  agent: ppo            # the agent is the whole inclination controller (full observation)
  env_kwargs: {disturbance: mixed, disturbance_max: 0.05}
  n_envs: 16
  n_timesteps: 3.0e+6
  policy: MlpPolicy
  learning_rate: 3.0e-4
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: {net_arch: [256, 256], log_std_init: -1.5, activation_fn: tanh}
  seed: 1
  eval_freq: 250000
  eval_episodes: 8
  eval_seed: 100000
  checkpoint_freq: 500000
