"""The native vector env: N motors of the SWM task in one kernel call (:class:`SWMVectorEnv`,
the ``vector_entry_point`` of every registered id)."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from swm_gym.envs.render import task_frame, trace_row
from swm_gym.envs.seeding import check_seed
from swm_gym.envs.shell import check_action_shape, env_config, env_spaces
from swm_gym.envs.task import SWMBatch, TrueState
from swm_gym.physics.params import SWMParams

__all__ = ["SWMVectorEnv"]


class SWMVectorEnv(VectorEnv):
    """Native batched SWM-v0: N motors in one kernel call (same task as :class:`SWMEnv`).

    Autoreset mode NEXT_STEP: the step after an episode ends resets that env and returns its
    first observation with reward 0. Sub-env i reset with ``seed=s`` equals
    ``SWMEnv.reset(seed=s + i)``. With SB3, wrap it with an adapter that exposes SB3's
    VecEnv API (docs/envs.md) or use ``make_vec_env(lambda: gym.make("SWM-v0"), n_envs)``.
    ``num_threads`` ("auto", or an int; default ``$SWM_GYM_THREADS`` or "auto"): the kernel's
    threading policy (physics.binding: serial below 64 envs, else the faster of serial and
    threaded, re-measured as the machine's load changes; identical results either way).

    Examples:
        >>> import gymnasium as gym
        >>> import swm_gym
        >>> envs = gym.make_vec("SWM-v1", num_envs=4, vectorization_mode="vector_entry_point")
        >>> obs, info = envs.reset(seed=0)
        >>> obs.shape
        (4, 13)
    """

    # it renders its first env (rgb_array: that env's frame, as SWMEnv's)
    metadata = {  # noqa: RUF012
        "render_modes": ["rgb_array"],
        "render_fps": 1000,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int = 2000,
        render_mode: str | None = None,
        num_threads: int | str | None = None,
        **kwargs: Any,
    ):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(
                f"render_mode: the vector env renders its first env as 'rgb_array' (or None), "
                f"got {render_mode!r}; for a window use SWMEnv"
            )
        if not (isinstance(num_envs, int) and num_envs >= 1):
            raise ValueError(f"num_envs: must be a positive int, got {num_envs!r}")
        self.cfg = env_config(kwargs)
        self.num_envs = num_envs
        self.max_episode_steps = int(max_episode_steps)
        self.render_mode = render_mode
        self._task = SWMBatch(self.cfg, num_envs, num_threads)
        self.metadata = {**type(self).metadata, "render_fps": round(1.0 / self._task.dt)}
        self._trace: list[np.ndarray] = []
        self.single_observation_space, self.single_action_space = env_spaces(self.cfg)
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
        if self.render_mode is not None and (mask is None or mask[0]):
            self._record(reset=True)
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
        a = check_action_shape(actions, self._task.actions.shape)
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
        if self.render_mode is not None:
            self._record(reset=len(done_idx) > 0 and done_idx[0] == 0)
        return obs, reward, terminated, truncated, info

    def _record(self, reset: bool = False) -> None:
        # the render trace of the first env (restarted when that env resets)
        if reset:
            self._trace = []
        self._trace.append(trace_row(self._task, 0))
        fps = self.metadata["render_fps"]
        if len(self._trace) > 2 * fps:
            self._trace = self._trace[-fps:]

    def render(self) -> tuple[np.ndarray, ...] | None:
        """rgb_array: the frame of the first env now (as SWMEnv renders it), as Gymnasium's
        vector API returns frames (a tuple, here of one); None without a render mode."""
        if self.render_mode is None:
            return None
        fps = self.metadata["render_fps"]
        return (task_frame(self._task, self.cfg.params, self._trace, fps),)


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


def _counter(a: Any, key: str, n: int, hi: int) -> np.ndarray:
    """A restored per-env counter (or flag, ``hi`` = 1): (n,) integers in [0, hi]."""
    if not isinstance(a, np.ndarray) or a.shape != (n,) or a.dtype.kind not in "biu":
        shape = getattr(a, "shape", None)
        raise ValueError(f"env state: {key} must be ({n},) integers, got {shape}")
    if a.size and (int(a.min()) < 0 or int(a.max()) > hi):
        raise ValueError(f"env state: {key} must be in [0, {hi}]")
    return a
