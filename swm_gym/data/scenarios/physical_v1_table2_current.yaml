# The thermal scenario of SWMPhysical-v1 (docs/model.md, "Coil heating"): the physical plant
# driven at Table 2's 4 A (params physical_v1_table2: u_sat = u_spin = 4 A, 16x the copper
# loss of 1 A), 30 s episodes. The coils pass the class F limit (155 C) within seconds and the
# episode ends with termination "over_temperature"; info["coil_temperature_rise_k"] shows the
# rise. At the nominal 1 A the same limit takes minutes (docs/model.md).
name: physical_v1_table2_current
env_id: SWMPhysical-v1
env_kwargs: {params: physical_v1_table2, disturbance: mixed, disturbance_max: 0.05}
episode_steps: 30000
steady_window_s: 1.0
settle_band_deg: 0.1
