"""The task's spin schedule: the switching controller's start-up ramp (:func:`ramp_rows`), the
first steady tick, and the warm start every reset uses (:func:`warm_state`: the rotor spun up
by the switching controller alone, checked by :func:`check_warm_start`). The compiled twin
(envs.spin_schedule_nb) gives the switching row and the commanded spin angle at a tick of an
episode; both follow switching.spin_currents and switching.commanded_angle.
"""

from __future__ import annotations

import functools
import math
import warnings
from typing import NamedTuple

import numpy as np

from swm_gym.physics import switching
from swm_gym.physics.dynamics import make_state
from swm_gym.physics.dynamics_nb import rk4_period
from swm_gym.physics.electrical_nb import electrical_params_array, rk4_period_electrical
from swm_gym.physics.geometry import quat_from_euler_xyz
from swm_gym.physics.geometry_nb import euler_state
from swm_gym.physics.params import SWMParams
from swm_gym.physics.torque_nb import kernel_params

__all__ = ["WarmStart", "check_warm_start", "ramp_rows", "steady_tick", "warm_state"]


# the warm start's Python loop: ~185 us per period (SWMPhysical-v0, tilt-locked, measured on
# the 2-core CI machine); above WARM_WARN_PERIODS periods (~4 s) the env says what it costs
WARM_S_PER_PERIOD = 185e-6


WARM_WARN_PERIODS = 20_000


def steady_tick(params: SWMParams, switch_interval: float) -> tuple[float, int]:
    """(t*, ticks) of the first steady step after the start-up ramp
    (switching.spin_currents: t* = T_r/2 + ceil(T_r/(2 dt_s)) dt_s)."""
    T_r = params.timing.ramp_time
    t_star = T_r / 2 + math.ceil(T_r / (2 * switch_interval) - 1e-9) * switch_interval
    return t_star, round(t_star / params.timing.control_period)


@functools.lru_cache(maxsize=16)
def ramp_rows(params: SWMParams, level: int, switch_interval: float) -> tuple[np.ndarray, int]:
    """The switching row at each tick of the start-up ramp, (n_ramp,) int64, and the row at
    its end (tick n_ramp = t*/dt, where steady stepping starts): switching.spin_currents."""
    g = params.geometry
    dt = params.timing.control_period
    _, n = steady_tick(params, switch_interval)
    t = np.arange(n + 1) * dt
    _, rows = switching.spin_currents(
        t, np.full(n + 1, level), np.full(n + 1, switch_interval), params.timing.ramp_time, g
    )
    return np.ascontiguousarray(rows[:n], dtype=np.int64), int(rows[n])


class WarmStart(NamedTuple):
    """The spun-up state of the switching controller and how the spin-up went."""

    quat: np.ndarray  # (4,)
    omega: np.ndarray  # (3,) [rad/s]
    row0: int  # the switching row at the steady tick
    max_tilt: float  # largest |alpha|, |beta| during the spin-up [rad]
    max_lag: float  # largest |spin angle - commanded angle| during the spin-up [rad]
    coil_i: np.ndarray  # (m_s,) coil currents at the end [A] (the drive's, without coil model)
    coil_z: np.ndarray  # (m_s,) current-loop integrators at the end [V]
    cmd: np.ndarray  # (m_s,) the drive's last current command [A]


# a spin-up that tilts the rotor beyond this has tumbled (the spinning rotor sits in the
# zero-tilt detent: the spin map's held cases stay below 0.01 deg)
WARM_TILT_LIMIT = math.radians(5.0)


