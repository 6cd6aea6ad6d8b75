"""References and flat-output trajectories: bad input refused by name."""

import numpy as np
import pytest

import ltvgeo
from ltvgeo import Reference, waypoint_trajectory, yaw_trajectory

from .conftest import _circle, _spin, _tension, finite, refused


def _state(t):
    t = np.asarray(t)
    return np.stack([np.cos(t), np.sin(t), 0 * t, -np.sin(t), np.cos(t), 0 * t], -1)


def _input(t):
    return np.zeros(np.shape(t) + (3,))


@pytest.mark.parametrize("kw, exc, arg", [
    (dict(state="x"), TypeError, "state"),
    (dict(input=3), TypeError, "input"),
    (dict(t_span=(1.0, 0.0)), ValueError, "t_span"),
    (dict(t_span=(0.0, np.nan)), ValueError, r"t_span\[1\]"),
    (dict(t_span="ab"), TypeError, "t_span"),
    (dict(t_span=(0.0, 1.0, 2.0)), ValueError, "t_span"),
    (dict(t_span=None), TypeError, "t_span"),
    (dict(name=3), TypeError, "name"),
    (dict(state_labels=[1, 2]), TypeError, "state_labels"),
    (dict(bogus=1), TypeError, "bogus"),
])
def test_reference_constructor(kw, exc, arg):
    args = dict(state=_state, input=_input, t_span=(0.0, 1.0))
    args.update(kw)
    refused(exc, arg, Reference, **args)


def test_nan_values_refused_with_the_time():
    ref = Reference(lambda t: np.full(np.shape(t) + (6,), np.nan), _input, (0.0, 1.0))
    err = refused(ValueError, "finite", ref.state, 0.25)
    assert "0.25" in str(err)


@pytest.fixture(scope="module")
def ref():
    return Reference(_state, _input, (0.0, 1.0))


@pytest.mark.parametrize("method", ["state", "input", "sample", "rate"])
@pytest.mark.parametrize("t, exc", [
    (2.0, ValueError), (-0.5, ValueError), (np.nan, ValueError), ("a", TypeError),
    (None, TypeError), (1j, TypeError), (np.ones((2, 2)), ValueError),
], ids=["after", "before", "nan", "str", "none", "complex", "2d"])
def test_times_outside_or_malformed(ref, method, t, exc):
    refused(exc, r"\bt\b", getattr(ref, method), t)


@pytest.mark.parametrize("t", [np.float32(0.5), np.int64(0), np.array(0.5)])
def test_numpy_times_accepted(ref, t):
    finite(ref.state(t))


@pytest.mark.parametrize("order, exc", [(-1, ValueError), (2.5, TypeError),
                                        ("2", TypeError), (1000, ValueError)])
def test_taylor_order(ref, order, exc):
    refused(exc, "order", ref.taylor, 0.5, order)


@pytest.mark.parametrize("kw, exc, arg", [
    (dict(dt=-0.1), ValueError, r"\bdt\b"), (dict(dt=10.0), ValueError, r"\bdt\b"),
    (dict(dt="a"), TypeError, r"\bdt\b"), (dict(degree=0), ValueError, "degree"),
    (dict(degree=2.5), TypeError, "degree"), (dict(degree=50), ValueError, "degree"),
])
def test_resample(p3d, kw, exc, arg):
    refused(exc, arg, p3d.ref.resample, p3d.plant.space, **kw)


def test_resample_space(p3d):
    refused(TypeError, "space", p3d.ref.resample, "x")


@pytest.mark.parametrize("resp, exc", [("x", TypeError), (None, TypeError),
                                       (np.ones(3), TypeError)])
def test_from_response(p3d, resp, exc):
    refused(exc, "resp", Reference.from_response, resp, p3d.plant.space)


def test_residual_of_another_plant(p3d):
    # a 6-state reference against the 24-state quadrotor: both sides named
    err = refused(ValueError, "state", p3d.ref.residual, ltvgeo.QuadrotorLoad(), 0.5)
    assert "24" in str(err) and "12" in str(err)


def test_residual_plant_type(p3d):
    refused(TypeError, "plant", p3d.ref.residual, "plant", 0.5)


