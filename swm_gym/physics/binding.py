"""The one binding layer between Python and the compiled (``*_nb``) modules: their floating-point
flags (:data:`FASTMATH`), how an entry point is called without numba's dispatcher
(:func:`compiled_entry`), and the threading policy of the compiled batch kernels (vector env,
batched controllers).

Floating point: strict IEEE arithmetic, no fast-math flags (:data:`FASTMATH` is empty). With
fused multiply-adds allowed ("contract"), the results depended on how the code was compiled:
the first run after an install (compiling in-process) and later runs (loading numba's cache)
gave different last bits, which near-unstable episodes amplify (bisected: with reciprocals,
no signed zeros and approximate functions alone the two are bit-identical). Dropping all of
them costs 10-12 % of a single env step, 15-20 % per env at N = 256 and 0-7 % per controller
act (docs/controllers.md, "Compiled controllers"); tests/test_compile_cache.py checks every
kernel cold and warm.

Compile time: numba inlines a function decorated ``inline="always"`` into each caller at its
IR level, so it is typed and lowered again at every call site. The small hot helpers are
inlined (geometry, the torque matrix, the rigid-body rates, the RK4 derivatives: called 16
times a period); the parts the step runs once a period (the allocator, the observation and
sensor model, the reward and termination, the spin schedule, the thermal model) are compiled
once and called. Without fast-math flags the two give the same bits (the v0 rollouts are
unchanged; tests/test_compile_cache.py) and a cold compile is shorter (scripts/cold_start.py;
docs/speed.md, "Cold start"). One exception: the task step's loop over the envs
(envs.task_nb._task_rows, which takes the batch's six NamedTuples) is inlined into its two
entries; called, it cost an unwrapped single-env step of SWM-v0 ~10 % (best of four
alternations of ``scripts/step_time.py``: 14.9 against 16.2 us). The mechanism is not
isolated: the per-period parts that take the consts whole showed no such cost when inlined.

The env's step and the compiled controllers are each one compiled function of a range of
envs that releases the GIL (``nogil=True``). The serial build runs the whole batch in one
call; the threaded build splits the batch into numba's thread count of contiguous ranges, run
at once on a thread pool (:func:`run_in_ranges`). Both run the same compiled code, so their
results are identical (the envs of a batch are independent), and there is no
``parallel=True`` build to compile (for the env's step that took ~2.5 min cold; the bench's
limit anchor keeps its own ``prange`` build). Which one runs is a policy, set per object by a
``num_threads`` argument or for the process by the environment variable ``SWM_GYM_THREADS``:

- ``"auto"`` (default): serial below :data:`MIN_PARALLEL_BATCH` envs; from there the policy
  times both builds on the live calls (alternating, :data:`PROBE_CALLS` each) and keeps the
  faster, probing again every :data:`REPROBE_EVERY` calls. On a 2-core machine whose other
  core is busy the threaded build loses to the serial one (measured 0.6-0.95x), and this is
  how the policy never does (docs/speed.md, "Threading").
- an int ``n >= 1``: ``1`` is always serial; ``n > 1`` always threaded with ``n`` numba threads
  (at most ``numba.config.NUMBA_NUM_THREADS``).

The probe costs a ``perf_counter`` pair per call while probing (< 1 us against calls of
hundreds of us at these batch sizes).
"""

from __future__ import annotations

import functools
import os
import time
from collections.abc import Callable
from typing import Any

__all__ = [
    "ENV_VAR",
    "FASTMATH",
    "MIN_PARALLEL_BATCH",
    "PROBE_CALLS",
    "REPROBE_EVERY",
    "RangeKernel",
    "RangeThreads",
    "ThreadPolicy",
    "compiled_entry",
    "flat_bounds",
    "resolve_threads",
    "run_in_ranges",
]

