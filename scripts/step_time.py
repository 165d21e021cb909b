"""The time of one unwrapped single-env step (SWM-v0, a constant action), best of ``--rounds``
rounds of ``--steps`` steps: the number to compare between two checkouts of the package, run
alternately in fresh processes on the same machine (each checkout with its own
``NUMBA_CACHE_DIR``, compiled first). ``swm-gym bench`` gives the ratios against references;
this is the quick A/B of a change to the step's kernel (physics.binding, "Compile time").

    python scripts/step_time.py --action 0.0
    cd ../other && PYTHONPATH=$PWD NUMBA_CACHE_DIR=$PWD/.nbcache python scripts/step_time.py
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import swm_gym  # noqa: F401  (registers the ids)


def step_time(env_id: str, action: float, steps: int, rounds: int) -> float:
    """Best per-step time [s] of ``env_id`` unwrapped under the constant ``action``."""
    env = gym.make(env_id).unwrapped
    env.reset(seed=0)
    a = np.full(env.action_space.shape, action, np.float32)
    for _ in range(3000):  # compile, warm up
        if any(env.step(a)[2:4]):
            env.reset()
    best = float("inf")
    for _ in range(rounds):
        t = time.perf_counter()
        for _ in range(steps):
            if any(env.step(a)[2:4]):
                env.reset()
        best = min(best, (time.perf_counter() - t) / steps)
    return best


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="SWM-v0")
    p.add_argument("--action", type=float, default=0.0, help="every entry of the action")
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--rounds", type=int, default=30)
    a = p.parse_args(argv)
    if a.steps < 1 or a.rounds < 1:
        p.error("--steps and --rounds must be >= 1")
    if not -1.0 <= a.action <= 1.0:
        p.error(f"--action must be in [-1, 1], got {a.action}")
    print(f"{a.env}: {step_time(a.env, a.action, a.steps, a.rounds) * 1e6:.2f} us per step")


if __name__ == "__main__":
    main()
