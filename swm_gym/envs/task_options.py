"""The env options, declared once: :class:`TaskOptions` holds one field per option (type,
unit, default, allowed range, meaning; swm_gym.envs.options) and the vocabularies of their
choices. swm_gym.envs.config.TaskConfig adds the validation and what the task derives."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from swm_gym.envs.disturbances import KINDS
from swm_gym.envs.options import option
from swm_gym.physics import switching
from swm_gym.physics.params import PRESETS, SWMParams, default
from swm_gym.physics.torque import ALLOCATORS

__all__ = [
    "FIDELITIES",
    "LATENCY_RULES",
    "MAX_DELAY",
    "MAX_HORIZON_STEPS",
    "PLANT_SCALE_KEYS",
    "PLANT_SCALE_RANGE",
    "RANDOMIZE_DEFAULTS",
    "RNG_STREAMS",
    "SENSOR_MODELS",
    "SPIN_UP_MODES",
    "TaskOptions",
    "nyquist",
]

RANDOMIZE_DEFAULTS = {"inertia": 0.1, "friction": 0.3, "curve_scale": 0.1, "sensor_noise": 0.5}
# a fixed plant error (the stress suite's corners, the margins' bisection): the true plant's
# inertia, friction and torque curve times these factors, the nominal model unchanged
PLANT_SCALE_KEYS = ("inertia", "friction", "curve_scale")
PLANT_SCALE_RANGE = (0.1, 10.0)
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


def _n_max(c: Any) -> float:
    return switching.symmetry(c.params.geometry).n_max


def nyquist(c: Any) -> float:
    return 0.5 / c.params.timing.control_period


_CHOICE, _BOOL = "-", (False, True)


@dataclass(frozen=True)
class TaskOptions:
    """The env options, each declared once (swm_gym.envs.options: type, unit, default, range,
    meaning): the fields of :class:`swm_gym.envs.config.TaskConfig`, which validates them. The
    table is generated into SWMEnv's docstring and docs/envs.md, "Options"."""

    params: SWMParams = option(
        unit="-",
        doc="the plant: an SWMParams or a preset name (`params.PRESETS`); the nominal model is "
        "the true plant unless `randomize`",
        free=True,
        range_doc="an SWMParams, or a preset name: " + ", ".join(f'`"{k}"`' for k in PRESETS),
        default_doc='`"default"` (`params.default()`)',
        default_factory=default,
    )
    action_mode: str = option(
        "torque",
        unit=_CHOICE,
        doc="what an action is: the inclination torque, the inclination currents of the "
        "independent pairs, or the coil voltages (needs `coil_dynamics`); docs/envs.md, Actions",
        choices=("torque", "current", "voltage"),
    )
    observation_mode: str = option(
        "full",
        unit=_CHOICE,
        doc="the full state, or the measured angles only (the paper's Hall sensors)",
        choices=("full", "orientation"),
    )
    spin_level: int = option(
        1,
        unit=_CHOICE,
        doc="the switching law's level n: n rows per switching interval",
        low=1,
        high=_n_max,
        range_doc="1 .. n_max, except a level that steps the field by 180 deg (1 .. 4 for the "
        "presets' geometry)",
    )
    switch_interval: float = option(
        8e-3,
        unit="s",
        doc="the switching interval dt_s; the spin rate is n psi_min / dt_s (187.5 rpm at the "
        "defaults)",
        low=0.0,
        low_open=True,
        range_doc="> 0, a multiple of the control period",
    )
    horizon_steps: int = option(
        2000,
        unit="control periods",
        doc="the disturbance timeline's length (it repeats after it); not the episode length "
        "(`max_episode_steps`)",
        low=1,
        high=MAX_HORIZON_STEPS,
    )
    target_max_deg: float = option(
        5.0,
        unit="deg",
        doc="the random target's bound: alpha_d, beta_d uniform in +-target_max_deg",
        low=0.0,
        range_doc="[0, workspace_deg)",
    )
    target_mode: str = option(
        "fixed",
        unit=_CHOICE,
        doc="a fixed target, or a moving one (sinusoids: SWMTrack)",
        choices=("fixed", "moving"),
    )
    disturbance: str | None = option(
        "mixed",
        unit=_CHOICE,
        doc="the external torque's kind (docs/envs.md, Disturbances); `mixed`: one kind per "
        "episode at random; None: none",
        choices=(*KINDS, "mixed"),
        nullable=True,
    )
    disturbance_max: float = option(
        0.05, unit="N m", doc="the external torque's bound (in norm)", low=0.0
    )
    disturbance_axes: str = option(
        "xy",
        unit=_CHOICE,
        doc="the torque's axis: in the stator XY plane (the inclination axes) or any",
        choices=("xy", "xyz"),
    )
    randomize: dict | bool | None = option(
        None,
        unit="-",
        doc="domain randomization per episode: each factor uniform in 1 +- range; True: "
        f"the default ranges {RANDOMIZE_DEFAULTS}",
        free=True,
        range_doc="None, a bool, or a dict of relative ranges in [0, 1) with keys "
        + ", ".join(RANDOMIZE_DEFAULTS),
    )
    plant_scale: dict | None = option(
        None,
        unit="-",
        doc="a fixed plant error: the true plant's factors (the nominal model stays), before "
        "`randomize`'s draws",
        free=True,
        nullable=True,
        range_doc="None or a dict of factors in [0.1, 10] with keys " + ", ".join(PLANT_SCALE_KEYS),
    )
    sensor_noise_deg: float = option(
        0.01, unit="deg", doc="Gaussian noise of the measured angles (seeded per env)", low=0.0
    )
    torque_scale: float = option(
        5.0,
        unit="N m",
        doc="the inclination torque of a unit torque action (holding 5 deg needs up to ~3 N m)",
        low=0.0,
        low_open=True,
    )
    error_scale_deg: float = option(
        0.5,
        unit="deg",
        doc="the reward's error scale: the tracking term is 1/2 at this error (envs.reward)",
        low=0.0,
        low_open=True,
    )
    effort_weight: float = option(
        0.05, unit="-", doc="the reward's effort weight: -weight mean(a^2)", low=0.0
    )
    init_tilt_deg: float = option(
        0.2, unit="deg", doc="the start's random tilt: uniform in +- this about X and Y", low=0.0
    )
    workspace_deg: float = option(
        20.0,
        unit="deg",
        doc="the tilt bound: an episode terminates beyond it (the paper's workspace)",
        low=0.0,
        high=90.0,
        low_open=True,
        high_open=True,
    )
    control_period: float | None = option(
        None,
        unit="s",
        doc="the control period; None: the preset's (1 ms). Read back, it is the one in use",
        low=0.0,
        low_open=True,
        nullable=True,
        range_doc="[1e-5, 0.1] s (physics.params.Timing; the RK4 substep must divide it, and a "
        "period below the 0.25 ms substep becomes the substep), or None",
    )
    target_deg: tuple[float, float] | None = option(
        None,
        unit="deg",
        doc="a fixed target (alpha_d, beta_d) instead of the random one (target_mode fixed)",
        free=True,
        nullable=True,
        range_doc="two finite angles inside +-workspace_deg, or None",
    )
    disturbance_freq_hz: tuple[float, float] = option(
        (0.5, 20.0),
        unit="Hz",
        doc="the sinusoid kind's frequency range (log-uniform)",
        free=True,
        range_doc="(low, high), 0 < low <= high <= the Nyquist rate",
    )
    privileged_allocation: bool = option(
        False,
        unit="-",
        doc="with a sensed observation, the driver allocates at the true pose (else at the "
        "sensed one, as a real driver does)",
        choices=_BOOL,
    )
    coil_dynamics: bool = option(
        False,
        unit="-",
        doc="integrate the coil model of params.electrical (R, L, back-EMF, supply, current "
        "loop); False: ideal currents",
        choices=_BOOL,
    )
    actuation_delay: float = option(
        0.0,
        unit="control periods",
        doc="between an action and its effect, may be fractional (docs/envs.md, Latency)",
        low=0.0,
        high=MAX_DELAY,
    )
    sensing_delay: int = option(
        0,
        unit="control periods",
        doc="the observation is the one of this many periods ago",
        low=0,
        high=MAX_DELAY,
    )
    encoder_resolution_deg: float = option(
        0.0,
        unit="deg",
        doc="the measured angles read the nearest multiple of it, after the noise (0: exact)",
        low=0.0,
        high=10.0,
    )
    observe_currents: bool | None = option(
        None,
        unit="-",
        doc="append the ten coil currents to the observation",
        choices=_BOOL,
        nullable=True,
        default_doc="`None`: True in the voltage mode",
    )
    spin_up: str = option(
        "free",
        unit=_CHOICE,
        doc="the warm start's spin-up: free, or with the tilt held at zero (for plants whose "
        "detents are tilt-unstable)",
        choices=SPIN_UP_MODES,
    )
    allocator: str = option(
        "exact",
        unit=_CHOICE,
        doc="the torque mode's allocation: the exact bounded one, or 0.1's redistributed inverse",
        choices=ALLOCATORS,
    )
    fidelity: str = option(
        "default",
        unit=_CHOICE,
        doc="`fast`: half the RK4 substeps, opt-in (its error: docs/model.md section 8)",
        choices=FIDELITIES,
    )
    sensor_model: str = option(
        "orientation_only",
        unit=_CHOICE,
        doc="what is measured: the orientation mode only (v0), every observation (v1), or "
        "nothing (privileged: debugging; the suites refuse it)",
        choices=SENSOR_MODELS,
        default_doc='`"orientation_only"` (`"measured"` in v1)',
    )
    rate_filter_hz: float = option(
        200.0,
        unit="Hz",
        doc="the measured rates' first-order low-pass cutoff",
        low=0.0,
        high=nyquist,
        low_open=True,
        range_doc="(0, the Nyquist rate of the control period]",
    )
    rng_streams: str = option(
        "shared",
        unit=_CHOICE,
        doc="one random stream for every draw (v0), or one per purpose spawned from the seed (v1)",
        choices=RNG_STREAMS,
        default_doc='`"shared"` (`"independent"` in v1)',
    )
    latency_rule: str = option(
        "whole_command",
        unit=_CHOICE,
        doc="what actuation_delay delays: the whole command (v0), or the inclination command "
        "only (v1)",
        choices=LATENCY_RULES,
        default_doc='`"whole_command"` (`"inclination_only"` in v1)',
    )
