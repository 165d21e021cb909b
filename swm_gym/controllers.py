"""The paper's controllers (and one stronger classical one) as batched reference policies.

Every controller here knows the *nominal* model only: the parameters of
``swm_gym.envs.nominal_params(env)`` and the env's public task options (torque scale, control
period, spin command) through :func:`context_from_env`; never the randomized plant or the
privileged ``info`` keys. The interface is the harness's :class:`swm_gym.evaluation.Policy`:
``reset(num_envs, seed)`` then ``act(obs) -> actions`` on batches (B, obs_dim) -> (B, act_dim),
for the single env (B = 1) and the vector env alike. A controller states the env options it
needs in ``env_overrides`` (action and observation mode); the harness applies them.

The derivations are in docs/controllers.md. In short (generalized forces Q = J_s^T T of the
XYZ Euler angles, lagrangian.generalized_force):

- feed-forward (the OL inclination law, eqs. 10-12): at the target pose
  R_d = Rx(alpha_d) Ry(beta_d) Rz(gamma~), with gamma~ the measured spin angle advanced by half a
  control period at the commanded rate, the spin currents of the switching row exert Q_spin;
  the inclination torque T = (T_X, T_Y, 0) with T_X = -Q_spin,alpha and
  T_Y cos(alpha_d) = -Q_spin,beta cancels it (T_Z = 0: the spin is left to the switching law).
- PD (eq. 15): generalized accelerations v = Kp (q_d - q) - Kd q_dot on alpha and beta, mapped
  with the mass matrix, Q_fb = [M(q) (v, 0)]_{alpha, beta}, added to the feed-forward.
- PID (beyond the paper): the PD plus integral action with anti-windup, with the predictive
  torque (the total moment at mid-period, through the env's allocation) instead of the
  feed-forward at the target pose.
- High-gain observer (eqs. 17-20): x1_hat' = x2_hat + (a1/eps)(y - x1_hat),
  x2_hat' = phi0(x_hat, u) + (a2/eps^2)(y - x1_hat) per Euler angle, phi0 the nominal model's
  acceleration under the commanded currents; discretized for the control period as a current
  estimator (RK4 prediction of the nominal model, correction with the new measurement) whose
  error poles match the continuous ones, z = exp(s T).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from swm_gym import switching
from swm_gym.geometry import euler_xyz_to_matrix, xyz_to_zyz
from swm_gym.lagrangian import generalized_force, lagrangian_accel, mass_matrix
from swm_gym.paper_numbers import PAPER_GAINS as _PAPER
from swm_gym.params import SWMParams
from swm_gym.torque import forward_torque, inverse_torque, torque_matrix

__all__ = [
    "CONTROLLERS",
    "PAPER_GAINS",
    "PD",
    "PID_GAINS",
    "TUNED_GAINS",
    "ControllerContext",
    "FourierLaw",
    "HighGainObserver",
    "OpenLoop",
    "OpenLoopFourier",
    "allocate_currents",
    "context_from_env",
    "feedforward_torque",
    "load_fourier_law",
    "make_controller",
    "model_torque",
    "observer_discrete_gains",
    "observer_gains",
    "predictive_torque",
    "push_pull_inclination",
    "spin_row_currents",
    "torque_for_moments",
    "unpack_obs",
]

DATA_DIR = Path(__file__).resolve().parent / "data"

# "Feedback Control": [Kp] = 23 I, [Kd] = I, acceleration level (the paper's eigenvalues hold
# with them in A - B[Kp Kd]; tests/test_lagrangian.py); one source: paper_numbers.PAPER_GAINS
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


@dataclass(frozen=True)
class ControllerContext:
    """What a controller may know: the nominal model and the env's public task options."""

    params: SWMParams
    torque_scale: float
    dt: float
    spin_rate: float
    observation_mode: str
    action_mode: str

    @property
    def sym(self) -> switching.SwitchingSymmetry:
        return switching.symmetry(self.params.geometry)


