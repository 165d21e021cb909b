"""Where a controller's nominal error comes from: the stress suite's `nominal` scenario (SWM-v1,
mixed random torques of bound 0.2 N m, 1 s, steady window the last 0.5 s) with the sensor made
exact, the disturbance switched off, both, and each disturbance kind alone, on the same tuning
episodes (seeds 10,000,000..; docs/controllers.md, "The MPC's error budget"). Prints the mean
steady RMS error [deg] and RMS feedback torque [N m] per case and controller. ``--scan``: instead,
`mpc` with its Kalman observer's design time (kalman_time) from 1 to 100 s, per disturbance kind,
and the mean over the kinds of each kind's best design (a referee who knows the kind).

    python scripts/error_budget.py [--policies mpc,pid-kalman] [--episodes 16] [--scan]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import numpy as np

from swm_gym.control.mpc import MPC
from swm_gym.control.registry import CONTROLLERS, ControllerSpec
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


SCAN_TIMES = (1.0, 3.0, 10.0, 30.0, 100.0)


def scan(base, episodes: int, seed: int) -> None:
    """`mpc` over SCAN_TIMES per disturbance kind (the script's doc)."""
    names = []
    for kt in SCAN_TIMES:
        name = f"mpc kalman_time={kt:g}"
        op = {"kalman": True, "substep_scale": 2.0, "kalman_time": kt}
        CONTROLLERS[name] = ControllerSpec(
            lambda ctx, n, op=op, **o: MPC(ctx, n, observer_params=op, **o),
            CONTROLLERS["mpc"].env_overrides,
            "mpc with another observer design time",
        )
        names.append(name)
    err: dict[str, dict[str, float]] = {n: {} for n in names}
    print("| kalman_time [s] | " + " | ".join(KINDS) + " | mean |")
    print("|---|" + "---|" * (len(KINDS) + 1))
    for k, kind in enumerate(KINDS):
        sc = dataclasses.replace(base, env_kwargs={**base.env_kwargs, "disturbance": kind})
        res = evaluate(make_policies(names, sc), sc, episodes=episodes, seed=seed)
        for n in names:
            eps = res["policies"][n]["episodes"]
            err[n][kind] = float(np.mean([ep["rms_error_deg"] for ep in eps]))
        print(f"kind {k + 1}/{len(KINDS)} done", file=sys.stderr, flush=True)
    for kt, n in zip(SCAN_TIMES, names, strict=True):
        row = [f"{err[n][kd]:.4f}" for kd in KINDS]
        print(f"| {kt:g} | " + " | ".join(row) + f" | {np.mean(list(err[n].values())):.4f} |")
    best = np.mean([min(err[n][kd] for n in names) for kd in KINDS])
    print(f"| each kind's best | | | | | | {best:.4f} |")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policies", default="mpc,pid-kalman")
    ap.add_argument("--episodes", type=int, default=16)
    ap.add_argument("--seed", type=int, default=10_000_000)
    ap.add_argument("--scan", action="store_true", help="mpc's observer design times")
    args = ap.parse_args(argv)
    base = find_scenario("stress:nominal")
    if args.scan:
        scan(base, args.episodes, args.seed)
        return 0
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
