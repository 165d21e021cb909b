"""``swm-gym benchmark``: a declared suite of scenarios, every policy on the same seeded
episodes of each (with the clean re-run), and a leaderboard.

Suites are package data (``swm_gym/data/suites/NAME.yaml``: ``name``, ``defaults`` and a list of
``scenarios``, each a :class:`~swm_gym.experiments.scenarios.Scenario`) or a YAML path. The
leaderboard ranks policies within their information group (full state vs orientation-only: a
policy with rates and true angles is not compared with one that sees noisy angles only) by the
penalized RMS error (failures count), per scenario and by mean rank over the suite; every entry
carries its bootstrap 95 % interval and the effort it took (docs/benchmark.md).
"""

from __future__ import annotations

import dataclasses
import fnmatch
import json
import time
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from swm_gym.experiments.harness import evaluate, make_policies, provenance
from swm_gym.experiments.metrics import iqm, iqm_ci_over_runs
from swm_gym.experiments.scenarios import Scenario
from swm_gym.files.atomic import save_figure, write_text
from swm_gym.files.readers import parse_yaml

__all__ = ["load_suite", "run_benchmark", "suite_names", "write_leaderboard"]

RANK_METRIC = "rms_error_penalized_deg"
COLUMNS = (
    "rms_error_penalized_deg",
    "rms_error_deg",
    "clean_rms_error_deg",
    "disturbance_rms_error_deg",
    "failure_rate",
    "rms_feedback_torque_nm",
    "rms_torque_rate_nm",
    "rms_inclination_current_a",
)


def _suite_dir():
    return resources.files("swm_gym").joinpath("data/suites")


def suite_names() -> list[str]:
    """The suites shipped with the package."""
    return sorted(p.name[:-5] for p in _suite_dir().iterdir() if p.name.endswith(".yaml"))


def load_suite(
    name_or_path: str, only: str | list[str] | None = None
) -> tuple[str, list[Scenario]]:
    """(suite name, scenarios) of a shipped suite or a YAML path; ValueError naming the
    problem (unknown suite, key or scenario option). ``only``: a comma list of scenario names
    or shell-style patterns (``physical_*``) that selects some of them."""
    p = Path(name_or_path)
    if p.suffix:
        if not p.is_file():
            raise ValueError(f"suite: no such file {name_or_path!r}")
        text, where = p.read_text(), str(p)
    else:
        res = _suite_dir().joinpath(f"{name_or_path}.yaml")
        if not res.is_file():
            raise ValueError(f"suite: {name_or_path!r} not found; known: {suite_names()}")
        text, where = res.read_text(), f"suite {name_or_path}"
    data = parse_yaml(text, where) or {}
    if not isinstance(data, dict) or set(data) - {"name", "defaults", "scenarios"}:
        raise ValueError(f"{where}: keys must be name, defaults, scenarios")
    defaults = data.get("defaults") or {}
    entries = data.get("scenarios") or []
    if not entries:
        raise ValueError(f"{where}: no scenarios")
    out = []
    for i, entry in enumerate(entries):
        if not isinstance(entry, dict) or "name" not in entry:
            raise ValueError(f"{where}: scenario {i} must be a mapping with a name")
        try:
            out.append(Scenario(**{**defaults, **entry}))
        except (TypeError, ValueError) as e:
            raise ValueError(f"{where}: scenario {entry['name']!r}: {e}") from None
    names = [s.name for s in out]
    if len(set(names)) != len(names):
        raise ValueError(f"{where}: duplicate scenario names")
    if only is not None:
        if isinstance(only, list | tuple) and all(isinstance(x, str) for x in only):
            only = ",".join(only)  # a YAML list (a sweep's validation.only) as a comma list
        if not isinstance(only, str):
            raise ValueError(f"--scenarios: a comma list or a list of names, got {only!r}")
        pats = [x.strip() for x in only.split(",") if x.strip()]
        for pat in pats:
            if not any(fnmatch.fnmatchcase(n, pat) for n in names):
                raise ValueError(f"--scenarios: {pat!r} matches no scenario of {where}: {names}")
        out = [s for s in out if any(fnmatch.fnmatchcase(s.name, pat) for pat in pats)]
    return str(data.get("name", Path(name_or_path).stem)), out


