"""numba's on-disk cache, keyed on every compiled source of the package.

numba keys a cached function on its own file's contents only. The package's kernels inline
functions from other files (``inline="always"``: the task step inlines physics.torque_nb's
torque matrix and RK4, the controllers inline the allocator and the Lagrangian) and read flags
and constants defined elsewhere, so an edit of one file left stale machine code cached for
the others: after the physics kernels dropped their fast-math flags, the task step still loaded
the version compiled with them (its own file had not changed), and results depended on
which checkout and which cache a run used (0.1-0.5 deg on near-unstable episodes).

:func:`install` puts locators in front of numba's own that use numba's locations unchanged
(``NUMBA_CACHE_DIR`` if set, else the package's ``__pycache__``, else the user-wide cache)
but stamp every function of the package with one hash of all the sources it may depend on
(every module of physics, envs and control, whose constants the kernels freeze, and any other
``swm_gym`` module that imports numba): an edit there recompiles every kernel, once. Other
packages' functions are untouched. It runs when swm_gym.physics is imported, before any
kernel is decorated. If numba's internals differ (another numba), it does nothing and numba
keys as it always does.
"""

from __future__ import annotations

import hashlib
import re
from functools import lru_cache
from pathlib import Path

__all__ = ["install", "sources_stamp", "stamp_of"]

PACKAGE = Path(__file__).resolve().parent.parent  # swm_gym/
_USES_NUMBA = re.compile(rb"^\s*(from numba|import numba)", re.M)


# the layers whose every module counts: the kernels read compile-time constants from modules
# that do not import numba themselves (envs.layout's signal indices, physics.binding's flags)
LAYERS = ("physics", "envs", "control")


def stamp_of(root: Path) -> str:
    """SHA-256 over the path and contents of every module of the :data:`LAYERS` under
    ``root`` and of every other module there that imports numba."""
    h = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        rel = f.relative_to(root)
        data = f.read_bytes()
        if rel.parts[0] in LAYERS or _USES_NUMBA.search(data):
            h.update(str(rel).encode() + b"\0" + data + b"\0")
    return h.hexdigest()


@lru_cache(maxsize=1)
def sources_stamp() -> str:
    """:func:`stamp_of` the package (computed once per process)."""
    return stamp_of(PACKAGE)


def _ours(py_file: str) -> bool:
    try:
        return Path(py_file).resolve().is_relative_to(PACKAGE)
    except (OSError, ValueError):
        return False


def install() -> bool:
    """Put the package-stamped locators first (idempotent); False if numba's cache API is
    not the one this was written for."""
    try:
        from numba.core import caching
    except ImportError:  # pragma: no cover
        return False
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    classes = getattr(impl, "_locator_classes", None)
    bases = [getattr(caching, n, None) for n in _BASES]
    if not isinstance(classes, list) or any(b is None for b in bases):
        return False  # pragma: no cover (another numba)
    if any(getattr(c, "_swm_gym", False) for c in classes):
        return True
    ours = [_stamped(b) for b in bases if b is not None]
    classes[:0] = ours
    return True


_BASES = ("UserProvidedCacheLocator", "InTreeCacheLocator", "UserWideCacheLocator")


def _stamped(base: type) -> type:
    class Stamped(base):
        _swm_gym = True

        def get_source_stamp(self):
            return ("swm_gym", sources_stamp())

        @classmethod
        def from_function(cls, py_func, py_file):
            if not _ours(py_file):
                return None
            return super().from_function(py_func, py_file)

    Stamped.__name__ = Stamped.__qualname__ = f"SwmGym{base.__name__}"
    return Stamped
