# The generalist orientation-only PPO agent on SWM-v1 (issue 31): measured angles only (no
# rates), with the model feed-forward, the previous action and the error integral instead of a
# frame stack (0.68x the 4-frame stack's error in the ablation, docs/rl.md) and the operating
# point. The same mixture as configs/ppo_v1_generalist.yaml (10 parts x 8 envs, to +-18 deg).
# swm-gym train --config configs/ppo_v1_generalist_orientation.yaml --out out/v1_generalist_orientation
SWM-v1:
  agent: orientation
  features: [feedforward, prev_action, error_integral, operating_point]
  env_kwargs: {disturbance: mixed, disturbance_max: 0.2}
  env_mixture:  # 10 parts x 8 envs; each over env_kwargs
    - {disturbance_max: 0.05}
    - {disturbance_max: 0.5}
    - {disturbance: sinusoid, disturbance_max: 0.5, disturbance_freq_hz: [2.0, 120.0]}
    - {randomize: {inertia: 0.3, friction: 0.3, curve_scale: 0.3, sensor_noise: 0.0}}
    - {spin_level: 1, switch_interval: 0.016, randomize: {inertia: 0.3, friction: 0.3, curve_scale: 0.3, sensor_noise: 0.0}}
    - {spin_level: 2, switch_interval: 0.008, randomize: {inertia: 0.3, friction: 0.3, curve_scale: 0.3, sensor_noise: 0.0}}
    - {target_max_deg: 18.0, randomize: {inertia: 0.3, friction: 0.3, curve_scale: 0.3, sensor_noise: 0.0}}
    - {target_max_deg: 18.0, init_tilt_deg: 0.0, disturbance_max: 0.05}
    - {control_period: 0.00025}
    - {sensor_noise_deg: 0.05}
  n_envs: 80
  n_timesteps: 1.5e+6  # the budget: a seed in about 4 CPU-minutes (40 allowed; docs/rl.md)
  policy: MlpPolicy
  learning_rate: 3.0e-4
  learning_rate_schedule: linear
  target_kl: 0.02
  n_steps: 128
  batch_size: 1024
  n_epochs: 5
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  normalize_obs: true
  policy_kwargs: {net_arch: [128, 128], log_std_init: -2.0, activation_fn: tanh}
  seed: 1
  eval_suite: standard
  eval_suite_only: [amp_0.2, sine_60-120hz_0.5, spin_375rpm, mismatch_30, step_0-18deg, control_0.25ms]
  eval_episodes: 2
  eval_seed: 100000
  eval_freq: 500000
  checkpoint_freq: 500000
  tensorboard: false
  progress_bar: false
