# Random external torques (the env's "mixed" disturbances, bound 0.05 N m) and random targets
# within +-5 deg: the benchmark scenario for classical controllers and RL agents alike.
name: random_torques
env_id: SWM-v0
env_kwargs: {disturbance: mixed, disturbance_max: 0.05}
episode_steps: 2000
steady_window_s: 1.0
settle_band_deg: 0.1
