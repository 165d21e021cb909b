"""Compiled (numba) controllers: the whole ``act`` of every classical controller for B envs in
one call, transcribing the numpy reference (context, feedback, observer, scheduled, lqr,
open_loop, voltage), which stays selectable with ``backend="numpy"``.

What is compiled, one function per formula, composed per controller:

- the model pieces of control.context: the nominal torque matrix at XYZ angles
  (:func:`_torque_matrix_at`: envs.task_kernel._rot_xyz, then physics.kernel._torque_matrix),
  the env's allocator on the increments (:func:`_allocate`: physics.allocation.bvls_one for
  ``allocator="exact"``, physics.allocation.redistribute_one for ``"redistribute"``, the
  env kernel's own two), the feed-forward torque (:func:`_feedforward_torque`) and the spin
  row (:func:`_spin_row`);
- the predictive torque of control.feedback (:func:`_predictive_torque`);
- the high-gain / extended-state observer of control.observer: the measurement and correction
  (:func:`_observer_update`) and the RK4 prediction of the nominal Lagrangian model
  (:func:`_observer_predict`, physics.lagrangian_kernel);
- the reference shaper of control.scheduled (:func:`_shaper_step`);
- per controller, the act of one env: :func:`_pd_one` (the PD family: pd, pd-tuned, pid, the
  observer and ESO variants, pd-torque-level, pid-scheduled with its shaper and anti-windup),
  :func:`_lqr_one`, :func:`_ol_one`, :func:`_fourier_one`, :func:`_spin_drive_one`;
- per controller one compiled function of a range of envs, with the GIL released
  (:func:`_pd_range`, ...): the serial build calls it for the whole batch, the threaded one
  for ranges on threads (physics.threads.run_in_ranges), picked by
  physics.threads.ThreadPolicy (identical results: the same code, the envs independent).

The curve: the torque matrix reads g(c) from the kernels' cubic-spline table
(physics.kernel.g_table), as the env's own actuator model does, not the closed form of
TorqueCurve.g (an arccos and an exp per pole-pair combination: 80 per torque matrix, 18 torque
matrices per act of pid-observer). The two differ by ~1e-9 of the peak; in closed loop that
moves the actions by <= 5e-11 and the states by <= 1e-10 of their magnitude (every controller
but pd-torque-level-observer, whose loop is unstable at the 1 ms period and amplifies any
perturbation: the numpy reference itself moves by ~1e-8 when the curve is scaled by 1 + 1e-15;
docs/controllers.md, "Compiled controllers"), within the 1e-9 target, so the table stays. The
equality tests compare against the numpy path on the same table
(physics.tabulated_curve.TabulatedCurve in the context's parameters), which separates the
transcription from the curve's approximation, and also against the unchanged numpy path.

Floating point: strict IEEE arithmetic, no fast-math flags (:data:`FASTMATH` is empty). With
fused multiply-adds allowed ("contract", as before), a controller's results depended on how
the code was compiled: the first run after an install (compiling in-process) and later runs
(loading numba's cache) gave different last bits (200-step rollouts of ``ol``, ``lqr`` and the
PD/PID family, hashed), which near-unstable episodes amplify. Bisected on a rollout of ``pd``
cold and warm: controllers with "contract" (alone or with "nsz") differ, with none (or "nsz"
alone) they are bit-identical whatever the env kernel's own flags; the env kernel itself, with
the v1 sensor code, differed too under its flags (physics.kernel.FASTMATH is empty now).
Measured cost (one process each, the same machine, N = 16 envs): 0-5 % per act, 7 % for
pid-observer (docs/controllers.md, "Compiled controllers"). tests/test_compile_cache.py checks
every controller cold and warm in CI. The act of one env is a function of its own, called
from a plain loop over the envs (as in envs.task_kernel): with the per-env code inlined into
a fast-math loop over the envs, the serial and the threaded build (compiled in separate
modules) came out different in the last bit of the observer's prediction (measured from the
cache); this way they are bit-identical (tests/test_controllers_compiled.py).

Entry points take their NamedTuples' fields flat and rebuild them inside (as
envs.task_kernel does: numba types flat arrays in C, a NamedTuple argument in Python). Inputs
are never written: the new state goes into fresh arrays, so the controllers stay immutable.
"""

from __future__ import annotations

