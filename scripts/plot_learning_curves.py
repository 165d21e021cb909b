"""Learning curves of the shipped agents (docs/figures/learning_curves.png).

Reads each agent's training logs (``baselines/pretrained/NAME.progress.csv`` and
``NAME.evaluations.csv``, copied from the training run's output directory) and plots the
training episode return and the periodic evaluation's RMS error (harness, random_torques,
8 episodes from seed 100000) against timesteps, with the classical references.

    python scripts/plot_learning_curves.py [--out docs/figures/learning_curves.png]
        [--extra LABEL=DIR ...]   (other runs' output directories, e.g. a failed one)
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

PRE = Path(__file__).resolve().parents[1] / "baselines" / "pretrained"


def _rows(path: Path) -> list[dict]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _read(p: Path) -> list[dict]:
    return _rows(p) if p.exists() else []


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/figures/learning_curves.png")
    ap.add_argument("--extra", nargs="*", default=[], help="LABEL=DIR of other runs")
    ap.add_argument("--ref", nargs="*", default=[], help="LABEL=RMS classical references")
    args = ap.parse_args(argv)
    runs = {}
    for p in sorted(PRE.glob("*.evaluations.csv")):
        name = p.name.removesuffix(".evaluations.csv")
        runs[name] = (PRE / f"{name}.progress.csv", p)
    for item in args.extra:
        label, d = item.split("=", 1)
        runs[label] = (Path(d) / "progress.csv", Path(d) / "evaluations.csv")
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for label, (prog, ev) in runs.items():
        rows = [r for r in _read(prog) if r.get("rollout/ep_rew_mean")]
        x = [float(r["time/total_timesteps"]) for r in rows]
        ax[0].plot(x, [float(r["rollout/ep_rew_mean"]) for r in rows], lw=1, label=label)
        rows = _read(ev)
        x = [int(r["timesteps"]) for r in rows]
        y = [float(r["rms_error_deg"] or "nan") for r in rows]
        ax[1].plot(x, y, "o-", ms=3, label=label)
    for item in args.ref:
        label, v = item.split("=", 1)
        ax[1].axhline(float(v), ls="--", lw=0.8, color="gray")
        ax[1].text(0, float(v), f" {label}", va="bottom", fontsize=7, color="gray")
    ax[0].set_xlabel("timesteps")
    ax[0].set_ylabel("training episode return (2000 steps)")
    ax[1].set_xlabel("timesteps")
    ax[1].set_ylabel("eval RMS inclination error [deg]")
    ax[1].set_yscale("log")
    ax[0].legend(fontsize=7)
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
