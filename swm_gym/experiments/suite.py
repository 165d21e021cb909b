"""``swm-gym benchmark``: a declared suite of scenarios, every policy on the same seeded
episodes of each (with the clean re-run), and a leaderboard.

Suites are package data (``swm_gym/data/suites/NAME.yaml``: ``name``, ``defaults`` and a list of
``scenarios``, each a :class:`~swm_gym.experiments.scenarios.Scenario`) or a YAML path. The
leaderboard ranks policies within their information group (full state vs orientation-only: a
policy with rates is not compared with one that sees angles only) by the episode score (the
steady RMS error, a failure scoring above any survival: experiments.stats), per scenario and by
mean rank over the suite. Ranks come from paired comparisons on the shared episodes: rank = 1 +
the number of policies significantly better, so policies whose paired interval contains a ratio
of 1 tie. Every entry carries the geometric mean of its score with its 95 % interval, its
failure rate beside its survivors' error, and the effort it took (docs/benchmark.md).
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numpy as np

from swm_gym.experiments.aggregate import aggregates, reference
from swm_gym.experiments.harness import evaluate, make_policies, provenance
from swm_gym.experiments.holds import holds_verdicts
from swm_gym.experiments.leaderboard import write_leaderboard
from swm_gym.experiments.margins import margins as measure_margins
from swm_gym.experiments.metrics import iqm, iqm_ci_over_runs
from swm_gym.experiments.parallel import default_workers
from swm_gym.experiments.progress import Progress
from swm_gym.experiments.stats import FLOOR, RANK_METRIC, entry_scores, gmean_ci, rank_with_ties
from swm_gym.experiments.suite_file import load_suite, suite_names, suite_run
from swm_gym.experiments.suite_run import partial_note, run_parallel, specs_of

__all__ = ["load_suite", "rerank", "run_benchmark", "suite_names", "write_leaderboard"]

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
# each column's statistics in an entry (failure_rate: the fraction alone)
STATS = ("", "_gmean", "_gmean_ci95", "_deterministic")


def _group(policy: Any) -> str:
    mode = (getattr(policy, "env_overrides", None) or {}).get("observation_mode", "full")
    return "orientation-only" if mode == "orientation" else "full state"


def run_benchmark(
    policies: str | list[str],
    suite: str,
    episodes: int | None = None,
    seed: int | None = None,
    trust_pickle: bool = False,
    clean: bool = True,
    only: str | None = None,
    margins: bool = False,
    margin_episodes: int = 8,
    workers: int | None = 1,
    address: str | None = None,
) -> dict:
    """Every policy on every scenario of ``suite`` (episode i of a scenario: seed + i), with
    the clean re-run; returns the leaderboard dict (``write_leaderboard`` writes it).
    ``episodes`` and ``seed`` default to the suite's declared run (experiments.suite_file);
    ``only`` selects scenarios (see :func:`load_suite`). A suite with ``holds_rms_deg`` gets
    the holds verdicts (experiments.holds); ``margins``: each policy's gain and delay margins
    on the suite's ``margins_scenario`` (experiments.margins; ``margin_episodes`` episodes
    from the suite's seed), after the scenarios. ``workers``: local processes running one
    policy on one scenario each (experiments.parallel; 1: serial in this process, None: every
    CPU), ``address``: a Ray cluster's (or "local"); the results equal the serial run's."""
    suite_name, scenarios = load_suite(suite, only)
    run = suite_run(suite)
    if margins and run.margins_scenario is None:
        raise ValueError(f"--margins: suite {suite_name!r} declares no margins_scenario")
    episodes = run.episodes if episodes is None else episodes
    seed = run.seed if seed is None else seed
    t0 = time.perf_counter()
    board: dict[str, Any] = {
        "suite": suite_name,
        "episodes": episodes,
        "seed": seed,
        "holds_rms_deg": run.holds_rms_deg,
        "rank_metric": RANK_METRIC,
        **provenance(),
        "groups": {},
        "scenarios": {},
        "_traces": {},
    }
    specs = specs_of(policies)
    if workers is None:
        workers = default_workers(len(scenarios) * len(specs))
    if (workers > 1 or address is not None) and not any(callable(x) for x in specs):
        run_parallel(board, scenarios, specs, episodes, seed, clean, trust_pickle, _store, _drop,
                     workers, address)  # fmt: skip
    else:
        _run_serial(board, scenarios, specs, episodes, seed, clean, trust_pickle)
    partial_note(board, scenarios, len(board["scenarios"]), None)  # between two scenarios
    if margins and not board.get("partial"):
        (nominal,) = load_suite(suite, run.margins_scenario)[1]
        try:
            board["margins"] = measure_margins(
                policies, nominal, margin_episodes, seed, run.holds_rms_deg or 0.5, trust_pickle
            )
        except KeyboardInterrupt:
            board["partial"] = "interrupted while measuring the margins: no margins"
    _rank(board)
    _holds(board)
    _aggregate(board)
    board["wall_time_s"] = time.perf_counter() - t0
    return board


def _run_serial(board, scenarios, specs, episodes, seed, clean, trust) -> None:
    """Scenario by scenario in this process (every policy of a scenario in one evaluate)."""
    try:
        with Progress("benchmark", len(scenarios), "scenario") as prog:
            for k, sc in enumerate(scenarios):
                try:  # an interrupt anywhere in a scenario drops it, keeps the finished ones
                    pols = make_policies(specs, sc, trust_pickle=trust)
                    res = evaluate(pols, sc, episodes, seed, clean=clean)
                    _store(board, sc, pols, res)
                except KeyboardInterrupt:
                    _drop(board, sc.name)
                    partial_note(board, scenarios, k, sc.name)
                    return
                try:
                    prog.advance(f"scenario {k + 1}/{len(scenarios)} {sc.name!r} done")
                except KeyboardInterrupt:
                    partial_note(board, scenarios, k + 1, None)
                    return
    except KeyboardInterrupt:  # between two scenarios: the finished ones are whole (the
        pass  # caller marks the board partial)


def _drop(board: dict, name: str) -> None:
    """Remove a scenario that did not finish, and the policies only it had named."""
    for part in ("scenarios", "_traces"):
        board[part].pop(name, None)
    named = {p for sc in board["scenarios"].values() for p in sc["policies"]}
    for part in ("groups", "trained_on"):
        if part in board:
            board[part] = {p: v for p, v in board[part].items() if p in named}


def _store(board: dict, sc: Any, pols: list, res: dict) -> None:
    """One finished scenario's results into the board (groups, scenario, traces, seeds)."""
    for p in pols:
        board["groups"][p.name] = _group(p)
        trained_on = getattr(p, "trained_on", None)  # an agent: its training env id
        if trained_on:
            board.setdefault("trained_on", {})[p.name] = trained_on
    board["scenarios"][sc.name] = {
        "scenario": dataclasses.asdict(sc),
        "policies": {
            n: {c + x: m.get(c + x) for c in COLUMNS for x in STATS if c + x in m}
            | {"episodes": m["episodes"]}
            for n, m in res["policies"].items()
        },
        "paired": res["paired"],
    }
    board["_traces"][sc.name] = res["_traces"]
    _merge_seed_groups(board, sc.name, pols)


