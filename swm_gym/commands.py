"""The ``swm-gym`` subcommands' handlers: each takes the parsed arguments and returns the exit
status (swm_gym.cli parses and dispatches)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from swm_gym.experiments.bench import run_bench
from swm_gym.experiments.harness import Interrupted, evaluate, make_policies, write_results
from swm_gym.experiments.progress import Progress
from swm_gym.experiments.reproduce import reproduce
from swm_gym.experiments.suite import load_suite, run_benchmark, write_leaderboard
from swm_gym.experiments.suite_file import find_scenario, suite_scenario_names
from swm_gym.files import claim_out_dir
from swm_gym.physics.paper_numbers import paper_numbers


def _train(args: argparse.Namespace) -> int:
    try:
        from swm_baselines.train import load_config, train
    except ImportError as e:
        print(
            f"error: swm-gym train needs the train extra (torch, stable-baselines3): {e}",
            file=sys.stderr,
        )
        return 2
    from swm_baselines.train_config import flag_overrides

    overrides = flag_overrides(args)
    load_config(args.config, overrides)  # validated before anything is written
    res = train(
        args.config,
        args.out,
        resume=args.resume,
        trust_pickle=args.trust_pickle,
        overwrite=args.overwrite,
        overrides=overrides,
    )
    if res.get("interrupted"):
        print(f"interrupted at {res['timesteps']:,} steps; checkpoint {res['checkpoint']}")
        return 130
    print(
        f"trained {res['timesteps']:,} steps in {res['wall_time_s']:.0f} s "
        f"(env share {res['env_share']:.0%}); wrote {Path(args.out) / 'model.pt'} (+ .json; "
        "model.zip for SB3)"
    )
    return 0


def _sweep(args: argparse.Namespace) -> int:
    try:
        from swm_baselines.sweep import load_sweep, run_sweep
    except ImportError as e:
        print(f"error: swm-gym sweep needs the train and sweep extras: {e}", file=sys.stderr)
        return 2
    load_sweep(args.config)  # validated before Ray starts or anything is written
    with claim_out_dir(args.out, "swm-gym sweep", overwrite=args.overwrite):
        res = run_sweep(args.config, args.seeds, args.out, address=args.address)
    sel = res["selected"]
    done = sum(r["status"] == "done" for r in res["rows"])
    print(
        f"{done}/{len(res['rows'])} runs done in {res['wall_time_s']:.0f} s; "
        + (f"selected {sel['config_id']} seed {sel['seed']}; " if sel else "nothing selected; ")
        + f"wrote {Path(args.out) / 'sweep.md'} (+ .json, .csv, learning_curves.png)"
    )
    for err in res["errors"]:
        print(f"trial error: {err}", file=sys.stderr)
    return 1 if res["errors"] else 0


def catalogue() -> dict:
    """What the package serves: env ids, policies (controllers with their descriptions, the
    shipped agents), named scenarios and benchmark suites."""
    import gymnasium as gym

    from swm_gym import ENV_IDS, VARIANT_IDS
    from swm_gym.control.registry import CONTROLLERS
    from swm_gym.experiments.policies import pretrained_agents
    from swm_gym.experiments.scenarios import scenario_names
    from swm_gym.experiments.suite import suite_names

    return {
        "envs": {e: {"max_episode_steps": gym.spec(e).max_episode_steps} for e in ENV_IDS},
        # the standard suite's scenarios as env ids (options and episode length)
        "variants": list(VARIANT_IDS),
        "controllers": {
            "spin-only": "the switching spin controller alone (no inclination control)",
            **{n: spec.description for n, spec in CONTROLLERS.items()},
        },
        "agents": pretrained_agents(),
        "policy_prefixes": {
            "agent:PATH.pt": "a trained agent in the safe format (its .json beside it)",
            "sb3:[ALGO:]PATH.zip": "an SB3 model (pickled: needs --trust-pickle)",
            "seeds:[NAME=]DIR": "the agents DIR/seed_*/model.pt as one entry over seeds",
        },
        "scenarios": scenario_names(),
        "suites": suite_names(),
        "suite_scenarios": suite_scenario_names(),
    }


def _list(args: argparse.Namespace) -> int:
    cat = catalogue()
    if args.json:
        print(json.dumps(cat, indent=1))
        return 0
    print("envs:", ", ".join(cat["envs"]))
    print("variant ids (the standard suite's scenarios):", ", ".join(cat["variants"]))
    print("controllers:")
    for n, d in cat["controllers"].items():
        print(f"  {n:24s} {d}")
    print("shipped agents:", ", ".join(cat["agents"]) or "none (install the train extra)")
    print("policy prefixes:")
    for n, d in cat["policy_prefixes"].items():
        print(f"  {n:24s} {d}")
    print("scenarios:", ", ".join(cat["scenarios"]))
    print("suites (their scenarios: evaluate --scenario NAME or SUITE:NAME):")
    for n, names in cat["suite_scenarios"].items():
        print(f"  {n:10s} {', '.join(names)}")
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    with claim_out_dir(args.out, "swm-gym reproduce", overwrite=args.overwrite):
        res = reproduce(Path(args.out), fast=args.fast)
    print((Path(args.out) / "paper.md").read_text())
    print(f"wrote {Path(args.out) / 'paper.json'} in {res['wall_time_s']:.0f} s")
    return 0


def _paper_numbers(_args: argparse.Namespace) -> int:

    print(json.dumps(paper_numbers(), indent=1))
    return 0


def _bench(args: argparse.Namespace) -> int:
    with claim_out_dir(args.out, "swm-gym bench", overwrite=args.overwrite):
        res = run_bench(
            Path(args.out),
            steps=args.steps,
            repeat=args.repeat,
            controllers=not args.no_controllers,
        )
    print(
        f"SWM-v0 single env {res['swm_single_steps_per_s']:,.0f} steps/s, Pendulum-v1 (same "
        f"run) {res['pendulum_single_steps_per_s']:,.0f}"
    )
    for n, v in res["vector_ratio_to_anchor"].items():
        print(
            f"vector N={n}: {v['env_steps_per_s']:,.0f} env-steps/s, limit anchor "
            f"{v['anchor_steps_per_s']:,.0f}"
        )
    b = res["breakdown"]
    print(
        f"single step {b['single_step_us']:.1f} us = compiled task kernel "
        f"{b['task_kernel_us']:.1f} us ({b['substeps_per_period']} RK4 substeps) + Python and "
        f"wrappers {b['python_and_wrappers_us']:.1f} us"
    )
    print("ratios (measured | target):")
    for key, (v, target) in res["targets"].items():
        print(f"  {key:<36} {'-' if v is None else f'{v:.2f}':>6} | {target}")
    print(f"wrote {Path(args.out) / 'bench.json'}")
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    if args.episodes < 1:
        raise ValueError(f"--episodes: must be >= 1, got {args.episodes}")
    with claim_out_dir(args.out, "swm-gym evaluate", overwrite=args.overwrite):
        sc = find_scenario(args.scenario)
        policies = make_policies(args.policies, sc, trust_pickle=args.trust_pickle)
        try:
            with Progress("evaluate", len(policies), "policy") as prog:
                vector = args.env == "vector"
                res = evaluate(policies, sc, args.episodes, args.seed, vector, args.clean, prog)
        except Interrupted as e:
            return _partial(e.results, write_results, args.out, bool(e.results["policies"]))
        return _show(write_results(res, Path(args.out)), Path(args.out, "results.md"))


def _benchmark(args: argparse.Namespace) -> int:
    if args.episodes is not None and args.episodes < 1:
        raise ValueError(f"--episodes: must be >= 1, got {args.episodes}")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers: must be >= 1, got {args.workers}")
    if args.margin_episodes < 1:
        raise ValueError(f"--margin-episodes: must be >= 1, got {args.margin_episodes}")
    load_suite(args.suite, args.scenarios)  # validated before the run
    with claim_out_dir(args.out, "swm-gym benchmark", overwrite=args.overwrite):
        board = run_benchmark(
            args.policies,
            args.suite,
            args.episodes,
            args.seed,
            trust_pickle=args.trust_pickle,
            only=args.scenarios,
            margins=args.margins,
            margin_episodes=args.margin_episodes,
            workers=args.workers,
            address=args.address,
        )
        if board.get("partial"):
            return _partial(board, write_leaderboard, args.out, bool(board["scenarios"]))
        return _show(write_leaderboard(board, Path(args.out)), Path(args.out, "leaderboard.md"))


def _partial(res: dict, write, out: str, anything: bool) -> int:
    """An interrupted run: what finished is written (marked partial); exit 130."""
    if anything:
        write(res, Path(out))
        print(f"interrupted: {res['partial']}; wrote the finished part to {out}", file=sys.stderr)
    else:
        print(f"interrupted: {res['partial']}; nothing finished, nothing written", file=sys.stderr)
    return 130


def _show(files: list[Path], table: Path) -> int:
    show_markdown(table.read_text())
    print("wrote " + ", ".join(str(f) for f in files))
    return 0


def _warmup(args: argparse.Namespace) -> int:
    from swm_gym.experiments.warmup import warmup

    print(
        "swm-gym warmup: compiling every kernel into numba's cache (a minute or more the first "
        "time; seconds once cached)",
        flush=True,
    )
    rows = warmup(controllers=not args.no_controllers, log=lambda s: print(s, flush=True))
    print(f"done: {len(rows)} items in {sum(r['seconds'] for r in rows):.0f} s")
    return 0


def show_markdown(text: str, stream=None) -> None:
    """A results table on stdout: on a terminal, rendered (headings, wrapped paragraphs,
    tables with aligned columns) with rich where it is installed (the train extra); else the
    Markdown as written."""
    stream = sys.stdout if stream is None else stream
    if getattr(stream, "isatty", lambda: False)():
        try:
            from rich.console import Console
            from rich.markdown import Markdown
        except ImportError:
            pass
        else:
            Console(file=stream).print(Markdown(text))
            return
    print(text, file=stream)
