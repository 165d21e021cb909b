"""Gymnasium environments of the spherical wheel motor: the single env (:class:`SWMEnv`, the
entry point of ``SWM-v1``, ``SWMTrack-v1`` and the others) and the accessors of any SWM env.

The single env and the native vector env (swm_gym.envs.vector_env.SWMVectorEnv) are thin
shells over one batched task (:class:`swm_gym.envs.task.SWMBatch`), which calls the compiled
step; neither holds a copy of the dynamics. Index tables: docs/envs.md.
"""

from __future__ import annotations

import math
import os
import sys
import time
import warnings
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium.vector import VectorEnv

from swm_gym.envs.config import TaskConfig
from swm_gym.envs.layout import INFO_FIELDS, markdown_table
from swm_gym.envs.options import options_table
from swm_gym.envs.render import task_frame, trace_row
from swm_gym.envs.seeding import check_seed
from swm_gym.envs.shell import check_action_shape, env_config, env_spaces
from swm_gym.envs.task import SWMBatch, TrueState
from swm_gym.envs.vector_env import SWMVectorEnv
from swm_gym.physics.params import SWMParams

__all__ = ["SWMEnv", "SWMVectorEnv", "TrueState", "nominal_params", "true_state"]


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
    r = 1/(1 + (e/error_scale_deg)^2) - effort_weight mean(a^2), e the inclination error (the
    norm of the alpha, beta errors); in [-0.05, 1] at the defaults. A terminating step gives -1.
    The stages and their numpy reference: swm_gym.envs.reward. Terms:
    ``info["reward_tracking"]``, ``info["reward_effort"]``.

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
    3 non_finite, 4 over_temperature: a coil pair past its insulation limit, with the thermal
    model of SWMPhysical-v1; names in ``swm_gym.envs.layout.TERMINATION_NAMES``). Truncated
    after 2000 steps (2 s) by the registration's ``max_episode_steps``.

    ## Disturbances
    ``disturbance`` in step (the paper's case), multistep, sinusoid, ou, impulse, mixed
    (default) or None; bound ``disturbance_max`` = 0.05 N m, axis in the XY plane
    (``disturbance_axes="xyz"`` for any). :meth:`set_external_torque` overrides it from outside.
    The torque applied is ``info["privileged_external_torque"]``: privileged, for analysis only;
    policies must not read it.

    ## Arguments
    ``render_mode`` ("rgb_array", "human" or None), and the task options, each declared once
    in swm_gym.envs.config.TaskConfig (this table is generated from it):

    {ARGUMENTS}

    Episode length: ``gym.make(..., max_episode_steps=N)`` (2000); set ``horizon_steps`` to N
    too if the disturbance events should be spread over an episode of another length. Unknown
    keywords raise TypeError; impossible values ValueError naming the option
    (docs/reliability.md).

    ## Example
    >>> import gymnasium as gym
    >>> import numpy as np
    >>> import swm_gym
    >>> env = gym.make("SWM-v1")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.action_space.shape
    ((13,), (2,))
    >>> obs, reward, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
    >>> bool(terminated), round(float(info["spin_rate_cmd"]), 2)  # 187.5 rpm [rad/s]
    (False, 19.63)

    ## Version History
    - v1 (``SWM-v1``, ``SWMTrack-v1``; the documented default): every observation through the
      sensor model, full state included (``sensor_model="measured"``); one random stream per
      purpose (``rng_streams="independent"``), so the clean twin of an episode is exact; the
      actuation delay delays the inclination command only (``latency_rule=
      "inclination_only"``). docs/envs.md, "Versions".
    - ``SWMPhysical-v1``: the physical plant's second pass (docs/model.md §12): the stator's
      iron cores (their torque curve, inductance, PM-iron cogging, iron-loss drag), the coils'
      heating (R(T), over-temperature), v1's rules.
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
        self.cfg = env_config(kwargs)
        self.render_mode = render_mode
        self._task = SWMBatch(self.cfg, 1)
        self.observation_space, self.action_space = env_spaces(self.cfg)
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
        self._action[...] = check_action_shape(action, self._action_shape)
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
        return trace_row(self._task)

    def _frame(self) -> np.ndarray:
        return task_frame(self._task, self.cfg.params, self._trace, self.metadata["render_fps"])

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
            if _headless():  # SDL would probe for a display and print an XDG error
                os.environ["SDL_VIDEODRIVER"] = "dummy"
                warnings.warn(
                    "render_mode='human': no display (DISPLAY/WAYLAND_DISPLAY unset); the "
                    "window is drawn offscreen. Use render_mode='rgb_array' for frames.",
                    stacklevel=3,
                )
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


def _headless() -> bool:
    """Linux without a display server and no SDL video driver chosen."""
    return (
        sys.platform.startswith("linux")
        and not os.environ.get("DISPLAY")
        and not os.environ.get("WAYLAND_DISPLAY")
        and not os.environ.get("SDL_VIDEODRIVER")
    )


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


SWMEnv.__doc__ = (
    (SWMEnv.__doc__ or "")
    .replace(
        "{OBS_TABLES}",
        "\n\n    ".join(markdown_table(m).replace("\n", "\n    ") for m in ("full", "orientation")),
    )
    .replace("{ARGUMENTS}", options_table(TaskConfig).replace("\n", "\n    "))
)