import functools
import math
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from swm_gym.control.context import obs_batch
from swm_gym.control.observer import ObserverState
from swm_gym.envs.layout import layout
from swm_gym.envs.task_kernel import _rot_xyz
from swm_gym.physics import switching
from swm_gym.physics.allocation import bvls_one, bvls_warm, default_max_iter, redistribute_one
from swm_gym.physics.kernel import KernelParams, _torque_matrix, kernel_params
from swm_gym.physics.lagrangian_kernel import (
    generalized_force_one,
    lagrangian_accel_one,
    mass_times_one,
)
from swm_gym.physics.threads import ThreadPolicy, run_in_ranges
from swm_gym.physics.torque import ALLOC_DAMPING, DAMPING, SIGMA_MIN

__all__ = [
    "BACKENDS",
    "FASTMATH",
    "FourierKernel",
    "LQRKernel",
    "Model",
    "OpenLoopKernel",
    "PDKernel",
    "SpinDriveKernel",
    "check_backend",
    "model_consts",
]

BACKENDS = ("compiled", "numpy")
# fast-math flags of the controllers' kernels: none, so that the results do not depend on how
# or when the code was compiled (module doc, "Floating point")
FASTMATH: set[str] = set()

# observation columns the kernels read (Model.cols; -1 where the mode has none)
_ALPHA, _BETA, _SG, _CG, _ADOT, _BDOT, _SPIN, _AT, _BT, _SF, _CF = range(11)
# rows of the scratch block of 3-vectors (_Scratch.v)
_RES, _Y, _TSP, _ACC, _ANGM, _TM, _Q, _D, _P1, _P2 = range(10)
_KV = 10  # 4 rows: the observer's RK4 stages, accelerations
_KX = 14  # 4 rows: the stages, rates
_XS, _TX, _YM, _RATES, _T, _TINC, _V3, _QFB = range(18, 26)
_N_VEC = 26
# rows of the scratch block of current vectors (_Scratch.cur)
_USPIN, _U, _DU, _LO, _HI = range(5)


def check_backend(backend: str) -> str:
    """``backend`` validated ("compiled" or "numpy")."""
    if backend not in BACKENDS:
        raise ValueError(f"backend: must be one of {BACKENDS}, got {backend!r}")
    return backend


class Model(NamedTuple):
    """The nominal model and the task options every kernel reads (:func:`model_consts`)."""

    dt: float  # control period [s]
    torque_scale: float  # [N m] per unit torque action
    spin_rate: float  # commanded spin rate [rad/s]
    u_sat: float  # current limit [A]
    I_a: float  # [kg m^2]
    I_t: float  # [kg m^2]
    exact_allocation: bool  # the exact bounded allocator (else the redistributed inverse)
    alloc_lam: float  # its damping (torque.ALLOC_DAMPING)
    alloc_iter: int  # its iteration cap (allocation.default_max_iter)
    sigma_min: float  # the redistributed inverse's damping threshold (torque.SIGMA_MIN)
    damping: float  # its damping at a singular K (torque.DAMPING)
    theta0: float  # electrical angle of row 1 [rad] (switching.row_theta)
    estep: float  # electrical step per row [rad]
    friction: np.ndarray  # (3,) body-axis viscous coefficients (RotorParams.friction_axes)
    rows: np.ndarray  # (n_rows, m_s) spin currents of each switching row [A]
    stator_cols: np.ndarray  # (3, m_s): the stator axes by column (physics.kernel._torque_matrix)
    rotor_axes: np.ndarray  # (m_r, 3)
    table: np.ndarray  # (cells, 4) spline of g (physics.kernel.g_table)
    cols: np.ndarray  # (11,) int64 observation columns (-1: not in the mode)


# kernel_params per parameter object (with_context rebuilds controllers every period in
# experiments.reproduce; the table is the costly part): id -> (params, KernelParams)
_KP_CACHE: dict[int, tuple[Any, KernelParams]] = {}


def _kernel_params(params: Any) -> KernelParams:
    hit = _KP_CACHE.get(id(params))
    if hit is not None and hit[0] is params:
        return hit[1]
    kp = kernel_params(params)
    if len(_KP_CACHE) >= 16:
        _KP_CACHE.pop(next(iter(_KP_CACHE)))
    _KP_CACHE[id(params)] = (params, kp)
    return kp


