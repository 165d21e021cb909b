"""The fused kernel of ``pid-predicted`` against the composition it replaces, and both against
the env step, on 64 envs, timed alternately in one run, best of ``--repeat``
(docs/controllers.md, "Cost"). Without latency and with the stress suite's ``latency_3``
(2 periods of actuation delay, 1 of sensing).

    python scripts/predictor_cost.py --repeat 5
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym

import swm_gym  # noqa: F401  (registers the ids)
from swm_gym.control.context import context_from_env
from swm_gym.control.registry import make_controller

CASES = {"no latency": {}, "latency_3": {"actuation_delay": 2.0, "sensing_delay": 1}}


def _time(fn, calls: int) -> float:
    t = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - t) / calls


def _case(opts: dict, num_envs: int, calls: int, repeat: int) -> dict[str, float]:
    env = gym.make_vec("SWM-v1", num_envs=num_envs, action_mode="torque",
                       observation_mode="full", **opts)  # fmt: skip
    obs, _ = env.reset(seed=0)
    ctx = context_from_env(env)
    fused = make_controller("pid-predicted", ctx)
    composed = make_controller("pid-predicted", ctx)
    if fused._kernel is None:
        raise RuntimeError("pid-predicted has no fused kernel here (compiled backend?)")
    composed._kernel = None
    box = {"obs": obs, "a": None, "sf": fused.init_state(num_envs),
           "sc": composed.init_state(num_envs)}  # fmt: skip

    def act_fused():
        box["a"], box["sf"] = fused.act(box["obs"], box["sf"])

    def act_composed():
        box["a"], box["sc"] = composed.act(box["obs"], box["sc"])

    def step():
        box["obs"] = env.step(box["a"])[0]

    act_fused(), act_composed(), step()  # compile and first calls
    best = {"fused": float("inf"), "composed": float("inf"), "env": float("inf")}
    for r in range(repeat):
        for key, fn in (("fused", act_fused), ("composed", act_composed), ("env", step)):
            best[key] = min(best[key], _time(fn, calls))
        print(f"  run {r + 1}/{repeat}", flush=True)
    env.close()
    return best


def measure(num_envs: int = 64, calls: int = 60, repeat: int = 5) -> dict:
    out = {}
    for case, opts in CASES.items():
        print(f"{case}: building and warming up ...", flush=True)
        b = out[case] = _case(opts, num_envs, calls, repeat)
        us = {k: f"{v * 1e6:.0f} us" for k, v in b.items()}
        print(f"{case}: fused {us['fused']}, composed {us['composed']}, env step {us['env']}; "
              f"fused / composed {b['fused'] / b['composed']:.2f}, "
              f"fused / env {b['fused'] / b['env']:.2f}, "
              f"composed / env {b['composed'] / b['env']:.2f}", flush=True)  # fmt: skip
    return out


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--envs", type=int, default=64)
    p.add_argument("--calls", type=int, default=60, help="calls per timed run")
    p.add_argument("--repeat", type=int, default=5)
    a = p.parse_args(argv)
    if a.envs < 1 or a.calls < 1 or a.repeat < 1:
        p.error("--envs, --calls and --repeat must be >= 1")
    measure(a.envs, a.calls, a.repeat)


if __name__ == "__main__":
    main()
