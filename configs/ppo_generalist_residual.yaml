# The generalist residual PPO agent on pid-scheduled (issue 15): trained on a mixture covering the standard
# suite's axes -- disturbances 0.05-0.5 N m of every kind incl. 2-120 Hz sinusoids, plant
# mismatch up to +-30 %, spin 93.75-375 rpm, targets up to +-13 deg per axis and large steps
# from 0 -- never on evaluation seeds (training envs: seed + i; periodic validation: 100000 +
# i on the standard suite's SWM-v0 scenarios; the test suite runs from 2000000). Not period-
# aware (the observation has no control period): trained at 1 ms only.
# swm-gym train --config configs/ppo_generalist_residual.yaml --out out/generalist_residual
SWM-v0:
  agent: residual
  residual_base: pid-scheduled
  residual_scale: 0.1   # x torque_scale 5 N m: corrections up to 0.5 N m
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
  n_timesteps: 1.5e+6  # as the other kinds: 2.5 M took 24-33 min per seed, over the 20-min budget (docs/rl.md)
  policy: MlpPolicy
  learning_rate: 3.0e-4
  learning_rate_schedule: linear
  target_kl: 0.02
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  normalize_obs: true
  policy_kwargs: {net_arch: [256, 256], log_std_init: -2.0, activation_fn: tanh}
  seed: 1
  eval_suite: standard_v0  # the agents are trained on v0 (retraining on v1: issue 31)
  eval_episodes: 2
  eval_seed: 100000
  eval_freq: 500000
  checkpoint_freq: 250000