@functools.lru_cache(maxsize=16)
def warm_state(
    params: SWMParams,
    level: int,
    switch_interval: float,
    n_sub: int,
    coil_dynamics: bool = False,
    spin_up: str = "free",
) -> WarmStart:
    """Spun-up rotor at zero tilt, at a steady step time.

    Runs the switching controller alone from rest through the preset's start-up ramp
    (switching.spin_currents, fine start) and 32 steady steps, on the compiled kernel, with
    ``n_sub`` RK4 substeps per period, recording the tilt and the lag behind the commanded
    spin angle (switching.commanded_angle). With ``coil_dynamics`` the spin currents are the
    references of the coil model's current loop. ``spin_up="tilt_locked"`` holds the tilt at
    zero after every period (an ideal tilt stabilizer: for plants whose zero-tilt detents are
    tilt-unstable, docs/model.md "The physical plant"); the spin dynamics are the plant's."""
    g = params.geometry
    sym = switching.symmetry(g)
    dt = params.timing.control_period
    T_r = params.timing.ramp_time
    t_star, _ = steady_tick(params, switch_interval)
    t_w = t_star + 32 * switch_interval
    n_steps = round(t_w / dt)
    if n_steps > WARM_WARN_PERIODS:
        warnings.warn(
            f"the warm start at control_period = {dt:g} s runs {n_steps:,} periods of the "
            f"switching law in Python: about {n_steps * WARM_S_PER_PERIOD:.0f} s (measured "
            f"~{WARM_S_PER_PERIOD * 1e6:.0f} us per period), once per env; a control period "
            f">= {t_w / WARM_WARN_PERIODS:.0e} s starts in under "
            f"{WARM_WARN_PERIODS * WARM_S_PER_PERIOD:.0f} s",
            UserWarning,
            stacklevel=2,
        )
    w = level * sym.psi_min / switch_interval
    kp = kernel_params(params)
    gamma0 = switching.row_detent_angles(g)[0]
    st = make_state(np.array([[0.0, 0.0, gamma0]]), np.zeros((1, 3)))
    q, om = st.quat.copy(), st.omega_body.copy()
    one = np.ones(1)
    inertia = params.rotor.inertia[None].copy()
    fr = params.rotor.friction_axes[None].copy()
    zero = np.zeros((1, 3))
    g_prev, g_unw, max_tilt, max_lag = gamma0, gamma0, 0.0, 0.0

    def spin_u(k: int) -> np.ndarray:
        return switching.spin_currents(
            np.array([k * dt]),
            np.array([level]),
            np.array([switch_interval]),
            T_r,
            g,
            params.coils.u_spin,
        )[0]

    # the coil model starts in the steady state of the hold currents (z = R i)
    ci = spin_u(0).copy()
    cz = params.electrical.resistance * ci
    el = electrical_params_array(params)
    for k in range(n_steps):
        u = spin_u(k)
        if coil_dynamics:
            rk4_period_electrical(q, om, ci, cz, u, zero, inertia, fr, one, kp, el, n_sub, dt)
        else:
            rk4_period(q, om, u, zero, inertia, fr, one, kp, n_sub, dt, parallel=False)
            ci = u
        e = euler_state(q, om)[0]
        if not np.all(np.isfinite(e)):
            max_tilt = max_lag = math.inf
            break
        if spin_up == "tilt_locked":
            q[:] = quat_from_euler_xyz(np.array([0.0, 0.0, e[2]]))[None]
            om[:] = np.array([[0.0, 0.0, e[5]]])
            e = euler_state(q, om)[0]
        g_unw += (e[2] - g_prev + math.pi) % (2 * math.pi) - math.pi
        g_prev = e[2]
        cmd = float(switching.commanded_angle(np.array((k + 1) * dt), np.array(w), T_r))
        max_tilt = max(max_tilt, abs(e[0]), abs(e[1]))
        max_lag = max(max_lag, abs(g_unw - gamma0 - cmd))
    _, row = switching.spin_currents(
        np.array([n_steps * dt]), np.array([level]), np.array([switch_interval]), T_r, g
    )
    ci = np.asarray(ci, dtype=float).reshape(-1)
    cz = np.asarray(cz, dtype=float).reshape(-1) if coil_dynamics else np.zeros_like(ci)
    return WarmStart(
        q[0].copy(),
        om[0].copy(),
        int(row[0]),
        max_tilt,
        max_lag,
        ci.copy(),
        cz.copy(),
        np.asarray(u, dtype=float).reshape(-1).copy(),
    )


def check_warm_start(ws: WarmStart, params: SWMParams, level: int, switch_interval: float):
    """ValueError naming the setting if the switching controller's spin-up fails: the rotor
    tumbles (tilt beyond WARM_TILT_LIMIT) or falls out of step (lag beyond half an electrical
    period, the env's own lost_sync rule)."""
    sym = switching.symmetry(params.geometry)
    setting = (
        f"preset {params.name!r} (friction {params.rotor.friction_axes.tolist()} N m s/rad), "
        f"spin level {level} at switch_interval {switch_interval:g} s, "
        f"ramp {params.timing.ramp_time:g} s"
    )
    if not ws.max_tilt <= WARM_TILT_LIMIT:
        raise ValueError(
            f"{setting}: the rotor tumbles during the switching controller's spin-up (tilt "
            f"{math.degrees(ws.max_tilt):.1f} deg); this plant cannot be started at this "
            "level (docs/spin_map.md lists the held levels; more damping, e.g. the default "
            "preset's friction, or a lower level holds)"
        )
    if not ws.max_lag <= math.pi / sym.p:
        raise ValueError(
            f"{setting}: the rotor falls out of step during the spin-up (lag "
            f"{math.degrees(ws.max_lag):.1f} deg > {math.degrees(math.pi / sym.p):.0f} deg); "
            "docs/spin_map.md lists the held levels (a longer switch_interval or ramp holds)"
        )
