"""Parameters of the spherical wheel motor, as frozen dataclasses (SI units).

Sources are the paper (Son & Lee, IMECE2007-42347, Tables 2-3) and ``docs/parameters.md``,
which records every departure from the paper and its reason. Derived quantities are
properties, never stored fields. Presets are functions: :func:`paper` and :func:`default`;
variations use :func:`dataclasses.replace`; dicts and YAML go through
:mod:`swm_gym.physics.loader`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from swm_gym.physics.iron import IronParams
from swm_gym.physics.thermal import ThermalParams
from swm_gym.physics.timing import (
    MAX_CONTROL_PERIOD,
    MAX_RAMP_TIME,
    MAX_SUBSTEPS,
    MAX_SWITCH_INTERVAL,
    MIN_CONTROL_PERIOD,
    Timing,
)
from swm_gym.physics.torque_curve import TorqueCurve, calibrated_curve
from swm_gym.physics.validation import require

__all__ = [
    "MAX_CONTROL_PERIOD",
    "MAX_RAMP_TIME",
    "MAX_SUBSTEPS",
    "MAX_SWITCH_INTERVAL",
    "MIN_CONTROL_PERIOD",
    "PRESETS",
    "CoilParams",
    "ElectricalParams",
    "Geometry",
    "RotorParams",
    "SWMParams",
    "Timing",
    "default",
    "paper",
    "physical",
    "physical_v1",
    "physical_v1_table2",
]


@dataclass(frozen=True)
class Geometry:
    """Pole-pair layout (eqs. 1-2, Table 3).

    Attributes:
        m_r: number of rotor PM pole pairs (even; 8 in the paper).
        m_s: number of stator EM pole pairs (10 in the paper).
        phi_r: latitude of the PM magnetization axes above the XY plane [rad] (20 deg).
        phi_s: latitude of the EM axes [rad] (26 deg).
    """

    m_r: int = 8
    m_s: int = 10
    phi_r: float = math.radians(20.0)
    phi_s: float = math.radians(26.0)

    def __post_init__(self) -> None:
        require(isinstance(self.m_r, int) and self.m_r >= 2, "m_r", "must be an int >= 2")
        require(self.m_r % 2 == 0, "m_r", f"must be even (eq. 1), got {self.m_r}")
        require(isinstance(self.m_s, int) and self.m_s >= 2, "m_s", "must be an int >= 2")
        for name in ("phi_r", "phi_s"):
            v = getattr(self, name)
            require(
                math.isfinite(v) and 0.0 <= v < math.pi / 2, name, f"must be in [0, pi/2), got {v}"
            )

    @property
    def delta_r(self) -> float:
        """Azimuth spacing of PM pole pairs, 2*pi/m_r [rad] (eq. 1)."""
        return 2.0 * math.pi / self.m_r

    @property
    def delta_s(self) -> float:
        """Azimuth spacing of EM pole pairs, 2*pi/m_s [rad] (eq. 2)."""
        return 2.0 * math.pi / self.m_s

    @property
    def rotor_axes(self) -> np.ndarray:
        """PM pole-pair axes x_i in the rotor frame, shape (m_r, 3), with polarity (eq. 1)."""
        i = np.arange(self.m_r)
        d = i * self.delta_r
        sign = (-1.0) ** i
        c = math.cos(self.phi_r)
        return sign[:, None] * np.stack(
            [c * np.cos(d), c * np.sin(d), np.full(self.m_r, math.sin(self.phi_r))], axis=1
        )

    @property
    def stator_axes(self) -> np.ndarray:
        """EM pole-pair axes s_j in the stator frame, shape (m_s, 3) (eq. 2)."""
        d = np.arange(self.m_s) * self.delta_s
        c = math.cos(self.phi_s)
        return np.stack(
            [c * np.cos(d), c * np.sin(d), np.full(self.m_s, math.sin(self.phi_s))], axis=1
        )


@dataclass(frozen=True)
class RotorParams:
    """Rigid rotor (Table 3).

    Attributes:
        I_a: moment of inertia about the shaft (rotor z) [kg m^2].
        I_t: transverse moment of inertia (rotor x, y) [kg m^2].
        friction: viscous coefficient c of the bearing, tau = -c * omega_body [N m s/rad],
            on all three body axes unless ``friction_spin`` / ``friction_tilt`` split it.
            See docs/parameters.md for why the paper's "0.3 N m s" cannot be used in SI.
        radius: rotor radius [m] (76.2 mm), used by the torque-curve job and rendering.
        friction_spin: viscous drag on the shaft axis (body z, the spin bearing) [N m s/rad];
            None: ``friction``.
        friction_tilt: viscous damping of the tilt (body x, y) [N m s/rad]; None: ``friction``.
        mass: rotor mass [kg], for the record (the centre is fixed: the dynamics do not use
            it); None where unknown (the paper gives none).
    """

    I_a: float = 6.0576e-5
    I_t: float = 3.8628e-5
    friction: float = 2.0e-2
    radius: float = 0.0762
    friction_spin: float | None = None
    friction_tilt: float | None = None
    mass: float | None = None

    def __post_init__(self) -> None:
        require(
            self.mass is None or (math.isfinite(self.mass) and self.mass > 0),
            "mass",
            f"must be None or finite and > 0, got {self.mass}",
        )
        for name in ("I_a", "I_t", "radius"):
            v = getattr(self, name)
            require(math.isfinite(v) and v > 0, name, f"must be finite and > 0, got {v}")
        for name in ("friction", "friction_spin", "friction_tilt"):
            v = getattr(self, name)
            if v is None and name != "friction":
                continue
            require(
                isinstance(v, int | float) and math.isfinite(v) and v >= 0,
                name,
                f"must be finite and >= 0, got {v}",
            )
        # A rigid body needs I_a <= 2 I_t (triangle inequality of principal moments).
        require(
            self.I_a <= 2.0 * self.I_t,
            "I_a",
            f"violates the triangle inequality I_a <= 2 I_t ({self.I_a} > {2 * self.I_t})",
        )

    @property
    def inertia(self) -> np.ndarray:
        """Principal inertia diag(I_t, I_t, I_a) as a (3,) array [kg m^2]."""
        return np.array([self.I_t, self.I_t, self.I_a])

    @property
    def friction_axes(self) -> np.ndarray:
        """Viscous coefficients on the body axes (c_tilt, c_tilt, c_spin), (3,) [N m s/rad]."""
        ct = self.friction if self.friction_tilt is None else self.friction_tilt
        cs = self.friction if self.friction_spin is None else self.friction_spin
        return np.array([ct, ct, cs], dtype=float)


@dataclass(frozen=True)
class CoilParams:
    """Stator EM pole pairs (Table 2-3).

    Attributes:
        u_sat: current limit |u_j| <= u_sat of each EM pair (two EMs in series) [A].
        u_spin: magnitude |u_m| of the switching (spin) current, eq. 11 [A].
    """

    u_sat: float = 1.0
    u_spin: float = 1.0

    def __post_init__(self) -> None:
        require(
            math.isfinite(self.u_sat) and self.u_sat > 0, "u_sat", f"must be > 0, got {self.u_sat}"
        )
        require(
            math.isfinite(self.u_spin) and 0 < self.u_spin <= self.u_sat,
            "u_spin",
            f"must be in (0, u_sat={self.u_sat}], got {self.u_spin}",
        )


# R, L of an EM pair: swm_gym.physics.coil.coil_rl() of the torque curves' coil with its iron
# core, shipped as numbers (a filament sum; tests/test_electrical.py re-derives them)
PAIR_RESISTANCE = 20.848301483822652
PAIR_INDUCTANCE = 0.036168975972005


@dataclass(frozen=True)
class ElectricalParams:
    """Coil electrical model of one EM pair (two coils in series) and its drive
    (docs/model.md, "Coil electrical dynamics"; used when the env's ``coil_dynamics`` is on).

    L di/dt = V - R i - e with back-EMF e_j = K_j(R) . omega (stator frame; the power
    e_j i_j is the mechanical power of pair j's torque), |V| <= supply_voltage, and an analog
    PI current loop V = L w_c (i_ref - i) + z, dz/dt = R w_c (i_ref - i) + w_c (V - V_cmd)
    (pole-zero cancelling gains: closed loop w_c / (s + w_c); back-calculation anti-windup).

    Attributes:
        resistance: R of the pair [ohm] (default: :func:`swm_gym.physics.coil.coil_rl` of
            the torque curves' coil with its iron core, 20.85 ohm).
        inductance: L of the pair [H] (same source, 36.17 mH).
        supply_voltage: the driver's voltage limit per pair [V] (assumed: a 48 V bus).
        bandwidth_hz: current-loop bandwidth w_c / 2 pi [Hz] (assumed 500 Hz, docs/model.md).
        current_noise: RMS noise of the current sensor [A] (0: exact), held over each
            control period: the current loop regulates the measured current, and the voltage
            mode observes it (docs/model.md §12.7).
    """

    resistance: float = PAIR_RESISTANCE
    inductance: float = PAIR_INDUCTANCE
    supply_voltage: float = 48.0
    bandwidth_hz: float = 500.0
    current_noise: float = 0.0

    def __post_init__(self) -> None:
        require(
            isinstance(self.current_noise, int | float)
            and math.isfinite(self.current_noise)
            and 0 <= self.current_noise <= 1.0,
            "current_noise",
            f"must be in [0, 1] A RMS, got {self.current_noise!r}",
        )
        for name in ("resistance", "inductance", "supply_voltage", "bandwidth_hz"):
            v = getattr(self, name)
            require(
                isinstance(v, int | float) and math.isfinite(v) and v > 0,
                name,
                f"must be finite and > 0, got {v!r}",
            )

    @property
    def omega_c(self) -> float:
        """Current-loop bandwidth [rad/s]."""
        return 2.0 * math.pi * self.bandwidth_hz

    @property
    def fastest_rate(self) -> float:
        """The fastest electrical rate max(w_c, R/L) [1/s] (the substep rule resolves it)."""
        return max(self.omega_c, self.resistance / self.inductance)


@dataclass(frozen=True)
class SWMParams:
    """Everything the physics core needs. Build with :func:`default` or :func:`paper`."""

    geometry: Geometry = field(default_factory=Geometry)
    rotor: RotorParams = field(default_factory=RotorParams)
    coils: CoilParams = field(default_factory=CoilParams)
    curve: TorqueCurve = field(default_factory=calibrated_curve)
    timing: Timing = field(default_factory=Timing)
    name: str = "custom"
    electrical: ElectricalParams = field(default_factory=ElectricalParams)
    iron: IronParams = field(default_factory=IronParams)
    thermal: ThermalParams = field(default_factory=ThermalParams)


def default() -> SWMParams:
    """The default preset: the paper's geometry, inertia and limits; a torque curve calibrated
    to the paper's open-loop results; a viscous friction with which the switching controller
    holds the paper's operating point. Departures from Table 3 are listed in
    docs/parameters.md.

    Examples:
        >>> p = default()
        >>> p.geometry.m_s, p.geometry.m_r, p.coils.u_sat  # EMs, PMs, current limit [A]
        (10, 8, 1.0)
    """
    return SWMParams(rotor=RotorParams(friction=2.0e-2), name="default")


def paper() -> SWMParams:
    """Table 2-3 values as printed, with the friction read as 0.3 N mm s/rad.

    The paper's "0.3 N m s" read in SI would be a spin time constant I_a/c = 0.2 ms and a
    drag of 5.9 N m at 187.5 rpm, far beyond what the coils can deliver, so it cannot be
    meant in SI; read in N mm s it is 3e-4 N m s/rad (docs/parameters.md). The paper does
    not publish f(phi), so this preset uses the calibrated curve too.
    """
    return SWMParams(rotor=RotorParams(friction=3.0e-4), name="paper")


# The physical rotor (docs/rotor_build.md): mass properties of the assumed build (16 NdFeB
# magnets in a 12.7 mm Delrin shell, a steel through-shaft) from physics.mass_properties, and
# the split friction (spin: two 608 ball bearings as a viscous equivalent at 187.5 rpm; tilt:
# a damper on the gimbal axes for damping ratios 0.06-0.15), shipped as numbers; tests re-derive
# them (tests/test_physical.py)
PHYSICAL_MASS = 1.343077848764456
PHYSICAL_I_T = 0.004403726731136782
PHYSICAL_I_A = 0.004311836715604314
PHYSICAL_C_SPIN = 5.3e-5
PHYSICAL_C_TILT = 0.05


def physical() -> SWMParams:
    """A physically consistent plant (docs/model.md, "The physical plant"): the paper's
    geometry and coils, the rotor's inertia and mass from its construction (114x / 71x Table
    3: the shell and shaft dominate, I_a/I_t = 0.98), friction split into a spin-bearing drag
    and a tilt damping, and the first-principles iron-core torque curve (magpylib, peak
    0.99 N m/A at 6.5 deg). The coil model (``electrical``) is the same coil's. With this curve
    every zero-tilt detent of the switching rows has one tilt-unstable axis: the tilt needs
    feedback (SWMPhysical-v0 spins up with the tilt locked)."""
    from swm_gym.physics.torque_curve import load_curve

    return SWMParams(
        rotor=RotorParams(
            I_a=PHYSICAL_I_A,
            I_t=PHYSICAL_I_T,
            friction=PHYSICAL_C_TILT,
            friction_spin=PHYSICAL_C_SPIN,
            friction_tilt=PHYSICAL_C_TILT,
            mass=PHYSICAL_MASS,
        ),
        curve=load_curve("iron_core"),
        name="physical",
    )


def physical_v1(geometry: str = "bore") -> SWMParams:
    """The physical plant's second pass (SWMPhysical-v1, docs/model.md "Iron cores"): the
    rotor of :func:`physical` with the stator's iron cores as a declared geometry ("bore":
    a steel core in the coil's 6.35 mm bore, the default; "winding": the 19.05 mm rod the
    first pass assumed), each with its own torque curve, inductance gain, PM-iron cogging and
    iron-loss drag (solid steel), all from the method of moments (physics.magnetics_iron),
    and the coils' lumped thermal model (physics.thermal: R(T), class F insulation).
    """
    from dataclasses import replace

    from swm_gym.physics.iron import bore_curve, core_inductance_gain
    from swm_gym.physics.magnetics import MagnetAssumptions
    from swm_gym.physics.thermal import coil_thermal_params
    from swm_gym.physics.torque_curve import load_curve

    base = physical()
    curve = bore_curve() if geometry == "bore" else load_curve("iron_core")
    L = PAIR_INDUCTANCE / 3.7 * core_inductance_gain(geometry)
    m = MagnetAssumptions()
    d = m.coil_id if geometry == "bore" else 0.0  # the winding rod is the copper's volume
    core = math.pi * d * d / 4 * m.coil_length
    return replace(
        base,
        curve=curve,
        electrical=replace(base.electrical, inductance=L, current_noise=CURRENT_NOISE),
        iron=IronParams(geometry=geometry),
        thermal=coil_thermal_params(core_volume=core),
        name="physical_v1" if geometry == "bore" else f"physical_v1_{geometry}",
    )


# the current sensor's noise on SWMPhysical-v1 [A RMS]: a Hall or shunt sensor at the loop's
# bandwidth (docs/model.md §12.7)
CURRENT_NOISE = 0.01

# Table 2's current: "Current (2 EM A's in series) 4 Amperes"
TABLE2_CURRENT = 4.0


def physical_v1_table2() -> SWMParams:
    """:func:`physical_v1` driven at Table 2's 4 A (u_sat = u_spin = 4 A): 16x the copper
    loss; its coils pass the class F limit within seconds (the thermal scenario
    ``physical_v1_table2_current``, docs/model.md "Coil heating")."""
    from dataclasses import replace

    p = physical_v1()
    coils = replace(p.coils, u_sat=TABLE2_CURRENT, u_spin=TABLE2_CURRENT)
    return replace(p, coils=coils, name="physical_v1_table2")


# preset name -> builder (YAML's ``preset:`` key, swm_gym.physics.loader; the env's
# ``params`` may name one)
PRESETS = {
    "default": default,
    "paper": paper,
    "physical": physical,
    "physical_v1": physical_v1,
    "physical_v1_winding": lambda: physical_v1("winding"),
    "physical_v1_table2": physical_v1_table2,
}
