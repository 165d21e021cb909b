"""The statistics of a comparison: what a number over episodes is, its interval, when two
policies tie, and a score in which failing is always worse than surviving.

Errors and efforts are positive and skewed (one near-unstable episode at 1.8 deg beside a
0.08 deg median), so a percentile bootstrap of the mean undercovers at our sample sizes
(measured: 74-81 % for a nominal 95 % at n = 8-16 on data shaped like the mismatch scenarios;
docs/evaluation.md, "Statistics"). The statistic here is the **geometric mean** over episodes,
with the t interval of the mean of the log values (exact for lognormal data, and within a
point of nominal for near-normal positive data: tests/test_stats.py measures both at n = 8
and 16 on 4,000 replicates each).

- :func:`gmean_ci`: the geometric mean and its 95 % interval; a scenario whose episodes all
  give the same value is marked ``deterministic`` (no interval: repeating it says nothing);
- :func:`paired_ratio`: two policies on the same episodes: the geometric mean of the
  per-episode ratios a / b with the paired t interval on log ratios; they **tie** when the
  interval contains 1, or the ratio is within :data:`TIE_RTOL` (0.1 %) of 1;
- :func:`rank_with_ties`: rank = 1 + the number of policies significantly better (so tied
  policies share a rank, and ranks skip after a tie);
- :func:`episode_score`: the survivors' steady RMS error, and :data:`FAIL_FACTOR` x the
  workspace bound for a failed episode, above any error a surviving episode can have
  (|alpha|, |beta|, |alpha_d|, |beta_d| < W, so e < 2 sqrt(2) W);
- :func:`scenario_score` and :func:`validation_key`: one number over scenarios of different
  scales (normalized per scenario, nothing trimmed) and the order that puts failing behind
  not failing (the sweep's validation).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = [
    "FAIL_FACTOR",
    "LEVEL",
    "RANK_METRIC",
    "TIE_RTOL",
    "entry_scores",
    "episode_score",
    "fail_score",
    "gmean_ci",
    "paired_ratio",
    "rank_with_ties",
    "scenario_score",
    "stratified_ratio",
    "validation_key",
]

LEVEL = 0.95
# the per-episode score that ranks (metrics: the steady RMS error, a failure scored above)
RANK_METRIC = "rms_error_penalized_deg"
# two policies whose paired ratio is within this of 1 tie whatever its interval: a 0.1 %
# difference in RMS error is below anything a comparison should rank on (two controllers equal
# but for rounding differ consistently in the 6th digit, and a paired t interval of such
# near-constant differences excludes 1)
TIE_RTOL = 1e-3
# a failed episode scores FAIL_FACTOR x the workspace bound: 2 sqrt(2) W bounds the error of
# any surviving episode (both axes inside the workspace, the target too)
FAIL_FACTOR = 2.0 * math.sqrt(2.0)
# below this an error is zero for the log statistics (far below the float32 observation's
# resolution of the angles, 1e-7 rad = 6e-6 deg)
FLOOR = 1e-12


def entry_scores(entry: dict) -> list:
    """The per-episode scores of a leaderboard entry (a seed group's: the geometric means
    over its seeds of each episode, ``episode_scores``)."""
    if "episode_scores" in entry:
        return entry["episode_scores"]
    return [e.get(RANK_METRIC) for e in entry["episodes"]]


def fail_score(workspace_deg: float) -> float:
    """The score of a failed episode [deg]: above every surviving episode's error."""
    return FAIL_FACTOR * workspace_deg


def episode_score(error_deg: float | None, failed: bool, workspace_deg: float) -> float:
    """The per-episode score [deg]: the steady RMS error, or :func:`fail_score` if it failed
    (so that a failure always scores worse than any survival)."""
    if failed or error_deg is None:
        return fail_score(workspace_deg)
    return float(error_deg)


def _t(n: int) -> float:
    from scipy.stats import t

    return float(t.ppf(0.5 + LEVEL / 2, n - 1))


def _clean(values: Sequence[float | None]) -> np.ndarray:
    return np.asarray([v for v in values if v is not None], dtype=float)


def gmean_ci(values: Sequence[float | None]) -> dict:
    """``{"gmean", "ci95", "n", "deterministic"}`` of positive per-episode values (None
    entries are left out; values below :data:`FLOOR` count as FLOOR). ``ci95`` is None for
    fewer than two values or a deterministic set (every value the same)."""
    v = _clean(values)
    n = len(v)
    if n == 0:
        return {"gmean": None, "ci95": None, "n": 0, "deterministic": False}
    if np.any(v < 0) or not np.all(np.isfinite(v)):
        raise ValueError(f"gmean_ci: values must be finite and >= 0, got {v.tolist()}")
    lv = np.log(np.maximum(v, FLOOR))
    g = float(np.exp(lv.mean()))
    deterministic = bool(n > 1 and np.all(v == v[0]))
    if n < 2 or deterministic:
        return {"gmean": g, "ci95": None, "n": n, "deterministic": deterministic}
    half = _t(n) * float(lv.std(ddof=1)) / math.sqrt(n)
    ci = [float(np.exp(lv.mean() - half)), float(np.exp(lv.mean() + half))]
    return {"gmean": g, "ci95": ci, "n": n, "deterministic": False}


