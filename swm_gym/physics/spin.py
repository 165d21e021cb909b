"""Open-loop spin runs: the switching controller alone, from rest at the row-1 detent.

Used by the spin-map script (scripts/spin_map.py), the demo and the tests, so that all of
them measure "held / lost" the same way. Integrates with the compiled kernel
(swm_gym.physics.dynamics_nb, checked against the numpy reference in tests/test_kernel.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from swm_gym.physics.dynamics import make_state, substeps_for
from swm_gym.physics.dynamics_nb import rk4_period
from swm_gym.physics.electrical_nb import electrical_params_array, rk4_period_electrical
from swm_gym.physics.geometry import quat_to_euler_xyz, rot_z
from swm_gym.physics.params import SWMParams
from swm_gym.physics.switching import row_detent_angles, spin_currents, symmetry
from swm_gym.physics.torque import torque_matrix
from swm_gym.physics.torque_nb import kernel_params

__all__ = ["SpinRun", "max_spin_torque", "run_open_loop_spin"]


@dataclass(frozen=True)
class SpinRun:
    """Outcome of :func:`run_open_loop_spin` for B rotors.

    The evaluation window is the last ``window`` seconds; ``held`` means in step (mean
    rate within 1 %) with the tilt below 0.5 deg throughout the window.

    Attributes:
        t: sample times (N,) [s].
        tilt_deg: shaft tilt from Z, (N, B) [deg].
        gamma: unwrapped spin angle, (N, B) [rad].
        target_rate: commanded steady spin, (B,) [rad/s].
        mean_rate: least-squares spin rate over the evaluation window, (B,) [rad/s].
        max_tilt_deg: largest tilt in the window, (B,) [deg].
        held: (B,) bool, see above.
        n_sub: RK4 substeps per control period used.
    """

    t: np.ndarray
    tilt_deg: np.ndarray
    gamma: np.ndarray
    target_rate: np.ndarray
    mean_rate: np.ndarray
    max_tilt_deg: np.ndarray
    held: np.ndarray
    n_sub: int


def run_open_loop_spin(
    params: SWMParams,
    levels: np.ndarray,
    switch_intervals: np.ndarray,
    duration: float,
    window: float = 1.0,
    fine_start: bool = True,
    n_sub: int | None = None,
    initial_tilt: float = math.radians(0.2),
    coil_dynamics: bool = False,
) -> SpinRun:
    """Spin B rotors from rest with the switching controller alone (no inclination current,
    no external torque) and measure whether each level is held.

    Args:
        params: parameters (``timing.ramp_time`` is the start-up ramp).
        levels: spin levels n, (B,).
        switch_intervals: switching intervals dt_s, (B,) [s], multiples of the control period.
        duration: simulated time [s]; the evaluation window is its last ``window`` seconds.
        window: length of the evaluation window [s].
        fine_start: step the ramp one row at a time (see switching.spin_currents).
        n_sub: RK4 substeps per period (default: the substep rule at the fastest target).
        initial_tilt: initial alpha [rad], a perturbation that reveals a tilt-unstable spin
            (at exactly zero tilt the symmetric layout exerts no tilt torque at all).
        coil_dynamics: drive the coils through the coil model (params.electrical: R, L,
            back-EMF, the supply limit and the current loop) with the switching currents as
            references; ``n_sub`` then also resolves the electrical rates.
    """
    g = params.geometry
    sym = symmetry(g)
    levels = np.asarray(levels)
    dts = np.asarray(switch_intervals, dtype=float)
    B = len(levels)
    target = levels * sym.psi_min / dts
    dt = params.timing.control_period
    if n_sub is None:
        n_sub = (
            substeps_for(params, float(np.max(target)), coil_dynamics=True)
            if coil_dynamics
            else params.timing.substeps(float(np.max(target)))
        )
    gam0 = row_detent_angles(g)[0]
    state = make_state(np.tile([initial_tilt, 0.0, gam0], (B, 1)), np.zeros((B, 3)))
    N = round(duration / dt)
    tilt = np.empty((N + 1, B))
    gam = np.empty((N + 1, B))
    zeros = np.zeros((B, 3))
    kp = kernel_params(params)
    q, om = state.quat.copy(), state.omega_body.copy()
    inertia = np.tile(params.rotor.inertia, (B, 1))
    fr = np.tile(params.rotor.friction_axes, (B, 1))
    scale = np.ones(B)
    el = electrical_params_array(params)
    cur = cz = None
    for k in range(N + 1):
        gam[k] = quat_to_euler_xyz(q)[:, 2]
        tilt[k] = _tilt_deg(q)
        if k == N:
            break
        u, _ = spin_currents(
            np.full(B, k * dt),
            levels,
            dts,
            params.timing.ramp_time,
            g,
            params.coils.u_spin,
            fine_start,
        )
        if coil_dynamics:
            if cur is None:  # the coils start in the steady state of the hold currents
                cur = u.copy()
                cz = params.electrical.resistance * cur
            rk4_period_electrical(q, om, cur, cz, u, zeros, inertia, fr, scale, kp, el, n_sub, dt)
        else:
            rk4_period(q, om, u, zeros, inertia, fr, scale, kp, n_sub, dt)
    t = np.arange(N + 1) * dt
    gam = np.unwrap(gam, axis=0)
    win = t >= duration - window
    tw = t[win] - t[win].mean()
    mean_rate = (tw @ (gam[win] - gam[win].mean(0))) / (tw @ tw)
    max_tilt = tilt[win].max(axis=0)
    ok_rate = np.abs(mean_rate - target) <= 0.01 * np.abs(target)
    held = ok_rate & (max_tilt < 0.5) & np.all(np.isfinite(gam), axis=0)
    return SpinRun(t, tilt, gam, target, mean_rate, max_tilt, held, n_sub)


def _tilt_deg(quat: np.ndarray) -> np.ndarray:
    # angle between the shaft R e_z and Z: cos = R22 = 1 - 2 (x^2 + y^2)
    c = 1.0 - 2.0 * (quat[:, 1] ** 2 + quat[:, 2] ** 2)
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def max_spin_torque(params: SWMParams, samples: int = 721) -> float:
    """Largest spin torque |T_Z| [N m] any currents within +-u_sat can produce at zero tilt,
    maximized over the spin angle: max_gamma sum_j |K_Zj(Rz(gamma))| u_sat. A steady spin
    whose viscous drag c |omega| exceeds it cannot be held by any current law."""

    g = params.geometry
    gam = np.linspace(0.0, g.delta_r * 2, samples)
    K = torque_matrix(rot_z(gam), g.stator_axes, g.rotor_axes, params.curve)
    return float(np.max(np.sum(np.abs(K[:, 2, :]), axis=1)) * params.coils.u_sat)
