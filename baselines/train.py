"""``swm-gym train --config FILE --out DIR [--resume CHECKPOINT]``: SB3 PPO on SWM-v0.

``algorithm: recurrent_ppo`` trains sb3-contrib's RecurrentPPO instead (``policy:
MlpLstmPolicy``; ``policy_kwargs`` may set ``lstm_hidden_size``, ``n_lstm_layers``,
``shared_lstm``, ``enable_critic_lstm``): the policy keeps an LSTM state across the steps of
an episode, which an orientation-only agent can use instead of a frame stack.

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

import dataclasses
import math
import os
import platform
import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from swm_baselines.checkpoint import Chain, latest_checkpoint, load_checkpoint, save_checkpoint
from swm_baselines.logs import append_row, count_rows, cut_to, progress_csv, read_rows
from swm_baselines.safe_format import save_policy
from swm_gym.control.registry import CONTROLLERS
from swm_gym.envs.config import task_config
from swm_gym.envs.seeding import spawn_seeds
from swm_gym.experiments.scenarios import scenario_names
from swm_gym.files.atomic import atomic_write, save_figure
from swm_gym.files.outdir import claim_out_dir
from swm_gym.files.readers import load_yaml

__all__ = ["DEFAULTS", "load_config", "train"]

DEFAULTS: dict[str, Any] = {
    "agent": "ppo",  # ppo | residual | orientation (swm_baselines.agents.KINDS)
    "algorithm": "ppo",  # ppo (SB3) | recurrent_ppo (sb3-contrib, policy MlpLstmPolicy)
    "env_kwargs": {},  # SWM-v0 options (docs/envs.md); action/observation mode set by agent
    # the training distribution as a mixture: a list of env-option mappings, each applied over
    # env_kwargs to an equal share of the n_envs (empty: every env runs env_kwargs)
    "env_mixture": [],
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
    # periodic validation on a suite instead (its scenarios of the training env id; the mean
    # over them is logged), optionally only some scenarios (patterns, as benchmark --scenarios)
    "eval_suite": None,
    "eval_suite_only": None,
    "checkpoint_freq": 250_000,
    "torch_threads": 1,
    "tensorboard": True,  # SB3's TensorBoard output in DIR/tb (tensorboard --logdir DIR/tb)
    "progress_bar": True,  # SB3's progress bar (tqdm + rich; off when quiet)
}
POLICY_KWARGS = {"net_arch", "log_std_init", "activation_fn", "ortho_init"}
# RecurrentPPO's LSTM (sb3-contrib's RecurrentActorCriticPolicy): allowed with it only
LSTM_KWARGS = {"lstm_hidden_size", "n_lstm_layers", "shared_lstm", "enable_critic_lstm"}
ALGORITHMS = {"ppo": "MlpPolicy", "recurrent_ppo": "MlpLstmPolicy"}  # algorithm: its policy
ACTIVATIONS = ("tanh", "relu")
# sizes past these are typos, not runs (n_envs: the native batch; 1e10 steps: months here)
LIMITS = {
    "n_envs": 4096,
    "n_steps": 1 << 20,
    "batch_size": 1 << 24,
    "n_epochs": 1000,
    "frame_stack": 64,
    "eval_episodes": 4096,
    "torch_threads": 1024,
    "n_timesteps": 10**10,
}


# the env ids a config may train on (the shipped agents: v0; docs/envs.md, "Versions")
TRAIN_ENV_IDS = ("SWM-v0", "SWMTrack-v0", "SWM-v1", "SWMTrack-v1")


def load_config(path: str | Path) -> tuple[str, dict[str, Any]]:
    """(env id, config with defaults filled in); ValueError naming any bad key or value."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"config: no such file {p}")
    data = load_yaml(p)
    if not isinstance(data, dict) or len(data) != 1:
        raise ValueError(f"{p}: expected one top-level key (the env id, e.g. SWM-v0)")
    env_id, cfg = next(iter(data.items()))
    if env_id not in TRAIN_ENV_IDS:
        raise ValueError(f"{p}: unknown env id {env_id!r}; use one of {', '.join(TRAIN_ENV_IDS)}")
    cfg = dict(cfg or {})
    unknown = set(cfg) - set(DEFAULTS)
    if unknown:
        raise ValueError(f"{p}: unknown key(s) {sorted(unknown)}; allowed: {sorted(DEFAULTS)}")
    out = {**DEFAULTS, **cfg}
    pk = {**DEFAULTS["policy_kwargs"], **(out["policy_kwargs"] or {})}
    allowed = POLICY_KWARGS | (LSTM_KWARGS if out["algorithm"] == "recurrent_ppo" else set())
    if set(pk) - allowed:
        extra = " (the LSTM's keys need algorithm: recurrent_ppo)" if set(pk) & LSTM_KWARGS else ""
        raise ValueError(f"{p}: unknown policy_kwargs {sorted(set(pk) - allowed)}{extra}")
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
        v, lo = out[k], (0 if k in ("seed", "eval_seed") else 1)
        if isinstance(v, bool) or not (isinstance(v, int) and v >= lo):
            raise ValueError(f"{p}: {k} must be an integer >= {lo}, got {v!r}")
        if k in LIMITS and v > LIMITS[k]:
            raise ValueError(f"{p}: {k} must be <= {LIMITS[k]:,}, got {v:,}")
    n = out["n_timesteps"]
    if isinstance(n, bool) or not isinstance(n, int | float) or not math.isfinite(n):
        raise ValueError(f"{p}: n_timesteps must be a finite number, got {n!r}")
    if not 1 <= n <= LIMITS["n_timesteps"]:
        raise ValueError(f"{p}: n_timesteps must be in [1, {LIMITS['n_timesteps']:.0e}], got {n!r}")
    out["n_timesteps"] = int(n)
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
    _check_values(p, out, env_id)
    return env_id, out


