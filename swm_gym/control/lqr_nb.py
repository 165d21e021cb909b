"""Compiled twin of :mod:`swm_gym.control.lqr`: the LQI act for B envs in one call on the predictive
torque (control.feedback_nb); :class:`LQRKernel` is its binding. tests/test_controllers_compiled.py
checks it against the numpy reference.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from swm_gym.control.context import obs_batch
from swm_gym.control.context_nb import (
    COL_ADOT,
    COL_ALPHA,
    COL_AT,
    COL_BDOT,
    COL_BETA,
    COL_BT,
    COL_CF,
    COL_CG,
    COL_SF,
    COL_SG,
    COL_SPIN,
    CUR_USPIN,
    V_QFB,
    V_RATES,
    V_T,
    V_V3,
    V_YM,
    Model,
    clip1,
    col,
    controller_scratch,
    model_consts,
    row_currents,
)
from swm_gym.control.feedback_nb import predictive_torque
from swm_gym.control.scheduled_nb import shaper_step
from swm_gym.envs.layout import layout
from swm_gym.physics.binding import FASTMATH, RangeKernel
from swm_gym.physics.lagrangian_nb import mass_times_one

_c = np.ascontiguousarray


class LQRConsts(NamedTuple):
    """The LQI design and the shaper (:class:`LQRKernel`)."""

    K: np.ndarray  # (2, n) state feedback, states e, e', int e (, a)
    lag: bool  # the lag state a is in the design (tau > 0)
    lag_f: float  # exp(-dt / tau)
    integral_limit: float  # [rad s]
    iterations: int  # of the predictive torque
    v_max: float
    a_max: float


class LQRMemory(NamedTuple):
    ref: np.ndarray  # (B, 2)
    ref_rate: np.ndarray  # (B, 2)
    started: np.ndarray  # (B,) bool
    integral: np.ndarray  # (B, 2)
    accel: np.ndarray  # (B, 2)


@njit(cache=True, fastmath=FASTMATH)
def _lqr_one(b, obs, m, g, mi, mo, actions, sc):
    """LQR.act for env b: v = -K [e, e', int e (, a)] on the predictive torque."""
    o = obs[b]
    c = m.cols
    q = (col(o, c[COL_ALPHA]), col(o, c[COL_BETA]))
    tg = (col(o, c[COL_AT]), col(o, c[COL_BT]))
    qd = (col(o, c[COL_ADOT]), col(o, c[COL_BDOT]))
    gamma = math.atan2(col(o, c[COL_SG]), col(o, c[COL_CG]))
    theta = math.atan2(col(o, c[COL_SF]), col(o, c[COL_CF]))
    x = sc.lqi
    for i in range(2):
        r, rd = (mi.ref[b, i], mi.ref_rate[b, i]) if mi.started[b] else (q[i], 0.0)
        r, rd = shaper_step(r, rd, tg[i], m.dt, g.v_max, g.a_max)
        mo.ref[b, i] = r
        mo.ref_rate[b, i] = rd
        e = q[i] - r
        x[i] = e
        x[2 + i] = qd[i] - rd
        x[4 + i] = min(max(mi.integral[b, i] + e * m.dt, -g.integral_limit), g.integral_limit)
        x[6 + i] = mi.accel[b, i]
    mo.started[b] = True
    K = g.K
    v = sc.v
    v3 = v[V_V3]
    for i in range(2):
        s = 0.0
        for j in range(K.shape[1]):  # 6 states, 8 with the lag
            s += -x[j] * K[i, j]
        v3[i] = s
    v3[2] = 0.0
    y, rates, T, Qfb = v[V_YM], v[V_RATES], v[V_T], v[V_QFB]
    y[0], y[1], y[2] = q[0], q[1], gamma
    rates[0], rates[1], rates[2] = qd[0], qd[1], col(o, c[COL_SPIN])
    mass_times_one(y[1], v3, m.I_a, m.I_t, Qfb)
    u_spin = sc.cur[CUR_USPIN]
    row_currents(m, theta, u_spin)
    i0, i1 = x[4], x[5]
    predictive_torque(m, y[0], y[1], y[2], rates, u_spin, Qfb[0], Qfb[1], g.iterations, T, sc)
    ts = m.torque_scale
    if abs(T[0]) >= ts or abs(T[1]) >= ts:  # anti-windup
        i0, i1 = mi.integral[b, 0], mi.integral[b, 1]
    mo.integral[b, 0] = i0
    mo.integral[b, 1] = i1
    for i in range(2):
        a = mi.accel[b, i]
        if g.lag:  # the lag state, integrated from the command (exact for a held v)
            a = g.lag_f * a + (1 - g.lag_f) * v3[i]
        mo.accel[b, i] = a
    actions[b, 0] = clip1(T[0] / ts)
    actions[b, 1] = clip1(T[1] / ts)


@njit(cache=True)
def _lqr_chunk(lo, hi, obs, m, g, mi, mo, actions):
    sc = controller_scratch(m.stator_cols.shape[1], m.rotor_axes.shape[0])
    for b in range(lo, hi):
        _lqr_one(b, obs, m, g, mi, mo, actions, sc)


_LQ1 = 3 + len(Model._fields)  # args: lo, hi, obs, Model, LQRConsts, LQRMemory in, out, a
_LQ2 = _LQ1 + len(LQRConsts._fields)
_LQ3 = _LQ2 + len(LQRMemory._fields)
_LQ4 = _LQ3 + len(LQRMemory._fields)


@njit(cache=True, nogil=True)
def _lqr_range(*args):
    _lqr_chunk(
        args[0],
        args[1],
        args[2],
        Model(*args[3:_LQ1]),
        LQRConsts(*args[_LQ1:_LQ2]),
        LQRMemory(*args[_LQ2:_LQ3]),
        LQRMemory(*args[_LQ3:_LQ4]),
        args[_LQ4],
    )


class LQRKernel:
    """The compiled act of a :class:`swm_gym.control.lqr.LQR`."""

    def __init__(self, lqr: Any, num_threads: int | str | None = None):
        ctx = lqr.ctx
        d = lqr.design
        self.model = model_consts(ctx)
        self.mode = ctx.observation_mode
        self.dim = layout(self.mode).dim
        tau = float(d["tau"])
        self.consts = LQRConsts(
            K=np.ascontiguousarray(d["K"], dtype=np.float64),
            lag=tau > 0,
            lag_f=math.exp(-ctx.dt / tau) if tau > 0 else 0.0,
            integral_limit=float(lqr.integral_limit),
            iterations=3,
            v_max=float(lqr.shaper.v_max),
            a_max=float(lqr.shaper.a_max),
        )
        self._fn = RangeKernel(_lqr_range, num_threads)
        self._const = (*self.model, *self.consts)

    def act(self, obs: np.ndarray, state: Any) -> tuple[np.ndarray, tuple]:
        """(actions (B, 2), the LQRState fields) for observations (B, dim)."""
        o = obs_batch(obs, self.mode, self.dim)
        B = o.shape[0]
        st = state
        st_in = (_c(st.ref), _c(st.ref_rate), _c(st.started), _c(st.integral), _c(st.accel))
        blk = np.empty((5, B, 2))  # ref, ref_rate, integral, accel, actions
        st_out = (blk[0], blk[1], np.empty(B, dtype=np.bool_), blk[2], blk[3])
        self._fn.get(B)(o, *self._const, *st_in, *st_out, blk[4])
        return blk[4], st_out
