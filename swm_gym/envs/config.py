"""The env options validated: :class:`TaskConfig` (its fields are declared once, in
swm_gym.envs.task_options), the relations between options, what the task derives from them,
and :func:`task_config`, the env keyword arguments' entry."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from swm_gym.envs.layout import ObsLayout, layout
from swm_gym.envs.options import check_options
from swm_gym.envs.task_options import (
    LATENCY_RULES,
    PLANT_SCALE_KEYS,
    PLANT_SCALE_RANGE,
    RANDOMIZE_DEFAULTS,
    RNG_STREAMS,
    SENSOR_MODELS,
    TaskOptions,
    nyquist,
)
from swm_gym.physics import switching
from swm_gym.physics.dynamics import substeps_for
from swm_gym.physics.params import PRESETS, SWMParams

__all__ = [
    "LATENCY_RULES",
    "RANDOMIZE_DEFAULTS",
    "RNG_STREAMS",
    "SENSOR_MODELS",
    "TaskConfig",
    "task_config",
]


@dataclass(frozen=True)
class TaskConfig(TaskOptions):
    """The env options validated once (each declared in swm_gym.envs.task_options.TaskOptions;
    the env keyword arguments are its fields), and what the task derives from them."""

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
            except (TypeError, ValueError) as e:
                msg = str(e)
                raise ValueError(
                    msg if msg.startswith("control_period:") else f"control_period: {msg}"
                ) from None
            object.__setattr__(self, "params", dataclasses.replace(self.params, timing=timing))
        # the effective period, read back as it is used (None above means the preset's)
        object.__setattr__(self, "control_period", self.params.timing.control_period)
        # each option against its declaration, then the relations between options
        check_options(
            self, skip=("params", "randomize", "plant_scale", "target_deg", "disturbance_freq_hz")
        )
        self._check_relations()

    def _check_relations(self) -> None:
        def req(ok: bool, name: str, msg: str) -> None:
            if not ok:
                raise ValueError(f"{name}: {msg}")

        req(
            self.action_mode != "voltage" or self.coil_dynamics,
            "action_mode",
            "'voltage' needs coil_dynamics=True (the currents follow from the coil model)",
        )
        req(
            not self.params.iron.active or self.coil_dynamics,
            "coil_dynamics",
            f"the iron terms of params {self.params.name!r} (cogging, iron losses) are part "
            "of the coil model: they need coil_dynamics=True",
        )
        if self.observe_currents is None:
            object.__setattr__(self, "observe_currents", self.action_mode == "voltage")
        sym = switching.symmetry(self.params.geometry)
        try:
            dataclasses.replace(self.params.timing, switch_interval=self.switch_interval)
        except ValueError as e:
            msg = str(e)
            raise ValueError(
                msg if msg.startswith("switch_interval:") else f"switch_interval: {msg}"
            ) from None
        half_turn = (self.spin_level * sym.electrical_step) % (2 * math.pi)
        req(
            abs(half_turn - math.pi) > 1e-9,
            "spin_level",
            f"level {self.spin_level} steps the field by 180 electrical degrees per step (rows "
            f"k and k + {self.spin_level} are exact negatives), which defines no direction of "
            f"rotation; use a level in 1..{sym.n_max - 1}",
        )
        req(
            self.target_max_deg < self.workspace_deg,
            "target_max_deg",
            f"must be in [0, workspace_deg={self.workspace_deg})",
        )
        if self.target_deg is not None:
            try:
                t = tuple(float(v) for v in self.target_deg)
            except (TypeError, ValueError):
                t = ()
            req(
                len(t) == 2 and all(math.isfinite(v) and abs(v) < self.workspace_deg for v in t),
                "target_deg",
                f"must be two finite angles inside +-{self.workspace_deg} deg",
            )
            req(self.target_mode == "fixed", "target_deg", "needs target_mode='fixed'")
            object.__setattr__(self, "target_deg", t)
        try:
            flo, fhi = (float(v) for v in self.disturbance_freq_hz)
        except (TypeError, ValueError):
            flo = fhi = math.nan
        req(
            math.isfinite(flo) and math.isfinite(fhi) and 0 < flo <= fhi <= nyquist(self),
            "disturbance_freq_hz",
            "must be (low, high) with 0 < low <= high <= the Nyquist rate of the control period",
        )
        object.__setattr__(self, "disturbance_freq_hz", (flo, fhi))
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
        if self.plant_scale is not None:
            req(isinstance(self.plant_scale, dict), "plant_scale", "must be a dict or None")
            assert isinstance(self.plant_scale, dict)
            unknown = set(self.plant_scale) - set(PLANT_SCALE_KEYS)
            req(
                not unknown,
                "plant_scale",
                f"unknown key(s) {sorted(unknown)}; allowed: {list(PLANT_SCALE_KEYS)}",
            )
            lo, hi = PLANT_SCALE_RANGE
            for k, v in self.plant_scale.items():
                req(
                    isinstance(v, int | float)
                    and not isinstance(v, bool)
                    and math.isfinite(v)
                    and lo <= v <= hi,
                    f"plant_scale.{k}",
                    f"a factor must be a number in [{lo:g}, {hi:g}], got {v!r}",
                )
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

    def plant_factor(self, key: str) -> float:
        """The fixed factor of the true plant's ``key`` (``plant_scale``; 1 when absent)."""
        return float((self.plant_scale or {}).get(key, 1.0))

    @property
    def nominal_noise_sd(self) -> float:
        """The nominal sensor's noise SD [rad] (0 for the privileged sensor)."""
        return 0.0 if self.sensor_model == "privileged" else math.radians(self.sensor_noise_deg)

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
        for the extreme plant of ``plant_scale`` and the randomization)."""
        r = self.randomized or {}
        return substeps_for(
            self.params,
            self.spin_rate_cmd,
            inertia_scale=self.plant_factor("inertia") * (1.0 - r.get("inertia", 0.0)),
            friction_scale=self.plant_factor("friction") * (1.0 + r.get("friction", 0.0)),
            curve_scale=self.plant_factor("curve_scale") * (1.0 + r.get("curve_scale", 0.0)),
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
    TypeError, Python's error for an unknown keyword argument).

    Examples:
        >>> round(task_config({"spin_level": 2}).spin_rate_cmd, 3)  # 375 rpm [rad/s]
        39.27
        >>> task_config({"spinlevel": 2})
        Traceback (most recent call last):
        ...
        ValueError: SWM env: unknown option(s) ['spinlevel']; allowed: [...]
        >>> task_config({"workspace_deg": 95.0})
        Traceback (most recent call last):
        ...
        ValueError: workspace_deg: must be in (0, 90) deg, got 95.0
    """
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
