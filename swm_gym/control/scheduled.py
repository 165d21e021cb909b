"""A scheduled PID for every plant and operating point (``pid-scheduled``, docs/controllers.md).

The predictive PID of control.feedback (acceleration-level gains, v = Kp e - Kd q_dot + Ki int e,
Q = M(q) v) with

- **gains scheduled from the nominal model and the public task options**, not hand-tuned per
  operating point: a closed-loop bandwidth w and damping z per (plant, spin rate, control
  period, drive, latency), Kp = w^2, Kd from z on the spinning rotor's linearization, Ki =
  Kp w / 10 (:func:`schedule`);
- **reference shaping**: the inclination reference moves to the target with a bounded rate and
  acceleration (:class:`Shaper`), so a large step asks for torques inside the drive's range;
- **anti-windup**: the integral is frozen while the torque request saturates.

``backend="compiled"`` (default) runs the shaper and the PID in one compiled call
(control.feedback_nb.PDKernel with the shaper); ``backend="numpy"`` is the reference.

The bandwidth is the smallest of three bounds, each from a physical limit:

1. sampling: w dt <= W_DT (1.5: the predictive PID's tuning at 1 ms on SWM-v0, pid's 1500 rad/s);
2. actuation lag: w tau <= W_LAG (0.35 rad of phase), tau = the coil's L/R when the currents
   follow the coil model, plus the actuation and sensing latency (the predictive torque already
   compensates the zero-order hold's half period);
3. torque range: I_t w^2 e_lin <= torque_scale / 2 with e_lin = 0.5 deg: an error of half a
   degree may ask for half the torque range, so the loop stays linear for small errors.

The damping: the tilt modes of the spinning rotor under PD, I_t s^2 + Kd_t s + Kp_t with the
gyroscopic coupling I_a gamma_dot (body rates), split into a faster and a slower mode; Kd is
chosen so that the less damped of the two has the damping ratio ZETA (0.5, pid's), by bisection
on the linearization's eigenvalues (:func:`tilt_modes`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from swm_gym.control.context import ControllerContext, check_backend, unpack_obs
from swm_gym.control.feedback import PD, PDState
from swm_gym.control.feedback_nb import PDKernel
from swm_gym.envs.layout import layout

__all__ = [
    "E_LIN",
    "ROBUST_W_DT",
    "ROBUST_ZETA",
    "W_DT",
    "W_LAG",
    "ZETA",
    "Gains",
    "ScheduledPID",
    "ShapedState",
    "Shaper",
    "schedule",
    "tilt_modes",
]

W_DT = 1.5
W_LAG = 0.35
E_LIN = math.radians(0.5)
ZETA = 0.5
# the Kalman family's design (pid-kalman, pid-predicted): a slower, better-damped loop with the
# same nominal error and 1.5 x the gain margin (measured on tuning episodes: docs/controllers.md)
ROBUST_W_DT = 1.3
ROBUST_ZETA = 0.7
KI_RATIO = 0.1


@dataclass(frozen=True)
class Gains:
    """A designed operating point: bandwidth w [rad/s], its three bounds, and the gains."""

    w: float
    w_dt: float
    w_lag: float
    w_torque: float
    zeta: float
    kp: float  # [1/s^2]
    kd: float  # [1/s]
    ki: float  # [1/s^3]


def tilt_modes(kp: float, kd: float, I_t: float, I_a: float, spin_rate: float) -> np.ndarray:
    """Eigenvalues (4,) of the spinning rotor's tilt under acceleration-level PD (linearized
    at zero tilt, body axes): I_t x'' + I_a g J x' + I_t (Kd x' + Kp x) = 0, J = [[0, 1],
    [-1, 0]] (the gyroscopic coupling of the spin g)."""
    h = I_a * spin_rate / I_t
    A = np.zeros((4, 4))
    A[0:2, 2:4] = np.eye(2)
    A[2:4, 0:2] = -kp * np.eye(2)
    A[2:4, 2:4] = -kd * np.eye(2) - h * np.array([[0.0, 1.0], [-1.0, 0.0]])
    return np.linalg.eigvals(A)


def _min_damping(kp, kd, I_t, I_a, g) -> float:
    lam = tilt_modes(kp, kd, I_t, I_a, g)
    return float(np.min(-lam.real / np.abs(lam)))


def schedule(
    ctx: ControllerContext,
    spin_rate: float | None = None,
    w_dt_bound: float | None = None,
    zeta: float | None = None,
) -> Gains:
    """The designed gains for the context's plant and options at ``spin_rate`` [rad/s]
    (default: the commanded rate); ``w_dt_bound`` and ``zeta`` replace W_DT and ZETA (the
    Kalman family's robust design: ROBUST_W_DT, ROBUST_ZETA)."""
    W, Z = (W_DT if w_dt_bound is None else w_dt_bound), (ZETA if zeta is None else zeta)
    for key, v in (("w_dt", W), ("zeta", Z)):
        if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
            raise ValueError(f"{key}: must be a finite number > 0, got {v!r}")
    p = ctx.params
    g = ctx.spin_rate if spin_rate is None else float(spin_rate)
    I_t, I_a = p.rotor.I_t, p.rotor.I_a
    w_dt = W / ctx.dt
    tau = (ctx.actuation_delay + ctx.sensing_delay) * ctx.dt
    if ctx.coil_dynamics:
        tau += p.electrical.inductance / p.electrical.resistance
    w_lag = W_LAG / tau if tau > 0 else math.inf
    w_torque = math.sqrt(ctx.torque_scale / (2.0 * I_t * E_LIN))
    w = min(w_dt, w_lag, w_torque)
    kp = w * w
    # Kd: the smallest with both gyroscopic modes damped >= zeta (2 zeta w without spin)
    lo, hi = 0.0, 2.0 * Z * w
    while _min_damping(kp, hi, I_t, I_a, g) < Z:
        hi *= 2.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _min_damping(kp, mid, I_t, I_a, g) < Z:
            lo = mid
        else:
            hi = mid
    return Gains(w, w_dt, w_lag, w_torque, Z, kp, hi, KI_RATIO * kp * w)


class ShapedState(NamedTuple):
    """The shaped reference (B, 2) [rad], its rate (B, 2) [rad/s] and the inner PID's state;
    ``started`` (B,) is False until the first observation sets the reference."""

    ref: np.ndarray
    ref_rate: np.ndarray
    started: np.ndarray
    inner: PDState


@dataclass(frozen=True)
class Shaper:
    """Rate- and acceleration-limited reference: r follows the target with |r'| <= v_max and
    |r''| <= a_max per axis, in discrete time (r += r' dt): the rate is also limited by the
    speed from which steps decelerating by a_max dt stop within the remaining distance,
    v (v / (a_max dt) + 1) dt / 2 <= |target - r|, so the reference stops at the target (the
    step that lands on it may remove up to 2 a_max dt of rate: the distance left is then
    below one step's)."""

    v_max: float  # [rad/s]
    a_max: float  # [rad/s^2]

    def step(self, r, rd, target, dt):
        e = target - r
        adt = self.a_max * dt
        v_brake = adt * (np.sqrt(0.25 + 2.0 * np.abs(e) / (adt * dt)) - 0.5)
        v_des = np.sign(e) * np.minimum(self.v_max, v_brake)
        rd_new = rd + np.clip(v_des - rd, -adt, adt)
        r_new = r + rd_new * dt
        # never past the target
        past = np.sign(target - r_new) != np.sign(e)
        r_new = np.where(past | (np.abs(e) < 1e-12), target, r_new)
        rd_new = np.where(past | (np.abs(e) < 1e-12), 0.0, rd_new)
        return r_new, rd_new


class ScheduledPID:
    """``pid-scheduled``: the predictive PID with :func:`schedule`'s gains, a :class:`Shaper`
    on the reference and anti-windup (module doc). The shaper's limits: the reference may move
    at w e_lin (a ramp's tracking error of a loop of bandwidth w is then about e_lin) and
    accelerate at w^2 e_lin. ``observer``: rates from the high-gain observer (orientation-only
    observations, or the full observation's measured angles with ``observation_mode="full"``),
    configured by ``observer_params`` (HighGainObserver's options, as for :class:`PD`);
    ``eso``: its disturbance state, cancelled; ``ripple``: the period-matched torque
    (feedback.period_torque); ``w_dt``, ``zeta``: the design's sampling bound and damping
    (:func:`schedule`); ``gains``: a design of its own instead of the schedule's (the MPC's
    LQ law: control.mpc), its bandwidth w setting the shaper's limits."""

    def __init__(
        self,
        ctx: ControllerContext,
        name: str = "pid-scheduled",
        observer: bool = False,
        backend: str = "compiled",
        num_threads: int | str | None = None,
        observer_params: dict | None = None,
        eso: bool = False,
        ripple: bool = False,
        observation_mode: str | None = None,
        estimated_error: bool = False,
        w_dt: float | None = None,
        zeta: float | None = None,
        gains: Gains | None = None,
    ):
        self.ctx = ctx
        self.name = name
        if gains is not None and (w_dt is not None or zeta is not None):
            raise ValueError("gains: a design of its own replaces the schedule's w_dt and zeta")
        self.gains = schedule(ctx, w_dt_bound=w_dt, zeta=zeta) if gains is None else gains
        gn = self.gains
        self.inner = PD(
            ctx,
            kp=gn.kp,
            kd=gn.kd,
            ki=gn.ki,
            observer=observer,
            predictive=True,
            anti_windup=True,
            name=name,
            observer_params=observer_params,
            eso=eso,
            ripple=ripple,
            observation_mode=observation_mode,
            estimated_error=estimated_error,
            backend="numpy",  # the compiled act is the fused one below
        )
        self.shaper = Shaper(v_max=gn.w * E_LIN, a_max=gn.w * gn.w * E_LIN)
        self.env_overrides = self.inner.env_overrides
        self._observer = observer
        self.backend = check_backend(backend)
        self.num_threads = num_threads
        self._kernel = self._make_kernel()

    def _make_kernel(self) -> PDKernel | None:
        if self.backend == "numpy":
            return None
        return PDKernel(self.inner, shaper=self.shaper, num_threads=self.num_threads)

    def with_context(self, ctx: ControllerContext) -> ScheduledPID:
        new = ScheduledPID.__new__(ScheduledPID)
        new.__dict__.update(self.__dict__)
        new.ctx = ctx
        new.inner = self.inner.with_context(ctx)
        new._kernel = new._make_kernel()
        return new

    def init_state(self, num_envs: int) -> ShapedState:
        z = np.zeros((num_envs, 2))
        return ShapedState(z, z.copy(), np.zeros(num_envs, bool), self.inner.init_state(num_envs))

    def restart(self, state: ShapedState, idx: np.ndarray) -> ShapedState:
        started = state.started.copy()
        started[idx] = False
        return state._replace(started=started, inner=self.inner.restart(state.inner, idx))

    def act(self, obs: np.ndarray, state: ShapedState):
        if self._kernel is not None:
            inner = state.inner
            shaped = (state.ref, state.ref_rate, state.started)
            a, integral, ob, sh = self._kernel.act(obs, inner.integral, inner.observer, shaped)
            assert sh is not None
            return a, ShapedState(sh[0], sh[1], sh[2], PDState(integral, ob))
        ctx = self.ctx
        obs = np.array(obs, dtype=float, copy=True)
        o = unpack_obs(obs, ctx.observation_mode)
        ref = np.where(state.started[:, None], state.ref, o.angles)
        rd = np.where(state.started[:, None], state.ref_rate, 0.0)
        ref, rd = self.shaper.step(ref, rd, o.target, ctx.dt)
        lay = layout(ctx.observation_mode)
        obs[:, lay.index("alpha_target")] = ref[:, 0]
        obs[:, lay.index("beta_target")] = ref[:, 1]
        a, inner = self.inner.act(obs, state.inner)
        return a, ShapedState(ref, rd, np.ones_like(state.started), inner)
