"""Compiled (numba) hot path: the same physics as swm_gym.torque / swm_gym.dynamics, fused.

``rk4_period`` advances B rotors over one control period (RK4 substeps, ZOH currents);
``euler_state`` gives the XYZ angles and their rates (the fused task step, with the inverse
torque model, is in swm_gym.task_kernel). The numpy functions stay the reference: every formula
here is a transcription of theirs, except that g(c) is read from a cubic-spline table in
s = sqrt(1 - |c|) (2048 cells; g is smooth and even in s, so the table is accurate to ~1e-9
of the peak and costs a few ns instead of an arccos and one exp per curve term). The
arithmetic is strict IEEE (no fast-math flags: :data:`FASTMATH` is empty), so the results do
not depend on how or when the code was compiled, in-process or from numba's cache
(tests/test_compile_cache.py), nor on the serial or threaded build. Of the flags the kernels
had before, contraction (fused multiply-adds) is the one whose code differs between numba's
in-process and cached builds (bisected: with reciprocals, no signed zeros and approximate
functions alone the two are bit-identical); dropping all of them costs 10-12 % of a single
env step and 15-20 % per env at N = 256 (docs/controllers.md, "Compiled controllers").
tests/test_kernel.py checks the kernels against the numpy reference. Per-rotor parameters
(inertia, friction, curve scale) are arrays, so a vector env with domain randomization runs
in one call.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

# fast-math flags of the env's kernels: none. With {"contract", "arcp", "nsz", "afn"} (before
# v1) a rollout compiled in-process and one loaded from numba's cache differed in the last bits
# (tests/test_compile_cache.py; control.compiled, "Floating point"); strict IEEE arithmetic
# gives the same bits however and whenever the code was compiled
FASTMATH: set[str] = set()

__all__ = [
    "KernelParams",
    "electrical_params_array",
    "euler_state",
    "g_table",
    "kernel_params",
    "rk4_period",
    "rk4_period_electrical",
]


TABLE_CELLS = 2048


class KernelParams:
    """Arrays the kernels need, built once from SWMParams (see :func:`kernel_params`).

    ``table`` (TABLE_CELLS, 4) holds the cubic coefficients of g on cells of s = sqrt(1 - |c|).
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


def kernel_params(params) -> KernelParams:
    """Contiguous float64 arrays of the geometry and the tabulated curve (unit curve scale:
    the scale is a per-rotor argument of the kernels)."""
    g = params.geometry
    return KernelParams(
        np.ascontiguousarray(g.stator_axes),
        np.ascontiguousarray(g.rotor_axes),
        g_table(params.curve),
    )


@njit(cache=True, inline="always")
def _rot(q, R):
    w, x, y, z = q[0], q[1], q[2], q[3]
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    R[0, 0] = 1 - 2 * (yy + zz)
    R[0, 1] = 2 * (xy - wz)
    R[0, 2] = 2 * (xz + wy)
    R[1, 0] = 2 * (xy + wz)
    R[1, 1] = 1 - 2 * (xx + zz)
    R[1, 2] = 2 * (yz - wx)
    R[2, 0] = 2 * (xz - wy)
    R[2, 1] = 2 * (yz + wx)
    R[2, 2] = 1 - 2 * (xx + yy)


@njit(cache=True, inline="always")
def _torque_matrix(R, St, X, table, scale, r, K):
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
def _torque_matrix2(R, St, X, table, scale, r, K1, Ks):
    # _torque_matrix at unit scale (K1: the driver's nominal model) and at ``scale`` (Ks: the
    # plant's) in one pass: the geometry, square roots and lookups are shared, and each is
    # accumulated exactly as _torque_matrix accumulates it (same operations, same order), so
    # K1 and Ks are bit-identical to two separate calls. At scale 1 (the nominal plant) they
    # are the same matrix (1.0 * g is g): one evaluation, copied
    m_r = X.shape[0]
    m_s = St.shape[1]
    if scale == 1.0:
        _torque_matrix(R, St, X, table, 1.0, r, K1)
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