def model_consts(ctx: Any) -> Model:
    """The :class:`Model` of a ControllerContext (the curve tabulated: module doc)."""
    p = ctx.params
    sym = ctx.sym
    kp = _kernel_params(p)
    lay = layout(ctx.observation_mode)
    angles = ("alpha", "beta", "sin_gamma", "cos_gamma")
    if not lay.has("alpha"):  # orientation mode: the measured angles
        angles = ("alpha_meas", "beta_meas", "sin_gamma_meas", "cos_gamma_meas")
    rest = ("alpha_dot", "beta_dot", "spin_rate", "alpha_target", "beta_target")
    names = (*angles, *rest, "sin_field", "cos_field")
    cols = np.array([lay.index(n) if lay.has(n) else -1 for n in names], dtype=np.int64)
    return Model(
        dt=float(ctx.dt),
        torque_scale=float(ctx.torque_scale),
        spin_rate=float(ctx.spin_rate),
        u_sat=float(p.coils.u_sat),
        I_a=float(p.rotor.I_a),
        I_t=float(p.rotor.I_t),
        exact_allocation=ctx.allocator == "exact",
        alloc_lam=ALLOC_DAMPING,
        alloc_iter=default_max_iter(p.geometry.m_s),
        sigma_min=SIGMA_MIN,
        damping=DAMPING,
        theta0=float(switching.row_theta(sym, 0)),
        estep=float(sym.electrical_step),
        friction=np.ascontiguousarray(p.rotor.friction_axes, dtype=np.float64),
        rows=np.ascontiguousarray(p.coils.u_spin * switching.switching_rows(p.geometry)),
        stator_cols=kp.stator_cols,
        rotor_axes=kp.rotor_axes,
        table=kp.table,
        cols=cols,
    )


class _Scratch(NamedTuple):
    R: np.ndarray  # (3, 3)
    r: np.ndarray  # (m_r, 3 + m_s) torque-matrix scratch
    K0: np.ndarray  # (3, m_s) K at the measured pose
    Km: np.ndarray  # (3, m_s) K at the feed-forward / mid-period pose
    Kx: np.ndarray  # (3, m_s) K at the observer's stage poses
    cur: np.ndarray  # (5, m_s) u_spin, u, du, lo, hi
    free: np.ndarray  # (m_s,) bool (redistributed inverse)
    iwork: np.ndarray  # bvls_one workspace
    awork: np.ndarray
    asmall: np.ndarray
    A: np.ndarray  # (3, 3) (redistributed inverse)
    v: np.ndarray  # (_N_VEC, 3) 3-vectors
    lqi: np.ndarray  # (8,) the LQI state e, e', int e, a


@njit(cache=True)
def _scratch(m_s, m_r):
    return _Scratch(
        np.empty((3, 3)),
        np.empty((m_r, 3 + m_s)),
        np.empty((3, m_s)),
        np.empty((3, m_s)),
        np.empty((3, m_s)),
        np.empty((5, m_s)),
        np.empty(m_s, dtype=np.bool_),
        np.empty((2, m_s), dtype=np.int64),
        np.empty((m_s, 5)),
        np.empty((6, 8)),
        np.empty((3, 3)),
        np.zeros((_N_VEC, 3)),
        np.zeros(8),
    )


# -- the model pieces of control.context ------------------------------------------------------


@njit(cache=True, inline="always")
def _col(o, i):
    # an observation entry as float64 (unpack_obs converts before any arithmetic)
    return float(o[i])


@njit(cache=True, inline="always")
def _spin_row(m, theta):
    # context.spin_row_currents: the row whose electrical angle is theta
    return round((theta - m.theta0) / m.estep) % m.rows.shape[0]


@njit(cache=True, inline="always")
def _matvec(K, u, out):
    # torque.forward_torque for one rotor: out (3,) = K u
    for i in range(3):
        s = 0.0
        for j in range(u.shape[0]):
            s += K[i, j] * u[j]
        out[i] = s


@njit(cache=True, inline="always")
def _torque_matrix_at(m, a, b, g, R, r, K):
    # context.nominal_torque_matrix: K (3, m_s) at XYZ angles (a, b, g), unit curve scale
    _rot_xyz(a, b, g, R)
    _torque_matrix(R, m.stator_cols, m.rotor_axes, m.table, 1.0, r, K)


@njit(cache=True, fastmath=FASTMATH)
def _allocate(
    K, T, u_spin, u_sat, exact, lam, max_iter, sigma_min, damping, warm, du, lo, hi, free,
    iwork, awork, asmall, A, res, y
):  # fmt: skip
    """The env's allocator (context.allocate_currents before the clip): the increments du
    (m_s,) for the inclination torque T at K, in the bounds -u_sat - u_spin, u_sat - u_spin;
    ``exact``: physics.allocation.bvls_one (damping lam, iteration cap max_iter), else
    allocation.redistribute_one; the rest is scratch. ``warm``: the last call had the same K and
    u_spin, and its result is still in du and iwork: the exact allocator starts from its
    working set (allocation.bvls_warm: the same minimizer, fewer solves). Not inlined (the two
    allocators are the biggest blocks), so its arguments are arrays and scalars: NamedTuple
    arguments made a call ~0.1 us dearer (measured), which added up over the ~40 calls of
    the model pieces per act before those were inlined."""
    for j in range(u_spin.shape[0]):
        lo[j] = -u_sat - u_spin[j]
        hi[j] = u_sat - u_spin[j]
    if exact and warm:
        bvls_warm(K, T, lo, hi, lam, max_iter, du, iwork, awork, asmall)
    elif exact:
        bvls_one(K, T, lo, hi, lam, max_iter, du, iwork, awork, asmall)
    else:
        redistribute_one(K, T, lo, hi, sigma_min, damping, du, free, res, A, y)


