"""Compiled twin of :mod:`swm_gym.control.scheduled`: one axis of the rate- and
acceleration-limited reference shaper (``scheduled.Shaper.step``), an ``inline="always"``
building block of the PD and LQR kernels. tests/test_controllers_compiled.py checks it
against the reference.
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, inline="always")
def sign(x):
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@njit(cache=True, inline="always")
def shaper_step(r, rd, target, dt, v_max, a_max):
    """scheduled.Shaper.step for one axis: the rate- and acceleration-limited reference."""
    e = target - r
    adt = a_max * dt
    v_brake = adt * (math.sqrt(0.25 + 2.0 * abs(e) / (adt * dt)) - 0.5)
    v_des = sign(e) * min(v_max, v_brake)
    rd_new = rd + min(max(v_des - rd, -adt), adt)
    r_new = r + rd_new * dt
    if sign(target - r_new) != sign(e) or abs(e) < 1e-12:  # never past the target
        return target, 0.0
    return r_new, rd_new
