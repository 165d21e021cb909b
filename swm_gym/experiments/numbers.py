"""Numbers as the tables print them: three significant figures in plain notation, intervals,
deterministic values marked, plural words. JSON keeps full precision; only the Markdown and
terminal tables go through here."""

from __future__ import annotations

import math
from typing import Any

__all__ = ["COLUMN_NAMES", "column", "num", "plural", "with_ci"]

# the results' metric keys as a table heads them (experiments.metrics defines them)
COLUMN_NAMES = {
    "rms_error_deg": "RMS error [deg]",
    "rms_error_penalized_deg": "score [deg]",
    "clean_rms_error_deg": "clean error [deg]",
    "disturbance_rms_error_deg": "disturbance error [deg]",
    "max_ss_error_deg": "max steady error [deg]",
    "ss_offset_deg": "steady offset [deg]",
    "settling_time_s": "settling time [s]",
    "rms_inclination_current_a": "tilt current [A]",
    "rms_feedback_torque_nm": "feedback torque [N m]",
    "rms_torque_rate_nm": "torque rate [N m/period]",
    "rms_current_a": "RMS current [A]",
    "failure_rate": "failure rate",
}


def column(key: str) -> str:
    """A metric key's plain column name (the key itself where none is declared)."""
    return COLUMN_NAMES.get(key, key.replace("_", " "))


def num(v: Any, small: float = 1e-4) -> str:
    """``v`` to three significant figures in plain notation (0.0695, 3.48, 123); below
    ``small`` in magnitude "<0.0001" (a zero is "0"); None "–"; inf and nan as words."""
    if v is None:
        return "–"
    v = float(v)
    if math.isnan(v):
        return "nan"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    if v == 0:
        return "0"
    if abs(v) < small:
        return f"<{small:g}" if v > 0 else f">-{small:g}"
    d = max(0, 2 - math.floor(math.log10(abs(v))))
    s = f"{v:.{d}f}"
    if float(s) != 0 and abs(float(s)) >= 10 ** (3 - d):  # rounded up a decade (0.09996)
        s = f"{v:.{max(0, d - 1)}f}"
    return s


def with_ci(v: Any, ci: Any = None, deterministic: bool = False) -> str:
    """'v [lo, hi]', 'v (det.)' where every episode gives the same value (or the interval
    has no width), or 'v'."""
    if v is None:
        return "–"
    if deterministic or (ci is not None and ci[0] == ci[1]):
        return f"{num(v)} (det.)"
    if ci is None:
        return num(v)
    return f"{num(v)} [{num(ci[0])}, {num(ci[1])}]"


def plural(n: int, word: str) -> str:
    """'1 episode', '16 episodes'."""
    return f"{n} {word}" if n == 1 else f"{n} {word}s"