def _group(policy: Any) -> str:
    mode = (getattr(policy, "env_overrides", None) or {}).get("observation_mode", "full")
    return "orientation-only" if mode == "orientation" else "full state"


def run_benchmark(
    policies: str | list[str],
    suite: str,
    episodes: int,
    seed: int,
    trust_pickle: bool = False,
    clean: bool = True,
    only: str | None = None,
) -> dict:
    """Every policy on every scenario of ``suite`` (episode i of a scenario: seed + i), with
    the clean re-run; returns the leaderboard dict (``write_leaderboard`` writes it).
    ``only`` selects scenarios (see :func:`load_suite`)."""
    suite_name, scenarios = load_suite(suite, only)
    t0 = time.perf_counter()
    board: dict[str, Any] = {
        "suite": suite_name,
        "episodes": episodes,
        "seed": seed,
        "rank_metric": RANK_METRIC,
        **provenance(),
        "groups": {},
        "scenarios": {},
        "_traces": {},
    }
    for k, sc in enumerate(scenarios):
        pols = make_policies(policies, sc, trust_pickle=trust_pickle)
        try:
            res = evaluate(pols, sc, episodes, seed, clean=clean)
        except KeyboardInterrupt:  # drop the running scenario, keep the finished ones
            board["partial"] = (
                f"interrupted during scenario {sc.name!r}: {k} of {len(scenarios)} scenarios "
                "finished; the others are not in this leaderboard"
            )
            break
        for p in pols:
            board["groups"][p.name] = _group(p)
        board["scenarios"][sc.name] = {
            "scenario": dataclasses.asdict(sc),
            "policies": {
                n: {k: m.get(k) for k in (*COLUMNS, *(f"{c}_ci95" for c in COLUMNS))}
                | {"episodes": m["episodes"]}
                for n, m in res["policies"].items()
            },
            "paired": res["paired"],
        }
        board["_traces"][sc.name] = res["_traces"]
        _merge_seed_groups(board, sc.name, pols)
    _rank(board)
    board["wall_time_s"] = time.perf_counter() - t0
    return board


def _merge_seed_groups(board: dict, scenario: str, pols: list) -> None:
    """Replace the runs of each seed group (``seeds:NAME=DIR``) by one entry NAME over seeds
    x episodes: every column's mean with a two-level bootstrap interval (seeds, then
    episodes), and the IQM of the penalized error with its interval. The runs' own
    summaries stay under ``seed_runs``."""
    groups: dict[str, list[str]] = {}
    for p in pols:
        if getattr(p, "seed_group", None):
            groups.setdefault(p.seed_group, []).append(p.name)
    sc = board["scenarios"][scenario]
    for label, members in groups.items():
        runs = {n: sc["policies"].pop(n) for n in members}
        entry: dict[str, Any] = {"seeds": len(members)}
        for c in COLUMNS:
            key = "failed" if c == "failure_rate" else c  # per episode: failed or not
            per_run = [[_num(e.get(key)) for e in r["episodes"]] for r in runs.values()]
            vals = [v for r in per_run for v in r if v is not None]
            entry[c] = float(np.mean(vals)) if vals else None
            entry[f"{c}_ci95"] = iqm_ci_over_runs(per_run, trim=0.0) if vals else None
        pen = [[e.get(RANK_METRIC) for e in r["episodes"]] for r in runs.values()]
        entry[f"{RANK_METRIC}_iqm"] = iqm(pen)
        entry[f"{RANK_METRIC}_iqm_ci95"] = iqm_ci_over_runs(pen)
        entry["episodes"] = [e for r in runs.values() for e in r["episodes"]]
        sc["policies"][label] = entry
        sc.setdefault("seed_runs", {})[label] = runs
        traces = board["_traces"][scenario]
        first = traces.get(members[0])
        for n in members:
            traces.pop(n, None)
        if first is not None:
            traces[label] = first
        group = board["groups"][members[0]]
        for n in members:
            board["groups"].pop(n, None)
        board["groups"][label] = group


