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

import csv
import dataclasses
import json
import math
import os
import platform
import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from swm_baselines.safe_format import load_checkpoint_state, save_checkpoint_state, save_policy
from swm_gym.control.registry import CONTROLLERS
from swm_gym.envs.config import task_config
from swm_gym.experiments.scenarios import scenario_names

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
    if not (isinstance(arch, list) and arch and all(isinstance(n, int) and n > 0 for n in arch)):
        raise ValueError(
            f"{p}: policy_kwargs.net_arch must be a list of positive ints, got {arch!r}"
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


class Chain(NamedTuple):
    """One part of the training env: its envs, their timing and their preprocessing."""

    pre: Any  # PreprocessVecEnv
    timed: Any  # TimedVecEnv
    base: Any  # SWMSB3VecEnv


def make_env(env_id: str, cfg: dict, n_envs: int, seed: int):
    """The training VecEnv and its parts: per part of the mixture, native batched SWM envs ->
    timing -> agent preprocessing; the parts side by side (ConcatVecEnv) -> VecMonitor
    (episode statistics). Env i of the whole (parts in order) is seeded ``seed + i``."""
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
    chains = []
    for k, kw in enumerate(parts):
        base = SWMSB3VecEnv(per, max_episode_steps=max_steps, **kw)
        base.seed(seed + k * per)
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


def _appending_csv(filename: str):
    """SB3's CSV output format, appending to an existing progress.csv instead of truncating it
    (SB3 opens it with "w+"); a new column rewrites the file in place, never shorter."""
    from stable_baselines3.common.logger import CSVOutputFormat

    class AppendingCSV(CSVOutputFormat):
        def __init__(self, filename: str):
            path = Path(filename)
            if path.exists() and path.stat().st_size > 0:
                self.file = open(filename, "r+")  # the logger closes it
                header = self.file.readline().rstrip("\n")
                self.keys = header.split(",") if header else []
                self.file.seek(0, 2)
            else:
                self.file = open(filename, "w+")
                self.keys = []
            self.separator = ","
            self.quotechar = '"'

    return AppendingCSV(filename)


def _chains(venv) -> tuple[Any, list[Chain]]:
    """(VecMonitor, the parts) of make_env's VecEnv."""
    return venv, [Chain(p, p.venv, p.venv.venv) for p in venv.venv.venvs]


def _prefix(k: int, n: int) -> str:
    # one part: the keys of the single-part format (swm-checkpoint-v1 as before mixtures)
    return "" if n == 1 else f"part{k}."


def _flatten_state(st: Any, key: str, out: dict[str, np.ndarray]) -> None:
    """A controller's state (nested NamedTuples of arrays, None for unused parts) as flat
    arrays ``key.field[.sub]`` (the PID's integral: ``pre.base.integral``)."""
    if st is None or (isinstance(st, tuple) and not hasattr(st, "_fields") and not st):
        return
    if isinstance(st, np.ndarray):
        out[key] = st.copy()
    elif isinstance(st, tuple) and hasattr(st, "_fields"):
        for f in st._fields:
            _flatten_state(getattr(st, f), f"{key}.{f}", out)
    else:
        raise ValueError(f"checkpoint: cannot save a controller state of {type(st).__name__}")


def _unflatten_state(template: Any, key: str, arrays: dict[str, np.ndarray]) -> Any:
    """The inverse of :func:`_flatten_state` on the fresh state ``template`` (popping the
    arrays it uses); ValueError for a missing or mis-shaped array."""
    if template is None or (isinstance(template, tuple) and not hasattr(template, "_fields")):
        return template
    if isinstance(template, np.ndarray):
        if key not in arrays:
            raise ValueError(f"resume: the checkpoint has no {key} (another residual base?)")
        a = arrays.pop(key)
        if a.shape != template.shape:
            raise ValueError(f"resume: {key} has shape {a.shape}, expected {template.shape}")
        return a.astype(template.dtype)
    return template._replace(
        **{
            f: _unflatten_state(getattr(template, f), f"{key}.{f}", arrays)
            for f in template._fields
        }
    )


def _get_train_state(model, venv) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Everything besides the weights that decides how training continues: the envs, the
    wrappers' memory, PPO's last observation and episode starts, numpy's global RNG (PPO's
    minibatch shuffling) and the episode statistics."""
    mon, chains = _chains(venv)
    arrays: dict[str, np.ndarray] = {}
    values: dict[str, Any] = {}
    part_values = []
    for k, ch in enumerate(chains):
        pf = _prefix(k, len(chains))
        a, v = ch.base.get_state()
        arrays.update({pf + key: x for key, x in a.items()})
        part_values.append(v)
        st = ch.pre.state
        arrays[pf + "pre.stack"] = st.stack.copy()
        arrays[pf + "pre.raw"] = st.raw.copy()
        _flatten_state(st.base, pf + "pre.base", arrays)
    if len(chains) == 1:
        values.update(part_values[0])
    else:
        values["parts"] = part_values
    arrays["ppo.last_obs"] = np.asarray(model._last_obs).copy()
    lstm = getattr(model, "_last_lstm_states", None)  # RecurrentPPO: the rollout's LSTM state
    if lstm is not None:
        for net, hc in (("pi", lstm.pi), ("vf", lstm.vf)):
            for name, t in zip("hc", hc, strict=True):
                arrays[f"ppo.lstm.{net}.{name}"] = t.detach().cpu().numpy().copy()
    arrays["ppo.last_episode_starts"] = np.asarray(model._last_episode_starts).copy()
    arrays["monitor.episode_returns"] = mon.episode_returns.copy()
    arrays["monitor.episode_lengths"] = mon.episode_lengths.copy()
    # SB3's rollout buffer shuffles minibatches with numpy's legacy global RNG
    kind, keys, pos, has_gauss, cached = np.random.get_state()  # noqa: NPY002
    arrays["numpy.mt19937"] = np.asarray(keys)
    values.update(
        numpy_rng=[kind, int(pos), int(has_gauss), float(cached)],
        episode_count=int(mon.episode_count),
        ep_info_buffer=list(model.ep_info_buffer or []),
        n_updates=int(model._n_updates),
        num_timesteps=int(model.num_timesteps),
        episode_num=int(model._episode_num),
        env_time_s=[float(c.timed.env_time) for c in chains],
        env_steps=[int(c.timed.steps) for c in chains],
        base_time_s=[float(c.pre.base_time) for c in chains],
    )
    return arrays, values


def _set_train_state(model, venv, arrays: dict, values: dict) -> None:
    from collections import deque

    from swm_baselines.agents import PreprocessState

    mon, chains = _chains(venv)
    arrays = dict(arrays)
    model._last_obs = arrays.pop("ppo.last_obs")
    if getattr(model, "_last_lstm_states", None) is not None:
        import torch

        keys = [f"ppo.lstm.{n}.{x}" for n in ("pi", "vf") for x in "hc"]
        if not set(keys) <= set(arrays):
            raise ValueError("resume: the checkpoint has no LSTM state (not a recurrent run)")
        h = [torch.as_tensor(arrays.pop(k)) for k in keys]
        model._last_lstm_states = type(model._last_lstm_states)((h[0], h[1]), (h[2], h[3]))
    model._last_episode_starts = arrays.pop("ppo.last_episode_starts")
    mon.episode_returns[:] = arrays.pop("monitor.episode_returns")
    mon.episode_lengths[:] = arrays.pop("monitor.episode_lengths")
    mon.episode_count = values["episode_count"]
    kind, pos, has_gauss, cached = values["numpy_rng"]
    np.random.set_state((kind, arrays.pop("numpy.mt19937"), pos, has_gauss, cached))  # noqa: NPY002
    n = len(chains)
    part_values = [values] if n == 1 else values.get("parts")
    if not isinstance(part_values, list) or len(part_values) != n:
        raise ValueError(f"resume: the checkpoint's env has another number of parts than {n}")
    for k, ch in enumerate(chains):
        pf = _prefix(k, n)
        if n == 1:
            mine = dict(arrays)
        else:
            mine = {key[len(pf) :]: x for key, x in arrays.items() if key.startswith(pf)}
        stack, raw = mine.pop("pre.stack"), mine.pop("pre.raw")
        ctrl = ch.pre.pre.base  # the residual base controller (None for the other kinds)
        template = ctrl.init_state(ch.base.num_envs) if ctrl is not None else None
        base_state = _unflatten_state(template, "pre.base", mine)
        ch.pre.state = PreprocessState(stack, raw, base_state)
        ch.base.set_state(mine, part_values[k])
    model.ep_info_buffer = deque(values["ep_info_buffer"], maxlen=model._stats_window_size)
    model.ep_success_buffer = deque(maxlen=model._stats_window_size)
    model._n_updates = values["n_updates"]
    model.num_timesteps = values["num_timesteps"]
    model._episode_num = values["episode_num"]

    def per_part(v):  # swm-checkpoint-v1 before mixtures kept one number
        return v if isinstance(v, list) else [v]

    for ch, t, st, bt in zip(
        chains,
        per_part(values["env_time_s"]),
        per_part(values["env_steps"]),
        per_part(values["base_time_s"]),
        strict=True,
    ):
        ch.timed.env_time, ch.timed.steps, ch.pre.base_time = t, st, bt


def _save_checkpoint(model, venv, stem: Path, meta: dict, schedule: dict) -> Path:
    """A resumable checkpoint in the safe format: ``stem.pt`` (weights, optimizer, torch RNG;
    weights_only), ``stem.npz`` (arrays; no pickle), ``stem.json`` (the rest)."""
    arrays, values = _get_train_state(model, venv)
    save_checkpoint_state(model, stem.with_suffix(".pt"))
    np.savez(stem.with_suffix(".npz"), **arrays)
    full = {**meta, "format": "swm-checkpoint-v1", "train_state": values, "schedule": schedule}
    stem.with_suffix(".json").write_text(json.dumps(full, indent=1, default=str) + "\n")
    return stem.with_suffix(".pt")


def _load_checkpoint(model, venv, ckpt: Path, cfg: dict, obs_dim: int) -> dict:
    meta_path, npz = ckpt.with_suffix(".json"), ckpt.with_suffix(".npz")
    for f in (meta_path, npz):
        if not f.is_file():
            raise ValueError(f"resume: {f} is missing beside {ckpt}")
    try:
        meta = json.loads(meta_path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"resume: corrupt {meta_path}: {e}") from e
    if meta.get("format") != "swm-checkpoint-v1":
        raise ValueError(f"resume: {meta_path} is not a swm-gym checkpoint")
    if meta.get("kind") != cfg["agent"] or meta.get("observation_dim") != obs_dim:
        raise ValueError(
            f"resume: {ckpt} is a {meta.get('kind')!r} agent with {meta.get('observation_dim')} "
            f"observations; the config trains {cfg['agent']!r} with {obs_dim}"
        )
    if meta.get("algorithm", "ppo") != cfg["algorithm"]:
        raise ValueError(
            f"resume: {ckpt} was trained with {meta.get('algorithm', 'ppo')}; the config "
            f"trains {cfg['algorithm']}"
        )
    load_checkpoint_state(model, ckpt)
    with np.load(npz, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    _set_train_state(model, venv, arrays, meta["train_state"])
    return meta


def train(
    config: str | Path,
    out: str | Path,
    resume: str | Path | None = None,
    quiet: bool = False,
    trust_pickle: bool = False,
    on_eval: Callable[[dict], None] | None = None,
) -> dict:
    """Train (or resume) an agent; see the module docstring. Resuming a safe checkpoint
    (``checkpoints/model_N.pt``) continues exactly: weights, optimizer, RNGs, env states and
    the evaluation / checkpoint schedule. The logs are appended to, never truncated. SIGINT
    finishes the current update, saves a checkpoint and stops (a second SIGINT quits).
    ``on_eval(row)`` is called with each periodic evaluation's row (a sweep reports it)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import Logger

    env_id, cfg = load_config(config)
    out = Path(out)
    ckpt = Path(resume) if resume is not None else None
    if ckpt is not None and not ckpt.is_file():
        raise ValueError(f"resume: no such checkpoint {ckpt}")
    if ckpt is not None and ckpt.suffix == ".zip" and not trust_pickle:
        raise ValueError(
            f"resume: {ckpt} is an SB3 zip, which is unpickled on load (a crafted file runs "
            "arbitrary code); resume from a safe checkpoint (checkpoints/model_N.pt) or pass "
            "--trust-pickle if you trust this file"
        )
    if ckpt is not None and ckpt.suffix not in (".pt", ".zip"):
        raise ValueError(f"resume: {ckpt} is neither a checkpoint .pt nor an SB3 .zip")
    (out / "checkpoints").mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(cfg["torch_threads"])
    venv, chains = make_env(env_id, cfg, cfg["n_envs"], cfg["seed"])
    obs_dim = venv.observation_space.shape[0]
    validate = Validation.from_config(env_id, cfg)
    act = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}
    pk = dict(cfg["policy_kwargs"])
    pk["activation_fn"] = act[pk["activation_fn"]]
    lr0 = float(cfg["learning_rate"])
    # SB3 calls a schedule with the remaining fraction of the run (1 -> 0)
    lr = (lambda f: lr0 * f) if cfg["learning_rate_schedule"] == "linear" else lr0
    algo: Any = PPO
    if cfg["algorithm"] == "recurrent_ppo":
        from sb3_contrib import RecurrentPPO

        algo = RecurrentPPO
    model = algo(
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
    schedule = {
        "next_eval": cfg["eval_freq"],
        "next_ckpt": cfg["checkpoint_freq"],
        "last_eval": -1,
    }
    if ckpt is not None and ckpt.suffix == ".pt":
        schedule = _load_checkpoint(model, venv, ckpt, cfg, obs_dim)["schedule"]
    elif ckpt is not None:  # a trusted SB3 zip: weights and counters; the envs start anew
        model = algo.load(str(ckpt), env=venv, device="cpu")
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
    formats = [_appending_csv(str(out / "progress.csv"))]
    if cfg["tensorboard"]:
        formats.append(_tensorboard(out / "tb"))
    model.set_logger(Logger(str(out), formats))
    evals_path = out / "evaluations.csv"
    t_start = time.perf_counter()
    meta_extra = {"env_id": env_id, "config": cfg, "config_file": str(config)}
    stop = {"requested": False, "saved": None}

    class Callback(BaseCallback):
        def __init__(self):
            super().__init__()
            self.t_last = time.perf_counter()
            self.eval_time = 0.0

        def _on_rollout_start(self) -> None:
            # rollout boundaries: a checkpoint here resumes exactly
            n = self.num_timesteps
            if n >= schedule["next_ckpt"] or stop["requested"]:
                if n >= schedule["next_ckpt"]:
                    schedule["next_ckpt"] += cfg["checkpoint_freq"]
                stem = out / "checkpoints" / f"model_{n}"
                meta = _meta(cfg, obs_dim, meta_extra)
                stop["saved"] = _save_checkpoint(model, venv, stem, meta, dict(schedule))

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
            row = {"timesteps": n, "wall_s": time.perf_counter() - t_start, **m["mean"]}
            for k, v in row.items():
                if k != "timesteps":
                    model.logger.record(f"eval/{k}", v)
            _append_row(evals_path, row)
            self.eval_time += time.perf_counter() - t0
            if on_eval is not None:
                on_eval(row)

    def on_sigint(signum, frame):
        stop["requested"] = True
        signal.signal(signal.SIGINT, signal.default_int_handler)  # a second one quits
        print(
            "\ninterrupt: finishing this update, then saving a checkpoint (Ctrl-C again "
            "to quit without)",
            file=sys.stderr,
        )

    cb = Callback()
    old_handler = signal.getsignal(signal.SIGINT)
    in_main = threading.current_thread() is threading.main_thread()
    if in_main:
        signal.signal(signal.SIGINT, on_sigint)
    try:
        model.learn(
            total_timesteps=remaining,
            callback=cb,
            reset_num_timesteps=False,
            progress_bar=bool(cfg["progress_bar"]) and not quiet,
        )
    finally:
        if in_main:
            signal.signal(signal.SIGINT, old_handler)
    if stop["saved"] is not None and stop["requested"]:  # stopped at a checkpoint
        model.logger.close()
        venv.close()
        print(f"saved {stop['saved']}; resume with --resume {stop['saved']}", file=sys.stderr)
        return {
            "interrupted": True,
            "checkpoint": str(stop["saved"]),
            "timesteps": int(model.num_timesteps),
            "wall_time_s": time.perf_counter() - t_start,
            "env_share": None,
        }
    cb.evaluate(model.num_timesteps)
    wall = time.perf_counter() - t_start
    env_time = sum(c.timed.env_time for c in chains)
    extra = {
        **meta_extra,
        "timesteps": int(model.num_timesteps),
        "wall_time_s": wall,
        "eval_time_s": cb.eval_time,
        # the residual agents' base controller runs in the preprocessing, outside the env
        "base_controller_time_s": sum(c.pre.base_time for c in chains),
        "env_time_s": env_time,
        # the env's share of PPO's own time (wall time less the periodic evaluations)
        "env_share": env_time / (wall - cb.eval_time) if wall > cb.eval_time else None,
        # the residual base controller's share of the same
        "base_share": (
            sum(c.pre.base_time for c in chains) / (wall - cb.eval_time)
            if wall > cb.eval_time
            else None
        ),
        "hardware": _hardware(),
        "torch": torch.__version__,
        "versions": versions(),
        "command": f"swm-gym train --config {config} --out {out}"
        + (f" --resume {resume}" if resume else ""),
        "resumed_from": str(resume) if resume else None,
    }
    _save(model, out / "model", cfg, obs_dim, extra)
    model.logger.close()  # SB3's CSV writer keeps progress.csv open otherwise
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

    @classmethod
    def from_config(cls, env_id: str, cfg: dict) -> Validation:
        from swm_gym.experiments.harness import load_scenario
        from swm_gym.experiments.suite import load_suite

        if cfg["eval_suite"] is not None:
            _, scs = load_suite(cfg["eval_suite"], cfg["eval_suite_only"])
            scs = [s for s in scs if s.env_id == env_id]
        else:
            sc = load_scenario(cfg["eval_scenario"])
            if sc.env_id == "SWM-v0" and env_id != sc.env_id:  # on the training env's task
                sc = dataclasses.replace(sc, env_id=env_id)
            scs = [sc]
        return cls(scs, cfg["agent"], cfg["eval_episodes"], cfg["eval_seed"])

    def __call__(self, model, meta: dict) -> dict:
        from swm_baselines.agents import RLPolicy
        from swm_gym.experiments.harness import evaluate

        per: dict[str, dict] = {}
        for sc, ctx in zip(self.scenarios, self.contexts, strict=True):
            pol = RLPolicy(model, meta, ctx, name="agent")
            per[sc.name] = evaluate([pol], sc, self.episodes, self.seed)["policies"]["agent"]
        mean = {}
        for k in self.METRICS:
            vals = [m.get(k) for m in per.values()]
            mean[k] = float(np.mean(vals)) if vals and None not in vals else None
        return {"mean": mean, "scenarios": per}


def _save(model, path: Path, cfg: dict, obs_dim: int, extra: dict) -> None:
    """The final agent: ``model.pt`` + ``model.json`` (safe format, what ``agent:`` loads)
    and ``model.zip`` (SB3's own format, for SB3 users; pickled)."""
    model.save(str(path))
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


def _append_row(path: Path, row: dict) -> None:
    """Append a row to a CSV; a row with new columns rewrites the file with the union of the
    columns (old rows keep their values, empty in the new columns): never a shifted column."""
    old = _rows(path) if path.exists() and path.stat().st_size else []
    fields = list(old[0]) if old else []
    new = [k for k in row if k not in fields]
    if old and not new:
        with path.open("a", newline="") as f:
            csv.DictWriter(f, fieldnames=fields).writerow(row)
        return
    fields += new
    tmp = path.with_suffix(".tmp")
    with tmp.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows([*old, row])
    tmp.replace(path)


def _rows(path: Path) -> list[dict]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))
