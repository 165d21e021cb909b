"""Where a controller's nominal error comes from: the stress suite's `nominal` scenario (SWM-v1,
mixed random torques of bound 0.2 N m, 1 s, steady window the last 0.5 s) with the sensor made
exact, the disturbance switched off, both, and each disturbance kind alone, on the same tuning
episodes (seeds 10,000,000..; docs/controllers.md, "The MPC's error budget"). Prints the mean
steady RMS error [deg] and RMS feedback torque [N m] per case and controller.

    python scripts/error_budget.py [--policies mpc,pid-kalman] [--episodes 16]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import numpy as np

from swm_gym.experiments.harness import evaluate
from swm_gym.experiments.policies import make_policies
from swm_gym.experiments.suite_file import find_scenario

KINDS = ("step", "multistep", "sinusoid", "ou", "impulse")
CASES = [
    ("nominal", {}),
    ("exact sensor", {"sensor_model": "privileged"}),
    ("no disturbance", {"disturbance": None}),
    ("exact sensor, no disturbance", {"sensor_model": "privileged", "disturbance": None}),
    *((f"{k} only", {"disturbance": k}) for k in KINDS),
]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policies", default="mpc,pid-kalman")
    ap.add_argument("--episodes", type=int, default=16)
    ap.add_argument("--seed", type=int, default=10_000_000)
    args = ap.parse_args(argv)
    base = find_scenario("stress:nominal")
    names = args.policies.split(",")
    print("| case | " + " | ".join(f"`{n}` error [deg] | `{n}` torque [N m]" for n in names) + " |")
    print("|---|" + "---|---|" * len(names))
    for k, (label, kw) in enumerate(CASES):
        t0 = time.perf_counter()
        sc = dataclasses.replace(base, env_kwargs={**base.env_kwargs, **kw}, name=label)
        res = evaluate(make_policies(names, sc), sc, episodes=args.episodes, seed=args.seed)
        cells = []
        for n in names:
            m = res["policies"][n]
            err = np.mean([ep["rms_error_deg"] for ep in m["episodes"]])
            cells += [f"{err:.4f}", f"{m['rms_feedback_torque_nm']:.3f}"]
        print(f"| {label} | " + " | ".join(cells) + " |", flush=True)
        dt = time.perf_counter() - t0
        print(f"case {k + 1}/{len(CASES)} done in {dt:.0f} s", file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
