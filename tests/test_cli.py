"""The command line: the demo pipeline, its summary and its argument errors."""

import json
import runpy
import sys
from pathlib import Path

import pytest

from ltvgeo.__main__ import main
from ltvgeo.paper import run_demo


def test_demo_fast_writes_summary_in_its_folder(tmp_path, capsys):
    assert main(["demo", "spherical", "--fast", "--out", str(tmp_path)]) == 0
    folder = tmp_path / "spherical"  # one folder per system
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["linearization"]["ok"]
    assert summary["state_constrained_controllable"]
    assert summary["params"]["name"] == "printed"
    # the paper's spherical-pendulum trial converges (Psi_q below 1e-3)
    trial = summary["trials"]["fig4"]
    assert trial["outcome"] == "converged" and trial["psi_q_final"] < 1e-3
    for name in ("errors_fig4.png", "error_norms.png", "sphere.png"):
        assert (folder / name).stat().st_size > 10_000
    assert summary["files"][0] == str(folder / "summary.json")
    out = capsys.readouterr().out
    # one line per stage, the outcome word of summary.json, the paths written
    for stage in ("[1/6] reference", "[2/6] linearization check",
                  "[3/6] controllability", "[4/6] LQR", "[5/6] simulation",
                  "[6/6] figures"):
        assert stage in out
    assert "fig4" in out and " converged" in out
    assert f"wrote {folder / 'summary.json'}" in out
    assert f"wrote {folder / 'sphere.png'}" in out


def test_demo_quadload_defaults_to_the_lab_parameters(tmp_path, capsys):
    # the default set is the one that reproduces Table I, named for its
    # source, the other one a flag away; both printed with their reason.
    # (A 0.5 s horizon: the words and the files, not the convergence, which
    # test_reproduction.py checks on the full horizon.)
    run_demo("quadload", tmp_path, horizon=0.5, fast=True, figures=False)
    summary = json.loads((tmp_path / "quadload" / "summary.json").read_text())
    assert summary["params"]["name"] == "lab"
    assert summary["params"]["values"]["mL"] == 0.5
    out = capsys.readouterr().out
    assert "params 'lab': m_L = 0.5 kg" in out and "(--params printed:" in out
    for name, tr in summary["trials"].items():
        row = [ln for ln in out.splitlines() if ln.startswith(name + " ")]
        assert len(row) == 1 and row[0].endswith(tr["outcome"])


@pytest.mark.parametrize("make,problem", [
    (lambda p: "", "must name a directory"),
    (lambda p: _touch(p / "file"), "is a file, not a directory"),
    (lambda p: str(Path(_touch(p / "file")) / "sub"), "which is a file"),
])
def test_bad_out_is_one_line_and_status_2(tmp_path, capsys, make, problem):
    out = make(tmp_path)
    before = sorted(tmp_path.rglob("*"))
    assert main(["demo", "quadload", "--out", out]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and problem in err and "--out" in err
    assert sorted(tmp_path.rglob("*")) == before  # nothing computed or written
    assert main(["reproduce", "--out", out]) == 2


def test_unwritable_out(tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        target = locked / "results"
        if _writable(locked):  # root ignores permission bits
            target = Path("/sys/ltvgeo-cli-test")
            if sys.platform != "linux" or _writable(target.parent):
                pytest.skip("no unwritable directory available to this user")
        assert main(["demo", "spherical", "--out", str(target)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "not writable" in err
    finally:
        locked.chmod(0o755)


def test_bad_system_and_parameter_set(capsys):
    with pytest.raises(SystemExit):
        main(["demo", "double_pendulum"])
    capsys.readouterr()
    assert main(["demo", "pendulum3d", "--params", "lab"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "['printed']" in err


def test_module_entry_point(capsys, monkeypatch):
    # ``python -m ltvgeo`` runs __main__ (in-process: a new interpreter
    # would spend seconds importing python-control)
    monkeypatch.setattr(sys, "argv", ["ltvgeo", "demo", "--help"])
    monkeypatch.delitem(sys.modules, "ltvgeo.__main__", raising=False)
    with pytest.raises(SystemExit) as exc:
        runpy.run_module("ltvgeo", run_name="__main__")
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "--params" in out and "OUT/SYSTEM" in out


def _touch(path):
    path.write_text("x")
    return str(path)


def _writable(directory: Path) -> bool:
    try:
        probe = directory / ".probe"
        probe.write_text("")
        probe.unlink()
        return True
    except OSError:
        return False
