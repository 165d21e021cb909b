"""Gymnasium environments of the spherical wheel motor: ``SWM-v0``, ``SWMTrack-v0``.

The single env (:class:`SWMEnv`) and the native vector env (:class:`SWMVectorEnv`) are thin
shells over one batched task (:class:`swm_gym.task.SWMBatch`), which calls the compiled
physics kernel; neither holds a copy of the dynamics. Index tables: docs/envs.md.
"""

from __future__ import annotations

import math
import time
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from swm_gym.envs.config import TaskConfig, task_config
from swm_gym.envs.layout import INFO_FIELDS, markdown_table
from swm_gym.envs.render import render_frame
from swm_gym.envs.seeding import check_seed
from swm_gym.envs.task import SWMBatch, TrueState
from swm_gym.physics.geometry import quat_to_matrix
from swm_gym.physics.params import SWMParams

__all__ = ["SWMEnv", "SWMVectorEnv", "TrueState", "nominal_params", "true_state"]


def _config(kwargs: dict[str, Any]) -> TaskConfig:
    return task_config(kwargs, unknown_error=TypeError)  # (render_mode is taken before)


def _spaces(cfg: TaskConfig) -> tuple[spaces.Box, spaces.Box]:
    act = spaces.Box(-1.0, 1.0, shape=(cfg.action_dim,), dtype=np.float32)
    h = cfg.layout.high.astype(np.float32)
    obs = spaces.Box(-h, h, dtype=np.float32)
    return obs, act


def _check_shape(actions: Any, shape: tuple[int, ...]) -> np.ndarray:
    # the shape here; finiteness in the kernel, which refuses the step before it changes
    # anything (SWMBatch.advance): one pass over the actions it reads anyway
    a = actions if type(actions) is np.ndarray else np.asarray(actions, dtype=np.float64)
    if a.shape != shape:
        raise ValueError(f"action has shape {a.shape}, expected {shape}")
    return a


