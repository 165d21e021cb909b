# The quick suite on the v0 envs, frozen (the results measured on v0 come from it; the current
# suite is quick.yaml, on v1).
# A short run of the standard suite's kinds (make compare): large random torques, +-30 % plant
# mismatch, twice the spin rate.
name: quick_v0
defaults: {env_id: SWM-v0, episode_steps: 1000, steady_window_s: 0.5, settle_band_deg: 0.1}
scenarios:
  - {name: amp_0.5, env_kwargs: {disturbance: mixed, disturbance_max: 0.5}}
  - {name: mismatch_30, env_kwargs: {disturbance: mixed, disturbance_max: 0.2, randomize: {inertia: 0.3, friction: 0.3, curve_scale: 0.3, sensor_noise: 0.0}}}
  - {name: spin_375rpm, env_kwargs: {spin_level: 2, switch_interval: 0.008, disturbance: mixed, disturbance_max: 0.2}}