@njit(cache=True, inline="always")
def _allocate_m(m, K, T, u_spin, du, sc, warm):
    # _allocate with the model's allocator and the scratch
    _allocate(
        K,
        T,
        u_spin,
        m.u_sat,
        m.exact_allocation,
        m.alloc_lam,
        m.alloc_iter,
        m.sigma_min,
        m.damping,
        warm,
        du,
        sc.cur[_LO],
        sc.cur[_HI],
        sc.free,
        sc.iwork,
        sc.awork,
        sc.asmall,
        sc.A,
        sc.v[_RES],
        sc.v[_Y],
    )


@njit(cache=True, inline="always")
def _feedforward_torque(m, t0, t1, gamma, u_spin, T, sc):
    """context.feedforward_torque: T (3,) cancelling the spin currents' moments at the target
    pose (t0, t1, gamma + dt/2 spin_rate) (eqs. 10-12)."""
    g_pred = gamma + 0.5 * m.spin_rate * m.dt
    _torque_matrix_at(m, t0, t1, g_pred, sc.R, sc.r, sc.Km)
    Tsp, Q = sc.v[_TSP], sc.v[_Q]
    _matvec(sc.Km, u_spin, Tsp)
    generalized_force_one(t0, t1, Tsp, Q)
    T[0] = -Q[0]
    T[1] = -Q[1] / math.cos(t0)
    T[2] = 0.0


@njit(cache=True, inline="always")
def _predictive_torque(m, a0, b0, g0, rates, u_spin, Qd0, Qd1, iterations, T, sc):
    """feedback.predictive_torque: T (3,) whose total moments at mid-period equal
    (Qd0, Qd1), from the measured angles (a0, b0, g0) and rates (3,). Leaves K at the
    measured pose in sc.K0 and the last allocation in sc.cur[_DU] and sc.iwork (the
    observer's allocation reuses them). The allocations after the first start from the
    previous one's working set (allocation.bvls_warm)."""
    dt = m.dt
    K0, Km = sc.K0, sc.Km
    Tsp, acc, ang_m, Tm, Q = sc.v[_TSP], sc.v[_ACC], sc.v[_ANGM], sc.v[_TM], sc.v[_Q]
    u, du = sc.cur[_U], sc.cur[_DU]
    _torque_matrix_at(m, a0, b0, g0, sc.R, sc.r, K0)
    _matvec(K0, u_spin, Tsp)
    lagrangian_accel_one(a0, b0, g0, rates, Tsp, m.I_a, m.I_t, m.friction, acc)
    acc[0] = 0.0  # the tilt acceleration is left to the feedback
    acc[1] = 0.0
    ang_m[0] = a0 + 0.5 * dt * rates[0] + 0.125 * dt * dt * acc[0]
    ang_m[1] = b0 + 0.5 * dt * rates[1] + 0.125 * dt * dt * acc[1]
    ang_m[2] = g0 + 0.5 * dt * rates[2] + 0.125 * dt * dt * acc[2]
    am, bm = ang_m[0], ang_m[1]
    _torque_matrix_at(m, am, bm, ang_m[2], sc.R, sc.r, Km)
    c0 = math.cos(a0)
    # the moments of the spin currents alone (du = 0), then the fixed-point corrections
    _matvec(Km, u_spin, Tm)
    generalized_force_one(am, bm, Tm, Q)
    T[0] = Qd0 - Q[0]
    T[1] = (Qd1 - Q[1]) / c0
    T[2] = 0.0
    for it in range(iterations):
        _allocate_m(m, K0, T, u_spin, du, sc, it > 0)
        for j in range(u.shape[0]):
            u[j] = u_spin[j] + du[j]
        _matvec(Km, u, Tm)
        generalized_force_one(am, bm, Tm, Q)
        T[0] = T[0] + (Qd0 - Q[0])
        T[1] = T[1] + (Qd1 - Q[1]) / c0


# -- the observer (control.observer) ---------------------------------------------------------


