"""Stable-Baselines3 adapter for the native batched env (needs the ``train`` extra).

SB3 expects its own ``VecEnv`` API (same-step autoreset, ``terminal_observation`` in the
info of a finished env, ``TimeLimit.truncated``). :class:`SWMSB3VecEnv` runs N motors on the
batched task of :class:`swm_gym.envs.SWMVectorEnv` and provides exactly that, so PPO steps
N envs with one kernel call instead of N Python envs. Wrap it in SB3's ``VecMonitor`` for
episode statistics. Alternative without the adapter:
``make_vec_env(lambda: gymnasium.make("SWM-v0"), n_envs=N)``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from swm_gym.envs import SWMVectorEnv
from swm_gym.envs.seeding import check_seed

__all__ = ["SWMSB3VecEnv"]


class SWMSB3VecEnv(VecEnv):
    """N SWM motors as an SB3 VecEnv (same-step autoreset; truncation at max_episode_steps).

    Sub-env i seeded by ``seed(s)`` + reset behaves as ``gym.make("SWM-v0").reset(seed=s+i)``
    followed by steps, with ``reset()`` called as soon as an episode ends.
    """

    def __init__(self, num_envs: int, max_episode_steps: int = 2000, **env_kwargs: Any):
        self.venv = SWMVectorEnv(
            num_envs=num_envs, max_episode_steps=max_episode_steps, **env_kwargs
        )
        super().__init__(
            num_envs, self.venv.single_observation_space, self.venv.single_action_space
        )
        self._actions: np.ndarray | None = None
        self._elapsed = np.zeros(num_envs, dtype=np.int64)
        self.max_episode_steps = max_episode_steps

    def seed_envs(self, seeds: list[int]) -> None:
        """Seed sub-env i with ``seeds[i]`` at the next reset (SB3's ``seed(s)`` gives
        ``s + i``; the trainer passes independent streams, envs.seeding.spawn_seeds)."""
        if len(seeds) != self.num_envs:
            raise ValueError(f"seed_envs: {len(seeds)} seeds for {self.num_envs} envs")
        self._seeds = [check_seed(s) for s in seeds]

    def reset(self) -> np.ndarray:
        if all(s is None for s in self._seeds):
            obs, _ = self.venv.reset()
        else:
            obs, _ = self.venv.reset(seed=list(self._seeds))
        self._reset_seeds()
        self._elapsed[:] = 0
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        a = np.asarray(actions, dtype=np.float64)
        want = (self.num_envs, self.venv.cfg.action_dim)
        if a.shape != want:  # checked here: the compiled kernel does not check bounds
            raise ValueError(f"actions have shape {a.shape}, expected {want}")
        self._actions = a

    def step_wait(self):
        task = self.venv._task
        a = self._actions
        if not np.isfinite(a).all():
            raise ValueError("actions contain non-finite values")
        out = task.step(a)
        obs = out.obs.astype(np.float32)
        rewards = out.reward.astype(np.float32)
        terminated = out.termination > 0
        self._elapsed += 1
        truncated = (self._elapsed >= self.max_episode_steps) & ~terminated
        dones = terminated | truncated
        # the single env's step info, per env (of the finished step: before any reset)
        # (per key one tolist of the scalar arrays, rows of the others: no per-item calls)
        arrays = task.info()
        cols = [v.tolist() if v.ndim == 1 else list(v) for v in arrays.values()]
        keys = list(arrays)
        infos: list[dict] = [dict(zip(keys, row, strict=True)) for row in zip(*cols, strict=True)]
        done_idx = np.flatnonzero(dones)
        if len(done_idx):
            for i in done_idx:
                infos[i]["terminal_observation"] = obs[i].copy()
                infos[i]["TimeLimit.truncated"] = bool(truncated[i])
            task.reset(done_idx, [None] * len(done_idx))
            obs[done_idx] = task.observe(done_idx)
            self._elapsed[done_idx] = 0
        return obs, rewards, dones, infos

    def close(self) -> None:
        return None

    def get_state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """The complete state (arrays, JSON-able values) for checkpoints."""
        arrays, values = self.venv.get_state()
        arrays["sb3.elapsed"] = self._elapsed.copy()
        return arrays, values

    def set_state(self, arrays: dict[str, np.ndarray], values: dict[str, Any]) -> None:
        arrays = dict(arrays)
        el = arrays.pop("sb3.elapsed", None)
        if not isinstance(el, np.ndarray) or el.shape != self._elapsed.shape:
            raise ValueError(f"env state: sb3.elapsed must be ({self.num_envs},) integers")
        if el.dtype.kind not in "iu" or (el.size and not 0 <= el.min() <= el.max() <= 10**9):
            raise ValueError("env state: sb3.elapsed must be integers in [0, 1e9]")
        self.venv.set_state(arrays, values)
        self._elapsed[:] = el

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self.venv, attr_name)] * len(self._idx(indices))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        raise AttributeError("SWMSB3VecEnv: set the option when creating the env")

    def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list[Any]:
        return [getattr(self.venv, method_name)(*args, **kwargs) for _ in self._idx(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._idx(indices))

    def _idx(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)