# ----------------------------------------------------------------------
# flat-output constructors of the paper's plants
# ----------------------------------------------------------------------
@pytest.mark.parametrize("flat, exc, arg", [
    ("abc", TypeError, "attitude"),
    (None, TypeError, "attitude"),
    (lambda t: np.ones(np.shape(t) + (3,)), ValueError, "attitude"),
    (lambda t: np.full(np.shape(t) + (3, 3), np.nan), ValueError, "attitude"),
])
def test_pendulum_attitude(flat, exc, arg):
    refused(exc, arg, ltvgeo.Pendulum3D().reference, flat, (0.0, 1.0))


@pytest.mark.parametrize("t_span, exc", [((1.0, 0.0), ValueError), ("ab", TypeError),
                                         ((0.0, np.inf), ValueError)])
def test_flat_reference_spans(t_span, exc):
    refused(exc, "t_span", ltvgeo.Pendulum3D().reference, _spin, t_span)
    refused(exc, "t_span", ltvgeo.SphericalPendulum().reference, _tension, t_span)


@pytest.mark.parametrize("flat, exc", [
    ("abc", TypeError), (lambda t: np.ones(np.shape(t) + (2,)), ValueError),
])
def test_spherical_tension(flat, exc):
    refused(exc, "tension", ltvgeo.SphericalPendulum().reference, flat, (0.0, 1.0))


def test_zero_tension_is_a_flat_singularity():
    zero = lambda t: np.zeros(np.shape(t) + (3,))  # noqa: E731
    refused(ltvgeo.FlatSingularityError, "tension",
            ltvgeo.SphericalPendulum().reference, zero, (0.0, 1.0))


@pytest.mark.parametrize("yaw, exc", [("abc", TypeError), ([1.0, 2.0], TypeError),
                                      (np.nan, ValueError)])
def test_quadrotor_yaw(yaw, exc):
    refused(exc, "yaw", ltvgeo.QuadrotorLoad().reference, _circle, yaw, (0.0, 1.0))


def test_quadrotor_load_position():
    refused(TypeError, "load_position", ltvgeo.QuadrotorLoad().reference, "abc", 0.0,
            (0.0, 1.0))


def test_free_fall_is_a_flat_singularity():
    def fall(t):
        t = np.asarray(t)
        return np.stack([0 * t, 0 * t, -4.905 * t * t], -1)
    refused(ltvgeo.FlatSingularityError, "thrust|free fall|fall",
            ltvgeo.QuadrotorLoad().reference, fall, 0.0, (0.0, 1.0))


# ----------------------------------------------------------------------
# waypoints
# ----------------------------------------------------------------------
T = [0.0, 1.0, 2.0]
W = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0.0]])


@pytest.mark.parametrize("kw, exc, arg", [
    (dict(times=[0.0, 2.0, 1.0]), ValueError, "times"),
    (dict(times=[0.0, np.nan, 2.0]), ValueError, "times"),
    (dict(times="abc"), TypeError, "times"),
    (dict(times=[0.0, 1.0]), ValueError, "waypoints"),
    (dict(waypoints=W[:, :2] * np.nan), ValueError, "waypoints"),
    (dict(waypoints="abc"), TypeError, "waypoints"),
    (dict(waypoints=W * 1j), TypeError, "waypoints"),
    (dict(degree=2.5), TypeError, "degree"),
    (dict(degree=0), ValueError, "degree"),
    (dict(degree=100), ValueError, "degree"),
    (dict(derivatives_at_ends="a"), ValueError, "derivatives_at_ends"),
    (dict(derivatives_at_ends=object()), TypeError, "derivatives_at_ends"),
])
def test_waypoint_trajectory(kw, exc, arg):
    args = dict(times=T, waypoints=W)
    args.update(kw)
    refused(exc, arg, waypoint_trajectory, **args)


@pytest.mark.parametrize("kw, exc, arg", [
    (dict(yaw="abc"), TypeError, "yaw"),
    (dict(yaw=[0.0, np.nan, 1.0]), ValueError, "yaw"),
    (dict(yaw=[0.0, 1.0]), ValueError, "yaw"),
    (dict(unwrap="yes"), TypeError, "unwrap"),
    (dict(times=[2.0, 1.0, 0.0]), ValueError, "times"),
])
def test_yaw_trajectory(kw, exc, arg):
    args = dict(times=T, yaw=[0.0, 1.0, 2.0])
    args.update(kw)
    refused(exc, arg, yaw_trajectory, **args)


def test_numpy_degree_accepted():
    spl = waypoint_trajectory(T, W, degree=np.int64(5))
    finite(spl(0.5))
