"""Compiled twin of :mod:`swm_gym.control.observer`: the high-gain / extended-state observer's
measurement and correction (:func:`observer_update`) and its RK4 prediction of the nominal
Lagrangian model (:func:`observer_predict`, physics.lagrangian_nb), building blocks of the PD
kernel (control.feedback_nb). tests/test_controllers_compiled.py checks them against the reference.

:class:`ModelStep`: the model periods of the controllers whose estimators are numpy
(control.adaptive's GainEstimator, control.predictor's Predicted): the currents the env's driver
applies for a command (:meth:`ModelStep.currents`: context.allocate_currents) and the observer's
prediction under them (:meth:`ModelStep.periods`: HighGainObserver.predict), optionally with the
currents' torque scaled by a gain g and the friction by a damping factor h, several (g, h) per env
in one call (the adaptive estimate and its two forward differences). tests/test_adaptive.py and
tests/test_predictor.py check both against the numpy pieces.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from swm_gym.control.context_nb import (
    CUR_DU,
    CUR_U,
    CUR_USPIN,
    V_KV,
    V_KX,
    V_TX,
    V_XS,
    allocate_m,
    clip1,
    controller_scratch,
    matvec,
    model_consts,
    row_currents,
    torque_matrix_at,
)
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


@njit(cache=True, inline="always")
def currents_one(m, a0, a1, theta, pose, out, sc, T, last_row):
    """out (m_s,): the spin row of theta plus the allocation at pose (XYZ angles) of the
    torque request of the action (a0, a1), clipped to the coils' limit; warm from the last
    allocation where it was on the same row ``last_row`` (its bounds are this one's; -1:
    cold). Returns this allocation's row."""
    u_spin, du = sc.cur[CUR_USPIN], sc.cur[CUR_DU]
    row = row_currents(m, theta, u_spin)
    torque_matrix_at(m, pose[0], pose[1], pose[2], sc.R, sc.r, sc.K0)
    T[0] = m.torque_scale * clip1(a0)
    T[1] = m.torque_scale * clip1(a1)
    T[2] = 0.0
    allocate_m(m, sc.K0, T, u_spin, du, sc, row == last_row)
    for j in range(u_spin.shape[0]):
        out[j] = min(max(u_spin[j] + du[j], -m.u_sat), m.u_sat)
    return row


@njit(cache=True)
def _currents(m, a, theta, pose, out, sc, T):
    # out[b] (m_s,): currents_one for env b, cold
    for b in range(a.shape[0]):
        currents_one(m, a[b, 0], a[b, 1], theta[b], pose[b], out[b], sc, T, -1)


@njit(cache=True)
def _periods(m, n_sub, x1, x2, u, d, gs, hs, p1, p2, sc, fr):
    # p1[k, b], p2[k, b] (3,): env b's period from (x1[b], x2[b]) under the currents
    # gs[k, b] u[b] with the friction hs[k, b] x the model's, plus the held acceleration d[b]
    ug = sc.cur[CUR_U]
    n_var, n_env = gs.shape
    for b in range(n_env):
        for k in range(n_var):
            for j in range(u.shape[1]):
                ug[j] = gs[k, b] * u[b, j]
            for i in range(3):
                fr[i] = hs[k, b] * m.friction[i]
            observer_predict_with(m, n_sub, x1[b], x2[b], ug, d[b], p1[k, b], p2[k, b], sc, fr)


def _f(x) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.float64)


class ModelStep:
    """The compiled model pieces for the context ``ctx`` (its curve as the kernels tabulate it,
    its allocator and torque scale) with ``n_sub`` RK4 substeps per period."""

    def __init__(self, ctx, n_sub: int):
        self.model = m = model_consts(ctx)
        self.n_sub = int(n_sub)
        self.scratch = controller_scratch(m.stator_cols.shape[1], m.rotor_axes.shape[0])
        self._T = np.empty(3)
        self._fr = np.empty(3)

    def currents(self, a, theta, pose) -> np.ndarray:
        """(B, m_s): what context.allocate_currents(ctx, pose, spin_row_currents(ctx, theta),
        torque_from_action(a, ctx.torque_scale)) gives, for actions a (B, 2), electrical
        angles theta (B,) and XYZ poses (B, 3)."""
        out = np.empty((len(a), self.model.stator_cols.shape[1]))
        _currents(self.model, _f(a), _f(theta), _f(pose), out, self.scratch, self._T)
        return out

    def periods(self, x1, x2, u, d, gs=None, hs=None):
        """(p1, p2), each (K, B, 3): the period from (x1, x2) (B, 3) under the currents u
        (B, m_s) plus the held accelerations d (B, 3), for the K gain and damping rows gs, hs
        (K, B) (None: one row of 1, the nominal model)."""
        ones = np.ones((1, len(x1)))
        gs = ones if gs is None else _f(gs)
        hs = ones if hs is None else _f(hs)
        p1 = np.empty((*gs.shape, 3))
        p2 = np.empty((*gs.shape, 3))
        _periods(self.model, self.n_sub, _f(x1), _f(x2), _f(u), _f(d), gs, hs, p1, p2,
                 self.scratch, self._fr)  # fmt: skip
        return p1, p2
