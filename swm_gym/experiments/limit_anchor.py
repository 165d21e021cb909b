"""The limit anchor of ``swm-gym bench``: the least an SWM-v0 env step must compute, written
plainly, with nothing around it.

Per env and control period (torque mode, the default task): clip the action, allocate the
increments on the spin row's currents with the exact bounded allocator at the pose
(physics.allocation_nb.bvls_one, the one shared routine), then 4 RK4 substeps of the rigid body
under K(R) u and a constant external torque, evaluating the torque matrix at every stage (17
evaluations per period; the env reuses the allocation's for the first stage: 16). No
observation, reward, termination, disturbance draws, resets or Python shell. The torque matrix
and the derivatives are an independent transcription of torque.torque_matrix and
dynamics.derivatives (direct loops over the EM-PM pairs, the same g table), tested against the
env's kernel (tests/test_fast_paths.py). Its env-steps per second are the anchor the vector
env is measured against at the same batch size, threaded by the same policy.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from swm_gym.physics import switching
from swm_gym.physics.allocation import default_max_iter
from swm_gym.physics.allocation_nb import bvls_one
from swm_gym.physics.params import SWMParams
from swm_gym.physics.torque import ALLOC_DAMPING
from swm_gym.physics.torque_nb import kernel_params

__all__ = ["LimitAnchor"]


@njit(cache=True, inline="always")
def _kmat(q, S, X, table, rb, K):
    # K (3, m_s) at the attitude q: K_j = -s_j x sum_k g(s_j . r_k) r_k, r_k = R x_k (rb)
    w, x, y, z = q[0], q[1], q[2], q[3]
    R00 = 1 - 2 * (y * y + z * z)
    R01 = 2 * (x * y - w * z)
    R02 = 2 * (x * z + w * y)
    R10 = 2 * (x * y + w * z)
    R11 = 1 - 2 * (x * x + z * z)
    R12 = 2 * (y * z - w * x)
    R20 = 2 * (x * z - w * y)
    R21 = 2 * (y * z + w * x)
    R22 = 1 - 2 * (x * x + y * y)
    for k in range(X.shape[0]):
        rb[k, 0] = R00 * X[k, 0] + R01 * X[k, 1] + R02 * X[k, 2]
        rb[k, 1] = R10 * X[k, 0] + R11 * X[k, 1] + R12 * X[k, 2]
        rb[k, 2] = R20 * X[k, 0] + R21 * X[k, 1] + R22 * X[k, 2]
    n = table.shape[0]
    for j in range(S.shape[0]):
        v0 = v1 = v2 = 0.0
        for k in range(X.shape[0]):
            r0, r1, r2 = rb[k, 0], rb[k, 1], rb[k, 2]
            c = S[j, 0] * r0 + S[j, 1] * r1 + S[j, 2] * r2
            s = math.sqrt(max(1.0 - abs(c), 0.0)) * n
            i = min(int(s), n - 1)
            f = s - i
            g = table[i, 0] + f * (table[i, 1] + f * (table[i, 2] + f * table[i, 3]))
            v0 += g * r0
            v1 += g * r1
            v2 += g * r2
        K[0, j] = -(S[j, 1] * v2 - S[j, 2] * v1)
        K[1, j] = -(S[j, 2] * v0 - S[j, 0] * v2)
        K[2, j] = -(S[j, 0] * v1 - S[j, 1] * v0)
    return R00, R01, R02, R10, R11, R12, R20, R21, R22


@njit(cache=True, inline="always")
def _f(q, w, u, T_ext, I, c, S, X, table, rb, K, dq, dw):
    R00, R01, R02, R10, R11, R12, R20, R21, R22 = _kmat(q, S, X, table, rb, K)
    T0, T1, T2 = T_ext[0], T_ext[1], T_ext[2]
    for j in range(u.shape[0]):
        T0 += K[0, j] * u[j]
        T1 += K[1, j] * u[j]
        T2 += K[2, j] * u[j]
    t0 = R00 * T0 + R10 * T1 + R20 * T2
    t1 = R01 * T0 + R11 * T1 + R21 * T2
    t2 = R02 * T0 + R12 * T1 + R22 * T2
    dw[0] = (t0 - (w[1] * I[2] * w[2] - w[2] * I[1] * w[1]) - c[0] * w[0]) / I[0]
    dw[1] = (t1 - (w[2] * I[0] * w[0] - w[0] * I[2] * w[2]) - c[1] * w[1]) / I[1]
    dw[2] = (t2 - (w[0] * I[1] * w[1] - w[1] * I[0] * w[0]) - c[2] * w[2]) / I[2]
    dq[0] = 0.5 * (-q[1] * w[0] - q[2] * w[1] - q[3] * w[2])
    dq[1] = 0.5 * (q[0] * w[0] + q[2] * w[2] - q[3] * w[1])
    dq[2] = 0.5 * (q[0] * w[1] - q[1] * w[2] + q[3] * w[0])
    dq[3] = 0.5 * (q[0] * w[2] + q[1] * w[1] - q[2] * w[0])


@njit(cache=True)
def _chunk(
    lo,
    hi,
    actions,
    row,
    quat,
    omega,
    T_ext,
    I,
    c,
    rows,
    S,
    X,
    table,
    scale,
    u_sat,
    lam,
    it,
    n_sub,
    dt,
):
    m = S.shape[0]
    K = np.empty((3, m))
    Td = np.zeros(3)
    du = np.empty(m)
    lo_b = np.empty(m)
    hi_b = np.empty(m)
    u = np.empty(m)
    iw = np.empty((2, m), dtype=np.int64)
    wk = np.empty((m, 5))
    sm = np.empty((6, 8))
    st = np.empty((5, 7))
    rb = np.empty((X.shape[0], 3))
    qt, wt = np.empty(4), np.empty(3)
    h = dt / n_sub
    for b in range(lo, hi):
        q, w = quat[b], omega[b]
        _kmat(q, S, X, table, rb, K)
        Td[0] = scale * min(max(actions[b, 0], -1.0), 1.0)
        Td[1] = scale * min(max(actions[b, 1], -1.0), 1.0)
        for j in range(m):
            lo_b[j] = -u_sat - rows[row[b], j]
            hi_b[j] = u_sat - rows[row[b], j]
        bvls_one(K, Td, lo_b, hi_b, lam, it, du, iw, wk, sm)
        for j in range(m):
            u[j] = min(max(rows[row[b], j] + du[j], -u_sat), u_sat)
        for _ in range(n_sub):
            k1q, k2q, k3q, k4q = st[0, :4], st[1, :4], st[2, :4], st[3, :4]
            k1w, k2w, k3w, k4w = st[0, 4:], st[1, 4:], st[2, 4:], st[3, 4:]
            _f(q, w, u, T_ext[b], I[b], c[b], S, X, table, rb, K, k1q, k1w)
            for i in range(4):
                qt[i] = q[i] + 0.5 * h * k1q[i]
            for i in range(3):
                wt[i] = w[i] + 0.5 * h * k1w[i]
            _f(qt, wt, u, T_ext[b], I[b], c[b], S, X, table, rb, K, k2q, k2w)
            for i in range(4):
                qt[i] = q[i] + 0.5 * h * k2q[i]
            for i in range(3):
                wt[i] = w[i] + 0.5 * h * k2w[i]
            _f(qt, wt, u, T_ext[b], I[b], c[b], S, X, table, rb, K, k3q, k3w)
            for i in range(4):
                qt[i] = q[i] + h * k3q[i]
            for i in range(3):
                wt[i] = w[i] + h * k3w[i]
            _f(qt, wt, u, T_ext[b], I[b], c[b], S, X, table, rb, K, k4q, k4w)
            nq = 0.0
            for i in range(4):
                q[i] += h / 6 * (k1q[i] + 2 * k2q[i] + 2 * k3q[i] + k4q[i])
                nq += q[i] * q[i]
            nq = math.sqrt(nq)
            for i in range(4):
                q[i] /= nq
            for i in range(3):
                w[i] += h / 6 * (k1w[i] + 2 * k2w[i] + 2 * k3w[i] + k4w[i])


@njit(cache=True)
def _serial(
    actions, row, quat, omega, T_ext, I, c, rows, S, X, table, scale, u_sat, lam, it, n_sub, dt
):
    _chunk(
        0,
        quat.shape[0],
        actions,
        row,
        quat,
        omega,
        T_ext,
        I,
        c,
        rows,
        S,
        X,
        table,
        scale,
        u_sat,
        lam,
        it,
        n_sub,
        dt,
    )


@njit(cache=True, parallel=True)
def _parallel(
    actions, row, quat, omega, T_ext, I, c, rows, S, X, table, scale, u_sat, lam, it, n_sub, dt
):
    B = quat.shape[0]
    n = min(B, 64)
    for i in prange(n):
        _chunk(
            i * B // n,
            (i + 1) * B // n,
            actions,
            row,
            quat,
            omega,
            T_ext,
            I,
            c,
            rows,
            S,
            X,
            table,
            scale,
            u_sat,
            lam,
            it,
            n_sub,
            dt,
        )


class LimitAnchor:
    """B spinning rotors of the default task, stepped by the anchor kernel (module doc).
    ``step(actions, parallel)`` advances them one control period; the switching row and the
    external torque are held (their cost is nil)."""

    def __init__(self, params: SWMParams, num_envs: int, n_sub: int = 4, torque_scale: float = 5.0):
        from swm_gym.envs.task import warm_state

        g = params.geometry
        sym = switching.symmetry(g)
        self.dt = params.timing.control_period
        ws = warm_state(params, 1, 8e-3, n_sub)
        kp = kernel_params(params)
        B = num_envs
        self.quat = np.tile(ws.quat, (B, 1))
        self.omega = np.tile(ws.omega, (B, 1))
        self.row = np.full(B, ws.row0 % sym.n_rows, dtype=np.int64)
        self.args = (
            self.row,
            self.quat,
            self.omega,
            np.tile([0.02, -0.01, 0.0], (B, 1)),
            np.tile(params.rotor.inertia, (B, 1)),
            np.tile(params.rotor.friction_axes, (B, 1)),
            params.coils.u_spin * switching.switching_rows(g),
            kp.stator_axes,
            kp.rotor_axes,
            kp.table,
            float(torque_scale),
            float(params.coils.u_sat),
            ALLOC_DAMPING,
            default_max_iter(g.m_s),
            int(n_sub),
            float(self.dt),
        )

    def step(self, actions: np.ndarray, parallel: bool = False) -> None:
        (_parallel if parallel else _serial)(np.ascontiguousarray(actions, dtype=float), *self.args)
