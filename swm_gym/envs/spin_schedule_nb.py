"""Compiled twin of :mod:`swm_gym.envs.spin_schedule`: the switching row (:func:`row_at`) and the
commanded spin angle and rate (:func:`commanded_at`) of env b at tick k, from the task's
consts and state (envs.task_arrays: the ramp's rows, the steady tick, the start of the spin).
Building blocks of the task step (physics.binding, "Compile time"); tests/test_env.py checks
the schedule against switching.spin_currents."""

from __future__ import annotations

from numba import njit

__all__ = ["commanded_at", "row_at"]


@njit(cache=True)
def row_at(c, st, b, k):
    # switching row at tick k: row 1 before the ramp, the ramp's rows, then n rows per dt_s
    # (switching.spin_currents; a warm start has k_spin = k_steady = 0)
    if k >= st.k_steady[b]:
        return (st.row0[b] + c.level * ((k - st.k_steady[b]) // c.sps)) % c.rows.shape[0]
    if k < st.k_spin[b]:
        return 0
    return c.ramp_rows[k - st.k_spin[b]]


@njit(cache=True)
def commanded_at(c, st, b, k):
    # (commanded spin angle since gamma_start, commanded spin rate) at tick k
    # (switching.commanded_angle of the start-up ramp)
    ks, kq = st.k_spin[b], st.k_steady[b]
    if k >= kq:
        base = 0.0
        if kq > ks:
            base = c.spin_cmd * ((kq - ks) * c.dt - 0.5 * c.ramp_time)
        return base + c.spin_cmd * ((k - kq) * c.dt), c.spin_cmd
    ts = (k - ks) * c.dt
    if ts < 0.0:
        return 0.0, 0.0
    if ts < c.ramp_time:
        return c.spin_cmd * ts * ts / (2.0 * c.ramp_time), c.spin_cmd * ts / c.ramp_time
    return c.spin_cmd * (ts - 0.5 * c.ramp_time), c.spin_cmd
