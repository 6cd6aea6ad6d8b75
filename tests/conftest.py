import os

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "ltvgeo", deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
# CI (CI=true): the same examples on every run, so a red build is reproducible
# and never depends on the draw; local runs keep exploring new examples.
settings.register_profile("ci", parent=settings.get_profile("ltvgeo"),
                          derandomize=True, print_blob=True)
settings.load_profile("ci" if os.environ.get("CI") else "ltvgeo")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
