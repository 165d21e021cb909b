"""Compiled twin of :mod:`swm_gym.envs.task_arrays`: the task step's scratch arrays
(:func:`task_scratch`, a TaskScratch as envs.task_arrays declares it) built inside compiled
code for envs.task_nb: one allocation of floats, viewed."""

from __future__ import annotations

import numpy as np
from numba import njit

from swm_gym.envs.layout_nb import N_SIGNALS
from swm_gym.envs.task_arrays import TaskScratch

__all__ = ["task_scratch"]


@njit(cache=True, inline="always")
def _take(fb, o, n0, n1):
    # an (n0, n1) view of fb at offset o (the scratch of _task_chunk is one allocation)
    return fb[o : o + n0 * n1].reshape((n0, n1)), o + n0 * n1


@njit(cache=True)
def task_scratch(m_s, m_r, n_act, nobs):
    """The scratch arrays of the task step (a TaskScratch: envs.task_arrays names them): the
    float ones are views into one allocation (``floats``; 20 separate ones cost ~0.4 us per
    call), which _task_rows zeroes before its envs (so it is not zeroed here)."""
    fb = np.empty(
        9 + m_r * (3 + m_s) + 3 * m_s + 9 + 6 * (7 + 2 * m_s) + 3 + 3 + n_act + 2 + 3 + m_s
        + 3 + N_SIGNALS + 3 * m_s + nobs + 5 * m_s + 48 + 3 * m_s + 6 + m_s + 3 * m_s
    )  # fmt: skip
    o = 0
    R, o = _take(fb, o, 3, 3)
    r, o = _take(fb, o, m_r, 3 + m_s)
    K, o = _take(fb, o, 3, m_s)
    A, o = _take(fb, o, 3, 3)
    buf, o = _take(fb, o, 6, 7 + 2 * m_s)
    Td, o = _take(fb, o, 1, 3)
    y, o = _take(fb, o, 1, 3)
    a, o = _take(fb, o, 1, n_act)
    target, o = _take(fb, o, 1, 2)
    noise, o = _take(fb, o, 1, 3)
    du_acc, o = _take(fb, o, 1, m_s)
    res, o = _take(fb, o, 1, 3)
    sig, o = _take(fb, o, 1, N_SIGNALS)
    vec, o = _take(fb, o, 3, m_s)
    fresh, o = _take(fb, o, 1, nobs)
    awork, o = _take(fb, o, m_s, 5)
    asmall, o = _take(fb, o, 6, 8)
    K0, o = _take(fb, o, 3, m_s)
    meas, o = _take(fb, o, 1, 6)
    u0, o = _take(fb, o, 1, m_s)
    i2, o = _take(fb, o, 1, m_s)
    un, o = _take(fb, o, 1, m_s)
    pn, o = _take(fb, o, 1, m_s)
    return TaskScratch(
        fb, R, r, K, K0, A, buf, Td[0], y[0], a[0], target[0], noise[0], du_acc[0], res[0],
        sig[0], vec[0], vec[1], vec[2], fresh[0], awork, asmall, meas[0], u0[0], i2[0], un[0],
        pn[0], np.empty(m_s, dtype=np.bool_), np.empty((2, m_s), dtype=np.int64),
    )  # fmt: skip
