"""``swm-gym sweep --config FILE --seeds K [--address ADDR] --out DIR``: training trials on
Ray Tune, each evaluated through the harness, gathered into one table.

The sweep file (YAML, one top-level key ``sweep``; unknown keys are errors, see
:data:`DEFAULTS`)::

    sweep:
      train: configs/ppo_generalist.yaml    # the training config every trial starts from
      overrides: {n_timesteps: 2.0e+6}      # training-config keys set for every trial
      search_space:                         # training-config keys (policy_kwargs.KEY too)
        learning_rate: {loguniform: [1.0e-4, 1.0e-3]}
        gamma: {grid: [0.98, 0.99]}
      search: random                        # grid | random | optuna
      num_samples: 4                        # random / optuna: configurations drawn
      scheduler: fifo                       # fifo | asha (early stop on the periodic eval)
      validation: {suite: standard, episodes: 4, seed: 100000}

Trials: every configuration x every training seed (``first_seed`` ... ``first_seed + K - 1``),
one Ray Tune trial each (grid and random search; the random configurations are drawn from
the sweep's own ``seed``, so that every seed of a configuration trains the same one). With
``search: optuna`` (Ray Tune's OptunaSearch) a trial is one suggested configuration and
trains its K seeds one after the other; its objective is the validation score over its seeds.
``scheduler: asha`` stops trials early on the periodic validation (ASHA, by timesteps).

Each run trains into ``DIR/trials/CONFIG_ID/seed_S`` (the training config it ran, its logs,
checkpoints and model) and is validated through the harness on the ``validation`` suite's
scenarios of the training env id, ``episodes`` episodes from ``seed`` each: seeds that
neither training nor the test suite (``swm-gym benchmark --seed 2000000``) uses. A sweep run
again resumes every unfinished run from its last checkpoint (exactly: swm_baselines.train)
and skips finished ones, so a sweep outlives the session that started it.

The table (``DIR/sweep.{json,csv,md}``, ``DIR/learning_curves.png``): per run, the
validation metrics, its failure rate and its **score**: the geometric mean over scenarios of
each scenario's geometric mean of the episode scores (swm_gym.experiments.stats.
scenario_score: normalized per scenario, so the 0.02 deg and the 20 deg scenarios weigh the
same; nothing trimmed, and a failed episode scores above any survival). Per configuration,
the geometric mean of its seeds' scores and its failure rate over seeds x episodes, and the
IQM of the pooled episodes with its two-level bootstrap 95 % interval (for reference). The
selection rule, fixed before any result is seen: among the configurations whose every seed
finished, the lowest failure rate, then the lowest score (stats.validation_key: failing
never wins); of it the **median seed** by the same order (the lower median for an even K)
-- a typical run, not the luckiest one.
"""

from __future__ import annotations

import copy
import csv
import hashlib
import io
import itertools
import json
import math
import os
import re
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from swm_baselines.checkpoint import latest_checkpoint
from swm_gym.envs.seeding import spawn_seeds
from swm_gym.experiments.metrics import iqm, iqm_ci_over_runs
from swm_gym.experiments.stats import scenario_score, validation_key
from swm_gym.files.atomic import save_figure, write_text
from swm_gym.files.outdir import claim_out_dir
from swm_gym.files.readers import load_yaml

__all__ = ["DEFAULTS", "gather", "load_sweep", "run_sweep", "select"]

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
    from swm_baselines.train import DEFAULTS as TRAIN_DEFAULTS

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
    out["_env_id"] = _train_config(out, {}, out["first_seed"])[0]
    for params in _corners(space):
        _train_config(out, params, out["first_seed"])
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


def _train_config(sw: dict, params: dict, seed: int) -> tuple[str, dict]:
    """(env id, the training config of a run) with its validation by train.load_config."""
    from swm_baselines.train import load_config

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


