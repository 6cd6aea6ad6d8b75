"""Tests of the waypoint trajectories (flat outputs through timed waypoints)."""

import warnings

import numpy as np
import pytest
from scipy.integrate import quad

from ltvgeo import QuadrotorLoad
from ltvgeo.reference import waypoint_trajectory, yaw_trajectory
from ltvgeo.taylor import taylor_coefficients

TIMES = np.array([0.0, 1.5, 3.0, 4.5, 6.0])
POINTS = np.array([[0, 0, 0], [1, 0.5, 0.3], [2, -0.5, 0.6], [1, -1, 0.3], [0, 0, 0.0]])


@pytest.mark.parametrize("degree", [3, 5, 7, 9, 11])
def test_interpolates_with_rest_to_rest_ends(degree):
    y = waypoint_trajectory(TIMES, POINTS, degree=degree)
    assert np.abs(y(TIMES) - POINTS).max() <= 1e-12
    m = (degree + 1) // 2
    for k in range(1, m):  # derivatives 1..m-1 vanish at both ends
        assert np.abs(y(TIMES[[0, -1]], nu=k)).max() <= 1e-9


def test_continuity_at_waypoints():
    # degree 9 is C^8: derivatives up to 8 continuous, the 9th jumps
    y = waypoint_trajectory(TIMES, POINTS, degree=9)
    e = 1e-9
    for k in range(9):
        d = y(np.array([1.5 - e, 1.5 + e]), nu=k)
        scale = max(1.0, np.abs(d).max())
        # a continuous k-th derivative changes by ~|y^(k+1)| 2e << 1e-5
        assert np.abs(d[1] - d[0]).max() <= 1e-5 * scale, k
    d9 = y(np.array([1.5 - e, 1.5 + e]), nu=9)
    assert np.abs(d9[1] - d9[0]).max() > 1e-2  # piecewise constant, jumps


def _energy(y, m):
    return sum(quad(lambda t: float(np.sum(y(t, nu=m) ** 2)), a, b, limit=200)[0]
               for a, b in zip(TIMES[:-1], TIMES[1:]))


def test_minimum_snap_and_crackle():
    # degree 2m-1 minimizes the integral of |y^(m)|^2 among interpolants
    # with the same end conditions (Holladay): compare with other degrees
    snap7 = _energy(waypoint_trajectory(TIMES, POINTS, degree=7), 4)
    snap9 = _energy(waypoint_trajectory(TIMES, POINTS, degree=9), 4)
    crackle9 = _energy(waypoint_trajectory(TIMES, POINTS, degree=9), 5)
    crackle11 = _energy(waypoint_trajectory(TIMES, POINTS, degree=11), 5)
    assert snap7 < snap9
    assert crackle9 < crackle11


def test_end_conditions_and_not_a_knot():
    start = np.array([[1.0, 0, 0], [0, 0.5, 0], [0, 0, 0], [0, 0, 0]])
    y = waypoint_trajectory(TIMES, POINTS, derivatives_at_ends=(start, 0))
    assert np.abs(y(0.0, nu=1) - [1, 0, 0]).max() <= 1e-9
    assert np.abs(y(0.0, nu=2) - [0, 0.5, 0]).max() <= 1e-9
    assert np.abs(y(6.0, nu=1)).max() <= 1e-9
    t = np.linspace(0, 1, 12)
    y = waypoint_trajectory(t, np.sin(t), derivatives_at_ends=None)
    tt = np.linspace(0, 1, 101)
    # a degree-9 not-a-knot spline reproduces sin to ~h^10 (measured 1e-14)
    assert np.abs(y(tt) - np.sin(tt)).max() <= 1e-10


def test_taylor_protocol_recognises_the_spline():
    y = waypoint_trajectory(TIMES, POINTS)
    c = taylor_coefficients(y, np.array([0.7, 2.2]), 6)
    assert c.shape == (2, 7, 3)
    assert np.allclose(c[:, 3], y(np.array([0.7, 2.2]), nu=3) / 6, rtol=0, atol=1e-12)


def test_quadrotor_reference_from_waypoints():
    quad_ = QuadrotorLoad()
    xL = waypoint_trajectory(TIMES, POINTS)
    psi = yaw_trajectory(TIMES, [0.0, 0.5, 1.0, 0.5, 0.0])
    T = np.linspace(0.0, 6.0, 301)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # degree 9: no high-order warning
        ref = quad_.reference(xL, psi, (0.0, 6.0))
        res = ref.residual(quad_, T, relative=True)
    assert res.max() <= 1e-8  # issue 4 level; measured ~3e-15
    quad_.space.validate(ref.state(T), tol=1e-12)
    # M(t) is continuous across a waypoint (x_L is C^8)
    e = 1e-9
    u = ref.input(np.array([1.5 - e, 1.5 + e]))
    assert np.abs(u[1] - u[0]).max() <= 1e-6


def test_yaw_unwrap():
    psi = yaw_trajectory([0.0, 1.0, 2.0], [3.0, -3.0, -2.5])
    assert abs(float(psi(1.0)) - (2 * np.pi - 3.0)) <= 1e-12
    raw = yaw_trajectory([0.0, 1.0, 2.0], [3.0, -3.0, -2.5], unwrap=False)
    assert abs(float(raw(1.0)) + 3.0) <= 1e-12
    assert np.shape(psi(0.5)) == ()


@pytest.mark.parametrize("kwargs, match", [
    (dict(times=[0.0, 1.0, 1.0], waypoints=[0, 1, 2]), "strictly increasing"),
    (dict(times=[0.0], waypoints=[0]), ">= 2 times"),
    (dict(times=[0.0, 1.0], waypoints=[[0, 1, 2]]), "shape"),
    (dict(times=[0.0, 1.0], waypoints=[0, np.nan]), "finite"),
    (dict(times=[0.0, 1.0], waypoints=[0, 1], degree=8), "odd"),
    (dict(times=[0.0, 1.0], waypoints=[0, 1], degree=1), "odd integer >= 3"),
    (dict(times=[0.0, 1.0], waypoints=[0, 1], derivatives_at_ends=None),
     "not-a-knot"),
    (dict(times=[0.0, 1.0], waypoints=[[0, 0], [1, 1]],
          derivatives_at_ends=(np.zeros((3, 2)), 0)), r"shape \(4, 2\)"),
    (dict(times=[0.0, 1.0], waypoints=[0, 1], derivatives_at_ends="rest"),
     "derivatives_at_ends"),
])
def test_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        waypoint_trajectory(**kwargs)
