"""What a controller may know, and the model pieces every controller shares.

A :class:`ControllerContext` holds the *nominal* model (the parameters of
``swm_gym.envs.nominal_params(env)``) and the env's public task options (torque scale, control
period, spin command, modes): never the randomized plant or the privileged ``info`` keys.
Observations are unpacked by name through the declared layout (swm_gym.envs.layout); the
allocation and the action <-> torque mapping are the env's own (envs.config, torque.py), so a
controller's model of its actuator is the actuator.

Generalized forces are Q = J_s^T T of the XYZ Euler angles (lagrangian.generalized_force);
docs/controllers.md has the derivations.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from swm_gym.envs.actuation import action_from_torque
from swm_gym.envs.layout import layout
from swm_gym.physics import switching
from swm_gym.physics.geometry import euler_xyz_to_matrix
from swm_gym.physics.lagrangian import generalized_force
from swm_gym.physics.params import SWMParams
from swm_gym.physics.tabulated_curve import TabulatedCurve
from swm_gym.physics.torque import forward_torque, inverse_torque, torque_matrix

__all__ = [
    "BACKENDS",
    "PERIOD_NODES",
    "ControllerContext",
    "Obs",
    "allocate_currents",
    "check_backend",
    "context_from_env",
    "feedforward_torque",
    "model_context",
    "model_torque",
    "nominal_torque_matrix",
    "obs_batch",
    "require_modes",
    "spin_row_currents",
    "to_action",
    "torque_for_moments",
    "unpack_obs",
]


# the period-matched torque's quadrature (control.feedback.period_torque): 3-point
# Gauss-Legendre nodes s on the period [0, 1] with the end-position weights 2 w (1 - s): the
# weighted mean of an acceleration a(s) is the constant acceleration that ends the period at
# the same position (the weights sum to 1; exact for a(s) of degree <= 4)
_GL = math.sqrt(15.0) / 10.0
PERIOD_NODES = tuple(
    (s, 2.0 * w * (1.0 - s)) for s, w in ((0.5 - _GL, 5 / 18), (0.5, 8 / 18), (0.5 + _GL, 5 / 18))
)


@dataclass(frozen=True)
class ControllerContext:
    """What a controller may know: the nominal model and the env's public task options."""

    params: SWMParams
    torque_scale: float
    dt: float
    spin_rate: float
    observation_mode: str
    action_mode: str
    allocator: str = "exact"
    coil_dynamics: bool = False  # the drive's currents follow the coil model (params.electrical)
    actuation_delay: float = 0.0  # [control periods]
    sensing_delay: int = 0  # [control periods]
    # the measured angles' noise SD and encoder step [rad] (the sensor's datasheet: the env's
    # sensor_noise_deg and encoder_resolution_deg where its observation is measured, else 0)
    sensor_noise: float = 0.0
    encoder_resolution: float = 0.0

    @property
    def sym(self) -> switching.SwitchingSymmetry:
        return switching.symmetry(self.params.geometry)


def context_from_env(env: Any) -> ControllerContext:
    """The context of an SWM env (single, vector or wrapped), from public task options.

    Examples:
        >>> import gymnasium as gym
        >>> import swm_gym
        >>> ctx = context_from_env(gym.make("SWM-v1"))
        >>> ctx.observation_mode, ctx.dt
        ('full', 0.001)
    """
    cfg = env.unwrapped.cfg
    p = env.unwrapped.nominal_params
    return ControllerContext(
        params=p,
        torque_scale=cfg.torque_scale,
        dt=p.timing.control_period,
        spin_rate=cfg.spin_rate_cmd,
        observation_mode=cfg.observation_mode,
        action_mode=cfg.action_mode,
        allocator=cfg.allocator,
        coil_dynamics=cfg.coil_dynamics,
        actuation_delay=cfg.actuation_delay,
        sensing_delay=cfg.sensing_delay,
        sensor_noise=math.radians(cfg.sensor_noise_deg) if cfg.noisy_modes else 0.0,
        encoder_resolution=math.radians(cfg.encoder_resolution_deg) if cfg.noisy_modes else 0.0,
    )


class Obs(NamedTuple):
    """An observation batch by name (angles measured in the orientation mode)."""

    angles: np.ndarray  # (B, 2) alpha, beta [rad]
    rates: np.ndarray | None  # (B, 2) their rates [rad/s]; None without rates
    spin_rate: np.ndarray | None  # (B,) [rad/s]; None without rates
    gamma: np.ndarray  # (B,) spin angle [rad]
    target: np.ndarray  # (B, 2) [rad]
    theta: np.ndarray  # (B,) electrical angle of the next switching row [rad]


def obs_batch(obs: np.ndarray, mode: str, dim: int | None = None) -> np.ndarray:
    """Observations as a C-contiguous float64 batch (B, dim), checked against observation mode
    ``mode`` (the mode's entries come first; observed coil currents, layout(mode, m_s), may
    follow). ``dim``: the mode's entry count if known (layout(mode).dim)."""
    o = np.ascontiguousarray(obs, dtype=np.float64)
    if o.ndim != 2:
        raise ValueError(f"obs: expected a batch (B, obs_dim), got shape {o.shape}")
    if dim is None:
        dim = layout(mode).dim
    if o.shape[1] < dim:
        raise ValueError(
            f"obs: observation_mode={mode!r} has {dim} entries (then the coil currents, "
            f"if observed), got {o.shape[1]}"
        )
    return o


