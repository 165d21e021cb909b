"""Constrained, offset-free model predictive control (``mpc``, ``mpc-observer``;
docs/controllers.md, "The MPC").

The model: the period-matched torque (control.feedback.period_torque) makes the nominal tilt
end each period where a constant generalized acceleration v would take it, so per axis
(alpha, beta) the nominal tilt is a sampled double integrator, q'' = v + d, with d the
disturbance acceleration that a Kalman extended-state observer estimates (control.observer,
``kalman=True``; d held over the horizon: the offset-free part). In the scaled coordinates
x = (e, e' dt), e = q - q_d, and the input s = (v + d) dt^2 / 2 [rad],

    x+ = A x + B s,  A = [[1, 1], [0, 1]],  B = (1, 2),

the MPC minimizes sum_{i=1}^{N-1} x_i' Q x_i + x_N' P x_N + rho sum_{i=0}^{N-1} s_i^2
(Q = diag(1, qv), P the discrete Riccati solution, so the unconstrained plan's first move
is the infinite-horizon LQ gain) subject to the torque box |T| <= torque_scale (the action's
range) per axis and period of the horizon, with T affine in v at the current pose: T = T_ff +
diag(D M) v (M the tilt mass block, D = diag(1, 1 / cos alpha): torque_for_moments).

Solving: the condensed QP, min 1/2 s' H s + (F x0)' s over the box, has one Hessian for every
env and axis. Where the unconstrained optimum s* = -H^-1 F x0 lies in the box it is the QP's
solution (the KKT conditions hold with zero multipliers), and it is a linear law: the
compiled PD kernel with the LQ gains (control.feedback_nb) computes it with the observer and the
period-matched torque. Where it leaves the box, OSQP solves the QP (one workspace, factorized
once; warm-started from the env's last plan shifted by one period; polished to the exact
active set); the first move's torque is then period_torque's and the observer's prediction
is redone with it. ``backend="numpy"`` runs the PD part as the numpy reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import numpy as np

from swm_gym.control.context import (
    ControllerContext,
    allocate_currents,
    model_context,
    spin_row_currents,
    to_action,
    unpack_obs,
)
from swm_gym.control.feedback import PD, PDState, period_torque
from swm_gym.control.observer import KALMAN_MIN_NOISE, measurement_noise
from swm_gym.control.scheduled import schedule
from swm_gym.envs.actuation import torque_from_action
from swm_gym.physics.lagrangian import mass_matrix

__all__ = [
    "MPC",
    "MPC_HORIZON",
    "MPC_KALMAN_TIME",
    "MPC_QV",
    "MPC_QZ",
    "MPC_RHO",
    "MPCDesign",
    "MPCState",
    "mpc_design",
]

# the design (docs/controllers.md, "The MPC"): 20 periods of horizon (a 17 deg step at the
# torque limit takes about 10); the input weight, chosen on tuning episodes (seeds 10,000,000..)
MPC_HORIZON = 20
MPC_RHO = 1e-2
MPC_QV = 0.0
MPC_QZ = 0.3
# the Kalman observer's design disturbance drifts over 3 s (observer.KALMAN_DISTURBANCE_NM,
# kalman_time; pid-kalman's 10 s): chosen with the weights
MPC_KALMAN_TIME = 3.0
# the plan's violation of the box [rad of s] below which the unconstrained optimum is taken
_BOX_TOL = 1e-12


@dataclass(frozen=True)
class MPCDesign:
    """The condensed QP of one axis (module doc): ``H`` (N, N), ``F`` (N, 2), the
    unconstrained plan s* = -G x0 (``G`` (N, 2)), the terminal weight ``P`` and the first
    move's gains ``kp`` [1/s^2], ``kd`` [1/s] (v = -kp e - kd e' - d)."""

    horizon: int
    dt: float
    rho: float
    qv: float
    qz: float
    H: np.ndarray
    F: np.ndarray
    G: np.ndarray
    P: np.ndarray
    kp: float
    kd: float
    ki: float


def mpc_design(
    dt: float,
    horizon: int = MPC_HORIZON,
    rho: float = MPC_RHO,
    qv: float = MPC_QV,
    qz: float = MPC_QZ,
) -> MPCDesign:
    """The MPC's QP for the control period ``dt`` [s], ``horizon`` periods, input weight
    ``rho``, rate weight ``qv`` and integral weight ``qz`` (module doc)."""
    from scipy.linalg import solve_discrete_are

    if isinstance(horizon, bool) or not isinstance(horizon, int) or not 1 <= horizon <= 200:
        raise ValueError(f"horizon: must be an integer in [1, 200], got {horizon!r}")
    for key, v in (("dt", dt), ("rho", rho), ("qv", qv), ("qz", qz)):
        positive = key in ("dt", "rho")
        ok = isinstance(v, int | float) and math.isfinite(v)
        if not (ok and (v > 0 if positive else v >= 0)):
            raise ValueError(
                f"{key}: must be a finite number {'> 0' if positive else '>= 0'}, got {v!r}"
            )
    N = horizon
    # x = (z, e, e' dt): z = sum of e (the integral / dt), e+ = e + e' dt + s, (e' dt)+ = e' dt
    # + 2 s, z+ = z + e+
    A = np.array([[1.0, 1.0, 1.0], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]])
    B = np.array([[1.0], [1.0], [2.0]])
    Q = np.diag([float(qz), 1.0, float(qv)])
    if qz == 0:  # no integral: the (e, e' dt) part (z is then neither weighted nor needed)
        A, B, Q = A[1:, 1:], B[1:], Q[1:, 1:]
    n = A.shape[0]
    P = solve_discrete_are(A, B, Q, np.array([[rho]]))
    # X = Sx x0 + Su s, X = (x_1, ..., x_N) stacked (n N,)
    Sx = np.zeros((n * N, n))
    Su = np.zeros((n * N, N))
    Ak = np.eye(n)
    for i in range(N):
        Ak = A @ Ak
        Sx[n * i : n * i + n] = Ak
        for j in range(i + 1):
            Su[n * i : n * i + n, j] = (np.linalg.matrix_power(A, i - j) @ B).ravel()
    Qbar = np.kron(np.eye(N), Q)
    Qbar[n * N - n :, n * N - n :] = P
    H = 2.0 * (Su.T @ Qbar @ Su + rho * np.eye(N))
    H = 0.5 * (H + H.T)
    F = 2.0 * Su.T @ Qbar @ Sx
    G = np.linalg.solve(H, F)
    if qz == 0:  # the full state's columns (z, e, e' dt), z's zero
        F = np.concatenate([np.zeros((N, 1)), F], axis=1)
        G = np.concatenate([np.zeros((N, 1)), G], axis=1)
    # s0 = -G0 (z, e, e' dt) and v + d = 2 s0 / dt^2, with e = -(q_d - q) and z = -int / dt
    # (int: the PD's integral of q_d - q): v = ki int + kp (q_d - q) - kd q' - d
    kp = 2.0 * G[0, 1] / dt**2
    kd = 2.0 * G[0, 2] / dt
    ki = 2.0 * G[0, 0] / dt**3
    return MPCDesign(N, float(dt), float(rho), float(qv), float(qz), H, F, G, P, kp, kd, ki)


def design_within(
    dt: float, w_bound: float, horizon: int, rho: float, qv: float, qz: float
) -> MPCDesign:
    """:func:`mpc_design` with the smallest input weight >= ``rho`` whose first move's
    bandwidth sqrt(kp) is <= ``w_bound`` [rad/s] (bisection on log rho)."""
    d = mpc_design(dt, horizon, rho, qv, qz)
    if math.sqrt(d.kp) <= w_bound:
        return d
    lo, hi = math.log(rho), math.log(rho) + 2.0
    while math.sqrt(mpc_design(dt, horizon, math.exp(hi), qv, qz).kp) > w_bound:
        lo, hi = hi, hi + 2.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if math.sqrt(mpc_design(dt, horizon, math.exp(mid), qv, qz).kp) > w_bound:
            lo = mid
        else:
            hi = mid
    return mpc_design(dt, horizon, math.exp(hi), qv, qz)


class MPCState(NamedTuple):
    """The MPC's memory: the PD part's (observer) state and each env's last plan (B, 2, N)
    of s per axis [rad] (the warm start)."""

    inner: PDState
    plan: np.ndarray


class MPC:
    """``mpc`` / ``mpc-observer``: the constrained offset-free MPC (module doc) on the
    measured angles of ``observation_mode`` ("full" or "orientation"). ``horizon``, ``rho``,
    ``qv``, ``qz``: the design (:func:`mpc_design`); ``observer_params``: the Kalman observer's
    options; ``osqp_settings``: OSQP's (they replace the defaults key by key)."""

    OSQP_DEFAULTS: ClassVar[dict[str, Any]] = {
        "eps_abs": 1e-10,
        "eps_rel": 1e-10,
        "max_iter": 4000,
        "polishing": False,  # the exact active set is found by _polish
        "verbose": False,
        "warm_starting": True,
    }

    def __init__(
        self,
        ctx: ControllerContext,
        name: str = "mpc",
        observation_mode: str = "full",
        horizon: int = MPC_HORIZON,
        rho: float = MPC_RHO,
        qv: float = MPC_QV,
        qz: float = MPC_QZ,
        observer_params: dict | None = None,
        osqp_settings: dict | None = None,
        backend: str = "compiled",
        num_threads: int | str | None = None,
    ):
        self.ctx = ctx
        self.name = name
        # the input weight: rho at the default sensor (KALMAN_MIN_NOISE), x (sigma / it)^2 for
        # a noisier one, and raised until the loop's bandwidth sqrt(kp) is within the scheduled
        # PID's physical bounds (sampling, actuation lag, torque range: scheduled.schedule)
        sigma = measurement_noise(ctx)
        self.rho = float(rho) * max(1.0, (sigma / KALMAN_MIN_NOISE) ** 2)
        self.w_bound = schedule(ctx).w
        self.design = design_within(ctx.dt, self.w_bound, horizon, self.rho, qv, qz)
        unknown = set(osqp_settings or {}) - set(self.OSQP_DEFAULTS)
        if unknown:
            raise ValueError(
                f"osqp_settings: unknown key(s) {sorted(unknown)}; known: "
                f"{sorted(self.OSQP_DEFAULTS)}"
            )
        self._options: dict[str, Any] = {
            "name": name,
            "observation_mode": observation_mode,
            "horizon": horizon,
            "rho": rho,
            "qv": qv,
            "qz": qz,
            "observer_params": observer_params,
            "osqp_settings": osqp_settings,
            "backend": backend,
            "num_threads": num_threads,
        }
        self.osqp_settings = {**self.OSQP_DEFAULTS, **(osqp_settings or {})}
        op = {
            "kalman": True,
            "kalman_time": MPC_KALMAN_TIME,
            "substep_scale": 2.0,
            **(observer_params or {}),
        }
        d = self.design
        self.inner = PD(
            ctx,
            kp=d.kp,
            kd=d.kd,
            ki=d.ki,
            anti_windup=True,
            observer=True,
            predictive=True,
            ripple=True,
            eso=True,
            estimated_error=True,
            observation_mode=observation_mode,
            name=name,
            observer_params=op,
            backend=backend,
            num_threads=num_threads,
        )
        self.backend = self.inner.backend
        self.env_overrides = self.inner.env_overrides
        # the compiled PD's model reads the curve from the kernels' table: so does the
        # constrained envs' torque and prediction here (both backends: one model each)
        self.model_ctx = model_ctx = model_context(ctx, self.backend)
        assert self.inner.observer is not None  # the PD runs the Kalman ESO
        self.observer = self.inner.observer.with_context(model_ctx)
        self._solver: Any = None
        self.qp_solves = 0  # how many QPs OSQP solved (the constrained envs' axes)
        self.bvls_solves = 0  # how many of them needed BVLS (OSQP's active set not exact)
        self._chol = np.linalg.cholesky(self.design.H).T

    def with_context(self, ctx: ControllerContext) -> MPC:
        return MPC(ctx, **self._options)

    def init_state(self, num_envs: int) -> MPCState:
        return MPCState(
            self.inner.init_state(num_envs), np.zeros((num_envs, 2, self.design.horizon))
        )

    def restart(self, state: MPCState, idx: np.ndarray) -> MPCState:
        plan = state.plan.copy()
        plan[idx] = 0.0
        return MPCState(self.inner.restart(state.inner, idx), plan)

    def _qp(self):
        if self._solver is None:
            try:
                import osqp
                import scipy.sparse as sp
            except ImportError as exc:  # pragma: no cover - the control extra installs it
                raise ImportError(
                    "the MPC solves its constrained steps with OSQP: pip install "
                    "'swm-gym[control]' (or osqp)"
                ) from exc
            N = self.design.horizon
            solver = osqp.OSQP()
            solver.setup(
                P=sp.csc_matrix(np.triu(self.design.H)),
                q=np.zeros(N),
                A=sp.identity(N, format="csc"),
                l=-np.ones(N),
                u=np.ones(N),
                **self.osqp_settings,
            )
            self._solver = solver
        return self._solver

    def solve_box(self, x0: np.ndarray, lo: float, hi: float, warm: np.ndarray) -> np.ndarray:
        """The QP's plan (N,) for one axis from x0 (3,) in the box [lo, hi] (scalars [rad]),
        OSQP warm-started at ``warm`` (N,)."""
        solver = self._qp()
        N = self.design.horizon
        q = self.design.F @ x0
        solver.update(q=q, l=np.full(N, lo), u=np.full(N, hi))
        # the duals start at zero: the workspace's last solve was another env's problem
        solver.warm_start(x=np.clip(warm, lo, hi), y=np.zeros(N))
        res = solver.solve(raise_error=False)
        self.qp_solves += 1
        if res.info.status_val in (1, 2):  # solved, solved inaccurate
            x = self._polish(np.clip(np.asarray(res.x, dtype=float), lo, hi), q, lo, hi)
            if x is not None:
                return x
        # OSQP stopped short of the active set (or of convergence): the exact active-set
        # solution of the same QP as bounded least squares (scipy's BVLS; H = R'R)
        self.bvls_solves += 1
        from scipy.optimize import lsq_linear

        R = self._chol
        sol = lsq_linear(R, -np.linalg.solve(R.T, q), bounds=(lo, hi), method="bvls", tol=1e-14)
        return np.clip(sol.x, lo, hi)

    def _polish(self, x: np.ndarray, q: np.ndarray, lo: float, hi: float) -> np.ndarray | None:
        """The exact solution on the active set of OSQP's x: the bounds it touches held, the
        free moves solving H_ff x_f = -(q_f + H_fa x_a); kept if the KKT conditions hold
        (free moves inside the box, multipliers of the right sign), else None."""
        H = self.design.H
        tol = 1e-9 * max(hi - lo, 1e-300)
        at_lo, at_hi = x <= lo + tol, x >= hi - tol
        act = at_lo | at_hi
        y = x.copy()
        y[at_lo], y[at_hi] = lo, hi
        free = ~act
        if free.any():
            rhs = -(q[free] + H[np.ix_(free, act)] @ y[act])
            y[free] = np.linalg.solve(H[np.ix_(free, free)], rhs)
        grad = H @ y + q  # = -multipliers on the active bounds
        ok = np.all((y[free] >= lo - tol) & (y[free] <= hi + tol))
        ok &= bool(np.all(grad[at_lo] >= -1e-9 * np.abs(q).max())) if at_lo.any() else True
        ok &= bool(np.all(grad[at_hi] <= 1e-9 * np.abs(q).max())) if at_hi.any() else True
        return np.clip(y, lo, hi) if ok else None

    def act(self, obs: np.ndarray, state: MPCState):
        ctx = self.ctx
        dt, ts = ctx.dt, ctx.torque_scale
        a, inner = self.inner.act(obs, state.inner)
        ob = inner.observer
        assert ob is not None and ob.x3 is not None
        o = unpack_obs(obs, ctx.observation_mode)
        e = ob.x1[:, :2] - o.target
        z = -inner.integral / dt
        X0 = np.stack([z, e, ob.x2[:, :2] * dt], axis=-1)  # (B, 2 axes, 3)
        plan = -np.einsum("nk,bjk->bjn", self.design.G, X0)  # (B, 2, N)
        d = ob.x3[:, :2]
        y = ob.y_prev  # the measurement the PD used (gamma unwrapped)
        r = self.model_ctx.params.rotor
        M = mass_matrix(y, r.I_a, r.I_t)
        m = np.stack([M[:, 0, 0], M[:, 1, 1] / np.cos(y[:, 0])], axis=1)  # dT / dv per axis
        v0 = 2.0 * plan[:, :, 0] / dt**2 - d
        clipped = np.any(np.abs(a) >= 1.0, axis=1)
        T_ff = a * ts - m * v0  # the torque of v = 0 (exact where the action is not clipped)
        idx = np.flatnonzero(clipped)
        if idx.size:
            u_spin = spin_row_currents(self.model_ctx, o.theta[idx])
            T_ff[idx] = period_torque(
                self.model_ctx, y[idx], ob.x2[idx], u_spin, np.zeros((idx.size, 2))
            )[:, :2]
        # the box of s: T_ff + m (2 s / dt^2 - d) in [-ts, ts]
        half = 0.5 * dt * dt
        lo = ((-ts - T_ff) / m + d) * half
        hi = ((ts - T_ff) / m + d) * half
        lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
        out = (plan < lo[:, :, None] - _BOX_TOL) | (plan > hi[:, :, None] + _BOX_TOL)
        bad = np.flatnonzero(clipped | np.any(out, axis=(1, 2)))
        if bad.size:
            warm = np.concatenate([state.plan[:, :, 1:], state.plan[:, :, -1:]], axis=2)
            for b in bad:
                for j in range(2):
                    plan[b, j] = self.solve_box(
                        X0[b, j], float(lo[b, j]), float(hi[b, j]), warm[b, j]
                    )
            a, ob = self._constrained(a, ob, plan, bad, o.theta, d)
            inner = inner._replace(observer=ob)
        return a, MPCState(inner, plan)

    def _constrained(self, a, ob, plan, bad, theta, d):
        """The actions of the envs ``bad`` from their constrained plans' first moves, and the
        observer's prediction redone with them (as PD.act propagates)."""
        ctx = self.model_ctx
        v = 2.0 * plan[bad, :, 0] / ctx.dt**2 - d[bad]
        y = ob.y_prev[bad]
        u_spin = spin_row_currents(ctx, theta[bad])
        T = period_torque(ctx, y, ob.x2[bad], u_spin, v)
        a = a.copy()
        a[bad] = to_action(ctx, T)
        u = allocate_currents(ctx, y, u_spin, torque_from_action(a[bad], ctx.torque_scale))
        p1, p2 = self.observer.predict(
            ob.x1[bad], ob.x2[bad], u, np.zeros((bad.size, 3)), ob.x3[bad]
        )
        pred_x1, pred_x2 = ob.pred_x1.copy(), ob.pred_x2.copy()
        pred_x1[bad], pred_x2[bad] = p1, p2
        return a, ob._replace(pred_x1=pred_x1, pred_x2=pred_x2)
