"""Aggregates across the scenarios of a leaderboard, the way rliable does them (Agarwal et al.,
"Deep RL at the edge of the statistical precipice", NeurIPS 2021), with the ``rliable`` package.

Per scenario, every policy's episode scores (``rms_error_penalized_deg``: the steady RMS error,
a failure scoring above any survival) are **normalized** against two references run on the
same episodes: the open loop (:data:`LOWER`, 0) and the group's reference classical controller
(±1):

    n_i = log(g_lower / x_i) / |log(g_lower / g_ref)|,

with g the references' geometric means over the scenario's episodes (a log scale: errors span
decades). Higher is better; the reference scores 1 where it beats the open loop, -1 where it
does not. The reference is fixed by a declared rule, one per information group and leaderboard,
never chosen per scenario (:func:`reference`): the classical controller (no agent, not the open
loop) of the group with the best score over the whole suite (stats.scenario_score, the
geometric mean over scenarios).

Across scenarios, with a stratified bootstrap (episodes resampled within each scenario; rliable
``get_interval_estimates``, 2000 resamples, seeded): the IQM and the mean of the normalized
scores, and the geometric mean over scenarios and episodes of the paired ratio score /
reference score on the same episode (``ratio``; below 1 better; its interval resamples the
episodes' paired ratios). Per policy, the probability of improvement over the group's
reference (rliable: the chance that a random episode of the policy scores better than one of
the reference, averaged over scenarios), and performance profiles (the fraction of episodes
with a normalized score above tau) as a figure. Needs the ``stats`` extra
(``pip install swm-gym[stats]``).
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Any

import numpy as np

from swm_gym.experiments.stats import entry_scores
from swm_gym.files.atomic import use_file_backend

__all__ = ["LOWER", "aggregates", "normalized_scores", "profile_figure", "reference"]

LOWER = "ol"
REPS = 2000
FLOOR = 1e-12


@contextlib.contextmanager
def _global_seed(seed: int):
    state = np.random.get_state()  # noqa: NPY002
    np.random.seed(seed)  # noqa: NPY002
    try:
        yield
    finally:
        np.random.set_state(state)  # noqa: NPY002


def _scores(entry: dict) -> np.ndarray:
    return np.maximum(np.asarray(entry_scores(entry), dtype=float), FLOOR)


def _gmean(x: np.ndarray) -> float:
    return float(np.exp(np.mean(np.log(x))))


def reference(board: dict, group: str) -> str | None:
    """The group's reference by the declared rule (module doc): among its classical
    controllers that ran every scenario (agents, named in ``board["trained_on"]``, and the
    open loop excluded), the one with the lowest stats.scenario_score. None if there is
    none."""
    from swm_gym.experiments.stats import scenario_score

    agents = set(board.get("trained_on") or {})
    best, best_score = None, np.inf
    for n, g in sorted(board["groups"].items()):
        if g != group or n in agents or n == LOWER:
            continue
        if not all(n in sc["policies"] for sc in board["scenarios"].values()):
            continue
        score = scenario_score(
            {s: entry_scores(sc["policies"][n]) for s, sc in board["scenarios"].items()}
        )
        if score is not None and score < best_score:
            best, best_score = n, score
    return best


def normalized_scores(board: dict, group: str) -> tuple[dict[str, np.ndarray], list[str]]:
    """({policy: (episodes, scenarios) normalized scores}, scenarios) of the group's policies,
    over the scenarios where both references ran (ValueError if none did)."""
    ref = board.get("references", {}).get(group) or reference(board, group)
    if ref is None:
        raise ValueError(f"aggregates of {group!r}: no classical reference in the group")
    names = [n for n, g in board["groups"].items() if g == group]
    scen = [
        s
        for s, sc in board["scenarios"].items()
        if all(n in sc["policies"] for n in (LOWER, ref, *names))
    ]
    if not scen:
        raise ValueError(
            f"aggregates of {group!r}: no scenario ran both references ({LOWER!r}, {ref!r})"
        )
    out = {}
    for n in names:
        cols = []
        for s in scen:
            pol = board["scenarios"][s]["policies"]
            lo, best = _gmean(_scores(pol[LOWER])), _gmean(_scores(pol[ref]))
            span = abs(np.log(lo / best))
            if abs(span) < 1e-12:  # the references tie: no scale in this scenario
                span = np.nan
            cols.append(np.log(lo / _scores(pol[n])) / span)
        out[n] = np.stack(cols, axis=1)
    return out, scen


def _ratios(board: dict, ref: str, names: list[str], scen: list[str]) -> dict[str, np.ndarray]:
    out = {}
    for n in names:
        cols = []
        for s in scen:
            pol = board["scenarios"][s]["policies"]
            cols.append(np.log(_scores(pol[n])) - np.log(_scores(pol[ref])))
        out[n] = np.stack(cols, axis=1)  # paired log ratios, (episodes, scenarios)
    return out


def aggregates(board: dict, seed: int = 0) -> dict[str, Any]:
    """Per information group with both references present: ``{"reference", "lower",
    "scenarios", "policies": {name: {"iqm", "iqm_ci95", "mean", "mean_ci95", "ratio",
    "ratio_ci95", "p_improvement"}}}`` (module doc); ``{}`` for a group without them."""
    from rliable import library as rly
    from rliable import metrics

    out: dict[str, Any] = {}
    for group in sorted(set(board["groups"].values())):
        ref = board.setdefault("references", {}).get(group) or reference(board, group)
        if ref is None:
            continue
        board["references"][group] = ref
        try:
            norm, scen = normalized_scores(board, group)
        except ValueError:
            continue
        keep = [
            s
            for j, s in enumerate(scen)
            if all(np.all(np.isfinite(v[:, j])) for v in norm.values())
        ]
        idx = [scen.index(s) for s in keep]
        norm = {n: v[:, idx] for n, v in norm.items()}
        if not keep:
            continue
        logr = _ratios(board, ref, list(norm), keep)

        def agg(x):
            return np.array([metrics.aggregate_iqm(x), metrics.aggregate_mean(x)])

        # rliable's stratified bootstrap draws its indices from numpy's global generator:
        # seeded here (the same intervals every run) and put back as it was afterwards
        with _global_seed(seed):
            pe, ci = rly.get_interval_estimates(norm, agg, reps=REPS)
        with _global_seed(seed):
            pr, cr = rly.get_interval_estimates(
                logr, lambda x: np.array([np.exp(np.mean(np.mean(x, axis=0)))]), reps=REPS
            )
        pols = {}
        for n in norm:
            pols[n] = {
                "iqm": float(pe[n][0]),
                "iqm_ci95": [float(ci[n][0, 0]), float(ci[n][1, 0])],
                "mean": float(pe[n][1]),
                "mean_ci95": [float(ci[n][0, 1]), float(ci[n][1, 1])],
                "ratio": float(pr[n][0]),
                "ratio_ci95": [float(cr[n][0, 0]), float(cr[n][1, 0])],
                "p_improvement": None
                if n == ref
                else float(metrics.probability_of_improvement(norm[n], norm[ref])),
            }
        out[group] = {"reference": ref, "lower": LOWER, "scenarios": keep, "policies": pols}
    return out


PROFILE_REPS = 200  # bootstrap resamples of the performance profiles' 95 % bands


def profile_figure(board: dict, agg: dict, out: Path) -> str | None:
    """``performance_profiles.png``: per group, the fraction of episodes whose normalized score
    exceeds tau, over tau, with its 95 % bootstrap band (rliable ``create_performance_profile``);
    the file name, or None."""
    import matplotlib

    use_file_backend(matplotlib)
    import matplotlib.pyplot as plt
    from rliable import library as rly

    from swm_gym.files.atomic import save_figure

    groups = [g for g in agg if agg[g]["policies"]]
    if not groups:
        return None
    fig, axs = plt.subplots(1, len(groups), figsize=(6.2 * len(groups), 4.2), squeeze=False)
    taus = np.linspace(-0.5, 2.0, 101)
    for ax, g in zip(axs[0], groups, strict=True):
        norm, scen = normalized_scores(board, g)
        idx = [scen.index(s) for s in agg[g]["scenarios"]]
        norm = {n: v[:, idx] for n, v in norm.items()}
        # the band: rliable's bootstrap interval (PROFILE_REPS resamples; its default 2000 took
        # 28 s of make compare's figures for a band this plot does not need that finely)
        prof, ci = rly.create_performance_profile(norm, taus, reps=PROFILE_REPS)
        order = sorted(norm, key=lambda n: -agg[g]["policies"][n]["iqm"])
        for k, n in enumerate(order):
            style = "-" if k < 10 else "--"
            color = plt.cm.tab10(k % 10)
            ax.plot(taus, prof[n], style, color=color, lw=1.4, label=n)
            ax.fill_between(taus, ci[n][0], ci[n][1], color=color, alpha=0.12, lw=0)
        ax.axvline(0.0, color="0.6", lw=0.8)
        ax.axvline(1.0, color="0.6", lw=0.8)
        ax.set_xlabel(f"normalized score tau (0: {LOWER}, 1: {agg[g]['reference']})")
        ax.set_ylabel("fraction of episodes with score > tau")
        ax.set_title(f"{g}: performance profiles over {len(idx)} scenarios", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    save_figure(fig, out / "performance_profiles.png")
    plt.close(fig)
    return "performance_profiles.png"
