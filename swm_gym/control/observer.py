"""The high-gain observer of the XYZ Euler angles and rates from measured orientation only
(eqs. 17-20), discretized for the control period, with its state passed in and returned.

Continuous form per angle: x1_hat' = x2_hat + h1 (y - x1_hat), x2_hat' = phi0 + h2 (y - x1_hat),
(h1, h2) = (a1/eps, a2/eps^2) (the paper's eps = 0.01, a = 5: poles -138.2 and -361.8 rad/s),
phi0 the nominal model's acceleration under the torque the controller commanded, with the
forward torque model at the *measured* orientation (the paper's Hall sensors; the magnetic
torque is an input, so the error dynamics are the linear ones of eq. 19).

Discretized as a current estimator with pole matching (:func:`observer_discrete_gains`): the
prediction integrates the nominal model over the period (RK4), the correction uses the
measurement of the same instant, and the error poles are exp(s_i dt) (0.871, 0.696 at 1 ms).

Extended-state observer (``disturbance=True``, beyond the paper): a third state per angle, the
generalized acceleration the model does not explain (external torque, model error), held
constant over a period: x1' = x2 + h1 e, x2' = phi0 + x3 + h2 e, x3' = h3 e. Its discrete gains
(:func:`eso_discrete_gains`) place the three error poles at exp(-w_o dt) (a triple pole at the
bandwidth w_o, Gao's parametrization, by Ackermann's formula). A constant disturbance is then
estimated without bias (tests/test_controllers.py). ``kalman=True``: the steady-state Kalman
gains of the same model instead (:func:`kalman_eso_gains`), for the sensor's declared noise
(ControllerContext.sensor_noise) and a design disturbance (KALMAN_DISTURBANCE_NM drifting over
``kalman_time``).
"""

from __future__ import annotations

import math
import numbers
from typing import NamedTuple

import numpy as np

from swm_gym.control.context import ControllerContext, model_torque
from swm_gym.physics.lagrangian import lagrangian_accel
from swm_gym.physics.paper_numbers import PAPER_GAINS
from swm_gym.physics.params import MAX_SUBSTEPS

__all__ = [
    "ESO_BANDWIDTH",
    "KALMAN_CONSTANT_TIME",
    "HighGainObserver",
    "ObserverState",
    "eso_discrete_gains",
    "kalman_eso_gains",
    "measurement_noise",
    "observer_discrete_gains",
    "observer_gains",
]

# default ESO bandwidth [rad/s]: about the geometric mean of the paper's observer poles
# (138 and 362 rad/s)
ESO_BANDWIDTH = 250.0
# the Kalman ESO's design disturbance (kalman=True): a torque of SWM-v1's default bound,
# 0.2 N m, drifting over the time kalman_time (10 s by default; the disturbance acceleration
# a random walk of intensity (0.2 N m / I_t) / sqrt(kalman_time)); the noise floor where the
# sensor declares none
KALMAN_DISTURBANCE_NM = 0.2
KALMAN_DISTURBANCE_TIME = 10.0
# the design time of an observer for a constant torque (Table 8's case, the paper's): the
# bound drifting over 1e4 s, i.e. constant over any episode; the estimate's error poles at
# 211 rad/s against the default's 667 (docs/controllers.md, "Table 8 with an observer for a
# constant torque")
KALMAN_CONSTANT_TIME = 1e4
KALMAN_MIN_NOISE = math.radians(0.01)  # [rad]: v1's default sensor noise


