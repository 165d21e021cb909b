"""The benchmark's run loop: every policy on every scenario, serially in this process or in
parallel (experiments.parallel), with a progress line per finished unit and an interrupt that
keeps the scenarios whose every policy finished (experiments.suite builds the board)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from swm_gym.experiments.metrics import paired
from swm_gym.experiments.parallel import run_units
from swm_gym.experiments.progress import Progress

__all__ = ["partial_note", "run_parallel", "specs_of"]


def specs_of(policies: Any) -> list:
    """The policy specs of a comma list or a list (callables stay as they are)."""
    names = (
        [s.strip() for s in policies.split(",")] if isinstance(policies, str) else list(policies)
    )
    return [n for n in names if not isinstance(n, str) or n]


def partial_note(board: dict, scenarios: list, n: int, during: str | None) -> None:
    """Mark the board partial where only ``n`` of the scenarios finished (interrupted
    ``during`` a scenario, or before the next); a board marked already keeps its note."""
    if n >= len(scenarios):
        return
    where = f"during scenario {during!r}" if during else f"before scenario {scenarios[n].name!r}"
    board.setdefault(
        "partial",
        f"interrupted {where}: {n} of {len(scenarios)} scenarios finished; the others are not "
        "in this leaderboard",
    )


def run_parallel(
    board, scenarios, specs, episodes, seed, clean, trust, store: Callable, drop: Callable,
    workers, address,
) -> None:  # fmt: skip
    """One unit per (scenario, policy) on ``workers`` processes or Ray; the scenarios are
    stored in the suite's order, each once all its policies are back (an interrupt while one
    is stored drops it: ``drop``)."""
    units = [(spec, sc, episodes, seed, clean, trust) for sc in scenarios for spec in specs]
    got: list[dict] = [{} for _ in scenarios]
    stored = 0
    with Progress("benchmark", len(units), "run") as prog:
        try:
            for i, (res, infos) in run_units(units, workers, address):
                k, j = divmod(i, len(specs))
                got[k][j] = (res, infos)
                name = infos[0].name if len(infos) == 1 else str(specs[j])
                complete = len(got[k]) == len(specs)
                # stored before its "done" line: an interrupt right after the line keeps it
                while stored < len(scenarios) and len(got[stored]) == len(specs):
                    store(board, scenarios[stored], *_merge(got[stored], len(specs)))
                    stored += 1
                prog.advance(
                    f"scenario {k + 1}/{len(scenarios)} {scenarios[k].name!r} "
                    + ("done" if complete else f"policy {name!r} done")
                )
        except KeyboardInterrupt:
            if stored < len(scenarios):
                drop(board, scenarios[stored].name)
            partial_note(board, scenarios, stored, None)


def _merge(parts: dict, n: int) -> tuple[list, dict]:
    """One scenario's units (in spec order) as one evaluate result and its policies."""
    first = parts[0][0]
    res = {k: v for k, v in first.items() if k not in ("policies", "_traces", "paired")}
    res["policies"], res["_traces"] = {}, {}
    infos: list = []
    for j in range(n):
        r, inf = parts[j]
        res["policies"].update(r["policies"])
        res["_traces"].update(r["_traces"])
        infos += inf
    res["paired"] = {"rms_error_penalized_deg": paired(res)}
    return infos, res