def rerank(board: dict) -> dict:
    """A board read back from its ``leaderboard.json`` ranked and aggregated again with this
    version's statistics (the per-episode values are all it needs; the traces for the
    plots are not kept in the JSON). In place; returns it."""
    for sc in board["scenarios"].values():
        for m in sc["policies"].values():
            m.pop("rank", None)
            m.pop("tied", None)
    board.pop("references", None)
    _rank(board)
    _holds(board)
    _aggregate(board)
    return board


def merge_boards(boards: list[dict]) -> dict:
    """One board of several of the same suite, episodes and seed (the same episodes: agents
    and controllers run apart, or a suite's scenarios split over processes), merged cell by
    cell (scenario x policy), to be ranked as one (:func:`rerank`). The scenarios keep the
    order of their first appearance. ValueError where they differ in those, where a cell comes
    twice, or where the merged board lacks a policy in a scenario (it must be whole)."""
    first = boards[0]
    out = {**first, "scenarios": {}, "groups": {}}
    out.pop("partial", None)
    for b in boards[1:]:
        for k in ("suite", "episodes", "seed"):
            if b.get(k) != first.get(k):
                raise ValueError(f"leaderboards differ in {k}: {b.get(k)!r} vs {first.get(k)!r}")
    for b in boards:
        out["groups"].update(b.get("groups") or {})
        for name, sc in b["scenarios"].items():
            merged = out["scenarios"].setdefault(
                name, {**sc, "policies": {}, "paired": {}, "seed_runs": {}}
            )
            twice = set(merged["policies"]) & set(sc["policies"])
            if twice:
                raise ValueError(
                    f"policies in more than one leaderboard: {sorted(twice)} (scenario {name!r})"
                )
            merged["policies"].update(sc["policies"])
            merged["seed_runs"].update(sc.get("seed_runs") or {})
    for name, merged in out["scenarios"].items():
        if not merged["seed_runs"]:
            del merged["seed_runs"]
        missing = sorted(set(out["groups"]) - set(merged["policies"]))
        if missing:
            raise ValueError(f"leaderboards differ in their scenarios: {missing} not in {name!r}")
    if all(b.get("wall_time_s") is not None for b in boards):
        out["wall_time_s"] = sum(float(b["wall_time_s"]) for b in boards)
    return out


