"""Record seeded rollouts, harness metrics and paper numbers as a regression reference.

Run once on a release to freeze its behaviour (``tests/data/regression_v0_1.json`` was written
by this script on the 0.1.0 layout, before the architecture change of issue 9);
``tests/test_regression.py`` recomputes the same quantities and compares. Only public entry
points are used (``gym.make``/``make_vec``, the harness, reproduce), so the script itself
survives a re-layout of the package (it imports the harness from wherever it lives).

    python scripts/record_regression.py --out tests/data/regression_v0_1.json

``tests/data/regression_v0_1_fig8_noiseless.json`` holds the 0.1.0 numpy Fig. 8 loop (deleted
since: Fig. 8 runs through the env) for every Fig. 8 controller with the sensor noise set to 0,
t_rest = 0.05 s, t_total = 0.4 s; it was written from a worktree of commit cb5a733 by calling
``swm_gym.reproduce.fig8_run`` with ``_orientation_obs`` wrapped to zero noise.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import importlib
import inspect
import json
import tempfile
from pathlib import Path
from unittest import mock

import gymnasium as gym
import numpy as np

import swm_gym


def _privileged() -> dict:
    """0.1.0 allocated torque-mode currents at the true pose in every observation mode; since
    issue 11 the orientation mode allocates at the sensed pose unless asked not to. The
    reference is 0.1.0's behaviour, so the comparison asks for it where the option exists; the
    same for 0.1.0's allocator (the redistributed inverse; the exact one is the default since
    issue 12)."""
    from swm_gym.envs.config import TaskConfig

    fields = TaskConfig.__dataclass_fields__
    out: dict = {"privileged_allocation": True} if "privileged_allocation" in fields else {}
    if "allocator" in fields:
        out["allocator"] = "redistribute"
    return out


def v0_1_controllers():
    """0.1.0's controllers where a later default changed them on purpose: the predictive PIDs
    on an observer predicted with the env's substeps (issue 14 made it 2x coarser, its
    effect measured in scripts/observer_substeps.py). A context manager; a no-op on a layout
    without the option."""
    try:
        reg = importlib.import_module("swm_gym.control.registry")
    except ImportError:
        return contextlib.nullcontext()
    params = getattr(reg, "PREDICTIVE_OBSERVER_PARAMS", None)
    if params is None:
        return contextlib.nullcontext()
    return mock.patch.dict(params, {"substep_scale": 1.0})


# (env id, kwargs) of the single-env rollouts: every action / observation mode, the moving
# target, randomization, another spin level and control period
SINGLE_CASES = {
    "default": ("SWM-v0", {**_privileged()}),
    "current": ("SWM-v0", {"action_mode": "current"}),
    "orientation": ("SWM-v0", {"observation_mode": "orientation", **_privileged()}),
    "track": ("SWMTrack-v0", {**_privileged()}),
    "randomized": (
        "SWM-v0",
        {"randomize": True, "observation_mode": "orientation", **_privileged()},
    ),
    "level2_cp025": ("SWM-v0", {"spin_level": 2, "control_period": 2.5e-4, **_privileged()}),
    "fixed_target_no_dist": (
        "SWM-v0",
        {"target_deg": (5.0, 0.0), "disturbance": None, **_privileged()},
    ),
}
STEPS = 300
POLICIES = [
    "spin-only",
    "ol",
    "ol-fourier",
    "pd",
    "pd-observer",
    "pd-tuned",
    "pid",
    "pid-observer",
    "ppo",
    "ppo-residual",
    "ppo-orientation",
]


def _harness():
    for mod in ("swm_gym.experiments.harness", "swm_gym.evaluation"):
        try:
            return importlib.import_module(mod)
        except ImportError:
            continue
    raise ImportError("no evaluation harness found")


def single_rollouts() -> dict:
    out = {}
    for name, (env_id, kw) in SINGLE_CASES.items():
        env = gym.make(env_id, **kw)
        obs, _ = env.reset(seed=123)
        rng = np.random.default_rng(7)
        traj, rew, infos = [obs.astype(float).tolist()], [], []
        for _ in range(STEPS):
            obs, r, te, tr, info = env.step(rng.uniform(-1, 1, env.action_space.shape) * 0.3)
            traj.append(obs.astype(float).tolist())
            rew.append(float(r))
            infos.append(
                [
                    float(info["tilt_error_deg"]),
                    float(info["spin_rate"]),
                    float(info["sync_lag"]),
                    float(info["saturated_fraction"]),
                    *map(float, info["currents"]),
                ]
            )
            if te or tr:
                break
        env.close()
        out[name] = {"obs": traj, "reward": rew, "info": infos}
    return out


def vector_rollout() -> dict:
    # horizon_steps given: 0.1.0's vector env took it from max_episode_steps (issue 10 made the
    # timeline independent of the episode length), so this is the recorded case either way
    venv = gym.make_vec(
        "SWM-v0", num_envs=4, max_episode_steps=120, horizon_steps=120, **_privileged()
    )
    obs, _ = venv.reset(seed=11)
    rng = np.random.default_rng(3)
    traj, rew, done = [obs.astype(float).tolist()], [], []
    for _ in range(STEPS):
        obs, r, te, tr, _ = venv.step(rng.uniform(-1, 1, venv.action_space.shape) * 0.3)
        traj.append(obs.astype(float).tolist())
        rew.append(r.astype(float).tolist())
        done.append((te | tr).astype(int).tolist())
    venv.close()
    return {"obs": traj, "reward": rew, "done": done}


def harness_metrics() -> dict:
    h = _harness()
    out = {}
    for sc_name, eps in (("random_torques", 3), ("paper_fig9", 1)):
        sc = h.load_scenario(sc_name)
        sc = dataclasses.replace(
            sc,
            episode_steps=STEPS,
            steady_window_s=0.1,
            env_kwargs={**sc.env_kwargs, **_privileged()},
        )
        with v0_1_controllers():
            pols = h.make_policies(POLICIES, sc)
        res = h.evaluate(pols, sc, episodes=eps, seed=2_000_000)
        out[sc_name] = res["policies"]
    return out


def paper_numbers() -> dict:
    try:
        rep = importlib.import_module("swm_gym.experiments.reproduce")
    except ImportError:
        rep = importlib.import_module("swm_gym.reproduce")
    load = rep.load_scenario

    def privileged(name):  # Table 8 through the harness, with 0.1.0's allocation
        sc = load(name)
        return dataclasses.replace(sc, env_kwargs={**sc.env_kwargs, **_privileged()})

    fig8 = rep.fig8_run
    old = inspect.signature(fig8).parameters
    opts = _privileged() if any(p.kind is p.VAR_KEYWORD for p in old.values()) else {}

    def fig8_v0_1(*args, **kw):  # Fig. 8 with 0.1.0's allocation
        return fig8(*args, **kw, **opts)

    with (
        tempfile.TemporaryDirectory() as d,
        mock.patch.object(rep, "load_scenario", privileged),
        mock.patch.object(rep, "fig8_run", fig8_v0_1),
        v0_1_controllers(),
    ):
        res = rep.reproduce(Path(d), fast=True, plots=False)
    keep = ("table1", "table4", "table5", "eigenvalues", "torque_curve", "fig7", "table8")
    out = {k: res[k] for k in keep}
    out["table8_fine"] = res["table8_fine"]
    out["fig8_steady"] = {c: r["steady"] for c, r in res["fig8"].items()}
    out["fig8_alpha_deg"] = {c: r["alpha_deg"] for c, r in res["fig8"].items()}
    return out


def record() -> dict:
    return {
        "version": swm_gym.__version__,
        "steps": STEPS,
        "single": single_rollouts(),
        "vector": vector_rollout(),
        "harness": harness_metrics(),
        "paper": paper_numbers(),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(record()) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
