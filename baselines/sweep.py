"""``swm-gym sweep --config FILE --seeds K [--address ADDR] --out DIR``: training trials on
Ray Tune, each evaluated through the harness, gathered into one table. The sweep file is
swm_baselines.sweep_config's; the selection rule and the table are swm_baselines.sweep_results'.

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
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from swm_baselines.checkpoint import latest_checkpoint
from swm_baselines.sweep_config import (
    DEFAULTS,
    METRICS,
    config_id,
    configurations,
    load_sweep,
    trial_train_config,
)
from swm_baselines.sweep_results import config_key, gather, run_key, select, write_table
from swm_gym.envs.seeding import spawn_seeds
from swm_gym.experiments.metrics import iqm, iqm_ci_over_runs
from swm_gym.experiments.stats import scenario_score
from swm_gym.files.atomic import write_text
from swm_gym.files.outdir import claim_out_dir

__all__ = ["DEFAULTS", "gather", "load_sweep", "run_sweep", "select"]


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


def run_one(sw: dict, out: Path, params: dict, seed: int, report=None) -> dict:
    """Train (resume, or skip if finished) and validate one run; returns its validation."""
    from swm_baselines.train import train

    env_id, cfg = trial_train_config(sw, params, seed)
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
    return int(trial_train_config(sw, params, sw["first_seed"])[1]["n_timesteps"])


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
