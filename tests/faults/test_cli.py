"""The command line and the paper's entry points: a bad output directory or
option is one line on stderr and exit status 2, before any computing."""

import os

import pytest

from ltvgeo.__main__ import main
from ltvgeo.paper import paper_case, reproduce, run_demo

from .conftest import refused


def _file(tmp_path):
    p = tmp_path / "f.txt"
    p.write_text("x")
    return str(p)


OUTS = {
    "empty": (lambda tmp: "", "directory"),
    "blank": (lambda tmp: "   ", "directory"),
    "existing-file": (_file, "is a file"),
    "under-a-file": (lambda tmp: os.path.join(_file(tmp), "sub"), "is under"),
}


@pytest.mark.parametrize("command", [["demo", "spherical"], ["reproduce"]])
@pytest.mark.parametrize("kind", sorted(OUTS))
def test_bad_out(tmp_path, capsys, monkeypatch, command, kind):
    monkeypatch.chdir(tmp_path)  # nothing may be written to the cwd
    make, problem = OUTS[kind]
    out = make(tmp_path)
    before = sorted(os.listdir(tmp_path))
    assert main([*command, "--out", out]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--out" in err and problem in err, err
    assert "Traceback" not in err
    assert sorted(os.listdir(tmp_path)) == before


@pytest.mark.skipif(os.geteuid() == 0 if hasattr(os, "geteuid") else True,
                    reason="root writes anywhere")
def test_unwritable_out(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert main(["demo", "spherical", "--out", str(ro / "x")]) == 2
        assert "not writable" in capsys.readouterr().err
    finally:
        ro.chmod(0o700)


@pytest.mark.parametrize("argv", [["demo", "bogus"], ["bogus"],
                                  ["demo", "quadload", "--params", "bogus"],
                                  ["demo", "spherical", "--horizon", "abc"]])
def test_bad_arguments_exit_2(capsys, argv):
    with pytest.raises(SystemExit) as info:
        if main(argv) == 2:
            raise SystemExit(2)
    assert info.value.code == 2
    assert "Traceback" not in capsys.readouterr().err


@pytest.mark.parametrize("fn", [run_demo, reproduce])
@pytest.mark.parametrize("kind", sorted(OUTS))
def test_python_entry_points_refuse_bad_out(tmp_path, fn, kind):
    make, problem = OUTS[kind]
    args = ("spherical", make(tmp_path)) if fn is run_demo else (make(tmp_path),)
    refused(ValueError, "out", fn, *args)


@pytest.mark.parametrize("out, exc", [(3, TypeError), (None, TypeError)])
def test_out_of_the_wrong_kind(out, exc):
    refused(exc, "out", run_demo, "spherical", out)


@pytest.mark.parametrize("kw, exc, arg", [
    (dict(fast="yes"), TypeError, "fast"), (dict(dt=-1.0), ValueError, r"\bdt\b"),
    (dict(max_error=0.0), ValueError, "max_error"),
    (dict(convention="bogus"), ValueError, "convention"),
    (dict(params="bogus"), ValueError, "params"),
    (dict(horizon=-1.0), ValueError, "horizon"),
])
def test_run_demo_options(tmp_path, kw, exc, arg):
    refused(exc, arg, run_demo, "spherical", str(tmp_path), **kw)


@pytest.mark.parametrize("system, kw, exc, arg", [
    ("bogus", {}, ValueError, "system"), (3, {}, TypeError, "system"),
    ("spherical", dict(horizon=0.0), ValueError, "horizon"),
    ("spherical", dict(tension_sign=0), ValueError, "tension_sign"),
    ("spherical", dict(plant_params={"m": -1.0}), ValueError, r"\bm\b"),
])
def test_paper_case(system, kw, exc, arg):
    refused(exc, arg, paper_case, system, **kw)
