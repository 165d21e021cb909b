"""Physics benchmark (not a test): torque-matrix evaluations per second at batch 1 and 1024,
and simulated seconds per wall second for one rotor at the default timing.

    python scripts/bench_physics.py [--out docs/bench_physics.json] [--repeat 3]

Timings are noisy on shared machines: compare numbers from one run, not across runs.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time
from pathlib import Path

import numpy as np

import swm_gym.physics.params as P
from swm_gym.physics.dynamics import make_state, rk4_step
from swm_gym.physics.geometry import euler_xyz_to_matrix
from swm_gym.physics.switching import row_detent_angles, spin_currents
from swm_gym.physics.torque import torque_matrix


def _best(fn, repeat: int) -> float:
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, default=Path("docs/bench_physics.json"))
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    p = P.default()
    g = p.geometry
    rng = np.random.default_rng(0)
    res: dict[str, float | str | int] = {
        "machine": platform.processor() or platform.machine(),
        "python": platform.python_version(),
        "numpy": np.__version__,
    }
    for B, calls in [(1, 2000), (1024, 50)]:
        R = euler_xyz_to_matrix(rng.uniform(-0.3, 0.3, (B, 3)))

        def run(R=R, calls=calls):
            for _ in range(calls):
                torque_matrix(R, g.stator_axes, g.rotor_axes, p.curve)

        t = _best(run, args.repeat)
        res[f"torque_matrix_evals_per_s_batch{B}"] = B * calls / t
    # one rotor at the default timing: level 1, dt_s = 8 ms (187.5 rpm), 1 ms control period
    for level, dts, name in [(1, 8e-3, "187rpm"), (1, 1e-3, "1500rpm")]:
        w = level * math.radians(9) / dts
        n_sub = p.timing.substeps(w)
        st0 = make_state(np.array([[0.0, 0.0, row_detent_angles(g)[0]]]), np.array([[0, 0, w]]))
        steps = 200

        def sim(st0=st0, level=level, dts=dts, n_sub=n_sub, steps=steps):
            st = st0
            for k in range(steps):
                u, _ = spin_currents(
                    np.array([k * 1e-3]), np.array([level]), np.array([dts]), 0.0, g
                )
                st = rk4_step(st, u, np.zeros((1, 3)), p, n_sub)

        t = _best(sim, args.repeat)
        res[f"sim_seconds_per_wall_second_{name}"] = steps * 1e-3 / t
        res[f"substeps_{name}"] = n_sub
    for k, v in res.items():
        print(f"{k:>45}: {v:,.4g}" if isinstance(v, float) else f"{k:>45}: {v}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
