"""The SWM-v0 task on a batch of B motors: one implementation behind the single env and the
native vector env (docs/envs.md). The physics is the compiled kernel (envs.task_nb); this
module owns the Python side of the task: resets (warm or from rest), random draws (targets,
disturbances, domain randomization, sensor noise) and the kernel's named inputs and outputs.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import numpy as np

from swm_gym.envs.config import TaskConfig
from swm_gym.envs.disturbances import (
    DisturbanceParams,
    draw_disturbance,
    evaluate_disturbance_into,
)
from swm_gym.envs.layout import INFO_FIELDS
from swm_gym.envs.layout_nb import task_observe
from swm_gym.envs.spin_schedule import check_warm_start, ramp_rows, warm_state
from swm_gym.envs.state_check import check_batch_state
from swm_gym.envs.streams import new_streams, restore_streams, streams_state
from swm_gym.envs.task_arrays import BLOCK, StepOut, batch_arrays, task_consts
from swm_gym.envs.task_nb import kernel_entry
from swm_gym.physics import switching
from swm_gym.physics.geometry import quat_from_euler_xyz
from swm_gym.physics.params import SWMParams

__all__ = ["RESET_OPTIONS", "SWMBatch", "TrueState", "check_reset_options"]

# reset(options=...) keys (docs/envs.md, "Starting state")
RESET_OPTIONS = ("spin_start_s", "euler_deg")


class TrueState(NamedTuple):
    """The true state of a batch (privileged: for analysis and the harness's metrics; a
    policy sees the observation only)."""

    euler: np.ndarray  # (B, 3) alpha, beta, gamma [rad]
    rates: np.ndarray  # (B, 3) their time derivatives [rad/s]
    target: np.ndarray  # (B, 2) alpha_d, beta_d of now [rad]
    t: np.ndarray  # (B,) episode time [s]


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
    last step's results are ``self.out`` (:class:`~swm_gym.envs.task_arrays.StepOut`)."""

    def __init__(self, config: TaskConfig, num_envs: int, num_threads: int | str | None = None):
        self.cfg = c = config
        self.B = B = num_envs
        p = c.params
        g = p.geometry
        self.sym = switching.symmetry(g)
        self.dt = p.timing.control_period
        self.layout = c.layout
        ramp, self._ramp_end_row = ramp_rows(p, c.spin_level, c.switch_interval)
        # the warm start every reset uses: computed (and checked) once, here
        self.warm = warm_state(
            p, c.spin_level, c.switch_interval, c.n_sub, c.coil_dynamics, c.spin_up
        )
        check_warm_start(self.warm, p, c.spin_level, c.switch_interval)
        self.consts = task_consts(c, ramp)
        self.state, self.plant, self.target, self.drive, self.out = batch_arrays(
            c, B, self.cfg.nominal_noise_sd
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
        # from here on) and called with no arguments (task_nb.kernel_entry)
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
        tmax = abs(math.radians(c.target_max_deg))  # -0.0 (allowed: >= 0) draws as 0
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
            # the coils start at the ambient (physics.thermal; R_20 without the model)
            th = p.thermal
            st.coil_temp[i] = th.ambient_c
            st.coil_r[i] = p.electrical.resistance * (
                1.0 + th.alpha * (th.ambient_c - 20.0) if th.enabled else 1.0
            )
            r = c.randomized
            if r is not None:

                def mult(key: str, rng=rs.plant, r=r) -> float:
                    return 1.0 + r.get(key, 0.0) * rng.uniform(-1.0, 1.0)

                pl.inertia[i] = p.rotor.inertia * c.plant_factor("inertia") * mult("inertia")
                pl.friction[i] = (
                    p.rotor.friction_axes * c.plant_factor("friction") * mult("friction")
                )
                pl.curve_scale[i] = c.plant_factor("curve_scale") * mult("curve_scale")
                pl.noise_sd[i] = self.cfg.nominal_noise_sd * mult("sensor_noise")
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
        if self.consts.cur_noise > 0:  # after the angles' block, only where there is any
            m = d.cur_noise_block.shape[2]
            for i in idx:
                d.cur_noise_block[i] = self.streams[i].sensor.normal(size=(BLOCK, m))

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
