"""Rotor dynamics (eq. 8 in singularity-free form): quaternion + body angular velocity.

    q_dot = 1/2 q * [0, omega_body]
    I omega_dot + omega x I omega = tau_body - c omega,   tau_body = R^T (K(R) u + T_ext)

with I = diag(I_t, I_t, I_a) and viscous friction c = diag(c_tilt, c_tilt, c_spin) on the body
axes (RotorParams.friction_axes; docs/model.md, "Rotor dynamics").
Currents u are held constant over a control period (zero-order hold) and the period is
integrated with fixed-step RK4 in ``n_sub`` substeps; the quaternion is renormalized after
each substep. Everything is a pure function of (state, input, params), batch-first.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from swm_gym.physics.geometry import (
    quat_from_euler_xyz,
    quat_multiply,
    quat_to_euler_xyz,
    quat_to_matrix,
)
from swm_gym.physics.lagrangian import body_rate_jacobian
from swm_gym.physics.params import MAX_SUBSTEPS, SWMParams
from swm_gym.physics.torque import forward_torque, torque_matrix

__all__ = [
    "RotorState",
    "angular_momentum_stator",
    "derivatives",
    "euler_rates",
    "kinetic_energy",
    "magnetic_torque",
    "make_state",
    "rk4_step",
]


class RotorState(NamedTuple):
    """Rotor state, batch-first.

    Attributes:
        quat: rotor-to-stator unit quaternions [w, x, y, z], (B, 4).
        omega_body: angular velocity in the rotor frame [rad/s], (B, 3).
    """

    quat: np.ndarray
    omega_body: np.ndarray


def make_state(euler_xyz: np.ndarray, euler_rates_xyz: np.ndarray) -> RotorState:
    """State from XYZ Euler angles (B, 3) [rad] and their rates (B, 3) [rad/s]."""

    q1 = np.atleast_2d(np.asarray(euler_xyz, dtype=float))
    q2 = np.atleast_2d(np.asarray(euler_rates_xyz, dtype=float))
    w = np.einsum("bij,bj->bi", body_rate_jacobian(q1), q2)
    return RotorState(quat_from_euler_xyz(q1), w)


def euler_rates(state: RotorState) -> tuple[np.ndarray, np.ndarray]:
    """XYZ Euler angles (B, 3) and their rates (B, 3) of a state (rates: J(q)^-1 omega)."""

    q1 = quat_to_euler_xyz(state.quat)
    q2 = np.linalg.solve(body_rate_jacobian(q1), state.omega_body[..., None])[..., 0]
    return q1, q2


def magnetic_torque(quat: np.ndarray, u: np.ndarray, params: SWMParams) -> np.ndarray:
    """Magnetic torque on the rotor, stator frame, (B, 3) [N m]."""
    g = params.geometry
    K = torque_matrix(quat_to_matrix(quat), g.stator_axes, g.rotor_axes, params.curve)
    return forward_torque(K, u)


def derivatives(
    quat: np.ndarray,
    omega: np.ndarray,
    u: np.ndarray,
    T_ext: np.ndarray,
    params: SWMParams,
) -> tuple[np.ndarray, np.ndarray]:
    """(q_dot, omega_dot) for quaternions (B, 4), body rates (B, 3), currents (B, m_s) and
    external torque (B, 3) in the stator frame."""
    g = params.geometry
    R = quat_to_matrix(quat)
    K = torque_matrix(R, g.stator_axes, g.rotor_axes, params.curve)
    T_stator = forward_torque(K, u) + T_ext
    tau = np.einsum("bji,bj->bi", R, T_stator)  # R^T T
    I = params.rotor.inertia
    Iw = I * omega
    w_dot = (tau - np.cross(omega, Iw) - params.rotor.friction_axes * omega) / I
    zeros = np.zeros((*omega.shape[:-1], 1))
    q_dot = 0.5 * quat_multiply(quat, np.concatenate([zeros, omega], axis=-1))
    return q_dot, w_dot


def rk4_step(
    state: RotorState,
    u: np.ndarray,
    T_ext: np.ndarray,
    params: SWMParams,
    n_sub: int,
    dt: float | None = None,
) -> RotorState:
    """Advance one control period ``dt`` (default ``params.timing.control_period``) with
    ``n_sub`` RK4 substeps, currents u (B, m_s) and T_ext (B, 3) held constant."""
    dt = params.timing.control_period if dt is None else dt
    h = dt / n_sub
    q, w = state.quat, state.omega_body
    for _ in range(n_sub):
        k1q, k1w = derivatives(q, w, u, T_ext, params)
        k2q, k2w = derivatives(q + 0.5 * h * k1q, w + 0.5 * h * k1w, u, T_ext, params)
        k3q, k3w = derivatives(q + 0.5 * h * k2q, w + 0.5 * h * k2w, u, T_ext, params)
        k4q, k4w = derivatives(q + h * k3q, w + h * k3w, u, T_ext, params)
        q = q + (h / 6) * (k1q + 2 * k2q + 2 * k3q + k4q)
        w = w + (h / 6) * (k1w + 2 * k2w + 2 * k3w + k4w)
        q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return RotorState(q, w)


# RK4's stability limits are 2.79 (real axis) and 2 sqrt(2) = 2.83 (imaginary axis) in h*lambda;
# the substep rule keeps h*lambda below this for bounds of the damping and stiffness rates
RK4_MARGIN = 2.5
# the coil currents are integrated with h * (fastest electrical rate) <= this: RK4's local error
# on the current loop's mode is then ~(0.5)^5/120 = 2.6e-4 of a step's change, and the
# switching transients keep their shape (docs/model.md, "Coil electrical dynamics")
ELECTRICAL_MARGIN = 0.5


def stiffness_rate_bound(params: SWMParams, curve_scale: float = 1.0) -> float:
    """An upper bound [rad/s] of the magnetic oscillation rate sqrt(k/I_min) over all poses
    and admissible currents: |dT/dtheta| <= m_s m_r u_sat max(|f'| + |f/sin phi|) (each pole
    pair's torque f(phi) e changes with the angle through f and through its axis e)."""
    phi = np.linspace(1e-4, np.pi / 2, 4001)
    f = params.curve.f(phi)
    df = np.gradient(f, phi)
    per_pair = float(np.max(np.abs(df)) + np.max(np.abs(f) / np.sin(phi)))
    g = params.geometry
    k = g.m_s * g.m_r * params.coils.u_sat * per_pair * curve_scale
    return float(np.sqrt(k / min(params.rotor.I_t, params.rotor.I_a)))


def substeps_for(
    params: SWMParams,
    spin_rate: float,
    inertia_scale: float = 1.0,
    friction_scale: float = 1.0,
    curve_scale: float = 1.0,
    coil_dynamics: bool = False,
    fidelity: str = "default",
) -> int:
    """RK4 substeps per control period for ``params`` at ``spin_rate`` [rad/s]: the timing's
    rule (Timing.substeps: the base substep, the pole passing at high spin), raised where the
    viscous rate c/I or the magnetic oscillation rate would leave RK4's stability region
    (h lambda <= RK4_MARGIN), for plants scaled by the given factors (domain randomization's
    extremes), and with ``coil_dynamics`` where the fastest electrical rate would exceed
    ELECTRICAL_MARGIN (accuracy, not only stability: the current is the torque).
    ``fidelity="fast"`` halves the mechanical rule (rounded up; the electrical bound stays):
    the opt-in fast mode. The stability bound is a bound with a margin (RK4_MARGIN on the
    magnetic rate's upper bound), so half of it still integrates the plants we measured
    stably; docs/model.md §8 states the measured error.
    ValueError if that needs more than MAX_SUBSTEPS."""
    tm = params.timing
    n = tm.substeps(spin_rate)
    inertia = params.rotor.inertia * inertia_scale
    damp = float(np.max(params.rotor.friction_axes * friction_scale / inertia))
    i_min = float(np.min(inertia))
    osc = stiffness_rate_bound(params, curve_scale) / np.sqrt(inertia_scale)
    need = int(np.ceil(tm.control_period * max(damp, osc) / RK4_MARGIN - 1e-9))
    n = max(n, need)
    if fidelity == "fast":
        n = -(-n // 2)
    if coil_dynamics:
        el = params.electrical.fastest_rate
        n = max(n, int(np.ceil(tm.control_period * el / ELECTRICAL_MARGIN - 1e-9)))
    if n > MAX_SUBSTEPS:
        raise ValueError(
            f"friction {np.max(params.rotor.friction_axes) * friction_scale:g} N m s/rad with "
            f"inertia {i_min:g} kg m^2 (viscous rate {damp:.3g} 1/s, magnetic rate bound {osc:.3g} "
            f"rad/s) needs {n} RK4 substeps per {tm.control_period:g} s control period, more "
            f"than {MAX_SUBSTEPS}: the integration would be unstable or too slow"
        )
    return n


def kinetic_energy(state: RotorState, params: SWMParams) -> np.ndarray:
    """1/2 omega^T I omega, (B,) [J]."""
    return 0.5 * np.sum(params.rotor.inertia * state.omega_body**2, axis=-1)


def angular_momentum_stator(state: RotorState, params: SWMParams) -> np.ndarray:
    """L = R I omega in the stator frame, (B, 3) [N m s]."""
    return np.einsum(
        "bij,bj->bi", quat_to_matrix(state.quat), params.rotor.inertia * state.omega_body
    )