@njit(cache=True, inline="always")
def _observer_predict(m, n_sub, x1, x2, u, d, p1, p2, sc):
    """HighGainObserver.predict: (p1, p2) = the nominal model integrated from (x1, x2) over
    one period (RK4, n_sub substeps) under the currents u, plus the held acceleration d
    (observer.model_rhs + d at each stage). The four stages run in a loop (one inlined
    torque matrix), with the reference's arithmetic: stage s > 0 at x1 + f kx[s-1],
    kx[s] = x2 + f kv[s-1], f = h/2, h/2, h."""
    h = m.dt / n_sub
    v = sc.v
    kv, kx, xs, T = v[_KV : _KV + 4], v[_KX : _KX + 4], v[_XS], v[_TX]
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
            _torque_matrix_at(m, a, b, g, sc.R, sc.r, sc.Kx)
            _matvec(sc.Kx, u, T)
            ks = kv[st]
            lagrangian_accel_one(a, b, g, kx[st], T, m.I_a, m.I_t, m.friction, ks)
            for i in range(3):
                ks[i] += d[i]
        for i in range(3):
            p1[i] = p1[i] + h / 6 * (kx[0, i] + 2 * kx[1, i] + 2 * kx[2, i] + kx[3, i])
            p2[i] = p2[i] + h / 6 * (kv[0, i] + 2 * kv[1, i] + 2 * kv[2, i] + kv[3, i])


@njit(cache=True, inline="always")
def _observer_update(b, m, g, mi, mo, alpha, beta, gamma, y):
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
def _sign(x):
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@njit(cache=True, inline="always")
def _shaper_step(r, rd, target, dt, v_max, a_max):
    """scheduled.Shaper.step for one axis: the rate- and acceleration-limited reference."""
    e = target - r
    adt = a_max * dt
    v_brake = adt * (math.sqrt(0.25 + 2.0 * abs(e) / (adt * dt)) - 0.5)
    v_des = _sign(e) * min(v_max, v_brake)
    rd_new = rd + min(max(v_des - rd, -adt), adt)
    r_new = r + rd_new * dt
    if _sign(target - r_new) != _sign(e) or abs(e) < 1e-12:  # never past the target
        return target, 0.0
    return r_new, rd_new


@njit(cache=True, inline="always")
def _clip1(x):
    return min(max(x, -1.0), 1.0)


@njit(cache=True, inline="always")
def _row_currents(m, theta, u_spin):
    # context.spin_row_currents into u_spin (m_s,)
    row = _spin_row(m, theta)
    for j in range(u_spin.shape[0]):
        u_spin[j] = m.rows[row, j]


# -- the PD family (control.feedback.PD, control.scheduled.ScheduledPID) ----------------------


