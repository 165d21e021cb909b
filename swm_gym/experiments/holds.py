"""Whether a policy *holds* a suite: every episode of every scenario survives (no termination)
with its steady RMS error at most the suite's ``holds_rms_deg`` (the stress suite: 0.5 deg).
Zero failures in n episodes bound the failure rate only from above: each verdict carries the
one-sided 95 % Clopper-Pearson upper bound of the failure rate (n = 32: 8.9 %)."""

from __future__ import annotations

import math
from typing import Any

from scipy.stats import beta

__all__ = ["episodes_hold", "failure_rate_upper", "holds_verdicts", "worst_episode"]


def failure_rate_upper(failures: int, episodes: int, level: float = 0.95) -> float:
    """The one-sided Clopper-Pearson upper bound of a failure rate from ``failures`` of
    ``episodes`` (0 failures: 1 - (1 - level)^(1/n))."""
    if episodes < 1 or not 0 <= failures <= episodes:
        raise ValueError(f"need 0 <= failures <= episodes >= 1, got {failures}/{episodes}")
    if failures == episodes:
        return 1.0
    return float(beta.ppf(level, failures + 1, episodes - failures))


def worst_episode(episodes: list[dict]) -> float:
    """The largest steady RMS error [deg] of the episodes, inf if one failed (or has none)."""
    worst = 0.0
    for e in episodes:
        v = e.get("rms_error_deg")
        worst = max(worst, math.inf if e.get("failed") or v is None else float(v))
    return worst


def episodes_hold(episodes: list[dict], bound_deg: float) -> bool:
    """Every episode survived with its steady RMS error <= ``bound_deg``."""
    return worst_episode(episodes) <= bound_deg


def holds_verdicts(board: dict, bound_deg: float) -> dict[str, Any]:
    """Per policy: ``holds`` (every scenario held), ``held`` (how many of ``scenarios``), the
    worst episode over the suite (``worst_rms_deg`` and its ``worst_scenario``; a failed
    episode counts as inf) and per scenario its failures, the failure rate's upper bound, the
    worst episode's RMS error and the verdict."""
    out: dict[str, Any] = {}
    for scn, sc in board["scenarios"].items():
        for name, m in sc["policies"].items():
            eps = m["episodes"]
            fails = sum(bool(e.get("failed")) for e in eps)
            worst = worst_episode(eps)
            v = out.setdefault(
                name, {"holds": True, "held": 0, "scenarios": 0, "worst_rms_deg": 0.0,
                       "worst_scenario": None, "per_scenario": {}},
            )  # fmt: skip
            ok = worst <= bound_deg  # episodes_hold
            v["per_scenario"][scn] = {
                "holds": ok,
                "failures": fails,
                "episodes": len(eps),
                "failure_rate_upper95": failure_rate_upper(fails, len(eps)),
                "worst_rms_deg": None if math.isinf(worst) else worst,
            }
            v["scenarios"] += 1
            v["held"] += ok
            v["holds"] = v["holds"] and ok
            if v["worst_scenario"] is None or worst > v["worst_rms_deg"]:
                v["worst_rms_deg"], v["worst_scenario"] = worst, scn
    for v in out.values():  # JSON has no inf: a failed worst episode is None
        if math.isinf(v["worst_rms_deg"]):
            v["worst_rms_deg"] = None
    return out
