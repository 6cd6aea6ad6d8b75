"""Derivatives of flat outputs, Jets and the testing assertions: bad input
refused by name."""

import numpy as np
import pytest

from ltvgeo import FlatOutput, Jet, derivatives, taylor_coefficients
from ltvgeo.taylor import TaylorError
from ltvgeo.testing import (
    assert_linearization_valid,
    assert_on_manifold,
    assert_state_constrained_controllable,
    assert_tracks,
)

from .conftest import finite, refused


@pytest.mark.parametrize("fn", [taylor_coefficients, derivatives])
@pytest.mark.parametrize("args, kw, exc, arg", [
    (("abc", 0.0, 3), {}, TypeError, r"\bf\b"),
    ((np.sin, 0.0, -1), {}, ValueError, "order"),
    ((np.sin, 0.0, 2.5), {}, TypeError, "order"),
    ((np.sin, 0.0, 500), {}, ValueError, "order"),
    ((np.sin, np.nan, 3), {}, ValueError, r"\bt\b"),
    ((np.sin, "a", 3), {}, TypeError, r"\bt\b"),
    ((np.sin, 0.0, 3), dict(radius=-1.0), ValueError, "radius"),
    ((np.sin, 0.0, 3), dict(npoints=3.5), TypeError, "npoints"),
    ((np.sin, 0.0, 3), dict(adapt="yes"), TypeError, "adapt"),
    ((np.sin, 0.0, 3), dict(bogus=1), TypeError, "bogus"),
])
def test_taylor_arguments(fn, args, kw, exc, arg):
    refused(exc, arg, fn, *args, **kw)


def test_nan_callable_is_named():
    refused((TaylorError, ValueError), "finite|NaN|nan",
            taylor_coefficients, lambda t: np.nan * t, 0.5, 3)


def test_non_analytic_callable_is_named():
    # np.abs is not analytic: no complex evaluation gives its derivatives
    refused((TaylorError, TypeError, ValueError), "analytic|complex",
            taylor_coefficients, lambda t: np.abs(np.real(t)) + 0 * t, 0.5, 3)


def test_numpy_order_accepted():
    finite(taylor_coefficients(np.sin, 0.5, np.int64(3)))


@pytest.mark.parametrize("coeffs, exc", [("abc", TypeError), (None, TypeError),
                                         (np.ones((0,)), ValueError)])
def test_jet(coeffs, exc):
    refused(exc, "coeffs|Jet", Jet, coeffs)


@pytest.mark.parametrize("op", ["reciprocal", "sqrt", "log"])
def test_jet_singular_points(op):
    import ltvgeo.taylor as tl
    refused((ValueError, ZeroDivisionError), "0|zero", getattr(tl, op),
            Jet(np.array([0.0, 1.0, 0.0])))


@pytest.mark.parametrize("kw, exc, arg", [
    (dict(f="abc"), TypeError, r"\bf\b"), (dict(derivs="abc"), TypeError, "derivs"),
    (dict(shape=-1), ValueError, "shape"), (dict(jet="yes"), TypeError, "jet"),
])
def test_flat_output(kw, exc, arg):
    args = dict(f=np.sin)
    args.update(kw)
    refused(exc, arg, FlatOutput, args.pop("f"), **args)


# ----------------------------------------------------------------------
# ltvgeo.testing
# ----------------------------------------------------------------------
@pytest.mark.parametrize("args, kw, exc, arg", [
    (("abc", "space"), {}, TypeError, r"\bx\b"),
    (("x0", "abc"), {}, TypeError, "space"),
    (("x0", "space"), dict(atol=-1.0), ValueError, "atol"),
    (("x0", "space"), dict(atol="a"), TypeError, "atol"),
])
def test_assert_on_manifold_arguments(p3d, args, kw, exc, arg):
    named = {"x0": p3d.x0, "space": p3d.plant.space}
    args = [named.get(a, a) if isinstance(a, str) else a for a in args]
    refused(exc, arg, assert_on_manifold, *args, **kw)


@pytest.mark.parametrize("kw, exc, arg", [
    (dict(metric="bogus"), AssertionError, "bogus"),  # the response lacks it
    (dict(metric=3), TypeError, "metric"),
    (dict(below=-1.0), ValueError, "below"), (dict(below="a"), TypeError, "below"),
    (dict(after=5.0), ValueError, "after"),
])
def test_assert_tracks_arguments(p3d, kw, exc, arg):
    from ltvgeo import simulate
    resp = simulate(p3d.plant, p3d.lqr, p3d.x0, dt=0.01)
    args = dict(metric="psi_R", below=1e-3)
    args.update(kw)
    refused(exc, arg, assert_tracks, resp, args.pop("metric"), args.pop("below"),
            **args)


def test_assert_tracks_response_type():
    refused(TypeError, "response", assert_tracks, "x", "psi_R", 1e-3)


def test_assert_state_constrained_controllable_arguments(sph):
    refused(ValueError, "times|t", assert_state_constrained_controllable, sph.ltv,
            [5.0])
    refused(TypeError, "ltv", assert_state_constrained_controllable, "x", [0.0])


def test_assert_linearization_valid_arguments(sph):
    refused(TypeError, "bogus", assert_linearization_valid, sph.plant, sph.ref,
            bogus=1)
