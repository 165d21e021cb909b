"""Constrained, offset-free model predictive control (``mpc``, ``mpc-observer``;
docs/controllers.md, "The MPC").

The model: the period-matched torque (control.feedback.period_torque) makes the nominal tilt
end each period where a constant generalized acceleration v would take it, so per axis
(alpha, beta) the nominal tilt is a sampled double integrator, q'' = v + d, with d the
disturbance acceleration that a Kalman extended-state observer estimates (control.observer,
``kalman=True``; d held over the horizon: the offset-free part). In the scaled coordinates
x = (z, e, e' dt), e = q - q_d, z the sum of e (the integral over dt), and the input
s = (v + d) dt^2 / 2 [rad]: e+ = e + e' dt + s, (e' dt)+ = e' dt + 2 s, z+ = z + e+.

The MPC minimizes sum_{i=1}^{N-1} x_i' Q x_i + x_N' P x_N + rho sum_{i=0}^{N-1} s_i^2
(Q = diag(qz, 1, qv), P the discrete Riccati solution, so the unconstrained plan's first move
is the infinite-horizon LQ gain) subject to the torque box |T| <= torque_scale (the action's
range) per axis and period of the horizon, with T affine in v at the current pose: T = T_ff +
diag(D M) v (M the tilt mass block, D = diag(1, 1 / cos alpha): torque_for_moments).

Solving: the plan is prestabilized around the LQ law, s_i = -K x_i + c_i, so s = Ls x0 + Ms c
and the horizon's cost is a constant plus (rho + B'PB) |c|^2: the QP min |c|^2 subject to the
box on s is well conditioned (the condensed form in s has a Hessian of condition 1e8). Where
the LQ plan (c = 0) lies in the box it is the QP's solution, and its first move is a PID: the
compiled PD kernel with those gains (control.feedback_nb) computes it with the observer and
the period-matched torque. Where it leaves the box, DAQP (a dual active-set QP solver: exact
in finitely many steps) solves the QP, warm-started from the env's last multipliers shifted
by one period; the first move's torque is then period_torque's and the observer's
prediction is redone with it. The reference is pid-scheduled's shaped one (scheduled.Shaper,
its limits from the LQ law's bandwidth). ``backend="numpy"`` runs the PID part as the numpy
reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from swm_gym.control.context import (
    ControllerContext,
    allocate_currents,
    model_context,
    spin_row_currents,
    to_action,
    unpack_obs,
)
from swm_gym.control.feedback import period_torque
from swm_gym.control.jumps import MIN_SNR, JumpBank, JumpState, jump_snr
from swm_gym.control.observer import KALMAN_MIN_NOISE, measurement_noise
from swm_gym.control.scheduled import Gains, ScheduledPID, ShapedState, schedule
from swm_gym.envs.actuation import torque_from_action
from swm_gym.physics.lagrangian import mass_matrix
from swm_gym.physics.params import RotorParams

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
    "rotor_kalman_time",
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


def rotor_kalman_time(ctx: ControllerContext) -> float:
    """The Kalman design time [s] of ``mpc-adaptive``'s members on the context's rotor: the
    time that gives their observer the gains it has on SWM-v1's rotor (Table 3's I_t) with
    MPC_KALMAN_TIME. The design disturbance is a torque drifting over the design time; its
    acceleration's random walk, (KALMAN_DISTURBANCE_NM / I_t) / sqrt(time), is the same on a
    rotor whose time is MPC_KALMAN_TIME (I_ref / I_t)^2 (the physical rotor, 114 times heavier:
    2.3e-4 s). ``mpc`` keeps MPC_KALMAN_TIME on every rotor. docs/controllers.md, "The
    adaptive MPC on a heavier rotor"."""
    return MPC_KALMAN_TIME * (RotorParams().I_t / ctx.params.rotor.I_t) ** 2


# the plan's violation of the box [rad of s] below which the unconstrained optimum is taken
_BOX_TOL = 1e-12


