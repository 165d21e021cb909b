# The physical suite (docs/benchmark.md, "The physical suite"): the physical rows of the
# standard and stress suites on SWMPhysical-v1 (docs/model.md section 12: iron cores with their
# cogging, iron losses, coil heating, a 10 mA current sensor, v1's sensors and latency rule).
# The standard and stress suites keep their rows on SWMPhysical-v0, so that their standing
# leaderboards stay comparable. 32 episodes per scenario from seed 3,000,000 (the stress
# suite's: no training or tuning uses them); holds as in the stress suite: every episode
# survives with its steady RMS error <= 0.5 deg.
name: physical
episodes: 32
seed: 3000000
holds_rms_deg: 0.5
defaults: {env_id: SWMPhysical-v1, episode_steps: 1000, steady_window_s: 0.5, settle_band_deg: 0.1}
scenarios:
  # the standard suite's physical rows but physical_ideal_currents (v1's iron terms live in the
  # coil model: SWMPhysical-v1 refuses coil_dynamics=False)
  - {name: physical_v1_amp_0.2, env_kwargs: {disturbance: mixed, disturbance_max: 0.2}}
  - {name: physical_v1_latency, env_kwargs: {actuation_delay: 1.0, sensing_delay: 1, encoder_resolution_deg: 0.01, disturbance: mixed, disturbance_max: 0.2}}
  - {name: physical_v1_375rpm, env_kwargs: {spin_level: 2, switch_interval: 0.008, disturbance: mixed, disturbance_max: 0.2}}
  # the stress suite's physical row: 1 N m with 30 % plant error unknown to the controllers
  - {name: physical_v1_mismatch_30_amp_1.0, env_kwargs: {disturbance: mixed, disturbance_max: 1.0, randomize: {inertia: 0.3, friction: 0.3, curve_scale: 0.3, sensor_noise: 0.0}}}
