"""Compiled twin of :func:`swm_gym.physics.thermal.thermal_step`: one period of the coil
pairs' temperatures and their resistances R(T), for the env's step (envs.task_nb).
tests/test_iron.py checks the env's temperatures against the numpy reference.
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["heat_pairs"]


@njit(cache=True)
def heat_pairs(temp, res, cur, i2_start, th, dt):
    # thermal.thermal_step over the period for every pair (the mean of the period's first and
    # last i^2), then each pair's resistance at its new temperature. th = (capacity,
    # resistance, ambient, limit, alpha, R_20) (envs.task_arrays.thermal_array)
    C, Rth, amb, alpha, r20 = th[0], th[1], th[2], th[4], th[5]
    for j in range(temp.shape[0]):
        m2 = 0.5 * (i2_start[j] + cur[j] * cur[j])
        a = (r20 * (1.0 - 20.0 * alpha) * m2 + amb / Rth) / C
        b = (alpha * r20 * m2 - 1.0 / Rth) / C
        T = temp[j]
        T = T + (a + b * T) * math.expm1(b * dt) / b
        temp[j] = T
        res[j] = r20 * (1.0 + alpha * (T - 20.0))
