"""The examples run and reach their stated results."""

import runpy
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def run_example(name):
    return runpy.run_path(str(EXAMPLES / name), run_name="example")


def test_byo_cart_pendulum():
    ns = run_example("byo_cart_pendulum.py")
    report = ns["main"]()
    # the automatically linearized user plant passes the eps^2 check
    assert report.ok and abs(report.slope - 2) <= 0.1
