"""numba's cache is keyed on every compiled source of the package (physics.numba_cache): an
edit of one kernel file recompiles the kernels of every other file that inline it."""

import numba.core.caching as caching

import swm_gym.physics  # noqa: F401  (installs the locators)
from swm_gym.physics import dynamics_nb
from swm_gym.physics.numba_cache import install, sources_stamp, stamp_of


def test_the_stamp_follows_every_compiled_source_and_nothing_else(tmp_path):
    (tmp_path / "a.py").write_text("from numba import njit\n\n@njit\ndef f(x):\n    return x\n")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "b.py").write_text("import numba\nK = 1\n")
    (tmp_path / "c.py").write_text("X = 1  # no numba here\n")
    (tmp_path / "envs").mkdir()
    (tmp_path / "envs" / "layout.py").write_text("INDEX = 3  # read by a kernel\n")
    s0 = stamp_of(tmp_path)
    (tmp_path / "c.py").write_text("X = 2\n")
    assert stamp_of(tmp_path) == s0  # neither compiled nor in a kernel layer
    (tmp_path / "envs" / "layout.py").write_text("INDEX = 4\n")
    assert stamp_of(tmp_path) != s0  # a kernel layer's constant
    s0 = stamp_of(tmp_path)
    (tmp_path / "sub" / "b.py").write_text("import numba\nK = 2\n")  # a constant elsewhere
    s1 = stamp_of(tmp_path)
    assert s1 != s0
    (tmp_path / "a.py").write_text("from numba import njit\n\n@njit\ndef f(x):\n    return -x\n")
    assert stamp_of(tmp_path) not in (s0, s1)


def test_the_package_kernels_use_the_package_stamp_and_others_do_not():
    assert install()  # idempotent: already installed by swm_gym.physics
    names = [c.__name__ for c in caching.CacheImpl._locator_classes]
    assert names[:3] == [
        "SwmGymUserProvidedCacheLocator",
        "SwmGymInTreeCacheLocator",
        "SwmGymUserWideCacheLocator",
    ]
    assert sum(getattr(c, "_swm_gym", False) for c in caching.CacheImpl._locator_classes) == 3
    loc = dynamics_nb.rk4_one._cache._impl.locator
    assert type(loc).__name__.startswith("SwmGym")
    assert loc.get_source_stamp() == ("swm_gym", sources_stamp())

    from numba import njit

    @njit(cache=True)
    def outside(x):  # a function of another module (this test file)
        return x + 1

    assert not type(outside._cache._impl.locator).__name__.startswith("SwmGym")
