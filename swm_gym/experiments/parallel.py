"""The benchmark's units of work (one policy on one scenario's episodes, with its clean
re-run) run in parallel: on a local process pool by default, or on a Ray cluster
(``--address``). Each unit is :func:`run_unit`, the same call the serial run makes for that
policy, in a fresh process that loads the compiled kernels from the cache; a policy's results
do not depend on the others run beside it, so the parallel leaderboard equals the serial one
bit for bit (tests/test_suite.py).

Workers ignore SIGINT: an interrupt (Ctrl-C, or SIGTERM through the CLI) reaches the parent,
which stops the pool and keeps the scenarios whose every unit finished.
"""

from __future__ import annotations

import os
import signal
import warnings
from collections.abc import Iterator
from types import SimpleNamespace
from typing import Any

__all__ = ["default_workers", "run_unit", "run_units"]


def default_workers(units: int) -> int:
    """The local worker count: the CPUs this process may use, at most the units."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover (not Linux)
        cpus = os.cpu_count() or 1
    return max(1, min(cpus, units))


def policy_info(pol: Any) -> SimpleNamespace:
    """What the leaderboard keeps of a policy object (its name, group, training env, seed
    group): picklable, unlike an agent with its network."""
    return SimpleNamespace(
        name=pol.name,
        env_overrides=dict(getattr(pol, "env_overrides", None) or {}),
        trained_on=getattr(pol, "trained_on", None),
        seed_group=getattr(pol, "seed_group", None),
    )


def run_unit(spec: str, sc: Any, episodes: int, seed: int, clean: bool, trust: bool) -> tuple:
    """One policy spec on one scenario: (evaluate's results, [policy_info])."""
    from swm_gym.experiments.harness import evaluate, make_policies

    pols = make_policies([spec], sc, trust_pickle=trust)
    res = evaluate(pols, sc, episodes, seed, clean=clean)
    return res, [policy_info(p) for p in pols]


def _init_worker() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # one thread of BLAS/OpenMP per worker (torch reads these at import): the workers already
    # fill the cores, and two workers' spinning thread pools on two cores ran the agents' units
    # 6x slower (15 s against 2.3 s alone)
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[var] = "1"
    warnings.filterwarnings(
        "ignore", message=r".*The environment SWM\S*-v0 is out of date", category=DeprecationWarning
    )


def run_units(units: list[tuple], workers: int, address: str | None = None) -> Iterator[tuple]:
    """Yield ``(index, result)`` of each unit (``run_unit``'s arguments) as it finishes: on
    ``workers`` local processes, or on the Ray cluster at ``address`` ("local" starts one)."""
    if address is not None:
        yield from _ray_units(units, address)
        return
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    pool = ProcessPoolExecutor(
        max_workers=workers, mp_context=mp.get_context("spawn"), initializer=_init_worker
    )
    try:
        futs = {pool.submit(run_unit, *u): i for i, u in enumerate(units)}
        pending = set(futs)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in sorted(done, key=futs.__getitem__):
                yield futs[f], f.result()
    except BaseException:
        for p in list(getattr(pool, "_processes", {}).values()):
            p.terminate()  # an interrupt or an error: the running units stop now
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()


def _ray_units(units: list[tuple], address: str) -> Iterator[tuple]:
    try:
        import ray
    except ImportError as e:
        raise ValueError(
            f"--address: joining a Ray cluster needs the sweep extra (ray): {e}"
        ) from e
    started = not ray.is_initialized()
    if started:
        ray.init(address=None if address == "local" else address, log_to_driver=False)
    remote = ray.remote(num_cpus=1)(run_unit)
    refs = {remote.remote(*u): i for i, u in enumerate(units)}
    pending = list(refs)
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for r in done:
                yield refs[r], ray.get(r)
    except BaseException:
        for r in pending:
            ray.cancel(r, force=True)
        raise
    finally:
        if started:
            ray.shutdown()