@dataclass(frozen=True)
class MPCDesign:
    """The QP of one axis (module doc) in the prestabilized plan: the terminal weight ``P``,
    the plan s = Ls x0 + Ms c (``Ls`` (N, 3), ``Ms`` (N, N), unit lower triangular) of the
    perturbations c of the LQ law, whose cost is ``weight`` |c|^2 plus a constant, and the
    first move's gains ``kp`` [1/s^2], ``kd`` [1/s], ``ki`` [1/s^3] (the PID of c = 0)."""

    horizon: int
    dt: float
    rho: float
    qv: float
    qz: float
    P: np.ndarray
    Ls: np.ndarray
    Ms: np.ndarray
    weight: float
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
    # the prestabilized plan: s_i = -K x_i + c_i under the LQ gain K, x_{i+1} = Acl x_i + B c_i;
    # with the terminal weight P the horizon's cost is then const + (rho + B'PB) |c|^2
    # (docs/controllers.md, "The MPC"), and s = Ls x0 + Ms c
    weight = float(rho + (B.T @ P @ B)[0, 0])
    K = (B.T @ P @ A) / weight
    Acl = A - B @ K
    Ls = np.zeros((N, n))
    Ms = np.eye(N)
    Ai = np.eye(n)
    for i in range(N):
        Ls[i] = -(K @ Ai).ravel()
        Ai = Acl @ Ai
    for i in range(N):
        for j in range(i):
            Ms[i, j] = -(K @ np.linalg.matrix_power(Acl, i - 1 - j) @ B)[0, 0]
    if qz == 0:  # the full state's columns (z, e, e' dt), z's zero
        Ls = np.concatenate([np.zeros((N, 1)), Ls], axis=1)
    # s0 = Ls0 (z, e, e' dt) and v + d = 2 s0 / dt^2, with e = -(q_d - q) and z = -int / dt
    # (int: the PD's integral of q_d - q): v = ki int + kp (q_d - q) - kd q' - d
    kp = -2.0 * Ls[0, 1] / dt**2
    kd = -2.0 * Ls[0, 2] / dt
    ki = -2.0 * Ls[0, 0] / dt**3
    return MPCDesign(N, float(dt), float(rho), float(qv), float(qz), P, Ls, Ms, weight, kp, kd, ki)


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
    """The MPC's memory: the shaped PID's state (reference, integral, observer) and the
    multipliers (B, 2, N) of each env's last QP per axis (DAQP's warm start; zero where the
    box did not bind)."""

    inner: ShapedState
    duals: np.ndarray
    jumps: JumpState | None = None  # the jump-aware estimate's (``jumps``; control.jumps)


