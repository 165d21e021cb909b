"""Feedback on top of the OL structure: PD (eq. 15), optionally with integral action, the
high-gain observer's rates (orientation-only observations) and the predictive torque.

v = Kp (q_d - q) - Kd q_dot [+ Ki int (q_d - q) dt] on alpha, beta (acceleration level, the
paper's reading: its eigenvalues hold with these gains, tests/test_lagrangian.py);
Q_fb = [M(q) (v, 0)]_{alpha, beta}. Paper structure (``predictive=False``): T = feed-forward at
the target pose + torque_for_moments(Q_fb, alpha). Predictive (beyond the paper): the total
moments at mid-period, spin currents included, are made equal to Q_fb
(:func:`predictive_torque`).

Backends: ``backend="compiled"`` (default) runs the whole act in one compiled call
(control.feedback_nb.PDKernel); ``backend="numpy"`` runs the functions below, the reference it is
tested against (tests/test_controllers_compiled.py).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from swm_gym.control.context import (
    PERIOD_NODES,
    ControllerContext,
    allocate_currents,
    check_backend,
    feedforward_torque,
    nominal_torque_matrix,
    require_modes,
    spin_row_currents,
    to_action,
    torque_for_moments,
    unpack_obs,
)
from swm_gym.control.feedback_nb import PDKernel
from swm_gym.control.observer import HighGainObserver, ObserverState
from swm_gym.envs.actuation import torque_from_action
from swm_gym.physics.lagrangian import generalized_force, lagrangian_accel, mass_matrix
from swm_gym.physics.paper_numbers import PAPER_GAINS as _PAPER
from swm_gym.physics.torque import forward_torque, inverse_torque

__all__ = [
    "PAPER_GAINS",
    "PD",
    "PID_GAINS",
    "TUNED_GAINS",
    "PDState",
    "period_torque",
    "predictive_torque",
]

PAPER_GAINS = {"kp": _PAPER["kp"], "kd": _PAPER["kd"]}
# scripts/tune_controllers.py (docs/tuning.json, docs/controllers.md): Kp = w^2, Kd = 2 zeta w
# over w in 200..1500 rad/s x zeta in {0.5, 0.7, 1} at the 1 ms control period, scored by the
# worst Table 8 metric over 4 clean-plant episodes with inertia and curve scale +-10 % off the
# nominal model: w = 1200 rad/s, zeta = 0.7 (Kd >= 1900 1/s rings: Kd T near 2).
TUNED_GAINS = {"kp": 1.44e6, "kd": 1.68e3}
# the stronger controller (predictive PID, Ki = Kp w / 10): the lowest RMS error under random
# torques among the gains within 50 % of the best worst-case Table 8 metric on paper_fig9:
# w = 1500 rad/s, zeta = 0.5
PID_GAINS = {"kp": 2.25e6, "kd": 1.5e3, "ki": 3.375e8}
# what ``observer_params`` may set (HighGainObserver's options; the disturbance state is eso)
OBSERVER_OPTIONS = frozenset(
    {"a1", "a2", "eps", "n_sub", "eso_bandwidth", "substep_scale", "kalman", "kalman_time"}
)


def predictive_torque(
    ctx: ControllerContext,
    ang0: np.ndarray,
    rates: np.ndarray,
    u_spin: np.ndarray,
    Q_d: np.ndarray,
    iterations: int = 3,
) -> np.ndarray:
    """Inclination torque (B, 3) whose total moments at mid-period equal Q_d (B, 2).

    The currents are held over the control period while the rotor turns; this evaluates the
    total moment (spin currents plus the increments the env will allocate) at the pose
    predicted for mid-period (the midpoint rule of the period average): from the measured
    angles ang0 (B, 3) and rates (B, 3), with the spin acceleration of the nominal model
    (the tilt acceleration is left to the feedback). The increments are those of the env's
    allocator at ang0 (:func:`allocate_currents`), so the torque request is
    corrected by fixed-point iterations for what the allocation at ang0 delivers at the
    midpoint.
    """
    dt = ctx.dt
    r = ctx.params.rotor
    u_sat = ctx.params.coils.u_sat
    K0 = nominal_torque_matrix(ctx, ang0)
    acc = lagrangian_accel(ang0, rates, forward_torque(K0, u_spin), r.I_a, r.I_t, r.friction_axes)
    acc[:, :2] = 0.0
    ang_m = ang0 + 0.5 * dt * rates + 0.125 * dt * dt * acc
    Km = nominal_torque_matrix(ctx, ang_m)

    def moments(du):
        return generalized_force(ang_m, forward_torque(Km, u_spin + du))[:, :2]

    T = torque_for_moments(Q_d - moments(np.zeros_like(u_spin)), ang0[:, 0])
    for _ in range(iterations):
        du = inverse_torque(K0, T, -u_sat - u_spin, u_sat - u_spin, method=ctx.allocator).u
        T = T + torque_for_moments(Q_d - moments(du), ang0[:, 0])
    return T


def period_torque(
    ctx: ControllerContext,
    ang0: np.ndarray,
    rates: np.ndarray,
    u_spin: np.ndarray,
    v: np.ndarray,
    iterations: int = 3,
) -> np.ndarray:
    """Inclination torque (B, 3), held over the period, under which the nominal model's tilt
    ends the period where a constant tilt acceleration v (B, 2) would take it (the ripple
    cancellation: docs/controllers.md, "The period-matched torque").

    The tilt acceleration of the full Lagrangian (M^-1 (Q - C - C_f): the spin currents' and
    the increments' magnetic torque, the gyroscopic terms and, through M13 = I_a sin beta, the
    spin's own acceleration) is averaged over the period with the end-position weights of
    control.context.PERIOD_NODES, at the poses predicted from the measured angles ang0 (B, 3)
    and rates (B, 3) with the tilt accelerating at v and the spin at the nominal model's rate.
    The increments are the env's allocation at ang0 (as the env allocates); fixed-point
    iterations correct the request by the tilt mass block of mid-period."""
    dt = ctx.dt
    r = ctx.params.rotor
    u_sat = ctx.params.coils.u_sat
    K0 = nominal_torque_matrix(ctx, ang0)
    acc = lagrangian_accel(ang0, rates, forward_torque(K0, u_spin), r.I_a, r.I_t, r.friction_axes)
    acc[:, :2] = v
    nodes = []
    for s, c in PERIOD_NODES:
        t = s * dt
        pose = ang0 + t * rates + 0.5 * t * t * acc
        nodes.append((pose, rates + t * acc, nominal_torque_matrix(ctx, pose), c))
    mid = ang0 + 0.5 * dt * rates + 0.125 * dt * dt * acc
    M2 = mass_matrix(mid, r.I_a, r.I_t)[:, :2, :2]

    def tilt_accel(du: np.ndarray) -> np.ndarray:
        out = np.zeros_like(v)
        for pose, rate, K, c in nodes:
            T = forward_torque(K, u_spin + du)
            out = out + c * lagrangian_accel(pose, rate, T, r.I_a, r.I_t, r.friction_axes)[:, :2]
        return out

    def correction(du: np.ndarray) -> np.ndarray:
        Q = np.einsum("bij,bj->bi", M2, v - tilt_accel(du))
        return torque_for_moments(Q, ang0[:, 0])

    T = correction(np.zeros_like(u_spin))
    for _ in range(iterations):
        du = inverse_torque(K0, T, -u_sat - u_spin, u_sat - u_spin, method=ctx.allocator).u
        T = T + correction(du)
    return T


class PDState(NamedTuple):
    """PD / PID memory for a batch of B envs."""

    integral: np.ndarray  # (B, 2) int (q_d - q) dt [rad s]
    observer: ObserverState | None


class PD:
    """PD (eq. 15) on top of the OL feed-forward; optional integral action (``ki`` > 0),
    rates from the high-gain observer (``observer=True``: on orientation-only observations, or
    on the full observation's measured angles with ``observation_mode="full"``) and the
    predictive torque of :func:`predictive_torque` (``predictive=True``; ``ripple=True``: the
    period-matched :func:`period_torque`; ``estimated_error=True``: the error of the
    observer's angles, not the measured ones). Immutable:
    ``act(obs, state) -> (actions, state)``. ``observer_params``: the observer's options
    (:class:`~swm_gym.control.observer.HighGainObserver`: ``a1``, ``a2``, ``eps``, ``n_sub``,
    ``substep_scale``, ``eso_bandwidth``), for the controllers that run one (``observer`` or
    ``eso``). ``backend``: "compiled" (default) or "numpy" (the reference); ``num_threads``:
    the compiled build's threading (physics.binding)."""

    def __init__(
        self,
        ctx: ControllerContext,
        kp: float = PAPER_GAINS["kp"],
        kd: float = PAPER_GAINS["kd"],
        ki: float = 0.0,
        observer: bool = False,
        predictive: bool = False,
        integral_limit: float = 0.05,
        name: str = "pd",
        observer_params: dict | None = None,
        anti_windup: bool = False,
        eso: bool = False,
        backend: str = "compiled",
        num_threads: int | str | None = None,
        ripple: bool = False,
        observation_mode: str | None = None,
        estimated_error: bool = False,
    ):
        for key, v in (("kp", kp), ("kd", kd), ("ki", ki), ("integral_limit", integral_limit)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{key}: must be a finite number >= 0, got {v!r}")
        mode = observation_mode or ("orientation" if observer else "full")
        if mode not in ("full", "orientation") or (mode == "orientation" and not observer):
            raise ValueError(
                f"observation_mode: {mode!r} with observer={observer}: 'full', or "
                "'orientation' with the observer (the rates are not observed)"
            )
        if ripple and not predictive:
            raise ValueError("ripple: the period-matched torque is a predictive torque")
        if estimated_error and not (observer or eso):
            raise ValueError("estimated_error: the error of the observer's angles needs one")
        require_modes(ctx, "torque", mode)
        self.ctx = ctx
        self.kp, self.kd, self.ki = float(kp), float(kd), float(ki)
        self.integral_limit = float(integral_limit)  # |int e dt| bound [rad s] (anti-windup)
        self.predictive = predictive
        # the period-matched torque (period_torque) instead of the midpoint one
        self.ripple = bool(ripple)
        self.observation_mode = mode
        # the tracking error of the observer's angles instead of the measured ones
        self.estimated_error = bool(estimated_error)
        # conditional integration: the integral does not grow in the envs whose torque
        # request saturates the action (the others' windup stays bounded by integral_limit)
        self.anti_windup = bool(anti_windup)
        if observer_params and not (observer or eso):
            raise ValueError(
                f"observer_params {sorted(observer_params)}: given to {name!r}, which runs no "
                "observer (observer=False, eso=False)"
            )
        unknown = set(observer_params or {}) - OBSERVER_OPTIONS
        if unknown:
            raise ValueError(
                f"observer_params: unknown key(s) {sorted(unknown)}; "
                f"known: {sorted(OBSERVER_OPTIONS)}"
            )
        self.observer_params = observer_params
        # the extended-state observer (eso): the observer with a disturbance state, whose
        # estimate the feedback cancels; with full observations it runs beside the measured
        # rates (it supplies the disturbance only)
        self.eso = bool(eso)
        self.observer_rates = bool(observer)
        self.observer = (
            HighGainObserver(ctx, disturbance=self.eso, **(observer_params or {}))
            if observer or eso
            else None
        )
        self.name = name
        self.env_overrides = {"action_mode": "torque", "observation_mode": mode}
        self.backend = check_backend(backend)
        self.num_threads = num_threads
        self._kernel = PDKernel(self, num_threads=num_threads) if backend == "compiled" else None

    def with_context(self, ctx: ControllerContext) -> PD:
        """The same controller with another context (e.g. the drive's spin command now)."""
        return PD(
            ctx,
            self.kp,
            self.kd,
            self.ki,
            self.observer_rates,
            self.predictive,
            self.integral_limit,
            self.name,
            self.observer_params,
            self.anti_windup,
            self.eso,
            self.backend,
            self.num_threads,
            self.ripple,
            self.observation_mode,
            self.estimated_error,
        )

    def init_state(self, num_envs: int) -> PDState:
        ob = self.observer.init_state(num_envs) if self.observer is not None else None
        return PDState(np.zeros((num_envs, 2)), ob)

    def restart(self, state: PDState, idx: np.ndarray) -> PDState:
        """New episodes in the envs ``idx`` of a batch (autoreset): clear their memory."""
        integral = state.integral.copy()
        integral[idx] = 0.0
        ob = state.observer
        if self.observer is not None and ob is not None:
            ob = self.observer.restart(ob, idx)
        return PDState(integral, ob)

    def act(self, obs: np.ndarray, state: PDState) -> tuple[np.ndarray, PDState]:
        if self._kernel is not None:
            a, integral, ob_new, _ = self._kernel.act(obs, state.integral, state.observer)
            return a, PDState(integral, ob_new)
        ctx = self.ctx
        o = unpack_obs(obs, ctx.observation_mode)
        q, gamma, target, theta = o.angles, o.gamma, o.target, o.theta
        B = q.shape[0]
        if state.integral.shape[0] != B:
            raise ValueError(f"state: for {state.integral.shape[0]} envs, obs has {B}")
        y = np.concatenate([q, gamma[:, None]], axis=1)
        ob = state.observer
        if self.observer is not None:
            assert ob is not None
            y = self.observer.measurement(ob, q, gamma)
            ob = self.observer.update(ob, y)
        if self.observer_rates:
            assert ob is not None
            rates3 = ob.x2
        else:
            assert o.rates is not None and o.spin_rate is not None
            rates3 = np.concatenate([o.rates, o.spin_rate[:, None]], axis=1)
        if self.estimated_error:
            assert ob is not None
            e = target - ob.x1[:, :2]
        else:
            e = target - q
        integral = state.integral
        if self.ki > 0:
            integral = np.clip(integral + e * ctx.dt, -self.integral_limit, self.integral_limit)
        old_integral = state.integral
        v = self.kp * e - self.kd * rates3[:, :2] + self.ki * integral
        if self.eso:
            assert ob is not None and ob.x3 is not None
            v = v - ob.x3[:, :2]  # cancel the estimated disturbance acceleration
        r = ctx.params.rotor
        v3 = np.concatenate([v, np.zeros((B, 1))], axis=1)
        Q_fb = np.einsum("bij,bj->bi", mass_matrix(y, r.I_a, r.I_t), v3)[:, :2]
        u_spin = spin_row_currents(ctx, theta)
        if self.ripple:
            T = period_torque(ctx, y, rates3, u_spin, v)
        elif self.predictive:
            T = predictive_torque(ctx, y, rates3, u_spin, Q_fb)
        else:
            T = feedforward_torque(ctx, target, gamma, theta) + torque_for_moments(Q_fb, q[:, 0])
        a = to_action(ctx, T)
        if self.anti_windup and self.ki > 0:
            sat = np.any(np.abs(T[:, :2]) >= ctx.torque_scale, axis=1)
            integral = np.where(sat[:, None], old_integral, integral)
        if self.observer is not None:
            assert ob is not None
            T_inc = torque_from_action(a, ctx.torque_scale)
            ob = self.observer.propagate(
                ob, allocate_currents(ctx, y, u_spin, T_inc), np.zeros((B, 3))
            )
        return a, PDState(integral, ob)
