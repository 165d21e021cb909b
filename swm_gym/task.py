"""The SWM-v0 task on a batch of B motors: one implementation behind the single env and the
native vector env (docs/envs.md). The physics is the compiled kernel (swm_gym.kernel); this
module owns the task: targets, disturbances, domain randomization, action mapping, reward,
termination and observations.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from swm_gym import switching
from swm_gym.disturbances import DisturbanceParams, draw_disturbance, evaluate_disturbance
from swm_gym.kernel import kernel_params, rk4_period
from swm_gym.params import SWMParams, default
from swm_gym.task_kernel import task_observe, task_step

__all__ = ["BLOCK", "RANDOMIZE_DEFAULTS", "SWMBatch", "TaskConfig"]

BLOCK = 256  # disturbance / sensor-noise samples evaluated per refill
RANDOMIZE_DEFAULTS = {"inertia": 0.1, "friction": 0.3, "curve_scale": 0.1, "sensor_noise": 0.5}
TERMINATION_CODES = ("", "left_workspace", "lost_sync", "non_finite")


@dataclass(frozen=True)
class TaskConfig:
    """Validated task options (the env kwargs; documented in SWMEnv's docstring)."""

    params: SWMParams = field(default_factory=default)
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

    def __post_init__(self) -> None:
        from swm_gym.disturbances import KINDS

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
            object.__setattr__(self, "control_period", None)

        def req(ok: bool, name: str, msg: str) -> None:
            if not ok:
                raise ValueError(f"{name}: {msg}")

        req(
            self.action_mode in ("torque", "current"),
            "action_mode",
            f"must be 'torque' or 'current', got {self.action_mode!r}",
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
        req(
            isinstance(self.horizon_steps, int) and self.horizon_steps >= 1,
            "horizon_steps",
            "must be a positive int",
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
        if self.randomize is True:
            object.__setattr__(self, "randomize", {})
        if self.randomize is False:
            object.__setattr__(self, "randomize", None)
        if self.randomize is not None:
            req(isinstance(self.randomize, dict), "randomize", "must be a dict, bool or None")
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
        if self.action_mode == "current":
            req(
                sym.n_sym <= 2,
                "action_mode",
                "'current' needs n_sym <= 2 (push-pull pairing); use 'torque'",
            )

    @property
    def randomized(self) -> dict[str, float] | None:
        """Effective relative ranges: RANDOMIZE_DEFAULTS overridden by ``randomize``."""
        return None if self.randomize is None else {**RANDOMIZE_DEFAULTS, **self.randomize}

    @property
    def action_dim(self) -> int:
        return (
            2
            if self.action_mode == "torque"
            else switching.symmetry(self.params.geometry).independent
        )

    @property
    def obs_dim(self) -> int:
        return len(OBS_HIGH[self.observation_mode])


@functools.lru_cache(maxsize=16)
def warm_state(params: SWMParams, level: int, switch_interval: float):
    """Spun-up rotor at zero tilt, at a steady step time: (quat (4,), omega (3,), row0).

    Runs the switching controller alone from rest through the preset's start-up ramp
    (switching.spin_currents, fine start) and 32 steady steps, on the compiled kernel."""
    g = params.geometry
    sym = switching.symmetry(g)
    dt = params.timing.control_period
    T_r = params.timing.ramp_time
    t_star = T_r / 2 + math.ceil(T_r / (2 * switch_interval) - 1e-9) * switch_interval
    t_w = t_star + 32 * switch_interval
    n_steps = round(t_w / dt)
    w = level * sym.psi_min / switch_interval
    n_sub = params.timing.substeps(w)
    kp = kernel_params(params)
    from swm_gym.dynamics import make_state

    st = make_state(np.array([[0.0, 0.0, switching.row_detent_angles(g)[0]]]), np.zeros((1, 3)))
    q, om = st.quat.copy(), st.omega_body.copy()
    one = np.ones(1)
    inertia = params.rotor.inertia[None].copy()
    fr = np.full(1, params.rotor.friction)
    zero = np.zeros((1, 3))
    for k in range(n_steps):
        u, _ = switching.spin_currents(
            np.array([k * dt]),
            np.array([level]),
            np.array([switch_interval]),
            T_r,
            g,
            params.coils.u_spin,
        )
        rk4_period(q, om, u, zero, inertia, fr, one, kp, n_sub, dt, parallel=False)
    _, row = switching.spin_currents(
        np.array([n_steps * dt]), np.array([level]), np.array([switch_interval]), T_r, g
    )
    return q[0].copy(), om[0].copy(), int(row[0])


def _small_tilt_quat(da: float, db: float) -> np.ndarray:
    """q of Rx(da) Ry(db) (stator-frame tilt applied on the left)."""
    qa = np.array([math.cos(da / 2), math.sin(da / 2), 0.0, 0.0])
    qb = np.array([math.cos(db / 2), 0.0, math.sin(db / 2), 0.0])
    from swm_gym.geometry import quat_multiply

    return quat_multiply(qa, qb)


class SWMBatch:
    """B motors running the task. ``reset(idx, seeds)`` and ``step(actions)``."""

    def __init__(self, config: TaskConfig, num_envs: int):
        self.cfg = c = config
        self.B = B = num_envs
        p = c.params
        g = p.geometry
        self.sym = sym = switching.symmetry(g)
        self.dt = p.timing.control_period
        self.sps = round(c.switch_interval / self.dt)
        self.spin_rate_cmd = c.spin_level * sym.psi_min / c.switch_interval
        self.n_sub = p.timing.substeps(self.spin_rate_cmd)
        self.kp = kernel_params(p)
        self.rows = p.coils.u_spin * switching.switching_rows(g)
        self.u_sat = p.coils.u_sat
        # current-mode expansion: independent pairs -> all pairs (push-pull, docs/envs.md)
        ind = sym.independent
        self.expand = np.zeros((ind, g.m_s))
        for grp in range(sym.n_sym):
            sign = 1.0 if grp == 0 else -float(sym.group_sign)
            self.expand[np.arange(ind), grp * ind + np.arange(ind)] = sign
        self.quat = np.zeros((B, 4))
        self.quat[:, 0] = 1.0
        self.omega = np.zeros((B, 3))
        # packed per-env arrays (layout in task_kernel); the named properties below are views
        # into them (properties, not attributes, so that pickling keeps them views)
        self.istate = np.zeros((B, 3), dtype=np.int64)
        self.gstate = np.zeros((B, 3))
        self.targ = np.zeros((B, 6))
        self.plant = np.zeros((B, 6))
        self.inertia[:] = p.rotor.inertia
        self.friction[:] = p.rotor.friction
        self.curve_scale[:] = 1.0
        self.noise_sd[:] = math.radians(c.sensor_noise_deg)
        self.horizon = c.horizon_steps * self.dt
        self.dist = DisturbanceParams.zeros(B, self.horizon)
        self.dist_kind: list[str | None] = [None] * B
        self.dist_block = np.zeros((B, BLOCK, 3))
        self.noise_block = np.zeros((B, BLOCK, 3))
        self.rngs = [np.random.default_rng() for _ in range(B)]
        self.external: np.ndarray | None = None
        self.es = np.zeros((B, 6))
        self.high = OBS_HIGH[c.observation_mode]
        self._no_external = np.zeros((B, 3))
        nobs = c.obs_dim
        self.icfg = np.array(
            [
                c.action_mode == "torque",
                c.spin_level,
                self.sps,
                self.n_sub,
                c.observation_mode == "full",
                0,
            ],
            dtype=np.int64,
        )
        self.fcfg = np.array(
            [
                c.torque_scale,
                self.dt,
                self.u_sat,
                self.spin_rate_cmd,
                math.pi / sym.p,
                c.error_scale_deg,
                c.effort_weight,
                math.radians(c.workspace_deg),
                switching.row_theta(sym, 0),
                sym.electrical_step,
            ]
        )
        self.fout = np.zeros((B, nobs + 9 + g.m_s))
        self.iout = np.zeros((B, 2), dtype=np.int64)
        self._all = np.ones(B, dtype=np.bool_)
        self._budget = 0

    k = property(lambda self: self.istate[:, 0], doc="ticks since reset (B,)")
    row0 = property(lambda self: self.istate[:, 1], doc="switching row at tick 0 (B,)")
    block_start = property(lambda self: self.istate[:, 2], doc="tick of block sample 0 (B,)")
    gamma_prev = property(lambda self: self.gstate[:, 0])
    gamma_unw = property(lambda self: self.gstate[:, 1], doc="unwrapped spin angle (B,)")
    gamma_start = property(lambda self: self.gstate[:, 2])
    target_amp = property(lambda self: self.targ[:, 0:2])
    target_freq = property(lambda self: self.targ[:, 2:4])
    target_phase = property(lambda self: self.targ[:, 4:6])
    inertia = property(lambda self: self.plant[:, 0:3], doc="(I_t, I_t, I_a) per env (B, 3)")
    friction = property(lambda self: self.plant[:, 3])
    curve_scale = property(lambda self: self.plant[:, 4])
    noise_sd = property(lambda self: self.plant[:, 5], doc="sensor noise std [rad] (B,)")

    # -- reset ------------------------------------------------------------------------------
    def reset(self, idx: np.ndarray, seeds: list[int | None]) -> None:
        c = self.cfg
        p = c.params
        q_w, w_w, row_w = warm_state(p, c.spin_level, c.switch_interval)
        tmax = math.radians(c.target_max_deg)
        tilt0 = math.radians(c.init_tilt_deg)
        from swm_gym.geometry import quat_multiply

        for i, seed in zip(idx, seeds, strict=True):
            if seed is not None:
                self.rngs[i] = np.random.default_rng(seed)
            rng = self.rngs[i]
            # draw order is part of the reproducibility contract: target, start, plant, torque
            if c.target_mode == "fixed":
                self.target_amp[i] = rng.uniform(-tmax, tmax, 2)
                if c.target_deg is not None:  # drawn anyway: the draw order stays the same
                    self.target_amp[i] = np.radians(c.target_deg)
                self.target_freq[i] = 0.0
                self.target_phase[i] = math.pi / 2  # sin(pi/2) = 1: constant target
            else:
                self.target_amp[i] = rng.uniform(0.2, 1.0, 2) * tmax
                self.target_freq[i] = rng.uniform(0.1, 1.0, 2)
                self.target_phase[i] = rng.uniform(0, 2 * math.pi, 2)
            da, db = rng.uniform(-tilt0, tilt0, 2)
            self.quat[i] = quat_multiply(_small_tilt_quat(da, db), q_w)
            self.omega[i] = w_w
            r = c.randomized
            if r is not None:

                def mult(key: str, rng=rng, r=r) -> float:
                    return 1.0 + r.get(key, 0.0) * rng.uniform(-1.0, 1.0)

                self.inertia[i] = p.rotor.inertia * mult("inertia")
                self.friction[i] = p.rotor.friction * mult("friction")
                self.curve_scale[i] = mult("curve_scale")
                self.noise_sd[i] = math.radians(c.sensor_noise_deg) * mult("sensor_noise")
            self.dist_kind[i] = draw_disturbance(
                self.dist,
                i,
                c.disturbance,
                rng,
                self.horizon,
                c.disturbance_max,
                c.disturbance_axes,
            )
            self.k[i] = 0
            self.row0[i] = row_w
        self._refill(np.asarray(idx))
        self.observe()
        self.gamma_prev[idx] = self.es[idx, 2]
        self.gamma_unw[idx] = self.es[idx, 2]
        self.gamma_start[idx] = self.es[idx, 2]

    def _refill(self, idx: np.ndarray) -> None:
        """Evaluate the next BLOCK disturbance samples and draw BLOCK sensor-noise samples."""
        if len(idx):
            self._fill(idx)
        # every env's offset into its block grows by at most 1 per step
        self._budget = int(BLOCK - 1 - np.max(self.k - self.block_start))

    def _fill(self, idx: np.ndarray) -> None:
        self.block_start[idx] = self.k[idx]
        t = (self.k[idx][:, None] + np.arange(BLOCK)[None, :]) * self.dt
        self.dist_block[idx] = evaluate_disturbance(self.dist, idx, t)
        if self.cfg.observation_mode == "orientation":
            for i in idx:
                self.noise_block[i] = self.rngs[i].normal(size=(BLOCK, 3))

    # -- step -------------------------------------------------------------------------------
    def step(self, actions: np.ndarray, active: np.ndarray | None = None):
        """Advance all envs (or those with ``active``) one control period (task_kernel).

        Results are in ``fout`` / ``iout`` (layout in task_kernel); :meth:`info` unpacks them.
        """
        self._budget -= 1
        if self._budget <= 0:  # some env may be at the end of its block (the obs reads j + 1)
            self._refill(np.flatnonzero(self.k - self.block_start >= BLOCK - 1))
        if self.external is None:
            self.icfg[5] = 0
            ext = self._no_external
        else:
            self.icfg[5] = 1
            ext = self.external
        task_step(
            actions,
            self._all if active is None else active,
            self.icfg,
            self.fcfg,
            self.expand,
            self.rows,
            self.kp.stator_axes,
            self.kp.rotor_axes,
            self.kp.table,
            self.istate,
            self.quat,
            self.omega,
            self.gstate,
            self.plant,
            self.targ,
            self.dist_block,
            ext,
            self.noise_block,
            self.high,
            self.es,
            self.fout,
            self.iout,
        )

    def info(self) -> dict[str, np.ndarray]:
        """Info arrays of the last step (copies)."""
        n = self.cfg.obs_dim
        f = self.fout
        return {
            "tilt_error_deg": f[:, n + 1].copy(),
            "spin_rate": self.es[:, 5].copy(),
            "sync_lag": f[:, n + 2].copy(),
            "reward_tracking": f[:, n + 3].copy(),
            "reward_effort": f[:, n + 4].copy(),
            "action_clipped": self.iout[:, 1].copy(),
            "currents": f[:, n + 9 :].copy(),
            "saturated_fraction": f[:, n + 5].copy(),
            "privileged_external_torque": f[:, n + 6 : n + 9].copy(),
            "termination": self.iout[:, 0].copy(),
        }

    @property
    def last_currents(self) -> np.ndarray:
        return self.fout[:, self.cfg.obs_dim + 9 :]

    def targets(self, t: np.ndarray) -> np.ndarray:
        """(alpha_d, beta_d) (B, 2) at episode times t (B,)."""
        return self.target_amp * np.sin(
            2 * math.pi * self.target_freq * t[:, None] + self.target_phase
        )

    def observe(self) -> np.ndarray:
        """Observations (B, obs_dim) float32 of the current state (also refreshes self.es)."""
        obs = np.empty((self.B, self.cfg.obs_dim))
        task_observe(
            self.quat,
            self.omega,
            self.istate,
            self.icfg,
            self.fcfg,
            self.sym.n_rows,
            self.targ,
            self.plant,
            self.noise_block,
            self.high,
            self.es,
            obs,
        )
        return obs.astype(np.float32)

    def nominal_params(self) -> SWMParams:
        return self.cfg.params

    def true_plant(self, i: int) -> dict[str, Any]:
        """Privileged: the randomized plant of env i (for tests and analysis only)."""
        return {
            "inertia": tuple(self.inertia[i].tolist()),
            "friction": float(self.friction[i]),
            "curve_scale": float(self.curve_scale[i]),
            "sensor_noise_rad": float(self.noise_sd[i]),
        }


OBS_HIGH = {
    "full": np.array(
        [
            math.pi,
            math.pi / 2,
            100.0,
            100.0,
            1000.0,
            1.0,
            1.0,
            math.pi / 2,
            math.pi / 2,
            2 * math.pi,
            2 * math.pi,
            1.0,
            1.0,
        ]
    ),
    "orientation": np.array(
        [
            math.pi,
            math.pi / 2,
            1.0,
            1.0,
            math.pi / 2,
            math.pi / 2,
            2 * math.pi,
            2 * math.pi,
            1.0,
            1.0,
        ]
    ),
}
OBS_NAMES = {
    "full": [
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
    ],
    "orientation": [
        "alpha_meas",
        "beta_meas",
        "sin_gamma_meas",
        "cos_gamma_meas",
        "alpha_target",
        "beta_target",
        "alpha_error",
        "beta_error",
        "sin_field",
        "cos_field",
    ],
}
