"""Malformed gain files: each is one GainFileError naming the file and the
problem; nothing is ever unpickled (issue 13)."""

import json
import os
import pickle
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltvgeo import FiniteHorizonLQR, GainFileError
from ltvgeo.testing import assert_gain_table_equal

from .conftest import refused


@pytest.fixture(scope="module")
def saved(p3d, tmp_path_factory):
    d = tmp_path_factory.mktemp("gains")
    npz = p3d.lqr.save(str(d / "good.npz"))
    js = p3d.lqr.save(str(d / "good.json"))
    doc = json.loads(Path(js).read_text())
    return types_ns(dir=d, npz=npz, json=js, doc=doc)


def types_ns(**kw):
    import types
    return types.SimpleNamespace(**kw)


def _write(path, data: bytes):
    with open(path, "wb") as f:
        f.write(data)
    return str(path)


def _load_refused(path, what):
    err = refused(GainFileError, what, FiniteHorizonLQR.load, path)
    assert os.path.basename(str(path)) in str(err)
    assert "allow_pickle" not in str(err)  # never an invitation to unpickle
    return err


# ----------------------------------------------------------------------
# damaged files
# ----------------------------------------------------------------------
def test_truncated_npz(saved, tmp_path):
    data = Path(saved.npz).read_bytes()
    _load_refused(_write(tmp_path / "t.npz", data[: len(data) // 2]), "truncated")


def test_empty_npz(tmp_path):
    _load_refused(_write(tmp_path / "e.npz", b""), "empty")


def test_empty_json(tmp_path):
    _load_refused(_write(tmp_path / "e.json", b""), "empty")


def test_garbage_bytes_as_npz(tmp_path):
    _load_refused(_write(tmp_path / "g.npz", os.urandom(64) + b"\x00" * 8), "npz")


def test_pickle_file_is_never_unpickled(tmp_path):
    class Boom:
        def __reduce__(self):
            return (os.remove, (str(tmp_path / "canary"),))

    (tmp_path / "canary").write_text("alive")
    _write(tmp_path / "p.npz", pickle.dumps(Boom()))
    _load_refused(str(tmp_path / "p.npz"), "npz")
    assert (tmp_path / "canary").exists()


def test_npz_with_object_arrays(tmp_path, saved):
    with np.load(saved.npz) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["K_table"] = np.array([{"a": 1}], dtype=object)
    path = str(tmp_path / "obj.npz")
    np.savez(path, **arrays)
    _load_refused(path, "pickled|objects")


def test_npy_file(tmp_path):
    path = str(tmp_path / "a.npz")
    with open(path, "wb") as f:
        np.save(f, np.eye(3))
    _load_refused(path, "npy")


def test_truncated_json(saved, tmp_path):
    text = Path(saved.json).read_text()
    _load_refused(_write(tmp_path / "t.json", text[: len(text) // 2].encode()),
                  "JSON|truncated")


def test_not_utf8_json(tmp_path):
    _load_refused(_write(tmp_path / "b.json", b"\xff\xfe\x00garbage"), "UTF-8")


def test_top_level_json_list(tmp_path):
    _load_refused(_write(tmp_path / "l.json", b"[1, 2, 3]"), "list")


def test_deeply_nested_json(tmp_path):
    _load_refused(_write(tmp_path / "n.json", b"[" * 100000 + b"]" * 100000),
                  "nested|list")


def test_npz_without_meta(tmp_path):
    path = str(tmp_path / "nometa.npz")
    np.savez(path, timepts=np.arange(3.0))
    _load_refused(path, "meta")


# ----------------------------------------------------------------------
# well-formed JSON, wrong content
# ----------------------------------------------------------------------
def _mutated(saved, tmp_path, fn, name="m.json"):
    doc = json.loads(json.dumps(saved.doc))
    fn(doc)
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return str(path)


MUTATIONS = {
    "missing-K_table": (lambda d: d.pop("K_table"), "K_table"),
    "missing-timepts": (lambda d: d.pop("timepts"), "timepts"),
    "missing-format": (lambda d: d.pop("format"), "format"),
    "missing-params": (lambda d: d.pop("params"), "params"),
    "params-list": (lambda d: d.update(params=[1, 2]), "params"),
    "params-str": (lambda d: d.update(params="m=1"), "params"),
    "format-other": (lambda d: d.update(format="other/9"), "format"),
    "labels-ints": (lambda d: d.update(state_labels=list(range(6))), "state_labels"),
    "labels-short": (lambda d: d.update(state_labels=["a"]), "state_labels|S_table"),
    "timepts-nan": (lambda d: d["timepts"].__setitem__(1, float("nan")), "timepts"),
    "timepts-unsorted": (lambda d: d["timepts"].reverse(), "timepts"),
    "timepts-repeated": (lambda d: d["timepts"].__setitem__(1, d["timepts"][0]),
                         "timepts"),
    "timepts-one": (lambda d: d.update(timepts=[0.0]), "timepts"),
    "timepts-str": (lambda d: d["timepts"].__setitem__(0, "zero"), "timepts"),
    "K-strings": (lambda d: d.update(K_table="abc"), "K_table"),
    "K-complex": (lambda d: d.update(K_table={"real": 1, "imag": 2}), "K_table"),
    "K-ragged": (lambda d: d["K_table"][0].pop(), "K_table"),
    "K-bool": (lambda d: d.update(K_table=[[[True]]]), "K_table"),
    "K-empty": (lambda d: d.update(K_table=[]), "K_table"),
    "K-wrong-shape": (lambda d: d.update(K_table=d["K_table"][:-1]), "K_table"),
    "S-inf": (lambda d: d["S_table"][0][0].__setitem__(0, float("inf")), "S_table"),
    "Q-nested-str": (lambda d: d["Q"][0].__setitem__(0, "1.0"), r"\bQ\b"),
    "R-shape": (lambda d: d.update(R=[[1.0]]), r"\bR\b"),
    "extrapolate-bogus": (lambda d: d.update(extrapolate="wrap"), "extrapolate"),
    "interpolation-bogus": (lambda d: d.update(interpolation="spline"),
                            "interpolation"),
    "coordinates-bogus": (lambda d: d.update(coordinates="half"), "coordinates"),
    "method-int": (lambda d: d.update(method=3), "method"),
}


@pytest.mark.parametrize("kind", sorted(MUTATIONS))
def test_malformed_content(saved, tmp_path, kind):
    fn, what = MUTATIONS[kind]
    _load_refused(_mutated(saved, tmp_path, fn), what)


def test_json_nan_literal_is_refused(saved, tmp_path):
    doc = dict(saved.doc, timepts=[saved.doc["timepts"][0], float("nan"),
                                   *saved.doc["timepts"][2:]])
    path = _write(tmp_path / "nan.json", json.dumps(doc).encode())  # NaN literal
    _load_refused(path, "timepts|finite|NaN")


def test_complex_K_table_in_npz(saved, tmp_path):
    with np.load(saved.npz) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["K_table"] = arrays["K_table"] * (1 + 1j)
    path = str(tmp_path / "c.npz")
    np.savez(path, **arrays)
    _load_refused(path, "K_table")


# ----------------------------------------------------------------------
# names and round trips
# ----------------------------------------------------------------------
def test_save_then_load_without_suffix_round_trips(p3d, tmp_path):
    base = str(tmp_path / "gains")
    written = p3d.lqr.save(base)
    assert written == base + ".npz"
    assert_gain_table_equal(FiniteHorizonLQR.load(base), p3d.lqr)


@pytest.mark.parametrize("suffix", [".npz", ".json", ".NPZ"])
def test_round_trip_is_bit_exact(p3d, tmp_path, suffix):
    path = p3d.lqr.save(str(tmp_path / ("g" + suffix)))
    assert_gain_table_equal(FiniteHorizonLQR.load(path), p3d.lqr)


def test_missing_file_names_it(tmp_path):
    refused(FileNotFoundError, "nope", FiniteHorizonLQR.load, str(tmp_path / "nope"))


@pytest.mark.parametrize("path, exc", [(3, TypeError), (None, TypeError),
                                       (["a"], TypeError)])
def test_path_type(p3d, path, exc):
    refused(exc, "path", FiniteHorizonLQR.load, path)
    refused(exc, "path", p3d.lqr.save, path)


def test_save_into_missing_directory(p3d, tmp_path):
    refused((FileNotFoundError, ValueError, OSError), "missing",
            p3d.lqr.save, str(tmp_path / "missing" / "g.npz"))


# ----------------------------------------------------------------------
# generated damage
# ----------------------------------------------------------------------
@settings(max_examples=25)
@given(st.binary(max_size=300))
def test_random_bytes(tmp_path_factory, data):
    path = str(tmp_path_factory.mktemp("rb") / "r.npz")
    _write(path, data)
    _load_refused(path, "r.npz")


@settings(max_examples=25)
@given(cut=st.floats(0.0, 0.999), flip=st.integers(0, 10**6))
def test_damaged_npz(saved, tmp_path_factory, cut, flip):
    data = bytearray(Path(saved.npz).read_bytes())
    i = flip % len(data)
    data[i] ^= 0xFF
    data = bytes(data[: max(1, int(cut * len(data)))])
    path = _write(tmp_path_factory.mktemp("dn") / "d.npz", data)
    try:
        lqr = FiniteHorizonLQR.load(path)
    except GainFileError as err:
        assert "d.npz" in str(err)
    else:  # a flip in padding may leave a valid table: then it is a table
        assert np.isfinite(lqr.K(lqr.timepts[0])).all()


JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.floats(allow_nan=False) | st.text(max_size=5),
    lambda kids: st.lists(kids, max_size=3) | st.dictionaries(st.text(max_size=5),
                                                              kids, max_size=3),
    max_leaves=10)


@settings(max_examples=30)
@given(key=st.sampled_from(["timepts", "K_table", "S_table", "Q", "R", "params",
                            "state_labels", "format", "extrapolate"]),
       value=JSON_VALUES)
def test_random_json_entries(saved, tmp_path_factory, key, value):
    doc = dict(saved.doc, **{key: value})
    path = tmp_path_factory.mktemp("rj") / "j.json"
    path.write_text(json.dumps(doc))
    try:
        FiniteHorizonLQR.load(str(path))
    except GainFileError as err:
        assert "j.json" in str(err)