def validate_run(sw: dict, run_dir: Path) -> dict:
    """The run's final model through the harness on the validation scenarios; writes and
    returns ``validation.json`` (per scenario: the summary and the per-episode metric)."""
    from swm_baselines.agents import load_agent

    res = _validate(sw, lambda sc: load_agent(str(run_dir / "model.pt"), sc))
    write_text(run_dir / "validation.json", json.dumps(res, indent=1) + "\n")
    return res


def validate_reference(sw: dict, name: str, out: Path) -> dict:
    """A reference policy (``references``: a controller or shipped agent by name) on the same
    validation episodes as the runs; cached in ``DIR/references/NAME.json``."""
    from swm_gym.experiments.harness import make_policies

    path = out / "references" / f"{name}.json"
    if path.is_file():
        cached = json.loads(path.read_text())
        if cached.get("validation") == sw["validation"] and cached.get("metric") == sw["metric"]:
            return cached
    res = _validate(sw, lambda sc: make_policies([name], sc)[0])
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text(path, json.dumps(res, indent=1) + "\n")
    return res


def _validate(sw: dict, policy_for) -> dict:
    from swm_gym.experiments.harness import evaluate
    from swm_gym.experiments.suite import load_suite

    v = sw["validation"]
    _, scs = load_suite(v["suite"], v["only"])
    scs = [s for s in scs if s.env_id == sw["_env_id"]]
    if not scs:
        raise ValueError(f"validation: suite {v['suite']!r} has no {sw['_env_id']} scenario")
    per = {}
    for sc in scs:
        pol = policy_for(sc)
        seeds = spawn_seeds(v["seed"], v["episodes"], "sweep_validation")
        m = evaluate([pol], sc, v["episodes"], seeds)["policies"][pol.name]
        per[sc.name] = {
            **{k: m.get(k) for k in METRICS},
            "failure_rate": m.get("failure_rate"),
            "episodes": [e.get(sw["metric"]) for e in m["episodes"]],
        }
    return {
        "metric": sw["metric"],
        "validation": v,
        "mean": float(np.mean([s[sw["metric"]] for s in per.values()])),
        "score": scenario_score({n: s["episodes"] for n, s in per.items()}),
        "failure_rate": float(np.mean([s["failure_rate"] for s in per.values()])),
        "scenarios": per,
    }


def run_key(run: dict) -> tuple[float, float]:
    """A validation result's place in the selection order (stats.validation_key); computed
    from the per-scenario records, so that results saved before the score existed sort too."""
    per = run["scenarios"]
    score = scenario_score({n: s["episodes"] for n, s in per.items()})
    return validation_key(float(np.mean([s["failure_rate"] for s in per.values()])), score)


def config_key(runs: list[dict]) -> tuple[float, float]:
    """A configuration's: the mean failure rate over its seeds, then the geometric mean of
    their scores."""
    keys = [run_key(r) for r in runs]
    fail = float(np.mean([k[0] for k in keys]))
    score = float(np.exp(np.mean(np.log([max(k[1], 1e-12) for k in keys]))))
    return validation_key(fail, score)


def run_one(sw: dict, out: Path, params: dict, seed: int, report=None) -> dict:
    """Train (resume, or skip if finished) and validate one run; returns its validation."""
    from swm_baselines.train import train

    env_id, cfg = _train_config(sw, params, seed)
    cid = config_id(params)
    run_dir = out / "trials" / cid / f"seed_{seed}"
    # the sweep's own folder (claimed with the user's --overwrite): its trials are ours
    claim_out_dir(run_dir, "swm-gym sweep (a trial)", overwrite=True, lock=False).release()
    write_text(run_dir.parent / "params.json", json.dumps(params, indent=1, sort_keys=True))
    cfg_path = run_dir / "config.yaml"
    text = yaml.safe_dump({env_id: cfg}, sort_keys=True)
    if cfg_path.exists() and cfg_path.read_text() != text:
        raise ValueError(
            f"sweep: {run_dir} was trained with another config ({cfg_path}); use another --out "
            "or remove the folder"
        )
    write_text(cfg_path, text)
    if (run_dir / "validation.json").is_file() and (run_dir / "model.json").is_file():
        return json.loads((run_dir / "validation.json").read_text())
    if not (run_dir / "model.json").is_file():

        def on_eval(row: dict) -> None:
            if report is not None:
                report({"timesteps": row["timesteps"], sw["metric"]: row.get(sw["metric"])})

        # checkpoints are taken at rollout starts, so the last one is short of n_timesteps
        train(cfg_path, run_dir, resume=latest_checkpoint(run_dir), quiet=True, on_eval=on_eval)
    return validate_run(sw, run_dir)


