"""Issue 15's like-for-like goals, read from a benchmark leaderboard (leaderboard.json):

- an agent's penalized RMS error <= 0.8 x the best classical controller's of its information
  group, on the mean over scenarios and on each scenario;
- at <= 1.2 x that controller's feedback torque and torque rate;
- no failure on any scenario;
- a residual agent never worse than its base controller (the CI of the difference is not
  needed for "worse": the point estimates are compared, and the intervals are printed).

    python scripts/rl_goals.py out/bench/leaderboard.json [more.json ...] --agent NAME \\
        --classical pid-scheduled,lqr,pid --base pid-scheduled --out docs/rl_goals.json

Several leaderboards of the same suite, episodes and seed are merged by scenario (the
episodes are the same, so the entries compare as if run together).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

M = "rms_error_penalized_deg"


def goals(
    board: dict, agent: str, classical: list[str], base: str | None, held_out: tuple = ()
) -> dict:
    rows = {}
    for sc, entry in board["scenarios"].items():
        pol = entry["policies"]
        if agent not in pol:
            continue
        cands = [c for c in classical if c in pol]
        best = min(cands, key=lambda c: pol[c][M])
        a, b = pol[agent], pol[best]

        def ratio(k, a=a, b=b):
            x, y = a.get(k), b.get(k)
            return None if x is None or y in (None, 0) else x / y

        row = {
            "held_out": sc in held_out,
            "best_classical": best,
            "agent_error": a[M],
            "agent_error_ci95": a.get(f"{M}_ci95"),
            "best_error": b[M],
            "best_error_ci95": b.get(f"{M}_ci95"),
            "error_ratio": a[M] / b[M],
            "feedback_torque_ratio": ratio("rms_feedback_torque_nm"),
            "torque_rate_ratio": ratio("rms_torque_rate_nm"),
            "agent_failure_rate": a["failure_rate"],
        }
        if base is not None and base in pol:
            row["base_error"] = pol[base][M]
            row["worse_than_base"] = a[M] > pol[base][M]
        rows[sc] = row
    mean_agent = float(np.mean([r["agent_error"] for r in rows.values()]))
    mean_best = float(np.mean([r["best_error"] for r in rows.values()]))
    trained = [r for r in rows.values() if not r["held_out"]]
    summary = {
        "scenarios": len(rows),
        "mean_ratio_trained": (
            float(np.mean([r["agent_error"] for r in trained]))
            / float(np.mean([r["best_error"] for r in trained]))
            if trained
            else None
        ),
        "mean_error_agent": mean_agent,
        "mean_error_best_classical_per_scenario": mean_best,
        "mean_ratio": mean_agent / mean_best,
        "scenarios_at_or_below_0.8": sum(r["error_ratio"] <= 0.8 for r in rows.values()),
        "scenarios_effort_within_1.2": sum(
            (r["feedback_torque_ratio"] or 0) <= 1.2 and (r["torque_rate_ratio"] or 0) <= 1.2
            for r in rows.values()
        ),
        "scenarios_with_failures": [s for s, r in rows.items() if r["agent_failure_rate"] > 0],
    }
    if base is not None:
        summary["scenarios_worse_than_base"] = [
            s for s, r in rows.items() if r.get("worse_than_base")
        ]
    return {"agent": agent, "classical": classical, "base": base, "summary": summary,
            "per_scenario": rows}  # fmt: skip


def _ci(x: float, ci: list | None) -> str:
    return f"{x:.4f} [{ci[0]:.4f}, {ci[1]:.4f}]" if ci else f"{x:.4f}"


def markdown(res: dict) -> str:
    """The per-scenario table and the summary (docs/results.md quotes them)."""
    base = res["base"]
    head = ["scenario", f"`{res['agent']}`", "best classical", "ratio",
            "feedback torque, rate ratio", "failures"]  # fmt: skip
    if base:
        head.append(f"`{base}` (base)")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for sc, r in res["per_scenario"].items():
        held = " (held out)" if r["held_out"] else ""
        ratio = f"{r['error_ratio']:.2f}"
        cells = [
            sc + held,
            _ci(r["agent_error"], r["agent_error_ci95"]),
            f"`{r['best_classical']}` " + _ci(r["best_error"], r["best_error_ci95"]),
            ratio if r["error_ratio"] <= 1.0 else f"**{ratio}**",
            f"{r['feedback_torque_ratio'] or 0:.2f}, {r['torque_rate_ratio'] or 0:.2f}",
            f"{r['agent_failure_rate']:.0%}",
        ]
        if base:
            worse = r.get("worse_than_base")
            cells.append(f"{r['base_error']:.4f}" + (" (better)" if worse else ""))
        lines.append("| " + " | ".join(cells) + " |")
    s = res["summary"]
    lines += [
        "",
        f"Mean error over the {s['scenarios']} scenarios: {s['mean_error_agent']:.4f} against "
        f"{s['mean_error_best_classical_per_scenario']:.4f} for the best classical controller "
        f"of each (ratio {s['mean_ratio']:.2f}; on the scenarios not held out "
        + (f"{s['mean_ratio_trained']:.2f}" if s["mean_ratio_trained"] is not None else "n/a")
        + f"). At or below 0.8x: {s['scenarios_at_or_below_0.8']} scenarios; effort within "
        f"1.2x: {s['scenarios_effort_within_1.2']}; failures on: "
        f"{', '.join(s['scenarios_with_failures']) or 'none'}"
        + (
            f"; worse than the base on: {', '.join(s['scenarios_worse_than_base']) or 'none'}."
            if base
            else "."
        ),
        "",
        "Errors: penalized RMS tilt error [deg], mean over episodes (an agent's seed group: "
        "over seeds x episodes, with the two-level bootstrap CI), 95 % CIs in brackets.",
    ]
    return "\n".join(lines) + "\n"


def merge(boards: list[dict]) -> dict:
    first = boards[0]
    for b in boards[1:]:
        for k in ("suite", "episodes", "seed"):
            if b[k] != first[k]:
                raise SystemExit(f"leaderboards differ in {k}: {b[k]!r} vs {first[k]!r}")
    out = {**first, "scenarios": {}}
    for sc in first["scenarios"]:
        pol: dict = {}
        for b in boards:
            pol.update(b["scenarios"][sc]["policies"])
        out["scenarios"][sc] = {"scenario": first["scenarios"][sc].get("scenario"), "policies": pol}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("leaderboard", nargs="+")
    ap.add_argument("--agent", required=True)
    ap.add_argument("--classical", required=True, help="comma list (same information group)")
    ap.add_argument("--base", default=None, help="a residual agent's base controller")
    ap.add_argument("--out", default=None)
    ap.add_argument("--markdown", default=None, help="write the table here")
    ap.add_argument("--held-out", default="", help="comma list of scenarios not trained on")
    a = ap.parse_args()
    board = merge([json.loads(Path(p).read_text()) for p in a.leaderboard])
    held = tuple(x for x in a.held_out.split(",") if x)
    unknown = [x for x in held if x not in board["scenarios"]]
    if unknown:
        raise SystemExit(f"--held-out: not scenarios of the leaderboard: {unknown}")
    res = goals(board, a.agent, a.classical.split(","), a.base, held)
    print(json.dumps(res["summary"], indent=1))
    for sc, r in res["per_scenario"].items():
        best = f"{r['best_classical']:14s} {r['best_error']:8.4f}"
        print(f"{sc:24s} {r['agent_error']:8.4f} vs {best}"
              f"  ratio {r['error_ratio']:5.2f}  fb {r['feedback_torque_ratio'] or 0:5.2f}"
              f"  rate {r['torque_rate_ratio'] or 0:5.2f}  fail {r['agent_failure_rate']:.2f}"
              + (f"  base {r['base_error']:.4f}" if "base_error" in r else ""))  # fmt: skip
    if a.out:
        Path(a.out).write_text(json.dumps(res, indent=1) + "\n")
    if a.markdown:
        Path(a.markdown).write_text(markdown(res))


if __name__ == "__main__":
    main()
