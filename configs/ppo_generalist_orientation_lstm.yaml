# The generalist orientation-only agent with a recurrent policy (issue 15: "RecurrentPPO from
# sb3-contrib if stacking falls short"): sb3-contrib's RecurrentPPO, an LSTM over the
# orientation observation instead of a frame stack, on the same training mixture as
# configs/ppo_generalist_orientation.yaml (see its comments), never on evaluation seeds.
# swm-gym train --config configs/ppo_generalist_orientation_lstm.yaml --out out/generalist_lstm
SWM-v0:
  agent: orientation
  algorithm: recurrent_ppo
  policy: MlpLstmPolicy
  frame_stack: 1
  env_kwargs: {disturbance: mixed, disturbance_max: 0.2}
  env_mixture:  # 8 parts x 2 envs; each over env_kwargs
    - {disturbance_max: 0.05}
    - {disturbance_max: 0.5}
    - {disturbance: sinusoid, disturbance_max: 0.5, disturbance_freq_hz: [2.0, 120.0]}
    - {randomize: {inertia: 0.3, friction: 0.3, curve_scale: 0.3, sensor_noise: 0.0}}
    - {spin_level: 1, switch_interval: 0.016, randomize: {inertia: 0.3, friction: 0.3, curve_scale: 0.3, sensor_noise: 0.0}}
    - {spin_level: 2, switch_interval: 0.008, randomize: {inertia: 0.3, friction: 0.3, curve_scale: 0.3, sensor_noise: 0.0}}
    - {target_max_deg: 13.0, randomize: {inertia: 0.3, friction: 0.3, curve_scale: 0.3, sensor_noise: 0.0}}
    - {target_max_deg: 13.0, init_tilt_deg: 0.0, disturbance_max: 0.05}
  n_envs: 16
  n_timesteps: 1.0e+6
  learning_rate: 3.0e-4
  learning_rate_schedule: linear
  target_kl: 0.02
  n_steps: 256
  batch_size: 1024
  n_epochs: 5  # RecurrentPPO's update is ~85 % of its time: 10 epochs ran ~750 env-steps/s per job, 1 M steps over the 20-min budget (docs/rl.md)
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  normalize_obs: true
  policy_kwargs: {net_arch: [256, 256], log_std_init: -1.5, activation_fn: tanh, lstm_hidden_size: 64}
  seed: 1
  eval_suite: standard_v0  # the agents are trained on v0 (retraining on v1: issue 31)
  eval_episodes: 2
  eval_seed: 100000
  eval_freq: 500000
  checkpoint_freq: 250000
