"""Compiled twin of :mod:`swm_gym.control.observer`: the high-gain / extended-state observer's
measurement and correction (:func:`observer_update`) and its RK4 prediction of the nominal
Lagrangian model (:func:`observer_predict`, physics.lagrangian_nb), building blocks of the PD
kernel (control.feedback_nb). tests/test_controllers_compiled.py checks them against the reference.
"""

from __future__ import annotations

import math

from numba import njit

from swm_gym.control.context_nb import V_KV, V_KX, V_TX, V_XS, matvec, torque_matrix_at
from swm_gym.physics.lagrangian_nb import lagrangian_accel_one


@njit(cache=True, inline="always")
def observer_predict(m, n_sub, x1, x2, u, d, p1, p2, sc):
    """HighGainObserver.predict: (p1, p2) = the nominal model integrated from (x1, x2) over
    one period (RK4, n_sub substeps) under the currents u, plus the held acceleration d
    (observer.model_rhs + d at each stage). The four stages run in a loop (one inlined
    torque matrix), with the reference's arithmetic: stage s > 0 at x1 + f kx[s-1],
    kx[s] = x2 + f kv[s-1], f = h/2, h/2, h."""
    observer_predict_with(m, n_sub, x1, x2, u, d, p1, p2, sc, m.friction)


@njit(cache=True, inline="always")
def observer_predict_with(m, n_sub, x1, x2, u, d, p1, p2, sc, friction):
    """:func:`observer_predict` with the body-axis friction coefficients ``friction`` (3,)
    in place of the model's (the adaptive estimator's damping factor scales them)."""
    h = m.dt / n_sub
    v = sc.v
    kv, kx, xs, T = v[V_KV : V_KV + 4], v[V_KX : V_KX + 4], v[V_XS], v[V_TX]
    for i in range(3):
        p1[i] = x1[i]
        p2[i] = x2[i]
    for _ in range(n_sub):
        for st in range(4):
            if st == 0:
                for i in range(3):
                    kx[0, i] = p2[i]
                    xs[i] = p1[i]
            else:
                f = h if st == 3 else 0.5 * h
                for i in range(3):
                    kx[st, i] = p2[i] + f * kv[st - 1, i]
                    xs[i] = p1[i] + f * kx[st - 1, i]
            a, b, g = xs[0], xs[1], xs[2]
            torque_matrix_at(m, a, b, g, sc.R, sc.r, sc.Kx)
            matvec(sc.Kx, u, T)
            ks = kv[st]
            lagrangian_accel_one(a, b, g, kx[st], T, m.I_a, m.I_t, friction, ks)
            for i in range(3):
                ks[i] += d[i]
        for i in range(3):
            p1[i] = p1[i] + h / 6 * (kx[0, i] + 2 * kx[1, i] + 2 * kx[2, i] + kx[3, i])
            p2[i] = p2[i] + h / 6 * (kv[0, i] + 2 * kv[1, i] + 2 * kv[2, i] + kv[3, i])


@njit(cache=True, inline="always")
def observer_update(b, m, g, mi, mo, alpha, beta, gamma, y):
    """HighGainObserver.measurement and .update for env b: y (3,) the measurement (gamma
    unwrapped against the previous one), the corrected estimate into mo.x1, mo.x2 (mo.x3)."""
    fresh = mi.fresh[b]
    if fresh:
        yg = gamma
    else:
        d = (gamma - mi.y_prev[b, 2] + math.pi) % (2 * math.pi) - math.pi
        yg = mi.y_prev[b, 2] + d
    y[0] = alpha
    y[1] = beta
    y[2] = yg
    for i in range(3):
        r = y[i] - mi.pred_x1[b, i]
        mo.x1[b, i] = mi.pred_x1[b, i] + g.L[0] * r
        mo.x2[b, i] = mi.pred_x2[b, i] + g.L[1] * r
        if g.eso:
            mo.x3[b, i] = mi.pred_x3[b, i] + g.L[2] * r
    if g.eso:
        mo.x3[b, 2] = 0.0  # the spin is the drive's: no disturbance state on it
    if fresh:
        for i in range(3):
            mo.x1[b, i] = y[i]
            mo.x2[b, i] = 0.0
            if g.eso:
                mo.x3[b, i] = 0.0
        mo.x2[b, 2] = m.spin_rate
    for i in range(3):
        mo.y_prev[b, i] = y[i]
    mo.fresh[b] = False