def paired_ratio(a: Sequence[float | None], b: Sequence[float | None]) -> dict:
    """Policy a against policy b on the same episodes (entry i of both is episode i):
    ``{"ratio", "ci95", "tie", "n"}``, the geometric mean of a_i / b_i with the paired t
    interval on log(a_i / b_i); ``tie`` when the interval contains 1 (or the two are equal on
    every episode). Episodes where either value is None are left out."""
    if len(a) != len(b):
        raise ValueError(f"paired_ratio: {len(a)} and {len(b)} episodes; they must be the same")
    pairs = [(x, y) for x, y in zip(a, b, strict=True) if x is not None and y is not None]
    n = len(pairs)
    if n == 0:
        return {"ratio": None, "ci95": None, "tie": True, "n": 0}
    x = np.maximum(np.asarray([p[0] for p in pairs], dtype=float), FLOOR)
    y = np.maximum(np.asarray([p[1] for p in pairs], dtype=float), FLOOR)
    d = np.log(x) - np.log(y)
    r = float(np.exp(d.mean()))
    if n < 2 or np.all(d == d[0]):
        same = bool(np.all(d == 0)) or abs(r - 1.0) <= TIE_RTOL
        return {"ratio": r, "ci95": None, "tie": same or n < 2, "n": n}
    half = _t(n) * float(d.std(ddof=1)) / math.sqrt(n)
    ci = [float(np.exp(d.mean() - half)), float(np.exp(d.mean() + half))]
    tie = ci[0] <= 1.0 <= ci[1] or abs(r - 1.0) <= TIE_RTOL
    return {"ratio": r, "ci95": ci, "tie": bool(tie), "n": n}


def rank_with_ties(scores: dict[str, Sequence[float | None]]) -> dict[str, int]:
    """Ranks of policies from their per-episode scores on shared episodes (lower is
    better): 1 + the number of policies whose paired ratio against it is significantly
    below 1. Tied policies share a rank."""
    names = list(scores)
    out = {}
    for n in names:
        better = 0
        for m in names:
            if m == n:
                continue
            pr = paired_ratio(scores[m], scores[n])
            if pr["ratio"] is not None and not pr["tie"] and pr["ratio"] < 1.0:
                better += 1
        out[n] = 1 + better
    return out


def scenario_score(scenarios: dict[str, Sequence[float | None]]) -> float | None:
    """One number for a policy over several scenarios of different scales (0.02 to 20 deg):
    the geometric mean over scenarios of each scenario's geometric mean of episode scores,
    exp(mean_s mean_e log x). Each scenario weighs the same whatever its scale (a geometric
    mean is a per-scenario normalization: dividing every scenario by a fixed reference moves
    every policy by the same factor), and nothing is trimmed, so failed episodes (scored
    above any survival) count. None if a scenario has no episode."""
    logs = []
    for vals in scenarios.values():
        v = _clean(vals)
        if not len(v):
            return None
        logs.append(float(np.mean(np.log(np.maximum(v, FLOOR)))))
    return float(np.exp(np.mean(logs))) if logs else None


def validation_key(failure_rate: float | None, score: float | None) -> tuple[float, float]:
    """The order in which validation results are compared (lower is better): the failure
    rate first, then :func:`scenario_score`, so that a configuration or seed that fails
    episodes never wins over one that fails none."""
    inf = math.inf
    return (inf if failure_rate is None else failure_rate, inf if score is None else score)


def stratified_ratio(
    pairs: dict[str, tuple[Sequence[float | None], Sequence[float | None]]],
    reps: int = 2000,
    seed: int = 0,
) -> dict:
    """Policy a against policy b over several scenarios, each with its shared episodes:
    ``pairs[scenario] = (a's episode values, b's)``. ``{"ratio", "ci95", "scenarios"}``: the
    geometric mean over scenarios of each scenario's geometric-mean paired ratio a_i / b_i
    (each scenario weighs the same), with a stratified percentile bootstrap (the episodes'
    paired ratios resampled within each scenario; seeded). Episodes where either value is
    None are left out."""
    logs: list[np.ndarray] = []
    for name, (a, b) in pairs.items():
        if len(a) != len(b):
            raise ValueError(f"stratified_ratio: {name}: {len(a)} and {len(b)} episodes")
        d: list[float] = [
            math.log(max(x, FLOOR)) - math.log(max(y, FLOOR))
            for x, y in zip(a, b, strict=True)
            if x is not None and y is not None
        ]
        if d:
            logs.append(np.asarray(d))
    if not logs:
        return {"ratio": None, "ci95": None, "scenarios": 0}
    point = float(np.exp(np.mean([arr.mean() for arr in logs])))
    rng = np.random.default_rng(seed)
    boot = np.zeros(reps)
    for arr in logs:
        boot += arr[rng.integers(0, len(arr), (reps, len(arr)))].mean(axis=1)
    boot = np.exp(boot / len(logs))
    lo, hi = np.percentile(boot, [50 * (1 - LEVEL), 50 * (1 + LEVEL)])
    return {"ratio": point, "ci95": [float(lo), float(hi)], "scenarios": len(logs)}
