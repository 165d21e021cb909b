"""The declared observation and info layout of SWM-v0: the one place that says what each entry
is (name, unit, bound, typical scale, meaning).

Everything else is derived from it: the compiled kernel's gather indices (``OBS_SOURCES``), the
observation spaces (``high``), the controllers' unpacking (``ObsLayout.index``), the agents'
fixed observation scaling (``scale``), the info dict (``INFO_FIELDS``) and the tables in
docs/envs.md (:func:`markdown_table`; a test checks the docs against it).

The kernel computes a vector of named *signals* per env (``SIGNALS``: the true Euler state, the
target, the measured angles, the switching field) and an observation mode is a list of signals,
each clipped to its bound. Adding an observation entry that uses an existing signal is one line
here; a new signal is one more line here and its formula in ``layout_nb.observe_one`` (and in
:func:`signals`, the numpy reference the kernel is tested against).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from swm_gym.envs.reward import Termination

__all__ = [
    "INFO_FIELDS",
    "OBSERVATION_MODES",
    "SIGNALS",
    "TERMINATION_NAMES",
    "Field",
    "InfoField",
    "ObsLayout",
    "layout",
    "markdown_table",
    "observe",
    "signals",
]


@dataclass(frozen=True)
class Field:
    """One observation entry (or kernel signal).

    Attributes:
        name: identifier (also the signal it reads).
        unit: SI unit ("-" for dimensionless).
        bound: the entry is clipped to +-bound; the observation space's high.
        scale: typical magnitude, the agents' fixed observation scaling.
        doc: what it is.
    """

    name: str
    unit: str
    bound: float
    scale: float
    doc: str


_HALF_PI = math.pi / 2
# Every quantity the kernel can observe, in the order of its signal vector.
SIGNALS: tuple[Field, ...] = (
    Field("alpha", "rad", math.pi, 0.1, "tilt angle alpha (XYZ Euler, about stator X)"),
    Field("beta", "rad", _HALF_PI, 0.1, "tilt angle beta (XYZ Euler, about the once-rotated Y)"),
    Field("alpha_dot", "rad/s", 100.0, 5.0, "tilt rate d alpha/dt (clipped)"),
    Field("beta_dot", "rad/s", 100.0, 5.0, "tilt rate d beta/dt (clipped)"),
    Field("spin_rate", "rad/s", 1000.0, 20.0, "spin rate d gamma/dt"),
    Field("sin_gamma", "-", 1.0, 1.0, "sin of the spin angle gamma"),
    Field("cos_gamma", "-", 1.0, 1.0, "cos of the spin angle gamma"),
    Field("alpha_target", "rad", _HALF_PI, 0.1, "target alpha_d"),
    Field("beta_target", "rad", _HALF_PI, 0.1, "target beta_d"),
    Field("alpha_error", "rad", 2 * math.pi, 0.1, "alpha - alpha_d"),
    Field("beta_error", "rad", 2 * math.pi, 0.1, "beta - beta_d"),
    Field("sin_field", "-", 1.0, 1.0, "sin theta, theta the next period's switching row angle"),
    Field("cos_field", "-", 1.0, 1.0, "cos theta of the switching field"),
    Field("alpha_meas", "rad", math.pi, 0.1, "measured alpha (Gaussian sensor noise)"),
    Field("beta_meas", "rad", _HALF_PI, 0.1, "measured beta"),
    Field("sin_gamma_meas", "-", 1.0, 1.0, "sin of the measured spin angle"),
    Field("cos_gamma_meas", "-", 1.0, 1.0, "cos of the measured spin angle"),
    Field("alpha_meas_error", "rad", 2 * math.pi, 0.1, "alpha_meas - alpha_d"),
    Field("beta_meas_error", "rad", 2 * math.pi, 0.1, "beta_meas - beta_d"),
)
SIGNAL_INDEX = MappingProxyType({f.name: i for i, f in enumerate(SIGNALS)})

# observation mode -> the signals it shows, in order
OBSERVATION_MODES = MappingProxyType(
    {
        "full": (
            "alpha",
            "beta",
            "alpha_dot",
            "beta_dot",
            "spin_rate",
            "sin_gamma",
            "cos_gamma",
            "alpha_target",
            "beta_target",
            "alpha_error",
            "beta_error",
            "sin_field",
            "cos_field",
        ),
        # the paper's Hall-sensor assembly: measured angles only, no rates
        "orientation": (
            "alpha_meas",
            "beta_meas",
            "sin_gamma_meas",
            "cos_gamma_meas",
            "alpha_target",
            "beta_target",
            "alpha_meas_error",
            "beta_meas_error",
            "sin_field",
            "cos_field",
        ),
    }
)


@dataclass(frozen=True)
class ObsLayout:
    """The observation of one mode: its fields and the arrays derived from them."""

    mode: str
    fields: tuple[Field, ...]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.fields)

    @property
    def dim(self) -> int:
        return len(self.fields)

    @property
    def high(self) -> np.ndarray:
        """Bounds (dim,) float64: the observation space is Box(-high, high)."""
        return np.array([f.bound for f in self.fields])

    @property
    def scale(self) -> np.ndarray:
        """Typical magnitudes (dim,) float64 (agents' fixed observation scaling)."""
        return np.array([f.scale for f in self.fields])

    @property
    def sources(self) -> np.ndarray:
        """Signal index of each signal entry (n_signals,) int64: what the kernel gathers (the
        coil-current entries that may follow are written from the coil state)."""
        return np.array([SIGNAL_INDEX[n] for n in self.names if n in SIGNAL_INDEX], dtype=np.int64)

    @property
    def n_currents(self) -> int:
        """Number of ``coil_current_j`` entries at the end (0 unless the currents are observed)."""
        return sum(1 for n in self.names if n.startswith("coil_current_"))

    def index(self, name: str) -> int:
        """Position of entry ``name``; ValueError naming the mode's entries if absent."""
        try:
            return self.names.index(name)
        except ValueError:
            raise ValueError(
                f"observation_mode={self.mode!r} has no entry {name!r}; entries: {self.names}"
            ) from None

    def has(self, name: str) -> bool:
        return name in self.names


# the coil currents, appended to a mode's entries when observed (TaskConfig.observe_currents)
COIL_CURRENT_BOUND = 10.0  # [A] clip bound (the drives stay within V_s / R = 2.3 A)


def coil_current_field(j: int) -> Field:
    return Field(
        f"coil_current_{j}",
        "A",
        COIL_CURRENT_BOUND,
        1.0,
        f"current of EM pair {j + 1} (coil model)",
    )


def layout(mode: str, coil_currents: int = 0) -> ObsLayout:
    """The layout of observation mode ``mode`` ("full" or "orientation"), followed by
    ``coil_currents`` coil-current entries (``coil_current_0`` ...; 0 for none)."""
    if mode not in OBSERVATION_MODES:
        raise ValueError(
            f"observation_mode: must be one of {sorted(OBSERVATION_MODES)}, got {mode!r}"
        )
    base = tuple(SIGNALS[SIGNAL_INDEX[n]] for n in OBSERVATION_MODES[mode])
    return ObsLayout(mode, base + tuple(coil_current_field(j) for j in range(coil_currents)))


def signals(
    euler: np.ndarray,
    target: np.ndarray,
    noise: np.ndarray,
    field: np.ndarray,
    encoder_resolution: float = 0.0,
) -> np.ndarray:
    """The signal vector (B, len(SIGNALS)) in numpy (the reference of the kernel's).

    Args:
        euler: (B, 6) alpha, beta, gamma [rad] and their rates [rad/s].
        target: (B, 2) alpha_d, beta_d [rad].
        noise: (B, 3) sensor noise of alpha, beta, gamma [rad].
        field: (B,) electrical angle of the next period's switching row [rad].
        encoder_resolution: the measured angles read the nearest multiple of it [rad]
            (0: exact).
    """
    e = np.asarray(euler, dtype=float)
    m = e[:, :3] + noise
    if encoder_resolution > 0:
        m = encoder_resolution * np.floor(m / encoder_resolution + 0.5)
    cols = {
        "alpha": e[:, 0],
        "beta": e[:, 1],
        "alpha_dot": e[:, 3],
        "beta_dot": e[:, 4],
        "spin_rate": e[:, 5],
        "sin_gamma": np.sin(e[:, 2]),
        "cos_gamma": np.cos(e[:, 2]),
        "alpha_target": target[:, 0],
        "beta_target": target[:, 1],
        "alpha_error": e[:, 0] - target[:, 0],
        "beta_error": e[:, 1] - target[:, 1],
        "sin_field": np.sin(field),
        "cos_field": np.cos(field),
        "alpha_meas": m[:, 0],
        "beta_meas": m[:, 1],
        "sin_gamma_meas": np.sin(m[:, 2]),
        "cos_gamma_meas": np.cos(m[:, 2]),
        "alpha_meas_error": m[:, 0] - target[:, 0],
        "beta_meas_error": m[:, 1] - target[:, 1],
    }
    return np.stack([cols[f.name] for f in SIGNALS], axis=1)


def observe(
    mode: str,
    euler: np.ndarray,
    target: np.ndarray,
    noise: np.ndarray,
    field: np.ndarray,
    encoder_resolution: float = 0.0,
    coil_currents: np.ndarray | None = None,
) -> np.ndarray:
    """Observations (B, dim) float64 of mode ``mode`` from the state (arguments as
    :func:`signals`; ``coil_currents`` (B, m_s) appended when given), clipped to the bounds:
    what the kernel returns (before float32)."""
    m = 0 if coil_currents is None else np.shape(coil_currents)[1]
    lay = layout(mode, m)
    s = signals(euler, target, noise, field, encoder_resolution)[:, lay.sources]
    if coil_currents is not None:
        s = np.concatenate([s, np.asarray(coil_currents, dtype=float)], axis=1)
    return np.clip(s, -lay.high, lay.high)


# termination codes (info["termination"], an int in the single env, an int array in the vector
# env): 0 running, then the reasons an episode terminates
TERMINATION_NAMES: tuple[str, ...] = tuple(
    "" if t == Termination.NONE else t.name.lower() for t in Termination
)


@dataclass(frozen=True)
class InfoField:
    """One ``info`` key: the kernel output array it reads, its unit and meaning.

    ``shape`` is "scalar" (per env) or the name of a per-env vector length ("m_s", "3").
    ``privileged`` keys are for analysis only: policies must not read them.
    """

    key: str
    unit: str
    doc: str
    dtype: str = "float"
    shape: str = "scalar"
    privileged: bool = False


INFO_FIELDS: tuple[InfoField, ...] = (
    InfoField("tilt_error_deg", "deg", "inclination error |(alpha - alpha_d, beta - beta_d)|"),
    InfoField("spin_rate", "rad/s", "spin rate d gamma/dt"),
    InfoField("spin_rate_cmd", "rad/s", "the drive's commanded spin rate (its start-up ramp)"),
    InfoField("sync_lag", "rad", "spin angle minus the commanded spin angle"),
    InfoField("reward_tracking", "-", "tracking term 1/(1 + (e/error_scale)^2)"),
    InfoField("reward_effort", "-", "effort term -effort_weight mean(a^2)"),
    InfoField("action_clipped", "-", "action components clipped to [-1, 1]", dtype="int"),
    InfoField(
        "currents",
        "A",
        "the ten coil-pair currents (the coil model's at the period's end with coil_dynamics)",
        shape="m_s",
    ),
    InfoField(
        "inclination_current_a",
        "A",
        "RMS over the pairs of the inclination share u - u_spin (effort beyond the spin law)",
    ),
    InfoField(
        "saturated_fraction", "-", "fraction of coil pairs commanded at +-u_sat (+-V_s: voltage)"
    ),
    InfoField(
        "privileged_external_torque",
        "N m",
        "the external torque applied (stator frame)",
        shape="3",
        privileged=True,
    ),
    InfoField("termination", "-", "termination code (TERMINATION_NAMES)", dtype="int"),
    InfoField(
        "coil_temperature_rise_k",
        "K",
        "the hottest coil pair above the ambient (the thermal model of SWMPhysical-v1; 0 without)",
    ),
)


def markdown_table(mode: str) -> str:
    """The observation table of ``mode`` as docs/envs.md shows it."""
    lines = ["| i | name | unit | bound | meaning |", "|---|---|---|---|---|"]
    for i, f in enumerate(layout(mode).fields):
        lines.append(f"| {i} | {f.name} | {f.unit} | {_fmt_bound(f.bound)} | {f.doc} |")
    return "\n".join(lines)


def info_markdown_table() -> str:
    """The info keys as docs/envs.md shows them."""
    lines = ["| key | unit | meaning |", "|---|---|---|"]
    for f in INFO_FIELDS:
        doc = f.doc + (" (privileged: analysis only)" if f.privileged else "")
        lines.append(f"| {f.key} | {f.unit} | {doc} |")
    return "\n".join(lines)


def _fmt_bound(b: float) -> str:
    for k, s in ((math.pi, "pi"), (math.pi / 2, "pi/2"), (2 * math.pi, "2 pi")):
        if b == k:
            return f"+-{s}"
    return f"+-{b:g}"
