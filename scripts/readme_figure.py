"""The README's picture: the rotor and its tilt trace as the env renders them, while the MPC
holds a 5 deg target tilt against 0.2 N m random torques on SWM-v1 (one episode, seed 0).

    python scripts/readme_figure.py --out docs/figures/readme.png
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import swm_gym  # noqa: F401
from swm_gym.control.context import context_from_env
from swm_gym.control.registry import make_controller


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="docs/figures/readme.png")
    ap.add_argument("--steps", type=int, default=1000, help="control periods (1 ms each)")
    args = ap.parse_args(argv)
    from PIL import Image

    env = gym.make("SWM-v1", render_mode="rgb_array", target_deg=(5.0, -3.0))
    ctl = make_controller("mpc", context_from_env(env))
    obs, _ = env.reset(seed=0)
    state = ctl.init_state(1)
    for k in range(args.steps):
        a, state = ctl.act(obs[None], state)
        obs, _, term, _, _ = env.step(a[0])
        if term:
            raise SystemExit(f"the episode terminated at step {k}")
        if (k + 1) % 250 == 0:
            print(f"step {k + 1}/{args.steps}", flush=True)
    frame = env.render()
    Image.fromarray(np.asarray(frame)).save(args.out)
    print(f"wrote {args.out} ({frame.shape[1]} x {frame.shape[0]})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
