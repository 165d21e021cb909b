"""Adaptive control against an unknown plant: an online estimate of its gain and damping and
a bank of controllers designed for them (``mpc-adaptive``; docs/controllers.md, "The adaptive
MPC").

Why two numbers. With the torque curve scaled by s_c, the inertia by s_J and the viscous friction
by s_F (all unknown to the controller), the rotor obeys s_J (M q'' + C q') + s_F F q' = s_c Q(q,
u), so q'' = g M^-1 Q - M^-1 C q' - h M^-1 F q' with the gain g = s_c / s_J and the damping factor
h = s_F / s_J: the plant is the nominal model with the curve scaled by g and the friction by h (the
friction, 518 /s of the tilt rate at the default rotor, is not small). A controller designed for
that model is designed for the plant. Its context (:func:`scaled_context`) also scales the torque
per unit action by g: the env allocates an action a with the nominal curve, u = K^-1 (5 a), and the
scaled model allocates the torque g 5 a with g K, the same currents; so the scaled controller's
actions pass to the env unchanged, and its torque box is the env's.

The estimate (:class:`GainEstimator`). A Kalman filter per env on the measured angles (alpha, beta
and the spin angle gamma), with the state (angle, rate, disturbance acceleration) of each and (g,
h); the disturbances drift as random walks. Over each period the model (an RK4 of the Lagrangian
with the magnetic torque scaled by g and the friction by h, per env, on the currents the env
applies: the command acting in the measured period, allocated at the measured pose as the env's
driver does) is run at the estimate and at g, h each 0.1 % up: the differences are the increments'
sensitivities, the filter's transition (an extended Kalman filter, linearized at the estimate). The
spin's own motion (the drive's steps swing its rate by about +-50 rad/s at the 8 ms switching rate,
driven by the switching law's currents, not by the disturbance) identifies g and h within about 1 %
in 0.1 s.

The gate. The tilt's innovations also inform g and h, but under feedback the tilt command answers
the disturbance and the noise, which a random walk does not model (steps, sinusoids): a filter on
the tilt alone drifted from 1 to 0.47-1.2 on the nominal plant and from 2.6 down to 1.3-1.5 at 3x
within a second. So the tilt's innovations update (g, h) only while the measured angles are more
than ``gate_deg`` from the target (a move; a growing oscillation also opens it); otherwise their
gain rows are zero (Schmidt's consider parameters; the covariance in Joseph form). The spin's
innovations always do.

The bank (:class:`Adaptive`). ``inner`` is built, lazily, for the (g, h) of a logarithmic grid
(``grid``, 0.25-4 in 25 steps for each by default); each env runs the member nearest to its
estimate, switching a coordinate only when the estimate is more than ``hysteresis`` grid steps
(0.75) from the member's. The members share one state (they are one class, on one task): a switch
hands the running state (observer, integral, reference) to the new member.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from swm_gym.control.context import (
    ControllerContext,
    allocate_currents,
    model_context,
    model_torque,
    spin_row_currents,
    unpack_obs,
)
from swm_gym.control.observer import HighGainObserver, measurement_noise
from swm_gym.control.observer_nb import ModelStep
from swm_gym.control.predictor import horizon
from swm_gym.envs.actuation import torque_from_action
from swm_gym.physics.lagrangian import (
    body_rate_jacobian,
    coriolis,
    generalized_force,
    mass_matrix,
)

__all__ = [
    "ADAPTIVE_GRID",
    "Adaptive",
    "AdaptiveState",
    "GainEstimator",
    "GainState",
    "scaled_context",
    "select",
]

# the bank's gains: 0.25-4 (the stress suite's corners span 1/3-3), 25 members (a step of
# 12 % in the gain)
ADAPTIVE_GRID = (0.25, 4.0, 25)
# the estimator's design: the prior SD of the gain, its drift [1/sqrt(s)], the disturbance's
# scale [N m] and drift time [s], the gate [deg]
GAIN_PRIOR_SD = 0.5
GAIN_DRIFT = 0.05
DISTURBANCE_NM = 0.2
DISTURBANCE_TIME = 0.1
GATE_DEG = 1.0
HYSTERESIS = 0.75

# the state: (angle, rate, disturbance acceleration) of alpha, beta and gamma, then the gain
# and the damping factor
_AXES = ((0, 1, 2), (3, 4, 5), (6, 7, 8))
_MEASURED = [0, 3, 6]
_G, _H = 9, 10
_N = 11
# the range of (g, h) where the model is evaluated, and the forward difference's step
_RANGE = (0.05, 20.0)
_EPS = 1e-3
# the rate [rad/s] beyond which the filter is lost (restarted)
MAX_RATE = 1e3
# the spin rate's prior SD at a start [rad/s]: the drive's steps swing it by about +-50
SPIN_RATE_SD = 50.0


def scaled_context(ctx: ControllerContext, gain: float, damping: float = 1.0) -> ControllerContext:
    """The context of the plant with gain ``gain`` and damping factor ``damping``: the curve
    and the torque per unit action scaled by the gain (module doc: the same currents for the
    same action), the viscous friction by the damping factor."""
    p = ctx.params
    curve = p.curve.scaled(p.curve.scale * gain)
    r = p.rotor
    split = {k: getattr(r, k) * damping for k in ("friction_spin", "friction_tilt")
             if getattr(r, k) is not None}  # fmt: skip
    rotor = dataclasses.replace(r, friction=r.friction * damping, **split)
    return dataclasses.replace(
        ctx,
        params=dataclasses.replace(p, curve=curve, rotor=rotor),
        torque_scale=ctx.torque_scale * gain,
    )


def select(state: Any, rows: np.ndarray, B: int) -> Any:
    """The rows ``rows`` of a batch state (NamedTuples, tuples and (B, ...) arrays; anything
    else is shared and kept)."""
    if isinstance(state, np.ndarray) and state.ndim >= 1 and state.shape[0] == B:
        return state[rows]
    if isinstance(state, tuple):
        parts = [select(v, rows, B) for v in state]
        return type(state)(*parts) if hasattr(state, "_fields") else tuple(parts)
    return state


def _merge(state: Any, part: Any, rows: np.ndarray, B: int) -> Any:
    """``state`` with the rows ``rows`` replaced by ``part`` (the inverse of :func:`select`)."""
    if isinstance(state, np.ndarray) and state.ndim >= 1 and state.shape[0] == B:
        out = state.copy()
        out[rows] = part
        return out
    if isinstance(state, tuple):
        parts = [_merge(v, w, rows, B) for v, w in zip(state, part, strict=True)]
        return type(state)(*parts) if hasattr(state, "_fields") else tuple(parts)
    return state


class GainState(NamedTuple):
    """The estimator's memory: the prediction for the next measurement (angles, rates (B, 3),
    gamma unwrapped), the disturbance accelerations (B, 3), the gain and the damping factor
    (B,), the covariance (B, 11, 11), the last measurement, the commands sent but not yet
    acting (B, D + s, 2) and ``fresh`` (B,) int: how many of the next measurements
    re-initialise it (1 + the sensing delay after a start: the env repeats the reset
    observation until its delay has passed)."""

    x1: np.ndarray
    x2: np.ndarray
    d: np.ndarray
    g: np.ndarray
    h: np.ndarray
    P: np.ndarray
    y_prev: np.ndarray
    actions: np.ndarray
    fresh: np.ndarray


def _positive(key: str, v: Any) -> float:
    x = float(v) if isinstance(v, numbers.Real) and not isinstance(v, bool) else math.nan
    if not (math.isfinite(x) and x > 0):
        raise ValueError(f"{key}: must be a finite number > 0, got {v!r}")
    return x


class GainEstimator:
    """The extended Kalman filter of the plant's gain and damping factor (module doc), on the
    measured angles of the context's observation mode; the nominal model from ``ctx`` (with
    ``backend`` "compiled": the kernels' curve, and the model step in control.observer_nb)."""

    def __init__(
        self,
        ctx: ControllerContext,
        backend: str = "compiled",
        prior_sd: float = GAIN_PRIOR_SD,
        drift: float = GAIN_DRIFT,
        disturbance_nm: float = DISTURBANCE_NM,
        disturbance_time: float = DISTURBANCE_TIME,
        gate_deg: float = GATE_DEG,
    ):
        self.ctx = ctx
        self.prior_sd = _positive("prior_sd", prior_sd)
        self.drift = _positive("drift", drift)
        d_nm = _positive("disturbance_nm", disturbance_nm)
        d_time = _positive("disturbance_time", disturbance_time)
        self.gate = math.radians(_positive("gate_deg", gate_deg))
        self.model_ctx = model_context(ctx, backend)
        # the RK4 substeps of the predictive observers (2 per 1 ms)
        self.n_sub = HighGainObserver(self.model_ctx, substep_scale=2.0).n_sub
        self.sigma = measurement_noise(ctx)
        self.d_scale = d_nm / ctx.params.rotor.I_t  # [rad/s^2]
        self.q_d = self.d_scale**2 / d_time * ctx.dt
        self.q_g = self.drift**2 * ctx.dt
        self.n_buf = sum(horizon(ctx))
        self.n_start = 1 + horizon(ctx)[1]
        self.step = ModelStep(ctx, self.n_sub) if backend == "compiled" else None

    def accel(self, q1, q2, u, g, h, d):
        """The model's accelerations (B, 3) at (q1, q2) under the currents u with the gain
        and damping factor g, h (B, 1) and the held disturbance accelerations d (B, 3):
        M^-1 (g Q - C - h C_f) + d (physics.lagrangian, the terms scaled per env)."""
        r = self.model_ctx.params.rotor
        J = body_rate_jacobian(q1)
        Cf = np.einsum("bji,j,bjk,bk->bi", J, r.friction_axes, J, q2)
        Q = generalized_force(q1, model_torque(self.model_ctx, q1, u))
        rhs = g * Q - coriolis(q1, q2, r.I_a, r.I_t) - h * Cf
        return np.linalg.solve(mass_matrix(q1, r.I_a, r.I_t), rhs[..., None])[..., 0] + d

    def predict(self, x1, x2, u, g, h, d):
        """The model over one period (RK4, the predictive observers' substeps) from (x1, x2)."""
        n = self.n_sub
        step = self.ctx.dt / n
        for _ in range(n):
            k1v = self.accel(x1, x2, u, g, h, d)
            k2x = x2 + 0.5 * step * k1v
            k2v = self.accel(x1 + 0.5 * step * x2, k2x, u, g, h, d)
            k3x = x2 + 0.5 * step * k2v
            k3v = self.accel(x1 + 0.5 * step * k2x, k3x, u, g, h, d)
            k4x = x2 + step * k3v
            k4v = self.accel(x1 + step * k3x, k4x, u, g, h, d)
            x1 = x1 + step / 6 * (x2 + 2 * k2x + 2 * k3x + k4x)
            x2 = x2 + step / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        return x1, x2

    def init_state(self, num_envs: int) -> GainState:
        z = np.zeros((num_envs, 3))
        one = np.ones(num_envs)
        return GainState(z, z.copy(), z.copy(), one, one.copy(),
                         np.zeros((num_envs, _N, _N)), z.copy(),
                         np.zeros((num_envs, self.n_buf, 2)),
                         np.full(num_envs, self.n_start))  # fmt: skip

    def restart(self, state: GainState, idx: np.ndarray) -> GainState:
        fresh = state.fresh.copy()
        fresh[idx] = self.n_start
        acts = state.actions.copy()
        acts[idx] = 0.0
        return state._replace(fresh=fresh, actions=acts)

    def update(self, state: GainState, obs: np.ndarray) -> tuple[GainState, np.ndarray]:
        """The state corrected by the observation ``obs`` (B, dim); returns it and the
        measurement (B, 3) (gamma unwrapped), for :meth:`propagate`."""
        o = unpack_obs(obs, self.ctx.observation_mode)
        B = o.angles.shape[0]
        dg = (o.gamma - state.y_prev[:, 2] + math.pi) % (2 * math.pi) - math.pi
        gamma = np.where(state.fresh > 0, o.gamma, state.y_prev[:, 2] + dg)
        y = np.concatenate([o.angles, gamma[:, None]], axis=1)
        cols = [v[:, j] for j in range(3) for v in (state.x1, state.x2, state.d)]
        s = np.stack([*cols, state.g, state.h], axis=1)  # (B, 11)
        P = state.P
        PH = P[:, :, _MEASURED]  # (B, 11, 3)
        S = PH[:, _MEASURED, :] + self.sigma**2 * np.eye(3)
        K = PH @ np.linalg.inv(S)  # (batched matmuls: a 3-operand einsum cost 10x)
        # the gate: the tilt's innovations teach (g, h) only during moves (module doc); the
        # spin's always (its currents are the drive's, not a response to the disturbance)
        moving = np.max(np.abs(o.angles - o.target), axis=1) > self.gate
        K[~moving, _G:, :2] = 0.0
        s = s + (K @ (y - s[:, _MEASURED])[..., None])[..., 0]
        IKH = np.tile(np.eye(_N), (B, 1, 1))
        IKH[:, :, _MEASURED] -= K
        P = IKH @ P @ IKH.transpose(0, 2, 1) + self.sigma**2 * (K @ K.transpose(0, 2, 1))
        x1, x2, d = (np.stack([s[:, 3 * j + k] for j in range(3)], axis=1) for k in range(3))
        g, h = s[:, _G].copy(), s[:, _H].copy()
        # a lost filter (a plant far from its model, e.g. an unmodelled delay: non-finite or
        # absurd rates) starts again at this measurement, as after a reset
        lost = ~np.all(np.isfinite(s), axis=1) | np.any(np.abs(x2) > MAX_RATE, axis=1)
        f = (state.fresh > 0) | lost
        if f.any():
            x1[f], x2[f], d[f], g[f], h[f] = y[f], 0.0, 0.0, 1.0, 1.0
            x2[f, 2] = self.ctx.spin_rate
            var = [self.sigma**2, 1.0, self.d_scale**2]
            spin = [self.sigma**2, SPIN_RATE_SD**2, self.d_scale**2]
            P = P.copy()
            P[f] = np.diag([*var, *var, *spin, self.prior_sd**2, self.prior_sd**2])
        g, h = np.clip(g, *_RANGE), np.clip(h, *_RANGE)
        fresh = np.maximum(state.fresh - 1, 0)
        state = state._replace(x1=x1, x2=x2, d=d, g=g, h=h, P=P, y_prev=y, fresh=fresh)
        return state, y

    def propagate(
        self, state: GainState, y: np.ndarray, theta: np.ndarray, action: np.ndarray
    ) -> GainState:
        """The prediction for the next measurement, after the command ``action`` (B, 2) was
        sent (it acts D periods on; the one acting in the measured period is the buffer's
        oldest) on the switching row theta (B,) of the measured period. The period's model
        is linearized in (g, h) at the estimate (the rotor's motion over a period is not
        linear in the gain: linearized at 1, the estimate of a 2x gain settled 5-11 % low)."""
        ctx, dt = self.model_ctx, self.ctx.dt
        acts = state.actions
        if self.n_buf:
            acting = acts[:, 0]
            acts = np.concatenate([acts[:, 1:], action[:, None]], axis=1)
        else:
            acting = action
        B = action.shape[0]
        g = np.clip(state.g, *_RANGE)[:, None]
        h = np.clip(state.h, *_RANGE)[:, None]
        x1, x2, d = state.x1, state.x2, state.d
        # the currents the driver applies (the allocation at the measured pose); the period at
        # the estimate and with g, then h, up by _EPS (the sensitivities by forward differences)
        if self.step is not None:
            u = self.step.currents(acting, theta, y)
            gs = np.stack([g[:, 0], g[:, 0] * (1 + _EPS), g[:, 0]])
            hs = np.stack([h[:, 0], h[:, 0], h[:, 0] * (1 + _EPS)])
            (f1, a1, b1), (f2, a2, b2) = self.step.periods(x1, x2, u, d, gs, hs)
        else:
            T = torque_from_action(acting, ctx.torque_scale)
            u = allocate_currents(ctx, y, spin_row_currents(ctx, theta), T)
            f1, f2 = self.predict(x1, x2, u, g, h, d)
            a1, a2 = self.predict(x1, x2, u, g * (1 + _EPS), h, d)
            b1, b2 = self.predict(x1, x2, u, g, h * (1 + _EPS), d)
        sg1, sg2 = (a1 - f1) / (_EPS * g), (a2 - f2) / (_EPS * g)
        sh1, sh2 = (b1 - f1) / (_EPS * h), (b2 - f2) / (_EPS * h)
        F = np.tile(np.eye(_N), (B, 1, 1))
        W = np.zeros((_N, _N))
        for j, (i, iv, idd) in enumerate(_AXES):
            F[:, i, iv] = dt
            F[:, i, idd] = 0.5 * dt * dt
            F[:, iv, idd] = dt
            F[:, i, _G], F[:, iv, _G] = sg1[:, j], sg2[:, j]
            F[:, i, _H], F[:, iv, _H] = sh1[:, j], sh2[:, j]
            W[idd, idd] = self.q_d
        W[_G, _G] = W[_H, _H] = self.q_g
        P = F @ state.P @ F.transpose(0, 2, 1) + W
        # (the estimate outside _RANGE: the model at the range's end, extrapolated)
        dg, dh = state.g[:, None] - g, state.h[:, None] - h
        x1, x2 = f1 + dg * sg1 + dh * sh1, f2 + dg * sg2 + dh * sh2
        return state._replace(x1=x1, x2=x2, P=P, actions=acts)


