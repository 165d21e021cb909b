"""Coil electrical dynamics (numpy reference): the rotor of swm_gym.physics.dynamics driven
through coils with resistance, inductance, back-EMF and a voltage-limited driver.

Per EM pair j (docs/model.md, "Coil electrical dynamics"; parameters: params.ElectricalParams):

    L di_j/dt = V_j - R i_j - e_j,      e_j = K_j(R) . omega_s,      |V_j| <= V_s

where omega_s = R omega_body is the rotor's angular velocity in the stator frame. The back-EMF
follows from energy conservation: pair j's torque K_j i_j does the mechanical work
i_j K_j . omega_s, so the coupling takes the power e_j i_j from the circuit (the torque model
is conservative, T = -dU/dtheta with U = -sum_j i_j Phi_j(R), Phi_j the PM flux linkage of pair
j, so e_j = dPhi_j/dt). L is constant (no saturation, no position dependence), so the field
energy is 1/2 L i^2 and

    sum_j V_j i_j = sum_j R i_j^2 + d/dt sum_j 1/2 L i_j^2 + (T_mag . omega_s)

with T_mag . omega_s = d/dt(1/2 omega^T I omega) + omega^T C omega - T_ext . omega_s
(tests/test_electrical.py checks this balance along integrated trajectories).

Drive: ``cmd`` is either a current reference (the analog PI current loop of the driver,
V_cmd = L w_c (i_ref - i) + z, dz/dt = R w_c (i_ref - i) + w_c (V - V_cmd), V = clip(V_cmd);
the gains cancel the coil's pole, so unsaturated and without back-EMF the closed loop is
w_c / (s + w_c)) or, with ``voltage_mode``, the terminal voltages themselves (clipped).
The augmented state (quat, omega, i, z) is integrated with the same fixed-step RK4 as the
rotor alone, the command held over the control period.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from swm_gym.physics import dynamics, iron
from swm_gym.physics.geometry import quat_to_matrix
from swm_gym.physics.params import SWMParams
from swm_gym.physics.torque import torque_matrix

__all__ = ["ElectricalState", "derivatives", "drive_voltage", "rk4_step"]


class ElectricalState(NamedTuple):
    """quat (B, 4), omega_body (B, 3) [rad/s], current (B, m_s) [A], integrator z (B, m_s)
    [V] of the current loop."""

    quat: np.ndarray
    omega_body: np.ndarray
    current: np.ndarray
    integrator: np.ndarray


def drive_voltage(i, z, cmd, params: SWMParams, voltage_mode: bool = False):
    """(V, V_cmd): the driver's terminal voltage (clipped to the supply) and its unclipped
    command, (B, m_s) each."""
    ep = params.electrical
    if voltage_mode:
        v_cmd = np.asarray(cmd, dtype=float)
    else:
        v_cmd = ep.inductance * ep.omega_c * (cmd - i) + z
    return np.clip(v_cmd, -ep.supply_voltage, ep.supply_voltage), v_cmd


def derivatives(s: ElectricalState, cmd, T_ext, params: SWMParams, voltage_mode: bool = False):
    """Time derivatives of the augmented state and the powers (B, 4): electrical input
    sum V i, copper loss sum R i^2, friction and iron loss omega^T C omega - tau_iron .
    omega, external power T_ext . omega_s [W]. With PM-iron cogging the rotor also has the
    potential energy physics.iron.cogging_energy."""
    ep = params.electrical
    g = params.geometry
    R = quat_to_matrix(s.quat)
    K = torque_matrix(R, g.stator_axes, g.rotor_axes, params.curve)  # (B, 3, m_s)
    w_s = np.einsum("bij,bj->bi", R, s.omega_body)
    e = np.einsum("bij,bi->bj", K, w_s)  # back-EMF (B, m_s)
    V, v_cmd = drive_voltage(s.current, s.integrator, cmd, params, voltage_mode)
    di = (V - ep.resistance * s.current - e) / ep.inductance
    if voltage_mode:
        dz = np.zeros_like(s.integrator)
    else:
        dz = ep.resistance * ep.omega_c * (cmd - s.current) + ep.omega_c * (V - v_cmd)
    # the rotor under the coil currents: the rigid-body model of physics.dynamics, with the
    # iron terms (physics.iron: cogging, iron-loss drag) where the plant has them
    c = params.rotor.friction_axes
    w = s.omega_body
    loss = np.sum(c * w * w, axis=1)
    T_all = T_ext
    if params.iron.active:
        drag = iron.iron_drag(w, params)  # body frame
        T_all = T_ext + iron.cogging_torque(R, params) + np.einsum("bij,bj->bi", R, drag)
        loss = loss - np.sum(drag * w, axis=1)
    dq, dw = dynamics.derivatives(s.quat, s.omega_body, s.current, T_all, params)
    powers = np.stack(
        [
            np.sum(V * s.current, axis=1),
            ep.resistance * np.sum(s.current**2, axis=1),
            loss,
            np.sum(T_ext * w_s, axis=1),
        ],
        axis=1,
    )
    return ElectricalState(dq, dw, di, dz), powers


def rk4_step(
    s: ElectricalState,
    cmd: np.ndarray,
    T_ext: np.ndarray,
    params: SWMParams,
    n_sub: int,
    dt: float | None = None,
    voltage_mode: bool = False,
) -> tuple[ElectricalState, np.ndarray]:
    """Advance one control period ``dt`` with ``n_sub`` RK4 substeps, the command (current
    references, or voltages with ``voltage_mode``) (B, m_s) and T_ext (B, 3) held.

    Returns the new state and the energies (B, 4) [J] over the period: electrical input,
    copper loss, friction loss, external work (the powers of :func:`derivatives`, integrated
    by the same RK4)."""
    dt = params.timing.control_period if dt is None else dt
    h = dt / n_sub
    energy = np.zeros((s.quat.shape[0], 4))

    def add(a: ElectricalState, d: ElectricalState, f: float) -> ElectricalState:
        return ElectricalState(*(x + f * y for x, y in zip(a, d, strict=True)))

    for _ in range(n_sub):
        k1, p1 = derivatives(s, cmd, T_ext, params, voltage_mode)
        k2, p2 = derivatives(add(s, k1, 0.5 * h), cmd, T_ext, params, voltage_mode)
        k3, p3 = derivatives(add(s, k2, 0.5 * h), cmd, T_ext, params, voltage_mode)
        k4, p4 = derivatives(add(s, k3, h), cmd, T_ext, params, voltage_mode)
        new = [
            x + (h / 6) * (a + 2 * b + 2 * c + d)
            for x, a, b, c, d in zip(s, k1, k2, k3, k4, strict=True)
        ]
        new[0] = new[0] / np.linalg.norm(new[0], axis=-1, keepdims=True)
        s = ElectricalState(*new)
        energy += (h / 6) * (p1 + 2 * p2 + 2 * p3 + p4)
    return s, energy
