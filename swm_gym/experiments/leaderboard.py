"""The leaderboard of a benchmark as files: ``leaderboard.json``, ``leaderboard.md`` and (with
matplotlib) its plots. The board itself (runs, ranks, aggregates) is experiments.suite's."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np

from swm_gym.experiments.numbers import num, plural, with_ci
from swm_gym.experiments.stats import RANK_METRIC, entry_scores, paired_ratio
from swm_gym.files.atomic import save_figure, use_file_backend, write_text

__all__ = ["write_leaderboard"]


LEGEND = (
    "Ranked within each information group by paired comparisons of the episode score "
    "on the shared episodes: rank = 1 + the policies significantly better; '=' marks a "
    "tie (the paired 95 % interval of the ratio contains 1). score: the steady RMS "
    "error [deg], a failed episode scoring 2 sqrt(2) x the workspace bound (above any "
    "survival); geometric mean over episodes with its 95 % t interval on logs, or "
    "'det.' where every episode gives the same value (a seed group: over seeds x "
    "episodes, with the IQM). survivors: the error of the episodes that did not fail, "
    "beside the failure rate. vs ref.: the paired ratio of the score to the group's "
    "reference on the same episodes, its 95 % interval, '=' for a tie; the reference, "
    "by a rule declared in advance, is the group's classical controller (no agent, not "
    "the open loop) with the best score over the whole suite. clean: the same "
    "episodes without the disturbance; dist.: "
    "the error the disturbance adds, sqrt(e^2 - clean^2); effort: RMS feedback torque "
    "beyond the feed-forward and its rate per period [N m] (geometric means)."
)


def write_leaderboard(board: dict, out: Path) -> list[Path]:
    """``leaderboard.json``, ``leaderboard.md`` and (with matplotlib) the plots."""
    out.mkdir(parents=True, exist_ok=True)
    clean = {k: v for k, v in board.items() if not k.startswith("_")}
    write_text(out / "leaderboard.json", json.dumps(clean, indent=1))
    groups = board["groups"]
    L = [f"**PARTIAL**: {board['partial']}.", ""] if board.get("partial") else []
    L += [
        f"# Leaderboard: suite {board['suite']}, {plural(board['episodes'], 'episode')} per "
        "scenario "
        f"(seeds {board['seed']}..{board['seed'] + board['episodes'] - 1}), "
        f"{board.get('wall_time_s', 0):.0f} s",
        "",
        'How to read it: the last section, "Columns".',
        "",
    ]
    for g in sorted(set(groups.values())):
        names = sorted(
            (n for n in groups if groups[n] == g), key=lambda n: board["overall"][n]["mean_rank"]
        )
        ref = (board.get("references") or {}).get(g)
        L += [f"## {g}", ""]
        if ref:
            L += [f"Reference (the best classical controller over the suite): `{ref}`.", ""]
        L += ["| policy | mean rank |", "|---|---|"]
        L += [f"| {n} | {board['overall'][n]['mean_rank']:.2f} |" for n in names]
        L.append("")
        L += _holds_lines(board, names)
        L += _margin_lines(board, names)
        L += _aggregate_lines(board, g)
        for scn, sc in board["scenarios"].items():
            L += [
                f"### {g}: {scn}",
                "",
                "| rank | policy | score [deg] | failures | survivors | vs ref. | clean | "
                "dist. | fb torque | torque rate |",
                "|---|---|---|---|---|---|---|---|---|---|",
            ]
            rows = sorted(
                (n for n in sc["policies"] if groups[n] == g),
                key=lambda n: (sc["policies"][n]["rank"], _gm(sc["policies"][n], RANK_METRIC)),
            )
            for n in rows:
                m = sc["policies"][n]
                label = n
                if "seeds" in m:  # a seed group: over seeds x episodes, and its IQM
                    q, qci = m[f"{RANK_METRIC}_iqm"], m[f"{RANK_METRIC}_iqm_ci95"]
                    label = f"{n} ({plural(m['seeds'], 'seed')}; IQM {with_ci(q, qci)})"
                trained = board.get("trained_on", {}).get(n)
                if trained and trained != sc["scenario"]["env_id"]:
                    label += f" (trained on {trained})"
                rank = f"{m['rank']}=" if m.get("tied") else f"{m['rank']}"
                L.append(
                    f"| {rank} | {label} | {_ci(m, RANK_METRIC)} | {num(m['failure_rate'])} | "
                    f"{_f(_gm(m, 'rms_error_deg'))} | {_vs_ref(board, sc, g, n)} | "
                    f"{_f(_gm(m, 'clean_rms_error_deg'))} | "
                    f"{_f(_gm(m, 'disturbance_rms_error_deg'))} | "
                    f"{_f(_gm(m, 'rms_feedback_torque_nm'))} | "
                    f"{_f(_gm(m, 'rms_torque_rate_nm'))} |"
                )
            L.append("")
    L += ["## Columns", "", LEGEND, ""]
    write_text(out / "leaderboard.md", "\n".join(L) + "\n")
    return [out / "leaderboard.json", out / "leaderboard.md", *_plots(board, out)]


def _f(v: float | None) -> str:
    return num(v)


def _holds_lines(board: dict, names: list[str]) -> list[str]:
    verdicts = board.get("holds")
    if not verdicts:
        return []
    bound = board["holds_rms_deg"]
    L = [
        f"Holds: every episode of every scenario survives with its steady RMS error <= "
        f"{bound:g} deg (experiments.holds). worst: the worst episode over the suite (inf: a "
        "failure) and its scenario; failures: failed episodes over the suite; failure rate "
        "<=: the largest per-scenario one-sided 95 % Clopper-Pearson upper bound.",
        "",
        "| policy | holds | scenarios held | worst [deg] | failures | failure rate <= |",
        "|---|---|---|---|---|---|",
    ]
    for n in names:
        v = verdicts.get(n)
        if v is None:
            continue
        per = v["per_scenario"].values()
        worst = "inf" if v["worst_rms_deg"] is None else num(v["worst_rms_deg"])
        fails = sum(x["failures"] for x in per)
        eps = sum(x["episodes"] for x in per)
        ub = max(x["failure_rate_upper95"] for x in per)
        L.append(
            f"| {n} | {'yes' if v['holds'] else 'no'} | {v['held']}/{v['scenarios']} | "
            f"{worst} ({v['worst_scenario']}) | {fails}/{eps} | {ub:.1%} |"
        )
    return [*L, ""]


def _margin_lines(board: dict, names: list[str]) -> list[str]:
    margins = board.get("margins")
    if not margins:
        return []
    crit = margins["criterion"]
    L = [
        f"Margins (experiments.margins, on `{margins['scenario']}`, {margins['episodes']} "
        f"episodes from seed {margins['seed']}): the torque-curve scale down and up, and the "
        "unmodelled actuation delay [control periods], at which the controller first "
        f"{crit} (bisection to {margins['tolerance']:g}; '>=' marks the searched range's end "
        "held).",
        "",
        "| policy | gain down | gain up | delay [periods] |",
        "|---|---|---|---|",
    ]
    for n in names:
        m = margins["policies"].get(n)
        if m is None:
            continue
        L.append(
            f"| {n} | {_margin(m['gain_down'], '<=')} | {_margin(m['gain_up'], '>=')} | "
            f"{_margin(m['delay'], '>=')} |"
        )
    return [*L, ""]


def _margin(m: dict, beyond: str) -> str:
    if m["value"] is None:
        return "fails nominal"
    return f"{beyond} {num(m['value'])}" if m["beyond_range"] else num(m["value"])


def _aggregate_lines(board: dict, group: str) -> list[str]:
    agg = (board.get("aggregates") or {}).get(group)
    if not agg:
        note = board.get("aggregates_note")
        return [f"Aggregates: {note}.", ""] if note else []
    L = [
        f"Across {len(agg['scenarios'])} scenarios (rliable, stratified bootstrap 95 %): "
        f"normalized score (0: `{agg['lower']}`, 1: `{agg['reference']}`, the group's "
        "reference, on a log scale; higher is better), its IQM and mean; ratio: the "
        f"geometric mean over scenarios of score / `{agg['reference']}` (below 1 is better); "
        "P(impr.): the probability that an episode of the policy scores better than one of "
        f"`{agg['reference']}`.",
        "",
        "| policy | IQM | mean | ratio | P(impr.) |",
        "|---|---|---|---|---|",
    ]
    pols = agg["policies"]
    for n in sorted(pols, key=lambda n: -pols[n]["iqm"]):
        m = pols[n]

        def ci(key, m=m):
            return with_ci(m[key], m[f"{key}_ci95"])

        p_imp = "–" if m["p_improvement"] is None else f"{m['p_improvement']:.2f}"
        L.append(f"| {n} | {ci('iqm')} | {ci('mean')} | {ci('ratio')} | {p_imp} |")
    return [*L, ""]


def _vs_ref(board: dict, sc: dict, group: str, name: str) -> str:
    """The paired ratio of ``name``'s episode scores to the group's reference's on
    the same episodes, with its 95 % interval ('=' where they tie)."""
    ref = (board.get("references") or {}).get(group)
    pols = sc["policies"]
    if ref is None or ref not in pols or name == ref:
        return "–"
    r = paired_ratio(entry_scores(pols[name]), entry_scores(pols[ref]))
    if r["ratio"] is None:
        return "–"
    tie = " =" if r["tie"] else ""
    return with_ci(r["ratio"], r["ci95"]) + tie


def _gm(m: dict, key: str) -> float | None:
    """An entry's geometric mean of ``key`` (the mean where none: a seed group's columns)."""
    v = m.get(f"{key}_gmean")
    return m.get(key) if v is None else v


def _ci(m: dict, key: str) -> str:
    """'gmean [lo, hi]' (a seed group's: its two-level interval), 'gmean (det.)', or the mean
    with its interval where there is no geometric mean."""
    v = _gm(m, key)
    if v is None:
        return "–"
    # the interval of the value shown: the geometric mean's where there is one
    ci = m.get(f"{key}_gmean_ci95") if m.get(f"{key}_gmean") is not None else m.get(f"{key}_ci95")
    return with_ci(v, ci, bool(m.get(f"{key}_deterministic")))


def _gm_ci(m: dict, v: float) -> tuple[float, float]:
    """The error bar around the geometric mean ``v``: its own interval (never the arithmetic
    mean's, which need not contain ``v``), none where it has none."""
    lo, hi = m.get(f"{RANK_METRIC}_gmean_ci95") or (v, v)
    return min(lo, v), max(hi, v)


def _log_ticks(axis) -> None:
    """A log axis (after its data is drawn) labelled in plain numbers: at the decades when it
    spans two or more, at 1 and 3 x 10^k over one or two, else at three round values inside
    it; no minor labels (they overlap when the range is under a decade)."""
    import matplotlib.ticker as mt

    lo, hi = sorted(axis.get_view_interval())
    if lo <= 0 or hi / lo >= 100:
        axis.set_major_locator(mt.LogLocator(subs=(1.0,), numticks=8))
    elif hi / lo >= 10:
        axis.set_major_locator(mt.LogLocator(subs=(1.0, 3.0), numticks=8))
    else:
        ticks = [t for t in mt.MaxNLocator(nbins=3).tick_values(lo, hi) if lo <= t <= hi]
        axis.set_major_locator(mt.FixedLocator(ticks))
    axis.set_major_formatter(mt.FuncFormatter(lambda v, _: plain_tick(v)))
    axis.set_minor_formatter(mt.NullFormatter())


def plain_tick(v: float) -> str:
    """A tick label without e-notation: 0.00001, 0.03, 2, 300."""
    if v <= 0 or not np.isfinite(v):
        return f"{v:g}"
    d = max(0, -int(np.floor(np.log10(v) + 1e-9)))
    return f"{v:.{d}f}" if d else f"{v:.0f}"


MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")


def styles(names: list[str]) -> dict[str, tuple]:
    """A distinct (colour, marker) per policy: ten colours x eight markers, both cycling, so
    the first 40 differ in the pair and neighbours in both."""
    import matplotlib.pyplot as plt

    return {n: (plt.cm.tab10(i % 10), MARKERS[i % len(MARKERS)]) for i, n in enumerate(names)}


def plot_order(board: dict) -> list[str]:
    """The policies by information group, each group by its mean rank (best first)."""
    groups, overall = board["groups"], board.get("overall") or {}
    return sorted(groups, key=lambda n: (groups[n], overall.get(n, {}).get("mean_rank", np.inf), n))


EFFORT_FLOOR = 1e-4  # [N m]: below it a policy's feedback is nil (the open loop, spin-only)


def _plots(board: dict, out: Path) -> list[Path]:
    try:
        import matplotlib

        use_file_backend(matplotlib)
        import matplotlib.pyplot as plt
    except ImportError:
        return []
    files = []
    if board.get("aggregates"):
        from swm_gym.experiments.aggregate import profile_figure

        name = profile_figure(board, board["aggregates"], out)
        if name:
            files.append(out / name)
    scen = list(board["scenarios"])
    names = plot_order(board)
    style = styles(names)
    colors = {n: c for n, (c, _) in style.items()}
    groups = board["groups"]
    # 1. error with CI bars, one panel per scenario, policies on the y axis: by group, each
    # group best first from the top, a line between the groups
    ncol = min(3, len(scen))
    nrow = int(np.ceil(len(scen) / ncol))
    fig, axs = plt.subplots(nrow, ncol, figsize=(4.6 * ncol, 0.32 * len(names) * nrow + 1.4),
                            squeeze=False)  # fmt: skip
    ys = {n: len(names) - 1 - i for i, n in enumerate(names)}
    cuts = [ys[b] + 0.5 for a, b in itertools.pairwise(names) if groups[a] != groups[b]]
    for ax, s in zip(axs.ravel(), scen, strict=False):
        pol = board["scenarios"][s]["policies"]
        for n in names:
            m = pol.get(n)
            v = None if m is None else _gm(m, RANK_METRIC)
            if v is None:
                continue
            lo, hi = _gm_ci(m, v)
            y = ys[n]
            ax.errorbar(v, y, xerr=[[v - lo], [hi - v]], fmt=style[n][1], color=style[n][0],
                        capsize=3, ms=5)  # fmt: skip
            if m["failure_rate"] > 0:
                ax.annotate(f"{m['failure_rate']:.0%} fail", (v, y), fontsize=7,
                            xytext=(4, 4), textcoords="offset points")  # fmt: skip
        for c in cuts:
            ax.axhline(c, color="0.4", lw=0.8)
        ax.set_yticks([ys[n] for n in names], names, fontsize=7)
        ax.set_ylim(-0.7, len(names) - 0.3)
        ax.set_xscale("log")
        _log_ticks(ax.xaxis)
        ax.set_title(s, fontsize=9)
        ax.grid(axis="x", alpha=0.3)
    for ax in axs.ravel()[len(scen) :]:
        ax.axis("off")
    order = " / ".join(dict.fromkeys(groups[n] for n in names))
    fig.supxlabel(
        "score [deg]: geometric mean of the steady RMS error, failures scored above (95 % CI)"
        f"; rows: {order}, each best first",
        fontsize=9,
    )
    fig.tight_layout()
    save_figure(fig, out / "error_by_scenario.png")
    plt.close(fig)
    files.append(out / "error_by_scenario.png")
    # 2. error vs feedback effort; a policy without feedback (below EFFORT_FLOOR) at the floor
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    nil = False
    for n in names:
        xs = [_gm(board["scenarios"][s]["policies"].get(n, {}), "rms_feedback_torque_nm")
              for s in scen]  # fmt: skip
        ys_ = [_gm(board["scenarios"][s]["policies"].get(n, {}), RANK_METRIC) for s in scen]
        pts = [(max(x, EFFORT_FLOOR), y) for x, y in zip(xs, ys_, strict=True)
               if x is not None and y is not None]  # fmt: skip
        if pts:
            nil |= any(x <= EFFORT_FLOOR for x, _ in pts)
            ax.scatter([x for x, _ in pts], [y for _, y in pts], color=style[n][0],
                       marker=style[n][1], label=f"{n} ({groups[n]})", s=24)  # fmt: skip
    ax.set_xscale("log")
    ax.set_yscale("log")
    if nil:
        ax.axvline(EFFORT_FLOOR, color="0.6", lw=0.8, ls=":")
    _log_ticks(ax.xaxis)
    _log_ticks(ax.yaxis)
    ax.set_xlabel(
        "RMS feedback torque beyond the feed-forward [N m]"
        + (f" (at {plain_tick(EFFORT_FLOOR)}: none)" if nil else "")
    )
    ax.set_ylabel("score [deg] (geometric mean)")
    ax.set_title("error vs effort (one point per scenario)")
    ax.legend(fontsize=6, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.tight_layout()
    save_figure(fig, out / "error_vs_effort.png")
    plt.close(fig)
    files.append(out / "error_vs_effort.png")
    # 3. tilt trace of episode 0 in the first scenario, small multiples, target and band
    s0 = scen[0]
    traces = (board.get("_traces") or {}).get(s0)
    if not traces:  # a board read back from its JSON keeps no traces
        return files
    band = board["scenarios"][s0]["scenario"]["settle_band_deg"]
    ncol = min(4, len(traces))
    nrow = int(np.ceil(len(traces) / ncol))
    fig, axs = plt.subplots(nrow, ncol, figsize=(3.3 * ncol, 2.4 * nrow), squeeze=False,
                            sharex=True)  # fmt: skip
    ordered = [(n, traces[n]) for n in names if n in traces]
    ordered += [(n, r) for n, r in traces.items() if n not in names]
    for ax, (n, rec) in zip(axs.ravel(), ordered, strict=False):
        t = np.arange(rec.ang.shape[0]) * rec.dt
        a, tg = np.degrees(rec.ang[:, 0, 0]), np.degrees(rec.tgt[:, 0, 0])
        ax.fill_between(t, tg - band, tg + band, color="0.85", label=f"±{band:g}° band")
        ax.plot(t, tg, "k--", lw=0.8, label="target")
        ax.plot(t, a, color=colors.get(n, "C0"), lw=0.8, label="α")
        ax.set_title(n, fontsize=9)
    for ax in axs.ravel()[len(traces) :]:
        ax.axis("off")
    axs[0, 0].legend(fontsize=6)
    for row in axs:
        row[0].set_ylabel("α [deg]")
    fig.supxlabel(f"time [s]; {s0}, episode 0")
    fig.tight_layout()
    save_figure(fig, out / "tilt_traces.png")
    plt.close(fig)
    files.append(out / "tilt_traces.png")
    return files
