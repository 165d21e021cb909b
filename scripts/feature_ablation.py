"""The learner observation and reward options' ablation (issue 31; docs/rl.md, "Learner
observation options"): short PPO runs on SWM-v1, one per variant, evaluated on validation
episodes (seeds 100000 + i: never the test suites' 2000000 / 3000000) beside `ol`,
`pid-kalman` and `pid-kalman-observer`, with each variant's paired ratio to the variant it
is compared with.

    python scripts/feature_ablation.py --out out/ablation [--steps 300000] [--jobs 2]

Each variant trains with `swm-gym train` (one process per variant, ``--jobs`` at a time, one
torch thread each); a line per finished run (elapsed, ETA). Then one `swm-gym benchmark` of
every agent on the validation suite written to OUT/validation.yaml, and the table
(OUT/ablation.md). A variant whose model exists is not retrained (rerun to finish a cut run).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import yaml

from swm_gym.experiments.stats import entry_scores, paired_ratio

# the training distribution: v1's nominal task (0.2 N m of mixed torques, targets within 5 deg)
BASE = {
    "env_kwargs": {"disturbance": "mixed", "disturbance_max": 0.2},
    "n_envs": 16,
    "policy": "MlpPolicy",
    "learning_rate": 3.0e-4,
    "learning_rate_schedule": "linear",
    "target_kl": 0.02,
    "n_steps": 256,
    "batch_size": 1024,
    "n_epochs": 5,
    "gamma": 0.98,
    "gae_lambda": 0.95,
    "normalize_obs": True,
    "eval_episodes": 2,
    "eval_seed": 100_000,
    "tensorboard": False,
    "progress_bar": False,
    "seed": 1,
}
_FF_MEM = ["feedforward", "prev_action", "error_integral"]


def _res_pid(**extra) -> dict:
    """A residual on pid-kalman that sees its base's action and integrator, with ``extra``."""
    base = {"agent": "residual", "residual_base": "pid-kalman"}
    return {**base, "features": ["base_action", "base_integrator"], **extra}


