"""Steady-state error against the control period: the evidence for docs/controllers.md.

The currents are held over each control period while the rotor turns (and rings with the
8 ms stepping), so every controller leaves a stepping ripple and, for those without integral
action, a rectified mean offset; both shrink in proportion to the period. This runs the
clean plant (clean_step_to_5deg) and the Table 8 case (paper_fig9) for each controller at
control periods of 1, 0.5, 0.25 and 0.1 ms (2 s simulated each, through the harness) and
writes docs/control_period.json plus a Markdown table on stdout.

    python scripts/control_period_study.py [--out docs/control_period.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from swm_gym.experiments.harness import evaluate, load_scenario, make_policies

PERIODS = (1e-3, 5e-4, 2.5e-4, 1e-4)
POLICIES = ("ol", "pd", "pd-tuned", "pid")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/control_period.json")
    ap.add_argument("--policies", default=",".join(POLICIES))
    args = ap.parse_args(argv)
    rows = []
    for scen in ("clean_step_to_5deg", "paper_fig9"):
        base = load_scenario(scen)
        for cp in PERIODS:
            sc = dataclasses.replace(
                base,
                env_kwargs={**base.env_kwargs, "control_period": cp},
                episode_steps=round(2.0 / cp),
            )
            res = evaluate(make_policies(args.policies, sc), sc, episodes=1, seed=0)
            for name, m in res["policies"].items():
                row = {"scenario": scen, "control_period_ms": cp * 1e3, "policy": name}
                for k in (
                    "max_ss_alpha_deg",
                    "max_ss_beta_deg",
                    "ss_offset_alpha_deg",
                    "ss_offset_beta_deg",
                    "failure_rate",
                ):
                    row[k] = m[k]
                rows.append(row)
                print(row, file=sys.stderr, flush=True)
    Path(args.out).write_text(json.dumps(rows, indent=1) + "\n")
    print("| scenario | period [ms] | policy | max α | max β | offset α | offset β |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['scenario']} | {r['control_period_ms']:g} | {r['policy']} | "
            f"{r['max_ss_alpha_deg']:.3f} | {r['max_ss_beta_deg']:.3f} | "
            f"{r['ss_offset_alpha_deg']:.4f} | {r['ss_offset_beta_deg']:.4f} |"
        )
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
