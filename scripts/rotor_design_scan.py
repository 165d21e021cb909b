"""The Kalman design time of ``mpc-adaptive``'s members on the physical rotor, scanned on
tuning episodes (docs/controllers.md, "The adaptive MPC on a heavier rotor").

For each design time T of the members' observer (3 s, ``mpc``'s; 3 s * I_t,v1 / I_t; 3 s *
(I_t,v1 / I_t)^2, the same gains as on SWM-v1's rotor, which mpc.rotor_kalman_time gives), on
each physical scenario: the geometric mean over the episodes of the steady RMS error [deg],
the worst episode, the failed episodes and the RMS feedback torque [N m]. Where the scenario
declares latency, the members are ``mpc-predicted`` and T is their inner MPC's (the
predictor's observer keeps its design). Seeds from 10,000,000: tuning, not the held-out ones.

    python scripts/rotor_design_scan.py --episodes 16
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from swm_gym.control.mpc import MPC_KALMAN_TIME
from swm_gym.control.registry import CONTROLLERS, ControllerSpec, _adaptive
from swm_gym.experiments.harness import evaluate
from swm_gym.experiments.policies import make_policies
from swm_gym.experiments.suite_file import find_scenario
from swm_gym.physics.params import RotorParams, physical

SCENARIOS = (
    "stress:physical_mismatch_30_amp_1.0",
    "standard:physical_amp_0.2",
    "standard:physical_latency",
    "physical:physical_v1_amp_0.2",
)


def _designs(I_t: float) -> dict[str, float]:
    r = RotorParams().I_t / I_t
    return {
        "3 s (mpc's)": MPC_KALMAN_TIME,
        "3 s * I_v1/I": MPC_KALMAN_TIME * r,
        "3 s * (I_v1/I)^2": MPC_KALMAN_TIME * r * r,
    }


def _register(name: str, T: float) -> None:
    def make(ctx, n, **opt):
        design = {"observer_params": {"kalman_time": T}}
        latency = ctx.actuation_delay > 0 or ctx.sensing_delay > 0
        io = {"inner_options": design} if latency else design
        return _adaptive(ctx, n, "mpc", inner_options=io, **opt)

    CONTROLLERS[name] = ControllerSpec(make, CONTROLLERS["mpc-adaptive"].env_overrides, name)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=16)
    ap.add_argument("--seed", type=int, default=10_000_000)
    a = ap.parse_args(argv)
    if a.episodes < 1:
        ap.error("--episodes: at least 1")
    designs = _designs(physical().rotor.I_t)
    names = []
    for k, T in enumerate(designs.values()):
        names.append(f"mpc-adaptive-T{k}")
        _register(names[-1], T)
    print("| members' T | " + " | ".join(SCENARIOS) + " |")
    print("|---" * (len(SCENARIOS) + 1) + "|")
    rows: dict[str, list[str]] = {label: [] for label in designs}
    t0 = time.time()
    for i, s in enumerate(SCENARIOS):
        sc = find_scenario(s)
        res = evaluate(make_policies(names, sc), sc, episodes=a.episodes, seed=a.seed)
        for label, n in zip(designs, names, strict=True):
            m = res["policies"][n]
            e = [ep["rms_error_deg"] for ep in m["episodes"]]
            ok = [x for x in e if x is not None]
            gm = math.exp(np.mean(np.log(ok))) if ok else float("nan")
            worst = max(ok) if ok else float("nan")
            rows[label].append(f"{gm:.3g} (worst {worst:.3g}; {len(e) - len(ok)} failed; "
                               f"{m['rms_feedback_torque_nm'] or 0:.2f} N m)")  # fmt: skip
        print(f"scan: {i + 1}/{len(SCENARIOS)} {s} done, {time.time() - t0:.0f} s",
              file=sys.stderr, flush=True)  # fmt: skip
    for label, T in designs.items():
        print(f"| {label} = {T:.3g} s | " + " | ".join(rows[label]) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
