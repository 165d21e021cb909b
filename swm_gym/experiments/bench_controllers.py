"""What the classical controllers cost next to the env they drive (issue 14), measured in one
process so that both see the same machine load.

- :func:`controller_costs`: per controller and batch size N, the time of one ``act`` and of
  one step of the vector env the controller runs on (``gym.make_vec(env_id, num_envs=N,
  **env_overrides)``), and their ratio, in closed loop (each act on the env's last
  observation, each step with the controller's actions: both on the states the controller
  produces), after a warm-up (compilation, the thread policies' probes). Each timed run is
  ``steps`` periods; the best of ``repeat`` runs counts, separately for act and step (the
  machine may be shared: the best run is the least disturbed one).
- :func:`evaluate_ratio`: the wall time of the harness (experiments.harness.evaluate, what
  ``swm-gym evaluate --policies NAME`` runs before it writes the results) for a controller
  against the ``spin-only`` baseline on the same episodes, alternately, best of ``repeat``.

Timings are benchmarks, not tests: nothing here asserts a number. ``python -m
swm_gym.experiments.bench_controllers`` prints both as a table (docs/controllers.md,
"Compiled controllers").
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

import swm_gym  # noqa: F401  (registers the ids)
from swm_gym.control.context import context_from_env
from swm_gym.control.registry import CONTROLLERS, make_controller

__all__ = ["controller_costs", "evaluate_ratio", "markdown"]


class _Loop:
    """A controller in closed loop with its env, one period per :meth:`period`."""

    def __init__(self, pol: Any, env: Any, obs: np.ndarray):
        self.pol, self.env, self.obs = pol, env, obs
        self.state = pol.init_state(env.num_envs)
        self.done = np.zeros(env.num_envs, dtype=bool)

    def period(self) -> tuple[float, float]:
        """(act, step) seconds of one period; finished episodes restart first (NEXT_STEP
        autoreset: the step after the end returns the new episode's observation)."""
        if self.done.any():
            self.state = self.pol.restart(self.state, np.flatnonzero(self.done))
        t0 = time.perf_counter()
        a, self.state = self.pol.act(self.obs, self.state)
        t1 = time.perf_counter()
        self.obs, _, te, tr, _ = self.env.step(a)
        t2 = time.perf_counter()
        self.done = te | tr
        return t1 - t0, t2 - t1


def _closed_loop(
    pol: Any, env: Any, obs: np.ndarray, calls: int, repeat: int, warmup: int
) -> tuple[float, float]:
    """Best over ``repeat`` runs of ``calls`` periods of the mean act and step times [s]."""
    loop = _Loop(pol, env, obs)
    for _ in range(warmup):
        loop.period()
    t_act = t_env = float("inf")
    for _ in range(repeat):
        s_act = s_env = 0.0
        for _ in range(calls):
            da, de = loop.period()
            s_act += da
            s_env += de
        t_act = min(t_act, s_act / calls)
        t_env = min(t_env, s_env / calls)
    return t_act, t_env


def _env_id(name: str) -> str:
    # the voltage-mode drive needs the coil model: it runs on the physical plant
    return (
        "SWMPhysical-v0"
        if CONTROLLERS[name].env_overrides.get("action_mode") == "voltage"
        else "SWM-v0"
    )


def controller_costs(
    names: Sequence[str] | None = None,
    sizes: Sequence[int] = (16, 1024),
    steps: int | None = None,
    repeat: int = 5,
    backend: str = "compiled",
    warmup: int = 20,
    env_options: dict | None = None,
) -> dict:
    """Act and env-step times of controllers (module doc).

    Args:
        names: controllers of the registry (default: all).
        sizes: batch sizes N.
        steps: periods per timed run (default: about 4000 env-steps' worth, at least 5).
        repeat: timed runs of each; the best counts.
        backend: the controllers' backend ("compiled" or "numpy", the reference).
        warmup: closed-loop periods before timing (compilation, thread-policy probes).
        env_options: env options for every env (e.g. a declared latency, which sets how many
            model periods a delay predictor runs per act).

    Returns:
        ``{"sizes": [...], "backend": ..., "machine": {...}, "controllers": {name: {N:
        {"act_us", "env_step_us", "ratio"}}}}`` (times per call in microseconds).
    """
    names = list(CONTROLLERS) if names is None else list(names)
    for n in names:
        if n not in CONTROLLERS:
            raise ValueError(f"unknown controller {n!r}; known: {', '.join(CONTROLLERS)}")
    out: dict[str, Any] = {
        "sizes": [int(s) for s in sizes],
        "backend": backend,
        "repeat": int(repeat),
        "env_options": dict(env_options or {}),
        "machine": {
            "python": platform.python_version(),
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
            "numpy": np.__version__,
        },
        "controllers": {},
    }
    for name in names:
        spec = CONTROLLERS[name]
        per: dict[int, dict[str, float]] = {}
        for N in sizes:
            calls = steps if steps is not None else max(5, 4000 // N)
            kw = {**(env_options or {}), **spec.env_overrides}
            env: Any = gym.make_vec(_env_id(name), num_envs=N, **kw)
            obs, _ = env.reset(seed=0)
            pol = make_controller(name, context_from_env(env), backend=backend)
            t_act, t_env = _closed_loop(pol, env, obs, calls, repeat, warmup)
            env.close()
            per[int(N)] = {
                "act_us": t_act * 1e6,
                "env_step_us": t_env * 1e6,
                "ratio": t_act / t_env,
            }
        out["controllers"][name] = per
    return out


def evaluate_ratio(
    policy: str = "pid",
    baseline: str = "spin-only",
    scenario: str = "paper_fig9",
    episodes: int = 16,
    seed: int = 0,
    repeat: int = 3,
) -> dict:
    """Wall time of the harness's evaluate for ``policy`` and ``baseline`` on the same
    episodes (one policy per evaluate call, as ``swm-gym evaluate --policies NAME``), timed
    alternately, best of ``repeat`` (the first call of each compiles or loads caches and
    is not timed).

    Returns:
        ``{"policy", "baseline", "scenario", "episodes", "seed", "policy_s", "baseline_s",
        "ratio"}``.
    """
    from swm_gym.experiments.harness import evaluate, load_scenario, make_policies

    sc = load_scenario(scenario)

    def run(name: str) -> float:
        pols = make_policies(name, sc)
        t0 = time.perf_counter()
        evaluate(pols, sc, episodes, seed)
        return time.perf_counter() - t0

    run(policy)
    run(baseline)
    t_pol = t_base = float("inf")
    for _ in range(repeat):
        t_pol = min(t_pol, run(policy))
        t_base = min(t_base, run(baseline))
    return {
        "policy": policy,
        "baseline": baseline,
        "scenario": scenario,
        "episodes": int(episodes),
        "seed": int(seed),
        "policy_s": t_pol,
        "baseline_s": t_base,
        "ratio": t_pol / t_base,
    }


def markdown(costs: list[dict], evaluate: dict | None = None) -> str:
    """A table of :func:`controller_costs` results (one per backend, same sizes) and,
    optionally, an :func:`evaluate_ratio` line."""
    sizes = costs[0]["sizes"]
    head = " | ".join(f"{c['backend']} N={n}" for c in costs for n in sizes)
    lines = [f"| controller | {head} |", "|---" * (1 + len(costs) * len(sizes)) + "|"]
    for name in costs[0]["controllers"]:
        cells = []
        for c in costs:
            for n in sizes:
                v = c["controllers"][name][n]
                cells.append(f"{v['ratio']:.2f} ({v['act_us']:.0f} / {v['env_step_us']:.0f} us)")
        lines.append(f"| `{name}` | " + " | ".join(cells) + " |")
    if evaluate is not None:
        lines.append("")
        lines.append(
            f"evaluate {evaluate['policy']} / {evaluate['baseline']} on {evaluate['scenario']} "
            f"({evaluate['episodes']} episodes): {evaluate['policy_s']:.2f} s / "
            f"{evaluate['baseline_s']:.2f} s = {evaluate['ratio']:.2f}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """``python -m swm_gym.experiments.bench_controllers``: the act / env-step ratios of the
    controllers per backend (a Markdown table: ratio (act / step us)) and the evaluate ratio;
    ``--json PATH`` also writes the raw results."""
    import argparse
    import json

    ap = argparse.ArgumentParser(prog="python -m swm_gym.experiments.bench_controllers")
    ap.add_argument("--names", default=None, help="comma list of controllers (default: all)")
    ap.add_argument("--sizes", default="16,1024")
    ap.add_argument("--backends", default="numpy,compiled")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--no-evaluate", action="store_true")
    ap.add_argument("--json", default=None)
    ap.add_argument(
        "--env-options", default="{}", help="env options as JSON, e.g. '{\"actuation_delay\": 2.0}'"
    )
    args = ap.parse_args(argv)
    try:
        env_options = json.loads(args.env_options)
    except json.JSONDecodeError as e:
        ap.error(f"--env-options: not JSON ({e})")
    if not isinstance(env_options, dict):
        ap.error(f"--env-options: must be a JSON object of env options, got {args.env_options!r}")
    names = args.names.split(",") if args.names else None
    sizes = [int(s) for s in args.sizes.split(",")]
    costs = [
        controller_costs(names, sizes, repeat=args.repeat, backend=b, env_options=env_options)
        for b in args.backends.split(",")
    ]
    ev = None if args.no_evaluate else evaluate_ratio()
    print(markdown(costs, ev))
    if args.json:
        from pathlib import Path

        Path(args.json).write_text(json.dumps({"costs": costs, "evaluate": ev}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
