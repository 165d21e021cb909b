# The generalist full-state PPO agent on SWM-v1 (issue 31): the learner options the ablation
# chose (docs/rl.md, "The ablation that chose them") plus the operating point (spin command,
# control period), trained on a mixture that covers the standard suite's axes -- disturbances
# 0.05-0.5 N m of every kind incl. 2-120 Hz sinusoids, plant mismatch up to +-30 %, spin
# 93.75-375 rpm, targets up to +-18 deg per axis and 18 deg steps from 0, a 0.25 ms control
# period and 0.05 deg sensor noise -- each part one native batch of 8 envs. Never on evaluation
# seeds (training envs: seed + i; periodic validation: 100000 + i on the standard suite; the
# test suite runs from 2000000). 5 epochs of a 128 x 128 net.
# swm-gym train --config configs/ppo_v1_generalist.yaml --out out/v1_generalist
SWM-v1:
  agent: ppo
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
