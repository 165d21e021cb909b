"""Issue 15's like-for-like goals, read from a benchmark leaderboard (leaderboard.json), against
one **declared** classical reference of the agent's information group (not the best one per
scenario, chosen after the fact):

- the agent's episode score (the steady RMS error; a failure scores above any survival)
  <= 0.8 x the reference's, per scenario and over the scenarios;
- at <= 1.2 x the reference's feedback torque and torque rate;
- no failure on any scenario;
- a residual agent not worse than its base controller.

Every ratio is paired: the two policies ran the same episodes, so the ratio is the geometric
mean of the per-episode ratios with its paired 95 % interval (swm_gym.experiments.stats.
paired_ratio; "tie" where it contains 1), and over scenarios a stratified bootstrap
(stats.stratified_ratio: every scenario weighs the same).

    python scripts/rl_goals.py out/bench/leaderboard.json [more.json ...] --agent NAME \\
        --classical pid-scheduled [--base pid-scheduled] --out docs/rl_goals.json

Several leaderboards of the same suite, episodes and seed are merged by scenario (the
episodes are the same, so the entries compare as if run together).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from swm_gym.experiments.stats import gmean_ci, paired_ratio, stratified_ratio
from swm_gym.experiments.suite import merge_boards

M = "rms_error_penalized_deg"


def _per_episode(entry: dict, key: str) -> list:
    """Per episode: a seed group's (``seeds:NAME=DIR``: its runs' episodes one run after the
    other) as the geometric mean over its seeds of each episode, as its ``episode_scores``
    are, so that it pairs with a single policy's episodes."""
    if "episode_scores" not in entry:
        return [e.get(key) for e in entry["episodes"]]
    if key == M:
        return entry["episode_scores"]
    k, eps = int(entry["seeds"]), entry["episodes"]
    n = len(eps) // k
    out: list = []
    for i in range(n):
        vals = [v for v in (eps[s * n + i].get(key) for s in range(k)) if v is not None]
        out.append(gmean_ci(vals)["gmean"] if vals else None)
    return out


