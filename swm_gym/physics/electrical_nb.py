"""Compiled twin of :mod:`swm_gym.physics.electrical`: the rotor with coil dynamics.

:func:`rk4_period_electrical` advances (attitude, rates, coil currents, current-loop
integrators) of B rotors by one control period, the same model and integrator as
``electrical.rk4_step``; :func:`rk4_one_el` is one rotor's (envs.task_nb).
tests/test_electrical.py checks these against the numpy reference.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from swm_gym.physics.binding import FASTMATH
from swm_gym.physics.dynamics_nb import rigid_body_rates
from swm_gym.physics.geometry_nb import quat_matrix
from swm_gym.physics.torque_nb import cogging_torque3, torque_matrix_one

# el's entries (electrical_params_array): R, L, w_c, V_s, voltage mode, then with iron terms
# (physics.iron; v0 has none and its arithmetic is unchanged) the cogging scale, the
# hysteresis drag T_h and its smoothing rate w_h, the number of eddy terms, the skin fit's
# X0 and M, and (c_n, kappa_n) per eddy term
EL_IRON = 5

__all__ = ["electrical_params_array", "rk4_one_el", "rk4_period_electrical"]


@njit(cache=True, inline="always")
def _deriv_el(
    q, om, cur, z, cmd, T_ext, inertia, friction, el, rc, St, X, table, scale, R, r, K, d
):
    # electrical.derivatives for one rotor: d[0:4] dq, d[4:7] dw, d[7:7+m] di, d[7+m:7+2m] dz;
    # el = (R, L, w_c, V_s, voltage_mode, iron terms...), rc (m,) the pairs' resistances (the
    # plant's: R(T) with the thermal model; el's R is the current loop's design value)
    quat_matrix(q, R)
    torque_matrix_one(R, St, X, table, scale, r, K)
    _deriv_el_k(q, om, cur, z, cmd, T_ext, inertia, friction, el, rc, St, X, table, R, r, K, d)


@njit(cache=True, inline="always")
def iron_torque3(el, St, table, R, r, w2):
    # the stator-frame torque of the iron terms (physics.iron): the cogging and the iron-loss
    # drag about the body's spin axis (R's third column), tau_z = -(T_h tanh(w/w_h) + sum_n
    # c_n w F(kappa_n sqrt|w|)), F(x) = (1 + (x/X0)^(2M))^(-1/(2M))
    t0 = 0.0
    t1 = 0.0
    t2 = 0.0
    cs = el[EL_IRON]
    if cs != 0.0:
        c0, c1, c2 = cogging_torque3(St, table, r)
        t0 += cs * c0
        t1 += cs * c1
        t2 += cs * c2
    drag = el[EL_IRON + 1] * math.tanh(w2 / el[EL_IRON + 2])
    ne = int(el[EL_IRON + 3])
    if ne > 0:
        x0 = el[EL_IRON + 4]
        p = 2.0 * el[EL_IRON + 5]
        sw = math.sqrt(abs(w2))
        for n in range(ne):
            x = el[EL_IRON + 6 + 2 * n + 1] * sw
            drag += el[EL_IRON + 6 + 2 * n] * w2 * (1.0 + (x / x0) ** p) ** (-1.0 / p)
    t0 -= R[0, 2] * drag
    t1 -= R[1, 2] * drag
    t2 -= R[2, 2] * drag
    return t0, t1, t2


@njit(cache=True, inline="always")
def _deriv_el_k(q, om, cur, z, cmd, T_ext, inertia, friction, el, rc, St, X, table, R, r, K, d):
    # _deriv_el with the torque matrix K at q given (R = R(q); r the scratch torque_matrix_one
    # filled at q)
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
    if el.shape[0] > EL_IRON:
        a0, a1, a2 = iron_torque3(el, St, table, R, r, w2)
        T0 += a0
        T1 += a1
        T2 += a2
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
        d[7 + j] = (v - rc[j] * ij - e) / ind
        d[7 + m + j] = 0.0 if vmode else res * wc * (cmd[j] - ij) + wc * (v - vc)
    rigid_body_rates(q, om, R, T0, T1, T2, inertia, friction, d[0:4], d[4:7])


@njit(cache=True, fastmath=FASTMATH)
def rk4_one_el(
    q,
    om,
    cur,
    z,
    cmd,
    T_ext,
    inertia,
    friction,
    el,
    rc,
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
    (electrical.rk4_step); rc (m,) the pairs' resistances. buf (6, 7 + 2 m): rows 0-3 the
    stages, 4 the stage state, 5 the start state. use_k0: K0 is the torque matrix at the
    starting q (used by the first stage)."""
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
                quat_matrix(src[0:4], R)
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
                    rc,
                    St,
                    X,
                    table,
                    R,
                    r,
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
                rc,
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
    rc = np.full(m, el[0])  # no thermal model here: the nominal resistance
    no_k0 = n_sub < 0  # False, typed bool: see _rk4_chunk
    for b in range(quat.shape[0]):
        rk4_one_el(
            quat[b],
            omega[b],
            cur[b],
            z[b],
            cmd[b],
            T_ext[b],
            inertia[b],
            friction[b],
            el,
            rc,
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
    """(R, L, w_c, V_s, voltage_mode) of params.electrical, the kernels' ``el`` argument, and
    the iron terms after them when params.iron has any (EL_IRON)."""
    ep = params.electrical
    base = [ep.resistance, ep.inductance, ep.omega_c, ep.supply_voltage, float(voltage_mode)]
    iron = getattr(params, "iron", None)
    if iron is None or not iron.active:
        return np.array(base)
    from swm_gym.physics.iron import SKIN_M, SKIN_X0

    loss = iron.loss()
    tail = [1.0 if iron.cogging_curve() is not None else 0.0, loss.T_h, loss.w_h]
    tail += [float(len(loss.eddy)), SKIN_X0, SKIN_M]
    for c, kappa in loss.eddy:
        tail += [c, kappa]
    return np.array(base + tail)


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