def context_from_env(env) -> ControllerContext:
    """The context of an SWM env (single, vector or wrapped), from public task options."""
    cfg = env.unwrapped.cfg
    p = env.unwrapped.nominal_params
    sym = switching.symmetry(p.geometry)
    return ControllerContext(
        params=p,
        torque_scale=cfg.torque_scale,
        dt=p.timing.control_period,
        spin_rate=cfg.spin_level * sym.psi_min / cfg.switch_interval,
        observation_mode=cfg.observation_mode,
        action_mode=cfg.action_mode,
    )


def unpack_obs(obs: np.ndarray, mode: str):
    """(angles (B, 2), rates (B, 2) or None, gamma (B,), target (B, 2), theta (B,))."""
    o = np.asarray(obs, dtype=float)
    if o.ndim != 2:
        raise ValueError(f"obs: expected a batch (B, obs_dim), got shape {o.shape}")
    want = 13 if mode == "full" else 10
    if o.shape[1] != want:
        raise ValueError(f"obs: observation_mode={mode!r} has {want} entries, got {o.shape[1]}")
    if mode == "full":
        return (
            o[:, 0:2],
            o[:, 2:4],
            np.arctan2(o[:, 5], o[:, 6]),
            o[:, 7:9],
            np.arctan2(o[:, 11], o[:, 12]),
        )
    return o[:, 0:2], None, np.arctan2(o[:, 2], o[:, 3]), o[:, 4:6], np.arctan2(o[:, 8], o[:, 9])


def spin_row_currents(ctx: ControllerContext, theta: np.ndarray) -> np.ndarray:
    """The switching currents (B, m_s) of the row with electrical angle theta."""
    sym = ctx.sym
    row = np.round((theta - switching.row_theta(sym, 0)) / sym.electrical_step).astype(int)
    return ctx.params.coils.u_spin * switching.switching_rows(ctx.params.geometry)[row % sym.n_rows]


def nominal_torque_matrix(ctx: ControllerContext, ang: np.ndarray) -> np.ndarray:
    """The nominal torque matrix K (B, 3, m_s) at XYZ Euler angles ang (B, 3)."""
    g = ctx.params.geometry
    return torque_matrix(euler_xyz_to_matrix(ang), g.stator_axes, g.rotor_axes, ctx.params.curve)


