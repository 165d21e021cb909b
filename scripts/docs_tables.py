"""Rewrite the tables the docs carry from the code's declarations, between their markers
``<!-- generated: NAME -->`` and ``<!-- end: NAME -->``:

- docs/envs.md: ``options`` (swm_gym.envs.config.TaskConfig), ``reward`` (the stages of
  swm_gym.envs.reward), ``obs-full``, ``obs-orientation`` and ``info`` (swm_gym.envs.layout);
- docs/rl.md: ``train-config`` (swm_baselines.train_config.TrainConfig) and ``features``
  (swm_baselines.features.FEATURES).

``--check`` changes nothing and exits 1 if a table is stale (tests/test_options.py and
tests/test_layout.py check the same). Run from the repository root:

    python scripts/docs_tables.py [--check]
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def tables() -> dict[str, dict[str, str]]:
    from swm_baselines.features import features_table
    from swm_baselines.train_config import TrainConfig
    from swm_gym.envs.config import TaskConfig
    from swm_gym.envs.layout import info_markdown_table, markdown_table
    from swm_gym.envs.options import options_table
    from swm_gym.envs.reward import stages_table

    return {
        "docs/envs.md": {
            "options": options_table(TaskConfig),
            "reward": stages_table(),
            "obs-full": markdown_table("full"),
            "obs-orientation": markdown_table("orientation"),
            "info": info_markdown_table(),
        },
        "docs/rl.md": {"train-config": options_table(TrainConfig), "features": features_table()},
    }


def rewrite(text: str, name: str, table: str) -> str:
    pat = re.compile(
        rf"(<!-- generated: {re.escape(name)} -->\n).*?(\n<!-- end: {re.escape(name)} -->)", re.S
    )
    if not pat.search(text):
        raise SystemExit(f"no markers for {name!r}")
    return pat.sub(lambda m: m.group(1) + table + m.group(2), text)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if a table is stale")
    args = ap.parse_args()
    stale = []
    for page, named in tables().items():
        path = ROOT / page
        text = path.read_text(encoding="utf-8")
        new = text
        for name, table in named.items():
            new = rewrite(new, name, table)
        if new != text:
            stale.append(page)
            if not args.check:
                path.write_text(new, encoding="utf-8")
    verb = "stale" if args.check else "rewrote"
    print(f"{verb}: {', '.join(stale)}" if stale else "the docs' tables are current")
    return 1 if (args.check and stale) else 0


if __name__ == "__main__":
    sys.exit(main())
