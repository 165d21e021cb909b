"""What the observer controllers' prediction substeps cost and change (issue 14's evidence).

The high-gain and extended-state observers predict the next period with the nominal model
integrated by RK4 at the env's substep rule (4 substeps per 1 ms). This script runs the
PD-based observer controllers with that default and with ``n_sub`` substeps instead, and
reports, for each:

- the act's cost against the env step at N = 16 and N = 1024 (closed loop, as ``swm-gym
  bench`` measures it: experiments.bench_controllers);
- the RMS tilt error on the quick suite's scenarios (the same 16 seeded episodes for both
  variants, seeds from 2000000) and the paired difference.

Nothing here changes a default: it measures what changing one would do.

    python scripts/observer_substeps.py --n-sub 2 --out docs/observer_substeps.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numpy as np

import swm_gym  # noqa: F401  (registers the ids)
from swm_gym.control.context import context_from_env
from swm_gym.control.registry import CONTROLLERS
from swm_gym.experiments.bench_controllers import _closed_loop
from swm_gym.experiments.harness import evaluate
from swm_gym.experiments.scenarios import env_kwargs
from swm_gym.experiments.suite import load_suite

# the PD-based observer controllers with the predictive torque (their factories take
# ``observer_params``; pid-scheduled-observer has the same structure)
NAMES = ("pid-observer", "pid-eso", "pid-eso-observer")


def _make(name: str, ctx, n_sub: int | None):
    opt = {} if n_sub is None else {"observer_params": {"n_sub": n_sub}}
    return CONTROLLERS[name].factory(ctx, name, **opt)


def costs(name: str, n_sub: int, sizes=(16, 1024), repeat: int = 5) -> dict:
    spec = CONTROLLERS[name]
    out = {}
    for N in sizes:
        row = {}
        for label, ns in (("default", None), (f"n_sub={n_sub}", n_sub)):
            env = gym.make_vec("SWM-v0", num_envs=N, **spec.env_overrides)
            obs, _ = env.reset(seed=0)
            pol = _make(name, context_from_env(env), ns)
            t_act, t_env = _closed_loop(pol, env, obs, max(5, 4000 // N), repeat, 20)
            env.close()
            row[label] = t_act / t_env
        out[str(N)] = row
    return out


def errors(name: str, n_sub: int, episodes: int = 16, seed: int = 2000000) -> dict:
    spec = CONTROLLERS[name]
    _, scenarios = load_suite("quick")
    out = {}
    for sc in scenarios:
        env = gym.make(sc.env_id, **{**env_kwargs(sc), **spec.env_overrides})
        ctx = context_from_env(env)
        env.close()
        a, b = _make(name, ctx, None), _make(name, ctx, n_sub)
        b.name = f"{name} (n_sub={n_sub})"
        res = evaluate([a, b], sc, episodes, seed)
        ea = np.array([e["rms_error_deg"] for e in res["policies"][a.name]["episodes"]])
        eb = np.array([e["rms_error_deg"] for e in res["policies"][b.name]["episodes"]])
        d = eb - ea
        out[sc.name] = {
            "default_rms_error_deg": float(ea.mean()),
            f"n_sub_{n_sub}_rms_error_deg": float(eb.mean()),
            "paired_difference_deg": float(d.mean()),
            "max_abs_episode_difference_deg": float(np.abs(d).max()),
        }
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n-sub", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    res = {n: {"cost": costs(n, args.n_sub), "quick_suite": errors(n, args.n_sub)} for n in NAMES}
    for n, r in res.items():
        c = {N: {k: round(v, 3) for k, v in row.items()} for N, row in r["cost"].items()}
        print(n, "act / env step:", c)
        for sc, e in r["quick_suite"].items():
            print(f"  {sc}: " + ", ".join(f"{k} {v:.6g}" for k, v in e.items()))
    if args.out:
        args.out.write_text(json.dumps({"n_sub": args.n_sub, "controllers": res}, indent=1))
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