def _done_timesteps(ckpt: Path) -> int:
    return int(re.fullmatch(r"model_(\d+)", ckpt.stem).group(1))  # type: ignore[union-attr]


def _trainable(config: dict, sweep: dict, out: str, seeds: list[int] | None = None) -> None:
    """The Ray Tune function trainable: one configuration and its seeds (grid / random
    search: ``config["trial"]`` holds the configuration and one seed; Optuna: the sampled
    keys are the configuration, and its K ``seeds`` train in turn). Reports the periodic
    validation (for ASHA; one-seed trials) and the final metric (the IQM over the seeds'
    validation episodes)."""
    from ray import tune

    if "trial" in config:
        params, seeds = config["trial"]["params"], config["trial"]["seeds"]
    else:
        params = {k: config[k] for k in sweep["search_space"]}
    assert seeds
    runs = []
    for seed in seeds:
        report = tune.report if len(seeds) == 1 else None
        runs.append(run_one(sweep, Path(out), params, seed, report=report))
    tune.report(
        {
            # the scalar Tune compares (ASHA, Optuna): failures count through their score
            sweep["metric"]: config_key(runs)[1],
            "timesteps": _train_timesteps(sweep, params),
            "config_id": config_id(params),
        }
    )


def _train_timesteps(sw: dict, params: dict) -> int:
    return int(_train_config(sw, params, sw["first_seed"])[1]["n_timesteps"])


