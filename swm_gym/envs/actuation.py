"""From an action to the coil commands (the numpy reference of the task step's actuation).

A step maps the clipped action a to one command per coil (docs/envs.md, "Actions"):

- ``action_mode="voltage"``: the terminal voltages V_s * a;
- ``action_mode="torque"``: the inclination torque T_d = torque_scale * (a0, a1, 0)
  (:func:`torque_from_action`) is allocated on top of the switching row's spin currents
  u_spin, as increments du in [-u_sat - u_spin, u_sat - u_spin]
  (``torque.inverse_torque``: the exact bounded allocation, or the redistributed inverse),
  at the true pose (the nominal curve) or at the sensed one, and u = clip(u_spin + du);
- ``action_mode="current"``: u = clip(u_spin * (1 + 2 a E)), E the push-pull expansion of the
  action's entries onto the coils.

:func:`command_currents` is that mapping for a batch, given K; the compiled step
(envs.task_nb, written into the step: as a function of its own it cost the step about
0.3 us per env, CHANGELOG.md) transcribes it; tests/test_actuation.py checks the two.
"""

from __future__ import annotations

import numpy as np

from swm_gym.physics.torque import inverse_torque

__all__ = ["action_from_torque", "command_currents", "torque_from_action"]


def torque_from_action(actions: np.ndarray, torque_scale: float) -> np.ndarray:
    """The inclination torque request (B, 3) [N m] of torque-mode actions (B, 2):
    T_d = torque_scale * (a0, a1, 0), actions clipped to [-1, 1] as the env does."""
    a = np.clip(np.asarray(actions, dtype=float), -1.0, 1.0)
    T = np.zeros((a.shape[0], 3))
    T[:, :2] = torque_scale * a
    return T


def action_from_torque(T: np.ndarray, torque_scale: float) -> np.ndarray:
    """The torque-mode actions (B, 2) that request the inclination torque T (B, 3) [N m]
    (its X, Y parts; clipped to [-1, 1], so a request beyond +-torque_scale saturates)."""
    return np.clip(np.asarray(T, dtype=float)[:, :2] / torque_scale, -1.0, 1.0)


def command_currents(
    action_mode: str,
    actions: np.ndarray,
    spin_currents: np.ndarray,
    u_sat: float,
    *,
    K: np.ndarray | None = None,
    torque_scale: float = 1.0,
    allocator: str = "exact",
    expand: np.ndarray | None = None,
    supply_voltage: float = 0.0,
) -> np.ndarray:
    """The commands (B, m_s) of actions (B, n_act) on spin currents (B, m_s) [A]: currents
    [A], or voltages [V] in the voltage mode. Torque mode: K (B, 3, m_s) the torque matrix
    the driver allocates with. Current mode: ``expand`` (n_act, m_s)."""
    a = np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0)
    u_spin = np.asarray(spin_currents, dtype=np.float64)
    if action_mode == "voltage":
        return supply_voltage * a
    if action_mode == "current":
        if expand is None:
            raise ValueError("the current mode needs the expansion matrix")
        return np.clip(u_spin * (1.0 + 2.0 * (a @ expand)), -u_sat, u_sat)
    if action_mode != "torque":
        raise ValueError(f"unknown action_mode {action_mode!r}")
    if K is None:
        raise ValueError("the torque mode needs the torque matrix K")
    T = torque_from_action(a, torque_scale)
    method = "exact" if allocator == "exact" else "redistribute"
    res = inverse_torque(K, T, -u_sat - u_spin, u_sat - u_spin, method=method)
    return np.clip(u_spin + res.u, -u_sat, u_sat)
