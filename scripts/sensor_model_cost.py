"""What v1's sensor model costs the shipped controllers (docs/envs.md, "Versions").

The same 8 episodes of amp_0.2 (mixed random torques of bound 0.2 N m, 1 s, steady window the
last 0.5 s) on SWM-v0, on SWM-v1 and on SWM-v1 variants (no measurement noise, other rate
filters); prints the mean steady RMS error [deg] per controller.

    python scripts/sensor_model_cost.py [--policies pd,pid,...] [--episodes 8]
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings

from swm_gym.experiments.harness import evaluate
from swm_gym.experiments.policies import make_policies
from swm_gym.experiments.scenarios import Scenario

CASES = [
    ("SWM-v0", {}),
    ("SWM-v1", {}),
    ("SWM-v1", {"sensor_noise_deg": 0.0}),
    ("SWM-v1", {"rate_filter_hz": 50.0}),
    ("SWM-v1", {"rate_filter_hz": 500.0}),
    ("SWM-v1", {"sensor_noise_deg": 0.0, "rate_filter_hz": 500.0}),
]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policies", default="pd,pid,pid-scheduled,lqr,pd-tuned-observer")
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--seed", type=int, default=10_000_000)
    args = ap.parse_args(argv)
    warnings.filterwarnings("ignore", message=".*is out of date")
    names = args.policies.split(",")
    print("| env | options | " + " | ".join(names) + " |")
    print("|---|---|" + "---|" * len(names))
    for k, (env_id, kw) in enumerate(CASES, 1):
        t0 = time.perf_counter()
        kwargs = {"disturbance": "mixed", "disturbance_max": 0.2, **kw}
        sc = Scenario(
            name="amp_0.2",
            env_id=env_id,
            episode_steps=1000,
            steady_window_s=0.5,
            env_kwargs=kwargs,
        )
        res = evaluate(make_policies(names, sc), sc, args.episodes, seed=args.seed)
        cells = [f"{res['policies'][n]['rms_error_deg']:.4f}" for n in names]
        print(f"| {env_id} | {kw or '-'} | " + " | ".join(cells) + " |", flush=True)
        print(f"case {k}/{len(CASES)} done in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
