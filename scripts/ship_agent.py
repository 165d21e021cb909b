"""Copy a finished training run into baselines/pretrained/ under a name.

    python scripts/ship_agent.py out/ppo_residual ppo-residual

Copies DIR/model.pt -> NAME.pt (the safe format the harness loads; the pickled SB3 zip is
not shipped), DIR/model.json -> NAME.json (adding the name), and the
training logs DIR/progress.csv, DIR/evaluations.csv -> NAME.progress.csv, NAME.evaluations.csv
(for scripts/plot_learning_curves.py).
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

PRE = Path(__file__).resolve().parents[1] / "baselines" / "pretrained"


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    run, name = Path(argv[0]), argv[1]
    for f in ("model.pt", "model.json", "progress.csv", "evaluations.csv"):
        if not (run / f).is_file():
            print(f"error: {run / f} missing (an unfinished run?)", file=sys.stderr)
            return 2
    PRE.mkdir(parents=True, exist_ok=True)
    shutil.copy(run / "model.pt", PRE / f"{name}.pt")
    meta = json.loads((run / "model.json").read_text())
    meta["name"] = name
    (PRE / f"{name}.json").write_text(json.dumps(meta, indent=1) + "\n")
    shutil.copy(run / "progress.csv", PRE / f"{name}.progress.csv")
    shutil.copy(run / "evaluations.csv", PRE / f"{name}.evaluations.csv")
    print(f"shipped {run} as {PRE / name}.pt")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