def _check_values(p: Path, out: dict[str, Any], env_id: str) -> None:
    """The values' ranges and choices (ValueError naming the key and what is allowed)."""

    def bad(key: str, allowed: str) -> ValueError:
        return ValueError(f"{p}: {key} must be {allowed}, got {out[key]!r}")

    choices = {
        "algorithm": tuple(ALGORITHMS),
        "learning_rate_schedule": ("constant", "linear"),
        "eval_scenario": tuple(scenario_names()),
    }
    for key, allowed in choices.items():
        if out[key] not in allowed:
            raise bad(key, f"one of {list(allowed)}")
    if out["policy"] != ALGORITHMS[out["algorithm"]]:
        raise bad(
            "policy", f"one of {[ALGORITHMS[out['algorithm']]]} with algorithm {out['algorithm']}"
        )
    if out["algorithm"] == "recurrent_ppo":
        try:
            import sb3_contrib  # noqa: F401
        except ImportError:
            raise ValueError(
                f"{p}: algorithm recurrent_ppo needs sb3-contrib (in the train extra)"
            ) from None
    for key in ("learning_rate", "clip_range", "max_grad_norm"):
        if not out[key] > 0:
            raise bad(key, "> 0")
    if not 0 < out["gamma"] <= 1:
        raise bad("gamma", "in (0, 1]")
    if not 0 <= out["gae_lambda"] <= 1:
        raise bad("gae_lambda", "in [0, 1]")
    if out["target_kl"] is not None and not (
        isinstance(out["target_kl"], int | float)
        and math.isfinite(out["target_kl"])
        and out["target_kl"] > 0
    ):
        raise bad("target_kl", "null or a finite number > 0")
    for key in ("normalize_obs", "tensorboard", "progress_bar"):
        if not isinstance(out[key], bool):
            raise bad(key, "true or false")
    if out["batch_size"] > out["n_steps"] * out["n_envs"]:
        raise bad("batch_size", f"<= n_steps * n_envs = {out['n_steps'] * out['n_envs']}")
    if out["agent"] == "residual" and out["residual_base"] not in CONTROLLERS:
        raise bad("residual_base", f"one of {list(CONTROLLERS)}")
    if out["agent"] == "residual" and not out["residual_scale"] > 0:
        raise bad("residual_scale", "> 0 for a residual agent")
    pk = out["policy_kwargs"]
    arch = pk.get("net_arch")
    ok = isinstance(arch, list) and 1 <= len(arch) <= 16
    if not (ok and all(type(n) is int and 0 < n <= 4096 for n in arch)):
        raise ValueError(
            f"{p}: policy_kwargs.net_arch must be a list of 1-16 ints in [1, 4096], got {arch!r}"
        )
    if pk.get("activation_fn") not in ACTIVATIONS:
        raise ValueError(
            f"{p}: policy_kwargs.activation_fn must be one of {ACTIVATIONS}, got "
            f"{pk.get('activation_fn')!r}"
        )
    lsi = pk.get("log_std_init", -1.0)
    if not (isinstance(lsi, int | float) and math.isfinite(lsi)):
        raise ValueError(f"{p}: policy_kwargs.log_std_init must be a finite number, got {lsi!r}")
    for key in ("ortho_init", "shared_lstm", "enable_critic_lstm"):
        if key in pk and not isinstance(pk[key], bool):
            raise ValueError(f"{p}: policy_kwargs.{key} must be true or false")
    for key in ("lstm_hidden_size", "n_lstm_layers"):
        if key in pk and not (isinstance(pk[key], int) and pk[key] >= 1):
            raise ValueError(f"{p}: policy_kwargs.{key} must be a positive integer")
    if pk.get("shared_lstm") and pk.get("enable_critic_lstm", True):
        raise ValueError(
            f"{p}: policy_kwargs.shared_lstm: true needs enable_critic_lstm: false (sb3-contrib)"
        )
    mix = out["env_mixture"]
    if not (isinstance(mix, list) and all(isinstance(m, dict) for m in mix)):
        raise bad("env_mixture", "a list of env-option mappings")
    if mix and out["n_envs"] % len(mix):
        raise bad("n_envs", f"a multiple of the {len(mix)} env_mixture parts")
    for i, m in enumerate(mix):
        clash = {"action_mode", "observation_mode"} & set(m)
        if clash:
            raise ValueError(f"{p}: env_mixture[{i}]: {sorted(clash)} are set by the agent kind")
    for i, kw in enumerate(_part_kwargs(out)):  # the env options, as the env would check them
        where = f"env_mixture[{i}]" if mix else "env_kwargs"
        try:
            task_config(kw)
        except ValueError as e:
            raise ValueError(f"{p}: {where}: {e}") from None
    if out["eval_suite"] is not None:
        from swm_gym.experiments.suite import load_suite

        if not isinstance(out["eval_suite"], str):
            raise bad("eval_suite", "null or a suite name / YAML path")
        try:
            _, scs = load_suite(out["eval_suite"], out["eval_suite_only"])
        except ValueError as e:
            raise ValueError(f"{p}: eval_suite: {e}") from None
        if not [s for s in scs if s.env_id == env_id]:
            raise bad("eval_suite", f"a suite with scenarios of {env_id}")
    elif out["eval_suite_only"] is not None:
        raise bad("eval_suite_only", "null without an eval_suite")