@njit(cache=True, inline="always")
def _deriv(q, om, u, T_ext, inertia, friction, St, X, table, scale, R, r, K, dq, dw):
    _rot(q, R)
    _torque_matrix(R, St, X, table, scale, r, K)
    _deriv_k(q, om, u, T_ext, inertia, friction, R, K, dq, dw)


@njit(cache=True, inline="always")
def _deriv_k(q, om, u, T_ext, inertia, friction, R, K, dq, dw):
    # the derivatives with the torque matrix K at q given (R = R(q))
    T0 = T_ext[0]
    T1 = T_ext[1]
    T2 = T_ext[2]
    for j in range(u.shape[0]):
        T0 += K[0, j] * u[j]
        T1 += K[1, j] * u[j]
        T2 += K[2, j] * u[j]
    _rigid_body(q, om, R, T0, T1, T2, inertia, friction, dq, dw)


@njit(cache=True, inline="always")
def _rigid_body(q, om, R, T0, T1, T2, inertia, friction, dq, dw):
    # dynamics.derivatives' rigid body: Euler's equations under the stator-frame torque T and
    # the body-axis viscous friction, and q_dot = 1/2 q * [0, w]
    t0 = R[0, 0] * T0 + R[1, 0] * T1 + R[2, 0] * T2  # tau = R^T T
    t1 = R[0, 1] * T0 + R[1, 1] * T1 + R[2, 1] * T2
    t2 = R[0, 2] * T0 + R[1, 2] * T1 + R[2, 2] * T2
    I0, I1, I2 = inertia[0], inertia[1], inertia[2]
    w0, w1, w2 = om[0], om[1], om[2]
    L0, L1, L2 = I0 * w0, I1 * w1, I2 * w2
    dw[0] = (t0 - (w1 * L2 - w2 * L1) - friction[0] * w0) / I0
    dw[1] = (t1 - (w2 * L0 - w0 * L2) - friction[1] * w1) / I1
    dw[2] = (t2 - (w0 * L1 - w1 * L0) - friction[2] * w2) / I2
    a, b, c, d = q[0], q[1], q[2], q[3]
    dq[0] = 0.5 * (-b * w0 - c * w1 - d * w2)
    dq[1] = 0.5 * (a * w0 + c * w2 - d * w1)
    dq[2] = 0.5 * (a * w1 - b * w2 + d * w0)
    dq[3] = 0.5 * (a * w2 + b * w1 - c * w0)


@njit(cache=True, fastmath=FASTMATH)
def _rk4_one(
    q, om, u, T_ext, inertia, friction, St, X, table, scale, n_sub, h, R, r, K, buf, K0, use_k0
):
    # use_k0: K0 is the torque matrix at the starting q already (the task's allocation
    # evaluated it): the first stage uses it instead of evaluating it again
    k1q, k2q, k3q, k4q = buf[0, :4], buf[1, :4], buf[2, :4], buf[3, :4]
    k1w, k2w, k3w, k4w = buf[0, 4:7], buf[1, 4:7], buf[2, 4:7], buf[3, 4:7]
    qt, wt = buf[4, :4], buf[4, 4:7]
    for sub in range(n_sub):
        if sub == 0 and use_k0:
            _rot(q, R)
            _deriv_k(q, om, u, T_ext, inertia, friction, R, K0, k1q, k1w)
        else:
            _deriv(q, om, u, T_ext, inertia, friction, St, X, table, scale, R, r, K, k1q, k1w)
        for i in range(4):
            qt[i] = q[i] + 0.5 * h * k1q[i]
        for i in range(3):
            wt[i] = om[i] + 0.5 * h * k1w[i]
        _deriv(qt, wt, u, T_ext, inertia, friction, St, X, table, scale, R, r, K, k2q, k2w)
        for i in range(4):
            qt[i] = q[i] + 0.5 * h * k2q[i]
        for i in range(3):
            wt[i] = om[i] + 0.5 * h * k2w[i]
        _deriv(qt, wt, u, T_ext, inertia, friction, St, X, table, scale, R, r, K, k3q, k3w)
        for i in range(4):
            qt[i] = q[i] + h * k3q[i]
        for i in range(3):
            wt[i] = om[i] + h * k3w[i]
        _deriv(qt, wt, u, T_ext, inertia, friction, St, X, table, scale, R, r, K, k4q, k4w)
        n = 0.0
        for i in range(4):
            q[i] = q[i] + (h / 6) * (k1q[i] + 2 * k2q[i] + 2 * k3q[i] + k4q[i])
            n += q[i] * q[i]
        n = math.sqrt(n)
        for i in range(4):
            q[i] = q[i] / n
        for i in range(3):
            om[i] = om[i] + (h / 6) * (k1w[i] + 2 * k2w[i] + 2 * k3w[i] + k4w[i])


