"""The compiled linearization of the shipped measurement models.

``point_position``, ``body_vector``, ``gyroscope`` and ``direction`` are one
linear map ``h(x) = x[cols] @ table`` each, linearized in the filter's
update by one compiled kernel per value space. Checked here: the compiled
kernels against their Python originals, the kernel path against the numpy
complex step of the same ``h`` (the path of a user's own ``h``), and both
against an independent complex step of the model written out in the test.
"""

from __future__ import annotations

import numpy as np
import pytest

import ltvgeo as lg
from ltvgeo.estimation import (
    Measurement,
    VariationEKF,
    body_vector,
    direction,
    gyroscope,
    point_position,
)
from ltvgeo.estimation import measurements as ms

EPS = np.finfo(float).eps
H_CS = 1e-30


@pytest.fixture(scope="module")
def quad():
    return lg.QuadrotorLoad()


@pytest.fixture(scope="module")
def ekf(quad):
    rng = np.random.default_rng(7)
    space = quad.space
    x0 = space.project(space.retract(space.project(rng.normal(size=24)),
                                     rng.normal(size=18)))
    L = quad.params["L"]
    sensors = {
        "gyro": gyroscope(quad, "R", noise=0.01),
        "g": body_vector(quad, "R", [0, 0, 1], noise=0.02),
        "mag": body_vector(quad, "R", [np.cos(1.0), 0.3, -np.sin(1.0)], noise=0.03),
        "pos": point_position(quad, {"x_L": 1.0, "q": -L}, noise=0.02),
        "offset": point_position(quad, {"x_L": 1.0, "R": [0.1, -0.2, 0.3]},
                                 noise=0.02),
        "cam": direction(quad, "q", noise=0.02),
    }
    return VariationEKF(quad, sensors, 0.1, x0=x0, P0=0.1, dt=0.005)


def _batch(ekf):
    """The estimate and its complex-step rows, as the filter's update builds."""
    x = ekf.x
    X = np.empty((19, 24), dtype=complex)
    X[0] = x
    X[1:] = x + (1j * H_CS) * ekf._maps.directions(x)
    return X


def _independent(name, X, quad):
    """Each model's h written out here, at the complex rows X (B, 24)."""
    xL, q, R, W = X[:, 0:3], X[:, 6:9], X[:, 12:21].reshape(-1, 3, 3), X[:, 21:24]
    L = quad.params["L"]

    def rt(v):  # Rᵀ v/‖v‖
        v = np.asarray(v, dtype=float)
        return np.einsum("bij,i->bj", R, v / np.linalg.norm(v))

    return {"gyro": lambda: W, "g": lambda: rt([0, 0, 1]),
            "mag": lambda: rt([np.cos(1.0), 0.3, -np.sin(1.0)]),
            "pos": lambda: xL - L * q,
            "offset": lambda: xL + R @ np.array([0.1, -0.2, 0.3]),
            "cam": lambda: q}[name]()


@pytest.mark.parametrize("name", ["gyro", "g", "mag", "pos", "offset", "cam"])
def test_kernel_matches_an_independent_complex_step(ekf, quad, name, rng):
    # ν and H of the kernel against the model written out in this test,
    # differentiated by complex step, with the S² innovation Bᵀ(ŷ × y) by
    # np.cross. Each entry is a sum of ≤ 12 products of O(1) factors (and,
    # for S², one more 3-term product): 16 eps of the scale.
    m = ekf.sensors[name]
    X = _batch(ekf)
    assert type(m.h) is ms._LinearMap
    y = m.sample(np.real(X[0]), rng)
    nu, H, R = m.linearize(X, y, H_CS)
    Y = _independent(name, X, quad)
    yhat, dY = Y[0].real, Y[1:].imag / H_CS
    if isinstance(m.space, lg.estimation.UnitVectorValues):
        B = ms._unit_basis(yhat)
        # ν(y) = Bᵀ(ŷ × y) at y = ŷ(s): ∂ν/∂s = Bᵀ(ŷ × ∂ŷ/∂s)
        want_nu = B.T @ np.cross(yhat, y)
        want_H = np.stack([B.T @ np.cross(yhat, d) for d in dY], axis=1)
    else:
        want_nu, want_H = y - yhat, dY.T
    scale = max(1.0, np.abs(want_H).max())
    assert nu.shape == want_nu.shape and H.shape == want_H.shape == (len(nu), 18)
    assert np.abs(nu - want_nu).max() <= 16 * EPS * max(1.0, np.abs(y).max())
    assert np.abs(H - want_H).max() <= 16 * EPS * scale
    assert R is m._R  # the sensor's own covariance (kept by the filter's stack)


