"""The sweep file of ``swm-gym sweep``: its keys and defaults (:data:`DEFAULTS`), the loader
(:func:`load_sweep`) and the configurations it spans (:func:`configurations`).

The sweep file (YAML, one top-level key ``sweep``; unknown keys are errors, see
:data:`DEFAULTS`)::


    sweep:
      train: configs/ppo_v1_generalist.yaml  # the training config every trial starts from
      overrides: {n_timesteps: 2.0e+6}      # training-config keys set for every trial
      search_space:                         # training-config keys (policy_kwargs.KEY too)
        learning_rate: {loguniform: [1.0e-4, 1.0e-3]}
        gamma: {grid: [0.98, 0.99]}
      search: random                        # grid | random | optuna
      num_samples: 4                        # random / optuna: configurations drawn
      scheduler: fifo                       # fifo | asha (early stop on the periodic eval)
      validation: {suite: standard, episodes: 4, seed: 100000}
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import os
import re
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from swm_gym.files.readers import load_yaml

__all__ = ["DEFAULTS", "METRICS", "config_id", "configurations", "load_sweep", "trial_train_config"]


DEFAULTS: dict[str, Any] = {
    "train": None,  # the training config (a path; relative paths: to the sweep file's folder)
    "overrides": {},
    "search_space": {},
    "search": "grid",
    "num_samples": 1,
    "seed": 0,  # the sweep's own random stream (random search, Optuna); not a training seed
    "first_seed": 1,
    "scheduler": "fifo",
    "asha": {"grace_period": 500_000, "reduction_factor": 3},
    "metric": "rms_error_penalized_deg",
    "validation": {"suite": "standard", "only": None, "episodes": 4, "seed": 100_000},
    "cpus_per_trial": 1,
    "max_concurrent": None,  # None: as many as the CPUs allow
    # policies (controllers, shipped agents) validated on the same episodes, for the table
    "references": [],
}


SEARCHES = ("grid", "random", "optuna")


SCHEDULERS = ("fifo", "asha")


SPACES = ("grid", "choice", "uniform", "loguniform", "randint")


VALIDATION_KEYS = {"suite", "only", "episodes", "seed"}


METRICS = ("rms_error_penalized_deg", "rms_error_deg", "rms_feedback_torque_nm")


MAX_CONFIGS = 10_000  # configurations of a sweep (a grid or num_samples): more is a typo


def load_sweep(path: str | Path) -> dict[str, Any]:
    """The sweep file with defaults filled in and its training config loaded and checked;
    ValueError naming any bad key or value."""
    from swm_baselines.train_config import DEFAULTS as TRAIN_DEFAULTS

    p = Path(path)
    if not p.is_file():
        raise ValueError(f"sweep: no such file {p}")
    data = load_yaml(p)
    if not isinstance(data, dict) or set(data) != {"sweep"} or not isinstance(data["sweep"], dict):
        raise ValueError(f"{p}: expected one top-level key 'sweep' holding a mapping")
    sw = dict(data["sweep"])
    unknown = set(sw) - set(DEFAULTS)
    if unknown:
        raise ValueError(f"{p}: unknown key(s) {sorted(unknown)}; allowed: {sorted(DEFAULTS)}")
    out = {**copy.deepcopy(DEFAULTS), **sw}
    out["validation"] = {**DEFAULTS["validation"], **(sw.get("validation") or {})}
    out["asha"] = {**DEFAULTS["asha"], **(sw.get("asha") or {})}
    if set(out["validation"]) - VALIDATION_KEYS:
        raise ValueError(f"{p}: validation: unknown key(s), allowed {sorted(VALIDATION_KEYS)}")
    if set(out["asha"]) - {"grace_period", "reduction_factor"}:
        raise ValueError(f"{p}: asha: allowed keys are grace_period, reduction_factor")
    if not isinstance(out["train"], str):
        raise ValueError(f"{p}: train: the training config's path is required")
    train = Path(out["train"])
    if not train.is_absolute() and not train.is_file():
        train = p.parent / train
    if not train.is_file():
        raise ValueError(f"{p}: train: no such training config {out['train']!r}")
    out["train"] = str(train.resolve())
    out["validation"]["suite"] = _resolve(out["validation"]["suite"], p.parent)
    from swm_gym.experiments.suite import load_suite

    try:
        load_suite(out["validation"]["suite"], out["validation"]["only"])
    except ValueError as e:
        raise ValueError(f"{p}: validation: {e}") from None
    if out["search"] not in SEARCHES:
        raise ValueError(f"{p}: search must be one of {SEARCHES}, got {out['search']!r}")
    if out["scheduler"] not in SCHEDULERS:
        raise ValueError(f"{p}: scheduler must be one of {SCHEDULERS}, got {out['scheduler']!r}")
    for k, hi in (("num_samples", MAX_CONFIGS), ("cpus_per_trial", 1024)):
        v = out[k]
        if isinstance(v, bool) or not (isinstance(v, int) and 1 <= v <= hi):
            raise ValueError(f"{p}: {k} must be an integer in [1, {hi:,}], got {v!r}")
    for k in ("seed", "first_seed"):
        if not (isinstance(out[k], int) and out[k] >= 0):
            raise ValueError(f"{p}: {k} must be an integer >= 0, got {out[k]!r}")
    mc = out["max_concurrent"]
    if mc is not None and not (isinstance(mc, int) and mc >= 1):
        raise ValueError(f"{p}: max_concurrent must be null or an integer >= 1, got {mc!r}")
    if out["metric"] not in METRICS:
        raise ValueError(f"{p}: metric must be one of {METRICS}, got {out['metric']!r}")
    v = out["validation"]
    if not (isinstance(v["episodes"], int) and v["episodes"] >= 1):
        raise ValueError(f"{p}: validation.episodes must be an integer >= 1")
    if not (isinstance(v["seed"], int) and v["seed"] >= 0):
        raise ValueError(f"{p}: validation.seed must be an integer >= 0")
    refs = out["references"]
    if not (isinstance(refs, list) and all(isinstance(r, str) for r in refs)):
        raise ValueError(f"{p}: references must be a list of policy names")
    from swm_gym.experiments.harness import policy_names

    unknown_refs = [r for r in refs if r not in policy_names()]
    if unknown_refs:
        raise ValueError(f"{p}: references: unknown policies {unknown_refs}")
    if not isinstance(out["overrides"], dict):
        raise ValueError(f"{p}: overrides must be a mapping of training-config keys")
    space = out["search_space"]
    if not isinstance(space, dict):
        raise ValueError(f"{p}: search_space must be a mapping")
    for key, spec in space.items():
        top = key.split(".", 1)[0]
        if top not in TRAIN_DEFAULTS or (key != top and top != "policy_kwargs"):
            raise ValueError(f"{p}: search_space: {key!r} is not a training-config key")
        if top == "seed":
            raise ValueError(f"{p}: search_space: the seeds come from --seeds, not the space")
        if not (isinstance(spec, dict) and len(spec) == 1 and next(iter(spec)) in SPACES):
            raise ValueError(f"{p}: search_space.{key}: one of {SPACES} with its values")
        kind, vals = next(iter(spec.items()))
        if not (isinstance(vals, list) and vals):
            raise ValueError(f"{p}: search_space.{key}.{kind}: a non-empty list")
        if kind in ("uniform", "loguniform", "randint"):
            ok = len(vals) == 2 and all(isinstance(x, int | float) for x in vals)
            if not ok or not vals[0] < vals[1] or (kind == "loguniform" and vals[0] <= 0):
                raise ValueError(f"{p}: search_space.{key}.{kind}: [low, high], low < high")
        if len(vals) > MAX_CONFIGS:
            raise ValueError(f"{p}: search_space.{key}.{kind}: at most {MAX_CONFIGS:,} values")
        if out["search"] == "grid" and kind != "grid":
            raise ValueError(f"{p}: search: grid takes only grid spaces ({key} is {kind})")
        if out["search"] == "optuna" and kind == "grid":
            raise ValueError(f"{p}: search: optuna takes no grid spaces ({key}); use choice")
    if out["search"] == "grid":
        n_grid = math.prod(len(next(iter(s.values()))) for s in space.values())
        if n_grid > MAX_CONFIGS:
            raise ValueError(f"{p}: the grid has {n_grid:,} configurations (<= {MAX_CONFIGS:,})")
    # every configuration the space can give is a valid training config (checked up front)
    out["_env_id"] = trial_train_config(out, {}, out["first_seed"])[0]
    for params in _corners(space):
        trial_train_config(out, params, out["first_seed"])
    return out


def _resolve(name_or_path: Any, folder: Path) -> Any:
    """A suite given as a YAML path, absolute (the trials run in other folders): relative to
    the working directory if it is there, else to ``folder`` (the file that names it)."""
    if not isinstance(name_or_path, str) or not Path(name_or_path).suffix:
        return name_or_path  # a shipped suite's name
    q = Path(name_or_path)
    if not q.is_absolute() and not q.is_file():
        q = folder / q
    return str(q.resolve())


def _corners(space: dict) -> list[dict]:
    """Every grid / choice value and both ends of every range: a check that each is valid."""
    opts = []
    for key, spec in space.items():
        kind, vals = next(iter(spec.items()))
        opts.append([(key, x) for x in (vals if kind in ("grid", "choice") else vals[:2])])
    return [dict(c) for c in itertools.islice(itertools.product(*opts), 256)] if opts else []


def _apply(cfg: dict, params: dict) -> dict:
    cfg = copy.deepcopy(cfg)
    for key, val in params.items():
        if key.startswith("policy_kwargs."):
            cfg.setdefault("policy_kwargs", {})[key.split(".", 1)[1]] = val
        else:
            cfg[key] = val
    return cfg


def trial_train_config(sw: dict, params: dict, seed: int) -> tuple[str, dict]:
    """(env id, the training config of a run) with its validation by train.load_config."""
    from swm_baselines.train_config import load_config

    data = load_yaml(sw["train"])
    env_id, cfg = next(iter(data.items()))
    cfg = _apply({**(cfg or {}), **sw["overrides"]}, params)
    cfg["seed"] = int(seed)
    if cfg.get("eval_suite") is not None:
        cfg["eval_suite"] = _resolve(cfg["eval_suite"], Path(sw["train"]).parent)
    text = yaml.safe_dump({env_id: cfg}, sort_keys=True)
    tmp = Path(os.environ.get("TMPDIR", "/tmp")) / f"swm-sweep-check-{os.getpid()}.yaml"
    tmp.write_text(text)
    try:
        load_config(tmp)
    except ValueError as e:
        raise ValueError(f"sweep: configuration {params}: {str(e).split(': ', 1)[-1]}") from None
    finally:
        tmp.unlink(missing_ok=True)
    return env_id, cfg


def config_id(params: dict) -> str:
    """A short stable name for a configuration: its values, and a hash of the exact ones."""
    text = json.dumps(params, sort_keys=True, default=str)
    h = hashlib.sha1(text.encode()).hexdigest()[:8]
    parts = [f"{k.split('.')[-1]}={_short(v)}" for k, v in sorted(params.items())]
    name = re.sub(r"[^A-Za-z0-9=._-]+", "", "_".join(parts))[:60]
    return f"{name}_{h}" if name else f"base_{h}"


def _short(v: Any) -> str:
    return f"{v:.3g}" if isinstance(v, float) else str(v)


def configurations(sw: dict) -> list[dict]:
    """The configurations of a grid or random search (Optuna suggests its own)."""
    space = sw["search_space"]
    if not space:
        return [{}]
    if sw["search"] == "grid":
        keys = list(space)
        grids = [space[k]["grid"] for k in keys]
        return [dict(zip(keys, c, strict=True)) for c in itertools.product(*grids)]
    rng = np.random.default_rng(sw["seed"])
    out = []
    for _ in range(sw["num_samples"]):
        params = {}
        for key, spec in space.items():
            kind, vals = next(iter(spec.items()))
            if kind in ("grid", "choice"):
                params[key] = vals[int(rng.integers(len(vals)))]
            elif kind == "uniform":
                params[key] = float(rng.uniform(vals[0], vals[1]))
            elif kind == "loguniform":
                params[key] = float(math.exp(rng.uniform(math.log(vals[0]), math.log(vals[1]))))
            else:
                params[key] = int(rng.integers(vals[0], vals[1]))
        out.append(params)
    return out