def _env_kwargs(cfg: dict, part: dict | None = None) -> dict:
    kw = {**cfg["env_kwargs"], **(part or {})}
    kw["action_mode"] = "torque"
    kw["observation_mode"] = "orientation" if cfg["agent"] == "orientation" else "full"
    for k in ("target_deg", "disturbance_freq_hz"):
        if kw.get(k) is not None:
            kw[k] = tuple(kw[k])
    return kw


def _part_kwargs(cfg: dict) -> list[dict]:
    """The env options of each part of the training mixture (one part without a mixture)."""
    return [_env_kwargs(cfg, m) for m in (cfg["env_mixture"] or [{}])]


def make_env(env_id: str, cfg: dict, n_envs: int, seed: int):
    """The training VecEnv and its parts: per part of the mixture, native batched SWM envs ->
    timing -> agent preprocessing; the parts side by side (ConcatVecEnv) -> VecMonitor
    (episode statistics). Env i of the whole (parts in order) is seeded with the i-th of
    ``spawn_seeds(seed, n_envs, "train_envs")``: two training seeds share no env stream."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import VecMonitor

    from swm_baselines.agents import ConcatVecEnv, Preprocess, PreprocessVecEnv, TimedVecEnv
    from swm_gym.control.context import context_from_env
    from swm_gym.envs.sb3 import SWMSB3VecEnv

    spec = gym.spec(env_id)
    max_steps = spec.max_episode_steps or 2000
    # the id's registered options (SWMTrack-v0: the moving target) under the config's
    parts = [{**spec.kwargs, **kw} for kw in _part_kwargs(cfg)]
    per = n_envs // len(parts)
    seeds = spawn_seeds(seed, n_envs, "train_envs")
    chains = []
    for k, kw in enumerate(parts):
        base = SWMSB3VecEnv(per, max_episode_steps=max_steps, **kw)
        base.seed_envs(seeds[k * per : (k + 1) * per])
        timed = TimedVecEnv(base)
        pre = Preprocess(
            cfg["agent"],
            context_from_env(base.venv),
            cfg["frame_stack"],
            cfg["residual_base"],
            cfg["residual_scale"],
            bool(cfg["normalize_obs"]),
        )
        chains.append(Chain(PreprocessVecEnv(timed, pre), timed, base))
    return VecMonitor(ConcatVecEnv([c.pre for c in chains])), chains


def _meta(cfg: dict, obs_dim: int, extra: dict) -> dict:
    return {
        "kind": cfg["agent"],
        "algorithm": cfg["algorithm"],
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


def _resolve_resume(resume: str | Path | None, out: Path, trust_pickle: bool) -> Path | None:
    """The checkpoint to resume from (``latest``: the latest complete one in ``out``)."""
    if resume is None:
        return None
    if str(resume) == "latest":
        ckpt = latest_checkpoint(out)
        if ckpt is None:
            raise ValueError(f"resume: no complete checkpoint in {out / 'checkpoints'}")
        return ckpt
    ckpt = Path(resume)
    if not ckpt.is_file():
        raise ValueError(f"resume: no such checkpoint {ckpt}")
    if ckpt.suffix == ".zip" and not trust_pickle:
        raise ValueError(
            f"resume: {ckpt} is an SB3 zip, which is unpickled on load (a crafted file runs "
            "arbitrary code); resume from a safe checkpoint (checkpoints/model_N.pt) or pass "
            "--trust-pickle if you trust this file"
        )
    if ckpt.suffix not in (".pt", ".zip"):
        raise ValueError(f"resume: {ckpt} is neither a checkpoint .pt nor an SB3 .zip")
    return ckpt


def _nonneg(v: Any, key: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < 0:
        raise ValueError(f"resume: the checkpoint's {key} must be an integer >= 0, got {v!r}")
    return v


def _build(algo: Any, venv, cfg: dict) -> Any:
    import torch

    act = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}
    pk = dict(cfg["policy_kwargs"])
    pk["activation_fn"] = act[pk["activation_fn"]]
    lr0 = float(cfg["learning_rate"])
    # SB3 calls a schedule with the remaining fraction of the run (1 -> 0)
    lr = (lambda f: lr0 * f) if cfg["learning_rate_schedule"] == "linear" else lr0
    keys = ("target_kl", "n_steps", "batch_size", "n_epochs", "gamma", "gae_lambda")
    keys += ("clip_range", "ent_coef", "vf_coef", "max_grad_norm", "seed")
    return algo(
        cfg["policy"], venv, learning_rate=lr, policy_kwargs=pk, device="cpu", verbose=0,
        **{k: cfg[k] for k in keys},
    )  # fmt: skip


def train(
    config: str | Path,
    out: str | Path,
    resume: str | Path | None = None,
    quiet: bool = False,
    trust_pickle: bool = False,
    on_eval: Callable[[dict], None] | None = None,
    overwrite: bool = False,
) -> dict:
    """Train (or resume) an agent; see the module docstring. Resuming a safe checkpoint
    (``checkpoints/model_N.pt``, or ``"latest"``: the latest complete one in ``out``)
    continues exactly: weights, optimizer, RNGs, env states, the logger's pending values,
    the evaluation / checkpoint schedule and the time counters (swm_baselines.checkpoint);
    the logs are cut back to the checkpoint's rows (the later ones move to
    ``*.superseded_N.csv``) and continue as an uninterrupted run's. ``out`` is claimed
    (swm_gym.files.claim_out_dir: locked while training, refused if it holds a user's files
    unless ``overwrite``). SIGINT or SIGTERM finishes the current update, saves a checkpoint
    and stops (a second SIGINT quits). ``on_eval(row)`` is called with each periodic
    evaluation's row (a sweep reports it)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import Logger

    env_id, cfg = load_config(config)
    out = Path(out)
    # resuming from a checkpoint inside out says that out is a training folder (copied ones too)
    inside = (
        resume is not None
        and str(resume) != "latest"
        and out.resolve() in Path(resume).resolve().parents
    )
    claim = claim_out_dir(out, f"swm-gym train --config {config}", overwrite=overwrite or inside)
    try:
        return _train(
            env_id, cfg, config, out, _resolve_resume(resume, out, trust_pickle), quiet, on_eval,
            (torch, PPO, BaseCallback, Logger), resume,
        )  # fmt: skip
    finally:
        claim.release()