@pytest.mark.parametrize("name", ["gyro", "g", "mag", "pos", "offset", "cam"])
def test_kernel_matches_the_numpy_complex_step_of_the_same_h(ekf, name, rng,
                                                             monkeypatch):
    # the generic path (a user's h: complex evaluation of h, then the
    # innovation by numpy) on the same model; the same products summed in
    # another order: 8 eps of the scale
    m = ekf.sensors[name]
    X = _batch(ekf)
    y = m.sample(np.real(X[0]), rng)
    got = m.linearize(X, y, H_CS)
    monkeypatch.setattr(ms, "_KERNELS", {})
    want = m.linearize(X, y, H_CS)
    for a, b in zip(got, want):
        assert a.shape == b.shape
        assert np.abs(a - b).max() <= 8 * EPS * max(1.0, np.abs(b).max())


@pytest.mark.parametrize("name", ["gyro", "mag", "offset", "cam"])
def test_compiled_kernels_match_their_python_originals(ekf, name, rng):
    # the same IEEE operations in the same order (no fast-math): equal to the
    # last bit. (Without numba, py_func is the kernel itself.)
    m = ekf.sensors[name]
    X = _batch(ekf)
    y = m.sample(np.real(X[0]), rng)
    kernel = (ms._unit_linearization if isinstance(m.space, ms.UnitVectorValues)
              else ms._vector_linearization)
    dim = m.space.dim(None)
    out = [(np.empty(dim), np.empty((dim, 18))) for _ in range(2)]
    for k, (nu, H) in zip((kernel, kernel.py_func), out):
        k(X, y, m.h.cols, m.h.table, H_CS, nu, H)
    np.testing.assert_array_equal(out[0][0], out[1][0])
    np.testing.assert_array_equal(out[0][1], out[1][1])
    rows = ms._linear_rows(X, m.h.cols, m.h.table)
    np.testing.assert_array_equal(rows, ms._linear_rows.py_func(X, m.h.cols,
                                                                m.h.table))
    v = rng.normal(size=3)
    v /= np.linalg.norm(v)
    for f in (ms._basis_entries, ms._innovation_entries):
        assert f(*v.tolist()) == f.py_func(*v.tolist())


def test_unit_basis_and_innovation_map_on_every_branch(rng):
    # B orthonormal and ⊥ y, G = ŷ^ᵀ B, for y near each axis (each branch
    # of the least-aligned axis): a few eps
    for axis in range(3):
        for _ in range(5):
            y = 0.1 * rng.normal(size=3)
            y[axis] += 1.0
            y /= np.linalg.norm(y)
            B = ms._unit_basis(y)
            assert np.abs(B.T @ B - np.eye(2)).max() <= 4 * EPS
            assert np.abs(y @ B).max() <= 4 * EPS
            hat = np.array([[0, -y[2], y[1]], [y[2], 0, -y[0]], [-y[1], y[0], 0]])
            assert np.abs(ms._innovation_map(y) - hat.T @ B).max() <= 4 * EPS


def test_shipped_models_stay_batched_and_complex(quad, rng):
    # h(x) of the linear map on a batch of complex states (the Euclidean
    # embedding's Jacobian) equals it row by row
    m = body_vector(quad, "R", [0.0, 1.0, 1.0])
    X = rng.normal(size=(4, 24)) + 1j * rng.normal(size=(4, 24))
    Y = m.h(X)
    assert Y.shape == (4, 3) and np.iscomplexobj(Y)
    for x, yy in zip(X, Y):
        assert np.abs(m.h(x) - yy).max() <= 8 * EPS * np.abs(x).max()


def test_a_users_h_goes_through_the_complex_step(quad, ekf, rng):
    # the same gyroscope as a user's function: not a _LinearMap, same result
    # (to the order of summation: a few eps)
    user = Measurement(lambda x: x[..., 21:24] * 1.0, noise=0.01, vectorized=True)
    f = VariationEKF(quad, user, 0.1, x0=ekf.x, P0=0.1)
    m = f.sensors["y"]
    assert type(m.h) is not ms._LinearMap
    X = _batch(ekf)
    y = rng.normal(size=3)
    got = m.linearize(X, y, H_CS)
    want = ekf.sensors["gyro"].linearize(X, y, H_CS)
    for a, b in zip(got[:2], want[:2]):
        assert np.abs(a - b).max() <= 4 * EPS * max(1.0, np.abs(b).max())


def test_full_state_basis_follows_its_point(quad, rng):
    # the null-space basis kept for the last ŷ is that of the ŷ asked for:
    # N spans N(C(ŷ)) (C N = 0 to round-off of the SVD, 64 eps) at each of
    # two alternating states, also when a ŷ array is changed in place
    sensor = lg.estimation.full_state(quad, noise=0.05).bind(quad)
    vals = sensor.space
    a = quad.space.project(rng.normal(size=24))
    b = quad.space.project(rng.normal(size=24))
    yhat = a.copy()
    for x in (a, b, a, b):
        yhat[:] = x
        N = vals._basis(yhat)
        C = quad.space.constraint(x)
        assert N.shape == (18, 16)
        assert np.abs(C @ N).max() <= 64 * EPS * max(1.0, np.abs(C).max())
        assert np.abs(N.T @ N - np.eye(16)).max() <= 64 * EPS
