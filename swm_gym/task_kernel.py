"""The SWM task step, compiled: spin schedule, action mapping, physics, observation, reward
and termination for B envs in one call (swm_gym.task holds the logic's documentation and the
Python side: resets, random draws, blocks). Everything here transcribes formulas that have a
numpy reference elsewhere (switching, torque.inverse_torque, dynamics, geometry); tests check
the fused step against them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from swm_gym.kernel import FASTMATH, _euler6, _rk4_one, _rot, _torque_matrix


@njit(cache=True, inline="always")
def _min_eig_sym3(A):
    # smallest eigenvalue of a symmetric 3x3 matrix (trigonometric method)
    p1 = A[0, 1] ** 2 + A[0, 2] ** 2 + A[1, 2] ** 2
    q = (A[0, 0] + A[1, 1] + A[2, 2]) / 3.0
    if p1 == 0.0:
        return min(A[0, 0], min(A[1, 1], A[2, 2]))
    p2 = (A[0, 0] - q) ** 2 + (A[1, 1] - q) ** 2 + (A[2, 2] - q) ** 2 + 2.0 * p1
    p = math.sqrt(p2 / 6.0)
    b00, b11, b22 = (A[0, 0] - q) / p, (A[1, 1] - q) / p, (A[2, 2] - q) / p
    b01, b02, b12 = A[0, 1] / p, A[0, 2] / p, A[1, 2] / p
    r = 0.5 * (
        b00 * (b11 * b22 - b12 * b12)
        - b01 * (b01 * b22 - b12 * b02)
        + b02 * (b01 * b12 - b11 * b02)
    )
    r = min(max(r, -1.0), 1.0)
    phi = math.acos(r) / 3.0
    return q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)


@njit(cache=True, inline="always")
def _solve_sym3(A, b, y):
    # y = A^-1 b for a symmetric positive-definite 3x3 A by Cholesky (backward stable: A may be
    # nearly singular, regularized by a tiny damping; cofactors would lose ~12 digits there)
    l00 = math.sqrt(A[0, 0])
    l10 = A[1, 0] / l00
    l20 = A[2, 0] / l00
    l11 = math.sqrt(A[1, 1] - l10 * l10)
    l21 = (A[2, 1] - l20 * l10) / l11
    l22 = math.sqrt(A[2, 2] - l20 * l20 - l21 * l21)
    z0 = b[0] / l00
    z1 = (b[1] - l10 * z0) / l11
    z2 = (b[2] - l20 * z0 - l21 * z1) / l22
    y[2] = z2 / l22
    y[1] = (z1 - l21 * y[2]) / l11
    y[0] = (z0 - l10 * y[1] - l20 * y[2]) / l00


@njit(cache=True, inline="always")
def _observe(es, target, noise, full, high, field, obs):
    # field: electrical angle of the switching row the next period applies
    if full:
        obs[0] = es[0]
        obs[1] = es[1]
        obs[2] = es[3]
        obs[3] = es[4]
        obs[4] = es[5]
        obs[5] = math.sin(es[2])
        obs[6] = math.cos(es[2])
        obs[7] = target[0]
        obs[8] = target[1]
        obs[9] = es[0] - target[0]
        obs[10] = es[1] - target[1]
        obs[11] = math.sin(field)
        obs[12] = math.cos(field)
    else:
        a = es[0] + noise[0]
        b = es[1] + noise[1]
        g = es[2] + noise[2]
        obs[0] = a
        obs[1] = b
        obs[2] = math.sin(g)
        obs[3] = math.cos(g)
        obs[4] = target[0]
        obs[5] = target[1]
        obs[6] = a - target[0]
        obs[7] = b - target[1]
        obs[8] = math.sin(field)
        obs[9] = math.cos(field)
    for i in range(obs.shape[0]):
        obs[i] = min(max(obs[i], -high[i]), high[i])


@njit(cache=True, inline="always")
def _target(b, t, amp, freq, phase, out):
    for i in range(2):
        out[i] = amp[b, i] * math.sin(2.0 * math.pi * freq[b, i] * t + phase[b, i])


@njit(cache=True)
def task_observe(
    quat, omega, istate, icfg, fcfg, n_rows, targ, plant, noise_block, high, es_out, obs_out
):
    """Observations (B, obs_dim) and Euler state (B, 6) of the current state."""
    R = np.empty((3, 3))
    target = np.empty(2)
    noise = np.empty(3)
    amp, freq, phase = targ[:, 0:2], targ[:, 2:4], targ[:, 4:6]
    level, sps, full = icfg[1], icfg[2], icfg[4]
    dt, theta1, estep = fcfg[1], fcfg[8], fcfg[9]
    for b in range(quat.shape[0]):
        _euler6(quat[b], omega[b], R, es_out[b])
        k = istate[b, 0]
        _target(b, k * dt, amp, freq, phase, target)
        j = k - istate[b, 2]
        for i in range(3):
            noise[i] = noise_block[b, j, i] * plant[b, 5]
        row = (istate[b, 1] + level * (k // sps)) % n_rows
        _observe(es_out[b], target, noise, full, high, theta1 + row * estep, obs_out[b])


# layout of the packed arrays of task_step (swm_gym.task builds them)
# icfg: torque_mode, level, sps, n_sub, full_obs, use_external
# fcfg: torque_scale, dt, u_sat, spin_cmd, half_period, error_scale_deg, effort_weight, workspace,
#       theta1 (electrical angle of row 1), electrical step per row
# istate (B, 3): k, row0, block_start;   gstate (B, 3): gamma_prev, gamma_unw, gamma_start
# plant (B, 6): I_t, I_t, I_a, friction, curve_scale, noise_sd;   targ (B, 6): amp, freq, phase
# fout (B, obs_dim + 6 + 3 + m_s): obs | reward, err_deg, lag, r_track, r_effort, satfrac |
#     t_ext (3) | currents (m_s);   iout (B, 2): termination code, clipped action components
@njit(cache=True, fastmath=FASTMATH)
def _task_one(
    b,
    actions,
    active,
    icfg,
    fcfg,
    expand,
    rows,
    S,
    X,
    table,
    istate,
    quat,
    omega,
    gstate,
    plant,
    targ,
    dist_block,
    external,
    noise_block,
    high,
    es,
    fout,
    iout,
    R,
    r,
    K,
    A,
    buf,
    Td,
    y,
    a,
    target,
    noise,
    du_acc,
    free,
    res,
):
    """The task step of env b (scratch arrays passed in)."""
    torque_mode, level, sps, n_sub, full, use_external = (
        icfg[0],
        icfg[1],
        icfg[2],
        icfg[3],
        icfg[4],
        icfg[5],
    )
    torque_scale, dt, u_sat, spin_cmd = fcfg[0], fcfg[1], fcfg[2], fcfg[3]
    half_period, error_scale_deg, effort_weight, workspace = fcfg[4], fcfg[5], fcfg[6], fcfg[7]
    m_s = S.shape[0]
    n_rows = rows.shape[0]
    nobs = high.shape[0]
    h = dt / n_sub
    amp, freq, phase = targ[:, 0:2], targ[:, 2:4], targ[:, 4:6]
    fo = fout[b]
    cur = fo[nobs + 9 :]
    t_ext = fo[nobs + 6 : nobs + 9]
    n_clip = 0
    effort = 0.0
    for i in range(a.shape[0]):
        v = actions[b, i]
        c = min(max(v, -1.0), 1.0)
        if c != v:
            n_clip += 1
        a[i] = c
        effort += c * c
    iout[b, 1] = n_clip
    k = istate[b, 0]
    row = (istate[b, 1] + level * (k // sps)) % n_rows
    if torque_mode:
        # inclination torque -> redistributed damped pseudo-inverse on the increments
        # (torque.inverse_torque(method="redistribute") with bounds -u_sat - u_spin,
        # u_sat - u_spin), then u = u_spin + du
        Td[0] = torque_scale * a[0]
        Td[1] = torque_scale * a[1]
        Td[2] = 0.0
        _rot(quat[b], R)
        _torque_matrix(R, S, X, table, 1.0, r, K)
        for j in range(m_s):
            du_acc[j] = 0.0
            free[j] = True
        for _it in range(m_s):
            for i in range(3):
                res[i] = Td[i]
                for j in range(m_s):
                    res[i] -= K[i, j] * du_acc[j]
            for i in range(3):
                for jj in range(3):
                    s = 0.0
                    for j in range(m_s):
                        if free[j]:
                            s += K[i, j] * K[jj, j]
                    A[i, jj] = s
            smin = math.sqrt(max(_min_eig_sym3(A), 0.0))
            ratio = min(max(smin / 1e-3, 0.0), 1.0)
            lam2 = 1e-6 * (1.0 - ratio * ratio)
            for i in range(3):
                A[i, i] += lam2
            _solve_sym3(A, res, y)
            hit = False
            any_free = False
            for j in range(m_s):
                if free[j]:
                    v = du_acc[j] + K[0, j] * y[0] + K[1, j] * y[1] + K[2, j] * y[2]
                    lo = -u_sat - rows[row, j]
                    hi = u_sat - rows[row, j]
                    if v < lo or v > hi:
                        free[j] = False
                        hit = True
                        v = min(max(v, lo), hi)
                    else:
                        any_free = True
                    du_acc[j] = v
            if not hit or not any_free:
                break
        for j in range(m_s):
            cur[j] = min(max(rows[row, j] + du_acc[j], -u_sat), u_sat)
    else:
        for j in range(m_s):
            uab = 0.0
            for i in range(a.shape[0]):
                uab += a[i] * expand[i, j]
            cur[j] = min(max(rows[row, j] * (1.0 + 2.0 * uab), -u_sat), u_sat)
    nsat = 0
    for j in range(m_s):
        if abs(cur[j]) >= u_sat - 1e-12:
            nsat += 1
    jb = k - istate[b, 2]
    for i in range(3):
        t_ext[i] = external[b, i] if use_external else dist_block[b, jb, i]
    if active[b]:
        _rk4_one(
            quat[b],
            omega[b],
            cur,
            t_ext,
            plant[b, 0:3],
            plant[b, 3],
            S,
            X,
            table,
            plant[b, 4],
            n_sub,
            h,
            R,
            r,
            K,
            buf,
        )
        k += 1
        istate[b, 0] = k
    _euler6(quat[b], omega[b], R, es[b])
    dg = (es[b, 2] - gstate[b, 0] + math.pi) % (2.0 * math.pi) - math.pi
    gstate[b, 1] += dg
    gstate[b, 0] = es[b, 2]
    t = k * dt
    _target(b, t, amp, freq, phase, target)
    ea = es[b, 0] - target[0]
    eb = es[b, 1] - target[1]
    e = math.degrees(math.sqrt(ea * ea + eb * eb))
    rt = 1.0 / (1.0 + (e / error_scale_deg) ** 2)
    re = -effort_weight * effort / a.shape[0]
    lag = gstate[b, 1] - gstate[b, 2] - spin_cmd * t
    finite = True
    for i in range(4):
        if not math.isfinite(quat[b, i]):
            finite = False
    for i in range(3):
        if not math.isfinite(omega[b, i]):
            finite = False
    if not finite:
        code = 3
    elif abs(es[b, 0]) > workspace or abs(es[b, 1]) > workspace:
        code = 1
    elif abs(lag) > half_period:
        code = 2
    else:
        code = 0
    iout[b, 0] = code
    fo[nobs] = -1.0 if code > 0 else rt + re
    fo[nobs + 1] = e
    fo[nobs + 2] = lag
    fo[nobs + 3] = rt
    fo[nobs + 4] = re
    fo[nobs + 5] = nsat / m_s
    jn = k - istate[b, 2]
    for i in range(3):
        noise[i] = noise_block[b, jn, i] * plant[b, 5]
    row_next = (istate[b, 1] + level * (k // sps)) % n_rows
    _observe(es[b], target, noise, full, high, fcfg[8] + row_next * fcfg[9], fo[:nobs])


@njit(cache=True)
def _task_chunk(
    lo,
    hi,
    actions,
    active,
    icfg,
    fcfg,
    expand,
    rows,
    S,
    X,
    table,
    istate,
    quat,
    omega,
    gstate,
    plant,
    targ,
    dist_block,
    external,
    noise_block,
    high,
    es,
    fout,
    iout,
):
    # envs lo..hi-1 with their own scratch arrays
    R, r, K, A = (
        np.empty((3, 3)),
        np.empty((X.shape[0], 3 + S.shape[0])),
        np.empty((3, S.shape[0])),
        np.empty((3, 3)),
    )
    buf, Td, y = np.empty((5, 7)), np.zeros(3), np.empty(3)
    a, target, noise = np.empty(actions.shape[1]), np.empty(2), np.empty(3)
    du_acc, free, res = np.empty(S.shape[0]), np.empty(S.shape[0], dtype=np.bool_), np.empty(3)
    for b in range(lo, hi):
        _task_one(
            b,
            actions,
            active,
            icfg,
            fcfg,
            expand,
            rows,
            S,
            X,
            table,
            istate,
            quat,
            omega,
            gstate,
            plant,
            targ,
            dist_block,
            external,
            noise_block,
            high,
            es,
            fout,
            iout,
            R,
            r,
            K,
            A,
            buf,
            Td,
            y,
            a,
            target,
            noise,
            du_acc,
            free,
            res,
        )


# Two entry points (numba's cache keys on the function, not on ``parallel``, so one Python
# function compiled both ways would share a cache entry).
@njit(cache=True)
def _task_step_serial(
    actions,
    active,
    icfg,
    fcfg,
    expand,
    rows,
    S,
    X,
    table,
    istate,
    quat,
    omega,
    gstate,
    plant,
    targ,
    dist_block,
    external,
    noise_block,
    high,
    es,
    fout,
    iout,
):
    _task_chunk(
        0,
        quat.shape[0],
        actions,
        active,
        icfg,
        fcfg,
        expand,
        rows,
        S,
        X,
        table,
        istate,
        quat,
        omega,
        gstate,
        plant,
        targ,
        dist_block,
        external,
        noise_block,
        high,
        es,
        fout,
        iout,
    )


@njit(cache=True, parallel=True)
def _task_step_parallel(
    actions,
    active,
    icfg,
    fcfg,
    expand,
    rows,
    S,
    X,
    table,
    istate,
    quat,
    omega,
    gstate,
    plant,
    targ,
    dist_block,
    external,
    noise_block,
    high,
    es,
    fout,
    iout,
):
    B = quat.shape[0]
    n = min(B, 64)
    for c in prange(n):
        _task_chunk(
            c * B // n,
            (c + 1) * B // n,
            actions,
            active,
            icfg,
            fcfg,
            expand,
            rows,
            S,
            X,
            table,
            istate,
            quat,
            omega,
            gstate,
            plant,
            targ,
            dist_block,
            external,
            noise_block,
            high,
            es,
            fout,
            iout,
        )


def task_step(*args) -> None:
    """One control period of the task for every env with ``active[b]`` (in place); argument
    layout above. Threads over envs from 64 envs on (identical results either way)."""
    fn = _task_step_parallel if args[10].shape[0] >= 64 else _task_step_serial
    fn(*args)