class PDConsts(NamedTuple):
    """The PD family's gains and switches (:class:`PDKernel`)."""

    kp: float  # [1/s^2]
    kd: float  # [1/s]
    ki: float  # [1/s^3]
    integral_limit: float  # [rad s]
    predictive: bool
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
def _pd_one(b, obs, m, g, mi, mo, actions, sc):
    """PD.act (and ScheduledPID.act with g.shaped) for env b."""
    o = obs[b]
    c = m.cols
    alpha, beta = _col(o, c[_ALPHA]), _col(o, c[_BETA])
    gamma = math.atan2(_col(o, c[_SG]), _col(o, c[_CG]))
    theta = math.atan2(_col(o, c[_SF]), _col(o, c[_CF]))
    t0, t1 = _col(o, c[_AT]), _col(o, c[_BT])
    if g.shaped:
        # the shaped reference replaces the target (ScheduledPID)
        for i in range(2):
            q = alpha if i == 0 else beta
            tg = t0 if i == 0 else t1
            r, rd = (mi.ref[b, i], mi.ref_rate[b, i]) if mi.started[b] else (q, 0.0)
            r, rd = _shaper_step(r, rd, tg, m.dt, g.v_max, g.a_max)
            mo.ref[b, i] = r
            mo.ref_rate[b, i] = rd
        mo.started[b] = True
        t0, t1 = mo.ref[b, 0], mo.ref[b, 1]
    v = sc.v
    y, rates, T, Qfb, v3 = v[_YM], v[_RATES], v[_T], v[_QFB], v[_V3]
    y[0] = alpha
    y[1] = beta
    y[2] = gamma
    if g.observer:
        _observer_update(b, m, g, mi, mo, alpha, beta, gamma, y)
    if g.observer_rates:
        for i in range(3):
            rates[i] = mo.x2[b, i]
    else:
        rates[0] = _col(o, c[_ADOT])
        rates[1] = _col(o, c[_BDOT])
        rates[2] = _col(o, c[_SPIN])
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
    u_spin = sc.cur[_USPIN]
    _row_currents(m, theta, u_spin)
    if g.predictive:
        _predictive_torque(m, y[0], y[1], y[2], rates, u_spin, Qfb[0], Qfb[1], g.iterations, T, sc)
    else:
        _feedforward_torque(m, t0, t1, gamma, u_spin, T, sc)
        T[0] = T[0] + Qfb[0]
        T[1] = T[1] + Qfb[1] / math.cos(alpha)
    ts = m.torque_scale
    a0, a1 = _clip1(T[0] / ts), _clip1(T[1] / ts)
    actions[b, 0] = a0
    actions[b, 1] = a1
    if g.anti_windup and g.ki > 0 and (abs(T[0]) >= ts or abs(T[1]) >= ts):
        i0, i1 = old0, old1
    mo.integral[b, 0] = i0
    mo.integral[b, 1] = i1
    if g.observer:
        # the prediction for the next period under the currents the env will apply
        Tinc, u, du = v[_TINC], sc.cur[_U], sc.cur[_DU]
        Tinc[0] = ts * _clip1(a0)
        Tinc[1] = ts * _clip1(a1)
        Tinc[2] = 0.0
        if not g.predictive:
            _torque_matrix_at(m, y[0], y[1], y[2], sc.R, sc.r, sc.K0)
        # after the predictive torque's allocations (same K and bounds): warm
        _allocate_m(m, sc.K0, Tinc, u_spin, du, sc, g.predictive and g.iterations > 0)
        for j in range(u.shape[0]):
            u[j] = min(max(u_spin[j] + du[j], -m.u_sat), m.u_sat)
        d, x1, x2 = v[_D], v[_P1], v[_P2]
        for i in range(3):
            d[i] = mo.x3[b, i] if g.eso else 0.0
            x1[i] = mo.x1[b, i]
            x2[i] = mo.x2[b, i]
        _observer_predict(m, g.n_sub, x1, x2, u, d, mo.pred_x1[b], mo.pred_x2[b], sc)
        if g.eso:
            for i in range(3):
                mo.pred_x3[b, i] = mo.x3[b, i]


@njit(cache=True)
def _pd_chunk(lo, hi, obs, m, g, mi, mo, actions):
    sc = _scratch(m.stator_cols.shape[1], m.rotor_axes.shape[0])
    for b in range(lo, hi):
        _pd_one(b, obs, m, g, mi, mo, actions, sc)


_PD1 = 3 + len(Model._fields)  # args: lo, hi, obs, Model, PDConsts, PDMemory in, out, actions
_PD2 = _PD1 + len(PDConsts._fields)
_PD3 = _PD2 + len(PDMemory._fields)
_PD4 = _PD3 + len(PDMemory._fields)


@njit(cache=True, nogil=True)
def _pd_range(*args):
    # envs args[0]..args[1]-1 (the serial build: all of them; the threaded one: ranges on
    # threads, physics.threads.run_in_ranges)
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


# -- LQR (control.lqr.LQR) --------------------------------------------------------------------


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
    q = (_col(o, c[_ALPHA]), _col(o, c[_BETA]))
    tg = (_col(o, c[_AT]), _col(o, c[_BT]))
    qd = (_col(o, c[_ADOT]), _col(o, c[_BDOT]))
    gamma = math.atan2(_col(o, c[_SG]), _col(o, c[_CG]))
    theta = math.atan2(_col(o, c[_SF]), _col(o, c[_CF]))
    x = sc.lqi
    for i in range(2):
        r, rd = (mi.ref[b, i], mi.ref_rate[b, i]) if mi.started[b] else (q[i], 0.0)
        r, rd = _shaper_step(r, rd, tg[i], m.dt, g.v_max, g.a_max)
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
    v3 = v[_V3]
    for i in range(2):
        s = 0.0
        for j in range(K.shape[1]):  # 6 states, 8 with the lag
            s += -x[j] * K[i, j]
        v3[i] = s
    v3[2] = 0.0
    y, rates, T, Qfb = v[_YM], v[_RATES], v[_T], v[_QFB]
    y[0], y[1], y[2] = q[0], q[1], gamma
    rates[0], rates[1], rates[2] = qd[0], qd[1], _col(o, c[_SPIN])
    mass_times_one(y[1], v3, m.I_a, m.I_t, Qfb)
    u_spin = sc.cur[_USPIN]
    _row_currents(m, theta, u_spin)
    i0, i1 = x[4], x[5]
    _predictive_torque(m, y[0], y[1], y[2], rates, u_spin, Qfb[0], Qfb[1], g.iterations, T, sc)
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
    actions[b, 0] = _clip1(T[0] / ts)
    actions[b, 1] = _clip1(T[1] / ts)


