"""The env options: :class:`TaskConfig`, validated once (the env kwargs; documented in
SWMEnv's docstring), and the action <-> torque mapping of the torque mode."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from swm_gym.envs.disturbances import KINDS
from swm_gym.envs.layout import ObsLayout, layout
from swm_gym.physics import switching
from swm_gym.physics.dynamics import substeps_for
from swm_gym.physics.params import PRESETS, SWMParams, default
from swm_gym.physics.torque import ALLOCATORS

__all__ = [
    "LATENCY_RULES",
    "RANDOMIZE_DEFAULTS",
    "RNG_STREAMS",
    "SENSOR_MODELS",
    "TaskConfig",
    "action_from_torque",
    "task_config",
    "torque_from_action",
]

RANDOMIZE_DEFAULTS = {"inertia": 0.1, "friction": 0.3, "curve_scale": 0.1, "sensor_noise": 0.5}
# latency bounds [control periods]: 32 periods (32 ms at 1 ms) is far beyond any drive's
MAX_DELAY = 32
SPIN_UP_MODES = ("free", "tilt_locked")
# "fast": half the RK4 substeps (opt-in; its error: docs/model.md section 8)
FIDELITIES = ("default", "fast")
# what the observation is made of (docs/envs.md, "Sensors"): v0's "orientation_only" (the
# orientation mode measured, the full state exact), v1's "measured" (every observation through
# the sensor model: noisy, quantized angles and rates from their filtered difference) and
# "privileged" (everything exact: for debugging, refused by the leaderboards)
SENSOR_MODELS = ("orientation_only", "measured", "privileged")
# the random streams of an env: v0's one stream for every draw ("shared") or one stream per
# purpose spawned from the seed (SeedSequence(seed).spawn: start, target, plant, disturbance,
# sensor), so that switching one off leaves the others bit-identical ("independent")
RNG_STREAMS = ("shared", "independent")
# what the actuation delay delays: v0's "whole_command" (its fractional part also delays the
# switching law's spin currents) or v1's "inclination_only" (the spin currents never)
LATENCY_RULES = ("whole_command", "inclination_only")
# the disturbance timeline's length bound: 1e6 periods (1000 s at 1 ms; 4.8 MB of OU knots
# per env)
MAX_HORIZON_STEPS = 1_000_000


def torque_from_action(actions: np.ndarray, torque_scale: float) -> np.ndarray:
    """The inclination torque request (B, 3) [N m] of torque-mode actions (B, 2):
    T_d = torque_scale * (a0, a1, 0), actions clipped to [-1, 1] as the env does."""
    a = np.clip(np.asarray(actions, dtype=float), -1.0, 1.0)
    T = np.zeros((a.shape[0], 3))
    T[:, :2] = torque_scale * a
    return T


def action_from_torque(T: np.ndarray, torque_scale: float) -> np.ndarray:
    """The torque-mode actions (B, 2) that request the inclination torque T (B, 3) [N m]
    (its X, Y parts; clipped to [-1, 1], so a request beyond +-torque_scale saturates)."""
    return np.clip(np.asarray(T, dtype=float)[:, :2] / torque_scale, -1.0, 1.0)


@dataclass(frozen=True)
class TaskConfig:
    """Validated task options (the env kwargs; documented in SWMEnv's docstring)."""

    params: SWMParams = field(default_factory=default)  # or a preset name (PRESETS)
    action_mode: str = "torque"
    observation_mode: str = "full"
    spin_level: int = 1
    switch_interval: float = 8e-3
    horizon_steps: int = 2000
    target_max_deg: float = 5.0
    target_mode: str = "fixed"
    disturbance: str | None = "mixed"
    disturbance_max: float = 0.05
    disturbance_axes: str = "xy"
    randomize: dict | bool | None = None
    sensor_noise_deg: float = 0.01
    torque_scale: float = 5.0
    error_scale_deg: float = 0.5
    effort_weight: float = 0.05
    init_tilt_deg: float = 0.2
    workspace_deg: float = 20.0
    control_period: float | None = None
    target_deg: tuple[float, float] | None = None
    disturbance_freq_hz: tuple[float, float] = (0.5, 20.0)
    privileged_allocation: bool = False
    coil_dynamics: bool = False
    actuation_delay: float = 0.0
    sensing_delay: int = 0
    encoder_resolution_deg: float = 0.0
    observe_currents: bool | None = None
    spin_up: str = "free"
    allocator: str = "exact"
    fidelity: str = "default"
    sensor_model: str = "orientation_only"
    rate_filter_hz: float = 200.0
    rng_streams: str = "shared"
    latency_rule: str = "whole_command"

    def __post_init__(self) -> None:
        given: Any = self.params
        if isinstance(given, str):  # a preset by name (params.PRESETS)
            if given not in PRESETS:
                raise ValueError(f"params: unknown preset {given!r}; presets: {sorted(PRESETS)}")
            object.__setattr__(self, "params", PRESETS[given]())
        elif not isinstance(given, SWMParams):
            raise ValueError(
                f"params: must be an SWMParams or a preset name, got {type(given).__name__}"
            )
        if self.control_period is not None:
            # fold the override into params (validated there: the substep must divide it);
            # a control period shorter than the substep becomes the substep
            try:
                cp = float(self.control_period)
                sub = self.params.timing.substep
                timing = dataclasses.replace(
                    self.params.timing,
                    control_period=cp,
                    substep=cp if 0 < cp < sub else sub,
                )
            except ValueError as e:
                raise ValueError(f"control_period: {e}") from None
            object.__setattr__(self, "params", dataclasses.replace(self.params, timing=timing))
        # the effective period, read back as it is used (None above means the preset's)
        object.__setattr__(self, "control_period", self.params.timing.control_period)

        def req(ok: bool, name: str, msg: str) -> None:
            if not ok:
                raise ValueError(f"{name}: {msg}")

        req(
            self.action_mode in ("torque", "current", "voltage"),
            "action_mode",
            f"must be 'torque', 'current' or 'voltage', got {self.action_mode!r}",
        )
        req(isinstance(self.coil_dynamics, bool), "coil_dynamics", "must be True or False")
        req(
            self.action_mode != "voltage" or self.coil_dynamics,
            "action_mode",
            "'voltage' needs coil_dynamics=True (the currents follow from the coil model)",
        )
        d = self.actuation_delay
        req(
            isinstance(d, int | float) and math.isfinite(d) and 0 <= d <= MAX_DELAY,
            "actuation_delay",
            f"must be a number of control periods in [0, {MAX_DELAY}], got {d!r}",
        )
        object.__setattr__(self, "actuation_delay", float(d))
        req(
            isinstance(self.sensing_delay, int)
            and not isinstance(self.sensing_delay, bool)
            and 0 <= self.sensing_delay <= MAX_DELAY,
            "sensing_delay",
            f"must be an int number of control periods in 0..{MAX_DELAY}, "
            f"got {self.sensing_delay!r}",
        )
        q = self.encoder_resolution_deg
        req(
            isinstance(q, int | float) and math.isfinite(q) and 0 <= q <= 10,
            "encoder_resolution_deg",
            f"must be in [0, 10] deg (0: exact), got {q!r}",
        )
        if self.observe_currents is None:
            object.__setattr__(self, "observe_currents", self.action_mode == "voltage")
        req(isinstance(self.observe_currents, bool), "observe_currents", "must be a bool")
        req(
            self.allocator in ALLOCATORS,
            "allocator",
            f"must be one of {ALLOCATORS}, got {self.allocator!r}",
        )
        req(
            self.fidelity in FIDELITIES,
            "fidelity",
            f"must be one of {FIDELITIES}, got {self.fidelity!r}",
        )
        req(
            self.sensor_model in SENSOR_MODELS,
            "sensor_model",
            f"must be one of {SENSOR_MODELS}, got {self.sensor_model!r}",
        )
        fc = self.rate_filter_hz
        nyquist = 0.5 / self.params.timing.control_period
        req(
            isinstance(fc, int | float) and math.isfinite(fc) and 0 < fc <= nyquist,
            "rate_filter_hz",
            f"must be in (0, {nyquist:g}] Hz (the Nyquist rate of the control period), got {fc!r}",
        )
        object.__setattr__(self, "rate_filter_hz", float(fc))
        req(
            self.rng_streams in RNG_STREAMS,
            "rng_streams",
            f"must be one of {RNG_STREAMS}, got {self.rng_streams!r}",
        )
        req(
            self.latency_rule in LATENCY_RULES,
            "latency_rule",
            f"must be one of {LATENCY_RULES}, got {self.latency_rule!r}",
        )
        req(
            self.spin_up in SPIN_UP_MODES,
            "spin_up",
            f"must be one of {SPIN_UP_MODES}, got {self.spin_up!r}",
        )
        req(
            self.observation_mode in ("full", "orientation"),
            "observation_mode",
            f"must be 'full' or 'orientation', got {self.observation_mode!r}",
        )
        sym = switching.symmetry(self.params.geometry)
        req(
            isinstance(self.spin_level, int) and 1 <= self.spin_level <= sym.n_max,
            "spin_level",
            f"must be an int in 1..{sym.n_max}, got {self.spin_level!r}",
        )
        try:
            dataclasses.replace(self.params.timing, switch_interval=self.switch_interval)
        except ValueError as e:
            raise ValueError(f"switch_interval: {e}") from None
        half_turn = (self.spin_level * sym.electrical_step) % (2 * math.pi)
        req(
            abs(half_turn - math.pi) > 1e-9,
            "spin_level",
            f"level {self.spin_level} steps the field by 180 electrical degrees per step (rows "
            f"k and k + {self.spin_level} are exact negatives), which defines no direction of "
            f"rotation; use a level in 1..{sym.n_max - 1}",
        )
        req(
            isinstance(self.horizon_steps, int) and 1 <= self.horizon_steps <= MAX_HORIZON_STEPS,
            "horizon_steps",
            f"must be an int in 1..{MAX_HORIZON_STEPS} (the disturbance timeline; it repeats "
            f"after it), got {self.horizon_steps!r}",
        )
        req(
            0 <= self.target_max_deg < self.workspace_deg,
            "target_max_deg",
            f"must be in [0, workspace_deg={self.workspace_deg})",
        )
        req(self.target_mode in ("fixed", "moving"), "target_mode", "must be 'fixed' or 'moving'")
        if self.target_deg is not None:
            t = tuple(float(v) for v in self.target_deg)
            req(
                len(t) == 2 and all(math.isfinite(v) and abs(v) < self.workspace_deg for v in t),
                "target_deg",
                f"must be two finite angles inside +-{self.workspace_deg} deg",
            )
            req(self.target_mode == "fixed", "target_deg", "needs target_mode='fixed'")
            object.__setattr__(self, "target_deg", t)
        req(
            self.disturbance is None or self.disturbance in (*KINDS, "mixed"),
            "disturbance",
            f"must be None or one of {[*KINDS, 'mixed']}, got {self.disturbance!r}",
        )
        req(
            math.isfinite(self.disturbance_max) and self.disturbance_max >= 0,
            "disturbance_max",
            "must be finite and >= 0",
        )
        req(self.disturbance_axes in ("xy", "xyz"), "disturbance_axes", "must be 'xy' or 'xyz'")
        try:
            flo, fhi = (float(v) for v in self.disturbance_freq_hz)
        except (TypeError, ValueError):
            flo = fhi = math.nan
        req(
            math.isfinite(flo)
            and math.isfinite(fhi)
            and 0 < flo <= fhi <= 0.5 / self.params.timing.control_period,
            "disturbance_freq_hz",
            "must be (low, high) with 0 < low <= high <= the Nyquist rate of the control period",
        )
        object.__setattr__(self, "disturbance_freq_hz", (flo, fhi))
        req(
            isinstance(self.privileged_allocation, bool),
            "privileged_allocation",
            "must be True or False",
        )
        if self.randomize is True:
            object.__setattr__(self, "randomize", {})
        if self.randomize is False:
            object.__setattr__(self, "randomize", None)
        if self.randomize is not None:
            req(isinstance(self.randomize, dict), "randomize", "must be a dict, bool or None")
            assert isinstance(self.randomize, dict)
            unknown = set(self.randomize) - set(RANDOMIZE_DEFAULTS)
            req(
                not unknown,
                "randomize",
                f"unknown key(s) {sorted(unknown)}; allowed: {sorted(RANDOMIZE_DEFAULTS)}",
            )
            for k, v in self.randomize.items():
                req(
                    isinstance(v, int | float) and 0 <= v < 1,
                    f"randomize.{k}",
                    f"relative range must be in [0, 1), got {v!r}",
                )
        for name in (
            "sensor_noise_deg",
            "torque_scale",
            "error_scale_deg",
            "effort_weight",
            "init_tilt_deg",
        ):
            v = getattr(self, name)
            req(
                isinstance(v, int | float) and math.isfinite(v) and v >= 0,
                name,
                f"must be finite and >= 0, got {v!r}",
            )
        req(
            self.torque_scale > 0 and self.error_scale_deg > 0,
            "torque_scale/error_scale_deg",
            "must be > 0",
        )
        req(0 < self.workspace_deg < 90, "workspace_deg", "must be in (0, 90)")
        # the RK4 substep for the plant's damping and stiffness (randomized extremes included):
        # ValueError here if it would take more than MAX_SUBSTEPS
        self.n_sub  # noqa: B018
        if self.action_mode == "current":
            req(
                sym.n_sym <= 2,
                "action_mode",
                "'current' needs n_sym <= 2 (push-pull pairing); use 'torque'",
            )

    @property
    def randomized(self) -> dict[str, float] | None:
        """Effective relative ranges: RANDOMIZE_DEFAULTS overridden by ``randomize``."""
        if not isinstance(self.randomize, dict):
            return None
        return {**RANDOMIZE_DEFAULTS, **self.randomize}

    @property
    def measured_state(self) -> bool:
        """Every observed angle and rate comes from the sensor model (sensor_model
        "measured"): noisy, quantized angles and rates from their filtered difference."""
        return self.sensor_model == "measured"

    @property
    def noisy_modes(self) -> bool:
        """Whether this config's observation carries sensor noise (the orientation mode of v0,
        every mode of the measured sensor model; never the privileged one)."""
        if self.sensor_model == "privileged":
            return False
        return self.measured_state or self.observation_mode == "orientation"

    @property
    def rate_alpha(self) -> float:
        """The rate filter's gain per control period: y += alpha (x - y), the first-order
        low-pass of cutoff rate_filter_hz sampled exactly (alpha = 1 - exp(-2 pi f dt))."""
        return -math.expm1(-2 * math.pi * self.rate_filter_hz * self.params.timing.control_period)

    @property
    def action_dim(self) -> int:
        if self.action_mode == "torque":
            return 2
        if self.action_mode == "voltage":
            return self.params.geometry.m_s
        return switching.symmetry(self.params.geometry).independent

    @property
    def actuation_split(self) -> tuple[int, int]:
        """(whole periods, substeps): the actuation latency as a whole number of control
        periods plus a fraction of the period rounded to the RK4 substep grid."""
        whole = math.floor(self.actuation_delay + 1e-12)
        return whole, round((self.actuation_delay - whole) * self.n_sub)

    @property
    def n_sub(self) -> int:
        """RK4 substeps per control period (dynamics.substeps_for at the commanded spin rate,
        for the randomization's extreme plant)."""
        r = self.randomized or {}
        return substeps_for(
            self.params,
            self.spin_rate_cmd,
            inertia_scale=1.0 - r.get("inertia", 0.0),
            friction_scale=1.0 + r.get("friction", 0.0),
            curve_scale=1.0 + r.get("curve_scale", 0.0),
            coil_dynamics=self.coil_dynamics,
            fidelity=self.fidelity,
        )

    @property
    def layout(self) -> ObsLayout:
        """The declared observation layout of this config's mode (with the coil currents at
        the end when observed)."""
        return layout(
            self.observation_mode, self.params.geometry.m_s if self.observe_currents else 0
        )

    @property
    def obs_dim(self) -> int:
        return self.layout.dim

    @property
    def spin_rate_cmd(self) -> float:
        """The commanded steady spin rate n psi_min / dt_s [rad/s]."""
        return (
            self.spin_level
            * switching.symmetry(self.params.geometry).psi_min
            / (self.switch_interval)
        )


def task_config(kwargs: dict[str, Any], unknown_error: type[Exception] = ValueError) -> TaskConfig:
    """A TaskConfig from env keyword arguments; ValueError naming an impossible value, and
    ``unknown_error`` naming an unknown key with the allowed ones (the env constructors pass
    TypeError, Python's error for an unknown keyword argument)."""
    allowed = {f.name for f in dataclasses.fields(TaskConfig)}
    unknown = set(kwargs) - allowed
    if unknown:
        what = "keyword argument(s)" if unknown_error is TypeError else "option(s)"
        raise unknown_error(
            f"SWM env: unknown {what} {sorted(unknown)}; allowed: {sorted(allowed)}"
        )
    try:
        return TaskConfig(**kwargs)
    except TypeError as e:  # a value of the wrong kind (e.g. a string where a number goes)
        raise ValueError(f"SWM env: {e}") from None
