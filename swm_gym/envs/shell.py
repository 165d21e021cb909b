"""What the two Gymnasium shells (envs.gym_envs.SWMEnv, envs.vector_env.SWMVectorEnv) share:
their config from keyword arguments, their spaces and the action's shape check."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from swm_gym.envs.config import TaskConfig, task_config

__all__ = ["check_action_shape", "env_config", "env_spaces"]


def env_config(kwargs: dict[str, Any]) -> TaskConfig:
    return task_config(kwargs, unknown_error=TypeError)  # (render_mode is taken before)


def env_spaces(cfg: TaskConfig) -> tuple[spaces.Box, spaces.Box]:
    act = spaces.Box(-1.0, 1.0, shape=(cfg.action_dim,), dtype=np.float32)
    h = cfg.layout.high.astype(np.float32)
    obs = spaces.Box(-h, h, dtype=np.float32)
    return obs, act


def check_action_shape(actions: Any, shape: tuple[int, ...]) -> np.ndarray:
    # the shape here; finiteness in the kernel, which refuses the step before it changes
    # anything (SWMBatch.advance): one pass over the actions it reads anyway
    a = actions if type(actions) is np.ndarray else np.asarray(actions, dtype=np.float64)
    if a.shape != shape:
        raise ValueError(f"action has shape {a.shape}, expected {shape}")
    return a