def unpack_obs(obs: np.ndarray, mode: str) -> Obs:
    """Observations (B, dim) of observation mode ``mode`` by name (envs.layout; entries after
    the mode's, the observed coil currents, are not unpacked)."""
    o = obs_batch(obs, mode)
    lay = layout(mode)

    def col(name: str) -> np.ndarray:
        return o[:, lay.index(name)]

    def angle(s: str, c: str) -> np.ndarray:
        return np.arctan2(col(s), col(c))

    if lay.has("alpha"):
        ang = o[:, [lay.index("alpha"), lay.index("beta")]]
        gamma = angle("sin_gamma", "cos_gamma")
    else:
        ang = o[:, [lay.index("alpha_meas"), lay.index("beta_meas")]]
        gamma = angle("sin_gamma_meas", "cos_gamma_meas")
    rates = o[:, [lay.index("alpha_dot"), lay.index("beta_dot")]] if lay.has("alpha_dot") else None
    spin = col("spin_rate") if lay.has("spin_rate") else None
    target = o[:, [lay.index("alpha_target"), lay.index("beta_target")]]
    return Obs(ang, rates, spin, gamma, target, angle("sin_field", "cos_field"))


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
    return forward_torque(nominal_torque_matrix(ctx, ang), u)


def allocate_currents(
    ctx: ControllerContext, ang: np.ndarray, u_spin: np.ndarray, T: np.ndarray
) -> np.ndarray:
    """The coil currents (B, m_s) that the env's torque mode applies for the inclination torque
    T (B, 3) at XYZ angles ang: the env's allocator (``ctx.allocator``: the exact bounded
    allocation or the redistributed inverse) on the increments (docs/envs.md; the kernel
    runs the same), with the nominal model."""
    u_sat = ctx.params.coils.u_sat
    K = nominal_torque_matrix(ctx, ang)
    du = inverse_torque(K, T, -u_sat - u_spin, u_sat - u_spin, method=ctx.allocator).u
    return np.clip(u_spin + du, -u_sat, u_sat)


def torque_for_moments(Q_ab: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """The inclination torque (T_X, T_Y, 0) whose generalized moments are Q_ab (B, 2)."""
    T = np.zeros((Q_ab.shape[0], 3))
    T[:, 0] = Q_ab[:, 0]
    T[:, 1] = Q_ab[:, 1] / np.cos(alpha)
    return T


def feedforward_torque(ctx: ControllerContext, target, gamma, theta) -> np.ndarray:
    """OL inclination torque (B, 3) cancelling the spin currents' moments at the target pose
    R_d = Rx(alpha_d) Ry(beta_d) Rz(gamma~), gamma~ the spin angle advanced by half a control
    period at the commanded rate (eqs. 10-12; T_Z = 0, the spin is the switching law's)."""
    g_pred = gamma + 0.5 * ctx.spin_rate * ctx.dt
    ang = np.stack([target[:, 0], target[:, 1], g_pred], axis=1)
    Q = generalized_force(ang, model_torque(ctx, ang, spin_row_currents(ctx, theta)))
    return torque_for_moments(-Q[:, :2], target[:, 0])


def to_action(ctx: ControllerContext, T: np.ndarray) -> np.ndarray:
    """Torque-mode actions (B, 2) requesting the inclination torque T (B, 3)."""
    return action_from_torque(T, ctx.torque_scale)


def model_context(ctx: ControllerContext, backend: str) -> ControllerContext:
    """The context whose model a controller's numpy part evaluates beside its compiled part:
    with ``backend="compiled"``, the curve of the kernels' table (control.context_nb reads
    it), so that both parts predict with the same curve; else ``ctx``."""
    if backend != "compiled" or isinstance(ctx.params.curve, TabulatedCurve):
        return ctx
    curve = TabulatedCurve.of(ctx.params.curve)
    return dataclasses.replace(ctx, params=dataclasses.replace(ctx.params, curve=curve))


def require_modes(ctx: ControllerContext, action_mode: str, observation_mode: str | None) -> None:
    """ValueError unless the env has the modes a controller needs."""
    if ctx.action_mode != action_mode:
        raise ValueError(
            f"this controller needs action_mode={action_mode!r}, the env has {ctx.action_mode!r}"
        )
    if observation_mode is not None and ctx.observation_mode != observation_mode:
        raise ValueError(
            f"this controller needs observation_mode={observation_mode!r}, the env has "
            f"{ctx.observation_mode!r}"
        )


BACKENDS = ("compiled", "numpy")


def check_backend(backend: str) -> str:
    """``backend`` validated ("compiled" or "numpy")."""
    if backend not in BACKENDS:
        raise ValueError(f"backend: must be one of {BACKENDS}, got {backend!r}")
    return backend
