"""Geometry primitives: every bad argument is refused, by name (issue 13)."""

import numpy as np
import pytest

import ltvgeo
from ltvgeo import geometry as g

from .conftest import finite, refused

R0 = ltvgeo.so3_exp(np.array([0.3, -0.2, 0.5]))
Q0 = np.array([0.0, 0.6, 0.8])
W0 = np.array([0.1, 0.2, 0.3])

# (function, positional template, argument names in order, kinds of arguments)
ENTRIES = {
    "hat": (g.hat, (W0,), ("v",), ("vec",)),
    "vee": (g.vee, (ltvgeo.hat(W0),), ("M",), ("skew",)),
    "so3_exp": (g.so3_exp, (W0,), ("w",), ("vec",)),
    "so3_log": (g.so3_log, (R0,), ("R",), ("rot",)),
    "so3_error": (g.so3_error, (R0, np.eye(3)), ("R", "R_d"), ("rot", "rot")),
    "psi_so3": (g.psi_so3, (R0, np.eye(3)), ("R", "R_d"), ("rot", "rot")),
    "so3_transport": (g.so3_transport, (R0, np.eye(3), W0),
                      ("R", "R_d", "Omega_d"), ("rot", "rot", "vec")),
    "s2_error": (g.s2_error, (Q0, np.array([0, 0, 1.0])), ("q", "q_d"),
                 ("unit", "unit")),
    "psi_s2": (g.psi_s2, (Q0, np.array([0, 0, 1.0])), ("q", "q_d"),
               ("unit", "unit")),
    "s2_transport": (g.s2_transport, (Q0, W0), ("q", "omega_d"), ("unit", "vec")),
    "check_rotation": (g.check_rotation, (R0,), ("R",), ("rot",)),
    "check_unit": (g.check_unit, (Q0,), ("q",), ("unit",)),
}

NAN3 = np.array([np.nan, 0.0, 0.0])
BAD = {
    # kind of bad value: (value, exception)
    "vec": {
        "str": ("abc", TypeError), "none": (None, TypeError),
        "short": (np.ones(2), ValueError), "3x2": (np.ones((3, 2)), ValueError),
        "nan": (NAN3, ValueError), "inf": (np.array([np.inf, 0, 0]), ValueError),
        "object": (np.array([1, "a", 0], dtype=object), TypeError),
        "ragged": ([[1.0, 2.0], [3.0]], TypeError),
    },
    "rot": {
        "str": ("abc", TypeError), "none": (None, TypeError),
        "det-1": (np.diag([1.0, 1.0, -1.0]), ValueError),
        "2I": (2 * np.eye(3), ValueError), "ones": (np.ones((3, 3)), ValueError),
        "nan": (np.full((3, 3), np.nan), ValueError),
        "inf": (np.diag([np.inf, 1.0, 1.0]), ValueError),
        "2x2": (np.eye(2), ValueError), "vector": (np.ones(9), ValueError),
        "complex": (np.eye(3) * (1 + 0j) + 1j * 1e-3, TypeError),
    },
    "unit": {
        "str": ("abc", TypeError), "none": (None, TypeError),
        "norm2": (np.array([0.0, 0.0, 2.0]), ValueError),
        "3e3": (np.array([0.0, 0.0, 3.0]), ValueError),
        "zero": (np.zeros(3), ValueError), "nan": (NAN3, ValueError),
        "short": (np.array([0.6, 0.8]), ValueError),
        "complex": (np.array([0, 0, 1.0 + 1j]), TypeError),
    },
    "skew": {
        "ones": (np.ones((3, 3)), ValueError), "nan": (np.full((3, 3), np.nan),
                                                       ValueError),
        "vector": (np.ones(3), ValueError), "str": ("abc", TypeError),
        "ragged": ([[0, 1, 2], [1, 0]], TypeError),
    },
}


def _cases():
    for fname, (fn, template, names, kinds) in ENTRIES.items():
        for pos, (name, kind) in enumerate(zip(names, kinds)):
            for bad, (value, exc) in BAD[kind].items():
                yield pytest.param(fn, template, pos, name, value, exc,
                                   id=f"{fname}-{name}-{bad}")


@pytest.mark.parametrize("fn, template, pos, name, value, exc", list(_cases()))
def test_bad_argument(fn, template, pos, name, value, exc):
    args = list(template)
    args[pos] = value
    refused(exc, rf"\b{name}\b", fn, *args)


@pytest.mark.parametrize("fname", sorted(ENTRIES))
def test_unknown_keyword(fname):
    fn, template, _, _ = ENTRIES[fname]
    refused(TypeError, "bogus", fn, *template, bogus=1)


@pytest.mark.parametrize("fname", ["hat", "so3_exp", "so3_log", "so3_error",
                                   "s2_error", "psi_s2"])
def test_check_flag_must_be_bool(fname):
    fn, template, _, _ = ENTRIES[fname]
    refused(TypeError, "check", fn, *template, check="yes")


@pytest.mark.parametrize("fn, name", [
    (g.is_rotation, "tol"), (g.is_unit, "tol"),
])
@pytest.mark.parametrize("tol, exc", [(-1.0, ValueError), ("a", TypeError),
                                      (np.nan, ValueError)])
def test_bad_tolerance(fn, name, tol, exc):
    arg = R0 if fn is g.is_rotation else Q0
    refused(exc, name, fn, arg, tol=tol)


@pytest.mark.parametrize("tol", [np.float32(1e-6), np.float64(1e-6), np.array(1e-6)])
def test_numpy_scalar_tolerances_accepted(tol):
    assert g.is_rotation(R0, tol=tol) and g.is_unit(Q0, tol=tol)
    finite(g.check_rotation(R0, tol=tol))
    finite(g.check_unit(Q0, tol=tol))


@pytest.mark.parametrize("dtype", [np.float32, np.float16, np.int64])
def test_other_real_dtypes_accepted(dtype):
    w = np.array([1, 0, 0], dtype=dtype)
    finite(g.so3_exp(w))
    finite(g.hat(w))


@pytest.mark.parametrize("fn", [g.hat, g.so3_exp])
def test_complex_vectors_accepted(fn):
    # the maps are analytic: complex points are how derivatives are taken
    out = fn(np.array([0.1j, 0.2, 0.0]))
    assert np.iscomplexobj(out) and np.isfinite(out).all()


def test_batch_with_one_bad_member_names_it():
    Rs = np.stack([R0, R0, 2 * np.eye(3)])
    err = refused(ValueError, r"\bR\b", g.so3_log, Rs)
    assert "2" in str(err)


def test_fast_path_skips_checks():
    # check=False is the documented inner-loop path: no validation, no error
    out = g.so3_log(R0, check=False)
    assert np.allclose(g.so3_exp(out), R0, atol=1e-14)