# fast-math flags of every compiled kernel: none (module doc, "Floating point")
FASTMATH: set[str] = set()
ENV_VAR = "SWM_GYM_THREADS"
MIN_PARALLEL_BATCH = 64  # below this the threaded build never pays (thread start-up ~10 us)
PROBE_CALLS = 4  # timed calls per build in a probe
REPROBE_EVERY = 2000  # calls between probes (the machine's load changes)


def resolve_threads(num_threads: int | str | None) -> int | str:
    """``num_threads`` validated: "auto" or an int >= 1 (None: ``$SWM_GYM_THREADS`` or
    "auto"). ValueError naming the setting otherwise."""
    src = "num_threads"
    if num_threads is None:
        num_threads = os.environ.get(ENV_VAR, "auto") or "auto"
        src = f"${ENV_VAR}"
    if isinstance(num_threads, str):
        s = num_threads.strip().lower()
        if s == "auto":
            return "auto"
        try:
            num_threads = int(s)
        except ValueError:
            raise ValueError(
                f"{src}: must be 'auto' or a positive int, got {num_threads!r}"
            ) from None
    if isinstance(num_threads, bool) or not isinstance(num_threads, int) or num_threads < 1:
        raise ValueError(f"{src}: must be 'auto' or a positive int, got {num_threads!r}")
    import numba

    most = int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]
    if num_threads > most:
        raise ValueError(
            f"{src}: {num_threads} threads, numba has at most {most} (NUMBA_NUM_THREADS)"
        )
    return num_threads


_POOL: Any = None  # the worker threads of the threaded builds (created on first use)


def _forget_pool() -> None:
    # a forked child has none of the parent's threads: a pool copied with the process would
    # queue the ranges for workers that do not exist and wait forever
    global _POOL
    _POOL = None


os.register_at_fork(after_in_child=_forget_pool)