def run_sweep(
    path: str | Path,
    seeds: int,
    out: str | Path,
    address: str | None = None,
    quiet: bool = False,
) -> dict:
    """Run (or resume) the sweep on Ray Tune and gather its table (see the module doc)."""
    sw = load_sweep(path)
    if not (isinstance(seeds, int) and seeds >= 1):
        raise ValueError(f"--seeds: an integer >= 1, got {seeds!r}")
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    seed_list = [sw["first_seed"] + i for i in range(seeds)]
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no network calls from this machine
    os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "1")
    try:
        import ray
        from ray import tune
    except ImportError as e:
        raise ValueError(f"swm-gym sweep needs the sweep extra (Ray Tune): {e}") from None
    t0 = time.perf_counter()
    started_here = not ray.is_initialized()
    if started_here:
        init_ray(address, quiet)
    try:
        cpus = float(ray.cluster_resources().get("CPU", 1))
        max_conc = sw["max_concurrent"] or max(1, int(cpus // sw["cpus_per_trial"]))
        kwargs: dict[str, Any] = {"sweep": sw, "out": str(out)}
        scheduler = None
        if sw["scheduler"] == "asha":
            from ray.tune.schedulers import ASHAScheduler

            scheduler = ASHAScheduler(
                time_attr="timesteps",
                max_t=_train_timesteps(sw, {}),
                grace_period=int(sw["asha"]["grace_period"]),
                reduction_factor=float(sw["asha"]["reduction_factor"]),
            )
        if sw["search"] == "optuna":
            from ray.tune.search.optuna import OptunaSearch

            space = _tune_space(sw["search_space"])
            kwargs["seeds"] = seed_list
            search_alg = OptunaSearch(metric=sw["metric"], mode="min", seed=sw["seed"])
            num_samples = sw["num_samples"]
        else:
            trials = [
                {"params": params, "seeds": [s]} for params in configurations(sw) for s in seed_list
            ]
            space = {"trial": tune.grid_search(trials)}
            search_alg, num_samples = None, 1
        trainable = tune.with_resources(
            tune.with_parameters(_trainable, **kwargs), {"cpu": sw["cpus_per_trial"]}
        )
        tuner = tune.Tuner(
            trainable,
            param_space=space,
            tune_config=tune.TuneConfig(
                metric=sw["metric"],
                mode="min",
                search_alg=search_alg,
                scheduler=scheduler,
                num_samples=num_samples,
                max_concurrent_trials=max_conc,
            ),
            run_config=tune.RunConfig(
                name="tune",
                storage_path=str(out / "ray"),
                verbose=0 if quiet else 1,
            ),
        )
        grid = tuner.fit()
        # the exception's own line (Ray's first lines name the actor)
        errors = [str(r.error).strip().splitlines()[-1] for r in grid if r.error is not None]
    finally:
        if started_here:
            ray.shutdown()
    table = gather(out, sw, seed_list)
    table["references"] = {}
    for name in sw["references"]:
        ref = validate_reference(sw, name, out)
        eps = [e for sc in ref["scenarios"].values() for e in sc["episodes"]]
        fail, score = run_key(ref)
        table["references"][name] = {
            "mean": ref["mean"],
            "score": score,
            "failure_rate": fail,
            "iqm": iqm(eps),
            "ci95": iqm_ci_over_runs([eps]),
            "scenarios": {n: iqm(sc["episodes"]) for n, sc in ref["scenarios"].items()},
        }
    table["errors"] = errors
    table["wall_time_s"] = time.perf_counter() - t0
    write_table(table, out)
    return table


def init_ray(address: str | None, quiet: bool = False) -> None:
    """Join the Ray cluster at ``address``, or start a local one whose services all listen
    on the loopback only (no service of it is reachable from the network; docs/rl.md says
    how to join a real cluster).

    Ray turns ``_node_ip_address="127.0.0.1"`` into the machine's routable address, and its
    gcs_server, raylet and workers then listen on every interface. Its single-machine mode
    (``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``, the default on macOS and Windows) keeps the node
    address at 127.0.0.1, and every service then binds the loopback. The variable is read
    when Ray is imported, in this process and in every process Ray starts, so it is set in
    the environment and, if Ray is already imported here, in its constants too.
    """
    if not address:
        os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
    import ray

    if address:
        ray.init(address=address, log_to_driver=not quiet)
        return
    from ray._private import ray_constants

    ray_constants.ENABLE_RAY_CLUSTER = False
    ray.init(
        include_dashboard=False,
        log_to_driver=not quiet,
        _node_ip_address="127.0.0.1",
        dashboard_host="127.0.0.1",
    )


def _tune_space(space: dict) -> dict:
    from ray import tune

    out = {}
    for key, spec in space.items():
        kind, vals = next(iter(spec.items()))
        out[key] = {
            "choice": lambda v: tune.choice(v),
            "uniform": lambda v: tune.uniform(v[0], v[1]),
            "loguniform": lambda v: tune.loguniform(v[0], v[1]),
            "randint": lambda v: tune.randint(v[0], v[1]),
        }[kind](vals)
    return out


def select(configs: dict[str, dict], seeds: list[int]) -> dict | None:
    """The selection rule (module doc): among configurations whose every seed finished, the
    lowest failure rate, then the lowest score; of it, the median seed in the same order
    (lower median for even K). None if no configuration finished every seed."""
    done = {c: r for c, r in configs.items() if sorted(r["runs"]) == sorted(seeds)}
    if not done:
        return None
    best = min(done, key=lambda c: (config_key(list(done[c]["runs"].values())), c))
    runs = done[best]["runs"]
    order = sorted(runs, key=lambda s: (run_key(runs[s]), s))
    return {"config_id": best, "seed": order[(len(order) - 1) // 2], "order": order}


def gather(out: Path, sw: dict, seeds: list[int]) -> dict:
    """The sweep's table from its run folders (those of these seeds)."""
    configs: dict[str, dict] = {}
    rows = []
    for cdir in sorted((out / "trials").glob("*")):
        pfile = cdir / "params.json"
        if not pfile.is_file():
            continue
        params = json.loads(pfile.read_text())
        entry = {"params": params, "runs": {}}
        for s in seeds:
            run = cdir / f"seed_{s}"
            vfile = run / "validation.json"
            row = {"config_id": cdir.name, "seed": s, **params, "status": "missing"}
            if vfile.is_file():
                v = json.loads(vfile.read_text())
                meta = json.loads((run / "model.json").read_text())
                entry["runs"][s] = v
                fail, score = run_key(v)
                row.update(
                    status="done",
                    validation=v["mean"],
                    score=score,
                    failure_rate=fail,
                    timesteps=meta.get("timesteps"),
                    wall_time_s=meta.get("wall_time_s"),
                    env_share=meta.get("env_share"),
                )
            elif latest_checkpoint(run) is not None:
                row.update(status="partial", timesteps=_done_timesteps(latest_checkpoint(run)))
            elif run.exists():
                row["status"] = "started"
            rows.append(row)
        if not entry["runs"]:
            configs[cdir.name] = {**entry, "iqm": math.inf, "ci95": None, "seeds_done": 0,
                                  "score": math.inf, "failure_rate": None}  # fmt: skip
            continue
        per_seed = [
            [e for sc in r["scenarios"].values() for e in sc["episodes"]]
            for r in entry["runs"].values()
        ]
        names = next(iter(entry["runs"].values()))["scenarios"].keys()
        fail, score = config_key(list(entry["runs"].values()))
        entry.update(
            score=score,
            failure_rate=fail,
            iqm=iqm(per_seed),
            ci95=iqm_ci_over_runs(per_seed),
            seeds_done=len(entry["runs"]),
            scenarios={
                n: {
                    "iqm": iqm([r["scenarios"][n]["episodes"] for r in entry["runs"].values()]),
                    "ci95": iqm_ci_over_runs(
                        [r["scenarios"][n]["episodes"] for r in entry["runs"].values()]
                    ),
                }
                for n in names
            },
        )
        configs[cdir.name] = entry
    return {
        "metric": sw["metric"],
        "validation": sw["validation"],
        "seeds": seeds,
        "train": sw["train"],
        "rows": rows,
        "configs": configs,
        "selected": select({c: e for c, e in configs.items() if e["runs"]}, seeds),
        "rule": "among complete configurations the lowest failure rate, then the lowest "
        "score (the geometric mean over seeds of the per-scenario-normalized validation "
        "score); its median seed in the same order (lower median for even K)",
    }


def write_table(table: dict, out: Path) -> list[Path]:
    """``sweep.json`` (everything), ``sweep.csv`` (one row per run), ``sweep.md`` (per
    configuration, the IQM and its interval; the selected run) and ``learning_curves.png``."""
    paths = [out / "sweep.json", out / "sweep.csv", out / "sweep.md"]

    def clean(x):
        return None if isinstance(x, float) and not math.isfinite(x) else x

    slim = {**table, "configs": {c: {k: clean(v) for k, v in e.items() if k != "runs"}
                                 for c, e in table["configs"].items()}}  # fmt: skip
    slim["runs"] = {c: {str(s): r["mean"] for s, r in e["runs"].items()}
                    for c, e in table["configs"].items()}  # fmt: skip
    write_text(paths[0], json.dumps(slim, indent=1, default=str) + "\n")
    fields: list[str] = []
    for r in table["rows"]:
        fields += [k for k in r if k not in fields]
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=fields)
    w.writeheader()
    w.writerows(table["rows"])
    write_text(paths[1], buf.getvalue())
    m = table["metric"]
    v = table["validation"]
    lines = [
        f"# Sweep: {Path(table['train']).name}, seeds {table['seeds']}",
        "",
        f"Validation: suite `{v['suite']}` ({v['only'] or 'every scenario'} of the training env "
        f"id), {v['episodes']} episodes from seed {v['seed']}; metric `{m}` [deg]. Ordered "
        "by failures, then score (the geometric mean over scenarios of each scenario's "
        "geometric mean: normalized per scenario, nothing trimmed); the IQM of the pooled "
        "episodes with its two-level bootstrap 95 % interval for reference.",
        "",
        "| configuration | seeds done | failures | score | IQM | 95 % CI | per seed "
        "(failures, score) |",
        "|---|---|---|---|---|---|---|",
    ]
    for c, e in sorted(
        table["configs"].items(),
        key=lambda kv: (validation_key(kv[1].get("failure_rate"), kv[1].get("score")), kv[0]),
    ):
        ci = e["ci95"]
        per = ", ".join(
            f"{s}: {run_key(r)[0]:.0%}, {run_key(r)[1]:.4f}" for s, r in sorted(e["runs"].items())
        )
        fail = e.get("failure_rate")
        lines.append(
            f"| `{c}` | {e['seeds_done']}/{len(table['seeds'])} | "
            f"{'–' if fail is None else f'{fail:.1%}'} | {_fmt(e.get('score'))} | "
            f"{_fmt(e['iqm'])} | {'' if ci is None else f'{ci[0]:.4f}-{ci[1]:.4f}'} | {per} |"
        )
    refs = table.get("references") or {}
    if refs:
        lines += [
            "",
            "References on the same validation episodes:",
            "",
            "| policy | failures | score | IQM | 95 % CI | mean |",
            "|---|---|---|---|---|---|",
        ]
        for n, r in refs.items():
            ci = r["ci95"]
            fail = r.get("failure_rate")
            lines.append(
                f"| `{n}` | {'–' if fail is None else f'{fail:.1%}'} | {_fmt(r.get('score'))} | "
                f"{_fmt(r['iqm'])} | {ci[0]:.4f}-{ci[1]:.4f} | {_fmt(r['mean'])} |"
            )
    sel = table["selected"]
    lines += ["", f"Selection rule: {table['rule']}."]
    lines.append(
        f"Selected: `{sel['config_id']}`, seed {sel['seed']} (seeds by validation: {sel['order']})."
        if sel
        else "Selected: none (no configuration has finished every seed)."
    )
    if table.get("errors"):
        lines += ["", "Trial errors:", *[f"- {e.splitlines()[0]}" for e in table["errors"]]]
    write_text(paths[2], "\n".join(lines) + "\n")
    png = _plot_curves(table, out)
    return paths + ([png] if png else [])


def _fmt(x: float | None) -> str:
    return "" if x is None or not math.isfinite(x) else f"{x:.4f}"


def _plot_curves(table: dict, out: Path) -> Path | None:
    """Per configuration, the periodic validation metric over timesteps: the median over
    seeds, and a band from the lowest to the highest seed."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    m = table["metric"]
    fig, ax = plt.subplots(figsize=(7, 4))
    drawn = False
    for c in table["configs"]:
        curves = []
        for s in table["seeds"]:
            f = out / "trials" / c / f"seed_{s}" / "evaluations.csv"
            if f.is_file():
                with f.open(newline="") as fh:
                    rows = [r for r in csv.DictReader(fh) if r.get(m)]
                curves.append({int(r["timesteps"]): float(r[m]) for r in rows})
        if not curves:
            continue
        xs = sorted(set().union(*curves))
        ys = np.array([[cv.get(x, np.nan) for x in xs] for cv in curves])
        med = np.nanmedian(ys, axis=0)
        (line,) = ax.plot(xs, med, "o-", ms=3, label=f"{c} ({len(curves)} seeds)")
        ax.fill_between(xs, np.nanmin(ys, axis=0), np.nanmax(ys, axis=0), alpha=0.2,
                        color=line.get_color())  # fmt: skip
        drawn = True
    if not drawn:
        plt.close(fig)
        return None
    ax.set_yscale("log")
    ax.set_xlabel("timesteps")
    ax.set_ylabel(f"periodic validation {m} [deg]")
    ax.set_title("median over seeds; band: lowest to highest seed")
    ax.legend(fontsize=7)
    fig.tight_layout()
    path = out / "learning_curves.png"
    save_figure(fig, path)
    plt.close(fig)
    return path
