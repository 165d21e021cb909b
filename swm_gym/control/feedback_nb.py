"""Compiled twin of :mod:`swm_gym.control.feedback`: the act of the PD family for B envs in one
call (pd, pd-tuned, pid, the observer and ESO variants, pd-torque-level and, with the shaper,
pid-scheduled of control.scheduled), with the predictive torque (:func:`predictive_torque`).
:class:`PDKernel` is its binding (physics.binding.RangeKernel: serial or threaded ranges).
tests/test_controllers_compiled.py checks every controller against the numpy reference.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from swm_gym.control.context import PERIOD_NODES, obs_batch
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
    CUR_DU,
    CUR_U,
    CUR_USPIN,
    V_ACC,
    V_ANGM,
    V_D,
    V_NACC,
    V_NODE,
    V_NRATE,
    V_P1,
    V_P2,
    V_Q,
    V_QFB,
    V_RATES,
    V_T,
    V_TINC,
    V_TM,
    V_TSP,
    V_V3,
    V_YM,
    Model,
    allocate_m,
    clip1,
    col,
    controller_scratch,
    feedforward_torque,
    matvec,
    model_consts,
    row_currents,
    torque_matrix_at,
)
from swm_gym.control.observer import ObserverState
from swm_gym.control.observer_nb import observer_predict, observer_update
from swm_gym.control.scheduled_nb import shaper_step
from swm_gym.envs.layout import layout
from swm_gym.physics.binding import FASTMATH, RangeKernel
from swm_gym.physics.lagrangian_nb import (
    generalized_force_one,
    lagrangian_accel_one,
    mass_times_one,
)

_c = np.ascontiguousarray


@njit(cache=True, inline="always")
def predictive_torque(m, a0, b0, g0, rates, u_spin, Qd0, Qd1, iterations, T, sc):
    """feedback.predictive_torque: T (3,) whose total moments at mid-period equal
    (Qd0, Qd1), from the measured angles (a0, b0, g0) and rates (3,). Leaves K at the
    measured pose in sc.K0 and the last allocation in sc.cur[CUR_DU] and sc.iwork (the
    observer's allocation reuses them). The allocations after the first start from the
    previous one's working set (allocation_nb.bvls_warm)."""
    dt = m.dt
    K0, Km = sc.K0, sc.Km
    Tsp, acc, ang_m, Tm, Q = sc.v[V_TSP], sc.v[V_ACC], sc.v[V_ANGM], sc.v[V_TM], sc.v[V_Q]
    u, du = sc.cur[CUR_U], sc.cur[CUR_DU]
    torque_matrix_at(m, a0, b0, g0, sc.R, sc.r, K0)
    matvec(K0, u_spin, Tsp)
    lagrangian_accel_one(a0, b0, g0, rates, Tsp, m.I_a, m.I_t, m.friction, acc)
    acc[0] = 0.0  # the tilt acceleration is left to the feedback
    acc[1] = 0.0
    ang_m[0] = a0 + 0.5 * dt * rates[0] + 0.125 * dt * dt * acc[0]
    ang_m[1] = b0 + 0.5 * dt * rates[1] + 0.125 * dt * dt * acc[1]
    ang_m[2] = g0 + 0.5 * dt * rates[2] + 0.125 * dt * dt * acc[2]
    am, bm = ang_m[0], ang_m[1]
    torque_matrix_at(m, am, bm, ang_m[2], sc.R, sc.r, Km)
    c0 = math.cos(a0)
    # the moments of the spin currents alone (du = 0), then the fixed-point corrections
    matvec(Km, u_spin, Tm)
    generalized_force_one(am, bm, Tm, Q)
    T[0] = Qd0 - Q[0]
    T[1] = (Qd1 - Q[1]) / c0
    T[2] = 0.0
    for it in range(iterations):
        allocate_m(m, K0, T, u_spin, du, sc, it > 0)
        for j in range(u.shape[0]):
            u[j] = u_spin[j] + du[j]
        matvec(Km, u, Tm)
        generalized_force_one(am, bm, Tm, Q)
        T[0] = T[0] + (Qd0 - Q[0])
        T[1] = T[1] + (Qd1 - Q[1]) / c0


@njit(cache=True, inline="always")
def _node_accel(m, u_spin, du, nodes, sc):
    # the end-position-weighted tilt acceleration over the period's nodes into sc.v[V_NACC]
    u, Tm, acc, out = sc.cur[CUR_U], sc.v[V_TM], sc.v[V_ACC], sc.v[V_NACC]
    for j in range(u.shape[0]):
        u[j] = u_spin[j] + du[j]
    out[0] = 0.0
    out[1] = 0.0
    for i in range(nodes.shape[0]):
        pose, rate = sc.v[V_NODE + i], sc.v[V_NRATE + i]
        matvec(sc.Kn[i], u, Tm)
        lagrangian_accel_one(pose[0], pose[1], pose[2], rate, Tm, m.I_a, m.I_t, m.friction, acc)
        out[0] += nodes[i, 1] * acc[0]
        out[1] += nodes[i, 1] * acc[1]


@njit(cache=True, inline="always")
def period_torque(m, a0, b0, g0, rates, u_spin, v0, v1, iterations, nodes, T, sc):
    """feedback.period_torque: T (3,), held over the period, whose end-position-weighted tilt
    acceleration of the nominal Lagrangian equals (v0, v1), from the measured angles
    (a0, b0, g0) and rates (3,); ``nodes`` (3, 2): context.PERIOD_NODES. Leaves K at the
    measured pose in sc.K0 and the last allocation in sc.cur[CUR_DU] and sc.iwork, as
    :func:`predictive_torque` does."""
    dt = m.dt
    K0 = sc.K0
    Tsp, acc, du = sc.v[V_TSP], sc.v[V_ACC], sc.cur[CUR_DU]
    torque_matrix_at(m, a0, b0, g0, sc.R, sc.r, K0)
    matvec(K0, u_spin, Tsp)
    lagrangian_accel_one(a0, b0, g0, rates, Tsp, m.I_a, m.I_t, m.friction, acc)
    acc[0] = v0
    acc[1] = v1
    ang = (a0, b0, g0)
    for i in range(nodes.shape[0]):
        t = nodes[i, 0] * dt
        pose, rate = sc.v[V_NODE + i], sc.v[V_NRATE + i]
        for k in range(3):
            pose[k] = ang[k] + t * rates[k] + 0.5 * t * t * acc[k]
            rate[k] = rates[k] + t * acc[k]
        torque_matrix_at(m, pose[0], pose[1], pose[2], sc.R, sc.r, sc.Kn[i])
    # the tilt mass block at mid-period (M12 = 0): the corrections' generalized moments
    bm = b0 + 0.5 * dt * rates[1] + 0.125 * dt * dt * acc[1]
    cb, sb = math.cos(bm), math.sin(bm)
    m00 = m.I_t * cb * cb + m.I_a * sb * sb
    c0 = math.cos(a0)
    out = sc.v[V_NACC]
    for j in range(du.shape[0]):
        du[j] = 0.0
    _node_accel(m, u_spin, du, nodes, sc)
    T[0] = m00 * (v0 - out[0])
    T[1] = m.I_t * (v1 - out[1]) / c0
    T[2] = 0.0
    for it in range(iterations):
        allocate_m(m, K0, T, u_spin, du, sc, it > 0)
        _node_accel(m, u_spin, du, nodes, sc)
        T[0] = T[0] + m00 * (v0 - out[0])
        T[1] = T[1] + m.I_t * (v1 - out[1]) / c0


class PDConsts(NamedTuple):
    """The PD family's gains and switches (:class:`PDKernel`)."""

    kp: float  # [1/s^2]
    kd: float  # [1/s]
    ki: float  # [1/s^3]
    integral_limit: float  # [rad s]
    predictive: bool
    ripple: bool  # the period-matched predictive torque (feedback.period_torque)
    nodes: np.ndarray  # (3, 2) its quadrature (context.PERIOD_NODES)
    estimated: bool  # the error of the observer's angles (feedback.PD's estimated_error)
    iterations: int  # fixed-point iterations of the predictive torque
    anti_windup: bool
    observer: bool  # the observer runs (observer rates or ESO)
    observer_rates: bool  # the rates are the observer's
    eso: bool  # the observer has the disturbance state
    L: np.ndarray  # (3,) discrete observer gains (l1, l2[, l3])
    n_sub: int  # RK4 substeps of the observer's prediction
    shaped: bool  # the reference shaper runs (pid-scheduled)
    v_max: float  # its rate limit [rad/s]
    a_max: float  # its acceleration limit [rad/s^2]


class PDMemory(NamedTuple):
    """The PD family's state, flat (PDState, ObserverState, ShapedState's own fields); arrays
    of a part that does not run have length 0."""

    integral: np.ndarray  # (B, 2)
    x1: np.ndarray  # (B, 3)
    x2: np.ndarray
    y_prev: np.ndarray
    pred_x1: np.ndarray
    pred_x2: np.ndarray
    fresh: np.ndarray  # (B,) bool
    x3: np.ndarray  # (B, 3)
    pred_x3: np.ndarray
    ref: np.ndarray  # (B, 2)
    ref_rate: np.ndarray  # (B, 2)
    started: np.ndarray  # (B,) bool


@njit(cache=True, fastmath=FASTMATH)
def pd_one(b, obs, m, g, mi, mo, actions, sc):
    """PD.act (and ScheduledPID.act with g.shaped) for env b."""
    o = obs[b]
    c = m.cols
    alpha, beta = col(o, c[COL_ALPHA]), col(o, c[COL_BETA])
    gamma = math.atan2(col(o, c[COL_SG]), col(o, c[COL_CG]))
    theta = math.atan2(col(o, c[COL_SF]), col(o, c[COL_CF]))
    t0, t1 = col(o, c[COL_AT]), col(o, c[COL_BT])
    if g.shaped:
        # the shaped reference replaces the target (ScheduledPID)
        for i in range(2):
            q = alpha if i == 0 else beta
            tg = t0 if i == 0 else t1
            r, rd = (mi.ref[b, i], mi.ref_rate[b, i]) if mi.started[b] else (q, 0.0)
            r, rd = shaper_step(r, rd, tg, m.dt, g.v_max, g.a_max)
            mo.ref[b, i] = r
            mo.ref_rate[b, i] = rd
        mo.started[b] = True
        t0, t1 = mo.ref[b, 0], mo.ref[b, 1]
    v = sc.v
    y, rates, T, Qfb, v3 = v[V_YM], v[V_RATES], v[V_T], v[V_QFB], v[V_V3]
    y[0] = alpha
    y[1] = beta
    y[2] = gamma
    if g.observer:
        observer_update(b, m, g, mi, mo, alpha, beta, gamma, y)
    if g.observer_rates:
        for i in range(3):
            rates[i] = mo.x2[b, i]
    else:
        rates[0] = col(o, c[COL_ADOT])
        rates[1] = col(o, c[COL_BDOT])
        rates[2] = col(o, c[COL_SPIN])
    if g.estimated:
        e0, e1 = t0 - mo.x1[b, 0], t1 - mo.x1[b, 1]
    else:
        e0, e1 = t0 - alpha, t1 - beta
    old0, old1 = mi.integral[b, 0], mi.integral[b, 1]
    i0, i1 = old0, old1
    if g.ki > 0:
        lim = g.integral_limit
        i0 = min(max(old0 + e0 * m.dt, -lim), lim)
        i1 = min(max(old1 + e1 * m.dt, -lim), lim)
    v3[0] = g.kp * e0 - g.kd * rates[0] + g.ki * i0
    v3[1] = g.kp * e1 - g.kd * rates[1] + g.ki * i1
    v3[2] = 0.0
    if g.eso:  # cancel the estimated disturbance acceleration
        v3[0] = v3[0] - mo.x3[b, 0]
        v3[1] = v3[1] - mo.x3[b, 1]
    mass_times_one(y[1], v3, m.I_a, m.I_t, Qfb)  # Q_fb = [M(q) (v, 0)]_{alpha, beta}
    u_spin = sc.cur[CUR_USPIN]
    row_currents(m, theta, u_spin)
    if g.ripple:
        period_torque(
            m, y[0], y[1], y[2], rates, u_spin, v3[0], v3[1], g.iterations, g.nodes, T, sc
        )
    elif g.predictive:
        predictive_torque(m, y[0], y[1], y[2], rates, u_spin, Qfb[0], Qfb[1], g.iterations, T, sc)
    else:
        feedforward_torque(m, t0, t1, gamma, u_spin, T, sc)
        T[0] = T[0] + Qfb[0]
        T[1] = T[1] + Qfb[1] / math.cos(alpha)
    ts = m.torque_scale
    a0, a1 = clip1(T[0] / ts), clip1(T[1] / ts)
    actions[b, 0] = a0
    actions[b, 1] = a1
    if g.anti_windup and g.ki > 0 and (abs(T[0]) >= ts or abs(T[1]) >= ts):
        i0, i1 = old0, old1
    mo.integral[b, 0] = i0
    mo.integral[b, 1] = i1
    if g.observer:
        # the prediction for the next period under the currents the env will apply
        Tinc, u, du = v[V_TINC], sc.cur[CUR_U], sc.cur[CUR_DU]
        Tinc[0] = ts * clip1(a0)
        Tinc[1] = ts * clip1(a1)
        Tinc[2] = 0.0
        if not g.predictive:
            torque_matrix_at(m, y[0], y[1], y[2], sc.R, sc.r, sc.K0)
        # after the predictive torque's allocations (same K and bounds): warm
        allocate_m(m, sc.K0, Tinc, u_spin, du, sc, g.predictive and g.iterations > 0)
        for j in range(u.shape[0]):
            u[j] = min(max(u_spin[j] + du[j], -m.u_sat), m.u_sat)
        d, x1, x2 = v[V_D], v[V_P1], v[V_P2]
        for i in range(3):
            d[i] = mo.x3[b, i] if g.eso else 0.0
            x1[i] = mo.x1[b, i]
            x2[i] = mo.x2[b, i]
        observer_predict(m, g.n_sub, x1, x2, u, d, mo.pred_x1[b], mo.pred_x2[b], sc)
        if g.eso:
            for i in range(3):
                mo.pred_x3[b, i] = mo.x3[b, i]


@njit(cache=True)
def _pd_chunk(lo, hi, obs, m, g, mi, mo, actions):
    sc = controller_scratch(m.stator_cols.shape[1], m.rotor_axes.shape[0])
    for b in range(lo, hi):
        pd_one(b, obs, m, g, mi, mo, actions, sc)


_PD1 = 3 + len(Model._fields)  # args: lo, hi, obs, Model, PDConsts, PDMemory in, out, actions
_PD2 = _PD1 + len(PDConsts._fields)
_PD3 = _PD2 + len(PDMemory._fields)
_PD4 = _PD3 + len(PDMemory._fields)


@njit(cache=True, nogil=True)
def _pd_range(*args):
    # envs args[0]..args[1]-1 (the serial build: all of them; the threaded one: ranges on
    # threads, physics.binding.run_in_ranges)
    _pd_chunk(
        args[0],
        args[1],
        args[2],
        Model(*args[3:_PD1]),
        PDConsts(*args[_PD1:_PD2]),
        PDMemory(*args[_PD2:_PD3]),
        PDMemory(*args[_PD3:_PD4]),
        args[_PD4],
    )


_E2 = np.empty((0, 2))
_NODES = np.array(PERIOD_NODES, dtype=np.float64)
_E3 = np.empty((0, 3))
_EB = np.empty(0, dtype=np.bool_)


_NO_OBSERVER = (_E3, _E3, _E3, _E3, _E3, _EB, _E3, _E3)


_NO_SHAPER = (_E2, _E2, _EB)


class PDKernel:
    """The compiled act of a :class:`swm_gym.control.feedback.PD` (and, with ``shaper``, of
    :class:`swm_gym.control.scheduled.ScheduledPID`)."""

    def __init__(self, pd: Any, shaper: Any = None, num_threads: int | str | None = None):
        ctx = pd.ctx
        ob = pd.observer
        self.model = model_consts(ctx)
        self.mode = ctx.observation_mode
        self.dim = layout(self.mode).dim
        L = np.zeros(3)
        if ob is not None:
            L[: len(ob.L)] = ob.L
        self.consts = PDConsts(
            kp=pd.kp,
            kd=pd.kd,
            ki=pd.ki,
            integral_limit=pd.integral_limit,
            predictive=bool(pd.predictive),
            ripple=bool(pd.ripple),
            nodes=_NODES,
            estimated=bool(pd.estimated_error),
            iterations=3,
            anti_windup=pd.anti_windup,
            observer=ob is not None,
            observer_rates=pd.observer_rates,
            eso=pd.eso,
            L=L,
            n_sub=int(ob.n_sub) if ob is not None else 1,
            shaped=shaper is not None,
            v_max=float(shaper.v_max) if shaper is not None else 0.0,
            a_max=float(shaper.a_max) if shaper is not None else 0.0,
        )
        self._fn = RangeKernel(_pd_range, num_threads)
        self._const = (*self.model, *self.consts)  # the arguments that never change

    def act(self, obs: np.ndarray, integral: np.ndarray, ob: Any, shaped: tuple | None = None):
        """(actions (B, 2), integral, observer state or None, shaped (ref, ref_rate, started)
        or None) of the PD for observations (B, dim), from the state parts given."""
        o = obs_batch(obs, self.mode, self.dim)
        B = o.shape[0]
        if integral.shape[0] != B:
            raise ValueError(f"state: for {integral.shape[0]} envs, obs has {B}")
        g = self.consts
        ob_in = ob_out = _NO_OBSERVER
        if g.observer:
            eso = g.eso
            ob_in = (
                _c(ob.x1),
                _c(ob.x2),
                _c(ob.y_prev),
                _c(ob.pred_x1),
                _c(ob.pred_x2),
                _c(ob.fresh),
                _c(ob.x3) if eso else _E3,
                _c(ob.pred_x3) if eso else _E3,
            )
            block = np.empty((6 if eso else 5, B, 3))  # one allocation, C-contiguous rows
            x3 = block[5] if eso else _E3
            fresh = np.empty(B, dtype=np.bool_)
            ob_out = (block[0], block[1], block[2], block[3], block[4], fresh, x3, x3)
        sh_in = sh_out = _NO_SHAPER
        if shaped is not None:
            sh_in = (_c(shaped[0]), _c(shaped[1]), _c(shaped[2]))
            two = np.empty((2, B, 2))
            sh_out = (two[0], two[1], np.empty(B, dtype=np.bool_))
        out = np.empty((2, B, 2))  # the new integral, the actions
        fn = self._fn.get(B)
        fn(o, *self._const, _c(integral), *ob_in, *sh_in, out[0], *ob_out, *sh_out, out[1])
        ob_new = None
        if g.observer:
            x3n = ob_out[6] if g.eso else None
            ob_new = ObserverState(*ob_out[:6], x3n, x3n)
        return out[1], out[0], ob_new, (sh_out if shaped is not None else None)
