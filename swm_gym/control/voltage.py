"""The classical reference of the voltage action mode: a digital current loop that drives the
switching law's spin currents (docs/controllers.md, "Voltage mode").

In ``action_mode="voltage"`` the policy commands the terminal voltage of every EM pair and the
currents follow the coil model (L di/dt = V - R i - e, back-EMF e). :class:`SpinDrive` does what
the env's own drive does in the other modes, in discrete time at the control rate: a PI current
controller per pair on the observed coil currents, with the resistive feed-forward R i_ref, the
reference being the switching row of the next period (the observed field angle). Gains from the
zero-order-hold model of the coil, i+ = a i + b (V - e), a = exp(-R dt / L), b = (1 - a) / R:
the proportional gain places the loop's pole at ``pole`` (Kp = (a - pole) / b; 0: deadbeat) and
an optional integral (rejecting the back-EMF) has the gain ``integral`` Kp per period;
anti-windup clamps the integrator to the supply. Defaults: deadbeat, no integral. On
SWMPhysical-v0 (4 episodes, clean, zero target; docs/controllers.md) the integral made the
current error slower and excited the marginal tilt mode (tilt RMS 0.02 deg at (0, 0), 0.11 at
(0, 0.1), 1.4 at (0.2, 0.3)). It commands no inclination: the baseline an agent in voltage
mode must improve on (it holds the spin; the tilt is left to the plant). ``backend="compiled"``
(default) runs the act in one compiled call (control.voltage_nb.SpinDriveKernel);
``backend="numpy"`` is the reference.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from swm_gym.control.context import (
    ControllerContext,
    check_backend,
    require_modes,
    spin_row_currents,
)
from swm_gym.control.voltage_nb import SpinDriveKernel
from swm_gym.envs.layout import layout

__all__ = ["SpinDrive"]


@dataclass(frozen=True)
class SpinDrive:
    """Digital PI current loop on the spin currents, voltage actions (see the module doc)."""

    ctx: ControllerContext
    name: str = "spin-drive-voltage"
    pole: float = 0.0
    integral: float = 0.0
    backend: str = "compiled"
    num_threads: int | str | None = None
    _kernel: Any = dataclasses.field(default=None, init=False, repr=False, compare=False)
    # voltage actions need the coil model on (SWMPhysical-v0, or coil_dynamics=True)
    env_overrides: ClassVar[dict] = {"action_mode": "voltage"}

    def __post_init__(self) -> None:
        require_modes(self.ctx, "voltage", None)
        if not (0.0 <= self.pole < 1.0 and 0.0 <= self.integral < 1.0):
            raise ValueError("SpinDrive: pole and integral must be in [0, 1)")
        if check_backend(self.backend) == "compiled":
            object.__setattr__(self, "_kernel", SpinDriveKernel(self, self.num_threads))

    @property
    def gains(self) -> tuple[float, float]:
        """(Kp [V/A], Ki [V/A per period])."""
        ep = self.ctx.params.electrical
        a = math.exp(-ep.resistance * self.ctx.dt / ep.inductance)
        b = (1.0 - a) / ep.resistance
        kp = max(a - self.pole, 0.0) / b
        return kp, self.integral * kp

    def init_state(self, num_envs: int) -> np.ndarray:
        return np.zeros((num_envs, self.ctx.params.geometry.m_s))

    def restart(self, state: np.ndarray, idx: np.ndarray) -> np.ndarray:
        state = state.copy()
        state[idx] = 0.0
        return state

    def with_context(self, ctx: ControllerContext) -> SpinDrive:
        return dataclasses.replace(self, ctx=ctx)

    def act(self, obs: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        o = np.atleast_2d(np.asarray(obs, dtype=float))
        m = self.ctx.params.geometry.m_s
        lay = layout(self.ctx.observation_mode, m)
        if o.shape[1] != lay.dim:
            raise ValueError(
                f"SpinDrive: observations must have {lay.dim} entries (the mode's and the "
                f"coil currents: observe_currents=True), got {o.shape[1]}"
            )
        if self._kernel is not None:
            return self._kernel.act(o, state)
        i0 = lay.index("coil_current_0")
        cur = o[:, i0 : i0 + m]
        theta = np.arctan2(o[:, lay.index("sin_field")], o[:, lay.index("cos_field")])
        ref = spin_row_currents(self.ctx, theta)
        ep = self.ctx.params.electrical
        kp, ki = self.gains
        err = ref - cur
        vs = ep.supply_voltage
        z = np.clip(state + ki * err, -vs, vs)
        v = np.clip(ep.resistance * ref + kp * err + z, -vs, vs)
        return v / vs, z
