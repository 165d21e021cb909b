"""The docs' leaderboard page, generated from a benchmark's ``leaderboard.json`` (not typed
by hand): per information group, the policies by mean rank, with each scenario's score (the
geometric mean of the steady RMS error, failures scored above it), its rank and failures.

    python scripts/benchmark_page.py docs/bench_quick_v1_leaderboard.json \\
        --full bench_quick_v1_leaderboard.md --out docs/leaderboard.md
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from swm_gym.experiments.numbers import num, plural
from swm_gym.experiments.stats import RANK_METRIC


def cell(m: dict) -> str:
    v = m.get(f"{RANK_METRIC}_gmean", m.get(RANK_METRIC))
    rank = f"{m['rank']}{'=' if m.get('tied') else ''}"
    fail = f", {m['failure_rate']:.0%} fail" if m.get("failure_rate") else ""
    return f"{num(v)} ({rank}{fail})"


def page(board: dict, full: str | None, source: str) -> str:
    scen = list(board["scenarios"])
    groups = board["groups"]
    seeds = f"seeds {board['seed']}..{board['seed'] + board['episodes'] - 1}"
    commit = (board.get("commit") or "")[:7] or "unknown"
    L = [
        f"# Leaderboard: the {board['suite']} suite",
        "",
        f"Generated from `{source}` by `scripts/benchmark_page.py` (not typed by hand): "
        f"suite `{board['suite']}`, {plural(len(scen), 'scenario')}, "
        f"{plural(board['episodes'], 'episode')} each ({seeds}), commit `{commit}`, "
        f"{board.get('wall_time_s', 0):.0f} s. Each cell: the score [deg] (the geometric mean "
        "over the episodes of the steady RMS error, a failed episode scored above any "
        "survival), the rank in the scenario ('=' a tie: the paired 95 % interval of the "
        "ratio contains 1) and the failure rate where episodes failed. Rows by mean rank over "
        "the suite, best first; each information group on its own."
        + (f" Every column with its interval: [the full leaderboard]({full})." if full else ""),
        "",
    ]
    for g in sorted(set(groups.values())):
        names = sorted((n for n in groups if groups[n] == g),
                       key=lambda n: board["overall"][n]["mean_rank"])  # fmt: skip
        L += [f"## {g}", "", "| policy | mean rank | " + " | ".join(scen) + " |",
              "|---" * (len(scen) + 2) + "|"]  # fmt: skip
        for n in names:
            cells = [cell(board["scenarios"][s]["policies"][n])
                     if n in board["scenarios"][s]["policies"] else "–" for s in scen]  # fmt: skip
            L.append(
                f"| {n} | {board['overall'][n]['mean_rank']:.2f} | " + " | ".join(cells) + " |"
            )
        L.append("")
    return "\n".join(L)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("board", help="a leaderboard.json")
    ap.add_argument("--full", default=None, help="the full leaderboard page to link (relative)")
    ap.add_argument("--out", default="docs/leaderboard.md")
    args = ap.parse_args(argv)
    board = json.loads(Path(args.board).read_text())
    Path(args.out).write_text(page(board, args.full, args.board))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