def _num(v: Any) -> float | None:
    return None if v is None else float(v)


def _rank(board: dict) -> None:
    """Ranks per scenario within each information group (1 = lowest penalized error), and the
    mean rank over the suite."""
    groups = board["groups"]
    ranks: dict[str, list[int]] = {n: [] for n in groups}
    for sc in board["scenarios"].values():
        for g in sorted(set(groups.values())):
            names = [n for n in sc["policies"] if groups[n] == g]
            order = sorted(names, key=lambda n: sc["policies"][n][RANK_METRIC])
            for r, n in enumerate(order, 1):
                sc["policies"][n]["rank"] = r
                ranks[n].append(r)
    board["overall"] = {
        n: {"group": groups[n], "mean_rank": float(np.mean(r)), "scenarios": len(r)}
        for n, r in ranks.items()
    }


def write_leaderboard(board: dict, out: Path) -> list[Path]:
    """``leaderboard.json``, ``leaderboard.md`` and (with matplotlib) the plots."""
    out.mkdir(parents=True, exist_ok=True)
    clean = {k: v for k, v in board.items() if not k.startswith("_")}
    write_text(out / "leaderboard.json", json.dumps(clean, indent=1))
    groups = board["groups"]
    L = [f"**PARTIAL**: {board['partial']}.", ""] if board.get("partial") else []
    L += [
        f"# Leaderboard: suite {board['suite']}, {board['episodes']} episodes per scenario "
        f"(seeds {board['seed']}..{board['seed'] + board['episodes'] - 1}), "
        f"{board.get('wall_time_s', 0):.0f} s",
        "",
        "Ranked within each information group by the penalized RMS error [deg] (a failed "
        "episode scores the workspace bound), mean over episodes with its bootstrap 95 % "
        "interval (a seed group: over seeds x episodes, a two-level bootstrap over seeds "
        "then episodes, with the IQM). clean: the same episodes without the disturbance; "
        "dist.: the error the disturbance adds, sqrt(e^2 - clean^2); effort: RMS feedback "
        "torque beyond the feed-forward and its rate per period [N m].",
        "",
    ]
    for g in sorted(set(groups.values())):
        names = sorted(
            (n for n in groups if groups[n] == g), key=lambda n: board["overall"][n]["mean_rank"]
        )
        L += [f"## {g}", "", "| policy | mean rank |", "|---|---|"]
        L += [f"| {n} | {board['overall'][n]['mean_rank']:.2f} |" for n in names]
        L.append("")
        for scn, sc in board["scenarios"].items():
            L += [
                f"### {g}: {scn}",
                "",
                "| rank | policy | error [deg] | clean | dist. | failures | fb torque | "
                "torque rate |",
                "|---|---|---|---|---|---|---|---|",
            ]
            rows = sorted(
                (n for n in sc["policies"] if groups[n] == g),
                key=lambda n: sc["policies"][n]["rank"],
            )
            for n in rows:
                m = sc["policies"][n]
                ci = m.get(f"{RANK_METRIC}_ci95") or [m[RANK_METRIC]] * 2
                label = n
                if "seeds" in m:  # a seed group: over seeds x episodes, and its IQM
                    q, qci = m[f"{RANK_METRIC}_iqm"], m[f"{RANK_METRIC}_iqm_ci95"]
                    label = f"{n} ({m['seeds']} seeds; IQM {q:.4g} [{qci[0]:.3g}, {qci[1]:.3g}])"
                L.append(
                    f"| {m['rank']} | {label} | {m[RANK_METRIC]:.4g} [{ci[0]:.3g}, {ci[1]:.3g}] | "
                    f"{_f(m.get('clean_rms_error_deg'))} | "
                    f"{_f(m.get('disturbance_rms_error_deg'))} | {m['failure_rate']:.2f} | "
                    f"{_f(m.get('rms_feedback_torque_nm'))} | {_f(m.get('rms_torque_rate_nm'))} |"
                )
            L.append("")
    write_text(out / "leaderboard.md", "\n".join(L) + "\n")
    return [out / "leaderboard.json", out / "leaderboard.md", *_plots(board, out)]


