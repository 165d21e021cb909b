"""``swm-gym train --config FILE --out DIR [--resume CHECKPOINT]``: SB3 PPO on an SWM env.

``algorithm: recurrent_ppo`` trains sb3-contrib's RecurrentPPO instead (``policy:
MlpLstmPolicy``; ``policy_kwargs`` may set ``lstm_hidden_size``, ``n_lstm_layers``,
``shared_lstm``, ``enable_critic_lstm``): the policy keeps an LSTM state across the steps of
an episode, which an orientation-only agent can use instead of a frame stack.

Config: YAML, RL-Zoo style, declared once in swm_baselines.train_config (``TrainConfig``: every
option with its type, unit, default, range and meaning; docs/rl.md, "Training config"); the
``swm-gym train`` flags override its values. Examples: configs/ppo_swm*.yaml.

Writes into DIR: ``progress.csv`` (SB3's logger: rollout, train and our ``eval/*`` rows),
``evaluations.csv`` (the periodic evaluation through the harness), ``checkpoints/`` (model zip
with its metadata JSON, every ``checkpoint_freq`` steps), ``model.zip`` + ``model.json`` (the
final agent and its metadata: kind, config, seeds, wall time, hardware, the env's share of the
wall time), ``learning_curve.png``. Seeds: the training envs are seeded ``seed + i`` (i < n_envs)
at the start and continue their own streams; the periodic evaluation uses ``eval_seed`` + i; the
held-out results in docs/results.md use seeds that neither touches.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from swm_baselines.checkpoint import Chain, latest_checkpoint, load_checkpoint, save_checkpoint
from swm_baselines.logs import append_row, count_rows, cut_to, progress_csv
from swm_baselines.safe_format import save_policy
from swm_baselines.train_config import (
    DEFAULTS,
    RESIDUAL_KINDS,
    flags_text,
    load_config,
    part_kwargs,
)
from swm_baselines.train_report import Validation, hardware, plot_learning_curves, versions
from swm_gym.envs.seeding import spawn_seeds
from swm_gym.files.atomic import atomic_write
from swm_gym.files.outdir import claim_out_dir

__all__ = ["DEFAULTS", "load_config", "train"]


def make_env(env_id: str, cfg: dict, n_envs: int, seed: int):
    """The training VecEnv and its parts: per part of the mixture, native batched SWM envs ->
    timing -> agent preprocessing; the parts side by side (ConcatVecEnv) -> VecMonitor
    (episode statistics). Env i of the whole (parts in order) is seeded with the i-th of
    ``spawn_seeds(seed, n_envs, "train_envs")``: two training seeds share no env stream."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import VecMonitor

    from swm_baselines.agents import Preprocess, PreprocessVecEnv
    from swm_baselines.vec_envs import ConcatVecEnv, TimedVecEnv
    from swm_gym.control.context import context_from_env
    from swm_gym.envs.sb3 import SWMSB3VecEnv

    spec = gym.spec(env_id)
    max_steps = spec.max_episode_steps or 2000
    # the id's registered options (SWMTrack-v0: the moving target) under the config's
    parts = [{**spec.kwargs, **kw} for kw in part_kwargs(cfg)]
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
            tuple(cfg["features"]),
            cfg["integral_tau"],
        )
        chains.append(Chain(PreprocessVecEnv(timed, pre, cfg["rate_weight"]), timed, base))
    return VecMonitor(ConcatVecEnv([c.pre for c in chains])), chains


def _meta(cfg: dict, obs_dim: int, extra: dict) -> dict:
    return {
        "kind": cfg["agent"],
        "algorithm": cfg["algorithm"],
        "frame_stack": cfg["frame_stack"],
        "residual_base": cfg["residual_base"] if cfg["agent"] in RESIDUAL_KINDS else None,
        "residual_scale": cfg["residual_scale"] if cfg["agent"] in RESIDUAL_KINDS else 0.0,
        "normalize_obs": bool(cfg["normalize_obs"]),
        "features": list(cfg["features"]),
        "integral_tau": cfg["integral_tau"],
        "observation_dim": obs_dim,
        **extra,
    }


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
    overrides: dict[str, Any] | None = None,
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
    evaluation's row (a sweep reports it). ``overrides``: options replacing the file's
    (the command's flags)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import Logger

    env_id, cfg = load_config(config, overrides)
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
            (torch, PPO, BaseCallback, Logger), resume, flags_text(overrides),
        )  # fmt: skip
    finally:
        claim.release()


def _train(env_id, cfg, config, out, ckpt, quiet, on_eval, libs, resume, flags) -> dict:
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
        print(
            f"saved {stop['saved']}; resume with --resume {stop['saved']}{flags}", file=sys.stderr
        )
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
        "hardware": hardware(),
        "torch": torch.__version__,
        "versions": versions(),
        "seeds": {"scheme": "SeedSequence(seed).spawn (swm_gym.envs.seeding)", "seed": cfg["seed"]},
        "command": f"swm-gym train --config {config} --out {out}{flags}"
        + (f" --resume {resume}" if resume else ""),
        "resumed_from": str(ckpt) if ckpt else None,
    }
    _save(model, out / "model", cfg, obs_dim, extra)
    model.logger.close()
    venv.close()
    plot_learning_curves(out, cfg["eval_suite"] or cfg["eval_scenario"])
    return extra


def _tensorboard(folder: Path):
    try:
        from stable_baselines3.common.logger import TensorBoardOutputFormat

        return TensorBoardOutputFormat(str(folder))
    except (ImportError, AssertionError) as e:  # SB3 asserts that SummaryWriter imported
        raise ValueError(
            "tensorboard: true needs the tensorboard package (in the train extra); set "
            f"tensorboard: false to train without it ({e})"
        ) from None


def _save(model, path: Path, cfg: dict, obs_dim: int, extra: dict) -> None:
    """The final agent: ``model.pt`` + ``model.json`` (safe format, what ``agent:`` loads)
    and ``model.zip`` (SB3's own format, for SB3 users; pickled)."""
    atomic_write(path.with_suffix(".zip"), lambda f: model.save(f))
    save_policy(model, path, _meta(cfg, obs_dim, extra), cfg["policy_kwargs"])