class AdaptiveState(NamedTuple):
    estimator: GainState
    member: np.ndarray  # (B, 2) int: the grid indices (gain, damping) of each env's member
    inner: Any


class Adaptive:
    """The estimate and the bank of ``inner`` controllers (registry names, built by
    ``make_inner(name, ctx, backend=, num_threads=, **inner_options)``) for the gains and
    damping factors of ``grid`` (lo, hi, count: logarithmic, the same for both); module doc.
    ``estimator_params`` go to :class:`GainEstimator`."""

    def __init__(
        self,
        ctx: ControllerContext,
        make_inner: Callable[..., Any],
        name: str = "mpc-adaptive",
        inner: str = "mpc",
        inner_options: dict | None = None,
        estimator_params: dict | None = None,
        grid: tuple = ADAPTIVE_GRID,
        hysteresis: float = HYSTERESIS,
        backend: str = "compiled",
        num_threads: int | str | None = None,
    ):
        self.ctx = ctx
        self.name = name
        self._options: dict[str, Any] = {
            "make_inner": make_inner, "name": name, "inner": inner,
            "inner_options": inner_options, "estimator_params": estimator_params,
            "grid": grid, "hysteresis": hysteresis, "backend": backend,
            "num_threads": num_threads,
        }  # fmt: skip
        ok = isinstance(grid, tuple | list) and len(grid) == 3
        ok = ok and all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in grid)
        ok = ok and isinstance(grid[2], numbers.Integral)
        lo, hi, n = (float(grid[0]), float(grid[1]), int(grid[2])) if ok else (0.0, 0.0, 0)
        if not (n >= 2 and 0 < lo < 1 < hi < math.inf):
            raise ValueError(
                f"grid: (lo, hi, count) with 0 < lo < 1 < hi and count >= 2, got {grid!r}"
            )
        self.grid = np.exp(np.linspace(math.log(lo), math.log(hi), n))
        self.log_step = math.log(hi / lo) / (n - 1)
        self.hysteresis = _positive("hysteresis", hysteresis)
        if self.hysteresis < 0.5:
            raise ValueError(f"hysteresis: at least 0.5 (grid steps), got {hysteresis!r}")
        self.nominal = int(np.argmin(np.abs(np.log(self.grid))))
        self.grid[self.nominal] = 1.0  # the nominal design itself
        self._make = lambda g, h: make_inner(
            inner, scaled_context(ctx, g, h), backend=backend, num_threads=num_threads,
            **(inner_options or {}),
        )  # fmt: skip
        self.members: dict[tuple[int, int], Any] = {}
        first = self.member(self.nominal, self.nominal)
        self.backend = first.backend
        self.env_overrides = first.env_overrides
        self.estimator = GainEstimator(ctx, self.backend, **(estimator_params or {}))

    def member(self, i: int, j: int) -> Any:
        """The bank's controller for the gain ``grid[i]`` and the damping factor ``grid[j]``
        (built on first use)."""
        key = (int(i), int(j))
        if key not in self.members:
            self.members[key] = self._make(float(self.grid[key[0]]), float(self.grid[key[1]]))
        return self.members[key]

    def with_context(self, ctx: ControllerContext) -> Adaptive:
        return Adaptive(ctx, **self._options)

    def init_state(self, num_envs: int) -> AdaptiveState:
        first = self.member(self.nominal, self.nominal)
        return AdaptiveState(self.estimator.init_state(num_envs),
                             np.full((num_envs, 2), self.nominal),
                             first.init_state(num_envs))  # fmt: skip

    def restart(self, state: AdaptiveState, idx: np.ndarray) -> AdaptiveState:
        member = state.member.copy()
        member[idx] = self.nominal
        first = self.member(self.nominal, self.nominal)
        return AdaptiveState(self.estimator.restart(state.estimator, idx), member,
                             first.restart(state.inner, idx))  # fmt: skip

    def choose(self, estimate: np.ndarray, member: np.ndarray) -> np.ndarray:
        """The grid index (B,) for the estimates (B,), from the current indices ``member``: the
        nearest, once the estimate is more than ``hysteresis`` steps from the current one."""
        lg = np.log(np.clip(estimate, self.grid[0], self.grid[-1]))
        far = np.abs(lg - np.log(self.grid[member])) > self.hysteresis * self.log_step
        nearest = np.rint((lg - math.log(self.grid[0])) / self.log_step).astype(int)
        return np.where(far, nearest, member)

    def act(self, obs: np.ndarray, state: AdaptiveState):
        fresh = state.estimator.fresh > 0
        est, y = self.estimator.update(state.estimator, obs)
        B = y.shape[0]
        member = np.where(fresh[:, None], self.nominal, state.member)
        member = np.stack([self.choose(est.g, member[:, 0]), self.choose(est.h, member[:, 1])], 1)
        inner = state.inner
        a = np.zeros((B, 2))
        keys = member[:, 0] * self.grid.size + member[:, 1]
        for k in np.unique(keys):
            ctrl = self.member(*divmod(int(k), self.grid.size))
            rows = np.flatnonzero(keys == k)
            if rows.size == B:
                a, inner = ctrl.act(obs, inner)
            else:
                part, sub = ctrl.act(obs[rows], select(inner, rows, B))
                a[rows] = part
                inner = _merge(inner, sub, rows, B)
        theta = unpack_obs(obs, self.ctx.observation_mode).theta
        est = self.estimator.propagate(est, y, theta, a)
        return a, AdaptiveState(est, member, inner)
