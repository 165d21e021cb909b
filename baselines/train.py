"""``swm-gym train --config FILE --out DIR [--resume CHECKPOINT]``: SB3 PPO on SWM-v0.

Config (YAML, RL-Zoo style: one top-level key, the env id, whose mapping holds the
hyperparameters; unknown keys are errors): see :data:`DEFAULTS` and configs/ppo_swm*.yaml.

Writes into DIR: ``progress.csv`` (SB3's logger: rollout, train and our ``eval/*`` rows),
``evaluations.csv`` (the periodic evaluation through the harness), ``checkpoints/`` (model zip
with its metadata JSON, every ``checkpoint_freq`` steps), ``model.zip`` + ``model.json`` (the
final agent and its metadata: kind, config, seeds, wall time, hardware, the env's share of the
wall time), ``learning_curve.png``. Seeds: the training envs are seeded ``seed + i`` (i < n_envs)
at the start and continue their own streams; the periodic evaluation uses ``eval_seed`` + i; the
held-out results in docs/results.md use seeds that neither touches.
"""

from __future__ import annotations

import csv
import json
import math
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["DEFAULTS", "load_config", "train"]

DEFAULTS: dict[str, Any] = {
    "agent": "ppo",  # ppo | residual | orientation (swm_baselines.agents.KINDS)
    "env_kwargs": {},  # SWM-v0 options (docs/envs.md); action/observation mode set by agent
    "n_envs": 16,
    "n_timesteps": 1_000_000,
    "policy": "MlpPolicy",
    "learning_rate": 3e-4,
    "learning_rate_schedule": "constant",  # constant | linear (to 0 at n_timesteps)
    "target_kl": None,  # PPO's early stop of an update's epochs (None: off)
    "n_steps": 256,
    "batch_size": 1024,
    "n_epochs": 10,
    "gamma": 0.99,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "ent_coef": 0.0,
    "vf_coef": 0.5,
    "max_grad_norm": 0.5,
    "policy_kwargs": {"net_arch": [128, 128], "log_std_init": -1.0, "activation_fn": "tanh"},
    "seed": 1,
    "frame_stack": 1,
    "normalize_obs": False,  # divide observations by the typical magnitudes of envs.layout
    "residual_base": "pid",
    "residual_scale": 0.1,
    "eval_freq": 100_000,
    "eval_episodes": 8,
    "eval_seed": 100_000,
    "eval_scenario": "random_torques",
    "checkpoint_freq": 250_000,
    "torch_threads": 1,
}
POLICY_KWARGS = {"net_arch", "log_std_init", "activation_fn", "ortho_init"}


def load_config(path: str | Path) -> tuple[str, dict[str, Any]]:
    """(env id, config with defaults filled in); ValueError naming any bad key or value."""
    import yaml

    p = Path(path)
    if not p.is_file():
        raise ValueError(f"config: no such file {p}")
    data = yaml.safe_load(p.read_text())
    if not isinstance(data, dict) or len(data) != 1:
        raise ValueError(f"{p}: expected one top-level key (the env id, e.g. SWM-v0)")
    env_id, cfg = next(iter(data.items()))
    if env_id not in ("SWM-v0", "SWMTrack-v0"):
        raise ValueError(f"{p}: unknown env id {env_id!r}; use SWM-v0 or SWMTrack-v0")
    cfg = dict(cfg or {})
    unknown = set(cfg) - set(DEFAULTS)
    if unknown:
        raise ValueError(f"{p}: unknown key(s) {sorted(unknown)}; allowed: {sorted(DEFAULTS)}")
    out = {**DEFAULTS, **cfg}
    pk = {**DEFAULTS["policy_kwargs"], **(out["policy_kwargs"] or {})}
    if set(pk) - POLICY_KWARGS:
        raise ValueError(f"{p}: unknown policy_kwargs {sorted(set(pk) - POLICY_KWARGS)}")
    out["policy_kwargs"] = pk
    for k in (
        "n_envs",
        "n_steps",
        "batch_size",
        "n_epochs",
        "seed",
        "frame_stack",
        "eval_freq",
        "eval_episodes",
        "eval_seed",
        "checkpoint_freq",
        "torch_threads",
    ):
        if not (isinstance(out[k], int) and out[k] >= (0 if k in ("seed", "eval_seed") else 1)):
            raise ValueError(f"{p}: {k} must be a positive integer, got {out[k]!r}")
    out["n_timesteps"] = int(float(out["n_timesteps"]))
    if out["n_timesteps"] < 1:
        raise ValueError(f"{p}: n_timesteps must be >= 1")
    if (out["n_steps"] * out["n_envs"]) % out["batch_size"]:
        raise ValueError(f"{p}: batch_size must divide n_steps * n_envs")
    for k in (
        "learning_rate",
        "gamma",
        "gae_lambda",
        "clip_range",
        "ent_coef",
        "vf_coef",
        "max_grad_norm",
        "residual_scale",
    ):
        v = out[k]
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise ValueError(f"{p}: {k} must be a finite number >= 0, got {v!r}")
    from swm_baselines.agents import KINDS

    if out["agent"] not in KINDS:
        raise ValueError(f"{p}: agent must be one of {KINDS}, got {out['agent']!r}")
    if not isinstance(out["env_kwargs"], dict):
        raise ValueError(f"{p}: env_kwargs must be a mapping")
    bad = {"action_mode", "observation_mode"} & set(out["env_kwargs"])
    if bad:
        raise ValueError(f"{p}: env_kwargs {sorted(bad)} are set by the agent kind")
    return env_id, out


