"""How well mpc-adaptive identifies the plant (docs/controllers.md, "The adaptive MPC").

For each plant error (``plant_scale``: the true plant's curve, inertia and friction factors,
unknown to the controller) the gain g = curve / inertia and the damping factor
h = friction / inertia the plant has, and the estimates after 0.01, 0.1 and 0.3 s of
mpc-adaptive in the loop on SWM-v1 (v1's sensors, 0.2 N m of mixed torques), over
``--episodes`` episodes from the tuning seeds 10,000,000...: the median and the range.

    python scripts/adaptive_identification.py [--episodes 8]
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings

import gymnasium as gym
import numpy as np

import swm_gym  # noqa: F401
from swm_gym.control.context import context_from_env
from swm_gym.control.registry import make_controller

PLANTS = [
    {},
    {"curve_scale": 1.5},
    {"inertia": 0.5},
    {"friction": 2.0},
    {"inertia": 0.5, "curve_scale": 1.5},
    {"inertia": 1.5, "curve_scale": 0.5},
    {"inertia": 1.5, "curve_scale": 1.5, "friction": 0.5},
]
TIMES = (10, 100, 300)  # periods of 1 ms
SEED = 10_000_000


def estimates(plant: dict, seed: int) -> list[tuple[float, float]]:
    env = gym.make("SWM-v1", plant_scale=plant or None, disturbance_max=0.2)
    ctrl = make_controller("mpc-adaptive", context_from_env(env))
    obs, _ = env.reset(seed=seed)
    state = ctrl.init_state(1)
    out = []
    for k in range(1, max(TIMES) + 1):
        a, state = ctrl.act(obs[None], state)
        obs, *_ = env.step(a[0])
        if k in TIMES:
            out.append((float(state.estimator.g[0]), float(state.estimator.h[0])))
    env.close()
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=8)
    args = ap.parse_args(argv)
    warnings.filterwarnings("ignore")
    t0 = time.time()
    print("| plant error | g | h | " + " | ".join(f"g, h at {t} ms" for t in TIMES) + " |")
    print("|---|---|---|" + "---|" * len(TIMES))
    for plant in PLANTS:
        s_c, s_j = plant.get("curve_scale", 1.0), plant.get("inertia", 1.0)
        g, h = s_c / s_j, plant.get("friction", 1.0) / s_j
        runs = np.array([estimates(plant, SEED + i) for i in range(args.episodes)])  # (E, T, 2)
        cells = []
        for j in range(len(TIMES)):
            med = np.median(runs[:, j], axis=0)
            lo, hi = runs[:, j].min(axis=0), runs[:, j].max(axis=0)
            cells.append(
                f"{med[0]:.3f} [{lo[0]:.3f}, {hi[0]:.3f}], {med[1]:.2f} [{lo[1]:.2f}, {hi[1]:.2f}]"
            )
        name = ", ".join(f"{k} {v}x" for k, v in plant.items()) or "none"
        print(f"| {name} | {g:.3g} | {h:.3g} | " + " | ".join(cells) + " |", flush=True)
    print(f"({args.episodes} episodes per plant, {time.time() - t0:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