class SWMEnv(gym.Env):
    """Hold the spinning shaft of the spherical wheel motor at a target inclination.

    ## Description
    The SWM of Son & Lee (IMECE2007-42347): a ball rotor with 8 PM pole pairs spinning inside
    10 EM pole pairs. The env runs the paper's switching spin law itself (level ``spin_level``
    at ``switch_interval``; 187.5 rpm by default) and the agent controls the inclination
    (XYZ Euler angles alpha, beta of the rotor) against unknown external torques. Physics:
    quaternion rigid body, torque model K(R) u, RK4 substeps per 1 ms control period
    (docs/model.md). ``SWMTrack-v0`` is the same motor with a moving (sinusoidal) target.
    ``SWM-v0`` is the paper's plant with a calibrated torque curve and Table 3's inertia
    (docs/model.md section 10 says what is calibrated and why); ``SWMPhysical-v0`` is the
    first-principles plant (``params="physical"``: the build's inertia, split friction, the
    iron-core curve) with the coil model on (R, L, back-EMF, 48 V supply, current loop).

    ## Action Space
    ``action_mode="torque"`` (default): Box(-1, 1, (2,)): desired inclination torque about
    stator X and Y, T_d = torque_scale * [a0, a1, 0] N m (torque_scale = 5 N m: holding
    5 deg needs up to ~3 N m of feed-forward against the spin currents); mapped to
    current increments on top of the switching currents at the rotor's orientation by the
    exact bounded allocation min |K du - T_d|^2 + lam^2 |du|^2 within +-u_sat (eq. 12b with
    saturation; ``allocator="redistribute"`` for 0.1's approximate one; docs/envs.md).
    ``action_mode="current"``: Box(-1, 1, (5,)): the inclination terms u_ab,j = 2 a_j of eq. 10
    for the independent EM pairs 1-5; pairs 6-10 get the push-pull opposite; currents
    u_j = clip(u_gamma_j (1 + u_ab,j), +-u_sat). Zero action = pure spin currents in both modes.
    ``action_mode="voltage"`` (needs ``coil_dynamics=True``): Box(-1, 1, (10,)): the terminal
    voltage of every EM pair, V = supply_voltage * a; the policy is the current loop and the
    spin drive (control.voltage.SpinDrive is the classical one); the coil currents are
    observed.
    Out-of-range actions are clipped (count in ``info["action_clipped"]``); a non-finite action
    or one of the wrong shape raises ValueError.

    ## Observation Space
    ``observation_mode="full"`` (default), Box float32 (13,), and
    ``observation_mode="orientation"``, Box float32 (10,): measured angles only (the paper's
    Hall-sensor assembly), each with Gaussian noise of ``sensor_noise_deg`` (0.01 deg). The
    tables below are generated from the declared layout (swm_gym.envs.layout). In v1
    (``sensor_model="measured"``) the full state is measured too: its angles are the sensor's
    (noise, then ``encoder_resolution_deg``), its rates the first-order low-pass
    (``rate_filter_hz``, 200 Hz) of the measured angles' difference; in v0
    (``"orientation_only"``) the full state is exact. ``"privileged"`` makes every
    observation exact (debugging only; the suites refuse it).

    theta is the electrical angle of the switching row the next period applies (the row's
    detent is at gamma = theta/p): the controller's own spin command, which a model-based
    inclination law needs (switching.row_theta). The current driver of the torque mode uses
    the rotor's orientation.

    {OBS_TABLES}

    ## Rewards
    r = 1/(1 + (e/0.5 deg)^2) - 0.05 mean(a^2), e the inclination error (norm of the alpha, beta
    errors); in [-0.05, 1]. A terminating step gives -1. Terms: ``info["reward_tracking"]``,
    ``info["reward_effort"]``.

    ## Starting State
    Spinning at the commanded rate at zero tilt (a cached spun-up state of the switching
    controller, docs/envs.md), tilted by a uniform random +-``init_tilt_deg`` (0.2 deg) about X
    and Y. Target alpha_d, beta_d uniform in +-``target_max_deg`` (5 deg).
    ``reset(options=...)``: ``spin_start_s`` starts at rest in row 1's detent instead, the
    switching law holding row 1 until then and ramping up to the commanded level (the
    start-up ramp; the paper's Fig. 8); ``euler_deg`` = (alpha, beta, gamma) [deg] sets the
    initial pose (gamma relative to the detent, only with ``spin_start_s``). Unknown keys
    raise ValueError. Reset info: ``disturbance_kind``, ``spin_rate_cmd``.

    ## Episode End
    Terminated when |alpha| or |beta| exceeds ``workspace_deg`` (20 deg, the paper's workspace),
    when the rotor loses synchronism (|spin angle - commanded angle| > pi/p = 45 deg, half an
    electrical period), or when the state is not finite (``info["termination"]``, an int in
    the single env and an int array in the vector env: 0 none, 1 left_workspace, 2 lost_sync,
    3 non_finite; names in ``swm_gym.envs.layout.TERMINATION_NAMES``). Truncated after 2000
    steps (2 s) by the registration's ``max_episode_steps``.

    ## Disturbances
    ``disturbance`` in step (the paper's case), multistep, sinusoid, ou, impulse, mixed
    (default) or None; bound ``disturbance_max`` = 0.05 N m, axis in the XY plane
    (``disturbance_axes="xyz"`` for any). :meth:`set_external_torque` overrides it from outside.
    The torque applied is ``info["privileged_external_torque"]``: privileged, for analysis only;
    policies must not read it.

    ## Arguments
    params (SWMParams or a preset name "default"/"paper"/"physical"; nominal = true plant
    unless ``randomize``), action_mode ("torque", "current", "voltage"),
    observation_mode, spin_level (1), switch_interval (8e-3 s), horizon_steps (2000, the length
    of the disturbance timeline, which repeats after it; independent of the episode length in
    both the single and the vector env), target_max_deg (5), target_mode ("fixed"/"moving"),
    disturbance, disturbance_max, disturbance_axes, randomize (None; True or a dict of relative
    ranges with keys inertia, friction, curve_scale, sensor_noise overriding the defaults
    0.1, 0.3, 0.1, 0.5; each factor is uniform in 1 +- range per episode),
    sensor_noise_deg, torque_scale, error_scale_deg, effort_weight, init_tilt_deg,
    workspace_deg, target_deg ((alpha_d, beta_d) in deg: a fixed target instead of the random
    one), control_period (None: params.timing.control_period = 1 ms; must be a multiple
    of the 0.25 ms substep and divide switch_interval), render_mode ("rgb_array", "human" or
    None), coil_dynamics (False: ideal currents; True: the coil model of params.electrical),
    observe_currents (None: True in the voltage mode; appends the ten coil currents),
    actuation_delay (0: control periods, may be fractional), sensing_delay (0: whole periods),
    encoder_resolution_deg (0: exact), spin_up ("free" or "tilt_locked": the warm start's
    spin-up with the tilt held at zero), allocator ("exact" or "redistribute"),
    privileged_allocation (False: with a sensed observation, the driver allocates at the
    sensed pose), fidelity ("default"; "fast": half the RK4 substeps, opt-in, its error in
    docs/model.md section 8), sensor_model ("orientation_only" in v0, "measured" in v1, or
    "privileged"), rate_filter_hz (200: the measured rates' low-pass cutoff [Hz], at most the
    Nyquist rate), rng_streams ("shared" in v0: one generator for every draw; "independent"
    in v1: start, target, plant, disturbance and sensor each their own, spawned from the
    seed), latency_rule ("whole_command" in v0: the fractional actuation delay also delays
    the spin currents; "inclination_only" in v1: only the inclination command is delayed).
    Episode length: ``gym.make(..., max_episode_steps=N)`` (2000); set ``horizon_steps``
    to N too if the disturbance events should be spread over an episode of another length.
    Unknown keywords raise TypeError; impossible values ValueError (docs/reliability.md).

    ## Version History
    - v1 (``SWM-v1``, ``SWMTrack-v1``; the documented default): every observation through the
      sensor model, full state included (``sensor_model="measured"``); one random stream per
      purpose (``rng_streams="independent"``), so the clean twin of an episode is exact; the
      actuation delay delays the inclination command only (``latency_rule=
      "inclination_only"``). docs/envs.md, "Versions".
    - v0: initial release. After 0.1.0 (issue 12): the exact allocator by default (0.1's with
      ``allocator="redistribute"``, bit for bit), coil dynamics, latency and encoder options,
      the voltage mode, SWMPhysical-v0. Kept as it is (its rollouts match the ones recorded
      at 8c50307 to 1e-13).
    """

    # render_fps is set per env to 1 / control period: a recorded video (one frame per step,
    # gymnasium's RecordVideo) plays in real time
    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 1000}  # noqa: RUF012
    HUMAN_FPS = 30  # the human window's refresh rate [Hz]; the sim runs in real time
    # the keys of ``info`` (swm_gym.envs.layout.INFO_FIELDS)
    info_keys: ClassVar[tuple[str, ...]] = tuple(f.key for f in INFO_FIELDS)

    def __init__(self, render_mode: str | None = None, **kwargs: Any):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: must be one of {self.metadata['render_modes']}")
        self.cfg = _config(kwargs)
        self.render_mode = render_mode
        self._task = SWMBatch(self.cfg, 1)
        self.observation_space, self.action_space = _spaces(self.cfg)
        self._action_shape = self.action_space.shape
        self._bind_views()
        self.metadata = {**type(self).metadata, "render_fps": round(1.0 / self.dt)}
        self._trace: list[np.ndarray] = []
        self._fig: Any = None
        self._window: Any = None
        self._clock: tuple[float, float, float] | None = None  # wall, sim time, last shown
        self.shown_frames = 0  # frames the human window has shown

    @property
    def dt(self) -> float:
        """The control period [s]: one step of the env."""
        return float(self._task.dt)

    _VIEWS = ("_action", "_obs", "_reward", "_info_items")

    def _bind_views(self) -> None:
        # views into the batch's arrays for the hot path (rebuilt after unpickling: a pickled
        # view is a copy)
        t = self._task
        self._action = t.actions[0]  # env 0's row of the kernel's action buffer
        self._obs = t.out.obs[0]
        self._reward = t.out.reward
        # (key, view of env 0's value, is a vector) in the order of INFO_FIELDS; .item() gives
        # a Python float or int by the array's dtype
        self._info_items = [
            (f.key, t.info_value(f.key)[0], True)
            if f.shape != "scalar"
            else (f.key, t.info_value(f.key)[0:1], False)
            for f in INFO_FIELDS
        ]

    def __getstate__(self) -> dict:
        d = dict(self.__dict__)
        for key in (*self._VIEWS, "_fig", "_im", "_window"):
            d.pop(key, None)
        return d

    def __setstate__(self, d: dict) -> None:
        self.__dict__.update(d)
        self._fig = None
        self._window = None
        self._bind_views()

    @property
    def nominal_params(self) -> SWMParams:
        """The nominal parameters (what controllers may use; not the randomized plant)."""
        return self.cfg.params

    def set_external_torque(self, torque: np.ndarray | None) -> None:
        """Override the disturbance with a constant stator-frame torque (3,) [N m]; None
        restores the drawn disturbance."""
        if torque is None:
            self._task.external = None
            return
        t = np.asarray(torque, dtype=float)
        if t.shape != (3,) or not np.all(np.isfinite(t)):
            raise ValueError(f"external torque must be a finite (3,) array, got {t!r}")
        self._task.external = t[None]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        seed = check_seed(seed)  # numpy integers too; one message for the rest
        super().reset(seed=seed)
        if seed is None and not hasattr(self, "_seeded"):
            seed = int(self.np_random.integers(2**63 - 1))
        self._seeded = True
        self._task.reset(np.array([0]), [seed], options)
        self._trace = [self._trace_row()]
        self._clock = None
        obs = self._task.observe()[0]
        return obs, {
            "disturbance_kind": self._task.dist_kind[0],
            "spin_rate_cmd": float(self._task.out.spin_rate_cmd[0]),
        }

    def step(self, action):
        self._action[...] = _check_shape(action, self._action_shape)
        self._task.advance()
        # info from the declared fields, through views bound once in __init__ (hot path)
        info: dict[str, Any] = {
            k: (v.copy() if vector else v.item()) for k, v, vector in self._info_items
        }
        code = info["termination"]
        if self.render_mode is not None:
            self._trace.append(self._trace_row())
            if len(self._trace) > 2 * self.metadata["render_fps"]:
                self._trace = self._trace[-self.metadata["render_fps"] :]
            if self.render_mode == "human":
                self.render()
        return self._obs.astype(np.float32), self._reward.item(), code > 0, False, info

    def true_state(self) -> TrueState:
        """The true state (batch of 1; privileged: for analysis and metrics, not policies)."""
        return self._task.true_state()

    def _trace_row(self) -> np.ndarray:
        t = self._task
        now = t.state.k[0] * t.dt
        tg = t.targets(np.array([now]))[0]
        return np.array([now, *t.state.euler[0, :2], *tg, t.state.euler[0, 2]])

    def _frame(self) -> np.ndarray:
        g = self.cfg.params.geometry
        t = self._task
        tr = np.array(self._trace[-self.metadata["render_fps"] :])  # the last second
        return render_frame(
            quat_to_matrix(t.state.quat[0]),
            g.stator_axes,
            g.rotor_axes,
            t.last_currents[0],
            tr[:, 0],
            tr[:, 1:3],
            tr[:, 3:5],
            spin_rate=_mean_rate(tr[:, 0], tr[:, 5], 0.1),
            spin_rate_cmd=float(t.out.spin_rate_cmd[0]),
            band_deg=0.1,
            current_scale=float(self.cfg.params.coils.u_sat),
        )

    def render(self):
        """rgb_array: the labelled frame of now. human: the sim kept at real time (the step
        sleeps while it is ahead of the wall clock) and the window refreshed at HUMAN_FPS,
        so that it keeps up with the 1 kHz steps (pygame if installed, else matplotlib)."""
        if self.render_mode is None:
            return None
        if self.render_mode == "rgb_array":
            return self._frame()
        wall, sim = time.perf_counter(), float(self._trace[-1][0])
        if self._clock is None:
            self._clock = (wall, sim, -math.inf)
        wall0, sim0, shown = self._clock
        ahead = (sim - sim0) - (wall - wall0)
        if ahead > 0:
            time.sleep(ahead)
        if wall - shown < 1.0 / self.HUMAN_FPS:
            return None
        self._clock = (wall0, sim0, wall)
        self._show(self._frame())
        return None

    def _show(self, frame: np.ndarray) -> None:
        pg: Any = None
        try:
            import pygame as pg
        except ImportError:
            pass
        if pg is not None and self._window is None:
            try:
                pg.display.init()
                self._window = pg.display.set_mode(frame.shape[1::-1])
                pg.display.set_caption("SWM")
            except pg.error:  # no display (headless): matplotlib, or nothing
                pg = None
        if pg is not None and self._window is not None:
            self.shown_frames += 1
            pg.event.pump()
            surf = pg.surfarray.make_surface(np.transpose(frame, (1, 0, 2)))
            self._window.blit(surf, (0, 0))
            pg.display.flip()
            return
        try:
            import matplotlib.pyplot as plt
        except ImportError:  # no display library: keep running headless
            return
        self.shown_frames += 1
        if self._fig is None:
            self._fig = plt.figure("SWM")
            self._im = self._fig.add_subplot(111).imshow(frame)
            self._fig.axes[0].axis("off")
        else:
            self._im.set_data(frame)
        plt.pause(0.001)

    def close(self):
        if self._fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
            self._fig = None
        if self._window is not None:
            import pygame

            pygame.display.quit()
            self._window = None


