import os

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

# Every run draws the same examples (derandomize): a red test is reproducible
# and never depends on the draw, locally as on CI. Set LTVGEO_HYPOTHESIS=explore
# to let hypothesis search new examples while developing.
settings.register_profile(
    "ltvgeo", deadline=None, suppress_health_check=[HealthCheck.too_slow],
    derandomize=True, print_blob=True, database=None,
)
settings.register_profile("explore", deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(
    "explore" if os.environ.get("LTVGEO_HYPOTHESIS") == "explore" else "ltvgeo")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