def goals(board: dict, agent: str, classical: str, base: str | None, held_out: tuple = ()) -> dict:
    """Per scenario (where both ran) and over the scenarios (module doc)."""
    rows = {}
    pairs: dict[str, dict] = {"error": {}, "held_in": {}}
    for sc, entry in board["scenarios"].items():
        pol = entry["policies"]
        if agent not in pol or classical not in pol:
            continue
        a, b = pol[agent], pol[classical]
        err = paired_ratio(_per_episode(a, M), _per_episode(b, M))
        fb = paired_ratio(
            _per_episode(a, "rms_feedback_torque_nm"), _per_episode(b, "rms_feedback_torque_nm")
        )
        rate = paired_ratio(
            _per_episode(a, "rms_torque_rate_nm"), _per_episode(b, "rms_torque_rate_nm")
        )
        ga, gb = gmean_ci(_per_episode(a, M)), gmean_ci(_per_episode(b, M))
        row = {
            "held_out": sc in held_out,
            "agent_error": ga["gmean"],
            "agent_error_ci95": ga["ci95"],
            "classical_error": gb["gmean"],
            "classical_error_ci95": gb["ci95"],
            "error_ratio": err["ratio"],
            "error_ratio_ci95": err["ci95"],
            "tie": err["tie"],
            "feedback_torque_ratio": fb["ratio"],
            "torque_rate_ratio": rate["ratio"],
            "agent_failure_rate": a["failure_rate"],
        }
        if base is not None and base in pol:
            br = paired_ratio(_per_episode(a, M), _per_episode(pol[base], M))
            row["base_ratio"] = br["ratio"]
            row["base_ratio_ci95"] = br["ci95"]
            row["worse_than_base"] = bool(br["ratio"] > 1.0 and not br["tie"])
        rows[sc] = row
        pairs["error"][sc] = (_per_episode(a, M), _per_episode(b, M))
        if sc not in held_out:
            pairs["held_in"][sc] = pairs["error"][sc]
    if not rows:
        raise SystemExit(f"no scenario has both {agent!r} and {classical!r}")
    over = stratified_ratio(pairs["error"])
    trained = stratified_ratio(pairs["held_in"]) if pairs["held_in"] else None
    summary = {
        "scenarios": len(rows),
        "ratio": over["ratio"],
        "ratio_ci95": over["ci95"],
        "ratio_trained": None if trained is None else trained["ratio"],
        "ratio_trained_ci95": None if trained is None else trained["ci95"],
        "scenarios_at_or_below_0.8": sum(r["error_ratio"] <= 0.8 for r in rows.values()),
        "scenarios_significantly_better": sum(
            r["error_ratio"] < 1 and not r["tie"] for r in rows.values()
        ),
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


def _ci(x: float | None, ci: list | None) -> str:
    if x is None:
        return "–"
    return f"{x:.4g} [{ci[0]:.3g}, {ci[1]:.3g}]" if ci else f"{x:.4g}"


def markdown(res: dict) -> str:
    """The per-scenario table and the summary (docs/results.md quotes them)."""
    base = res["base"]
    head = ["scenario", f"`{res['agent']}`", f"`{res['classical']}`", "paired ratio",
            "feedback torque, rate ratio", "failures"]  # fmt: skip
    if base:
        head.append(f"vs `{base}` (base)")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for sc, r in res["per_scenario"].items():
        held = " (held out)" if r["held_out"] else ""
        ratio = _ci(r["error_ratio"], r["error_ratio_ci95"]) + (" (tie)" if r["tie"] else "")
        cells = [
            sc + held,
            _ci(r["agent_error"], r["agent_error_ci95"]),
            _ci(r["classical_error"], r["classical_error_ci95"]),
            ratio if r["error_ratio"] <= 1.0 else f"**{ratio}**",
            ", ".join(
                "–" if r[k] is None else f"{r[k]:.2f}"
                for k in ("feedback_torque_ratio", "torque_rate_ratio")
            ),
            f"{r['agent_failure_rate']:.0%}",
        ]
        if base:
            cells.append(_ci(r.get("base_ratio"), r.get("base_ratio_ci95")))
        lines.append("| " + " | ".join(cells) + " |")
    s = res["summary"]
    trained = (
        _ci(s["ratio_trained"], s["ratio_trained_ci95"])
        if s["ratio_trained"] is not None
        else "n/a"
    )
    lines += [
        "",
        f"Over the {s['scenarios']} scenarios the agent's score is "
        f"{_ci(s['ratio'], s['ratio_ci95'])} x `{res['classical']}`'s (the declared reference; "
        f"geometric mean of paired ratios, stratified bootstrap 95 %; on the scenarios not "
        f"held out {trained}). Significantly better on {s['scenarios_significantly_better']}, "
        f"at or below 0.8x on {s['scenarios_at_or_below_0.8']}; effort within 1.2x on "
        f"{s['scenarios_effort_within_1.2']}; failures on: "
        f"{', '.join(s['scenarios_with_failures']) or 'none'}"
        + (
            f"; worse than the base on: {', '.join(s['scenarios_worse_than_base']) or 'none'}."
            if base
            else "."
        ),
        "",
        "Scores [deg]: geometric means over episodes (a failed episode scores 2 sqrt(2) x the "
        "workspace bound) with their 95 % t intervals on logs; ratios: paired, on the same "
        "episodes.",
    ]
    return "\n".join(lines) + "\n"


def merge(boards: list[dict]) -> dict:
    """The leaderboards as one board (swm_gym.experiments.suite.merge_boards); SystemExit
    naming the difference where they are not of the same episodes."""
    try:
        return merge_boards(boards)
    except ValueError as e:
        raise SystemExit(str(e)) from None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("leaderboard", nargs="+")
    ap.add_argument("--agent", required=True)
    ap.add_argument("--classical", required=True, help="the declared reference (one name)")
    ap.add_argument("--base", default=None, help="a residual agent's base controller")
    ap.add_argument("--out", default=None)
    ap.add_argument("--markdown", default=None, help="write the table here")
    ap.add_argument("--held-out", default="", help="comma list of scenarios not trained on")
    a = ap.parse_args()
    if "," in a.classical:
        raise SystemExit("--classical: one declared reference, not a list to pick from")
    board = merge([json.loads(Path(p).read_text()) for p in a.leaderboard])
    held = tuple(x for x in a.held_out.split(",") if x)
    unknown = [x for x in held if x not in board["scenarios"]]
    if unknown:
        raise SystemExit(f"--held-out: not scenarios of the leaderboard: {unknown}")
    res = goals(board, a.agent, a.classical, a.base, held)
    print(json.dumps(res["summary"], indent=1))
    for sc, r in res["per_scenario"].items():
        print(f"{sc:24s} {r['agent_error']:8.4f} vs {r['classical_error']:8.4f}"
              f"  ratio {_ci(r['error_ratio'], r['error_ratio_ci95']):28s}"
              f"  fail {r['agent_failure_rate']:.2f}")  # fmt: skip
    if a.out:
        Path(a.out).write_text(json.dumps(res, indent=1) + "\n")
    if a.markdown:
        Path(a.markdown).write_text(markdown(res))


if __name__ == "__main__":
    main()