@njit(cache=True, inline="always")
def _deriv_el(q, om, cur, z, cmd, T_ext, inertia, friction, el, St, X, table, scale, R, r, K, d):
    # electrical.derivatives for one rotor: d[0:4] dq, d[4:7] dw, d[7:7+m] di, d[7+m:7+2m] dz;
    # el = (R, L, w_c, V_s, voltage_mode)
    _rot(q, R)
    _torque_matrix(R, St, X, table, scale, r, K)
    _deriv_el_k(q, om, cur, z, cmd, T_ext, inertia, friction, el, R, K, d)


@njit(cache=True, inline="always")
def _deriv_el_k(q, om, cur, z, cmd, T_ext, inertia, friction, el, R, K, d):
    # _deriv_el with the torque matrix K at q given (R = R(q))
    m = cur.shape[0]
    w0, w1, w2 = om[0], om[1], om[2]
    # omega in the stator frame (R omega)
    ws0 = R[0, 0] * w0 + R[0, 1] * w1 + R[0, 2] * w2
    ws1 = R[1, 0] * w0 + R[1, 1] * w1 + R[1, 2] * w2
    ws2 = R[2, 0] * w0 + R[2, 1] * w1 + R[2, 2] * w2
    res, ind, wc, vs = el[0], el[1], el[2], el[3]
    vmode = el[4] != 0.0
    T0 = T_ext[0]
    T1 = T_ext[1]
    T2 = T_ext[2]
    for j in range(m):
        ij = cur[j]
        T0 += K[0, j] * ij
        T1 += K[1, j] * ij
        T2 += K[2, j] * ij
        e = K[0, j] * ws0 + K[1, j] * ws1 + K[2, j] * ws2
        if vmode:
            vc = cmd[j]
        else:
            vc = ind * wc * (cmd[j] - ij) + z[j]
        v = min(max(vc, -vs), vs)
        d[7 + j] = (v - res * ij - e) / ind
        d[7 + m + j] = 0.0 if vmode else res * wc * (cmd[j] - ij) + wc * (v - vc)
    _rigid_body(q, om, R, T0, T1, T2, inertia, friction, d[0:4], d[4:7])


