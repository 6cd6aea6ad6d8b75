"""The command line runs the pipeline and writes its summary."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ltvgeo.__main__ import main


def test_demo_fast_writes_summary(tmp_path, capsys):
    assert main(["demo", "spherical", "--fast", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["linearization"]["ok"]
    assert summary["state_constrained_controllable"]
    # the paper's spherical-pendulum trial converges (Psi_q below 1e-3)
    assert summary["trials"]["paper"]["psi_q_final"] < 1e-3
    assert (tmp_path / "spherical_paper_errors.png").stat().st_size > 10_000
    out = capsys.readouterr().out
    assert "constrained controllability" in out and "converged" in out


def test_bad_system_is_rejected():
    with pytest.raises(SystemExit):
        main(["demo", "double_pendulum"])


def test_module_entry_point_help():
    root = str(Path(__file__).resolve().parents[1])
    path = root + os.pathsep + os.environ.get("PYTHONPATH", "")
    env = dict(os.environ, PYTHONPATH=path)
    res = subprocess.run([sys.executable, "-m", "ltvgeo", "--help"],
                         capture_output=True, text=True, check=True, env=env)
    assert "demo" in res.stdout
