"""``swm-gym warmup``: compile ahead, into numba's on-disk cache, every kernel a first run
would otherwise compile on first use (the env's step, observation and spin schedule, the
vector env's threaded build, every registered controller), printing each as it goes.

After it, a fresh process loads them from the cache (seconds instead of about a minute per
env on a 2-core machine). The cache is numba's (``NUMBA_CACHE_DIR`` if set, else the
package's ``__pycache__``); an edit of the package's compiled sources recompiles once
(physics.numba_cache). ``make`` runs it when it sets up ``.venv``.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Iterator

import numpy as np

__all__ = ["warmup", "warmup_items"]


def _env_item(env_id: str, num_envs: int) -> Callable[[], None]:
    def run() -> None:
        import gymnasium as gym

        if num_envs == 1:
            env = gym.make(env_id)
            env.reset(seed=0)
            env.step(np.zeros(env.action_space.shape, dtype=np.float32))
        else:
            venv = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point")
            venv.reset(seed=0)
            for _ in range(12):  # the thread policy's probe compiles the threaded build
                venv.step(np.zeros(venv.action_space.shape, dtype=np.float32))

    return run


def _controller_item(name: str) -> Callable[[], None]:
    def run() -> None:
        import gymnasium as gym

        from swm_gym.control.context import context_from_env
        from swm_gym.control.registry import CONTROLLERS, make_controller

        spec = CONTROLLERS[name]
        volt = spec.env_overrides.get("action_mode") == "voltage"
        env_id = "SWMPhysical-v1" if volt else "SWM-v1"
        venv = gym.make_vec(
            env_id, num_envs=2, vectorization_mode="vector_entry_point", **spec.env_overrides
        )
        ctl = make_controller(name, context_from_env(venv))
        obs, _ = venv.reset(seed=0)
        state = ctl.init_state(2)
        for _ in range(3):
            a, state = ctl.act(obs, state)
            obs, *_ = venv.step(a)

    return run


def warmup_items(controllers: bool = True) -> Iterator[tuple[str, Callable[[], None]]]:
    """(label, compile step) of everything :func:`warmup` compiles, in order."""
    yield "env SWM-v1 (step, observation, spin schedule)", _env_item("SWM-v1", 1)
    yield "env SWMPhysical-v1", _env_item("SWMPhysical-v1", 1)
    yield "vector env SWM-v1, 64 envs (serial and threaded builds)", _env_item("SWM-v1", 64)
    if controllers:
        from swm_gym.control.registry import CONTROLLERS

        for name in CONTROLLERS:
            yield f"controller {name}", _controller_item(name)


def warmup(controllers: bool = True, log: Callable[[str], None] = print) -> list[dict]:
    """Compile (or load from the cache) each of :func:`warmup_items`; one line per item with
    its time and the total elapsed. Returns [{"item", "seconds"}]."""
    items = list(warmup_items(controllers))
    rows = []
    t_all = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        for k, (label, fn) in enumerate(items, 1):
            t0 = time.perf_counter()
            fn()
            dt = time.perf_counter() - t0
            rows.append({"item": label, "seconds": dt})
            elapsed = time.perf_counter() - t_all
            log(f"[{k}/{len(items)}] {label}: {dt:.1f} s; elapsed {elapsed:.0f} s")
    return rows
