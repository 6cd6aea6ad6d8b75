"""Gain files (ltvgeo.lqr.files): save/load round trips, the old sign's
format, every kind of bad file, and the CSV / C99 export."""

import json
import math
import shutil
import subprocess
import types
import warnings
import zipfile

import numpy as np
import pytest

from ltvgeo.lqr import FiniteHorizonLQR, GainFileError, finite_horizon_lqr

from ._lqr_problems import random_problem


@pytest.fixture(scope="module")
def table():
    sys, Q, R, Qf = random_problem(4)
    sys.plant = types.SimpleNamespace(params={"J": np.diag([1.0, 2.0]),
                                              "m": np.float64(0.3)})
    return finite_horizon_lqr(sys, Q, R, Qf, rtol=1e-6, extrapolate="hold")


# ----------------------------------------------------------------------
# round trips
# ----------------------------------------------------------------------
@pytest.mark.parametrize("suffix", [".npz", ".json"])
def test_save_load_bit_exact(tmp_path, suffix, table):
    path = tmp_path / f"gains{suffix}"
    assert table.save(path) == str(path)
    back = FiniteHorizonLQR.load(path)
    t = np.random.default_rng(0).uniform(-0.5, 2.5, 300)
    assert np.array_equal(back.K(t), table.K(t))
    assert np.array_equal(back.S(t), table.S(t))
    assert np.array_equal(back.timepts, table.timepts)
    assert back.interpolation == "quintic_hermite"
    assert np.array_equal(back.ddS_table, table.ddS_table)
    assert np.array_equal(back.ddK_table, table.ddK_table)
    assert back.extrapolate == "hold"
    assert back.state_labels == table.state_labels
    assert back.input_labels == table.input_labels
    assert back.params == {"J": [[1.0, 0.0], [0.0, 2.0]], "m": 0.3}
    assert "note" not in back.info
    if suffix == ".npz":  # no pickled objects inside
        with np.load(path, allow_pickle=False) as z:
            assert all(z[k].dtype != object for k in z.files)
            assert json.loads(str(z["meta"]))["format"] == \
                "ltvgeo.FiniteHorizonLQR/3"


def test_name_without_suffix_resolves_the_same_way(tmp_path, table):
    # save('gains') writes gains.npz (numpy's habit); load('gains') finds it
    written = table.save(tmp_path / "gains")
    assert written == str(tmp_path / "gains.npz")
    assert (tmp_path / "gains.npz").exists() and not (tmp_path / "gains").exists()
    back = FiniteHorizonLQR.load(tmp_path / "gains")
    assert np.array_equal(back.K_table, table.K_table)
    # a name with another suffix is no exception
    assert table.save(str(tmp_path / "g.dat")) == str(tmp_path / "g.dat.npz")
    assert np.array_equal(FiniteHorizonLQR.load(str(tmp_path / "g.dat")).K_table,
                          table.K_table)
    with pytest.raises(FileNotFoundError, match="the name save"):
        FiniteHorizonLQR.load(tmp_path / "other")


@pytest.mark.parametrize("suffix", [".npz", ".json"])
def test_old_sign_format_converts_with_a_warning(tmp_path, suffix, table):
    # a format /1 file (u = u_d + K s, K = -R⁻¹BᵀS, a cubic table) loads
    # with K negated
    path = tmp_path / f"old{suffix}"
    table.save(path)
    _rewrite(path, lambda doc: _cubic(doc) or doc.update(
        format="ltvgeo.FiniteHorizonLQR/1",
        K_table=(-np.asarray(doc["K_table"])).tolist(),
        dK_table=(-np.asarray(doc["dK_table"])).tolist()))
    with pytest.warns(UserWarning, match=r"old gain sign.*negated"):
        back = FiniteHorizonLQR.load(path)
    assert np.array_equal(back.K_table, table.K_table)
    assert np.array_equal(back.dK_table, table.dK_table)
    assert "converted from ltvgeo.FiniteHorizonLQR/1" in back.info["note"]
    assert "note: converted" in str(back)