# name: (agent options, the variant it is compared with)
VARIANTS: dict[str, tuple[dict, str | None]] = {
    "ppo": ({"agent": "ppo"}, None),
    "ppo+ff": ({"agent": "ppo", "features": ["feedforward"]}, "ppo"),
    "ppo+ff+prev": ({"agent": "ppo", "features": ["feedforward", "prev_action"]}, "ppo"),
    "ppo+ff+prev+int": ({"agent": "ppo", "features": _FF_MEM}, "ppo"),
    "ppo+ff+prev+int+op": ({"agent": "ppo", "features": [*_FF_MEM, "operating_point"]}, "ppo"),
    "ppo+ff+prev+int scale 0.1": (
        {"agent": "ppo", "features": _FF_MEM, "env_kwargs": {"error_scale_deg": 0.1}},
        "ppo+ff+prev+int",
    ),
    "ppo+ff+prev+int rate 1": (
        {"agent": "ppo", "features": _FF_MEM, "rate_weight": 1.0},
        "ppo+ff+prev+int",
    ),
    "res-ol": ({"agent": "residual", "residual_base": "ol"}, None),
    "res-ol+prev+int": (
        {"agent": "residual", "residual_base": "ol", "features": ["prev_action", "error_integral"]},
        "res-ol",
    ),
    "res-pid": ({"agent": "residual", "residual_base": "pid-kalman"}, None),
    "res-pid+base": (_res_pid(), "res-pid"),
    "res-pid+base std/3": (_res_pid(log_std_init=-2.0), "res-pid+base"),
    "res-pid+base std/8": (_res_pid(log_std_init=-3.0), "res-pid+base std/3"),
    "res-pid+base range/3": (_res_pid(residual_scale=0.03), "res-pid+base std/3"),
    "res-pid+base std/8 scale 0.05": (
        _res_pid(log_std_init=-3.0, env_kwargs={"error_scale_deg": 0.05}),
        "res-pid+base std/8",
    ),
    "res-pid+base std/8 scale 0.02": (
        _res_pid(log_std_init=-3.0, env_kwargs={"error_scale_deg": 0.02}),
        "res-pid+base std/8 scale 0.05",
    ),
    "res-ol+prev+int scale 0.1": (
        {
            "agent": "residual",
            "residual_base": "ol",
            "features": ["prev_action", "error_integral"],
            "env_kwargs": {"error_scale_deg": 0.1},
        },
        "res-ol+prev+int",
    ),
    # the orientation-only group (measured angles only), against pid-kalman-observer
    "orient x4": ({"agent": "orientation", "frame_stack": 4}, None),
    "orient+ff+prev+int": ({"agent": "orientation", "features": _FF_MEM}, "orient x4"),
    "res-obs": ({"agent": "residual_orientation", "residual_base": "pid-kalman-observer"}, None),
    "res-obs+base std/8 scale 0.05": (
        {
            **_res_pid(log_std_init=-3.0, env_kwargs={"error_scale_deg": 0.05}),
            "agent": "residual_orientation",
            "residual_base": "pid-kalman-observer",
        },
        "res-obs",
    ),
}
# exploration on the residual's scale: a from-scratch agent's std 0.135 x 5 N m; a residual's
# std 0.37 x its 0.5 N m range
LOG_STD = {"ppo": -2.0, "orientation": -2.0, "residual": -1.0, "residual_orientation": -1.0}
VALIDATION = {
    "name": "ablation_validation",
    "defaults": {"env_id": "SWM-v1", "episode_steps": 1000, "steady_window_s": 0.5},
    "scenarios": [
        {"name": "amp_0.2", "env_kwargs": {"disturbance": "mixed", "disturbance_max": 0.2}},
        {"name": "steps_0.5", "env_kwargs": {"disturbance": "step", "disturbance_max": 0.5}},
        {
            "name": "targets_10deg",
            "env_kwargs": {"target_max_deg": 10.0, "disturbance": "mixed", "disturbance_max": 0.2},
        },
    ],
}
# the open loop and v1's best non-optimizing full-state controller (pid-scheduled is at 4.4 deg
# on v1's measured rates: docs/benchmark.md)
CLASSICAL = ("ol", "pid-kalman", "pid-kalman-observer")


def slug(name: str) -> str:
    return name.replace("+", "_").replace(" ", "_").replace(".", "").replace("/", "_")


def config(name: str, steps: int) -> dict:
    opts, _ = VARIANTS[name]
    cfg = {**BASE, **{k: v for k, v in opts.items() if k not in ("env_kwargs", "log_std_init")}}
    cfg["env_kwargs"] = {**BASE["env_kwargs"], **opts.get("env_kwargs", {})}
    if cfg["agent"].startswith("residual"):
        cfg["residual_scale"] = opts.get("residual_scale", 0.1)
    cfg["policy_kwargs"] = {
        "net_arch": [128, 128],
        "log_std_init": opts.get("log_std_init", LOG_STD[cfg["agent"]]),
        "activation_fn": "tanh",
    }
    cfg.update(n_timesteps=steps, eval_freq=steps, checkpoint_freq=steps)
    return {"SWM-v1": cfg}


def agent_path(out: Path, name: str) -> Path:
    """The agent's weights under its variant's name (a leaderboard names an agent by its
    file: every run's is model.pt)."""
    return out / "agents" / f"{slug(name)}.pt"


def train_one(name: str, out: Path, steps: int) -> tuple[str, float]:
    d = out / slug(name)
    if agent_path(out, name).is_file():
        return name, 0.0
    d.mkdir(parents=True, exist_ok=True)
    cfg_path = out / f"{slug(name)}.yaml"
    cfg_path.write_text(yaml.safe_dump(config(name, steps), sort_keys=False))
    t = time.perf_counter()
    cmd = [sys.executable, "-m", "swm_gym.cli", "train", "--config", str(cfg_path), "--out"]
    res = subprocess.run([*cmd, str(d), "--overwrite"], capture_output=True, text=True)
    if res.returncode:
        raise RuntimeError(f"{name}: training failed:\n{res.stderr[-3000:]}")
    dst = agent_path(out, name)
    dst.parent.mkdir(exist_ok=True)
    shutil.copyfile(d / "model.json", dst.with_suffix(".json"))
    shutil.copyfile(d / "model.pt", dst)
    return name, time.perf_counter() - t