@njit(cache=True, fastmath=FASTMATH)
def _rk4_one_el(
    q,
    om,
    cur,
    z,
    cmd,
    T_ext,
    inertia,
    friction,
    el,
    St,
    X,
    table,
    scale,
    n_sub,
    h,
    R,
    r,
    K,
    buf,
    K0,
    use_k0,
):
    """RK4 of the augmented state (q, omega, i, z) over n_sub substeps of h, command held
    (electrical.rk4_step). buf (6, 7 + 2 m): rows 0-3 the stages, 4 the stage state, 5 the
    start state. use_k0: K0 is the torque matrix at the starting q (used by the first stage)."""
    m = cur.shape[0]
    n = 7 + 2 * m
    x0 = buf[5]
    xt = buf[4]
    for sub in range(n_sub):
        for i in range(4):
            x0[i] = q[i]
        for i in range(3):
            x0[4 + i] = om[i]
        for j in range(m):
            x0[7 + j] = cur[j]
            x0[7 + m + j] = z[j]
        for st in range(4):
            src = x0
            if st > 0:
                f = h if st == 3 else 0.5 * h
                kp = buf[st - 1]
                for i in range(n):
                    xt[i] = x0[i] + f * kp[i]
                src = xt
            if st == 0 and sub == 0 and use_k0:
                _rot(src[0:4], R)
                _deriv_el_k(
                    src[0:4],
                    src[4:7],
                    src[7 : 7 + m],
                    src[7 + m : n],
                    cmd,
                    T_ext,
                    inertia,
                    friction,
                    el,
                    R,
                    K0,
                    buf[st],
                )
                continue
            _deriv_el(
                src[0:4],
                src[4:7],
                src[7 : 7 + m],
                src[7 + m : n],
                cmd,
                T_ext,
                inertia,
                friction,
                el,
                St,
                X,
                table,
                scale,
                R,
                r,
                K,
                buf[st],
            )
        k1, k2, k3, k4 = buf[0], buf[1], buf[2], buf[3]
        nq = 0.0
        for i in range(4):
            q[i] = x0[i] + (h / 6) * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i])
            nq += q[i] * q[i]
        nq = math.sqrt(nq)
        for i in range(4):
            q[i] = q[i] / nq
        for i in range(3):
            om[i] = x0[4 + i] + (h / 6) * (k1[4 + i] + 2 * k2[4 + i] + 2 * k3[4 + i] + k4[4 + i])
        for j in range(m):
            a = 7 + j
            cur[j] = x0[a] + (h / 6) * (k1[a] + 2 * k2[a] + 2 * k3[a] + k4[a])
            a = 7 + m + j
            z[j] = x0[a] + (h / 6) * (k1[a] + 2 * k2[a] + 2 * k3[a] + k4[a])


@njit(cache=True)
def _rk4_el_batch(
    quat, omega, cur, z, cmd, T_ext, inertia, friction, scale, el, St, X, table, n_sub, dt
):
    h = dt / n_sub
    m = St.shape[1]
    R = np.empty((3, 3))
    r = np.empty((X.shape[0], 3 + m))
    K = np.empty((3, m))
    buf = np.empty((6, 7 + 2 * m))
    no_k0 = n_sub < 0  # False, typed bool: see _rk4_chunk
    for b in range(quat.shape[0]):
        _rk4_one_el(
            quat[b],
            omega[b],
            cur[b],
            z[b],
            cmd[b],
            T_ext[b],
            inertia[b],
            friction[b],
            el,
            St,
            X,
            table,
            scale[b],
            n_sub,
            h,
            R,
            r,
            K,
            buf,
            K,
            no_k0,
        )


def electrical_params_array(params, voltage_mode: bool = False) -> np.ndarray:
    """(R, L, w_c, V_s, voltage_mode) of params.electrical, the kernels' ``el`` argument."""
    ep = params.electrical
    return np.array(
        [ep.resistance, ep.inductance, ep.omega_c, ep.supply_voltage, float(voltage_mode)]
    )


def rk4_period_electrical(
    quat,
    omega,
    current,
    integrator,
    cmd,
    T_ext,
    inertia,
    friction,
    curve_scale,
    kp,
    el,
    n_sub: int,
    dt: float,
) -> None:
    """In place: advance (quat, omega, current, integrator) by one control period with the
    coil electrical model (electrical.rk4_step; ``el`` from :func:`electrical_params_array`).
    friction (B, 3) body-axis coefficients, cmd (B, m_s) current references or voltages."""
    _rk4_el_batch(
        quat,
        omega,
        current,
        integrator,
        cmd,
        T_ext,
        inertia,
        friction,
        curve_scale,
        el,
        kp.stator_cols,
        kp.rotor_axes,
        kp.table,
        int(n_sub),
        float(dt),
    )