def run_in_ranges(call: Callable[[int, int], Any], batch: int) -> None:
    """``call(lo, hi)`` for numba's thread count (``numba.get_num_threads()``, which
    :class:`ThreadPolicy` sets) of contiguous ranges covering ``0..batch``, one on this thread
    and the others on a thread pool at the same time (``call`` must release the GIL to gain:
    a ``nogil`` compiled function). Returns when all are done; re-raises their errors."""
    global _POOL
    import numba

    n = max(1, min(int(numba.get_num_threads()), batch))
    cuts = [i * batch // n for i in range(n + 1)]
    if n == 1:
        call(0, batch)
        return
    if _POOL is None or _POOL._max_workers < n - 1:
        from concurrent.futures import ThreadPoolExecutor

        _POOL = ThreadPoolExecutor(max_workers=n - 1, thread_name_prefix="swm-gym")
    futs = [_POOL.submit(call, cuts[i], cuts[i + 1]) for i in range(1, n)]
    call(cuts[0], cuts[1])
    for f in futs:
        f.result()


class ThreadPolicy:
    """Calls ``serial(*args)`` or ``parallel(*args)`` by the policy (module doc) for a batch
    of ``batch`` envs. ``mode`` reads back the build the last call used."""

    def __init__(
        self,
        serial: Callable[..., Any],
        parallel: Callable[..., Any],
        batch: int,
        num_threads: int | str | None = None,
    ):
        self.serial, self.parallel = serial, parallel
        self.setting = resolve_threads(num_threads)
        self.batch = int(batch)
        self._calls = 0
        self._times = [float("inf"), float("inf")]  # best serial, best threaded of the probe
        self._choice = 0  # 0 serial, 1 threaded
        self._n = None  # numba threads of the threaded build (None: numba's default)
        if self.setting == "auto":
            self.fixed = None if self.batch >= MIN_PARALLEL_BATCH else 0
        else:
            self.fixed = 0 if self.setting == 1 else 1
            if self.fixed:
                self._n = int(self.setting)

    def direct(self) -> Callable[..., Any]:
        """The build to call when the policy is fixed to serial (below MIN_PARALLEL_BATCH or
        ``num_threads=1``): one Python call less per step; else the policy itself."""
        return self.serial if self.fixed == 0 else self

    @property
    def mode(self) -> str:
        """ "serial" or "threaded": what the policy runs now."""
        c = self._choice if self.fixed is None else self.fixed
        return "threaded" if c else "serial"

    def _run(self, which: int, args: tuple) -> Any:
        if which == 0:
            return self.serial(*args)
        if self._n is not None:
            import numba

            numba.set_num_threads(self._n)
        return self.parallel(*args)

    def __call__(self, *args: Any) -> Any:
        if self.fixed is not None:
            return self._run(self.fixed, args)
        k = self._calls % REPROBE_EVERY
        self._calls += 1
        if k >= 2 * PROBE_CALLS:
            return self._run(self._choice, args)
        if k == 0:
            self._times = [float("inf"), float("inf")]
        which = k % 2
        t0 = time.perf_counter()
        res = self._run(which, args)
        dt = time.perf_counter() - t0
        self._times[which] = min(self._times[which], dt)
        if k == 2 * PROBE_CALLS - 1:
            self._choice = 1 if self._times[1] < self._times[0] else 0
        return res


def compiled_entry(dispatcher, args: tuple):
    """The compiled entry point of the ``*args`` function ``dispatcher`` for the argument tuple
    ``args``, called as ``fn(args)``; compiled (or loaded from numba's cache) without running.
    It skips numba's dispatcher, which types every argument on every call (~2 us per call for
    the 81 flat arguments of a threaded range); the arguments must keep their types (SWMBatch
    updates its arrays in place). Falls back to the dispatcher if numba's API differs."""
    import numba

    sig = (numba.typeof(args),)
    try:
        dispatcher.compile(sig)
        return dispatcher.overloads[sig].entry_point
    except (AttributeError, KeyError, TypeError):  # pragma: no cover (another numba)
        return lambda a: dispatcher(*a)


class RangeThreads:
    """The threaded build of a range kernel for a batch of ``batch`` envs."""

    def __init__(self, fn: Any, batch: int):
        self.fn, self.batch = fn, batch

    def __call__(self, *args: Any) -> None:
        fn = self.fn
        run_in_ranges(lambda lo, hi: fn(lo, hi, *args), self.batch)


class RangeKernel:
    """A range kernel (``fn(lo, hi, *args)``, nogil) as a serial build (the whole batch in one
    call) and a threaded one (ranges on threads), with a ThreadPolicy per batch size (a policy
    that is serial for good is bypassed: one Python call less per act)."""

    def __init__(self, fn: Any, num_threads: int | str | None):
        self.fn, self.num_threads = fn, num_threads
        self._policies: dict[int, ThreadPolicy] = {}
        self._fns: dict[int, Any] = {}

    def get(self, batch: int) -> Any:
        """The callable for a batch of ``batch`` envs (call it with the kernel's arguments)."""
        fn = self._fns.get(batch)
        if fn is None:
            serial = functools.partial(self.fn, 0, batch)
            pol = self._policies[batch] = ThreadPolicy(
                serial, RangeThreads(self.fn, batch), batch, self.num_threads
            )
            fn = self._fns[batch] = serial if pol.fixed == 0 else pol
        return fn

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_policies": {}, "_fns": {}}


def flat_bounds(start: int, *tuples: type) -> tuple[int, ...]:
    """The slice bounds of NamedTuples passed flat to a ``*args`` entry point after ``start``
    leading arguments: (start, start + len(fields of the first), ...). Module constants built
    from it are static for numba (an entry rebuilds each NamedTuple from its slice).

    >>> from typing import NamedTuple
    >>> class P(NamedTuple):
    ...     a: int
    ...     b: int
    >>> flat_bounds(2, P, P)
    (2, 4, 6)
    """
    out = [start]
    for t in tuples:
        out.append(out[-1] + len(t._fields))  # type: ignore[attr-defined]
    return tuple(out)