def _cubic(doc):
    """A saved document as format /2 wrote it: a cubic table."""
    doc.pop("ddS_table")
    doc.pop("ddK_table")
    doc.update(format="ltvgeo.FiniteHorizonLQR/2", interpolation="cubic_hermite")


@pytest.mark.parametrize("suffix", [".npz", ".json"])
def test_format_2_file_loads_as_a_cubic_table(tmp_path, suffix, table):
    # format /2 stored slopes only: the table interpolates by cubic Hermite,
    # through the same node values and slopes
    path = tmp_path / f"cubic{suffix}"
    table.save(path)
    _rewrite(path, _cubic)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        back = FiniteHorizonLQR.load(path)
    assert back.interpolation == "cubic_hermite" and back.ddK_table is None
    # through the same node values (the end node is evaluated from the last
    # piece, so both rules agree there to round-off of the polynomial sum)
    tp = table.timepts
    assert np.array_equal(back.K(tp[:-1]), table.K(tp[:-1]))
    assert np.abs(back.K(tp[-1]) - table.K_table[-1]).max() <= 1e-13 * np.abs(
        table.K_table).max()
    mid = 0.5 * (table.timepts[1:] + table.timepts[:-1])
    assert not np.array_equal(back.K(mid), table.K(mid))  # another rule
    back.save(path)  # and it is written again as the cubic table it is
    assert FiniteHorizonLQR.load(path).interpolation == "cubic_hermite"


def test_load_file_without_coordinates_is_full(tmp_path, table):
    path = tmp_path / "old.json"
    table.save(path)
    _rewrite(path, lambda doc: doc.pop("coordinates"))
    assert FiniteHorizonLQR.load(path).coordinates == "full"


def _rewrite(path, edit):
    """Apply ``edit`` to the document of a saved table (JSON or npz)."""
    path = str(path)
    if path.endswith(".json"):
        doc = json.loads(open(path).read())
        edit(doc)
        open(path, "w").write(json.dumps(doc))
        return
    with np.load(path, allow_pickle=False) as z:
        doc = dict(json.loads(str(z["meta"])))
        doc.update({k: z[k].tolist() for k in z.files if k != "meta"})
    edit(doc)
    arrays = {k: np.asarray(doc.pop(k)) for k in list(doc)
              if k in ("timepts", "S_table", "dS_table", "K_table", "dK_table",
                       "ddS_table", "ddK_table", "Q", "R", "Qf")}
    np.savez(path, meta=np.array(json.dumps(doc)), **arrays)


