# The stress suite (docs/benchmark.md, "The stress suite"): what "holds" means. A policy holds
# it when every episode of every scenario survives with its steady RMS error <= 0.5 deg
# (holds_rms_deg; experiments.holds). 32 episodes per scenario from seed 3,000,000, which no
# training or tuning uses (tuning: seeds 0..; the standard suite: 2,000,000..). Each kind the
# controllers must survive: large and sinusoidal torques with plant error, +-50 % curve and
# inertia error and its four corners, 2-3 periods of latency, +-17 deg target steps, 0.1-0.2
# deg sensor noise, the physical plant with plant error and 1 N m. The plant errors are
# unknown to the controllers (plant_scale and randomize change the true plant only).
name: stress
episodes: 32
seed: 3000000
holds_rms_deg: 0.5
margins_scenario: nominal
defaults: {env_id: SWM-v1, episode_steps: 1000, steady_window_s: 0.5, settle_band_deg: 0.1}
scenarios:
  # the nominal task (SWM-v1's defaults: mixed random torques of bound 0.2 N m, 1 ms); the
  # margins' scenario
  - {name: nominal, env_kwargs: {disturbance: mixed, disturbance_max: 0.2}}
  - {name: amp_1.0, env_kwargs: {disturbance: mixed, disturbance_max: 1.0}}
  - {name: sine_2-60hz_0.5_mismatch_30, env_kwargs: {disturbance: sinusoid, disturbance_max: 0.5, disturbance_freq_hz: [2.0, 60.0], randomize: {inertia: 0.3, friction: 0.3, curve_scale: 0.3, sensor_noise: 0.0}}}
  - {name: amp_1.0_mismatch_30, env_kwargs: {disturbance: mixed, disturbance_max: 1.0, randomize: {inertia: 0.3, friction: 0.3, curve_scale: 0.3, sensor_noise: 0.0}}}
  - {name: mismatch_50, env_kwargs: {disturbance: mixed, disturbance_max: 0.2, randomize: {inertia: 0.5, friction: 0.5, curve_scale: 0.5, sensor_noise: 0.0}}}
  - {name: corner_inertia0.5_curve1.5, env_kwargs: {disturbance: mixed, disturbance_max: 0.2, plant_scale: {inertia: 0.5, curve_scale: 1.5}}}
  - {name: corner_inertia1.5_curve0.5, env_kwargs: {disturbance: mixed, disturbance_max: 0.2, plant_scale: {inertia: 1.5, curve_scale: 0.5}}}
  - {name: corner_inertia0.5_curve0.5, env_kwargs: {disturbance: mixed, disturbance_max: 0.2, plant_scale: {inertia: 0.5, curve_scale: 0.5}}}
  - {name: corner_inertia1.5_curve1.5, env_kwargs: {disturbance: mixed, disturbance_max: 0.2, plant_scale: {inertia: 1.5, curve_scale: 1.5}}}
  - {name: latency_2, env_kwargs: {actuation_delay: 2.0, disturbance: mixed, disturbance_max: 0.2}}
  - {name: latency_3, env_kwargs: {actuation_delay: 2.0, sensing_delay: 1, disturbance: mixed, disturbance_max: 0.2}}
  - {name: steps_17deg, env_kwargs: {target_max_deg: 17.0, init_tilt_deg: 0.0, disturbance: mixed, disturbance_max: 0.2}}
  - {name: sensor_noise_0.1deg, env_kwargs: {sensor_noise_deg: 0.1, disturbance: mixed, disturbance_max: 0.2}}
  - {name: sensor_noise_0.2deg, env_kwargs: {sensor_noise_deg: 0.2, disturbance: mixed, disturbance_max: 0.2}}
  # the physical plant (docs/model.md "The physical plant") with v1's sensors and latency rule
  - {name: physical_mismatch_30_amp_1.0, env_id: SWMPhysical-v0, env_kwargs: {sensor_model: measured, rng_streams: independent, latency_rule: inclination_only, disturbance: mixed, disturbance_max: 1.0, randomize: {inertia: 0.3, friction: 0.3, curve_scale: 0.3, sensor_noise: 0.0}}}
