"""Command-line interface.

swm-gym demo [--level 1] [--switch-interval-ms 8] [--duration 2.5] [--out out/demo]
swm-gym evaluate --policies ol,pd,pd-observer,pid[,sb3:MODEL.zip] --scenario NAME|PATH --episodes N
                 --seed S --out DIR [--env vector|single]
swm-gym train --config configs/ppo_swm.yaml --out DIR [--resume CHECKPOINT] [--OPTION VALUE ...]
swm-gym sweep --config configs/sweep_v1_generalist.yaml --seeds K --out DIR [--address ADDR]
swm-gym reproduce --out DIR [--fast]
swm-gym bench --out DIR
swm-gym paper-numbers
swm-gym warmup [--no-controllers]
swm-gym list [--json]
swm-gym --version          (also: python -m swm_gym ...)
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import warnings

import swm_gym.commands as C
import swm_gym.physics.params as P
from swm_gym.experiments.demo import demo
from swm_gym.files import DiskFullError

USAGE = """usage: swm-gym COMMAND [options]      (swm-gym COMMAND --help for its options)

main commands:
  list        env ids, controllers, shipped agents, scenarios and suites
  benchmark   a suite of scenarios x policies -> a leaderboard (make compare runs the quick one)
  evaluate    policies on one scenario (a shipped one, a suite's, or a YAML file)
  reproduce   the paper's tables and figures
  train       train a PPO agent (train extra); sweep: seeds on Ray Tune (sweep extra)
  warmup      compile every kernel ahead into the cache (make does it at set-up)
  demo, bench, paper-numbers, --version, --help
"""


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv:
        print(USAGE, end="")
        return 0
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
    ls.set_defaults(func=C._list)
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
    e.add_argument(
        "--scenario",
        required=True,
        help="a shipped scenario, a suite's scenario (NAME or SUITE:NAME, e.g. quick:amp_0.5; "
        "`swm-gym list` names them) or a YAML file",
    )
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
    e.set_defaults(func=C._evaluate)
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
    bm.add_argument(
        "--workers",
        type=int,
        default=None,
        help="local processes, one policy x scenario each (default: every CPU; 1: serial); "
        "the results equal the serial run's",
    )
    bm.add_argument(
        "--address",
        default=None,
        help="run on a Ray cluster at this address ('local': start one here; sweep extra)",
    )
    bm.add_argument("--out", required=True)
    bm.add_argument("--trust-pickle", action="store_true", help="as for evaluate")
    bm.add_argument(
        "--overwrite",
        action="store_true",
        help="write into an existing --out that swm-gym did not make (refused otherwise)",
    )
    bm.set_defaults(func=C._benchmark)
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
    b.set_defaults(func=C._bench)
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
    t.set_defaults(func=C._train)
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
    sw.set_defaults(func=C._sweep)
    r = sub.add_parser("reproduce", help="regenerate the paper's tables and figures (DIR/paper.*)")
    r.add_argument("--out", required=True)
    r.add_argument("--fast", action="store_true", help="short episodes (a quick check)")
    r.add_argument(
        "--overwrite",
        action="store_true",
        help="write into an existing --out that swm-gym did not make (refused otherwise)",
    )
    r.set_defaults(func=C._reproduce)
    w = sub.add_parser("warmup", help="compile every kernel ahead into numba's cache (prints each)")
    w.add_argument(
        "--no-controllers", action="store_true", help="only the envs (not every controller)"
    )
    w.set_defaults(func=C._warmup)
    n = sub.add_parser("paper-numbers", help="print Tables 1, 4, 5 and the eigenvalues (JSON)")
    n.set_defaults(func=C._paper_numbers)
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
