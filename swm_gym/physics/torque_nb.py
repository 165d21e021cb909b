"""Compiled twin of :mod:`swm_gym.physics.torque`: the torque matrix K (3, m_s) of one rotor.

g(c) is read from a cubic-spline table in s = sqrt(1 - |c|) (:func:`g_table`, 2048 cells;
g is smooth and even in s, so the table is accurate to ~1e-9 of the peak and costs a few ns
instead of an arccos and one exp per curve term). :class:`KernelParams` holds the contiguous
arrays every compiled kernel reads (built once by :func:`kernel_params`).
tests/test_kernel.py checks the matrix against ``torque.torque_matrix``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "TABLE_CELLS",
    "KernelParams",
    "cogging_table",
    "cogging_torque3",
    "g_table",
    "kernel_params",
    "torque_matrix_one",
    "torque_matrix_pair",
]


TABLE_CELLS = 2048


class KernelParams:
    """Arrays the kernels need, built once from SWMParams (see :func:`kernel_params`).

    ``table`` (TABLE_CELLS, 4) holds the cubic coefficients of g on cells of s = sqrt(1 - |c|);
    with PM-iron cogging (params.iron) it is (TABLE_CELLS, 8), columns 4-7 those of the
    cogging's |g_cog| (:func:`cogging_table`; the torque matrix reads columns 0-3 only).
    """

    __slots__ = ("rotor_axes", "stator_axes", "stator_cols", "table")

    def __init__(self, stator_axes, rotor_axes, table):
        self.stator_axes = stator_axes
        # the same axes by column (3, m_s), contiguous: what the compiled torque matrix reads
        # (its inner loops run over the EMs with unit stride, so they vectorize)
        self.stator_cols = np.ascontiguousarray(stator_axes.T)
        self.rotor_axes = rotor_axes
        self.table = table


def g_table(curve, cells: int = TABLE_CELLS) -> np.ndarray:
    """Cubic-spline coefficients (cells, 4) of g(c) in s = sqrt(1 - |c|) on [0, 1]: on cell i,
    g = t0 + t1 x + t2 x^2 + t3 x^3 with x = s*cells - i. Clamped slope 0 at s = 0 (g is even
    in s there)."""
    from scipy.interpolate import CubicSpline

    s = np.linspace(0.0, 1.0, cells + 1)
    spl = CubicSpline(s, curve.g(1.0 - s * s), bc_type=((1, 0.0), "not-a-knot"))
    h = 1.0 / cells
    c = spl.c  # (4, cells), highest power first, in (s - s_i)
    return np.ascontiguousarray(np.stack([c[3], c[2] * h, c[1] * h**2, c[0] * h**3], axis=1))


def cogging_table(curve, cells: int = TABLE_CELLS) -> np.ndarray:
    """Cubic-spline coefficients (cells, 4) of |g_cog| (physics.iron.CoggingCurve.g at
    c = 1 - s^2 >= 0) in s = sqrt(1 - |c|), as :func:`g_table`; g_cog(c) = sign(c) times it
    (it is odd in c and 0 at c = 0)."""
    from scipy.interpolate import CubicSpline

    s = np.linspace(0.0, 1.0, cells + 1)
    spl = CubicSpline(s, curve.g(1.0 - s * s), bc_type=((1, 0.0), "not-a-knot"))
    h = 1.0 / cells
    c = spl.c
    return np.ascontiguousarray(np.stack([c[3], c[2] * h, c[1] * h**2, c[0] * h**3], axis=1))


def kernel_params(params) -> KernelParams:
    """Contiguous float64 arrays of the geometry and the tabulated curve (unit curve scale:
    the scale is a per-rotor argument of the kernels), with the cogging's columns when the
    plant has PM-iron cogging."""
    g = params.geometry
    table = g_table(params.curve)
    iron = getattr(params, "iron", None)
    cog = iron.cogging_curve() if iron is not None else None
    if cog is not None:
        table = np.ascontiguousarray(np.hstack([table, cogging_table(cog, table.shape[0])]))
    return KernelParams(
        np.ascontiguousarray(g.stator_axes),
        np.ascontiguousarray(g.rotor_axes),
        table,
    )


@njit(cache=True, inline="always")
def cogging_torque3(St, table, r):
    # T_cog(R) (physics.iron.cogging_torque) as three floats: -sum_j s_j x sum_k g_cog(c_jk)
    # r_k, g_cog(c) = sign(c) |g_cog| read from columns 4-7 of the table. r: the scratch that
    # torque_matrix_one filled at this pose (the rotated PM axes and the table coordinates),
    # so only the sign of c is computed here
    m_r = r.shape[0]
    m_s = St.shape[1]
    n = table.shape[0]
    s0, s1, s2 = St[0], St[1], St[2]
    t0 = 0.0
    t1 = 0.0
    t2 = 0.0
    for k in range(m_r):
        r0 = r[k, 0]
        r1 = r[k, 1]
        r2 = r[k, 2]
        for j in range(m_s):
            x = r[k, 3 + j]
            i = min(int(x), n - 1)
            x -= i
            gk = table[i, 4] + x * (table[i, 5] + x * (table[i, 6] + x * table[i, 7]))
            if s0[j] * r0 + s1[j] * r1 + s2[j] * r2 < 0.0:
                gk = -gk
            # -(s_j x g r_k)
            t0 -= gk * (s1[j] * r2 - s2[j] * r1)
            t1 -= gk * (s2[j] * r0 - s0[j] * r2)
            t2 -= gk * (s0[j] * r1 - s1[j] * r0)
    return t0, t1, t2


@njit(cache=True, inline="always")
def torque_matrix_one(R, St, X, table, scale, r, K):
    # torque.torque_matrix for one rotor: K (3, m_s). St (3, m_s): the stator axes by column
    # (KernelParams.stator_cols); X (m_r, 3) the rotor axes. Scratch r (m_r, 3 + m_s): columns
    # 0-2 the rotated PM axes r_k = R x_k, column 3 + j the table coordinate of pair (j, k);
    # the coordinates are computed in one pass (square roots back to back) before the
    # lookups, each PM's over the EMs with unit stride (it vectorizes: 20 % per evaluation).
    m_r = X.shape[0]
    m_s = St.shape[1]
    n = table.shape[0]
    s0, s1, s2 = St[0], St[1], St[2]
    for k in range(m_r):
        r0 = R[0, 0] * X[k, 0] + R[0, 1] * X[k, 1] + R[0, 2] * X[k, 2]
        r1 = R[1, 0] * X[k, 0] + R[1, 1] * X[k, 1] + R[1, 2] * X[k, 2]
        r2 = R[2, 0] * X[k, 0] + R[2, 1] * X[k, 1] + R[2, 2] * X[k, 2]
        r[k, 0] = r0
        r[k, 1] = r1
        r[k, 2] = r2
        # the coordinates of PM k against every EM, contiguous in j (vectorized)
        rk = r[k, 3:]
        for j in range(m_s):
            c = s0[j] * r0 + s1[j] * r1 + s2[j] * r2
            rk[j] = math.sqrt(max(1.0 - abs(c), 0.0)) * n
    for j in range(m_s):
        v0 = 0.0
        v1 = 0.0
        v2 = 0.0
        for k in range(m_r):
            x = r[k, 3 + j]
            i = min(int(x), n - 1)
            x -= i
            gk = scale * (table[i, 0] + x * (table[i, 1] + x * (table[i, 2] + x * table[i, 3])))
            v0 += gk * r[k, 0]
            v1 += gk * r[k, 1]
            v2 += gk * r[k, 2]
        K[0, j] = -(s1[j] * v2 - s2[j] * v1)
        K[1, j] = -(s2[j] * v0 - s0[j] * v2)
        K[2, j] = -(s0[j] * v1 - s1[j] * v0)


@njit(cache=True, inline="always")
def torque_matrix_pair(R, St, X, table, scale, r, K1, Ks):
    # torque_matrix_one at unit scale (K1: the driver's nominal model) and at ``scale`` (Ks: the
    # plant's) in one pass: the geometry, square roots and lookups are shared, and each is
    # accumulated exactly as torque_matrix_one accumulates it (same operations, same order), so
    # K1 and Ks are bit-identical to two separate calls. At scale 1 (the nominal plant) they
    # are the same matrix (1.0 * g is g): one evaluation, copied
    m_r = X.shape[0]
    m_s = St.shape[1]
    if scale == 1.0:
        torque_matrix_one(R, St, X, table, 1.0, r, K1)
        for i in range(3):
            for j in range(m_s):
                Ks[i, j] = K1[i, j]
        return
    n = table.shape[0]
    s0, s1, s2 = St[0], St[1], St[2]
    for k in range(m_r):
        r0 = R[0, 0] * X[k, 0] + R[0, 1] * X[k, 1] + R[0, 2] * X[k, 2]
        r1 = R[1, 0] * X[k, 0] + R[1, 1] * X[k, 1] + R[1, 2] * X[k, 2]
        r2 = R[2, 0] * X[k, 0] + R[2, 1] * X[k, 1] + R[2, 2] * X[k, 2]
        r[k, 0] = r0
        r[k, 1] = r1
        r[k, 2] = r2
        # the coordinates of PM k against every EM, contiguous in j (vectorized)
        rk = r[k, 3:]
        for j in range(m_s):
            c = s0[j] * r0 + s1[j] * r1 + s2[j] * r2
            rk[j] = math.sqrt(max(1.0 - abs(c), 0.0)) * n
    for j in range(m_s):
        v0 = 0.0
        v1 = 0.0
        v2 = 0.0
        w0 = 0.0
        w1 = 0.0
        w2 = 0.0
        for k in range(m_r):
            x = r[k, 3 + j]
            i = min(int(x), n - 1)
            x -= i
            g1 = table[i, 0] + x * (table[i, 1] + x * (table[i, 2] + x * table[i, 3]))
            gk = scale * g1
            v0 += g1 * r[k, 0]
            v1 += g1 * r[k, 1]
            v2 += g1 * r[k, 2]
            w0 += gk * r[k, 0]
            w1 += gk * r[k, 1]
            w2 += gk * r[k, 2]
        K1[0, j] = -(s1[j] * v2 - s2[j] * v1)
        K1[1, j] = -(s2[j] * v0 - s0[j] * v2)
        K1[2, j] = -(s0[j] * v1 - s1[j] * v0)
        Ks[0, j] = -(s1[j] * w2 - s2[j] * w1)
        Ks[1, j] = -(s2[j] * w0 - s0[j] * w2)
        Ks[2, j] = -(s0[j] * w1 - s1[j] * w0)
