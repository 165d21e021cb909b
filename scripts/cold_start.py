"""Cold start: the time from a fresh process to the first reset and the first step of an env
with an empty compile cache and no warmup (issue 33's measurement; not a timed test).

Each run is a new Python process with its own empty ``NUMBA_CACHE_DIR``; it reports wall and
CPU time (the process's user + system) to ``import swm_gym``, to the first ``reset`` and to the
first ``step``. Prints each run as it finishes and the medians, and writes them as JSON::

    python scripts/cold_start.py --runs 3 --env SWM-v1 --out out/cold_start.json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

CHILD = r"""
import json, os, sys, time
t0 = time.perf_counter(); c0 = time.process_time()
def mark():
    return {"wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0}
import gymnasium as gym
import swm_gym
out = {"import": mark()}
env = gym.make(sys.argv[1])
env.reset(seed=0)
out["reset"] = mark()
env.step(env.action_space.sample())
out["step"] = mark()
print("COLD_START " + json.dumps(out))
"""


def one_run(env_id: str) -> dict:
    with tempfile.TemporaryDirectory(prefix="swm_cold_") as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        proc = subprocess.run(
            [sys.executable, "-c", CHILD, env_id], env=env, capture_output=True, text=True
        )
    if proc.returncode != 0:
        raise SystemExit(f"cold-start run failed:\n{proc.stderr[-2000:]}")
    line = next(x for x in proc.stdout.splitlines() if x.startswith("COLD_START "))
    return json.loads(line[len("COLD_START ") :])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--env", default="SWM-v1", help="env id (default SWM-v1)")
    ap.add_argument("--runs", type=int, default=3, help="fresh processes (default 3)")
    ap.add_argument("--out", default=None, help="JSON file for the runs and medians")
    args = ap.parse_args(argv)
    runs = []
    start = time.perf_counter()
    for k in range(args.runs):
        r = one_run(args.env)
        runs.append(r)
        print(
            f"run {k + 1}/{args.runs}: first reset {r['reset']['wall_s']:.1f} s wall "
            f"({r['reset']['cpu_s']:.1f} s CPU), first step {r['step']['wall_s']:.1f} s wall; "
            f"elapsed {time.perf_counter() - start:.0f} s",
            flush=True,
        )
    med = {
        stage: {k: statistics.median(r[stage][k] for r in runs) for k in ("wall_s", "cpu_s")}
        for stage in ("import", "reset", "step")
    }
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    print(
        f"median of {args.runs}: import {med['import']['wall_s']:.1f} s, first reset "
        f"{med['reset']['wall_s']:.1f} s wall ({med['reset']['cpu_s']:.1f} s CPU), first step "
        f"{med['step']['wall_s']:.1f} s wall; load average {load}"
    )
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"env": args.env, "runs": runs, "median": med, "load": load}, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