def table(out: Path) -> str:
    board = json.loads((out / "bench" / "leaderboard.json").read_text())
    scen = board["scenarios"]
    meta = {n: json.loads((out / slug(n) / "model.json").read_text()) for n in VARIANTS}
    rows = [
        "| variant | " + " | ".join(f"{s} [deg]" for s in scen) + " | ratio to its reference "
        "(geometric mean, paired 95 % CI) | amp_0.2: feedback torque, its rate [N m] | training "
        "[min, one thread] |",
        "|---|" + "---|" * (len(scen) + 3),
    ]
    names = [*CLASSICAL, *VARIANTS]
    for n in names:
        pol = n if n in CLASSICAL else slug(n)
        cells = []
        for s in scen.values():
            p = s["policies"][pol]
            lo, hi = p["rms_error_penalized_deg_gmean_ci95"]
            fail = f", {p['failure_rate']:.0%} failed" if p["failure_rate"] else ""
            cells.append(f"{p['rms_error_penalized_deg_gmean']:.3f} [{lo:.3f}, {hi:.3f}]{fail}")
        ref = None if n in CLASSICAL else VARIANTS[n][1]
        ratio = "-"
        if ref is not None:
            a = [v for s in scen.values() for v in entry_scores(s["policies"][slug(n)])]
            b = [v for s in scen.values() for v in entry_scores(s["policies"][slug(ref)])]
            r = paired_ratio(a, b)
            ci = r.get("ci95") or (float("nan"), float("nan"))
            ratio = f"{r['ratio']:.2f} [{ci[0]:.2f}, {ci[1]:.2f}] vs `{ref}`"
        cpu = "-" if n in CLASSICAL else f"{meta[n]['wall_time_s'] / 60:.1f}"
        first = next(iter(scen.values()))["policies"][pol]  # the nominal scenario's effort
        eff = (
            f"{first['rms_feedback_torque_nm_gmean']:.3f}, {first['rms_torque_rate_nm_gmean']:.3f}"
        )
        rows.append(f"| `{n}` | " + " | ".join(cells) + f" | {ratio} | {eff} | {cpu} |")
    return "\n".join(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--steps", type=int, default=300_000)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--episodes", type=int, default=16)
    ap.add_argument("--only", default=None, help="comma list of variants (default: all)")
    ap.add_argument("--table-only", action="store_true", help="the table of OUT's benchmark")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if args.table_only:
        print(table(args.out))
        return
    todo = list(VARIANTS) if args.only is None else args.only.split(",")
    unknown = [n for n in todo if n not in VARIANTS]
    if unknown:
        raise SystemExit(f"--only: unknown variants {unknown}; use some of {list(VARIANTS)}")
    t0 = time.perf_counter()
    with ThreadPoolExecutor(args.jobs) as pool:
        futs = [pool.submit(train_one, n, args.out, args.steps) for n in todo]
        for k, f in enumerate(futs, 1):
            name, wall = f.result()
            el = time.perf_counter() - t0
            eta = el / k * (len(todo) - k)
            took = f"{wall:.0f} s" if wall else "trained before"
            print(f"[{k}/{len(todo)}] {name}: {took}; elapsed {el:.0f} s, ETA {eta:.0f} s",
                  flush=True)  # fmt: skip
    if args.only is not None:
        return
    suite = args.out / "validation.yaml"
    suite.write_text(yaml.safe_dump(VALIDATION, sort_keys=False))
    pols = [*CLASSICAL, *(f"agent:{agent_path(args.out, n)}" for n in VARIANTS)]
    cmd = [sys.executable, "-m", "swm_gym.cli", "benchmark", "--suite", str(suite)]
    cmd += ["--policies", ",".join(pols), "--episodes", str(args.episodes), "--seed", "100000"]
    subprocess.run([*cmd, "--out", str(args.out / "bench"), "--overwrite"], check=True)
    text = table(args.out)
    (args.out / "ablation.md").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