class SWMVectorEnv(VectorEnv):
    """Native batched SWM-v0: N motors in one kernel call (same task as :class:`SWMEnv`).

    Autoreset mode NEXT_STEP: the step after an episode ends resets that env and returns its
    first observation with reward 0. Sub-env i reset with ``seed=s`` equals
    ``SWMEnv.reset(seed=s + i)``. With SB3, wrap it with an adapter that exposes SB3's
    VecEnv API (docs/envs.md) or use ``make_vec_env(lambda: gym.make("SWM-v0"), n_envs)``.
    ``num_threads`` ("auto", or an int; default ``$SWM_GYM_THREADS`` or "auto"): the kernel's
    threading policy (physics.threads: serial below 64 envs, else the faster of serial and
    threaded, re-measured as the machine's load changes; identical results either way).
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}  # noqa: RUF012

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int = 2000,
        render_mode: str | None = None,
        num_threads: int | str | None = None,
        **kwargs: Any,
    ):
        if render_mode is not None:
            raise ValueError("render_mode: the vector env does not render; use SWMEnv")
        if not (isinstance(num_envs, int) and num_envs >= 1):
            raise ValueError(f"num_envs: must be a positive int, got {num_envs!r}")
        self.cfg = _config(kwargs)
        self.num_envs = num_envs
        self.max_episode_steps = int(max_episode_steps)
        self.render_mode = None
        self._task = SWMBatch(self.cfg, num_envs, num_threads)
        self.single_observation_space, self.single_action_space = _spaces(self.cfg)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._autoreset = np.zeros(num_envs, dtype=bool)
        self._elapsed = np.zeros(num_envs, dtype=np.int64)

    @property
    def nominal_params(self) -> SWMParams:
        return self.cfg.params

    def set_external_torque(self, torque: np.ndarray | None) -> None:
        """Override the disturbances with torques (N, 3) [N m]; None restores them."""
        if torque is None:
            self._task.external = None
            return
        t = np.asarray(torque, dtype=float)
        if t.shape != (self.num_envs, 3) or not np.all(np.isfinite(t)):
            raise ValueError(f"external torque must be a finite ({self.num_envs}, 3) array")
        self._task.external = t

    def true_state(self) -> TrueState:
        """The true state of every sub-env (privileged: for analysis and metrics)."""
        return self._task.true_state()

    def get_state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """The env's complete state (arrays, JSON-able values), for checkpoints."""
        arrays, values = self._task.get_state()
        arrays["vector.autoreset"] = self._autoreset.copy()
        arrays["vector.elapsed"] = self._elapsed.copy()
        return arrays, values

    def set_state(self, arrays: dict[str, np.ndarray], values: dict[str, Any]) -> None:
        """Restore :meth:`get_state`; the run continues as if never interrupted."""
        arrays = dict(arrays)
        ar = _counter(arrays.pop("vector.autoreset", None), "vector.autoreset", self.num_envs, 1)
        el = _counter(arrays.pop("vector.elapsed", None), "vector.elapsed", self.num_envs, 10**9)
        self._task.set_state(arrays, values)
        self._autoreset[:] = ar
        self._elapsed[:] = el
        self._seeded = True

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
            if not hasattr(self, "_seeded"):
                base = int(np.random.SeedSequence().entropy) % (2**62)  # type: ignore[arg-type]
                seeds = [int(base) + i for i in range(self.num_envs)]
        elif isinstance(seed, list | tuple):
            if len(seed) != self.num_envs:
                raise ValueError(f"seed: expected {self.num_envs} seeds, got {len(seed)}")
            seeds = [check_seed(s) for s in seed]
        else:
            s0 = check_seed(seed)  # numpy integers too; one message for the rest
            seeds = [s0 + i for i in range(self.num_envs)]  # type: ignore[operator]
        options = dict(options or {})
        mask = _reset_mask(options.pop("reset_mask", None), self.num_envs)
        idx = np.arange(self.num_envs) if mask is None else np.flatnonzero(mask)
        if mask is not None and not hasattr(self, "_obs"):
            raise ValueError("options['reset_mask']: reset every env first (reset() without one)")
        self._seeded = True
        self._task.reset(idx, [seeds[i] for i in idx], options or None)
        self._autoreset[idx] = False
        self._elapsed[idx] = 0
        fresh = self._task.observe(idx)
        if mask is None:
            self._obs = fresh
        else:  # the envs not reset keep the observation they last returned
            self._obs = self._obs.copy()
            self._obs[idx] = fresh
        # the single env's reset info, per env (the disturbance kind drawn: None for none)
        info: dict[str, np.ndarray] = {
            "disturbance_kind": np.array(self._task.dist_kind, dtype=object),
            "spin_rate_cmd": self._task.out.spin_rate_cmd.copy(),
        }
        if mask is not None:  # Gymnasium's convention: "_key" marks the envs the key is for
            info |= {f"_{k}": mask.copy() for k in list(info)}
        return self._obs.copy(), info

    def step(self, actions):
        a = _check_shape(actions, self._task.actions.shape)
        t = self._task
        done_idx = np.flatnonzero(self._autoreset) if self._autoreset.any() else ()
        if len(done_idx):
            if not np.isfinite(a).all():  # refused before the autoreset changes anything
                raise ValueError(f"action contains non-finite values: {a.tolist()}")
            t.reset(done_idx, [None] * len(done_idx))
            self._elapsed[done_idx] = 0
        t.actions[...] = a
        active = np.logical_not(self._autoreset, out=t.active)
        out = t.advance()
        obs = out.obs.astype(np.float32)
        self._obs = obs
        info = t.info()
        self._elapsed += active
        if len(done_idx):
            reward = np.where(active, out.reward, 0.0)
            terminated = (out.termination > 0) & active
            truncated = (self._elapsed >= self.max_episode_steps) & active & ~terminated
        else:
            reward = out.reward.copy()
            terminated = out.termination > 0
            truncated = (self._elapsed >= self.max_episode_steps) & ~terminated
        self._autoreset = terminated | truncated
        return obs, reward, terminated, truncated, info


