"""Command-line interface.

swm-gym demo [--level 1] [--switch-interval-ms 8] [--duration 2.5] [--out out/demo]
swm-gym evaluate --policies ol,pd,pd-observer,pid[,sb3:MODEL.zip] --scenario NAME|PATH --episodes N
                 --seed S --out DIR [--env vector|single]
swm-gym train --config configs/ppo_swm.yaml --out DIR [--resume CHECKPOINT] [--OPTION VALUE ...]
swm-gym sweep --config configs/sweep_v1_generalist.yaml --seeds K --out DIR [--address ADDR]
swm-gym reproduce --out DIR [--fast]
swm-gym bench --out DIR
swm-gym paper-numbers
swm-gym list [--json]
swm-gym --version          (also: python -m swm_gym ...)
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import warnings
from pathlib import Path

import swm_gym.physics.params as P
from swm_gym.experiments.bench import run_bench
from swm_gym.experiments.demo import demo
from swm_gym.experiments.harness import (
    Interrupted,
    evaluate,
    load_scenario,
    make_policies,
    write_results,
)
from swm_gym.experiments.reproduce import reproduce
from swm_gym.experiments.suite import load_suite, run_benchmark, write_leaderboard
from swm_gym.files import DiskFullError, claim_out_dir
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
    print("suites:", ", ".join(cat["suites"]))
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
        sc = load_scenario(args.scenario)
        policies = make_policies(args.policies, sc, trust_pickle=args.trust_pickle)
        try:
            res = evaluate(
                policies, sc, args.episodes, args.seed, vector=args.env == "vector",
                clean=args.clean,
            )  # fmt: skip
        except Interrupted as e:
            return _partial(e.results, write_results, args.out, bool(e.results["policies"]))
        return _show(write_results(res, Path(args.out)), Path(args.out, "results.md"))


def _benchmark(args: argparse.Namespace) -> int:
    if args.episodes is not None and args.episodes < 1:
        raise ValueError(f"--episodes: must be >= 1, got {args.episodes}")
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
    print(table.read_text())
    print("wrote " + ", ".join(str(f) for f in files))
    return 0


def main(argv: list[str] | None = None) -> int:
    return run_command(build_parser().parse_args(argv))


def build_parser() -> argparse.ArgumentParser:
    """The ``swm-gym`` command line: every subcommand and its flags (tests/test_docs_paths.py
    checks the flags the docs name against it)."""
    import swm_gym

    ap = argparse.ArgumentParser(prog="swm-gym", description="Spherical wheel motor gym")
    ap.add_argument("--version", action="version", version=f"swm-gym {swm_gym.__version__}")
    sub = ap.add_subparsers(dest="cmd", required=True)
    ls = sub.add_parser("list", help="env ids, policies, scenarios and suites")
    ls.add_argument("--json", action="store_true", help="as JSON")
    ls.set_defaults(func=_list)
    d = sub.add_parser("demo", help="spin the rotor with the switching controller")
    d.add_argument("--preset", choices=sorted(P.PRESETS), default="default")
    d.add_argument("--level", type=int, default=1)
    d.add_argument("--switch-interval-ms", type=float, default=8.0)
    d.add_argument("--duration", type=float, default=2.5)
    d.add_argument("--out", default="out/demo")
    d.add_argument(
        "--overwrite",
        action="store_true",
        help="write into an existing --out that swm-gym did not make (refused otherwise)",
    )
    d.set_defaults(func=demo)
    e = sub.add_parser("evaluate", help="evaluate policies on a scenario (JSON, Markdown, plots)")
    e.add_argument(
        "--policies",
        required=True,
        help="comma list of policies: spin-only, any controller, a shipped agent, "
        "agent:PATH.pt (safe format), sb3:[ALGO:]PATH.zip (needs --trust-pickle) or "
        "seeds:[NAME=]DIR (one entry over seeds); `swm-gym list` names them all",
    )
    e.add_argument(
        "--trust-pickle",
        action="store_true",
        help="allow pickled SB3 zips (sb3:PATH, agent:PATH.zip): loading one runs the code it "
        "carries; only for files from a source you trust",
    )
    e.add_argument("--scenario", required=True, help="name in configs/scenarios or a YAML path")
    e.add_argument("--episodes", type=int, default=16)
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--env", choices=["vector", "single"], default="vector")
    e.add_argument(
        "--clean",
        action="store_true",
        help="also run the same episodes without the disturbance (clean and "
        "disturbance-attributable error; twice the time)",
    )
    e.add_argument("--out", required=True)
    e.add_argument(
        "--overwrite",
        action="store_true",
        help="write into an existing --out that swm-gym did not make (refused otherwise)",
    )
    e.set_defaults(func=_evaluate)
    bm = sub.add_parser(
        "benchmark", help="a suite of scenarios, every policy, a leaderboard (docs/benchmark.md)"
    )
    bm.add_argument("--suite", default="standard", help="standard, quick, stress or a YAML path")
    bm.add_argument("--policies", required=True, help="as for evaluate")
    bm.add_argument(
        "--scenarios",
        default=None,
        help="run only these scenarios of the suite: comma list of names or patterns "
        "(e.g. 'physical_*')",
    )
    bm.add_argument(
        "--episodes", type=int, default=None, help="per scenario (default: the suite's; 16)"
    )
    bm.add_argument(
        "--seed", type=int, default=None, help="episode i: seed + i (default: the suite's)"
    )
    bm.add_argument(
        "--margins",
        action="store_true",
        help="also each policy's gain and delay margins on the suite's margins_scenario "
        "(bisection, docs/benchmark.md)",
    )
    bm.add_argument("--margin-episodes", type=int, default=8, help="episodes per margin trial")
    bm.add_argument("--out", required=True)
    bm.add_argument("--trust-pickle", action="store_true", help="as for evaluate")
    bm.add_argument(
        "--overwrite",
        action="store_true",
        help="write into an existing --out that swm-gym did not make (refused otherwise)",
    )
    bm.set_defaults(func=_benchmark)
    b = sub.add_parser(
        "bench", help="env, controllers and harness speed as ratios (writes DIR/bench.json)"
    )
    b.add_argument("--out", required=True)
    b.add_argument("--steps", type=int, default=5000)
    b.add_argument("--repeat", type=int, default=7)
    b.add_argument(
        "--no-controllers", action="store_true", help="skip the controllers and the harness"
    )
    b.add_argument("--overwrite", action="store_true", help="as for evaluate")
    b.set_defaults(func=_bench)
    t = sub.add_parser(
        "train", help="train a PPO agent (configs/ppo_swm*.yaml; train extra)", allow_abbrev=False
    )
    t.add_argument("--config", required=True, help="YAML, e.g. configs/ppo_swm.yaml")
    t.add_argument("--out", required=True)
    t.add_argument(
        "--resume",
        default=None,
        help="a checkpoint (checkpoints/model_N.pt) to continue from, or 'latest' (the latest "
        "complete checkpoint in --out)",
    )
    t.add_argument(
        "--trust-pickle",
        action="store_true",
        help="allow resuming from a pickled SB3 zip (loading one runs the code it carries)",
    )
    t.add_argument(
        "--overwrite",
        action="store_true",
        help="write into an existing --out that swm-gym did not make (refused otherwise)",
    )
    try:  # one flag per training option, generated from its declaration
        from swm_baselines.train_config import add_flags
    except ImportError:  # pragma: no cover (the RL package is not installed)
        pass
    else:
        add_flags(t)
    t.set_defaults(func=_train)
    sw = sub.add_parser(
        "sweep",
        help="training trials x seeds on Ray Tune, validated through the harness (sweep extra)",
    )
    sw.add_argument("--config", required=True, help="sweep YAML (configs/sweep_v1_generalist.yaml)")
    sw.add_argument("--seeds", type=int, required=True, help="training seeds per configuration")
    sw.add_argument("--out", required=True, help="folder of the runs and the table (resumable)")
    sw.add_argument(
        "--address", default=None, help="a Ray cluster's address (default: a local ray.init())"
    )
    sw.add_argument(
        "--overwrite",
        action="store_true",
        help="write into an existing --out that swm-gym did not make (refused otherwise)",
    )
    sw.set_defaults(func=_sweep)
    r = sub.add_parser("reproduce", help="regenerate the paper's tables and figures (DIR/paper.*)")
    r.add_argument("--out", required=True)
    r.add_argument("--fast", action="store_true", help="short episodes (a quick check)")
    r.add_argument(
        "--overwrite",
        action="store_true",
        help="write into an existing --out that swm-gym did not make (refused otherwise)",
    )
    r.set_defaults(func=_reproduce)
    n = sub.add_parser("paper-numbers", help="print Tables 1, 4, 5 and the eigenvalues (JSON)")
    n.set_defaults(func=_paper_numbers)
    return ap


def run_command(args: argparse.Namespace) -> int:
    """Run a parsed command: a ValueError (bad input, a bad file, a folder in use) is one
    line and exit 2, a full disk one line and exit 1, an interrupt one line and exit 130;
    SIGTERM is an interrupt too (``train`` saves a checkpoint on either)."""

    def on_term(signum, frame):
        raise KeyboardInterrupt

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, on_term)
    # the v0 ids stay on purpose (their recorded results, the agents trained on them): the
    # command line names them deliberately, so Gymnasium's "out of date" notice is not shown
    warnings.filterwarnings(
        "ignore", message=r".*The environment SWM\S*-v0 is out of date", category=DeprecationWarning
    )
    try:
        return int(args.func(args))
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except DiskFullError as e:
        print(f"error: {e.strerror}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"interrupted: swm-gym {args.cmd} stopped", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
