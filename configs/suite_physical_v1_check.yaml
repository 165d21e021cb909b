# Why controllers fail on SWMPhysical-v1 (docs/benchmark.md, "The physical suite on
# SWMPhysical-v1"): the physical suite's nominal episodes (32 from seed 3,000,000) with the
# sensor noise off, with no disturbance, and with the target at zero.
#   swm-gym benchmark --suite configs/suite_physical_v1_check.yaml --policies lqr,pid-scheduled --out out/physical_v1/check
name: physical_v1_check
episodes: 32
seed: 3000000
holds_rms_deg: 0.5
defaults: {env_id: SWMPhysical-v1, episode_steps: 1000, steady_window_s: 0.5, settle_band_deg: 0.1}
scenarios:
  - {name: nominal_no_noise, env_kwargs: {disturbance: mixed, disturbance_max: 0.2, sensor_noise_deg: 0.0}}
  - {name: nominal_no_disturbance, env_kwargs: {disturbance: null}}
  - {name: nominal_zero_target, env_kwargs: {disturbance: mixed, disturbance_max: 0.2, target_deg: [0.0, 0.0]}}
