# The tutorial agent (docs/notebooks/03_train_ppo.ipynb; issue 31): PPO from scratch on
# SWM-v1's random torques with the model feed-forward and its previous action in the
# observation (the two options the ablation found worth most: docs/rl.md, "Learner
# observation options"), 5 epochs of a 128 x 128 net; about a minute on one core.
# swm-gym train --config configs/ppo_tutorial.yaml --out out/tutorial
SWM-v1:
  agent: ppo
  features: [feedforward, prev_action]
  env_kwargs: {disturbance: mixed, disturbance_max: 0.05}
  n_envs: 16
  n_timesteps: 3.0e+5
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
  eval_scenario: random_torques_v1
  eval_episodes: 4
  eval_seed: 100000
  eval_freq: 300000
  checkpoint_freq: 300000
  tensorboard: false
  progress_bar: false
