"""The SWM-v0 task on a batch of B motors: one implementation behind the single env and the
native vector env (docs/envs.md). The physics is the compiled kernel (envs.task_kernel); this
module owns the Python side of the task: resets (warm or from rest), random draws (targets,
disturbances, domain randomization, sensor noise) and the kernel's named inputs and outputs.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings
from typing import Any, NamedTuple

import numpy as np

from swm_gym.envs.config import TaskConfig
from swm_gym.envs.disturbances import (
    DisturbanceParams,
    draw_disturbance,
    evaluate_disturbance_into,
)
from swm_gym.envs.layout import INFO_FIELDS
from swm_gym.envs.state_check import check_batch_state
from swm_gym.envs.streams import new_streams, restore_streams, streams_state
from swm_gym.envs.task_kernel import (
    Drive,
    Plant,
    StepOut,
    Target,
    TaskConsts,
    TaskState,
    kernel_entry,
    task_observe,
)
from swm_gym.physics import switching
from swm_gym.physics.allocation import default_max_iter
from swm_gym.physics.dynamics import make_state
from swm_gym.physics.geometry import quat_from_euler_xyz
from swm_gym.physics.kernel import (
    electrical_params_array,
    euler_state,
    kernel_params,
    rk4_period,
    rk4_period_electrical,
)
from swm_gym.physics.params import SWMParams
from swm_gym.physics.torque import ALLOC_DAMPING, DAMPING, SIGMA_MIN

__all__ = [
    "BLOCK",
    "RESET_OPTIONS",
    "SWMBatch",
    "TrueState",
    "WarmStart",
    "check_warm_start",
    "warm_state",
]

# the warm start's Python loop: ~185 us per period (SWMPhysical-v0, tilt-locked, measured on
# the 2-core CI machine); above WARM_WARN_PERIODS periods (~4 s) the env says what it costs
WARM_S_PER_PERIOD = 185e-6
WARM_WARN_PERIODS = 20_000
BLOCK = 256  # disturbance / sensor-noise samples evaluated per refill
# reset(options=...) keys (docs/envs.md, "Starting state")
RESET_OPTIONS = ("spin_start_s", "euler_deg")


class TrueState(NamedTuple):
    """The true state of a batch (privileged: for analysis and the harness's metrics; a
    policy sees the observation only)."""

    euler: np.ndarray  # (B, 3) alpha, beta, gamma [rad]
    rates: np.ndarray  # (B, 3) their time derivatives [rad/s]
    target: np.ndarray  # (B, 2) alpha_d, beta_d of now [rad]
    t: np.ndarray  # (B,) episode time [s]


def _steady_tick(params: SWMParams, switch_interval: float) -> tuple[float, int]:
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
    _, n = _steady_tick(params, switch_interval)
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
    t_star, _ = _steady_tick(params, switch_interval)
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


def _hamilton(a, b) -> tuple[float, float, float, float]:
    """geometry.quat_multiply of two quaternions (4-sequences of floats), in Python floats."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def check_reset_options(options: dict | None, horizon: float) -> dict:
    """Validated reset options (see RESET_OPTIONS); ValueError naming the bad key."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise ValueError(f"reset options: must be a dict, got {type(options).__name__}")
    unknown = set(options) - set(RESET_OPTIONS)
    if unknown:
        raise ValueError(
            f"reset options: unknown key(s) {sorted(unknown)}; allowed: {list(RESET_OPTIONS)}"
        )
    out: dict[str, Any] = {}
    if options.get("spin_start_s") is not None:
        s = options["spin_start_s"]
        if not (isinstance(s, int | float) and math.isfinite(s) and 0 <= s <= horizon):
            raise ValueError(f"reset options: spin_start_s must be in [0, {horizon}] s, got {s!r}")
        out["spin_start_s"] = float(s)
    if options.get("euler_deg") is not None:
        e = np.asarray(options["euler_deg"], dtype=float)
        if e.shape != (3,) or not np.all(np.isfinite(e)) or np.any(np.abs(e[:2]) >= 90):
            raise ValueError(
                "reset options: euler_deg must be three finite angles (alpha, beta, gamma) in "
                f"deg with |alpha|, |beta| < 90, got {options['euler_deg']!r}"
            )
        if "spin_start_s" not in out and e[2] != 0.0:
            raise ValueError(
                "reset options: a gamma offset in euler_deg needs spin_start_s (a spinning "
                "start is at the drive's own spin angle)"
            )
        out["euler_deg"] = e
    return out


class SWMBatch:
    """B motors running the task. ``reset(idx, seeds, options)`` and ``step(actions)``; the
    last step's results are ``self.out`` (:class:`~swm_gym.envs.task_kernel.StepOut`)."""

    def __init__(self, config: TaskConfig, num_envs: int, num_threads: int | str | None = None):
        self.cfg = c = config
        self.B = B = num_envs
        p = c.params
        g = p.geometry
        self.sym = sym = switching.symmetry(g)
        self.dt = p.timing.control_period
        self.layout = lay = c.layout
        kp = kernel_params(p)
        # current-mode expansion: independent pairs -> all pairs (push-pull, docs/envs.md)
        ind = sym.independent
        expand = np.zeros((ind, g.m_s))
        for grp in range(sym.n_sym):
            sign = 1.0 if grp == 0 else -float(sym.group_sign)
            expand[np.arange(ind), grp * ind + np.arange(ind)] = sign
        ramp, self._ramp_end_row = ramp_rows(p, c.spin_level, c.switch_interval)
        privileged = c.sensor_model == "privileged"
        # the warm start every reset uses: computed (and checked) once, here
        self.warm = warm_state(
            p, c.spin_level, c.switch_interval, c.n_sub, c.coil_dynamics, c.spin_up
        )
        check_warm_start(self.warm, p, c.spin_level, c.switch_interval)
        self.consts = TaskConsts(
            torque_mode=c.action_mode == "torque",
            sensed_allocation=c.noisy_modes and not c.privileged_allocation,
            level=int(c.spin_level),
            sps=round(c.switch_interval / self.dt),
            n_sub=c.n_sub,
            torque_scale=float(c.torque_scale),
            dt=float(self.dt),
            u_sat=float(p.coils.u_sat),
            spin_cmd=float(c.spin_rate_cmd),
            half_period=math.pi / sym.p,
            error_scale_deg=float(c.error_scale_deg),
            effort_weight=float(c.effort_weight),
            workspace=math.radians(c.workspace_deg),
            theta1=switching.row_theta(sym, 0),
            estep=float(sym.electrical_step),
            ramp_time=float(p.timing.ramp_time),
            sigma_min=SIGMA_MIN,
            damping=DAMPING,
            exact_allocation=c.allocator == "exact",
            alloc_lam=ALLOC_DAMPING,
            alloc_iter=default_max_iter(g.m_s),
            coil_dynamics=bool(c.coil_dynamics),
            voltage_mode=c.action_mode == "voltage",
            supply_voltage=float(p.electrical.supply_voltage),
            act_delay=int(c.actuation_split[0]),
            act_frac_sub=int(c.actuation_split[1]),
            sense_delay=int(c.sensing_delay),
            enc_q=0.0 if privileged else math.radians(c.encoder_resolution_deg),
            measured_state=c.measured_state,
            rate_alpha=float(c.rate_alpha),
            delay_spin=c.latency_rule == "whole_command",
            obs_currents=bool(c.observe_currents),
            el=electrical_params_array(p, c.action_mode == "voltage"),
            obs_src=lay.sources,
            obs_high=lay.high,
            expand=expand,
            rows=p.coils.u_spin * switching.switching_rows(g),
            ramp_rows=ramp,
            stator_cols=kp.stator_cols,
            rotor_axes=kp.rotor_axes,
            table=kp.table,
        )
        i64 = np.int64
        quat = np.zeros((B, 4))
        quat[:, 0] = 1.0
        self.state = TaskState(
            quat=quat,
            omega=np.zeros((B, 3)),
            k=np.zeros(B, dtype=i64),
            row0=np.zeros(B, dtype=i64),
            block_start=np.zeros(B, dtype=i64),
            k_spin=np.zeros(B, dtype=i64),
            k_steady=np.zeros(B, dtype=i64),
            gamma_prev=np.zeros(B),
            gamma_unw=np.zeros(B),
            gamma_start=np.zeros(B),
            euler=np.zeros((B, 6)),
            coil_i=np.zeros((B, g.m_s)),
            coil_z=np.zeros((B, g.m_s)),
            cmd_prev=np.zeros((B, g.m_s)),
            act_hist=np.zeros((B, int(c.actuation_split[0]) + 1, c.action_dim)),
            obs_hist=np.zeros((B, c.sensing_delay + 1, lay.dim)),
            sens_prev=np.zeros((B, 3)),
            sens_rate=np.zeros((B, 3)),
            inc_prev=np.zeros((B, g.m_s)),
        )
        self.plant = Plant(
            inertia=np.tile(p.rotor.inertia, (B, 1)),
            friction=np.tile(p.rotor.friction_axes, (B, 1)),
            curve_scale=np.ones(B),
            noise_sd=np.full(B, self._noise_sd()),
        )
        self.target = Target(np.zeros((B, 2)), np.zeros((B, 2)), np.zeros((B, 2)))
        self.drive = Drive(
            dist_block=np.zeros((B, BLOCK, 3)),
            external=np.zeros((B, 3)),
            use_external=np.zeros(1, dtype=i64),
            noise_block=np.zeros((B, BLOCK, 3)),
        )
        self.out = StepOut(
            obs=np.zeros((B, lay.dim)),
            reward=np.zeros(B),
            tilt_error_deg=np.zeros(B),
            sync_lag=np.zeros(B),
            reward_tracking=np.zeros(B),
            reward_effort=np.zeros(B),
            saturated_fraction=np.zeros(B),
            spin_rate_cmd=np.zeros(B),
            inclination_current_a=np.zeros(B),
            currents=np.zeros((B, g.m_s)),
            external_torque=np.zeros((B, 3)),
            termination=np.zeros(B, dtype=i64),
            action_clipped=np.zeros(B, dtype=i64),
            refused=np.zeros(1, dtype=i64),
        )
        self.horizon = c.horizon_steps * self.dt
        self.dist = DisturbanceParams.zeros(B, self.horizon)
        self.dist_kind: list[str | None] = [None] * B
        self.streams = [new_streams(None, c.rng_streams) for _ in range(B)]
        self._budget = 0
        # the step's inputs, written in place by the shells: the actions (B, n_act) and which
        # envs advance (the others are observed only: a vector env's autoreset step)
        self.actions = np.zeros((B, c.action_dim))
        self.active = np.ones(B, dtype=np.bool_)
        self._all_idx = np.arange(B, dtype=np.int64)
        self.num_threads = num_threads
        self._bind_kernel()

    def _bind_kernel(self) -> None:
        # the compiled step, bound once to the batch's arrays (every one is updated in place
        # from here on) and called with no arguments (task_kernel.kernel_entry)
        self._kernel = kernel_entry(
            self.actions,
            self.active,
            self.consts,
            self.state,
            self.plant,
            self.target,
            self.drive,
            self.out,
            self.num_threads,
        )
        self._call = self._kernel.direct()

    def __getstate__(self) -> dict:
        # the compiled entry points do not pickle: rebuilt from the arrays on unpickling
        d = dict(self.__dict__)
        for key in ("_kernel", "_call", "_info_arrays"):
            d.pop(key, None)
        return d

    def __setstate__(self, d: dict) -> None:
        self.__dict__.update(d)
        self._bind_kernel()

    # -- external torque override ------------------------------------------------------------
    @property
    def external(self) -> np.ndarray | None:
        """The constant external torques (B, 3) [N m] that replace the drawn disturbances,
        or None (the draws)."""
        return self.drive.external.copy() if self.drive.use_external[0] else None

    @external.setter
    def external(self, torque: np.ndarray | None) -> None:
        if torque is None:
            self.drive.use_external[0] = 0
            return
        self.drive.external[:] = torque
        self.drive.use_external[0] = 1

    # -- reset ------------------------------------------------------------------------------
    def reset(self, idx: np.ndarray, seeds: list[int | None], options: dict | None = None) -> None:
        """Start new episodes in the envs ``idx`` (seeded where a seed is given).

        ``options`` (the same for every env of ``idx``; docs/envs.md): ``spin_start_s`` starts
        the rotor at rest in row 1's detent, the switching law holding row 1 until then and
        ramping the step rate up to the commanded level over ``params.timing.ramp_time``
        (the start-up ramp); ``euler_deg`` = (alpha, beta, gamma) sets the initial pose
        instead of the random tilt (gamma relative to the detent; only with spin_start_s)."""
        c = self.cfg
        p = c.params
        opts = check_reset_options(options, self.horizon)
        q_w, w_w, row_w = self.warm.quat, self.warm.omega, self.warm.row0
        tmax = math.radians(c.target_max_deg)
        tilt0 = math.radians(c.init_tilt_deg)
        st, pl, tg = self.state, self.plant, self.target
        rest = "spin_start_s" in opts
        if rest:
            gamma0 = float(switching.row_detent_angles(p.geometry)[0])
            k_spin = round(opts["spin_start_s"] / self.dt)
            k_steady = k_spin + len(self.consts.ramp_rows)
        warm_tilt: list[tuple[int, float, float]] = []
        for i, seed in zip(idx, seeds, strict=True):
            if seed is not None:
                self.streams[i] = new_streams(seed, c.rng_streams)
            rs = self.streams[i]
            # draw order is part of the reproducibility contract: target, start, plant, torque
            # (one generator in v0's shared streams; each its own in the independent ones)
            if c.target_mode == "fixed":
                tg.amp[i] = rs.target.uniform(-tmax, tmax, 2)
                if c.target_deg is not None:  # drawn anyway: the draw order stays the same
                    tg.amp[i] = np.radians(c.target_deg)
                tg.freq[i] = 0.0
                tg.phase[i] = math.pi / 2  # sin(pi/2) = 1: constant target
            else:
                tg.amp[i] = rs.target.uniform(0.2, 1.0, 2) * tmax
                tg.freq[i] = rs.target.uniform(0.1, 1.0, 2)
                tg.phase[i] = rs.target.uniform(0, 2 * math.pi, 2)
            da, db = rs.start.uniform(-tilt0, tilt0, 2)
            if "euler_deg" in opts:
                da, db = np.radians(opts["euler_deg"][:2])
            if rest:
                e = np.radians(opts.get("euler_deg", np.zeros(3)))
                st.quat[i] = quat_from_euler_xyz(np.array([e[0], e[1], gamma0 + e[2]]))
                st.omega[i] = 0.0
                st.row0[i], st.k_spin[i], st.k_steady[i] = self._ramp_end_row, k_spin, k_steady
                # holding row 1: the coil model in its steady state (z = R i)
                st.coil_i[i] = self.consts.rows[0]
                st.coil_z[i] = p.electrical.resistance * self.consts.rows[0]
                st.cmd_prev[i] = self.consts.rows[0]
            else:
                warm_tilt.append((i, da, db))  # the quaternions below, batched
                st.omega[i] = w_w
                st.row0[i], st.k_spin[i], st.k_steady[i] = row_w, 0, 0
                st.coil_i[i] = self.warm.coil_i
                st.coil_z[i] = self.warm.coil_z
                st.cmd_prev[i] = self.warm.cmd
            if c.action_mode == "voltage":
                # the last voltage a current-loop drive would have applied: its integrator
                st.cmd_prev[i] = st.coil_z[i]
            st.act_hist[i] = 0.0
            st.inc_prev[i] = 0.0
            r = c.randomized
            if r is not None:

                def mult(key: str, rng=rs.plant, r=r) -> float:
                    return 1.0 + r.get(key, 0.0) * rng.uniform(-1.0, 1.0)

                pl.inertia[i] = p.rotor.inertia * mult("inertia")
                pl.friction[i] = p.rotor.friction_axes * mult("friction")
                pl.curve_scale[i] = mult("curve_scale")
                pl.noise_sd[i] = self._noise_sd() * mult("sensor_noise")
            self.dist_kind[i] = draw_disturbance(
                self.dist,
                i,
                c.disturbance,
                rs.disturbance,
                self.horizon,
                c.disturbance_max,
                c.disturbance_axes,
                c.disturbance_freq_hz,
            )
            st.k[i] = 0
        if warm_tilt:
            # q = Rx(da) Ry(db) q_warm in Python floats: the same operations in the same order
            # as geometry.quat_multiply, without numpy's per-call cost (tested bit for bit)
            qw = q_w.tolist()
            for i, da, db in warm_tilt:
                qa = (math.cos(da / 2), math.sin(da / 2), 0.0, 0.0)
                qb = (math.cos(db / 2), 0.0, math.sin(db / 2), 0.0)
                st.quat[i] = _hamilton(_hamilton(qa, qb), qw)
        idx = np.asarray(idx, dtype=np.int64)
        self._refill(idx)
        obs = self._observe(idx, init=True).astype(np.float32)
        # sensing latency: until it has passed, the sensor shows the starting state
        st.obs_hist[idx] = obs[idx, None, :]
        st.gamma_prev[idx] = st.euler[idx, 2]
        st.gamma_unw[idx] = st.euler[idx, 2]
        # the commanded spin angle's origin: the spun-up rotor's angle, or row 1's detent
        st.gamma_start[idx] = gamma0 if rest else st.euler[idx, 2]

    def _refill(self, idx: np.ndarray) -> None:
        """Evaluate the next BLOCK disturbance samples and draw BLOCK sensor-noise samples."""
        if len(idx):
            self._fill(idx)
        # every env's offset into its block grows by at most 1 per step
        st = self.state
        self._budget = int(BLOCK - 1 - np.max(st.k - st.block_start))

    def _fill(self, idx: np.ndarray) -> None:
        st, d = self.state, self.drive
        st.block_start[idx] = st.k[idx]
        t = (st.k[idx][:, None] + np.arange(BLOCK)[None, :]) * self.dt
        evaluate_disturbance_into(self.dist, idx, t, d.dist_block)  # (compiled, bit for bit)
        if self.cfg.noisy_modes:
            for i in idx:
                d.noise_block[i] = self.streams[i].sensor.normal(size=(BLOCK, 3))

    # -- step -------------------------------------------------------------------------------
    def step(self, actions: np.ndarray, active: np.ndarray | None = None) -> StepOut:
        """Advance all envs (or those with ``active``) one control period on ``actions``
        (B, n_act); returns ``self.out`` (the arrays are reused by the next step: copy what
        you keep). ValueError for a wrong shape or a non-finite action (nothing changes)."""
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != self.actions.shape:
            raise ValueError(f"actions have shape {a.shape}, expected {self.actions.shape}")
        self.actions[...] = a
        self.active[...] = True if active is None else active
        return self.advance()

    def advance(self) -> StepOut:
        """:meth:`step` on the actions in ``self.actions`` for the envs with ``self.active``
        (the shells write both in place: the fast path). A non-finite action refuses the
        step before anything changes (the kernel checks): ValueError naming it."""
        self._budget -= 1
        if self._budget <= 0:  # some env may be at the end of its block (the obs reads j + 1)
            st = self.state
            self._refill(np.flatnonzero(st.k - st.block_start >= BLOCK - 1))
        self._call()
        bad = self.out.refused[0]
        if bad:
            self._budget += 1
            a = self.actions[bad - 1].tolist()
            raise ValueError(f"action contains non-finite values: {a} (env {bad - 1})")
        return self.out

    def info(self) -> dict[str, np.ndarray]:
        """Info arrays of the last step (copies), keys as declared in envs.layout."""
        items = self.__dict__.get("_info_arrays")
        if items is None:  # (key, array) bound once: the arrays are updated in place
            items = self._info_arrays = [(f.key, self.info_value(f.key)) for f in INFO_FIELDS]
        return {k: v.copy() for k, v in items}

    def info_value(self, key: str) -> np.ndarray:
        """The (B, ...) array behind info key ``key`` (a view)."""
        if key == "spin_rate":
            return self.state.euler[:, 5]
        if key == "privileged_external_torque":
            return self.out.external_torque
        return getattr(self.out, key)

    @property
    def last_currents(self) -> np.ndarray:
        return self.out.currents

    def targets(self, t: np.ndarray) -> np.ndarray:
        """(alpha_d, beta_d) (B, 2) at episode times t (B,)."""
        tg = self.target
        return tg.amp * np.sin(2 * math.pi * tg.freq * t[:, None] + tg.phase)

    def true_state(self) -> TrueState:
        """The true state now (copies; privileged)."""
        st = self.state
        t = st.k * self.dt
        e = st.euler
        return TrueState(e[:, :3].copy(), e[:, 3:].copy(), self.targets(t), t.astype(float))

    def observe(self, idx: np.ndarray | None = None) -> np.ndarray:
        """Observations float32 of the current state: (B, obs_dim), or (len(idx), obs_dim)
        of the envs ``idx`` (also refreshes their Euler state and ``out.spin_rate_cmd``).
        Fresh: with sensing latency the steps return the delayed ones; right after a reset
        the two are the same."""
        obs = self._observe(self._all_idx if idx is None else np.asarray(idx, dtype=np.int64))
        return (obs if idx is None else obs[idx]).astype(np.float32)

    def _noise_sd(self) -> float:
        """The sensor noise std [rad] of the nominal sensor (0 for the privileged one)."""
        c = self.cfg
        return 0.0 if c.sensor_model == "privileged" else math.radians(c.sensor_noise_deg)

    def _observe(self, idx: np.ndarray, init: bool = False) -> np.ndarray:
        obs = np.zeros((self.B, self.layout.dim))
        task_observe(
            self.consts,
            self.state,
            self.plant,
            self.target,
            self.drive,
            obs,
            self.out.spin_rate_cmd,
            idx,
            init,
        )
        return obs

    def nominal_params(self) -> SWMParams:
        return self.cfg.params

    # -- state for checkpoints ---------------------------------------------------------------
    def get_state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Everything that decides the batch's future: (arrays, JSON-able values). Restored by
        :meth:`set_state` into a batch of the same config, the run continues identically."""
        arrays: dict[str, np.ndarray] = {}
        for group, nt in (
            ("state", self.state),
            ("plant", self.plant),
            ("target", self.target),
            ("drive", self.drive),
        ):
            for key, v in nt._asdict().items():
                arrays[f"{group}.{key}"] = np.array(v, copy=True)
        for f in dataclasses.fields(self.dist):
            v = getattr(self.dist, f.name)
            if isinstance(v, np.ndarray):
                arrays[f"dist.{f.name}"] = v.copy()
        values = {
            "dist_kind": list(self.dist_kind),
            "budget": int(self._budget),
            "rngs": [streams_state(r) for r in self.streams],
        }
        return arrays, values

    def set_state(self, arrays: dict[str, np.ndarray], values: dict[str, Any]) -> None:
        """Restore :meth:`get_state` (in place: the kernel's arrays stay the same objects);
        every field is checked first (envs.state_check: shape, dtype, finite, ranges and
        index bounds), and a ValueError naming the first bad one leaves the batch as it was."""
        arrays, values = check_batch_state(self, arrays, values, BLOCK)
        for key, v in arrays.items():
            group, name = key.split(".", 1)
            src = self.dist if group == "dist" else getattr(self, group)
            getattr(src, name)[...] = v
        self.dist_kind = values["dist_kind"]
        self._budget = values["budget"]
        self.streams = [restore_streams(s, self.cfg.rng_streams) for s in values["rngs"]]

    def true_plant(self, i: int) -> dict[str, Any]:
        """Privileged: the randomized plant of env i (for tests and analysis only)."""
        pl = self.plant
        return {
            "inertia": tuple(pl.inertia[i].tolist()),
            "friction": tuple(pl.friction[i].tolist()),
            "curve_scale": float(pl.curve_scale[i]),
            "sensor_noise_rad": float(pl.noise_sd[i]),
        }
