# random_torques on SWM-v1 (its sensor model: every observation measured, noisy and
# quantized; the spin currents never delayed): the same disturbances (mixed, bound 0.05 N m)
# and targets within +-5 deg. The tutorial agent's scenario (docs/notebooks/03_train_ppo).
name: random_torques_v1
env_id: SWM-v1
env_kwargs: {disturbance: mixed, disturbance_max: 0.05}
episode_steps: 2000
steady_window_s: 1.0
settle_band_deg: 0.1