class MPC:
    """``mpc`` / ``mpc-observer``: the constrained offset-free MPC (module doc) on the
    measured angles of ``observation_mode`` ("full" or "orientation"). ``horizon``, ``rho``,
    ``qv``, ``qz``: the design (:func:`mpc_design`); ``observer_params``: the Kalman observer's
    options; ``jumps``: the jump-aware estimate in front of it (control.jumps.JumpBank; True
    or its options), used where the sensor resolves a period of the design torque
    (jump_snr >= MIN_SNR; :attr:`jumps_active`)."""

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
        jumps: bool | dict = False,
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
        self._options: dict[str, Any] = {
            "name": name,
            "observation_mode": observation_mode,
            "horizon": horizon,
            "rho": rho,
            "qv": qv,
            "qz": qz,
            "observer_params": observer_params,
            "jumps": jumps,
            "backend": backend,
            "num_threads": num_threads,
        }
        if not (isinstance(jumps, bool) or isinstance(jumps, dict)):
            raise ValueError(f"jumps: True, False or a dict of JumpBank's options, got {jumps!r}")
        # the bank runs where the sensor resolves one period of the design torque
        self.bank: JumpBank | None = None
        if jumps is not False and jump_snr(ctx) >= MIN_SNR:
            self.bank = JumpBank(ctx, **(jumps if isinstance(jumps, dict) else {}))
        op = {
            "kalman": True,
            "kalman_time": MPC_KALMAN_TIME if self.bank is None else self.bank.base_time,
            "substep_scale": 2.0,
            **(observer_params or {}),
        }
        if self.bank is not None and op["kalman_time"] != self.bank.base_time:
            raise ValueError("observer_params: kalman_time is the jump bank's slowest design time")
        d = self.design
        w = math.sqrt(d.kp)
        bounds = schedule(ctx)
        gains = Gains(w, bounds.w_dt, bounds.w_lag, bounds.w_torque, d.kd / (2.0 * w),
                      d.kp, d.kd, d.ki)  # fmt: skip
        # the LQ law (c = 0) with pid-scheduled's reference shaper (limits from its bandwidth):
        # the box is modelled at the current pose, which holds for the moves of one horizon
        # only if the reference moves at the shaper's rate (a 20 deg step at the torque
        # limit in one go overshoots into the workspace bound: docs/controllers.md)
        self.inner = ScheduledPID(
            ctx,
            name,
            observer=True,
            observer_params=op,
            eso=True,
            ripple=True,
            observation_mode=observation_mode,
            estimated_error=True,
            gains=gains,
            backend=backend,
            num_threads=num_threads,
        )
        self.backend = self.inner.backend
        self.env_overrides = self.inner.env_overrides
        # the compiled PD's model reads the curve from the kernels' table: so does the
        # constrained envs' torque and prediction here (both backends: one model each)
        self.model_ctx = model_ctx = model_context(ctx, self.backend)
        assert self.inner.inner.observer is not None  # the PID runs the Kalman ESO
        self.observer = self.inner.inner.observer.with_context(model_ctx)
        self.qp_solves = 0  # how many QPs DAQP solved (the constrained envs' axes)

    def with_context(self, ctx: ControllerContext) -> MPC:
        return MPC(ctx, **self._options)

    @property
    def jumps_active(self) -> bool:
        """Whether the jump-aware estimate runs (``jumps`` asked and the sensor allows)."""
        return self.bank is not None

    def init_state(self, num_envs: int) -> MPCState:
        z = np.zeros((num_envs, 2, self.design.horizon))
        jumps = None if self.bank is None else self.bank.init_state(num_envs)
        return MPCState(self.inner.init_state(num_envs), z, jumps)

    def restart(self, state: MPCState, idx: np.ndarray) -> MPCState:
        duals = state.duals.copy()
        duals[idx] = 0.0
        jumps = state.jumps
        if self.bank is not None and jumps is not None:
            jumps = self.bank.restart(jumps, idx)
        return MPCState(self.inner.restart(state.inner, idx), duals, jumps)

    def solve_box(
        self, x0: np.ndarray, lo: float, hi: float, duals: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """(plan (N,), the bounds' multipliers (N,)) of the QP of one axis from x0 (3,) in the
        box [lo, hi] [rad], by DAQP's dual active-set method warm-started at ``duals`` (the
        last period's multipliers, shifted): min |c|^2 subject to lo <= Ls x0 + Ms c <= hi,
        c in units of the box's width."""
        try:
            import daqp
        except ImportError as exc:  # pragma: no cover - the control extra installs it
            raise ImportError(
                "the MPC solves its constrained steps with DAQP: pip install "
                "'swm-gym[control]' (or daqp)"
            ) from exc
        d = self.design
        N = d.horizon
        w = hi - lo
        s_lq = d.Ls @ x0  # the LQ law's plan (c = 0)
        c, _, flag, info = daqp.solve(
            np.eye(N),
            np.zeros(N),
            d.Ms,
            (hi - s_lq) / w,
            (lo - s_lq) / w,
            np.zeros(N, dtype=np.intc),
            dual_start=None if duals is None else np.ascontiguousarray(duals),
            primal_tol=1e-12,
        )
        self.qp_solves += 1
        if flag not in (1, 2):  # optimal, soft optimal; a box with lo < hi is feasible
            raise RuntimeError(f"DAQP: exit flag {flag} on a box-constrained QP")
        plan = s_lq + d.Ms @ (np.asarray(c) * w)
        return np.clip(plan, lo, hi), np.asarray(info["lam"], dtype=float)

    def act(self, obs: np.ndarray, state: MPCState):
        ctx = self.ctx
        dt, ts = ctx.dt, ctx.torque_scale
        jumps = state.jumps
        if self.bank is not None:
            if jumps is None:
                raise ValueError("state: made without the jump bank (use init_state)")
            s_in = state.inner
            ob0 = s_in.inner.observer
            assert ob0 is not None
            q = unpack_obs(obs, ctx.observation_mode).angles
            ob0, jumps = self.bank.correct(jumps, ob0, q)
            state = state._replace(inner=s_in._replace(inner=s_in.inner._replace(observer=ob0)))
        a, shaped = self.inner.act(obs, state.inner)
        ob = shaped.inner.observer
        assert ob is not None and ob.x3 is not None
        o = unpack_obs(obs, ctx.observation_mode)
        e = ob.x1[:, :2] - shaped.ref  # the error from the shaped reference
        z = -shaped.inner.integral / dt
        X0 = np.stack([z, e, ob.x2[:, :2] * dt], axis=-1)  # (B, 2 axes, 3)
        plan = np.einsum("nk,bjk->bjn", self.design.Ls, X0)  # (B, 2, N): the LQ law's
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
        # a lost episode has no QP and keeps the LQ law's clipped action: a box of no width or
        # a non-finite one (a pose at the Euler singularity), or an estimate 1 rad or more from
        # the reference (beyond the workspace: diverged)
        solvable = np.all(np.isfinite(lo) & np.isfinite(hi) & (hi > lo), axis=1)
        solvable &= np.all(np.isfinite(X0) & (np.abs(X0[..., 1:2]) < 1.0), axis=(1, 2))
        bad = np.flatnonzero((clipped | np.any(out, axis=(1, 2))) & solvable)
        duals = np.zeros_like(plan)
        if bad.size:
            warm = np.concatenate([state.duals[:, :, 1:], state.duals[:, :, -1:]], axis=2)
            for b in bad:
                for j in range(2):
                    plan[b, j], duals[b, j] = self.solve_box(
                        X0[b, j], float(lo[b, j]), float(hi[b, j]), warm[b, j]
                    )
            a, ob = self._constrained(a, ob, plan, bad, o.theta, d)
            shaped = shaped._replace(inner=shaped.inner._replace(observer=ob))
        return a, MPCState(shaped, duals, jumps)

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
