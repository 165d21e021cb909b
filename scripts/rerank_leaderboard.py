"""Rank and aggregate a leaderboard again from its leaderboard.json with the current
statistics (experiments.suite.rerank), and write leaderboard.{json,md} and the plots that need
no traces into --out. Several leaderboards of the same suite, episodes and seed (the same
episodes: e.g. agents and controllers run apart) are merged by scenario first
(experiments.suite.merge_boards), so the policies of all of them are ranked as one board.

    python scripts/rerank_leaderboard.py out/standard_v1/leaderboard.json \
        --out docs/leaderboards/standard_v1
    python scripts/rerank_leaderboard.py out/a/leaderboard.json out/b/leaderboard.json --out OUT
"""

from __future__ import annotations

import argparse
from pathlib import Path

from swm_gym.experiments.suite import merge_boards, rerank, write_leaderboard
from swm_gym.files.readers import load_json


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("leaderboard", nargs="+", help="one or more leaderboard.json")
    ap.add_argument("--out", required=True, help="folder for the re-ranked files")
    a = ap.parse_args(argv)
    boards = [load_json(Path(p), max_bytes=512 * 2**20) for p in a.leaderboard]
    try:
        board = boards[0] if len(boards) == 1 else merge_boards(boards)
    except ValueError as e:
        ap.error(str(e))
    for path in write_leaderboard(rerank(board), Path(a.out)):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
