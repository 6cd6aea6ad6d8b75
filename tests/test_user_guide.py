"""Run the user test file of the "Testing your controller with pytest" page.

``examples/test_my_controller.py`` is shown in full in the docs; pytest
collects its tests here (its module namespace is copied into this one), so
the page's code runs in CI exactly as a user would run it.
"""

import runpy
from pathlib import Path

import pytest

import ltvgeo

_NEEDS = ("finite_horizon_lqr", "FiniteHorizonLQR", "simulate")
if not all(hasattr(ltvgeo, name) for name in _NEEDS):  # pragma: no cover
    pytest.skip(f"the user guide needs ltvgeo.{', ltvgeo.'.join(_NEEDS)}",
                allow_module_level=True)

_FILE = Path(__file__).resolve().parents[1] / "examples" / "test_my_controller.py"

globals().update(
    {k: v for k, v in runpy.run_path(str(_FILE), run_name="test_my_controller").items()
     if not k.startswith("__")}
)
