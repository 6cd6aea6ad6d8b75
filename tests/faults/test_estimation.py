"""VariationEKF, measurement models and consistency tools: bad input
refused by name; a refused update leaves the filter as it was."""

import numpy as np
import pytest

from ltvgeo import FilterDivergence, SphericalPendulum, VariationEKF
from ltvgeo.estimation import (
    Measurement,
    body_vector,
    chi2_bounds,
    direction,
    full_state,
    gyroscope,
    nees,
    point_position,
)

from .conftest import finite, refused

SP = SphericalPendulum()
X0 = np.r_[0.0, 0.0, -1.0, 0.0, 0.0, 0.0]


def sensor():
    return point_position(SP, {"q": 1.0})


def ekf(**kw):
    args = dict(plant=SP, measurement=sensor(), process_noise=0.01,
                measurement_noise=0.02, x0=X0, P0=0.1 * np.eye(6), dt=0.01)
    args.update(kw)
    return VariationEKF(args.pop("plant"), args.pop("measurement"),
                        args.pop("process_noise"), args.pop("measurement_noise"),
                        **args)


@pytest.mark.parametrize("kw, exc, arg", [
    (dict(plant="x"), TypeError, "plant"),
    (dict(measurement="x"), TypeError, "measurement"),
    (dict(process_noise=-1.0), ValueError, "process_noise"),
    (dict(process_noise=np.nan), ValueError, "process_noise"),
    (dict(process_noise="a"), TypeError, "process_noise"),
    (dict(process_noise=np.ones((2, 2))), ValueError, "process_noise"),
    (dict(measurement_noise=-1.0), ValueError, "noise"),
    (dict(measurement_noise="a"), TypeError, "noise"),
    (dict(x0=np.r_[0, 0, 2.0, 0, 0, 0]), ValueError, "x0"),
    (dict(x0=np.ones(5)), ValueError, "x0"),
    (dict(x0=np.full(6, np.nan)), ValueError, "x0"),
    (dict(x0="abc"), TypeError, "x0"),
    (dict(P0=-np.eye(6)), ValueError, "P0"),
    (dict(P0=np.ones((6, 6)) + np.diag(np.arange(6.0)) * 0 - 2 * np.eye(6)),
     ValueError, "P0"),
    (dict(P0=np.eye(5)), ValueError, "P0"),
    (dict(P0=np.eye(6) * 1j), TypeError, "P0"),
    (dict(dt=-0.01), ValueError, r"\bdt\b"), (dict(dt="a"), TypeError, r"\bdt\b"),
    (dict(t0=np.nan), ValueError, "t0"),
    (dict(method="bogus"), ValueError, "method"),
    (dict(max_step=0.0), ValueError, "max_step"),
    (dict(linearization="bogus"), ValueError, "linearization"),
    (dict(max_nis=-1.0), ValueError, "max_nis"),
    (dict(bogus=1), TypeError, "bogus"),
])
def test_constructor(kw, exc, arg):
    refused(exc, arg, ekf, **kw)


@pytest.mark.parametrize("u, dt, exc, arg", [
    (np.zeros(2), None, ValueError, r"\bu\b"), ("abc", None, TypeError, r"\bu\b"),
    (np.full(3, np.nan), None, ValueError, r"\bu\b"),
    (np.zeros(3), -0.1, ValueError, r"\bdt\b"),
    (np.zeros(3), "a", TypeError, r"\bdt\b"),
    (np.zeros(3), np.inf, ValueError, r"\bdt\b"),
])
def test_predict(u, dt, exc, arg):
    f = ekf()
    x, P = f.x, f.P
    refused(exc, arg, f.predict, u, dt)
    assert np.array_equal(f.x, x) and np.array_equal(f.P, P)


@pytest.mark.parametrize("y, sensor_name, exc, arg", [
    (np.ones(2), None, ValueError, r"\by\b|position"),
    (np.array([np.nan, 0, -1.0]), None, ValueError, r"\by\b|position"),
    ("abc", None, TypeError, r"\by\b|position"),
    (np.zeros(3), "bogus", ValueError, "bogus"),
    (np.zeros(3), 3, TypeError, "sensor"),
    ({"bogus": np.zeros(3)}, None, ValueError, "bogus"),
])
def test_update(y, sensor_name, exc, arg):
    f = ekf()
    f.predict(np.zeros(3))
    x, P = f.x, f.P
    refused(exc, arg, f.update, y, sensor_name)
    assert np.array_equal(f.x, x) and np.array_equal(f.P, P)


def test_wild_measurement_is_a_filter_divergence():
    f = ekf(max_nis=20.0)
    f.predict(np.zeros(3))
    x = f.x
    err = refused(FilterDivergence, "NIS|nis|position", f.update, np.array([5.0, 5, 5]))
    assert np.isfinite(err.nis) and err.nis > err.bound
    assert np.array_equal(f.x, x)


@pytest.mark.parametrize("fn, args, kw, exc, arg", [
    (point_position, (SP, {"bogus": 1.0}), {}, ValueError, "bogus"),
    (point_position, (SP, "q"), {}, TypeError, "terms"),
    (point_position, (SP, {"q": 1.0}), dict(noise=-1.0), ValueError, "noise"),
    (point_position, (SP, {"q": 1.0}), dict(rate=0.0), ValueError, "rate"),
    (point_position, (SP, {"q": 1.0}), dict(name=""), ValueError, "name"),
    (direction, (SP, "bogus"), {}, ValueError, "bogus"),
    (direction, (SP, "q"), dict(noise="a"), TypeError, "noise"),
    (body_vector, (SP, "q", [1.0, 0, 0]), {}, ValueError, r"\bq\b|attitude"),
    (gyroscope, (SP,), {}, ValueError, r"\bR\b|attitude"),
    (full_state, (SP,), dict(noise=-np.eye(6)), ValueError, "noise"),
    (full_state, ("plant",), {}, TypeError, "plant"),
    (Measurement, ("h",), {}, TypeError, r"\bh\b"),
    (Measurement, (lambda x: x,), dict(space="bogus"), ValueError, "space"),
    (Measurement, (lambda x: x,), dict(space=3), TypeError, "space"),
    (Measurement, (lambda x: x,), dict(noise=np.ones((2, 3))), ValueError, "noise"),
    (Measurement, (lambda x: x,), dict(rate=-1.0), ValueError, "rate"),
])
def test_measurement_models(fn, args, kw, exc, arg):
    refused(exc, arg, fn, *args, **kw)


@pytest.mark.parametrize("args, exc, arg", [
    ((np.ones(5), X0, np.eye(6)), ValueError, r"\bx\b"),
    ((X0, "abc", np.eye(6)), TypeError, "x_hat"),
    ((X0, X0, np.eye(5)), ValueError, r"\bP\b"),
    ((X0, X0, np.full((6, 6), np.nan)), ValueError, r"\bP\b"),
    ((np.r_[0, 0, 2.0, 0, 0, 0], X0, np.eye(6)), ValueError, r"\bx\b"),
])
def test_nees(args, exc, arg):
    refused(exc, arg, nees, SP.space, *args)


def test_nees_is_finite_on_good_input():
    finite(nees(SP.space, X0, X0, 0.01 * np.eye(6)))


@pytest.mark.parametrize("args, exc, arg", [
    ((0,), ValueError, "dof"), ((2.5,), TypeError, "dof"), ((3, 0), ValueError, "runs"),
    ((3, 1, 1.5), ValueError, "level"), ((3, 1, "a"), TypeError, "level"),
])
def test_chi2_bounds(args, exc, arg):
    refused(exc, arg, chi2_bounds, *args)
