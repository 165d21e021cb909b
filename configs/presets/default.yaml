# The default preset, spelled out (swm_gym.params.default()). Units: SI; angles under
# geometry may be given in degrees with a _deg suffix. Unknown keys are errors.
preset: default
geometry: {m_r: 8, m_s: 10, phi_r_deg: 20.0, phi_s_deg: 26.0}
rotor: {I_a: 6.0576e-5, I_t: 3.8628e-5, friction: 2.0e-2, radius: 0.0762}
coils: {u_sat: 1.0, u_spin: 1.0}
curve: {kind: calibrated, peak_deg: 10.0, deflection_deg: 0.24}
timing: {control_period: 1.0e-3, substep: 2.5e-4, switch_interval: 8.0e-3, ramp_time: 1.0}
