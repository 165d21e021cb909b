"""Learners at equal CPU time on SWM-v1's nominal task (issue 31; docs/rl.md, "Learners at
equal CPU time"): PPO in SB3 (torch) and in sbx (JAX) against the off-policy SAC, TQC and
CrossQ (SB3 / sb3-contrib on torch, sbx on JAX), each from scratch with the learner options
of configs/ppo_v1.yaml (the model feed-forward, the previous action, the error integral;
the same preprocessing, swm_baselines.agents.Preprocess), stopped when the training
process has used ``--cpu-seconds`` of CPU (user + system, one thread: torch and XLA pinned to
one), then evaluated through the harness on validation episodes (seeds 100000 + i: never the
test suites') beside `ol` and `pid-kalman`, with paired ratios to SB3's PPO.

    pip install torch==2.13.0 && pip install -e ".[train,jax]"   # sbx-rl and JAX
    python scripts/algorithm_compare.py --out out/algos [--cpu-seconds 300] [--jobs 2]

Each learner trains in its own process (``--jobs`` at a time), a line per finished run
(elapsed, ETA); a learner whose result exists is not retrained (rerun to finish a cut run).
The table goes to OUT/algorithms.md.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ENV_ID = "SWM-v1"
CONFIG = ROOT / "configs" / "ppo_v1.yaml"  # the task and the learner options
GAMMA = 0.98
_PPO = {
    "n_steps": 256,
    "batch_size": 1024,
    "n_epochs": 5,
    "gamma": GAMMA,
    "gae_lambda": 0.95,
    "target_kl": 0.02,
    "learning_rate": 3e-4,
}
# RL Zoo's continuous-control settings for the off-policy learners: one env, one gradient
# step per env step, 10 000 random steps first, a 1 M replay buffer
_OFF = {
    "learning_rate": 3e-4,
    "buffer_size": 1_000_000,
    "batch_size": 256,
    "gamma": GAMMA,
    "learning_starts": 10_000,
    "train_freq": 1,
    "gradient_steps": 1,
}
# name: (module, class, n_envs, hyperparameters, net)
LEARNERS: dict[str, tuple[str, str, int, dict, list[int]]] = {
    "ppo-sb3": ("stable_baselines3", "PPO", 16, _PPO, [128, 128]),
    "ppo-sbx": ("sbx", "PPO", 16, _PPO, [128, 128]),
    "sac-sb3": ("stable_baselines3", "SAC", 1, _OFF, [256, 256]),
    "tqc-sb3": ("sb3_contrib", "TQC", 1, _OFF, [256, 256]),
    "sac-sbx": ("sbx", "SAC", 1, _OFF, [256, 256]),
    "tqc-sbx": ("sbx", "TQC", 1, _OFF, [256, 256]),
    "crossq-sbx": ("sbx", "CrossQ", 1, {**_OFF, "learning_rate": 1e-3}, [256, 256]),
}
REFERENCE = "ppo-sb3"
CLASSICAL = ("ol", "pid-kalman")
VALIDATION = [
    ("amp_0.2", {"disturbance": "mixed", "disturbance_max": 0.2}),
    ("steps_0.5", {"disturbance": "step", "disturbance_max": 0.5}),
    ("targets_10deg", {"target_max_deg": 10.0, "disturbance": "mixed", "disturbance_max": 0.2}),
]
SEED = 1
EVAL_SEED = 100_000


def _one_thread() -> None:
    os.environ["XLA_FLAGS"] = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    import torch

    torch.set_num_threads(1)


def _policy_kwargs(module: str, algo: str, net: list[int]) -> dict:
    if module == "sbx":
        import flax.linen as nn

        kw: dict = {"net_arch": net}
        if algo == "PPO":
            kw.update(activation_fn=nn.tanh, log_std_init=-2.0)
        return kw
    import torch

    kw = {"net_arch": net}
    if algo == "PPO":
        kw.update(activation_fn=torch.nn.Tanh, log_std_init=-2.0)
    return kw


def train_and_evaluate(name: str, out: Path, cpu_seconds: float, episodes: int) -> dict:
    """Train ``name`` until the process has used ``cpu_seconds`` of CPU, then evaluate it."""
    _one_thread()
    import importlib

    from stable_baselines3.common.callbacks import BaseCallback

    from swm_baselines.agents import RLPolicy, scenario_context
    from swm_baselines.train import make_env
    from swm_baselines.train_config import load_config
    from swm_gym.experiments.harness import evaluate
    from swm_gym.experiments.scenarios import Scenario

    module, cls, n_envs, hyper, net = LEARNERS[name]
    _, cfg = load_config(CONFIG)
    venv, _chains = make_env(ENV_ID, cfg, n_envs, SEED)
    algo = getattr(importlib.import_module(module), cls)
    kw = {"seed": SEED, "verbose": 0, "policy_kwargs": _policy_kwargs(module, cls, net)}
    if module != "sbx":
        kw["device"] = "cpu"
    model = algo("MlpPolicy", venv, **hyper, **kw)
    t_cpu0 = time.process_time()
    t0 = time.perf_counter()

    class Budget(BaseCallback):
        def _on_step(self) -> bool:
            return time.process_time() - t_cpu0 < cpu_seconds

    model.learn(total_timesteps=10**9, callback=Budget())
    cpu, wall = time.process_time() - t_cpu0, time.perf_counter() - t0
    steps = int(model.num_timesteps)
    meta = {
        "kind": "ppo",
        "features": list(cfg["features"]),
        "integral_tau": cfg["integral_tau"],
        "normalize_obs": bool(cfg["normalize_obs"]),
        "env_id": ENV_ID,
    }
    scores = {}
    for sname, env_kwargs in VALIDATION:
        sc = Scenario(name=sname, env_id=ENV_ID, env_kwargs=env_kwargs, episode_steps=1000,
                      steady_window_s=0.5)  # fmt: skip
        ctx, _ = scenario_context(sc, "ppo")
        res = evaluate([RLPolicy(model, meta, ctx, name)], sc, episodes, EVAL_SEED)
        p = res["policies"][name]
        scores[sname] = {
            "scores": [e["rms_error_penalized_deg"] for e in p["episodes"]],
            "failure_rate": p["failure_rate"],
            "feedback_torque": p["rms_feedback_torque_nm_gmean"],
            "torque_rate": p["rms_torque_rate_nm_gmean"],
        }
    result = {"name": name, "steps": steps, "cpu_s": cpu, "wall_s": wall, "scores": scores}
    (out / f"{name}.json").write_text(json.dumps(result, indent=1) + "\n")
    return result


def classical(out: Path, episodes: int) -> dict:
    from swm_gym.experiments.harness import evaluate
    from swm_gym.experiments.policies import make_policies
    from swm_gym.experiments.scenarios import Scenario

    path = out / "classical.json"
    if path.is_file():
        return json.loads(path.read_text())
    res: dict = {}
    for sname, env_kwargs in VALIDATION:
        sc = Scenario(name=sname, env_id=ENV_ID, env_kwargs=env_kwargs, episode_steps=1000,
                      steady_window_s=0.5)  # fmt: skip
        r = evaluate(make_policies(",".join(CLASSICAL), sc), sc, episodes, EVAL_SEED)
        for n in CLASSICAL:
            p = r["policies"][n]
            res.setdefault(n, {})[sname] = {
                "scores": [e["rms_error_penalized_deg"] for e in p["episodes"]],
                "failure_rate": p["failure_rate"],
                "feedback_torque": p["rms_feedback_torque_nm_gmean"],
                "torque_rate": p["rms_torque_rate_nm_gmean"],
            }
    path.write_text(json.dumps(res, indent=1) + "\n")
    return res


def table(out: Path, episodes: int) -> str:
    import numpy as np

    from swm_gym.experiments.stats import paired_ratio

    runs = {n: json.loads((out / f"{n}.json").read_text()) for n in LEARNERS
            if (out / f"{n}.json").is_file()}  # fmt: skip
    cls = classical(out, episodes)
    rows = {**{n: r["scores"] for n, r in runs.items()}, **cls}
    scen = [s for s, _ in VALIDATION]

    def flat(n: str) -> list:
        return [v for s in scen for v in rows[n][s]["scores"]]

    head = "| learner | CPU-s | env-steps | steps per CPU-s | "
    head += " | ".join(f"{s} [deg]" for s in scen)
    head += f" | ratio to `{REFERENCE}` (paired 95 % CI) | amp_0.2: feedback torque, rate [N m] |"
    lines = [head, "|---|" + "---|" * (len(scen) + 5)]
    for n in [*runs, *CLASSICAL]:
        cells = []
        for s in scen:
            x = np.maximum(np.asarray(rows[n][s]["scores"], dtype=float), 1e-9)
            fail = rows[n][s]["failure_rate"]
            tail = f" ({fail:.0%} failed)" if fail else ""
            cells.append(f"{np.exp(np.log(x).mean()):.3f}{tail}")
        ratio = "-"
        if n != REFERENCE and REFERENCE in rows:
            r = paired_ratio(flat(n), flat(REFERENCE))
            lo, hi = r["ci95"]
            ratio = f"{r['ratio']:.2f} [{lo:.2f}, {hi:.2f}]"
        a = rows[n]["amp_0.2"]
        eff = (
            "-"
            if a["feedback_torque"] is None
            else (f"{a['feedback_torque']:.3f}, {a['torque_rate']:.3f}")
        )  # None: every episode failed
        if n in runs:
            r0 = runs[n]
            cost = f"{r0['cpu_s']:.0f} | {r0['steps']:,} | {r0['steps'] / r0['cpu_s']:,.0f}"
        else:
            cost = "- | - | -"
        lines.append(f"| `{n}` | {cost} | " + " | ".join(cells) + f" | {ratio} | {eff} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--cpu-seconds", type=float, default=300.0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--episodes", type=int, default=16)
    ap.add_argument("--only", default=None, help=f"comma list of {list(LEARNERS)}")
    ap.add_argument("--one", default=None, help=argparse.SUPPRESS)  # a worker process
    ap.add_argument("--table-only", action="store_true")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if args.one:
        train_and_evaluate(args.one, args.out, args.cpu_seconds, args.episodes)
        return
    todo = list(LEARNERS) if args.only is None else args.only.split(",")
    unknown = [n for n in todo if n not in LEARNERS]
    if unknown:
        raise SystemExit(f"--only: unknown learners {unknown}; use some of {list(LEARNERS)}")
    if not args.table_only:
        todo = [n for n in todo if not (args.out / f"{n}.json").is_file()]
        t0 = time.perf_counter()

        def run(n: str) -> str:
            cmd = [sys.executable, __file__, "--out", str(args.out), "--one", n]
            cmd += ["--cpu-seconds", str(args.cpu_seconds), "--episodes", str(args.episodes)]
            res = subprocess.run(cmd, capture_output=True, text=True)
            if res.returncode:
                raise RuntimeError(f"{n}: failed:\n{res.stderr[-3000:]}")
            return n

        with ThreadPoolExecutor(args.jobs) as pool:
            for k, n in enumerate(pool.map(run, todo), 1):
                el = time.perf_counter() - t0
                eta = el / k * (len(todo) - k)
                line = f"[{k}/{len(todo)}] {n}: done; elapsed {el:.0f} s, ETA {eta:.0f} s"
                print(line, flush=True)
    text = table(args.out, args.episodes)
    (args.out / "algorithms.md").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
