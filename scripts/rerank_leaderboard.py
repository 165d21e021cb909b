"""Rank and aggregate a leaderboard again from its leaderboard.json with the current
statistics (experiments.suite.rerank), and write leaderboard.{json,md} and the plots that need
no traces into --out.

    python scripts/rerank_leaderboard.py out/standard_v1/leaderboard.json \
        --out docs/leaderboards/standard_v1
"""

from __future__ import annotations

import argparse
from pathlib import Path

from swm_gym.experiments.suite import rerank, write_leaderboard
from swm_gym.files.readers import load_json


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("leaderboard", help="a leaderboard.json")
    ap.add_argument("--out", required=True, help="folder for the re-ranked files")
    a = ap.parse_args(argv)
    board = load_json(Path(a.leaderboard), max_bytes=512 * 2**20)
    for path in write_leaderboard(rerank(board), Path(a.out)):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
