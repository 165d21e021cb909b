# The paper's Fig. 9 / Table 8 case: hold alpha = 5 deg, beta = 0 at 187.5 rpm under a
# constant external torque of 0.05 N m about stator X, applied from the start.
name: paper_fig9
env_id: SWM-v0
env_kwargs: {target_deg: [5.0, 0.0], disturbance: null, init_tilt_deg: 0.0}
external_torque: [0.05, 0.0, 0.0]
episode_steps: 2000
steady_window_s: 1.0
settle_band_deg: 0.1