def _env_kwargs(cfg: dict) -> dict:
    kw = dict(cfg["env_kwargs"])
    kw["action_mode"] = "torque"
    kw["observation_mode"] = "orientation" if cfg["agent"] == "orientation" else "full"
    if "target_deg" in kw and kw["target_deg"] is not None:
        kw["target_deg"] = tuple(kw["target_deg"])
    return kw


def make_env(env_id: str, cfg: dict, n_envs: int, seed: int):
    """The training VecEnv: native batched SWM envs -> timing -> agent preprocessing ->
    VecMonitor (episode statistics)."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import VecMonitor

    from swm_baselines.agents import Preprocess, PreprocessVecEnv, TimedVecEnv
    from swm_gym.control.context import context_from_env
    from swm_gym.envs.sb3 import SWMSB3VecEnv

    kw = _env_kwargs(cfg)
    max_steps = gym.spec(env_id).max_episode_steps or 2000
    base = SWMSB3VecEnv(n_envs, max_episode_steps=max_steps, **kw)
    if env_id == "SWMTrack-v0":
        raise ValueError("training on SWMTrack-v0 is not supported yet (the adapter is SWM-v0's)")
    base.seed(seed)
    timed = TimedVecEnv(base)
    ctx = context_from_env(base.venv)
    pre = Preprocess(
        cfg["agent"],
        ctx,
        cfg["frame_stack"],
        cfg["residual_base"],
        cfg["residual_scale"],
        bool(cfg["normalize_obs"]),
    )
    return VecMonitor(PreprocessVecEnv(timed, pre)), timed


def _meta(cfg: dict, obs_dim: int, extra: dict) -> dict:
    return {
        "kind": cfg["agent"],
        "frame_stack": cfg["frame_stack"],
        "residual_base": cfg["residual_base"] if cfg["agent"] == "residual" else None,
        "residual_scale": cfg["residual_scale"] if cfg["agent"] == "residual" else 0.0,
        "normalize_obs": bool(cfg["normalize_obs"]),
        "observation_dim": obs_dim,
        **extra,
    }


def _hardware() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} logical CPUs, {platform.system()} {platform.release()}"


def train(
    config: str | Path, out: str | Path, resume: str | Path | None = None, quiet: bool = False
) -> dict:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import configure

    from swm_baselines.agents import RLPolicy
    from swm_gym.control.context import context_from_env
    from swm_gym.experiments.harness import evaluate, load_scenario

    env_id, cfg = load_config(config)
    out = Path(out)
    (out / "checkpoints").mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(cfg["torch_threads"])
    venv, timed = make_env(env_id, cfg, cfg["n_envs"], cfg["seed"])
    obs_dim = venv.observation_space.shape[0]
    scenario = load_scenario(cfg["eval_scenario"])
    import gymnasium as gym

    eval_env = gym.make(env_id, **_env_kwargs(cfg))
    ctx = context_from_env(eval_env)
    eval_env.close()
    act = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}
    pk = dict(cfg["policy_kwargs"])
    if pk.get("activation_fn") not in act:
        raise ValueError(f"policy_kwargs.activation_fn: use one of {sorted(act)}")
    pk["activation_fn"] = act[pk["activation_fn"]]
    if resume is not None:
        if not Path(resume).is_file():
            raise ValueError(f"resume: no such checkpoint {resume}")
        model = PPO.load(str(resume), env=venv, device="cpu")
        if model.observation_space.shape != (obs_dim,):
            raise ValueError(f"resume: {resume} was trained on another observation shape")
    else:
        lr0 = float(cfg["learning_rate"])
        # SB3 calls a schedule with the remaining fraction of this learn() call (1 -> 0)
        lr = (lambda f: lr0 * f) if cfg["learning_rate_schedule"] == "linear" else lr0
        model = PPO(
            cfg["policy"],
            venv,
            learning_rate=lr,
            target_kl=cfg["target_kl"],
            n_steps=cfg["n_steps"],
            batch_size=cfg["batch_size"],
            n_epochs=cfg["n_epochs"],
            gamma=cfg["gamma"],
            gae_lambda=cfg["gae_lambda"],
            clip_range=cfg["clip_range"],
            ent_coef=cfg["ent_coef"],
            vf_coef=cfg["vf_coef"],
            max_grad_norm=cfg["max_grad_norm"],
            policy_kwargs=pk,
            seed=cfg["seed"],
            device="cpu",
            verbose=0,
        )
    model.set_logger(configure(str(out), ["csv"]))
    evals_path = out / "evaluations.csv"
    new_file = not evals_path.exists() or resume is None
    t_start = time.perf_counter()
    meta_extra = {"env_id": env_id, "config": cfg, "config_file": str(config)}

    class Callback(BaseCallback):
        def __init__(self):
            super().__init__()
            self.next_eval = model.num_timesteps + cfg["eval_freq"]
            self.next_ckpt = model.num_timesteps + cfg["checkpoint_freq"]
            self.t_last = time.perf_counter()
            self.eval_time = 0.0
            self.last_eval = -1

        def _on_step(self) -> bool:
            n = self.num_timesteps
            if not quiet and (time.perf_counter() - self.t_last > 5 or n >= cfg["n_timesteps"]):
                self.t_last = time.perf_counter()
                frac = min(1.0, n / cfg["n_timesteps"])
                el = time.perf_counter() - t_start
                bar = "#" * int(30 * frac)
                if not quiet:
                    print(
                        f"\r[{bar:<30}] {n:,}/{cfg['n_timesteps']:,} steps, {el:.0f} s",
                        end="",
                        file=sys.stderr,
                        flush=True,
                    )
            if n >= self.next_ckpt:
                self.next_ckpt += cfg["checkpoint_freq"]
                _save(model, out / "checkpoints" / f"model_{n}", cfg, obs_dim, meta_extra)
            if n >= self.next_eval:
                self.next_eval += cfg["eval_freq"]
                self._evaluate(n)
            return True

        def _evaluate(self, n: int) -> None:
            if n == self.last_eval:
                return
            self.last_eval = n
            t0 = time.perf_counter()
            pol = RLPolicy(model, _meta(cfg, obs_dim, {}), ctx, name="agent")
            res = evaluate([pol], scenario, cfg["eval_episodes"], cfg["eval_seed"])
            m = res["policies"]["agent"]
            row = {
                "timesteps": n,
                "wall_s": time.perf_counter() - t_start,
                **{
                    k: m[k]
                    for k in ("rms_error_deg", "max_ss_error_deg", "rms_current_a", "failure_rate")
                },
            }
            for k, v in row.items():
                if k != "timesteps":
                    self.logger.record(f"eval/{k}", v)
            write_header = not evals_path.exists()
            with evals_path.open("a", newline="") as f:
                w = csv.DictWriter(f, fieldnames=list(row))
                if write_header:
                    w.writeheader()
                w.writerow(row)
            self.eval_time += time.perf_counter() - t0

    if new_file and evals_path.exists():
        evals_path.unlink()
    cb = Callback()
    remaining = cfg["n_timesteps"] - model.num_timesteps
    if remaining > 0:
        model.learn(total_timesteps=remaining, callback=cb, reset_num_timesteps=False)
    cb._evaluate(model.num_timesteps)
    if not quiet:
        print(file=sys.stderr)
    wall = time.perf_counter() - t_start
    extra = {
        **meta_extra,
        "timesteps": int(model.num_timesteps),
        "wall_time_s": wall,
        "eval_time_s": cb.eval_time,
        # the residual agents' base controller runs in the preprocessing, outside the env
        "base_controller_time_s": venv.venv.base_time,
        "env_time_s": timed.env_time,
        # the env's share of PPO's own time (wall time less the periodic evaluations)
        "env_share": timed.env_time / (wall - cb.eval_time) if wall > cb.eval_time else None,
        "hardware": _hardware(),
        "torch": torch.__version__,
        "command": f"swm-gym train --config {config} --out {out}"
        + (f" --resume {resume}" if resume else ""),
        "resumed_from": str(resume) if resume else None,
    }
    _save(model, out / "model", cfg, obs_dim, extra)
    model.logger.close()  # SB3's CSV writer keeps progress.csv open otherwise
    venv.close()
    _plot_curves(out)
    return extra


def _save(model, path: Path, cfg: dict, obs_dim: int, extra: dict) -> None:
    model.save(str(path))
    meta = _meta(cfg, obs_dim, extra)
    Path(str(path) + ".json").write_text(json.dumps(meta, indent=1, default=str) + "\n")


def _plot_curves(out: Path) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    ev = out / "evaluations.csv"
    prog = out / "progress.csv"
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
    if prog.exists():
        rows = _rows(prog)
        x = [float(r["time/total_timesteps"]) for r in rows if r.get("rollout/ep_rew_mean")]
        y = [float(r["rollout/ep_rew_mean"]) for r in rows if r.get("rollout/ep_rew_mean")]
        ax[0].plot(x, y)
    ax[0].set_xlabel("timesteps")
    ax[0].set_ylabel("training episode return")
    if ev.exists():
        rows = _rows(ev)
        x = [int(r["timesteps"]) for r in rows]
        ax[1].plot(x, [float(r["rms_error_deg"] or np.nan) for r in rows], "o-", label="RMS")
        ax[1].plot(x, [float(r["max_ss_error_deg"] or np.nan) for r in rows], "s-", label="max ss")
        ax[1].set_yscale("log")
        ax[1].legend()
    ax[1].set_xlabel("timesteps")
    ax[1].set_ylabel("eval error [deg] (random_torques)")
    fig.tight_layout()
    fig.savefig(out / "learning_curve.png", dpi=110)
    plt.close(fig)


def _rows(path: Path) -> list[dict]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))
