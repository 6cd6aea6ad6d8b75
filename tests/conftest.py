import numpy as np
import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "ltvgeo", deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile("ltvgeo")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