def _holds(board: dict) -> None:
    bound = board.get("holds_rms_deg")
    if bound is not None:
        board["holds"] = holds_verdicts(board, bound)


def _aggregate(board: dict) -> None:
    """rliable's aggregates across scenarios (experiments.aggregate), where the stats extra
    is installed and the group's references ran; else a note saying why not."""
    try:
        board["aggregates"] = aggregates(board)
    except ImportError:
        board["aggregates"] = {}
        board["aggregates_note"] = "install the stats extra (rliable) for the aggregates"


def _gmean_ci_over_runs(per_run: list[list]) -> list[float] | None:
    """The two-level bootstrap interval (seeds, then episodes) of the geometric mean over
    seeds x episodes: the mean's on the logs, back on the scale."""
    logs = [[math.log(max(v, FLOOR)) for v in r if v is not None] for r in per_run]
    ci = iqm_ci_over_runs(logs, trim=0.0)
    return None if ci is None else [math.exp(ci[0]), math.exp(ci[1])]


def _merge_seed_groups(board: dict, scenario: str, pols: list) -> None:
    """Replace the runs of each seed group (``seeds:NAME=DIR``) by one entry NAME over seeds
    x episodes: every column's mean with a two-level bootstrap interval (seeds, then
    episodes: ``*_ci95``), the geometric mean over seeds x episodes with its own two-level
    interval (``*_gmean_ci95``), and the IQM of the score
    with its interval. Its per-episode scores (for the paired ranks) are the geometric means
    over the seeds of each episode. The runs' own summaries stay under ``seed_runs``."""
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
            pooled = gmean_ci(vals) if vals and c != "failure_rate" else None
            if pooled is not None:
                entry[f"{c}_gmean"] = pooled["gmean"]
                entry[f"{c}_gmean_ci95"] = _gmean_ci_over_runs(per_run)
        pen = [[e.get(RANK_METRIC) for e in r["episodes"]] for r in runs.values()]
        entry[f"{RANK_METRIC}_iqm"] = iqm(pen)
        entry[f"{RANK_METRIC}_iqm_ci95"] = iqm_ci_over_runs(pen)
        entry["episode_scores"] = [
            float(np.exp(np.mean(np.log(np.maximum(col, 1e-12))))) for col in zip(*pen, strict=True)
        ]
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
        trained = board.get("trained_on", {})
        if members[0] in trained:
            on = trained[members[0]]
            for n in members:
                trained.pop(n, None)
            trained[label] = on


def _num(v: Any) -> float | None:
    return None if v is None else float(v)


def _rank(board: dict) -> None:
    """Ranks per scenario within each information group from paired comparisons on the
    shared episodes (experiments.stats.rank_with_ties: tied policies share a rank; ``tied``
    says so), and the mean rank over the suite."""
    groups = board["groups"]
    ranks: dict[str, list[int]] = {n: [] for n in groups}
    for sc in board["scenarios"].values():
        for g in sorted(set(groups.values())):
            names = [n for n in sc["policies"] if groups[n] == g]
            got = rank_with_ties({n: entry_scores(sc["policies"][n]) for n in names})
            for n in names:
                r = got[n]
                sc["policies"][n]["rank"] = r
                sc["policies"][n]["tied"] = sum(v == r for v in got.values()) > 1
                ranks[n].append(r)
    # each group's reference for the paired "vs ref." ratios and the aggregates: a declared
    # rule over the whole suite, never per scenario (experiments.aggregate.reference)
    refs = {g: reference(board, g) for g in sorted(set(groups.values()))}
    board["references"] = {g: name for g, name in refs.items() if name is not None}
    board["overall"] = {
        n: {"group": groups[n], "mean_rank": float(np.mean(r)), "scenarios": len(r)}
        for n, r in ranks.items()
    }
