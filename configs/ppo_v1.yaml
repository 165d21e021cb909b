# PPO from scratch on SWM-v1's nominal task (0.2 N m of mixed torques, targets within 5 deg)
# with the learner options the ablation found best at 1.5 M steps (docs/rl.md, "The ablation
# that chose them"): the model feed-forward, the previous action and the error integral
# (0.20x the plain agent's error), 5 epochs of a 128 x 128 net (about 11,000 env-steps per
# CPU-second). Not a generalist: one operating point, no mixture.
# swm-gym train --config configs/ppo_v1.yaml --out out/ppo_v1
SWM-v1:
  agent: ppo
  features: [feedforward, prev_action, error_integral]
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
  policy_kwargs: {net_arch: [128, 128], log_std_init: -2.0, activation_fn: tanh}
  seed: 1
  eval_suite: standard
  eval_suite_only: [amp_0.2, steps_0.5, targets_15deg]
  eval_episodes: 2
  eval_seed: 100000
  eval_freq: 500000
  checkpoint_freq: 500000
