"""Compiled twin of :class:`swm_gym.control.predictor.Predicted` in front of a
:class:`~swm_gym.control.scheduled.ScheduledPID` (``pid-predicted``, ``pid-predicted-observer``):
the whole act of one env in one kernel (:class:`PredictedKernel`).

Per env it runs what the numpy composition runs, in the same order and with the same
arithmetic: the Kalman correction (observer_nb.observer_update), the row tracker
(predictor._track), the model periods over the commands in flight (the driver's currents at the
predicted pose, observer_nb.observer_predict), the full observation of the predicted state
(envs.layout.observe, clipped to the layout's bounds), the inner controller's act on it
(feedback_nb.pd_one with the shaper), the cancellation of the estimated disturbance and, with
no latency, the observer's prediction under the command sent. The measured spin angle and the
row's electrical angle are unpacked by numpy (``np.arctan2``, as predictor.Predicted does: its
last bit differs from libm's on about 1 % of arguments).

The driver's allocations after the first of an env start from the working set of the last one
on the same switching row (allocation_nb.bvls_warm: the result is a function of the final
working set alone, so the currents are the cold start's bit for bit but for degenerate data;
tests/test_predictor.py checks the kernel against the composition).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from swm_gym.control.context import obs_batch
from swm_gym.control.context_nb import (
    V_YM,
    Model,
    col,
    controller_scratch,
    spin_row,
)
from swm_gym.control.feedback_nb import PDConsts, PDMemory, pd_one
from swm_gym.control.observer_nb import currents_one, observer_predict, observer_update
from swm_gym.envs.layout import layout
from swm_gym.physics.binding import FASTMATH, RangeKernel, flat_bounds

__all__ = ["PredConsts", "PredMemory", "PredictedKernel"]

_c = np.ascontiguousarray
_TWO_PI = 2.0 * math.pi

# the full observation's entries by source (PredConsts.src)
_SOURCES = {
    "alpha": 0, "beta": 1, "alpha_dot": 2, "beta_dot": 3, "spin_rate": 4, "sin_gamma": 5,
    "cos_gamma": 6, "alpha_target": 7, "beta_target": 8, "alpha_error": 9, "beta_error": 10,
    "sin_field": 11, "cos_field": 12,
}  # fmt: skip


class PredConsts(NamedTuple):
    n: int  # s + D: the commands in flight
    n_sub: int  # RK4 substeps of the model period
    cancel: bool  # the estimated disturbance cancelled
    angles: np.ndarray  # (2,) int: the measured alpha, beta columns of the observation
    targets: np.ndarray  # (2,) int: its target columns
    src: np.ndarray  # (dim_full,) int: the full observation's entries (_SOURCES)
    high: np.ndarray  # (dim_full,) their bounds


class PredMemory(NamedTuple):
    acts: np.ndarray  # (B, n, 2) the commands sent, oldest first
    theta: np.ndarray  # (B,) the row tracker (predictor.RowTracker)
    age: np.ndarray  # (B,) int
    sps: np.ndarray  # (B,) int
    step: np.ndarray  # (B,)
    changed: np.ndarray  # (B,) bool


@njit(cache=True, inline="always")
def _wrap(x):
    return (x + math.pi) % _TWO_PI - math.pi


@njit(cache=True, inline="always")
def _ahead(pi, pm, b, j):
    # predictor._theta_ahead for env b, j periods after the last observation
    sps, age = pm.sps[b], pm.age[b]
    safe = max(sps, 1)
    n = (age + j) // safe - age // safe if sps > 0 else 0
    return pm.theta[b] + n * pm.step[b]


@njit(cache=True, inline="always")
def _copy3(src, dst):
    for i in range(3):
        dst[i] = src[i]


@njit(cache=True, fastmath=FASTMATH)
def _pred_one(b, obs, gam, th, m, pc, gi, go, mi, mo, pi, po, synth, inner_a, actions, sc, w):
    o = obs[b]
    alpha, beta = col(o, pc.angles[0]), col(o, pc.angles[1])
    theta = th[b]
    fresh = mi.fresh[b]
    observer_update(b, m, go, mi, mo, alpha, beta, gam[b], sc.v[V_YM])
    # the row tracker (predictor._track)
    d = _wrap(theta - pi.theta[b])
    change = abs(d) > 1e-6 and not fresh
    sps = pi.age[b] + 1 if change and pi.changed[b] else pi.sps[b]
    step = d if change else pi.step[b]
    po.age[b] = 0 if change or fresh else pi.age[b] + 1
    po.changed[b] = (pi.changed[b] or change) and not fresh
    po.sps[b] = 0 if fresh else sps
    po.step[b] = 0.0 if fresh else step
    po.theta[b] = theta
    x1, x2, x3 = mo.x1[b], mo.x2[b], mo.x3[b]
    p1, p2, q1, q2, T = w[0], w[1], w[2], w[3], w[4]
    u = w[5]
    n = pc.n
    last = -1
    tp = theta
    if n > 0:
        # the observer's prediction for its next measurement: the command acting in the
        # measured period on its row; then the rest in flight (Predicted.predict)
        last = currents_one(m, pi.acts[b, 0, 0], pi.acts[b, 0, 1], theta, x1, u, sc, T, last)
        observer_predict(m, pc.n_sub, x1, x2, u, x3, mo.pred_x1[b], mo.pred_x2[b], sc)
        _copy3(x3, mo.pred_x3[b])
        _copy3(mo.pred_x1[b], p1)
        _copy3(mo.pred_x2[b], p2)
        for j in range(1, n):
            tj = _ahead(pi, po, b, j)
            last = currents_one(m, pi.acts[b, j, 0], pi.acts[b, j, 1], tj, p1, u, sc, T, last)
            observer_predict(m, pc.n_sub, p1, p2, u, x3, q1, q2, sc)
            _copy3(q1, p1)
            _copy3(q2, p2)
        tp = _ahead(pi, po, b, n)
    else:
        _copy3(x1, p1)
        _copy3(x2, p2)
    # the full observation of the predicted state (envs.layout.observe, exact sensor)
    t0, t1 = col(o, pc.targets[0]), col(o, pc.targets[1])
    s = synth[b]
    for k in range(pc.src.shape[0]):
        c = pc.src[k]
        if c == 0:
            v = p1[0]
        elif c == 1:
            v = p1[1]
        elif c == 2:
            v = p2[0]
        elif c == 3:
            v = p2[1]
        elif c == 4:
            v = p2[2]
        elif c == 5:
            v = math.sin(p1[2])
        elif c == 6:
            v = math.cos(p1[2])
        elif c == 7:
            v = t0
        elif c == 8:
            v = t1
        elif c == 9:
            v = p1[0] - t0
        elif c == 10:
            v = p1[1] - t1
        elif c == 11:
            v = math.sin(tp)
        else:
            v = math.cos(tp)
        h = pc.high[k]
        s[k] = min(max(v, -h), h)
    pd_one(b, synth, m, gi, mi, mo, inner_a, sc)
    if gi.ripple or gi.predictive:  # its allocations ended on the row it read
        last = spin_row(m, math.atan2(s_col(s, pc.src, 11), s_col(s, pc.src, 12)))
    a0, a1 = inner_a[b, 0], inner_a[b, 1]
    ts = m.torque_scale
    if pc.cancel:
        # the estimated disturbance acceleration in generalized moments at the predicted
        # pose (lagrangian.mass_matrix), as the torque request (torque_for_moments)
        cb, sb = math.cos(p1[1]), math.sin(p1[1])
        m00 = m.I_t * (cb * cb) + m.I_a * (sb * sb)  # numpy squares by multiplying
        T0 = m00 * x3[0]
        T1 = (m.I_t * x3[1]) / math.cos(p1[0])
        a0 = min(max(a0 - min(max(T0 / ts, -1.0), 1.0), -1.0), 1.0)
        a1 = min(max(a1 - min(max(T1 / ts, -1.0), 1.0), -1.0), 1.0)
    actions[b, 0] = a0
    actions[b, 1] = a1
    if n == 0:  # no latency: the command sent now acts in this period
        currents_one(m, a0, a1, theta, x1, u, sc, T, last)
        observer_predict(m, pc.n_sub, x1, x2, u, x3, mo.pred_x1[b], mo.pred_x2[b], sc)
        _copy3(x3, mo.pred_x3[b])
    else:
        for j in range(n - 1):
            po.acts[b, j, 0] = pi.acts[b, j + 1, 0]
            po.acts[b, j, 1] = pi.acts[b, j + 1, 1]
        po.acts[b, n - 1, 0] = a0
        po.acts[b, n - 1, 1] = a1


@njit(cache=True, inline="always")
def s_col(s, src, code):
    # the entry of source ``code`` in the synthesized row s
    for k in range(src.shape[0]):
        if src[k] == code:
            return s[k]
    return 0.0


_P0, _P1, _P2, _P3, _P4, _P5, _P6, _P7, _P8 = flat_bounds(
    5, Model, PredConsts, PDConsts, PDConsts, PDMemory, PDMemory, PredMemory, PredMemory
)


@njit(cache=True, nogil=True)
def _pred_range(*args):
    # envs args[0]..args[1]-1: obs, gamma, theta, then the tuples, synth, inner actions, actions
    m = Model(*args[_P0:_P1])
    pc = PredConsts(*args[_P1:_P2])
    gi = PDConsts(*args[_P2:_P3])
    go = PDConsts(*args[_P3:_P4])
    mi = PDMemory(*args[_P4:_P5])
    mo = PDMemory(*args[_P5:_P6])
    pi = PredMemory(*args[_P6:_P7])
    po = PredMemory(*args[_P7:_P8])
    synth, inner_a, actions = args[_P8:]
    sc = controller_scratch(m.stator_cols.shape[1], m.rotor_axes.shape[0])
    w = np.empty((6, max(3, m.stator_cols.shape[1])))
    for b in range(args[0], args[1]):
        _pred_one(b, args[2], args[3], args[4], m, pc, gi, go, mi, mo, pi, po, synth,
                  inner_a, actions, sc, w)  # fmt: skip


class PredictedKernel:
    """The compiled act of a :class:`~swm_gym.control.predictor.Predicted` whose inner
    controller is a compiled :class:`~swm_gym.control.scheduled.ScheduledPID` on full
    observations without an observer (module doc)."""

    def __init__(self, pred: Any, num_threads: int | str | None = None):
        inner = pred.inner
        k = inner._kernel
        self.mode = pred.ctx.observation_mode
        lay, full = layout(self.mode), layout("full")
        self.dim = lay.dim
        sfx = "" if lay.has("alpha") else "_meas"
        meas = f"alpha{sfx}"
        # the spin angle's and the row's (sin, cos) columns, unpacked by numpy (module doc)
        self._angle_cols = tuple(
            (lay.index(f"sin_{n}"), lay.index(f"cos_{n}")) for n in (f"gamma{sfx}", "field")
        )
        ob = pred.observer
        L = np.zeros(3)
        L[: len(ob.L)] = ob.L
        self.model = k.model
        self.consts = PredConsts(
            n=pred.s + pred.D,
            n_sub=int(ob.n_sub),
            cancel=bool(pred.cancel_disturbance),
            angles=np.array([lay.index(meas), lay.index(meas.replace("alpha", "beta"))]),
            targets=np.array([lay.index("alpha_target"), lay.index("beta_target")]),
            src=np.array([_SOURCES[n] for n in full.names], dtype=np.int64),
            high=_c(full.high, dtype=np.float64),
        )
        go = k.consts._replace(L=L, eso=True, observer=True, observer_rates=True)
        self._const = (*self.model, *self.consts, *k.consts, *go)
        self._dim_full = full.dim
        self._fn = RangeKernel(_pred_range, num_threads)

    def act(self, obs: np.ndarray, state: Any):
        """(actions (B, 2), observer (x1, x2, y_prev, pred_x1, pred_x2, fresh, x3, pred_x3),
        commands in flight (B, n, 2), rows (theta, age, sps, step, changed), inner (ref,
        ref_rate, started, integral)) for observations (B, dim) and the PredictedState
        ``state``."""
        o = obs_batch(obs, self.mode, self.dim)
        B = o.shape[0]
        (sg, cg), (sf, cf) = self._angle_cols
        gamma, theta = np.arctan2(o[:, sg], o[:, cg]), np.arctan2(o[:, sf], o[:, cf])
        ob, rows, sh = state.observer, state.rows, state.inner
        integral = sh.inner.integral
        if integral.shape[0] != B:
            raise ValueError(f"state: for {integral.shape[0]} envs, obs has {B}")
        mi = PDMemory(_c(integral), _c(ob.x1), _c(ob.x2), _c(ob.y_prev), _c(ob.pred_x1),
                      _c(ob.pred_x2), _c(ob.fresh), _c(ob.x3), _c(ob.pred_x3), _c(sh.ref),
                      _c(sh.ref_rate), _c(sh.started))  # fmt: skip
        blk = np.empty((7, B, 3))
        two = np.empty((4, B, 2))  # integral, ref, ref_rate, inner actions
        mo = PDMemory(two[0], blk[0], blk[1], blk[2], blk[3], blk[4], np.empty(B, np.bool_),
                      blk[5], blk[6], two[1], two[2], np.empty(B, np.bool_))  # fmt: skip
        pi = PredMemory(_c(state.actions), _c(rows.theta), _c(rows.age), _c(rows.sps),
                        _c(rows.step), _c(rows.changed))  # fmt: skip
        po = PredMemory(np.empty_like(pi.acts), np.empty(B), np.empty(B, np.int64),
                        np.empty(B, np.int64), np.empty(B), np.empty(B, np.bool_))  # fmt: skip
        synth = np.empty((B, self._dim_full))
        actions = np.empty((B, 2))
        self._fn.get(B)(o, gamma, theta,
                        *self._const, *mi, *mo, *pi, *po, synth, two[3], actions)  # fmt: skip
        observer = (mo.x1, mo.x2, mo.y_prev, mo.pred_x1, mo.pred_x2, mo.fresh, mo.x3, mo.pred_x3)
        inner = (mo.ref, mo.ref_rate, mo.started, mo.integral)
        return actions, observer, po.acts, po[1:], inner
