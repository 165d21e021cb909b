import numpy as np
import pytest

import swm_gym.physics.params as P


@pytest.fixture(scope="session")
def params():
    return P.default()


@pytest.fixture
def rng():
    return np.random.default_rng(20071111)
