"""Control and integration timing of the SWM (a frozen dataclass, SI units), and its bounds.

Part of the parameters (swm_gym.physics.params.SWMParams.timing; re-exported there).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from swm_gym.physics.validation import require

__all__ = [
    "MAX_CONTROL_PERIOD",
    "MAX_RAMP_TIME",
    "MAX_SUBSTEPS",
    "MAX_SWITCH_INTERVAL",
    "MIN_CONTROL_PERIOD",
    "Timing",
]


# bounds of the timing (docs/reliability.md): a 10 us control period is 10x finer than the
# finest the paper's study needs (0.1 ms); more than MAX_SUBSTEPS RK4 substeps per period, a
# ramp beyond a minute or a step interval beyond a second are no physical setting of this motor
MIN_CONTROL_PERIOD = 1e-5
MAX_CONTROL_PERIOD = 0.1
MAX_SUBSTEPS = 1024
MAX_RAMP_TIME = 60.0
MAX_SWITCH_INTERVAL = 1.0


@dataclass(frozen=True)
class Timing:
    """Control and integration timing.

    Attributes:
        control_period: zero-order-hold period of the currents [s] (1 ms).
        substep: largest RK4 substep at rest [s]; must divide ``control_period``.
        max_spin_angle_per_substep: the substep rule also keeps the spin angle travelled in
            one substep below this [rad], so that the pole passing is resolved at high spin
            (docs/model.md, "Integration").
        switch_interval: switching interval Delta t_s of eq. 11 [s]; a multiple of
            ``control_period``.
        ramp_time: duration of the start-up ramp of the step rate [s] (0 disables it).
    """

    control_period: float = 1.0e-3
    substep: float = 2.5e-4
    max_spin_angle_per_substep: float = math.radians(2.5)
    switch_interval: float = 8.0e-3
    ramp_time: float = 1.0

    def __post_init__(self) -> None:
        for name in ("control_period", "substep", "max_spin_angle_per_substep", "switch_interval"):
            v = getattr(self, name)
            require(math.isfinite(v) and v > 0, name, f"must be finite and > 0, got {v}")
        # bounds that keep a run finite in time and memory (docs/reliability.md)
        require(
            MIN_CONTROL_PERIOD <= self.control_period <= MAX_CONTROL_PERIOD,
            "control_period",
            f"must be in [{MIN_CONTROL_PERIOD}, {MAX_CONTROL_PERIOD}] s, got {self.control_period}",
        )
        require(
            self.control_period / self.substep <= MAX_SUBSTEPS,
            "substep",
            f"{self.substep} s gives more than {MAX_SUBSTEPS} RK4 substeps per control period",
        )
        require(
            math.isfinite(self.ramp_time) and 0 <= self.ramp_time <= MAX_RAMP_TIME,
            "ramp_time",
            f"must be in [0, {MAX_RAMP_TIME}] s, got {self.ramp_time}",
        )
        require(
            self.switch_interval <= MAX_SWITCH_INTERVAL,
            "switch_interval",
            f"must be <= {MAX_SWITCH_INTERVAL} s, got {self.switch_interval}",
        )
        require(
            self.substep <= self.control_period,
            "substep",
            f"{self.substep} exceeds control_period {self.control_period}",
        )
        require(
            _is_multiple(self.control_period, self.substep),
            "substep",
            f"{self.substep} does not divide control_period {self.control_period}",
        )
        require(
            _is_multiple(self.switch_interval, self.control_period),
            "switch_interval",
            f"{self.switch_interval} is not a multiple of control_period {self.control_period}",
        )
        require(
            _is_multiple(self.ramp_time / 2, self.control_period),
            "ramp_time",
            f"half of it ({self.ramp_time / 2}) must be a multiple of control_period "
            f"{self.control_period}, so that steady steps fall on control ticks",
        )

    @property
    def steps_per_switch(self) -> int:
        """Control periods per switching interval."""
        return round(self.switch_interval / self.control_period)

    def substeps(self, spin_rate: float) -> int:
        """Number of RK4 substeps per control period for a spin rate [rad/s].

        The substep is the largest divisor of ``control_period`` that is at most
        ``substep`` and at most ``max_spin_angle_per_substep / |spin_rate|``.
        """
        base = round(self.control_period / self.substep)
        w = abs(float(spin_rate))
        if w == 0.0:
            return base
        need = math.ceil(self.control_period * w / self.max_spin_angle_per_substep)
        return max(base, base * math.ceil(need / base))


def _is_multiple(a: float, b: float) -> bool:
    k = a / b
    return abs(k - round(k)) < 1e-9 * max(1.0, k)