def _f(v: float | None) -> str:
    return "–" if v is None else f"{v:.3g}"


def _plots(board: dict, out: Path) -> list[Path]:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return []
    files = []
    scen = list(board["scenarios"])
    names = list(board["groups"])
    colors = {n: plt.cm.tab10(i % 10) for i, n in enumerate(names)}
    # 1. error with CI bars, one panel per scenario, policies on the y axis
    ncol = min(3, len(scen))
    nrow = int(np.ceil(len(scen) / ncol))
    fig, axs = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 0.35 * len(names) * nrow + 1.2),
                            squeeze=False)  # fmt: skip
    for ax, s in zip(axs.ravel(), scen, strict=False):
        pol = board["scenarios"][s]["policies"]
        for y, n in enumerate(names):
            m = pol[n]
            v = m[RANK_METRIC]
            lo, hi = m.get(f"{RANK_METRIC}_ci95") or (v, v)
            ax.errorbar(v, y, xerr=[[v - lo], [hi - v]], fmt="o", color=colors[n], capsize=3)
            if m["failure_rate"] > 0:
                ax.annotate(f"{m['failure_rate']:.0%} fail", (v, y), fontsize=7,
                            xytext=(4, 4), textcoords="offset points")  # fmt: skip
        ax.set_yticks(range(len(names)), names, fontsize=7)
        ax.set_xscale("log")
        ax.set_title(s, fontsize=9)
        ax.grid(axis="x", alpha=0.3)
    for ax in axs.ravel()[len(scen) :]:
        ax.axis("off")
    fig.supxlabel("penalized RMS error [deg] (95 % CI)")
    fig.tight_layout()
    save_figure(fig, out / "error_by_scenario.png")
    plt.close(fig)
    files.append(out / "error_by_scenario.png")
    # 2. error vs feedback effort
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for n in names:
        xs = [board["scenarios"][s]["policies"][n]["rms_feedback_torque_nm"] for s in scen]
        ys = [board["scenarios"][s]["policies"][n][RANK_METRIC] for s in scen]
        pts = [(x, y) for x, y in zip(xs, ys, strict=True) if x is not None and x > 0]
        if pts:
            ax.scatter([x for x, _ in pts], [y for _, y in pts], color=colors[n], label=n, s=18)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("RMS feedback torque beyond the feed-forward [N m]")
    ax.set_ylabel("penalized RMS error [deg]")
    ax.set_title("error vs effort (one point per scenario)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out / "error_vs_effort.png")
    plt.close(fig)
    files.append(out / "error_vs_effort.png")
    # 3. tilt trace of episode 0 in the first scenario, small multiples, target and band
    s0 = scen[0]
    traces = board["_traces"][s0]
    band = board["scenarios"][s0]["scenario"]["settle_band_deg"]
    ncol = min(4, len(traces))
    nrow = int(np.ceil(len(traces) / ncol))
    fig, axs = plt.subplots(nrow, ncol, figsize=(3.3 * ncol, 2.4 * nrow), squeeze=False,
                            sharex=True)  # fmt: skip
    for ax, (n, rec) in zip(axs.ravel(), traces.items(), strict=False):
        t = np.arange(rec.ang.shape[0]) * rec.dt
        a, tg = np.degrees(rec.ang[:, 0, 0]), np.degrees(rec.tgt[:, 0, 0])
        ax.fill_between(t, tg - band, tg + band, color="0.85", label=f"±{band:g}° band")
        ax.plot(t, tg, "k--", lw=0.8, label="target")
        ax.plot(t, a, color=colors.get(n, "C0"), lw=0.8, label="α")
        ax.set_title(n, fontsize=9)
    for ax in axs.ravel()[len(traces) :]:
        ax.axis("off")
    axs[0, 0].legend(fontsize=6)
    fig.supxlabel("time [s]")
    fig.supylabel(f"α [deg], {s0}, episode 0")
    fig.tight_layout()
    save_figure(fig, out / "tilt_traces.png")
    plt.close(fig)
    files.append(out / "tilt_traces.png")
    return files
