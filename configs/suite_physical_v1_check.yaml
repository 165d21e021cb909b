# SWMPhysical-v1 against the stress suite's physical row and the nominal task (docs/model.md
# section 12.7): 32 episodes from seed 3,000,000, holds = every episode survives with steady
# RMS <= 0.5 deg
name: physical_v1_check
episodes: 32
seed: 3000000
holds_rms_deg: 0.5
defaults: {env_id: SWMPhysical-v1, episode_steps: 1000, steady_window_s: 0.5, settle_band_deg: 0.1}
scenarios:
  - {name: physical_v1_nominal, env_kwargs: {disturbance: mixed, disturbance_max: 0.2}}
  - {name: physical_v1_mismatch_30_amp_1.0, env_kwargs: {disturbance: mixed, disturbance_max: 1.0, randomize: {inertia: 0.3, friction: 0.3, curve_scale: 0.3, sensor_noise: 0.0}}}
