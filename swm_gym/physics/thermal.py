"""The coils' lumped thermal model (SWMPhysical-v1; docs/model.md, "Coil heating").

Per EM pair j (two coils in series), one thermal node:

    C dT_j/dt = R(T_j) i_j^2 - (T_j - T_amb) / R_th,     R(T) = R_20 (1 + alpha (T - 20 C))

with copper's temperature coefficient alpha. The right-hand side is linear in T, so over a
control period with a given mean i^2 the update is exact: dT/dt = a + b T,

    T(t + dt) = T_ss + (T - T_ss) exp(b dt),   b = (alpha R_20 i^2 - 1/R_th) / C,
    T_ss = -a / b,   a = (R_20 (1 - 20 alpha) i^2 + T_amb / R_th) / C

(b >= 0 is thermal runaway: alpha R_20 i^2 R_th >= 1). The period's mean i^2 is the mean of
its first and last values (the thermal time constant is minutes, the period a millisecond).
The coil model (physics.electrical) uses R(T_j) as each pair's resistance; the driver's
current loop keeps its gains designed for R_20. :func:`coil_thermal_params` derives C and
R_th from the coil's build (docs/model.md). The env reports the hottest pair's rise
(``info["coil_temperature_rise_k"]``) and terminates with ``over_temperature`` when a pair
passes ``limit_c`` (the insulation class).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["CU_ALPHA", "ThermalParams", "coil_thermal_params", "thermal_step"]

CU_ALPHA = 3.93e-3  # [1/K] copper's resistance coefficient at 20 C
CU_HEAT = 385.0  # [J/(kg K)] copper's specific heat
CU_DENSITY = 8960.0  # [kg/m^3]
FE_HEAT = 490.0  # [J/(kg K)] steel
FE_DENSITY = 7850.0
CONVECTION = 15.0  # [W/(m^2 K)] natural convection and radiation from the coil's surface


@dataclass(frozen=True)
class ThermalParams:
    """One thermal node per EM pair (module doc).

    Attributes:
        enabled: integrate the coil temperatures (off in v0 and the paper's plant).
        capacity: heat capacity of a pair [J/K].
        resistance: thermal resistance from a pair to the ambient [K/W].
        ambient_c: the ambient (and the episode's start) [C].
        limit_c: the insulation limit [C] (class F: 155 C).
        alpha: the resistance's temperature coefficient [1/K] (copper).
    """

    enabled: bool = False
    capacity: float = 20.0
    resistance: float = 20.0
    ambient_c: float = 25.0
    limit_c: float = 155.0
    alpha: float = CU_ALPHA

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise ValueError("thermal.enabled: must be a bool")
        for name in ("capacity", "resistance", "alpha"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"thermal.{name}: must be finite and > 0, got {v!r}")
        if not (math.isfinite(self.ambient_c) and -50 <= self.ambient_c < self.limit_c):
            raise ValueError(
                f"thermal.ambient_c: must be in [-50, limit_c={self.limit_c}) C, got "
                f"{self.ambient_c!r}"
            )
        if not (math.isfinite(self.limit_c) and self.limit_c <= 400):
            raise ValueError(f"thermal.limit_c: must be finite and <= 400 C, got {self.limit_c}")

    @property
    def time_constant(self) -> float:
        """R_th C [s] (at zero current)."""
        return self.capacity * self.resistance


def coil_thermal_params(core_volume: float = 0.0, **kw) -> ThermalParams:
    """The thermal node of a pair of the torque curves' coils (physics.coil): the copper's
    heat capacity (and a steel core of ``core_volume`` [m^3] per coil), and convection from
    each coil's outer surface (cylinder and both ends) at CONVECTION; ``kw`` overrides."""
    from swm_gym.physics.coil import coil_rl
    from swm_gym.physics.magnetics import MagnetAssumptions

    m = MagnetAssumptions()
    rl = coil_rl()
    cu = rl.wire_length * math.pi * rl.wire_diameter**2 / 4 * CU_DENSITY
    C_coil = cu * CU_HEAT + core_volume * FE_DENSITY * FE_HEAT
    area = math.pi * m.coil_od * m.coil_length + 2 * math.pi / 4 * (m.coil_od**2 - m.coil_id**2)
    R_coil = 1.0 / (CONVECTION * area)
    # a pair: two coils in series, heated alike: twice the capacity, half the resistance
    base = {"enabled": True, "capacity": 2 * C_coil, "resistance": R_coil / 2}
    return ThermalParams(**{**base, **kw})


def thermal_step(T, i2, r20: float, tp: ThermalParams, dt: float):
    """The exact update of the pair temperatures T [C] over ``dt`` at mean squared currents
    ``i2`` [A^2] (any shapes that broadcast); ``r20`` the pair's resistance at 20 C."""
    T = np.asarray(T, dtype=float)
    i2 = np.asarray(i2, dtype=float)
    C, Rth = tp.capacity, tp.resistance
    a = (r20 * (1.0 - 20.0 * tp.alpha) * i2 + tp.ambient_c / Rth) / C
    b = (tp.alpha * r20 * i2 - 1.0 / Rth) / C
    # b != 0 always here: b = 0 only at the runaway threshold exactly; expm1 keeps it exact
    # near it (T + (a + b T) (e^{b dt} - 1) / b)
    return T + (a + b * T) * np.expm1(b * dt) / b
