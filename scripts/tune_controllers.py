"""Tune the PD gains and the stronger controller's, through the harness, robustly.

Kp = w^2, Kd = 2 zeta w (acceleration level), swept over w in 200..1500 rad/s and zeta in
{0.5, 0.7, 1}. Each gain set is scored on 4 episodes whose plant differs from the nominal model
the controller uses (inertia and torque-curve scale uniform in +-10 %, the env's domain
randomization), by the worst episode's Table 8 metric (max steady-state error over the last
second, the stepping ripple included):

- the paper-structure PD (feed-forward at the target pose) on ``clean_step_to_5deg``;
- the predictive PID (Ki = Kp w / 10) on ``paper_fig9`` (0.05 N m about X), and also by its RMS
  error on ``random_torques`` (4 episodes, seed 1000, nominal plant).

Choice: PD, the lowest worst-case metric; PID, the lowest random-torque RMS error among the gains
whose worst-case metric is within 50 % of the best. Writes docs/tuning.json, prints the choices.

    python scripts/tune_controllers.py [--out docs/tuning.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import sys
from pathlib import Path

import gymnasium as gym

from swm_gym.control.context import context_from_env
from swm_gym.control.feedback import PD
from swm_gym.experiments.harness import evaluate, load_scenario

GRID = list(itertools.product([200, 300, 400, 600, 800, 1000, 1200, 1500], [0.5, 0.7, 1.0]))
ROBUST = {"inertia": 0.1, "curve_scale": 0.1, "friction": 0.0, "sensor_noise": 0.0}


def _policy(kp: float, kd: float, ki: float, predictive: bool) -> PD:
    env = gym.make("SWM-v0")  # the nominal model and the default task options
    pol = PD(context_from_env(env), kp, kd, ki, predictive=predictive, name="x")
    env.close()
    return pol


def worst_case(scenario: str, pol: PD) -> float:
    sc = load_scenario(scenario)
    sc = dataclasses.replace(sc, env_kwargs={**sc.env_kwargs, "randomize": ROBUST})
    res = evaluate([pol], sc, episodes=4, seed=0)
    _, per = res["_traces"]["x"].metrics(sc)
    if res["policies"]["x"]["failure_rate"] > 0:
        return float("inf")
    return max(per["max_ss_error_deg"])


def random_rms(pol: PD) -> float:
    res = evaluate([pol], load_scenario("random_torques"), episodes=4, seed=1000)
    m = res["policies"]["x"]
    return float("inf") if m["failure_rate"] > 0 else m["rms_error_deg"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/tuning.json")
    args = ap.parse_args(argv)
    out: dict[str, list] = {"pd": [], "pid": []}
    for w, z in GRID:
        r = {"w": w, "zeta": z, "kp": w * w, "kd": 2 * z * w}
        r["worst_max_ss_error_deg"] = worst_case(
            "clean_step_to_5deg", _policy(w * w, 2 * z * w, 0.0, False)
        )
        out["pd"].append(r)
        print("pd ", r, flush=True)
    for w, z in GRID:
        r = {"w": w, "zeta": z, "kp": w * w, "kd": 2 * z * w, "ki": w**3 / 10}
        pol = _policy(w * w, 2 * z * w, w**3 / 10, True)
        r["worst_max_ss_error_deg"] = worst_case("paper_fig9", pol)
        r["random_torques_rms_error_deg"] = random_rms(pol)
        out["pid"].append(r)
        print("pid", r, flush=True)
    best_pd = min(out["pd"], key=lambda r: r["worst_max_ss_error_deg"])
    best = min(r["worst_max_ss_error_deg"] for r in out["pid"])
    near = [r for r in out["pid"] if r["worst_max_ss_error_deg"] <= 1.5 * best]
    best_pid = min(near, key=lambda r: r["random_torques_rms_error_deg"])
    out["choice"] = {"pd": best_pd, "pid": best_pid}
    print(f"chosen pd:  {best_pd}")
    print(f"chosen pid: {best_pid}")
    Path(args.out).write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