def _mean_rate(times: np.ndarray, angle: np.ndarray, window: float) -> float:
    """The mean rate of a wrapped angle over the last ``window`` seconds (the spin rate
    through the stepping ripple, whose instantaneous value swings through zero)."""
    k = np.flatnonzero(times >= times[-1] - window)
    if len(k) < 2:
        return 0.0
    a = np.unwrap(angle[k])
    return float((a[-1] - a[0]) / (times[k[-1]] - times[k[0]]))


def _reset_mask(mask: Any, n: int) -> np.ndarray | None:
    """Gymnasium's ``options["reset_mask"]``: a bool array (n,) with at least one True, or
    None; errors as Gymnasium's SyncVectorEnv raises them."""
    if mask is None:
        return None
    if not isinstance(mask, np.ndarray):
        raise TypeError(f"options['reset_mask'] must be a numpy array, got {type(mask)}")
    if mask.shape != (n,):
        raise ValueError(f"options['reset_mask'] must have shape ({n},), got {mask.shape}")
    if mask.dtype != np.bool_:
        raise TypeError(f"options['reset_mask'] must have dtype bool, got {mask.dtype}")
    if not mask.any():
        raise ValueError("options['reset_mask'] must have at least one True value")
    return mask


def nominal_params(env: gym.Env | VectorEnv) -> SWMParams:
    """Nominal parameters of an SWM env (wrappers allowed): the model controllers may use."""
    base: Any = env.unwrapped if hasattr(env, "unwrapped") else env
    return base.nominal_params


def true_state(env: gym.Env | VectorEnv) -> TrueState:
    """The true state of an SWM env (single or vector, wrappers allowed), batch-first:
    Euler angles (B, 3), rates (B, 3), target (B, 2), time (B,). Privileged: the harness
    computes its metrics from it; policies get observations only."""
    base: Any = env.unwrapped if hasattr(env, "unwrapped") else env
    return base.true_state()


SWMEnv.__doc__ = (SWMEnv.__doc__ or "").replace(
    "{OBS_TABLES}",
    "\n\n    ".join(markdown_table(m).replace("\n", "\n    ") for m in ("full", "orientation")),
)


def _counter(a: Any, key: str, n: int, hi: int) -> np.ndarray:
    """A restored per-env counter (or flag, ``hi`` = 1): (n,) integers in [0, hi]."""
    if not isinstance(a, np.ndarray) or a.shape != (n,) or a.dtype.kind not in "biu":
        shape = getattr(a, "shape", None)
        raise ValueError(f"env state: {key} must be ({n},) integers, got {shape}")
    if a.size and (int(a.min()) < 0 or int(a.max()) > hi):
        raise ValueError(f"env state: {key} must be in [0, {hi}]")
    return a