def model_torque(ctx: ControllerContext, ang: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Nominal torque (B, 3) [N m] of currents u (B, m_s) at XYZ Euler angles ang (B, 3)."""
    K = nominal_torque_matrix(ctx, ang)
    return forward_torque(K, u)


def allocate_currents(
    ctx: ControllerContext, ang: np.ndarray, u_spin: np.ndarray, T: np.ndarray
) -> np.ndarray:
    """The coil currents (B, m_s) that the env's torque mode applies for the inclination torque
    T (B, 3) at XYZ angles ang: the redistributed inverse torque model on the increments
    (docs/envs.md), with the nominal model."""
    u_sat = ctx.params.coils.u_sat
    K = nominal_torque_matrix(ctx, ang)
    du = inverse_torque(K, T, -u_sat - u_spin, u_sat - u_spin, method="redistribute").u
    return np.clip(u_spin + du, -u_sat, u_sat)


def torque_for_moments(Q_ab: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """The inclination torque (T_X, T_Y, 0) whose generalized moments are Q_ab (B, 2)."""
    T = np.zeros((Q_ab.shape[0], 3))
    T[:, 0] = Q_ab[:, 0]
    T[:, 1] = Q_ab[:, 1] / np.cos(alpha)
    return T


def feedforward_torque(ctx: ControllerContext, target, gamma, theta) -> np.ndarray:
    """OL inclination torque (B, 3) cancelling the spin currents' moments at the target pose."""
    g_pred = gamma + 0.5 * ctx.spin_rate * ctx.dt
    ang = np.stack([target[:, 0], target[:, 1], g_pred], axis=1)
    Q = generalized_force(ang, model_torque(ctx, ang, spin_row_currents(ctx, theta)))
    return torque_for_moments(-Q[:, :2], target[:, 0])


def _to_action(ctx: ControllerContext, T: np.ndarray) -> np.ndarray:
    return np.clip(T[:, :2] / ctx.torque_scale, -1.0, 1.0)


class OpenLoop:
    """OL controller, exact-inverse variant: the feed-forward torque at every period, for the
    current switching row (torque actions; the env's allocation is the inverse model 12b)."""

    env_overrides: ClassVar[dict] = {"action_mode": "torque"}

    def __init__(self, ctx: ControllerContext, name: str = "ol"):
        _require(ctx, "torque", None)
        self.ctx, self.name = ctx, name

    def reset(self, num_envs: int, seed: int | None = None) -> None:
        return None

    def act(self, obs: np.ndarray) -> np.ndarray:
        _, _, gamma, target, theta = unpack_obs(obs, self.ctx.observation_mode)
        return _to_action(self.ctx, feedforward_torque(self.ctx, target, gamma, theta))


# ---------------------------------------------------------------- the paper's Fourier law


def push_pull_inclination(ctx: ControllerContext, target: np.ndarray) -> np.ndarray:
    """The paper's OL inclination currents u_ab,j (B, 5) of eq. 10 for XYZ targets (B, 2).

    Computed as the paper does, at gamma = 0 (the rotor in the detent of row 1, |u_m| = 1): the
    torque the row's currents exert at the target pose is cancelled (T_Z = 0) by eq. 10's
    push-pull increments u_gamma,j u_ab,j (pairs 6-10 the opposite of 1-5), the minimum-norm
    solution of the 3 x 5 system (12b).
    """
    g = ctx.params.geometry
    sym = ctx.sym
    rows = switching.switching_rows(g)
    u_g = ctx.params.coils.u_spin * rows[0]
    gamma0 = switching.row_detent_angles(g)[0]
    B = target.shape[0]
    ang = np.stack([target[:, 0], target[:, 1], np.full(B, gamma0)], axis=1)
    K = nominal_torque_matrix(ctx, ang)
    Q = generalized_force(ang, forward_torque(K, np.broadcast_to(u_g, (B, g.m_s))))
    T_d = torque_for_moments(-Q[:, :2], target[:, 0])
    ind = sym.independent
    E = np.zeros((ind, g.m_s))
    E[np.arange(ind), np.arange(ind)] = 1.0
    E[np.arange(ind), ind + np.arange(ind)] = -1.0
    A = K * u_g[None, None, :]  # (B, 3, m_s): d T / d u_ab of u = u_g (1 + u_ab)
    A5 = A @ E.T  # (B, 3, 5)
    y = np.linalg.solve(A5 @ np.swapaxes(A5, 1, 2), T_d[..., None])[..., 0]
    return np.einsum("bji,bj->bi", A5, y)


@dataclass(frozen=True)
class FourierLaw:
    """Eq. 14: u_ab,j = f_j1(alpha_bar) f_j2(beta_bar), per independent pair j, with
    f_j1 = sum_{i=1,2} a_ji cos(i a) + b_ji sin(i a) and
    f_j2 = c_j0 + sum_{i=1..3} d_ji cos(i b) + e_ji sin(i b) (ZYZ angles, eq. 13)."""

    a: np.ndarray  # (5, 2)
    b: np.ndarray  # (5, 2)
    c0: np.ndarray  # (5,)
    d: np.ndarray  # (5, 3)
    e: np.ndarray  # (5, 3)
    beta_max_deg: float

    def __call__(self, alpha_bar: np.ndarray, beta_bar: np.ndarray) -> np.ndarray:
        ab = np.asarray(alpha_bar, dtype=float)[:, None, None]
        bb = np.asarray(beta_bar, dtype=float)[:, None, None]
        i2 = np.arange(1, 3)[None, None, :]
        i3 = np.arange(1, 4)[None, None, :]
        f1 = np.sum(self.a * np.cos(i2 * ab) + self.b * np.sin(i2 * ab), axis=-1)
        f2 = self.c0 + np.sum(self.d * np.cos(i3 * bb) + self.e * np.sin(i3 * bb), axis=-1)
        return f1 * f2

    def to_dict(self) -> dict:
        return {
            "a": self.a.tolist(),
            "b": self.b.tolist(),
            "c0": self.c0.tolist(),
            "d": self.d.tolist(),
            "e": self.e.tolist(),
            "beta_max_deg": self.beta_max_deg,
        }

    @classmethod
    def from_dict(cls, d: dict) -> FourierLaw:
        keys = {"a", "b", "c0", "d", "e", "beta_max_deg"}
        extra = set(d) - keys - {"comment", "command", "rms_fit_error", "preset"}
        if extra or not keys <= set(d):
            raise ValueError(f"Fourier law: expected keys {sorted(keys)}, got {sorted(d)}")
        arr = {k: np.asarray(d[k], dtype=float) for k in ("a", "b", "c0", "d", "e")}
        shapes = {"a": (5, 2), "b": (5, 2), "c0": (5,), "d": (5, 3), "e": (5, 3)}
        for k, s in shapes.items():
            if arr[k].shape != s or not np.all(np.isfinite(arr[k])):
                raise ValueError(f"Fourier law: {k} must be finite with shape {s}")
        return cls(beta_max_deg=float(d["beta_max_deg"]), **arr)


def load_fourier_law(path: str | Path | None = None) -> FourierLaw:
    """The shipped coefficients (swm_gym/data/ol_fourier.json, scripts/fit_inclination_law.py)."""
    p = Path(path) if path is not None else DATA_DIR / "ol_fourier.json"
    return FourierLaw.from_dict(json.loads(p.read_text()))


class OpenLoopFourier:
    """OL controller, the paper's closed form: u = sat[u_gamma (1 + u_ab)] (eq. 10) with
    u_ab from the fitted Fourier law (eq. 14) at the target's ZYZ angles; current actions."""

    env_overrides: ClassVar[dict] = {"action_mode": "current"}

    def __init__(self, ctx: ControllerContext, law: FourierLaw | None = None, name="ol-fourier"):
        _require(ctx, "current", None)
        self.ctx, self.name = ctx, name
        self.law = law if law is not None else load_fourier_law()

    def reset(self, num_envs: int, seed: int | None = None) -> None:
        return None

    def act(self, obs: np.ndarray) -> np.ndarray:
        _, _, _, target, _ = unpack_obs(obs, self.ctx.observation_mode)
        zyz = xyz_to_zyz(np.concatenate([target, np.zeros((target.shape[0], 1))], axis=1))
        u_ab = self.law(zyz[:, 0], zyz[:, 1])
        return np.clip(u_ab / 2.0, -1.0, 1.0)  # the env's current mode: u_ab,j = 2 a_j


# ---------------------------------------------------------------- observer and feedback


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


class HighGainObserver:
    """High-gain observer of the XYZ Euler angles and rates from measured orientation only.

    Continuous form per angle (eqs. 18-20): x1_hat' = x2_hat + h1 (y - x1_hat),
    x2_hat' = phi0 + h2 (y - x1_hat), (h1, h2) = (a1/eps, a2/eps^2) (the paper's eps = 0.01,
    a = 5: poles -138.2 and -361.8 rad/s), phi0 the nominal model's acceleration under the
    torque the controller commanded, with the forward torque model at the *measured*
    orientation (the paper's Hall sensors; the magnetic torque is an input, so the error
    dynamics are the linear ones of eq. 19).

    Discretized for the control period dt as a current estimator with pole matching
    (:func:`observer_discrete_gains`): the prediction integrates the model exactly for the
    held acceleration, the correction uses the measurement of the same instant, and the error
    poles are exp(s_i dt) (0.871, 0.696 at dt = 1 ms).
    """

    def __init__(
        self,
        ctx: ControllerContext,
        a1: float = _PAPER["observer_alpha"],
        a2: float = _PAPER["observer_alpha"],
        eps: float = _PAPER["observer_eps"],
        n_sub: int | None = None,
    ):
        self.ctx = ctx
        self.h1, self.h2 = observer_gains(a1, a2, eps)
        self.L, self.error_matrix = observer_discrete_gains(self.h1, self.h2, ctx.dt)
        # RK4 substeps of the prediction: the env's rule, <= 0.25 ms each
        self.n_sub = n_sub if n_sub is not None else max(1, math.ceil(ctx.dt / 2.5e-4 - 1e-9))
        self.x1: np.ndarray | None = None  # (B, 3) angles (gamma unwrapped)
        self.x2: np.ndarray | None = None  # (B, 3) rates
        self._y_prev: np.ndarray | None = None
        self._pred: tuple[np.ndarray, np.ndarray] | None = None
        self._fresh: np.ndarray | None = None

    @property
    def spectral_radius(self) -> float:
        """Largest |eigenvalue| of the discrete estimation-error matrix (< 1: stable)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.error_matrix))))

    def reset(self, num_envs: int) -> None:
        self.x1 = self.x2 = self._y_prev = self._pred = None
        self._fresh: np.ndarray | None = None

    def restart(self, idx: np.ndarray) -> None:
        """Start new episodes in the envs ``idx``: re-initialise them at their next
        measurement (vector envs that autoreset)."""
        if self.x1 is not None:
            if self._fresh is None:
                self._fresh = np.zeros(self.x1.shape[0], dtype=bool)
            self._fresh[idx] = True

    def measurement(self, q: np.ndarray, gamma: np.ndarray) -> np.ndarray:
        """(alpha, beta, gamma unwrapped against the previous measurement), (B, 3)."""
        if self._y_prev is None:
            g = gamma
        else:
            d = (gamma - self._y_prev[:, 2] + math.pi) % (2 * math.pi) - math.pi
            g = self._y_prev[:, 2] + d
            if getattr(self, "_fresh", None) is not None:
                g = np.where(self._fresh, gamma, g)
        return np.concatenate([q, g[:, None]], axis=1)

    def model_rhs(self, x1, x2, u_spin, T_inc) -> np.ndarray:
        """phi0 (B, 3): the nominal model's generalized accelerations at (x1, x2) under the
        spin currents u_spin and the inclination torque T_inc (forward torque model, the
        corrected Lagrangian M, C, viscous friction: lagrangian.lagrangian_accel)."""
        r = self.ctx.params.rotor
        T = model_torque(self.ctx, x1, u_spin) + T_inc
        return lagrangian_accel(x1, x2, T, r.I_a, r.I_t, r.friction)

    def predict(self, u_spin: np.ndarray, T_inc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The nominal model integrated over one period from the estimate (RK4, ``n_sub``
        substeps) under the currents commanded for it."""
        h = self.ctx.dt / self.n_sub
        x1, x2 = self.x1, self.x2
        for _ in range(self.n_sub):
            k1v = self.model_rhs(x1, x2, u_spin, T_inc)
            k1x = x2
            k2x = x2 + 0.5 * h * k1v
            k2v = self.model_rhs(x1 + 0.5 * h * k1x, k2x, u_spin, T_inc)
            k3x = x2 + 0.5 * h * k2v
            k3v = self.model_rhs(x1 + 0.5 * h * k2x, k3x, u_spin, T_inc)
            k4x = x2 + h * k3v
            k4v = self.model_rhs(x1 + h * k3x, k4x, u_spin, T_inc)
            x1 = x1 + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
            x2 = x2 + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        return x1, x2

    def update(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Correct the prediction made at the last period (:meth:`propagate`) with the
        measurement y (B, 3) of now; returns the estimate (angles, rates), each (B, 3).
        Initialised at the first measurement, zero tilt rates and the commanded spin rate."""
        if self.x1 is None or self._pred is None:
            self.x1 = y.copy()
            self.x2 = np.zeros_like(y)
            self.x2[:, 2] = self.ctx.spin_rate
        else:
            x1, x2 = self._pred
            r = y - x1
            self.x1 = x1 + self.L[0] * r
            self.x2 = x2 + self.L[1] * r
            fresh = getattr(self, "_fresh", None)
            if fresh is not None and fresh.any():
                self.x1[fresh] = y[fresh]
                self.x2[fresh] = 0.0
                self.x2[fresh, 2] = self.ctx.spin_rate
                fresh[:] = False
        self._y_prev = y
        self._pred = None
        return self.x1, self.x2

    def propagate(self, u_spin: np.ndarray, T_inc: np.ndarray) -> None:
        """Store the prediction for the next period under the currents commanded now."""
        self._pred = self.predict(u_spin, T_inc)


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
    redistributed inverse at ang0 (:func:`allocate_currents`), so the torque request is
    corrected by fixed-point iterations for what the allocation at ang0 delivers at the
    midpoint.
    """
    dt = ctx.dt
    r = ctx.params.rotor
    u_sat = ctx.params.coils.u_sat
    K0 = nominal_torque_matrix(ctx, ang0)
    acc = lagrangian_accel(ang0, rates, forward_torque(K0, u_spin), r.I_a, r.I_t, r.friction)
    acc[:, :2] = 0.0
    ang_m = ang0 + 0.5 * dt * rates + 0.125 * dt * dt * acc
    Km = nominal_torque_matrix(ctx, ang_m)

    def moments(du):
        return generalized_force(ang_m, forward_torque(Km, u_spin + du))[:, :2]

    T = torque_for_moments(Q_d - moments(np.zeros_like(u_spin)), ang0[:, 0])
    for _ in range(iterations):
        du = inverse_torque(K0, T, -u_sat - u_spin, u_sat - u_spin, method="redistribute").u
        T = T + torque_for_moments(Q_d - moments(du), ang0[:, 0])
    return T


class PD:
    """PD (eq. 15) on top of the OL feed-forward; optional integral action (``ki`` > 0),
    rates from the high-gain observer (``observer=True``, orientation-only observations) and
    the predictive torque of :func:`predictive_torque` (``predictive=True``).

    v = Kp (q_d - q) - Kd q_dot [+ Ki int (q_d - q) dt] on alpha, beta (acceleration level);
    Q_fb = [M(q) (v, 0)]_{alpha, beta}. Paper structure (``predictive=False``):
    T = feed-forward at the target pose + torque_for_moments(Q_fb, alpha). Predictive: the
    total moments at mid-period, spin currents included, are made equal to Q_fb.
    """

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
    ):
        for key, v in (("kp", kp), ("kd", kd), ("ki", ki), ("integral_limit", integral_limit)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{key}: must be a finite number >= 0, got {v!r}")
        _require(ctx, "torque", "orientation" if observer else "full")
        self.ctx = ctx
        self.kp, self.kd, self.ki = float(kp), float(kd), float(ki)
        self.integral_limit = float(integral_limit)  # |int e dt| bound [rad s] (anti-windup)
        self.predictive = predictive
        self.observer = HighGainObserver(ctx, **(observer_params or {})) if observer else None
        self.name = name
        self.env_overrides = {
            "action_mode": "torque",
            "observation_mode": "orientation" if observer else "full",
        }
        self._int: np.ndarray | None = None

    def reset(self, num_envs: int, seed: int | None = None) -> None:
        self._int = np.zeros((num_envs, 2))
        if self.observer is not None:
            self.observer.reset(num_envs)

    def restart(self, idx: np.ndarray) -> None:
        """New episodes in the envs ``idx`` of a batch (autoreset): clear their state."""
        if self._int is not None:
            self._int[idx] = 0.0
        if self.observer is not None:
            self.observer.restart(idx)

    def act(self, obs: np.ndarray) -> np.ndarray:
        ctx = self.ctx
        q, rates, gamma, target, theta = unpack_obs(obs, ctx.observation_mode)
        B = q.shape[0]
        if self._int is None or self._int.shape[0] != B:
            self.reset(B)
        y = np.concatenate([q, gamma[:, None]], axis=1)
        if self.observer is not None:
            y = self.observer.measurement(q, gamma)
            _, x2 = self.observer.update(y)
            rates3 = x2
        else:
            rates3 = np.concatenate([rates, np.asarray(obs, dtype=float)[:, 4:5]], axis=1)
        e = target - q
        if self.ki > 0:
            self._int = np.clip(self._int + e * ctx.dt, -self.integral_limit, self.integral_limit)
        v = self.kp * e - self.kd * rates3[:, :2] + self.ki * self._int
        r = ctx.params.rotor
        v3 = np.concatenate([v, np.zeros((B, 1))], axis=1)
        Q_fb = np.einsum("bij,bj->bi", mass_matrix(y, r.I_a, r.I_t), v3)[:, :2]
        u_spin = spin_row_currents(ctx, theta)
        if self.predictive:
            T = predictive_torque(ctx, y, rates3, u_spin, Q_fb)
        else:
            T = feedforward_torque(ctx, target, gamma, theta) + torque_for_moments(Q_fb, q[:, 0])
        a = _to_action(ctx, T)
        if self.observer is not None:
            T_inc = np.zeros((B, 3))
            T_inc[:, :2] = a * ctx.torque_scale
            self.observer.propagate(allocate_currents(ctx, y, u_spin, T_inc), np.zeros((B, 3)))
        return a


def _require(ctx: ControllerContext, action_mode: str, observation_mode: str | None) -> None:
    if ctx.action_mode != action_mode:
        raise ValueError(
            f"this controller needs action_mode={action_mode!r}, the env has {ctx.action_mode!r}"
        )
    if observation_mode is not None and ctx.observation_mode != observation_mode:
        raise ValueError(
            f"this controller needs observation_mode={observation_mode!r}, the env has "
            f"{ctx.observation_mode!r}"
        )


def _pd(**kw):
    return lambda ctx, name: PD(ctx, name=name, **kw)


# name -> (factory(ctx, name), env options it needs, one-line description)
CONTROLLERS: dict[str, tuple] = {
    "ol": (
        lambda ctx, name: OpenLoop(ctx, name),
        OpenLoop.env_overrides,
        "open loop, exact inverse torque model at the target pose (eqs. 10-12)",
    ),
    "ol-fourier": (
        lambda ctx, name: OpenLoopFourier(ctx, name=name),
        OpenLoopFourier.env_overrides,
        "open loop, the paper's fitted Fourier-series law (eqs. 13-14)",
    ),
    "pd": (
        _pd(),
        {"action_mode": "torque", "observation_mode": "full"},
        "OL + PD with the paper's gains Kp = 23, Kd = 1 (eq. 15)",
    ),
    "pd-observer": (
        _pd(observer=True),
        {"action_mode": "torque", "observation_mode": "orientation"},
        "OL + PD (paper's gains) on the high-gain observer's rates (eqs. 17-20)",
    ),
    "pd-tuned": (
        _pd(**TUNED_GAINS),
        {"action_mode": "torque", "observation_mode": "full"},
        "OL + PD with tuned gains Kp = 1.44e6, Kd = 1680",
    ),
    "pd-tuned-observer": (
        _pd(observer=True, **TUNED_GAINS),
        {"action_mode": "torque", "observation_mode": "orientation"},
        "OL + tuned PD on the high-gain observer's rates",
    ),
    "pid": (
        _pd(predictive=True, **PID_GAINS),
        {"action_mode": "torque", "observation_mode": "full"},
        "tuned PID, predictive torque (beyond the paper)",
    ),
    "pid-observer": (
        _pd(observer=True, predictive=True, **PID_GAINS),
        {"action_mode": "torque", "observation_mode": "orientation"},
        "tuned PID, predictive torque, on the high-gain observer (orientation only)",
    ),
}


def make_controller(name: str, ctx: ControllerContext):
    """A controller by name (see :data:`CONTROLLERS`)."""
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; known: {', '.join(CONTROLLERS)}")
    return CONTROLLERS[name][0](ctx, name)