@njit(cache=True)
def _lqr_chunk(lo, hi, obs, m, g, mi, mo, actions):
    sc = _scratch(m.stator_cols.shape[1], m.rotor_axes.shape[0])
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


# -- open loop (control.open_loop) ------------------------------------------------------------


@njit(cache=True, fastmath=FASTMATH)
def _ol_one(b, obs, m, actions, sc):
    """OpenLoop.act for env b: the feed-forward torque of the current row."""
    o = obs[b]
    c = m.cols
    gamma = math.atan2(_col(o, c[_SG]), _col(o, c[_CG]))
    theta = math.atan2(_col(o, c[_SF]), _col(o, c[_CF]))
    u_spin = sc.cur[_USPIN]
    _row_currents(m, theta, u_spin)
    T = sc.v[_T]
    _feedforward_torque(m, _col(o, c[_AT]), _col(o, c[_BT]), gamma, u_spin, T, sc)
    actions[b, 0] = _clip1(T[0] / m.torque_scale)
    actions[b, 1] = _clip1(T[1] / m.torque_scale)


@njit(cache=True)
def _ol_chunk(lo, hi, obs, m, actions):
    sc = _scratch(m.stator_cols.shape[1], m.rotor_axes.shape[0])
    for b in range(lo, hi):
        _ol_one(b, obs, m, actions, sc)


_OL1 = 3 + len(Model._fields)  # args: lo, hi, obs, Model, actions


@njit(cache=True, nogil=True)
def _ol_range(*args):
    _ol_chunk(args[0], args[1], args[2], Model(*args[3:_OL1]), args[_OL1])


@njit(cache=True)
def _fourier_one(b, obs, at, bt, A, Bc, C0, D, E, actions):
    """OpenLoopFourier.act for env b: eq. 14 at the target's ZYZ angles (geometry.xyz_to_zyz
    of (alpha_d, beta_d, 0)), u_ab / 2 clipped (the env's current mode: u_ab,j = 2 a_j).
    Without contraction (FMA): the fitted coefficients reach 1e7 and cancel to O(1), so a
    fused multiply-add would move the result by ~1e-9."""
    a, bb = float(obs[b, at]), float(obs[b, bt])
    ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(bb), math.sin(bb)
    # R = Rx(a) Ry(b): R02 = sb, R12 = -sa cb, R22 = ca cb (geometry.matrix_to_euler_zyz)
    r02, r12, r22 = sb, -sa * cb, ca * cb
    sbb = math.hypot(r02, r12)
    beta_bar = math.atan2(sbb, r22)
    alpha_bar = 0.0 if sbb < 1e-12 else math.atan2(r12, r02)
    for j in range(actions.shape[1]):
        f1 = 0.0
        for i in range(2):
            f1 += A[j, i] * math.cos((i + 1) * alpha_bar) + Bc[j, i] * math.sin((i + 1) * alpha_bar)
        s2 = 0.0
        for i in range(3):
            s2 += D[j, i] * math.cos((i + 1) * beta_bar) + E[j, i] * math.sin((i + 1) * beta_bar)
        actions[b, j] = _clip1(f1 * (C0[j] + s2) / 2.0)


@njit(cache=True, nogil=True)
def _fourier_range(lo, hi, obs, at, bt, A, Bc, C0, D, E, actions):
    for b in range(lo, hi):
        _fourier_one(b, obs, at, bt, A, Bc, C0, D, E, actions)


# -- the voltage-mode spin drive (control.voltage.SpinDrive) ----------------------------------


@njit(cache=True, fastmath=FASTMATH)
def _spin_drive_one(b, obs, m, i0, sf, cf, kp, ki, res, vs, z_in, z_out, actions):
    """SpinDrive.act for env b: the PI current loop on the row's spin currents."""
    theta = math.atan2(float(obs[b, sf]), float(obs[b, cf]))
    row = _spin_row(m, theta)
    for j in range(m.rows.shape[1]):
        ref = m.rows[row, j]
        err = ref - float(obs[b, i0 + j])
        z = min(max(z_in[b, j] + ki * err, -vs), vs)
        z_out[b, j] = z
        actions[b, j] = min(max(res * ref + kp * err + z, -vs), vs) / vs


@njit(cache=True)
def _spin_drive_chunk(lo, hi, obs, m, i0, sf, cf, kp, ki, res, vs, z_in, z_out, actions):
    for b in range(lo, hi):
        _spin_drive_one(b, obs, m, i0, sf, cf, kp, ki, res, vs, z_in, z_out, actions)


