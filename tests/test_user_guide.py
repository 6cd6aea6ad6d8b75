"""Run the user test file of the "Testing your controller with pytest" page.

``examples/test_my_controller.py`` is shown in full in the docs; pytest
collects its tests here (its module namespace is copied into this one), so
the page's code runs in CI exactly as a user would run it.
"""

import runpy
from pathlib import Path

_FILE = Path(__file__).resolve().parents[1] / "examples" / "test_my_controller.py"

globals().update(
    {k: v for k, v in runpy.run_path(str(_FILE), run_name="test_my_controller").items()
     if not k.startswith("__")}
)
