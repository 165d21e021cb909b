"""Compiled twin of :mod:`swm_gym.control.context`: the model pieces every compiled controller
uses, and the compiled controllers' shared design.

Each classical controller's ``act`` for B envs is one compiled call, in the twin of its numpy
reference (control.feedback_nb, lqr_nb, open_loop_nb, voltage_nb; the observer's and the
shaper's pieces in observer_nb and scheduled_nb). The reference stays selectable with
``backend="numpy"``. Here, one function per formula of control.context:

- the nominal torque matrix at XYZ angles (:func:`torque_matrix_at`:
  physics.geometry_nb.euler_xyz_matrix, then physics.torque_nb.torque_matrix_one);
- the env's allocator on the increments (:func:`allocate`: physics.allocation_nb.bvls_one for
  ``allocator="exact"``, redistribute_one for ``"redistribute"``, the env's own two);
- the feed-forward torque (:func:`feedforward_torque`) and the spin row (:func:`spin_row`);
- :class:`Model`, the nominal model and task options every kernel reads
  (:func:`model_consts`), and :class:`ControllerScratch`, the scratch arrays of one range of
  envs, named here and built by :func:`controller_scratch` (the rows of its blocks:
  ``COL_*`` observation columns, ``V_*`` 3-vectors, ``CUR_*`` current vectors).

Per controller, the act of one env is a function of its own, called from a plain loop over a
range of envs (``*_range``, the GIL released); physics.binding.RangeKernel runs the whole
batch in one call or ranges on threads, picked by physics.binding.ThreadPolicy (identical
results: the same code, the envs independent).

The curve: the torque matrix reads g(c) from the kernels' cubic-spline table
(physics.torque_nb.g_table), as the env's own actuator model does, not the closed form of
TorqueCurve.g (an arccos and an exp per pole-pair combination: 80 per torque matrix, 18 torque
matrices per act of pid-observer). The two differ by ~1e-9 of the peak; in closed loop that
moves the actions by <= 5e-11 and the states by <= 1e-10 of their magnitude (every controller
but pd-torque-level-observer, whose loop is unstable at the 1 ms period and amplifies any
perturbation; docs/controllers.md, "Compiled controllers"), within the 1e-9 target. The
equality tests compare against the numpy path on the same table
(physics.tabulated_curve.TabulatedCurve in the context's parameters), which separates the
transcription from the curve's approximation, and also against the unchanged numpy path.

Floating point: strict IEEE (physics.binding.FASTMATH is empty), so the results do not depend
on how or when the code was compiled (tests/test_compile_cache.py checks every controller cold
and warm). Entry points take their NamedTuples' fields flat and rebuild them inside (numba
types flat arrays in C, a NamedTuple argument in Python). Inputs are never written: the new
state goes into fresh arrays, so the controllers stay immutable.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from swm_gym.envs.layout import layout
from swm_gym.physics import switching
from swm_gym.physics.allocation import default_max_iter
from swm_gym.physics.allocation_nb import bvls_one, bvls_warm, redistribute_one
from swm_gym.physics.binding import FASTMATH
from swm_gym.physics.geometry_nb import euler_xyz_matrix
from swm_gym.physics.lagrangian_nb import generalized_force_one
from swm_gym.physics.torque import ALLOC_DAMPING, DAMPING, SIGMA_MIN
from swm_gym.physics.torque_nb import KernelParams, kernel_params, torque_matrix_one

__all__ = [
    "ControllerScratch",
    "Model",
    "allocate",
    "allocate_m",
    "clip1",
    "col",
    "controller_scratch",
    "feedforward_torque",
    "matvec",
    "model_consts",
    "row_currents",
    "spin_row",
    "torque_matrix_at",
]

# observation columns the kernels read (Model.cols; -1 where the mode has none)
(
    COL_ALPHA,
    COL_BETA,
    COL_SG,
    COL_CG,
    COL_ADOT,
    COL_BDOT,
    COL_SPIN,
    COL_AT,
    COL_BT,
    COL_SF,
    COL_CF,
) = range(11)
# rows of the scratch block of 3-vectors (ControllerScratch.v)
V_RES, V_Y, V_TSP, V_ACC, V_ANGM, V_TM, V_Q, V_D, V_P1, V_P2 = range(10)
V_KV = 10  # 4 rows: the observer's RK4 stages, accelerations
V_KX = 14  # 4 rows: the stages, rates
V_XS, V_TX, V_YM, V_RATES, V_T, V_TINC, V_V3, V_QFB = range(18, 26)
V_NODE = 26  # 3 rows: the period-matched torque's node poses
V_NRATE = 29  # 3 rows: their rates
V_NACC = 32  # the weighted tilt acceleration
N_VEC = 33
# rows of the scratch block of current vectors (ControllerScratch.cur)
CUR_USPIN, CUR_U, CUR_DU, CUR_LO, CUR_HI = range(5)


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
    stator_cols: (
        np.ndarray
    )  # (3, m_s): the stator axes by column (physics.torque_nb.torque_matrix_one)
    rotor_axes: np.ndarray  # (m_r, 3)
    table: np.ndarray  # (cells, 4) spline of g (physics.torque_nb.g_table)
    cols: np.ndarray  # (11,) int64 observation columns (-1: not in the mode)


# kernel_params per parameter object (with_context rebuilds controllers every period in
# experiments.reproduce; the table is the costly part): id -> (params, KernelParams)
_KP_CACHE: dict[int, tuple[Any, KernelParams]] = {}


def cached_kernel_params(params: Any) -> KernelParams:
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
    kp = cached_kernel_params(p)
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


class ControllerScratch(NamedTuple):
    R: np.ndarray  # (3, 3)
    r: np.ndarray  # (m_r, 3 + m_s) torque-matrix scratch
    K0: np.ndarray  # (3, m_s) K at the measured pose
    Km: np.ndarray  # (3, m_s) K at the feed-forward / mid-period pose
    Kx: np.ndarray  # (3, m_s) K at the observer's stage poses
    Kn: np.ndarray  # (3, 3, m_s) K at the period-matched torque's nodes
    cur: np.ndarray  # (5, m_s) u_spin, u, du, lo, hi
    free: np.ndarray  # (m_s,) bool (redistributed inverse)
    iwork: np.ndarray  # bvls_one workspace
    awork: np.ndarray
    asmall: np.ndarray
    A: np.ndarray  # (3, 3) (redistributed inverse)
    v: np.ndarray  # (N_VEC, 3) 3-vectors
    lqi: np.ndarray  # (8,) the LQI state e, e', int e, a


@njit(cache=True)
def controller_scratch(m_s, m_r):
    return ControllerScratch(
        np.empty((3, 3)),
        np.empty((m_r, 3 + m_s)),
        np.empty((3, m_s)),
        np.empty((3, m_s)),
        np.empty((3, m_s)),
        np.empty((3, 3, m_s)),
        np.empty((5, m_s)),
        np.empty(m_s, dtype=np.bool_),
        np.empty((2, m_s), dtype=np.int64),
        np.empty((m_s, 5)),
        np.empty((6, 8)),
        np.empty((3, 3)),
        np.zeros((N_VEC, 3)),
        np.zeros(8),
    )


# -- the model pieces of control.context ------------------------------------------------------


@njit(cache=True, inline="always")
def col(o, i):
    # an observation entry as float64 (unpack_obs converts before any arithmetic)
    return float(o[i])


@njit(cache=True, inline="always")
def spin_row(m, theta):
    # context.spin_row_currents: the row whose electrical angle is theta
    return round((theta - m.theta0) / m.estep) % m.rows.shape[0]


@njit(cache=True, inline="always")
def matvec(K, u, out):
    # torque.forward_torque for one rotor: out (3,) = K u
    for i in range(3):
        s = 0.0
        for j in range(u.shape[0]):
            s += K[i, j] * u[j]
        out[i] = s


@njit(cache=True, inline="always")
def torque_matrix_at(m, a, b, g, R, r, K):
    # context.nominal_torque_matrix: K (3, m_s) at XYZ angles (a, b, g), unit curve scale
    euler_xyz_matrix(a, b, g, R)
    torque_matrix_one(R, m.stator_cols, m.rotor_axes, m.table, 1.0, r, K)


@njit(cache=True, fastmath=FASTMATH)
def allocate(
    K, T, u_spin, u_sat, exact, lam, max_iter, sigma_min, damping, warm, du, lo, hi, free,
    iwork, awork, asmall, A, res, y
):  # fmt: skip
    """The env's allocator (context.allocate_currents before the clip): the increments du
    (m_s,) for the inclination torque T at K, in the bounds -u_sat - u_spin, u_sat - u_spin;
    ``exact``: physics.allocation_nb.bvls_one (damping lam, iteration cap max_iter), else
    allocation_nb.redistribute_one; the rest is scratch. ``warm``: the last call had the same K and
    u_spin, and its result is still in du and iwork: the exact allocator starts from its
    working set (allocation_nb.bvls_warm: the same minimizer, fewer solves). Not inlined (the two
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
def allocate_m(m, K, T, u_spin, du, sc, warm):
    # allocate with the model's allocator and the scratch
    allocate(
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
        sc.cur[CUR_LO],
        sc.cur[CUR_HI],
        sc.free,
        sc.iwork,
        sc.awork,
        sc.asmall,
        sc.A,
        sc.v[V_RES],
        sc.v[V_Y],
    )


@njit(cache=True, inline="always")
def feedforward_torque(m, t0, t1, gamma, u_spin, T, sc):
    """context.feedforward_torque: T (3,) cancelling the spin currents' moments at the target
    pose (t0, t1, gamma + dt/2 spin_rate) (eqs. 10-12)."""
    g_pred = gamma + 0.5 * m.spin_rate * m.dt
    torque_matrix_at(m, t0, t1, g_pred, sc.R, sc.r, sc.Km)
    Tsp, Q = sc.v[V_TSP], sc.v[V_Q]
    matvec(sc.Km, u_spin, Tsp)
    generalized_force_one(t0, t1, Tsp, Q)
    T[0] = -Q[0]
    T[1] = -Q[1] / math.cos(t0)
    T[2] = 0.0


# -- the observer (control.observer) ---------------------------------------------------------


@njit(cache=True, inline="always")
def clip1(x):
    return min(max(x, -1.0), 1.0)


@njit(cache=True, inline="always")
def row_currents(m, theta, u_spin):
    # context.spin_row_currents into u_spin (m_s,); returns the row
    row = spin_row(m, theta)
    for j in range(u_spin.shape[0]):
        u_spin[j] = m.rows[row, j]
    return row