# ----------------------------------------------------------------------
# bad files: one GainFileError naming the file and the problem
# ----------------------------------------------------------------------
def _json_cases(good):
    def edit(fn):
        doc = json.loads(good)
        fn(doc)
        return json.dumps(doc)

    def setitem(k, v):
        return lambda d: d.__setitem__(k, v)

    tp = json.loads(good)["timepts"]
    return {
        "truncated": (good[: len(good) // 2], "not valid JSON"),
        "top-level list": ("[1, 2, 3]", "is a list"),
        "nested": ("[" * 100_000 + "]" * 100_000, "nested too deeply|is a list"),
        "params list": (edit(setitem("params", [1, 2])), "params must be"),
        "missing key": (edit(lambda d: d.pop("K_table")), "missing arrays K_table"),
        "missing meta": (edit(lambda d: d.pop("state_labels")),
                         "missing entries state_labels"),
        "foreign format": (edit(setitem("format", "other")), "format 'other'"),
        "NaN grid": (edit(setitem("timepts", [tp[0], math.nan] + tp[2:])).replace(
            "NaN", "NaN"), "timepts is not finite"),
        "unsorted grid": (edit(setitem("timepts", [tp[1], tp[0]] + tp[2:])),
                          "strictly increasing"),
        "string in table": (edit(lambda d: d["K_table"][0][0].__setitem__(0, "1")),
                            "K_table must hold real numbers"),
        "strings": (edit(setitem("Q", "abc")), "Q must hold real numbers"),
        "complex": (edit(setitem("R", {"re": 1})), "R must hold real numbers"),
        "ragged": (edit(setitem("S_table", [[1.0], [1.0, 2.0]])),
                   "S_table is not a rectangular|S_table must hold"),
        "bool": (edit(setitem("Qf", [[True]])), "Qf must hold real numbers"),
        "wrong shape": (edit(setitem("Q", [[1.0]])), "Q must have shape"),
        "labels": (edit(setitem("state_labels", "x")), "state_labels must be"),
        "bad option": (edit(setitem("extrapolate", "linear")),
                       "extrapolate must be one of"),
        "not SPD R": (edit(lambda d: d.__setitem__(
            "R", (-np.asarray(d["R"])).tolist())), "R must be symmetric positive"),
        "not text": (b"\xff\xfe\x00garbage", "not UTF-8"),
    }


def test_bad_json_files(tmp_path, table):
    good_path = tmp_path / "good.json"
    table.save(good_path)
    good = good_path.read_text()
    for label, (content, match) in _json_cases(good).items():
        path = tmp_path / "bad.json"
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
        with pytest.raises(GainFileError, match=match) as info:
            FiniteHorizonLQR.load(path)
        assert str(path) in str(info.value), label
        assert info.value.path == str(path) and info.value.problem
        assert "pickle" not in str(info.value)


def test_bad_npz_files(tmp_path, table):
    good = tmp_path / "good.npz"
    table.save(good)
    raw = good.read_bytes()
    cases = {
        "garbage": (b"this is no zip file at all" * 10, "not an .npz archive"),
        "empty": (b"", "is empty"),
        "truncated": (raw[: len(raw) // 2], "damaged or truncated"),
        "npy": (None, ".npy array"),
        "pickled": (None, "Python objects"),
        "no meta": (None, "no 'meta' entry"),
    }
    for label, (content, match) in cases.items():
        path = tmp_path / f"{label}.npz"
        if label == "npy":
            with open(path, "wb") as f:
                np.save(f, np.zeros(3))
        elif label == "pickled":
            np.savez(path, meta=np.array({"a": 1}, dtype=object))
        elif label == "no meta":
            np.savez(path, timepts=np.zeros(3))
        else:
            path.write_bytes(content)
        with pytest.raises(GainFileError, match=match) as info:
            FiniteHorizonLQR.load(path)
        assert str(path) in str(info.value), label
        assert "allow_pickle" not in str(info.value)
    # a damaged member inside a valid zip directory
    path = tmp_path / "member.npz"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("meta.npy", b"\x93NUMPY garbage")
    with pytest.raises(GainFileError, match=str(path)):
        FiniteHorizonLQR.load(path)


def test_gain_file_error_is_a_value_error():
    assert issubclass(GainFileError, ValueError)
    with pytest.raises(TypeError, match="path must be a str"):
        FiniteHorizonLQR.load(3)


# ----------------------------------------------------------------------
# export for embedded targets
# ----------------------------------------------------------------------
def test_export_csv(tmp_path, table):
    out = table.export(tmp_path / "gains.csv", rate=50.0)
    assert out.format == "csv" and out.interpolation == "linear"
    rows = (tmp_path / "gains.csv").read_text().splitlines()
    head = rows[0].split(",")
    assert head[0] == "t" and head[1] == "K[u[0]][s[0]]" and len(head) == 1 + 2 * 3
    data = np.array([[float(v) for v in r.split(",")] for r in rows[1:]])
    t = data[:, 0]
    # fixed rate from t0, T the last sample (2 s at 50 Hz: 101 samples)
    assert len(t) == 101 and t[0] == 0.0 and t[-1] == 2.0
    assert np.allclose(np.diff(t), 0.02, rtol=0, atol=1e-12)
    # values in round-trip form: bit-exact samples of K
    assert np.array_equal(data[:, 1:].reshape(-1, 2, 3), table.K(t))
    assert np.array_equal(out.timepts, t)
    # Hermite adds the slopes
    out = table.export(tmp_path / "h.csv", rate=50.0, interpolation="hermite")
    head = (tmp_path / "h.csv").read_text().splitlines()[0].split(",")
    assert len(head) == 1 + 2 * 2 * 3 and head[7] == "dK[u[0]][s[0]]"


def test_export_grid_with_a_partial_last_interval(tmp_path, table):
    out = table.export(tmp_path / "g.csv", rate=7.0)
    t = out.timepts
    assert t[-1] == 2.0 and np.allclose(np.diff(t[:-1]), 1 / 7.0, atol=1e-12)
    assert 0 < t[-1] - t[-2] < 1 / 7.0


def test_export_memory_and_error_report(tmp_path, table):
    lin = table.export(tmp_path / "a.h", rate=200.0)
    her = table.export(tmp_path / "b.h", rate=200.0, interpolation="hermite")
    flt = table.export(tmp_path / "c.h", rate=200.0, ctype="float")
    N, mn = 401, 2 * 3
    assert lin.nbytes == N * (8 + 8 * mn)
    assert her.nbytes == N * (8 + 16 * mn)
    assert flt.nbytes == N * (8 + 4 * mn)
    # the measured linear error obeys its h²/8 max|K̈| bound; Hermite is far
    # more accurate at the same rate
    assert 0 < lin.max_error <= lin.error_bound
    assert her.error_bound is None and her.max_error < 0.1 * lin.max_error
    text = (tmp_path / "a.h").read_text()
    assert "u = u_d(t) - K(t) s" in text and f"{lin.nbytes} bytes" in text


@pytest.mark.parametrize("kw, match", [
    (dict(rate=0.0), "rate must lie in"), (dict(rate="fast"), "rate must be a real"),
    (dict(rate=1e9), "more than"), (dict(rate=10, interpolation="cubic"),
                                    "interpolation must be one of"),
    (dict(rate=10, ctype="int"), "ctype must be one of"),
    (dict(rate=10, prefix="1x"), "prefix must be a C identifier"),
])
def test_export_bad_arguments(tmp_path, table, kw, match):
    with pytest.raises((TypeError, ValueError), match=match):
        table.export(tmp_path / "x.h", **kw)
    with pytest.raises(ValueError, match="cannot tell the export format"):
        table.export(tmp_path / "x.bin", rate=10.0)


CC = shutil.which("cc")
C_MAIN = r"""
#include <stdio.h>
#include <math.h>
#include "gains.h"
int main(void)
{
    double t;
    ltvgeo_gain_real K[LTVGEO_GAIN_NINPUTS][LTVGEO_GAIN_NSTATES];
    int i, j, status;
    while (scanf("%lf", &t) == 1) {
        status = ltvgeo_gain(t, K);
        printf("%d", status);
        for (i = 0; i < LTVGEO_GAIN_NINPUTS; ++i)
            for (j = 0; j < LTVGEO_GAIN_NSTATES; ++j)
                printf(" %.17g", K[i][j]);
        printf("\n");
    }
    printf("%d\n", ltvgeo_gain(NAN, K));
    return 0;
}
"""


@pytest.mark.skipif(CC is None, reason="no C compiler (cc) on PATH: the C "
                    "header export is not compiled and run here")
@pytest.mark.parametrize("interpolation, ctype", [
    ("linear", "double"), ("hermite", "double"), ("hermite", "float")])
def test_c_header_round_trip(tmp_path, table, interpolation, ctype):
    out = table.export(tmp_path / "gains.h", rate=100.0,
                       interpolation=interpolation, ctype=ctype)
    eps = np.finfo(np.float32 if ctype == "float" else float).eps
    (tmp_path / "main.c").write_text(C_MAIN)
    exe = tmp_path / "main"
    subprocess.run([CC, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic",
                    "-O2", "-o", str(exe), str(tmp_path / "main.c"), "-lm"],
                   check=True, cwd=tmp_path, capture_output=True)
    rng = np.random.default_rng(1)
    t = np.concatenate([rng.uniform(0.0, 2.0, 200), out.timepts[::17],
                        [-1.0, 2.0, 3.5]])
    run = subprocess.run([str(exe)], input="\n".join(repr(float(v)) for v in t),
                         capture_output=True, text=True, check=True)
    lines = run.stdout.splitlines()
    assert lines[-1] == "-1"  # NaN t: refused
    vals = np.array([[float(v) for v in ln.split()] for ln in lines[:-1]])
    status, K = vals[:, 0], vals[:, 1:].reshape(-1, 2, 3)
    assert np.array_equal(status, (t < 0) | (t > 2.0))  # outside: held, flagged
    # the C function computes what it documents (the Python twin of its
    # rule on the stored, possibly single-precision, samples), to round-off
    # of the O(1) gains (a few eps of the C type)
    from ltvgeo.lqr.files import interpolate

    tc = np.clip(t, 0.0, 2.0)
    Kt = table.K(out.timepts)
    dK = table._Ksp(out.timepts, 1).reshape(Kt.shape) \
        if interpolation == "hermite" else None
    if ctype == "float":
        Kt = Kt.astype(np.float32).astype(float)
        dK = None if dK is None else dK.astype(np.float32).astype(float)
    twin = interpolate(tc, out.timepts, Kt, dK)
    assert np.abs(K - twin).max() <= 8 * eps * np.abs(Kt).max()
    # and against the table itself: within the documented interpolation error
    # (the measured maximum, plus 20 % for points between the probes; the
    # linear bound h²/8 max|K̈| holds outright)
    err = np.abs(K - table.K(tc)).max()
    assert err <= 1.2 * out.max_error + 8 * eps * np.abs(Kt).max()
    if interpolation == "linear":
        assert err <= out.error_bound


def test_file_written_before_the_sign_change(tmp_path):
    # tests/data/gains_format1.json was written by ltvgeo at 5e1ffa3 (format
    # /1, u = u_d + K s) for ṡ = (A + 0.3 sin t I) s + B u, Q = R = Qf = I on
    # (0, 1): it loads with K = R⁻¹ Bᵀ S (the new sign), checked against its
    # own S and the model's B = [0, 1]ᵀ, to round-off
    import pathlib

    path = pathlib.Path(__file__).parent / "data" / "gains_format1.json"
    with pytest.warns(UserWarning, match="old gain sign"):
        lqr = FiniteHorizonLQR.load(path)
    B = np.array([[0.0], [1.0]])
    assert np.allclose(lqr.K_table, B.T @ lqr.S_table, rtol=0,
                       atol=1e-14 * np.abs(lqr.K_table).max())
    assert np.all(lqr.K(0.0) > 0)  # damping and stiffness feedback
    # saved again, it is a current file that loads without a warning
    lqr.save(tmp_path / "new.json")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        again = FiniteHorizonLQR.load(tmp_path / "new.json")
    assert np.array_equal(again.K_table, lqr.K_table)


def test_complex_table_in_npz_is_refused(tmp_path, table):
    path = tmp_path / "c.npz"
    table.save(path)
    _rewrite(path, lambda doc: doc.update(
        K_table=np.asarray(doc["K_table"]) * (1 + 1e-3j)))
    with pytest.raises(GainFileError, match="K_table must hold real numbers, "
                                            "it holds complex numbers"):
        FiniteHorizonLQR.load(path)
