"""A message while the package's kernels compile: the first use after an install (or after
an edit of the package's sources) compiles each compiled kernel it needs, which takes about a
minute for an env on a 2-core machine and was silent.

:func:`install` registers a listener on numba's compile events (``numba.core.event``, the
public event API). When a compilation of one of the package's functions runs for longer than
:data:`AFTER_S` seconds (a load from numba's cache takes milliseconds), it prints one line to
stderr naming it and, when it ends, the time it took; nested compilations print nothing of
their own. ``SWM_GYM_COMPILE_NOTICE=0`` silences it. ``swm-gym warmup`` compiles ahead.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from types import SimpleNamespace
from typing import Any

__all__ = ["AFTER_S", "ENV_VAR", "install"]

AFTER_S = 1.0
ENV_VAR = "SWM_GYM_COMPILE_NOTICE"
_installed = False


def _enabled() -> bool:
    return os.environ.get(ENV_VAR, "1").strip().lower() not in ("0", "false", "no", "off")


def _name(disp: Any) -> str:
    f = getattr(disp, "py_func", None)
    mod = str(getattr(f, "__module__", "") or "")
    return f"{mod}.{getattr(f, '__qualname__', '?')}"


class _Notice:
    """Per thread: the depth of the running compilations and the outermost one's timer."""

    def __init__(self) -> None:
        self.local = threading.local()

    def _state(self) -> Any:
        # a plain namespace per thread (the timer's thread reads it: a threading.local's
        # attributes are per thread)
        st = getattr(self.local, "st", None)
        if st is None:
            st = self.local.st = SimpleNamespace(depth=0, timer=None, t0=0.0, shown=False, name="")
        return st

    def start(self, disp: Any) -> None:
        st = self._state()
        st.depth += 1
        if st.depth != 1:
            return
        st.name, st.t0, st.shown = _name(disp), time.perf_counter(), False
        if not st.name.startswith("swm_gym.") or not _enabled():
            st.timer = None
            return

        def show() -> None:
            st.shown = True
            sys.stderr.write(
                f"swm-gym: compiling {st.name} (first use with an empty compile cache; "
                "`swm-gym warmup` compiles ahead) ...\n"
            )
            sys.stderr.flush()

        st.timer = threading.Timer(AFTER_S, show)
        st.timer.daemon = True
        st.timer.start()

    def end(self) -> None:
        st = self._state()
        st.depth = max(0, st.depth - 1)
        if st.depth != 0 or st.timer is None:
            return
        st.timer.cancel()
        st.timer = None
        if st.shown:
            sys.stderr.write(
                f"swm-gym: compiled {st.name} in {time.perf_counter() - st.t0:.1f} s\n"
            )
            sys.stderr.flush()


def install() -> bool:
    """Register the listener once (idempotent); False where numba has no event API."""
    global _installed
    if _installed:
        return True
    try:
        from numba.core import event
    except ImportError:  # pragma: no cover (another numba)
        return False
    notice = _Notice()

    class Listener(event.Listener):
        def on_start(self, ev: Any) -> None:
            notice.start(ev.data.get("dispatcher"))

        def on_end(self, ev: Any) -> None:
            notice.end()

    event.register("numba:compile", Listener())
    _installed = True
    return True
