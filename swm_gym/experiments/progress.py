"""Progress of a long job (a benchmark, an evaluation, margins), wherever its output goes.

On a terminal: one bar for the job (its finished units, k of N, elapsed, ETA) with the unit
running now (scenario, policy, steps) under it, drawn with rich where it is installed (the
train extra), else one line redrawn in place. Off a terminal (a file, a pipe, CI): one line per
finished unit with the elapsed time and the ETA, flushed at once, so a log shows how far a job
is. Lines go to stderr; results go to stdout.

The harness reports its rollouts' steps through :func:`inner` to the innermost active
:class:`Progress` (a no-op where none is active and stderr is not a terminal).
"""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO

__all__ = ["Progress", "active", "inner"]

_ACTIVE: list[Progress] = []


def _fmt(s: float) -> str:
    s = max(0.0, s)
    return f"{s:.0f} s" if s < 120 else f"{s / 60:.1f} min"


class Progress:
    """``with Progress("benchmark", total=N, unit="run") as p: ... p.advance("amp_0.5 x pid")``.

    ``tty`` (default: whether ``stream`` is a terminal) chooses the bar or the lines."""

    def __init__(
        self,
        job: str,
        total: int,
        unit: str = "unit",
        stream: TextIO | None = None,
        tty: bool | None = None,
    ):
        self.job, self.total, self.unit = job, int(total), unit
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)()) if tty is None else tty
        self.done = 0
        self.t0 = time.perf_counter()
        self._rich: Any = None
        self._last = 0.0

    # -- lifetime --------------------------------------------------------------------------
    def __enter__(self) -> Progress:
        self.t0 = time.perf_counter()
        if self.tty:
            try:
                from rich.console import Console
                from rich.progress import (
                    BarColumn,
                    MofNCompleteColumn,
                    TextColumn,
                    TimeElapsedColumn,
                    TimeRemainingColumn,
                )
                from rich.progress import Progress as RichProgress
            except ImportError:
                self._rich = None
            else:
                self._rich = RichProgress(
                    TextColumn("{task.description}"),
                    BarColumn(),
                    MofNCompleteColumn(),
                    TimeElapsedColumn(),
                    TextColumn("ETA"),
                    TimeRemainingColumn(),
                    console=Console(file=self.stream),
                    transient=False,
                )
                self._job = self._rich.add_task(f"{self.job}: {self.unit}s", total=self.total)
                self._step = self._rich.add_task("  starting", total=1)
                self._rich.start()
        _ACTIVE.append(self)
        return self

    def __exit__(self, *exc: Any) -> None:
        if self in _ACTIVE:
            _ACTIVE.remove(self)
        if self._rich is not None:
            self._rich.stop()
            self._rich = None
        elif self.tty:
            self.stream.write("\n")
            self.stream.flush()

    # -- reporting -------------------------------------------------------------------------
    def eta(self) -> float:
        """Seconds left, from the mean time per finished unit (0 when nothing is left)."""
        if self.done == 0:
            return float("nan")
        return (time.perf_counter() - self.t0) / self.done * (self.total - self.done)

    def advance(self, what: str) -> None:
        """One unit finished (``what``: e.g. "scenario 1/3 'amp_0.5': pid done")."""
        self.done += 1
        elapsed = time.perf_counter() - self.t0
        if self._rich is not None:
            self._rich.update(self._job, completed=self.done)
            return
        line = (
            f"{self.job}: {what} ({self.unit} {self.done}/{self.total}); elapsed "
            f"{_fmt(elapsed)}, ETA {_fmt(self.eta())}"
        )
        if self.tty:
            self.stream.write("\r\033[K" + line)
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def running(self, label: str, done: int, total: int) -> None:
        """The unit running now: ``label`` (scenario, policy) at ``done`` of ``total`` steps
        (drawn on a terminal only)."""
        if not self.tty:
            return
        if self._rich is not None:
            self._rich.update(self._step, description=f"  {label}", completed=done, total=total)
            return
        now = time.perf_counter()
        if now - self._last < 0.2 and done != total:
            return
        self._last = now
        self.stream.write(
            f"\r\033[K{self.job}: {self.done}/{self.total} {self.unit}s done; now {label} "
            f"{done}/{total}, ETA {_fmt(self.eta())}"
        )
        self.stream.flush()


def active() -> Progress | None:
    """The innermost active Progress, or None."""
    return _ACTIVE[-1] if _ACTIVE else None


def inner(label: str, done: int, total: int) -> None:
    """A rollout's steps: to the active Progress; else a bar on a terminal, nothing off it."""
    p = active()
    if p is not None:
        p.running(label, done, total)
        return
    if sys.stderr.isatty() and (done == total or done % max(1, total // 50) == 0):
        bar = "#" * (30 * done // total)
        print(f"\r{label:>14} [{bar:<30}] {done}/{total}", end="", file=sys.stderr)
        if done == total:
            print(file=sys.stderr)
