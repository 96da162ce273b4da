import numpy as np
import pytest

import hopper_pin as hp


@pytest.fixture(scope="session")
def models():
    """Every bundled model, loaded once."""
    return {name: hp.load(name) for name in ("chls", "chcs", "utls", "utcs", "utes")}


@pytest.fixture
def rng():
    return np.random.default_rng(20210530)


def random_state(rng, l_range=(0.25, 0.6)):
    q = rng.uniform(-1.0, 1.0, 5)
    q[4] = rng.uniform(*l_range)
    v = rng.normal(scale=3.0, size=5)
    return q, v