def eso_discrete_gains(w_o: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Discrete gains L (3,) of the extended-state current estimator: predict with
    Phi = [[1, dt, dt^2/2], [0, 1, dt], [0, 0, 1]] (x3 a held acceleration), correct with
    L (y - x_bar_1); the error e_k = (I - L C) Phi e_{k-1} gets the triple pole exp(-w_o dt)
    (Ackermann's formula for the pair (Phi, C Phi)). Returns (L, error matrix (3, 3))."""
    if not (math.isfinite(w_o) and w_o > 0):
        raise ValueError(f"eso_bandwidth: must be finite and > 0, got {w_o!r}")
    Phi = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    C = np.array([[1.0, 0.0, 0.0]]) @ Phi
    z = math.exp(-w_o * dt)
    # desired characteristic polynomial (x - z)^3 evaluated at Phi
    M = Phi - z * np.eye(3)
    pA = M @ M @ M
    O = np.vstack([C, C @ Phi, C @ Phi @ Phi])
    L = pA @ np.linalg.solve(O, np.array([0.0, 0.0, 1.0]))
    E = (np.eye(3) - np.outer(L, [1.0, 0.0, 0.0])) @ Phi
    return L, E


def kalman_eso_gains(sigma: float, accel_rate: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Steady-state Kalman gains L (3,) of the extended-state current estimator (the model of
    :func:`eso_discrete_gains`: Phi, the measurement of x1 at the same instant): the angle
    measured with white noise of SD ``sigma`` [rad], the disturbance acceleration x3 a random
    walk whose increments have the SD ``accel_rate`` sqrt(dt) [rad/s^2] per period
    (``accel_rate`` [rad/s^2/sqrt(s)]), the rest exact. P, the predicted covariance, solves
    the filter's discrete Riccati equation (scipy.linalg.solve_discrete_are on the dual);
    L = P C^T / (C P C^T + sigma^2). Returns (L, error matrix (I - L C) Phi)."""
    from scipy.linalg import solve_discrete_are

    for key, v in (("sigma", sigma), ("accel_rate", accel_rate)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{key}: must be finite and > 0, got {v!r}")
    Phi = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    C = np.array([[1.0, 0.0, 0.0]])
    W = np.zeros((3, 3))
    W[2, 2] = accel_rate**2 * dt
    R = np.array([[sigma**2]])
    P = solve_discrete_are(Phi.T, C.T, W, R)
    L = (P @ C.T / (C @ P @ C.T + R)).ravel()
    E = (np.eye(3) - np.outer(L, [1.0, 0.0, 0.0])) @ Phi
    return L, E


def measurement_noise(ctx: ControllerContext) -> float:
    """The SD [rad] of the measured angles that the Kalman gains assume: the sensor's declared
    noise and the encoder's quantization (step^2 / 12), at least KALMAN_MIN_NOISE."""
    q = ctx.encoder_resolution / math.sqrt(12.0)
    return max(math.hypot(ctx.sensor_noise, q), KALMAN_MIN_NOISE)


def observer_gains(a1: float, a2: float, eps: float) -> tuple[float, float]:
    """Output-injection gains (h1, h2) = (a1/eps, a2/eps^2) of the continuous high-gain
    observer x1' = x2 + h1 (y - x1), x2' = phi0 + h2 (y - x1)."""
    return a1 / eps, a2 / eps**2


def observer_discrete_gains(h1: float, h2: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Discrete gains L = (l1, l2) of the current-estimator form, by pole matching.

    Predict x_bar = Phi0 x_hat + G0 a (exact for a held acceleration a: Phi0 = [[1, dt],
    [0, 1]], G0 = [dt^2/2, dt]), correct x_hat = x_bar + L (y - x_bar_1). The estimation error
    then obeys e_k = (I - L C) Phi0 e_{k-1}, whose eigenvalues are placed at z_i = exp(s_i dt),
    s_i the roots of the continuous observer's s^2 + h1 s + h2 (the paper's eq. 20):
    l1 = 1 - z1 z2, l2 = (1 - z1)(1 - z2) / dt. Returns (L (2,), error matrix (2, 2))."""
    s = np.roots([1.0, h1, h2]).astype(complex)
    z = np.exp(s * dt)
    l1 = float(np.real(1.0 - z[0] * z[1]))
    l2 = float(np.real((1.0 - z[0]) * (1.0 - z[1]))) / dt
    L = np.array([l1, l2])
    Phi0 = np.array([[1.0, dt], [0.0, 1.0]])
    E = (np.eye(2) - np.outer(L, [1.0, 0.0])) @ Phi0
    return L, E


class ObserverState(NamedTuple):
    """The observer's memory for a batch of B envs."""

    x1: np.ndarray  # (B, 3) estimated angles (gamma unwrapped) [rad]
    x2: np.ndarray  # (B, 3) estimated rates [rad/s]
    y_prev: np.ndarray  # (B, 3) last measurement (gamma unwrapped)
    pred_x1: np.ndarray  # (B, 3) prediction for the next period
    pred_x2: np.ndarray  # (B, 3)
    fresh: np.ndarray  # (B,) bool: (re)initialise at the next measurement
    x3: np.ndarray | None = None  # (B, 3) disturbance acceleration (ESO) [rad/s^2]
    pred_x3: np.ndarray | None = None  # (B, 3)


class HighGainObserver:
    """The paper's high-gain observer (immutable: gains from the context; state explicit).

    The prediction integrates the nominal model over each period by RK4 in ``n_sub``
    substeps: if not given, the fewest whose length is <= ``substep_scale`` x the preset's
    substep (1, the default: the env's rule at rest, 4 per 1 ms, where the env adds substeps
    at high spin rates and halves them with ``fidelity="fast"``; the predictive PIDs of the
    registry use 2: docs/controllers.md, "The observer's prediction")."""

    def __init__(
        self,
        ctx: ControllerContext,
        a1: float = PAPER_GAINS["observer_alpha"],
        a2: float = PAPER_GAINS["observer_alpha"],
        eps: float = PAPER_GAINS["observer_eps"],
        n_sub: int | None = None,
        disturbance: bool = False,
        eso_bandwidth: float = ESO_BANDWIDTH,
        substep_scale: float = 1.0,
        kalman: bool = False,
        kalman_time: float = KALMAN_DISTURBANCE_TIME,
    ):
        real = isinstance(kalman_time, numbers.Real) and not isinstance(kalman_time, bool)
        if not (real and math.isfinite(kalman_time) and kalman_time > 0):
            raise ValueError(f"kalman_time: must be a finite number > 0 [s], got {kalman_time!r}")
        ok = isinstance(substep_scale, numbers.Real) and not isinstance(substep_scale, bool)
        if not (ok and math.isfinite(substep_scale) and substep_scale > 0):
            raise ValueError(f"substep_scale: must be a finite number > 0, got {substep_scale!r}")
        if n_sub is not None:
            if not isinstance(n_sub, numbers.Integral) or isinstance(n_sub, bool) or n_sub < 1:
                raise ValueError(f"n_sub: must be an integer >= 1, got {n_sub!r}")
            n_sub = int(n_sub)
        self.ctx = ctx
        self.a1, self.a2, self.eps = a1, a2, eps
        self.disturbance = bool(disturbance)
        self.eso_bandwidth = float(eso_bandwidth)
        self.h1, self.h2 = observer_gains(a1, a2, eps)
        self.kalman = bool(kalman)
        self.kalman_time = float(kalman_time)
        if self.kalman and not self.disturbance:
            raise ValueError("kalman: the Kalman gains are the extended-state observer's")
        if self.kalman:
            self.L, self.error_matrix = kalman_eso_gains(
                self.measurement_noise, self.design_accel_rate, ctx.dt
            )
        elif self.disturbance:
            self.L, self.error_matrix = eso_discrete_gains(self.eso_bandwidth, ctx.dt)
        else:
            self.L, self.error_matrix = observer_discrete_gains(self.h1, self.h2, ctx.dt)
        # RK4 substeps of the prediction: n_sub if given, else each <= substep_scale x the
        # preset's substep (1: the env's rule at rest; the predictive PIDs use 2:
        # docs/controllers.md, "The observer's prediction")
        self.n_sub_given = n_sub
        self.substep_scale = float(substep_scale)
        if n_sub is None:
            steps = ctx.dt / (self.substep_scale * ctx.params.timing.substep)
            if not steps <= MAX_SUBSTEPS:
                raise ValueError(
                    f"substep_scale: {substep_scale!r} gives more than {MAX_SUBSTEPS} RK4 "
                    "substeps per control period"
                )
            n_sub = max(1, math.ceil(steps - 1e-9))
        elif n_sub > MAX_SUBSTEPS:
            raise ValueError(f"n_sub: at most {MAX_SUBSTEPS} RK4 substeps, got {n_sub}")
        self.n_sub = n_sub

    @property
    def measurement_noise(self) -> float:
        """The SD [rad] of the measured angles the Kalman gains assume
        (:func:`measurement_noise`)."""
        return measurement_noise(self.ctx)

    @property
    def design_accel_rate(self) -> float:
        """The Kalman design's disturbance-acceleration random-walk intensity [rad/s^2/sqrt(s)]."""
        I_t = self.ctx.params.rotor.I_t
        return KALMAN_DISTURBANCE_NM / I_t / math.sqrt(self.kalman_time)

    def with_context(self, ctx: ControllerContext) -> HighGainObserver:
        return HighGainObserver(
            ctx,
            self.a1,
            self.a2,
            self.eps,
            self.n_sub_given,
            self.disturbance,
            self.eso_bandwidth,
            self.substep_scale,
            self.kalman,
            self.kalman_time,
        )

    @property
    def spectral_radius(self) -> float:
        """Largest |eigenvalue| of the discrete estimation-error matrix (< 1: stable)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.error_matrix))))

    def init_state(self, num_envs: int) -> ObserverState:
        z = np.zeros((num_envs, 3))
        d = (z.copy(), z.copy()) if self.disturbance else (None, None)
        return ObserverState(z, z.copy(), z.copy(), z.copy(), z.copy(), np.ones(num_envs, bool), *d)

    def restart(self, state: ObserverState, idx: np.ndarray) -> ObserverState:
        """Start new episodes in the envs ``idx``: re-initialise them at their next
        measurement (vector envs that autoreset)."""
        fresh = state.fresh.copy()
        fresh[idx] = True
        return state._replace(fresh=fresh)

    def measurement(self, state: ObserverState, q: np.ndarray, gamma: np.ndarray) -> np.ndarray:
        """(alpha, beta, gamma unwrapped against the previous measurement), (B, 3)."""
        d = (gamma - state.y_prev[:, 2] + math.pi) % (2 * math.pi) - math.pi
        g = np.where(state.fresh, gamma, state.y_prev[:, 2] + d)
        return np.concatenate([q, g[:, None]], axis=1)

    def model_rhs(self, x1, x2, u_spin, T_inc) -> np.ndarray:
        """phi0 (B, 3): the nominal model's generalized accelerations at (x1, x2) under the
        spin currents u_spin and the inclination torque T_inc (forward torque model, the
        corrected Lagrangian M, C, viscous friction: lagrangian.lagrangian_accel)."""
        r = self.ctx.params.rotor
        T = model_torque(self.ctx, x1, u_spin) + T_inc
        return lagrangian_accel(x1, x2, T, r.I_a, r.I_t, r.friction_axes)

    def predict(self, x1, x2, u_spin: np.ndarray, T_inc: np.ndarray, x3=None):
        """The nominal model integrated over one period from (x1, x2) (RK4, ``n_sub``
        substeps) under the currents commanded for it, plus the held disturbance
        acceleration x3 (ESO)."""
        h = self.ctx.dt / self.n_sub
        d = 0.0 if x3 is None else x3

        def rhs(a, b):
            return self.model_rhs(a, b, u_spin, T_inc) + d

        for _ in range(self.n_sub):
            k1v = rhs(x1, x2)
            k1x = x2
            k2x = x2 + 0.5 * h * k1v
            k2v = rhs(x1 + 0.5 * h * k1x, k2x)
            k3x = x2 + 0.5 * h * k2v
            k3v = rhs(x1 + 0.5 * h * k2x, k3x)
            k4x = x2 + h * k3v
            k4v = rhs(x1 + h * k3x, k4x)
            x1 = x1 + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
            x2 = x2 + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        return x1, x2

    def update(self, state: ObserverState, y: np.ndarray) -> ObserverState:
        """Correct the prediction made at the last period (:meth:`propagate`) with the
        measurement y (B, 3) of now; the estimate is ``(state.x1, state.x2)``. Fresh envs
        start at the measurement, zero tilt rates and the commanded spin rate."""
        r = y - state.pred_x1
        x1 = state.pred_x1 + self.L[0] * r
        x2 = state.pred_x2 + self.L[1] * r
        x3 = None
        if self.disturbance:
            assert state.pred_x3 is not None
            x3 = state.pred_x3 + self.L[2] * r
            x3[:, 2] = 0.0  # the spin is the drive's: no disturbance state on it
        f = state.fresh
        if f.any():
            x1[f] = y[f]
            x2[f] = 0.0
            x2[f, 2] = self.ctx.spin_rate
            if x3 is not None:
                x3[f] = 0.0
        return state._replace(x1=x1, x2=x2, y_prev=y, fresh=np.zeros_like(f), x3=x3)

    def propagate(
        self, state: ObserverState, u_spin: np.ndarray, T_inc: np.ndarray
    ) -> ObserverState:
        """Store the prediction for the next period under the currents commanded now."""
        p1, p2 = self.predict(state.x1, state.x2, u_spin, T_inc, state.x3)
        return state._replace(pred_x1=p1, pred_x2=p2, pred_x3=state.x3)