def _train(env_id, cfg, config, out, ckpt, quiet, on_eval, libs, resume) -> dict:
    torch, PPO, BaseCallback, Logger = libs
    (out / "checkpoints").mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(cfg["torch_threads"])
    venv, chains = make_env(env_id, cfg, cfg["n_envs"], cfg["seed"])
    obs_dim = venv.observation_space.shape[0]
    validate = Validation.from_config(env_id, cfg)
    algo: Any = PPO
    if cfg["algorithm"] == "recurrent_ppo":
        from sb3_contrib import RecurrentPPO

        algo = RecurrentPPO
    model = _build(algo, venv, cfg)
    progress_path, evals_path = out / "progress.csv", out / "evaluations.csv"
    model.set_logger(Logger(str(out), [progress_csv(progress_path)]))
    schedule = {"next_eval": cfg["eval_freq"], "next_ckpt": cfg["checkpoint_freq"], "last_eval": -1}
    # what earlier segments of this run spent (summed into the totals) and did
    prior = {"wall_time_s": 0.0, "eval_time_s": 0.0, "iterations": 0}
    log_rows = None
    if ckpt is not None and ckpt.suffix == ".pt":
        manifest = load_checkpoint(model, venv, ckpt, cfg, obs_dim)
        schedule = manifest["schedule"]
        ts = manifest["train_state"]
        for k in prior:
            v = ts.get(k, 0)
            if isinstance(v, bool) or not isinstance(v, int | float) or not 0 <= v < math.inf:
                raise ValueError(f"resume: {ckpt}: train_state.{k} must be a number >= 0")
            prior[k] = type(prior[k])(v)
        log_rows = ts.get("log_rows")
    elif ckpt is not None:  # a trusted SB3 zip: weights and counters; the envs start anew
        model = algo.load(str(ckpt), env=venv, device="cpu")
        model.set_logger(Logger(str(out), [progress_csv(progress_path)]))
        if model.observation_space.shape != (obs_dim,):
            raise ValueError(f"resume: {ckpt} was trained on another observation shape")
        schedule["next_eval"] = model.num_timesteps + cfg["eval_freq"]
        schedule["next_ckpt"] = model.num_timesteps + cfg["checkpoint_freq"]
    remaining = cfg["n_timesteps"] - model.num_timesteps
    if ckpt is not None and remaining <= 0:
        raise ValueError(
            f"resume: {ckpt} is at {model.num_timesteps:,} steps, already n_timesteps = "
            f"{cfg['n_timesteps']:,}: nothing to train (raise n_timesteps in the config)"
        )
    if isinstance(log_rows, dict):  # v1 checkpoints kept no row counts: the logs stay
        for path, key in ((progress_path, "progress"), (evals_path, "evaluations")):
            cut_to(path, _nonneg(log_rows.get(key), f"log_rows.{key}"), str(model.num_timesteps))
    if cfg["tensorboard"]:
        model.logger.output_formats.append(_tensorboard(out / "tb"))
    t_start = time.perf_counter()
    meta_extra = {"env_id": env_id, "config": cfg, "config_file": str(config)}
    stop: dict[str, Any] = {"requested": False, "saved": None}

    class Callback(BaseCallback):
        def __init__(self):
            super().__init__()
            self.eval_time = prior["eval_time_s"]
            self.iterations = prior["iterations"]

        def _on_training_start(self) -> None:
            # SB3 counts time and iterations per learn() call: continue the earlier segments'
            model.start_time -= int(prior["wall_time_s"] * 1e9)
            model._num_timesteps_at_start = 0  # fps: over the whole run
            dump = model.dump_logs
            model.dump_logs = lambda iteration=0: dump(iteration + prior["iterations"])

        def _on_rollout_end(self) -> None:
            self.iterations += 1

        def _on_rollout_start(self) -> None:
            # rollout boundaries: a checkpoint here resumes exactly
            n = self.num_timesteps
            if n >= schedule["next_ckpt"] or stop["requested"]:
                if n >= schedule["next_ckpt"]:
                    schedule["next_ckpt"] += cfg["checkpoint_freq"]
                stem = out / "checkpoints" / f"model_{n}"
                extra = {
                    "wall_time_s": prior["wall_time_s"] + time.perf_counter() - t_start,
                    "eval_time_s": self.eval_time,
                    "iterations": self.iterations,
                    "log_rows": {
                        "progress": count_rows(progress_path),
                        "evaluations": count_rows(evals_path),
                    },
                }
                meta = _meta(cfg, obs_dim, meta_extra)
                stop["saved"] = save_checkpoint(model, venv, stem, meta, dict(schedule), extra)

        def _on_step(self) -> bool:
            n = self.num_timesteps
            if stop["requested"] and stop["saved"] is not None:
                return False
            if n >= schedule["next_eval"]:
                schedule["next_eval"] += cfg["eval_freq"]
                self.evaluate(n)
            return True

        def evaluate(self, n: int) -> None:
            if n == schedule["last_eval"]:
                return
            schedule["last_eval"] = n
            t0 = time.perf_counter()
            m = validate(model, _meta(cfg, obs_dim, {}))
            wall = prior["wall_time_s"] + time.perf_counter() - t_start
            row = {"timesteps": n, "wall_s": wall, **m["mean"]}
            for k, v in row.items():
                if k != "timesteps":
                    model.logger.record(f"eval/{k}", v)
            append_row(evals_path, row)
            self.eval_time += time.perf_counter() - t0
            if on_eval is not None:
                on_eval(row)

    def on_stop(signum, frame):
        stop["requested"] = True
        signal.signal(signal.SIGINT, signal.default_int_handler)  # a second one quits
        name = signal.Signals(signum).name
        print(
            f"\n{name}: finishing this update, then saving a checkpoint (Ctrl-C again "
            "to quit without)",
            file=sys.stderr,
        )

    cb = Callback()
    in_main = threading.current_thread() is threading.main_thread()
    old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)} if in_main else {}
    for s in old:
        signal.signal(s, on_stop)
    try:
        model.learn(
            total_timesteps=remaining,
            callback=cb,
            reset_num_timesteps=False,
            progress_bar=bool(cfg["progress_bar"]) and not quiet,
        )
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        model.__dict__.pop("dump_logs", None)  # the offset wrapper (it would not pickle)
    if stop["saved"] is not None and stop["requested"]:  # stopped at a checkpoint
        model.logger.close()
        venv.close()
        print(f"saved {stop['saved']}; resume with --resume {stop['saved']}", file=sys.stderr)
        return {
            "interrupted": True,
            "checkpoint": str(stop["saved"]),
            "timesteps": int(model.num_timesteps),
            "wall_time_s": prior["wall_time_s"] + time.perf_counter() - t_start,
            "env_share": None,
        }
    cb.evaluate(model.num_timesteps)
    wall = prior["wall_time_s"] + time.perf_counter() - t_start
    env_time = sum(c.timed.env_time for c in chains)
    base_time = sum(c.pre.base_time for c in chains)
    own = wall - cb.eval_time  # PPO's own time: the wall time less the periodic evaluations
    extra = {
        **meta_extra,
        "timesteps": int(model.num_timesteps),
        "wall_time_s": wall,  # summed over the segments of a resumed run
        "eval_time_s": cb.eval_time,
        # the residual agents' base controller runs in the preprocessing, outside the env
        "base_controller_time_s": base_time,
        "env_time_s": env_time,
        "env_share": env_time / own if own > 0 else None,
        "base_share": base_time / own if own > 0 else None,
        "hardware": _hardware(),
        "torch": torch.__version__,
        "versions": versions(),
        "seeds": {"scheme": "SeedSequence(seed).spawn (swm_gym.envs.seeding)", "seed": cfg["seed"]},
        "command": f"swm-gym train --config {config} --out {out}"
        + (f" --resume {resume}" if resume else ""),
        "resumed_from": str(ckpt) if ckpt else None,
    }
    _save(model, out / "model", cfg, obs_dim, extra)
    model.logger.close()
    venv.close()
    _plot_curves(out)
    return extra


