import numpy as np
import pytest

import swm_gym.physics.params as P


@pytest.fixture(scope="session")
def params():
    return P.default()


@pytest.fixture
def rng():
    return np.random.default_rng(20071111)


def assert_metrics_close(a, b, rel, abs_, where=""):
    """Two harness summaries (or their parts) equal to a tolerance: numbers with approx,
    lists and dicts (CIs, per-episode records) element by element, None only with None."""
    if isinstance(a, dict):
        assert set(a) == set(b), where
        for k in a:
            assert_metrics_close(a[k], b[k], rel, abs_, f"{where}/{k}")
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_metrics_close(x, y, rel, abs_, f"{where}[{i}]")
    elif a is None or b is None or isinstance(a, bool | str):
        assert a == b, where
    else:
        assert a == pytest.approx(b, rel=rel, abs=abs_), where


def pytest_collection_modifyitems(items):
    """The tutorial notebooks (docs/notebooks, run by nbmake) are end-to-end runs: slow
    (make test-fast skips them). The slow tests run first (a stable sort): the long ones then
    spread over the xdist workers, and no minutes-long test starts last while the other worker
    idles (longest first, the usual scheduling rule)."""
    for item in items:
        if item.path.suffix == ".ipynb":
            item.add_marker(pytest.mark.slow)
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
