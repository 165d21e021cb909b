# The standard benchmark suite (docs/benchmark.md): scenarios that stress disturbance rejection
# along every axis the issue names. Each entry is a scenario (experiments.scenarios.Scenario);
# `defaults` apply to every entry. 1 s episodes, steady window the last 0.5 s.
name: standard
defaults: {env_id: SWM-v1, episode_steps: 1000, steady_window_s: 0.5, settle_band_deg: 0.1}
scenarios:
  - {name: amp_0.05, env_kwargs: {disturbance: mixed, disturbance_max: 0.05}}
  - {name: amp_0.2, env_kwargs: {disturbance: mixed, disturbance_max: 0.2}}
  - {name: amp_0.5, env_kwargs: {disturbance: mixed, disturbance_max: 0.5}}
  - {name: steps_0.5, env_kwargs: {disturbance: step, disturbance_max: 0.5}}
  - {name: ou_0.5, env_kwargs: {disturbance: ou, disturbance_max: 0.5}}
  - {name: sine_2-20hz_0.5, env_kwargs: {disturbance: sinusoid, disturbance_max: 0.5, disturbance_freq_hz: [2.0, 20.0]}}
  - {name: sine_60-120hz_0.5, env_kwargs: {disturbance: sinusoid, disturbance_max: 0.5, disturbance_freq_hz: [60.0, 120.0]}}
  - {name: spin_93.75rpm, env_kwargs: {spin_level: 1, switch_interval: 0.016, disturbance: mixed, disturbance_max: 0.2}}
  - {name: spin_375rpm, env_kwargs: {spin_level: 2, switch_interval: 0.008, disturbance: mixed, disturbance_max: 0.2}}
  - {name: mismatch_10, env_kwargs: {disturbance: mixed, disturbance_max: 0.2, randomize: {inertia: 0.1, friction: 0.1, curve_scale: 0.1, sensor_noise: 0.0}}}
  - {name: mismatch_30, env_kwargs: {disturbance: mixed, disturbance_max: 0.2, randomize: {inertia: 0.3, friction: 0.3, curve_scale: 0.3, sensor_noise: 0.0}}}
  - {name: targets_15deg, env_kwargs: {target_max_deg: 15.0, disturbance: mixed, disturbance_max: 0.2}}
  - {name: step_0-18deg, env_kwargs: {target_deg: [18.0, 0.0], init_tilt_deg: 0.0, disturbance: null}}
  - {name: control_0.25ms, episode_steps: 4000, env_kwargs: {control_period: 0.00025, disturbance: mixed, disturbance_max: 0.2}}
  - {name: sensor_noise_0.05deg, env_kwargs: {sensor_noise_deg: 0.05, disturbance: mixed, disturbance_max: 0.2}}
  # the physical plant (SWMPhysical-v0: inertia from the build, split friction, iron-core curve,
  # coil model with back-EMF and a 48 V supply; docs/model.md "The physical plant")
  - {name: physical_amp_0.2, env_id: SWMPhysical-v0, env_kwargs: {disturbance: mixed, disturbance_max: 0.2}}
  - {name: physical_ideal_currents, env_id: SWMPhysical-v0, env_kwargs: {coil_dynamics: false, disturbance: mixed, disturbance_max: 0.2}}
  - {name: physical_latency, env_id: SWMPhysical-v0, env_kwargs: {actuation_delay: 1.0, sensing_delay: 1, encoder_resolution_deg: 0.01, disturbance: mixed, disturbance_max: 0.2}}
  - {name: physical_375rpm, env_id: SWMPhysical-v0, env_kwargs: {spin_level: 2, switch_interval: 0.008, disturbance: mixed, disturbance_max: 0.2}}