_SD1 = 3 + len(Model._fields)  # args: lo, hi, obs, Model, i0, sf, cf, kp, ki, res, vs, z_in,
# out, a


@njit(cache=True, nogil=True)
def _spin_drive_range(*args):
    _spin_drive_chunk(args[0], args[1], args[2], Model(*args[3:_SD1]), *args[_SD1:])


# -- Python side ------------------------------------------------------------------------------


class _Ranges:
    """The threaded build of a range kernel for a batch of ``batch`` envs."""

    def __init__(self, fn: Any, batch: int):
        self.fn, self.batch = fn, batch

    def __call__(self, *args: Any) -> None:
        fn = self.fn
        run_in_ranges(lambda lo, hi: fn(lo, hi, *args), self.batch)


class _Batched:
    """A range kernel (``fn(lo, hi, *args)``, nogil) as a serial build (the whole batch in one
    call) and a threaded one (ranges on threads), with a ThreadPolicy per batch size (a policy
    that is serial for good is bypassed: one Python call less per act)."""

    def __init__(self, fn: Any, num_threads: int | str | None):
        self.fn, self.num_threads = fn, num_threads
        self._policies: dict[int, ThreadPolicy] = {}
        self._fns: dict[int, Any] = {}

    def get(self, batch: int) -> Any:
        """The callable for a batch of ``batch`` envs (call it with the kernel's arguments)."""
        fn = self._fns.get(batch)
        if fn is None:
            serial = functools.partial(self.fn, 0, batch)
            pol = self._policies[batch] = ThreadPolicy(
                serial, _Ranges(self.fn, batch), batch, self.num_threads
            )
            fn = self._fns[batch] = serial if pol.fixed == 0 else pol
        return fn

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_policies": {}, "_fns": {}}


_c = np.ascontiguousarray


_E2 = np.empty((0, 2))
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
        self._fn = _Batched(_pd_range, num_threads)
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
        self._fn = _Batched(_lqr_range, num_threads)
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


class OpenLoopKernel:
    """The compiled act of a :class:`swm_gym.control.open_loop.OpenLoop`."""

    def __init__(self, ctx: Any, num_threads: int | str | None = None):
        self.model = model_consts(ctx)
        self.mode = ctx.observation_mode
        self.dim = layout(self.mode).dim
        self._fn = _Batched(_ol_range, num_threads)

    def act(self, obs: np.ndarray) -> np.ndarray:
        o = obs_batch(obs, self.mode, self.dim)
        actions = np.empty((o.shape[0], 2))
        self._fn.get(o.shape[0])(o, *self.model, actions)
        return actions


class FourierKernel:
    """The compiled act of a :class:`swm_gym.control.open_loop.OpenLoopFourier`."""

    def __init__(self, ctx: Any, law: Any, num_threads: int | str | None = None):
        lay = layout(ctx.observation_mode)
        self.mode = ctx.observation_mode
        self.dim = lay.dim
        self.cols = (lay.index("alpha_target"), lay.index("beta_target"))
        self.coef = tuple(_c(np.asarray(x, dtype=np.float64)) for x in (law.a, law.b, law.c0))
        self.coef += tuple(_c(np.asarray(x, dtype=np.float64)) for x in (law.d, law.e))
        self._fn = _Batched(_fourier_range, num_threads)

    def act(self, obs: np.ndarray) -> np.ndarray:
        o = obs_batch(obs, self.mode, self.dim)
        actions = np.empty((o.shape[0], self.coef[0].shape[0]))
        self._fn.get(o.shape[0])(o, *self.cols, *self.coef, actions)
        return actions


class SpinDriveKernel:
    """The compiled act of a :class:`swm_gym.control.voltage.SpinDrive`."""

    def __init__(self, drive: Any, num_threads: int | str | None = None):
        ctx = drive.ctx
        m_s = ctx.params.geometry.m_s
        lay = layout(ctx.observation_mode, m_s)
        self.model = model_consts(ctx)
        ep = ctx.params.electrical
        kp, ki = drive.gains
        self.args = (
            lay.index("coil_current_0"),
            lay.index("sin_field"),
            lay.index("cos_field"),
            float(kp),
            float(ki),
            float(ep.resistance),
            float(ep.supply_voltage),
        )
        self._fn = _Batched(_spin_drive_range, num_threads)

    def act(self, obs: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        o = np.ascontiguousarray(obs, dtype=np.float64)
        B, m_s = o.shape[0], self.model.rows.shape[1]
        z_out, actions = np.empty((B, m_s)), np.empty((B, m_s))
        self._fn.get(B)(o, *self.model, *self.args, _c(z), z_out, actions)
        return actions, z_out