def versions() -> dict[str, str]:
    """The versions of what decides a run's numbers (saved in every model's metadata)."""
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for pkg in ("swm-gym", "stable-baselines3", "torch", "numpy", "numba", "gymnasium", "scipy"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def _tensorboard(folder: Path):
    try:
        from stable_baselines3.common.logger import TensorBoardOutputFormat

        return TensorBoardOutputFormat(str(folder))
    except (ImportError, AssertionError) as e:  # SB3 asserts that SummaryWriter imported
        raise ValueError(
            "tensorboard: true needs the tensorboard package (in the train extra); set "
            f"tensorboard: false to train without it ({e})"
        ) from None


class Validation:
    """The periodic (and final) evaluation of an agent through the harness: one scenario
    (``eval_scenario``) or a suite's scenarios of the training env id (``eval_suite``,
    ``eval_suite_only``), ``eval_episodes`` episodes from ``eval_seed`` each. Calling it
    returns ``{"mean": {metric: mean over scenarios}, "scenarios": {name: harness
    summary}}``; the metrics are the harness's (``rms_error_penalized_deg`` counts
    failures)."""

    METRICS = (
        "rms_error_penalized_deg",
        "rms_error_deg",
        "max_ss_error_deg",
        "rms_feedback_torque_nm",
        "rms_torque_rate_nm",
        "rms_current_a",
        "failure_rate",
    )

    def __init__(self, scenarios: list, kind: str, episodes: int, seed: int):
        from swm_baselines.agents import scenario_context

        self.scenarios = scenarios
        self.contexts = [scenario_context(sc, kind)[0] for sc in scenarios]
        self.episodes, self.seed = episodes, seed
        # the episodes' own streams (the same for every training seed: paired across seeds)
        self.seeds = spawn_seeds(seed, episodes, "train_eval")

    @classmethod
    def from_config(cls, env_id: str, cfg: dict) -> Validation:
        from swm_gym.experiments.harness import load_scenario
        from swm_gym.experiments.suite import load_suite

        if cfg["eval_suite"] is not None:
            _, scs = load_suite(cfg["eval_suite"], cfg["eval_suite_only"])
            scs = [s for s in scs if s.env_id == env_id]
        else:
            sc = load_scenario(cfg["eval_scenario"])
            if sc.env_id in ("SWM-v0", "SWM-v1") and env_id != sc.env_id:  # the training task
                sc = dataclasses.replace(sc, env_id=env_id)
            scs = [sc]
        return cls(scs, cfg["agent"], cfg["eval_episodes"], cfg["eval_seed"])

    def __call__(self, model, meta: dict) -> dict:
        from swm_baselines.agents import RLPolicy
        from swm_gym.experiments.harness import evaluate

        per: dict[str, dict] = {}
        for sc, ctx in zip(self.scenarios, self.contexts, strict=True):
            pol = RLPolicy(model, meta, ctx, name="agent")
            per[sc.name] = evaluate([pol], sc, self.episodes, self.seeds)["policies"]["agent"]
        mean = {}
        for k in self.METRICS:
            vals = [m.get(k) for m in per.values()]
            mean[k] = float(np.mean(vals)) if vals and None not in vals else None
        return {"mean": mean, "scenarios": per}


def _save(model, path: Path, cfg: dict, obs_dim: int, extra: dict) -> None:
    """The final agent: ``model.pt`` + ``model.json`` (safe format, what ``agent:`` loads)
    and ``model.zip`` (SB3's own format, for SB3 users; pickled)."""
    atomic_write(path.with_suffix(".zip"), lambda f: model.save(f))
    save_policy(model, path, _meta(cfg, obs_dim, extra), cfg["policy_kwargs"])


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
        rows = read_rows(prog)
        x = [float(r["time/total_timesteps"]) for r in rows if r.get("rollout/ep_rew_mean")]
        y = [float(r["rollout/ep_rew_mean"]) for r in rows if r.get("rollout/ep_rew_mean")]
        ax[0].plot(x, y)
    ax[0].set_xlabel("timesteps")
    ax[0].set_ylabel("training episode return")
    if ev.exists():
        rows = read_rows(ev)
        x = [int(r["timesteps"]) for r in rows]
        ax[1].plot(x, [float(r["rms_error_deg"] or np.nan) for r in rows], "o-", label="RMS")
        ax[1].plot(x, [float(r["max_ss_error_deg"] or np.nan) for r in rows], "s-", label="max ss")
        ax[1].set_yscale("log")
        ax[1].legend()
    ax[1].set_xlabel("timesteps")
    ax[1].set_ylabel("eval error [deg] (random_torques)")
    fig.tight_layout()
    save_figure(fig, out / "learning_curve.png")
    plt.close(fig)
