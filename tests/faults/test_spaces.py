"""Spaces and components: constructors and maps refuse bad input by name."""

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ltvgeo
from ltvgeo import S1, S2, SO3, Euclidean, ProductSpace

from .conftest import finite, refused

SPACE = ProductSpace([Euclidean("x"), S2("q"), SO3("R")])
XD = SPACE.retract(np.r_[np.zeros(6), 0, 0, 1.0, np.zeros(3), np.eye(3).ravel(),
                         np.zeros(3)], 0.1 * np.ones(SPACE.nerror))
S = 0.01 * np.ones(SPACE.nerror)


def _x_with(component_slice, value):
    x = XD.copy()
    x[component_slice] = value
    return x


Q_SLICE = slice(6, 9)
R_SLICE = slice(12, 21)
OFF = {  # states off the manifold or malformed, by kind
    "q-norm3": (_x_with(Q_SLICE, [0, 0, 3.0]), ValueError, r"\bq\b"),
    "q-zero": (_x_with(Q_SLICE, [0, 0, 0.0]), ValueError, r"\bq\b"),
    "R-2I": (_x_with(R_SLICE, 2 * np.eye(3).ravel()), ValueError, r"\bR\b"),
    "R-det-1": (_x_with(R_SLICE, np.diag([1.0, 1, -1]).ravel()), ValueError,
                r"\bR\b"),
    "nan": (_x_with(slice(0, 1), np.nan), ValueError, "finite"),
    "short": (XD[:-1], ValueError, str(SPACE.nstates)),
    "str": ("abc", TypeError, "array"),
    "complex": (XD * (1 + 1j), TypeError, "real"),
}
ARG = {"retract": "x_d", "error": r"\bx\b", "error_xd": "x_d", "validate": r"\bx\b",
       "constraint": "x_d", "metrics": r"\bx\b"}


@pytest.mark.parametrize("kind", sorted(OFF))
@pytest.mark.parametrize("method, build", [
    ("retract", lambda x: (x, S)),
    ("error", lambda x: (x, XD)),
    ("error_xd", lambda x: (XD, x)),
    ("validate", lambda x: (x,)),
    ("constraint", lambda x: (x,)),
    ("metrics", lambda x: (x, XD)),
])
def test_states_refused(method, build, kind):
    value, exc, arg = OFF[kind]
    if kind == "complex" and method == "constraint":
        # constraint is analytic in x_d: complex steps are admitted
        assert np.iscomplexobj(finite(SPACE.constraint(value)))
        return
    fn = getattr(SPACE, method.replace("_xd", ""))
    err = refused(exc, ARG[method], fn, *build(value))
    assert kind == "str" or arg in ("finite", "real") or \
        re.search(arg, str(err))


@pytest.mark.parametrize("s, exc, arg", [
    (np.full(SPACE.nerror, np.nan), ValueError, r"\bs\b"),
    (np.ones(5), ValueError, r"\bs\b"),
    ("abc", TypeError, r"\bs\b"),
    (np.ones(SPACE.nerror) * 1j, TypeError, r"\bs\b"),
    (np.r_[np.inf, np.zeros(SPACE.nerror - 1)], ValueError, r"\bs\b"),
])
@pytest.mark.parametrize("method", ["retract", "tangent"])
def test_bad_variation(method, s, exc, arg):
    refused(exc, arg, getattr(SPACE, method), XD, s)


@pytest.mark.parametrize("x, exc, arg", [
    (_x_with(Q_SLICE, [0, 0, 0.0]), ValueError, r"\bq\b"),
    (_x_with(slice(0, 1), np.nan), ValueError, "finite"),
    (_x_with(R_SLICE, np.zeros(9)), ValueError, r"\bR\b"),
    ("abc", TypeError, "real array"),
])
def test_project_refuses_unprojectable(x, exc, arg):
    refused(exc, arg, SPACE.project, x)


def test_project_maps_near_states_back():
    x = _x_with(Q_SLICE, [0, 0, 1.2])
    finite(SPACE.validate(SPACE.project(x)))


@pytest.mark.parametrize("tol, exc", [(-1.0, ValueError), ("a", TypeError),
                                      (np.nan, ValueError)])
def test_validate_tolerance(tol, exc):
    refused(exc, "tol", SPACE.validate, XD, tol=tol)


@pytest.mark.parametrize("cls", [Euclidean, S2, SO3, S1])
@pytest.mark.parametrize("name, exc", [(3, TypeError), (None, TypeError),
                                       ("", ValueError)])
def test_component_names(cls, name, exc):
    refused(exc, "name", cls, name)


@pytest.mark.parametrize("cls", [Euclidean, S2, SO3, S1])
def test_component_velocity_name(cls):
    refused(TypeError, "velocity", cls, "a", velocity=3)


@pytest.mark.parametrize("dim, exc", [(0, ValueError), (-1, ValueError),
                                      (2.5, TypeError), ("3", TypeError),
                                      (True, TypeError)])
def test_euclidean_dim(dim, exc):
    refused(exc, "dim", Euclidean, "x", dim=dim)


def test_euclidean_numpy_dim_accepted():
    assert ProductSpace([Euclidean("x", dim=np.int64(2))]).nstates == 4


@pytest.mark.parametrize("components, exc, arg", [
    ([], ValueError, "components"),
    ("abc", TypeError, "components"),
    ([S2("q"), "R"], TypeError, "components"),
    ([S2("q"), S2("q")], ValueError, "q"),
    (None, TypeError, "components"),
])
def test_product_space(components, exc, arg):
    refused(exc, arg, ProductSpace, components)


@pytest.mark.parametrize("convention", ["bogus", 3])
def test_error_convention(convention):
    exc = TypeError if convention == 3 else ValueError
    refused(exc, "convention", SPACE.error, XD, XD, convention=convention)


@pytest.mark.parametrize("name, exc", [("nope", ValueError), (3, TypeError)])
def test_component_lookup(name, exc):
    refused((KeyError, ValueError, TypeError), "nope|name|3", SPACE.component, name)


def test_error_retract_round_trip_is_finite():
    finite(SPACE.error(SPACE.retract(XD, S), XD))
    assert isinstance(ltvgeo.ProductSpace, type)


# ----------------------------------------------------------------------
# generated states: on the manifold they map to finite values, off it
# (beyond STATE_TOL) they are refused naming the component
# ----------------------------------------------------------------------
@settings(max_examples=40)
@given(scale=st.floats(-3.0, 3.0), which=st.sampled_from(["q", "R"]),
       entry=st.integers(0, 8))
def test_generated_off_manifold_states(scale, which, entry):
    x = XD.copy()
    sl = Q_SLICE if which == "q" else R_SLICE
    x[sl.start + entry % (sl.stop - sl.start)] += scale
    off = np.abs(SPACE.project(x, check=False) - x).max() if np.linalg.norm(
        x[Q_SLICE]) > 0 else 1.0
    if off <= 1e-6:
        finite(SPACE.error(x, XD))
    elif off > 1e-2:
        refused(ValueError, rf"\({which}\)", SPACE.error, x, XD)


@settings(max_examples=30)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64),
                min_size=SPACE.nerror, max_size=SPACE.nerror))
def test_generated_variations(values):
    s = np.array(values)
    if not np.isfinite(s).all():
        refused(ValueError, r"\bs\b", SPACE.retract, XD, s)
        return
    try:
        out = SPACE.retract(XD, s)
    except ValueError as err:  # only when the retraction overflows
        assert "s is too large" in str(err) and np.abs(s).max() > 1e150
    else:
        assert np.isfinite(out).all()
