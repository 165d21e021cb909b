"""Convert SB3 .zip agents (pickled: loading one runs code) into the safe format
(swm_baselines.safe_format: weights .pt + JSON metadata), and check that the converted policy
gives the same actions.

    python scripts/convert_agents.py baselines/pretrained/ppo.zip [...] [--remove-zip]

Only for zips you trust: this script unpickles them (that is the point of converting once).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from stable_baselines3 import PPO

from swm_baselines.safe_format import load_policy, save_policy


def convert(zip_path: Path, remove_zip: bool) -> None:
    meta_path = zip_path.with_suffix(".json")
    meta = json.loads(meta_path.read_text())
    model = PPO.load(str(zip_path), device="cpu")  # trusted input, see the docstring
    save_policy(model, zip_path.with_suffix(""), meta, meta["config"]["policy_kwargs"])
    policy = load_policy(zip_path.with_suffix(".pt"), json.loads(meta_path.read_text()), "check")
    high = model.observation_space.high
    x = np.random.default_rng(0).uniform(-1, 1, (2000, len(high))) * np.minimum(high, 10.0)
    x = x.astype(np.float32)
    a_old, _ = model.predict(x, deterministic=True)
    a_new, _ = policy.predict(x, deterministic=True)
    err = float(np.max(np.abs(a_old - a_new)))
    assert err == 0.0, f"{zip_path}: converted actions differ by {err}"
    print(f"{zip_path} -> {zip_path.with_suffix('.pt')} (actions identical on 2000 samples)")
    if remove_zip:
        zip_path.unlink()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("zips", nargs="+", type=Path)
    ap.add_argument("--remove-zip", action="store_true")
    args = ap.parse_args()
    for z in args.zips:
        convert(z, args.remove_zip)


if __name__ == "__main__":
    main()
