"""The training env's plumbing around the native batch: :class:`TimedVecEnv` (the env's
share of the wall time) and :class:`ConcatVecEnv` (a mixture's parts side by side as one
SB3 VecEnv). Needs the ``train`` extra (stable-baselines3)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

__all__ = ["ConcatVecEnv", "TimedVecEnv"]


class TimedVecEnv(VecEnvWrapper):
    """Measures the wall time spent in the env (step and reset) for the env's share of PPO."""

    def __init__(self, venv):
        super().__init__(venv)
        self.env_time = 0.0
        self.steps = 0

    def reset(self):
        t = time.perf_counter()
        out = self.venv.reset()
        self.env_time += time.perf_counter() - t
        return out

    def step_async(self, actions):
        t = time.perf_counter()
        self.venv.step_async(actions)
        self.env_time += time.perf_counter() - t

    def step_wait(self):
        t = time.perf_counter()
        out = self.venv.step_wait()
        self.env_time += time.perf_counter() - t
        self.steps += self.num_envs
        return out


class ConcatVecEnv(VecEnv):
    """Several SB3 VecEnvs side by side as one: envs ``[lo_k, hi_k)`` are ``venvs[k]``'s.
    The training mixture (``env_mixture``): each part runs its own env options (spin rate,
    disturbance, plant randomization...) and its own preprocessing (a residual base
    controller scheduled for that part's spin rate and control period). The parts must
    agree on the observation and action shapes; the observation bounds are their union."""

    def __init__(self, venvs: list):
        import gymnasium as gym

        if not venvs:
            raise ValueError("ConcatVecEnv: no envs")
        shapes = {(v.observation_space.shape, v.action_space.shape) for v in venvs}
        if len(shapes) != 1:
            raise ValueError(
                f"env_mixture: the parts have different observation / action shapes {shapes}"
            )
        high = np.max([v.observation_space.high for v in venvs], axis=0)
        obs_space = gym.spaces.Box(-high, high, high.shape, np.float32)
        self.venvs = list(venvs)
        self.bounds = np.cumsum([0, *(v.num_envs for v in venvs)])
        super().__init__(sum(v.num_envs for v in venvs), obs_space, venvs[0].action_space)

    def _parts(self):
        return zip(self.venvs, self.bounds[:-1], self.bounds[1:], strict=True)

    def reset(self):
        return np.concatenate([v.reset() for v in self.venvs])

    def step_async(self, actions):
        for v, lo, hi in self._parts():
            v.step_async(actions[lo:hi])

    def step_wait(self):
        outs = [v.step_wait() for v in self.venvs]
        obs = np.concatenate([o[0] for o in outs])
        rew = np.concatenate([o[1] for o in outs])
        dones = np.concatenate([o[2] for o in outs])
        infos = [i for o in outs for i in o[3]]
        return obs, rew, dones, infos

    def close(self):
        for v in self.venvs:
            v.close()

    def _where(self, indices) -> list[tuple[Any, int]]:
        if indices is None:
            idx = list(range(self.num_envs))
        elif isinstance(indices, int):
            idx = [indices]
        else:
            idx = list(indices)
        out = []
        for i in idx:
            k = int(np.searchsorted(self.bounds, i, side="right")) - 1
            if not 0 <= k < len(self.venvs):
                raise IndexError(f"env index {i} out of range [0, {self.num_envs})")
            out.append((self.venvs[k], int(i - self.bounds[k])))
        return out

    def get_attr(self, attr_name, indices=None):
        return [v.get_attr(attr_name, j)[0] for v, j in self._where(indices)]

    def set_attr(self, attr_name, value, indices=None):
        for v, j in self._where(indices):
            v.set_attr(attr_name, value, j)

    def env_method(self, method_name, *args, indices=None, **kwargs):
        return [v.env_method(method_name, *args, indices=j, **kwargs)[0]
                for v, j in self._where(indices)]  # fmt: skip

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [v.env_is_wrapped(wrapper_class, j)[0] for v, j in self._where(indices)]

    def seed(self, seed=None):
        """Env i of the whole is seeded ``seed + i`` (SB3's convention; PPO calls this)."""
        out = []
        for v, lo, _ in self._parts():
            out += v.seed(None if seed is None else seed + int(lo))
        return out
