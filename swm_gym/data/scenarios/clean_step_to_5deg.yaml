# Clean plant: from zero tilt (spinning) to alpha = 5 deg, beta = 0 (the paper's Fig. 8 target).
name: clean_step_to_5deg
env_id: SWM-v0
env_kwargs: {target_deg: [5.0, 0.0], disturbance: null, init_tilt_deg: 0.0}
episode_steps: 2000
steady_window_s: 1.0
settle_band_deg: 0.1
