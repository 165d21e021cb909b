"""Record seeded rollouts of the envs bit for bit: the reference of the fast paths (issue 14).

``tests/test_fast_paths.py`` replays the same rollouts and asks for identical bytes: the
default fidelity must not change when the shell or the kernel is optimised. Each case is a
single env (``gym.make``) and a vector env (``gym.make_vec``, autoresets included) on seeded
random actions (some out of range, so the clipping path runs), in a set of configurations that
covers every kernel branch (modes, allocators, coil model, latency, encoder, randomization,
moving targets). Stored per array: the SHA-256 of its bytes, and the observations themselves
(float32) for a tolerance comparison on a machine with another CPU (numba compiles for the
host: FMA contraction can differ in the last bit there).

    python scripts/record_rollouts.py --out tests/data/rollouts_v0_2.npz
"""

from __future__ import annotations

import argparse
import hashlib
from pathlib import Path

import gymnasium as gym
import numpy as np

import swm_gym  # noqa: F401  (registers the ids)

# (case name, env id, kwargs)
CASES: list[tuple[str, str, dict]] = [
    ("default", "SWM-v0", {}),
    ("orientation_randomized", "SWM-v0", {"observation_mode": "orientation", "randomize": True}),
    ("current_mode", "SWM-v0", {"action_mode": "current"}),
    ("redistribute_moving", "SWM-v0", {"allocator": "redistribute", "target_mode": "moving"}),
    (
        "coil_latency_encoder",
        "SWM-v0",
        {
            "coil_dynamics": True,
            "actuation_delay": 1.5,
            "sensing_delay": 1,
            "encoder_resolution_deg": 0.01,
        },
    ),
    ("physical", "SWMPhysical-v0", {}),
    ("physical_voltage", "SWMPhysical-v0", {"action_mode": "voltage"}),
    ("track", "SWMTrack-v0", {}),
]
SINGLE_STEPS = 200
VECTOR_ENVS, VECTOR_STEPS, VECTOR_EPISODE = 4, 150, 60


def _digest(a) -> str:
    a = np.ascontiguousarray(np.asarray(a))
    return hashlib.sha256(a.dtype.str.encode() + str(a.shape).encode() + a.tobytes()).hexdigest()


def _actions(shape: tuple[int, ...], n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1.2, 1.2, (n, *shape))


def single_rollout(env_id: str, kwargs: dict) -> dict[str, np.ndarray]:
    env = gym.make(env_id, **kwargs)
    obs, _ = env.reset(seed=11)
    rec: dict[str, list] = {"obs": [obs], "reward": [], "done": []}
    info_rec: dict[str, list] = {}
    for a in _actions(env.action_space.shape, SINGLE_STEPS, 5):
        obs, r, te, tr, info = env.step(a.astype(np.float32))
        rec["obs"].append(obs)
        rec["reward"].append(r)
        rec["done"].append((te, tr))
        for k, v in info.items():
            info_rec.setdefault(k, []).append(v)
        if te or tr:
            obs, _ = env.reset()
            rec["obs"].append(obs)
    out = {k: np.asarray(v) for k, v in rec.items()}
    out.update({f"info.{k}": np.asarray(v) for k, v in info_rec.items()})
    return out


def vector_rollout(env_id: str, kwargs: dict) -> dict[str, np.ndarray]:
    venv = gym.make_vec(env_id, num_envs=VECTOR_ENVS, max_episode_steps=VECTOR_EPISODE, **kwargs)
    obs, _ = venv.reset(seed=23)
    rec: dict[str, list] = {"obs": [obs], "reward": [], "terminated": [], "truncated": []}
    info_rec: dict[str, list] = {}
    shape = venv.action_space.shape[1:]  # type: ignore[index]
    for a in _actions((VECTOR_ENVS, *shape), VECTOR_STEPS, 7):
        obs, r, te, tr, info = venv.step(a)
        rec["obs"].append(obs)
        rec["reward"].append(r)
        rec["terminated"].append(te)
        rec["truncated"].append(tr)
        for k, v in info.items():
            info_rec.setdefault(k, []).append(v)
    out = {k: np.asarray(v) for k, v in rec.items()}
    out.update({f"info.{k}": np.asarray(v) for k, v in info_rec.items()})
    return out


def record() -> dict[str, np.ndarray]:
    data: dict[str, np.ndarray] = {}
    for name, env_id, kwargs in CASES:
        for kind, fn in (("single", single_rollout), ("vector", vector_rollout)):
            arrays = fn(env_id, kwargs)
            for key, v in arrays.items():
                data[f"{name}/{kind}/{key}#sha256"] = np.array(_digest(v))
            data[f"{name}/{kind}/obs"] = arrays["obs"].astype(np.float32)
    return data


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("tests/data/rollouts_v0_2.npz"))
    args = ap.parse_args()
    data = record()
    data["meta/cpu"] = np.array(_cpu_name())
    args.out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(args.out, **data)
    print(f"{args.out}: {len(data)} arrays")


def _cpu_name() -> str:
    """numba's host CPU name (what it compiles for)."""
    import llvmlite.binding as llvm

    return str(llvm.get_host_cpu_name())


if __name__ == "__main__":
    main()