@njit(cache=True)
def _rk4_chunk(lo, hi, quat, omega, u, T_ext, inertia, friction, scale, St, X, table, n_sub, dt):
    h = dt / n_sub
    R = np.empty((3, 3))
    r = np.empty((X.shape[0], 3 + St.shape[1]))
    K = np.empty((3, St.shape[1]))
    buf = np.empty((5, 7))
    # False, but typed bool: a literal False would compile _rk4_one (and _rk4_one_el above) a
    # second time for the Literal[bool] type, besides the task kernel's bool (~10 s cold)
    no_k0 = n_sub < 0
    for b in range(lo, hi):
        _rk4_one(
            quat[b],
            omega[b],
            u[b],
            T_ext[b],
            inertia[b],
            friction[b],
            St,
            X,
            table,
            scale[b],
            n_sub,
            h,
            R,
            r,
            K,
            buf,
            K,
            no_k0,
        )


# Two entry points (numba's cache keys on the function, not on ``parallel``).
@njit(cache=True)
def _rk4_serial(quat, omega, u, T_ext, inertia, friction, scale, St, X, table, n_sub, dt):
    _rk4_chunk(
        0, quat.shape[0], quat, omega, u, T_ext, inertia, friction, scale, St, X, table, n_sub, dt
    )


@njit(cache=True, parallel=True)
def _rk4_parallel(quat, omega, u, T_ext, inertia, friction, scale, St, X, table, n_sub, dt):
    B = quat.shape[0]
    n = min(B, 64)
    for c in prange(n):
        _rk4_chunk(
            c * B // n,
            (c + 1) * B // n,
            quat,
            omega,
            u,
            T_ext,
            inertia,
            friction,
            scale,
            St,
            X,
            table,
            n_sub,
            dt,
        )


def rk4_period(
    quat: np.ndarray,
    omega: np.ndarray,
    u: np.ndarray,
    T_ext: np.ndarray,
    inertia: np.ndarray,
    friction: np.ndarray,
    curve_scale: np.ndarray,
    kp: KernelParams,
    n_sub: int,
    dt: float,
    parallel: bool | None = None,
) -> None:
    """In place: advance quat (B, 4) and omega (B, 3) by one control period ``dt``.

    Same integrator as dynamics.rk4_step. inertia (B, 3) = (I_t, I_t, I_a) per rotor,
    friction (B, 3) the body-axis coefficients (c_tilt, c_tilt, c_spin), curve_scale (B,)
    multiplies the curve. ``parallel`` (default: B >= 64) spreads rotors over threads.
    """
    if parallel is None:
        parallel = quat.shape[0] >= 64
    fn = _rk4_parallel if parallel else _rk4_serial
    fn(
        quat,
        omega,
        u,
        T_ext,
        inertia,
        friction,
        curve_scale,
        kp.stator_cols,
        kp.rotor_axes,
        kp.table,
        int(n_sub),
        float(dt),
    )


@njit(cache=True, inline="always")
def _euler6(q, om, R, out):
    # geometry.matrix_to_euler_xyz and the inverse of lagrangian.body_rate_jacobian
    _rot(q, R)
    sb = min(max(R[0, 2], -1.0), 1.0)
    beta = math.asin(sb)
    alpha = math.atan2(-R[1, 2], R[2, 2])
    gamma = math.atan2(-R[0, 1], R[0, 0])
    cb, cg, sg = math.cos(beta), math.cos(gamma), math.sin(gamma)
    a_dot = (cg * om[0] - sg * om[1]) / cb
    out[0] = alpha
    out[1] = beta
    out[2] = gamma
    out[3] = a_dot
    out[4] = sg * om[0] + cg * om[1]
    out[5] = om[2] - sb * a_dot


@njit(cache=True)
def _euler_state(quat, omega, out):
    R = np.empty((3, 3))
    for b in range(quat.shape[0]):
        _euler6(quat[b], omega[b], R, out[b])


def euler_state(quat: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """(alpha, beta, gamma, alpha_dot, beta_dot, gamma_dot) (B, 6) of quat (B, 4) and body
    rates omega (B, 3): geometry.quat_to_euler_xyz and dynamics.euler_rates, fused."""
    out = np.empty((quat.shape[0], 6))
    _euler_state(quat, omega, out)
    return out
