"""The filter's compiled kernels (ltvgeo.estimation._kernels) against
independent numpy/scipy evaluations, and against their Python originals."""

import numpy as np
import pytest
from scipy.linalg import expm

from ltvgeo.estimation import _kernels as K
from ltvgeo.estimation.filter import EXPM_TOL, expm_series

EPS = np.finfo(float).eps


@pytest.fixture
def problem():
    rng = np.random.default_rng(3)
    n, k = 18, 7
    A = rng.normal(size=(n, n)) * 3.0
    G = rng.normal(size=(n, n))
    P = G @ G.T / n
    Q = np.diag(rng.random(n))
    H = rng.normal(size=(k, n))
    R = np.diag(0.01 + rng.random(k))
    C = rng.normal(size=(2, n))
    return A, P, Q, H, R, rng.normal(size=k), C


def _rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


def test_expm_taylor_matches_scipy(problem):
    # ‖hA‖₁ ≈ 0.2–0.5: the series is truncated at EXPM_TOL = 1e-12 relative
    # to ‖exp‖ ≈ 1, so the difference from scaling and squaring is below it
    A = problem[0]
    for h in (1e-3, 5e-3, 0.5 / np.abs(A).sum(axis=0).max()):
        E, ok = K.expm_taylor(h * A, EXPM_TOL)
        assert ok
        assert _rel(E, expm(h * A)) <= EXPM_TOL


def test_expm_taylor_refuses_long_steps(problem):
    # beyond ‖M‖₁ = 1/2 the kernel says so; expm_series goes to scipy
    M = 0.2 * problem[0]
    assert not K.expm_taylor(M, EXPM_TOL)[1]
    assert _rel(expm_series(M), expm(M)) <= 64 * EPS * M.shape[0]


def test_predict_covariance_is_the_van_loan_step(problem):
    # Φ P Φᵀ + hQ + h²/2 (AQ + QAᵀ) with Φ from scipy: the series' 1e-12
    # truncation, amplified by ‖P‖ ≤ ~2 and the product, bounds the difference
    A, P, Q = problem[:3]
    h = 5e-3
    Phi = expm(h * A)
    want = Phi @ P @ Phi.T + h * Q + 0.5 * h * h * (A @ Q + Q @ A.T)
    got, ok = K.predict_covariance(A, P, Q, h, EXPM_TOL)
    assert ok and _rel(got, want) <= 10 * EXPM_TOL


def test_long_step_propagates_with_scipy_exponential(problem):
    # ‖hA‖₁ > 1/2: predict_covariance declines, and the long way is
    # propagate_covariance with scipy's exponential (the same formula)
    A, P, Q = problem[:3]
    h = 0.05
    assert not K.predict_covariance(A, P, Q, h, EXPM_TOL)[1]
    Phi = expm(h * A)
    want = Phi @ P @ Phi.T + h * Q + 0.5 * h * h * (A @ Q + Q @ A.T)
    got = K.propagate_covariance(expm_series(h * A), A, P, Q, h)
    # the products' sums in another order: a few eps times ‖Φ‖² ‖P‖
    assert _rel(got, want) <= 64 * EPS * np.abs(Phi).max() ** 2 * 18


def test_kalman_update_matches_the_textbook_formulas(problem):
    # the Cholesky solve against np.linalg.solve: a few eps times the
    # condition number of S (≈ 1e3 here) bounds the difference
    A, P, Q, H, R, nu, C = problem
    Pi = np.eye(18) - C.T @ np.linalg.solve(C @ C.T, C)
    S = H @ P @ H.T + R
    Kg = P @ H.T @ np.linalg.inv(S)
    IKH = np.eye(18) - Kg @ H
    ds, S2, nis, Pn, info = K.kalman_update(P, H, R, nu, Pi)
    assert info == 0
    tol = 1e3 * 64 * EPS
    assert _rel(S2, S) <= 4 * EPS
    assert _rel(ds, Pi @ Kg @ nu) <= tol
    assert nis == pytest.approx(nu @ np.linalg.solve(S, nu), rel=tol)
    assert _rel(Pn, IKH @ P @ IKH.T + Kg @ R @ Kg.T) <= tol
    # without a projector the correction is K ν itself
    ds0 = K.kalman_update(P, H, R, nu, np.zeros((0, 0)))[0]
    assert _rel(ds0, Kg @ nu) <= tol


def test_kalman_update_flags_an_indefinite_innovation_covariance(problem):
    A, P, Q, H, R, nu, C = problem
    info = K.kalman_update(P, H, -np.eye(7) * 1e3, nu, np.zeros((0, 0)))[-1]
    assert info >= 1


def test_project_is_the_orthogonal_projection(problem):
    # Π² = Π, C Π = 0 and Π P Π symmetric, to round-off of O(‖C‖²) products
    P, C = problem[1], problem[-1]
    Pi, Pp, info = K.project(P, C)
    assert info == 0
    tol = 64 * EPS * np.abs(C).max() ** 2 * 18
    assert np.abs(Pi @ Pi - Pi).max() <= tol
    assert np.abs(C @ Pi).max() <= tol * np.abs(C).max()
    assert np.array_equal(Pp, Pp.T)
    assert _rel(Pp, Pi @ P @ Pi) <= 4 * EPS * 18
    # no rows: only symmetrized; dependent rows: flagged
    assert np.array_equal(K.project(P, np.zeros((0, 18)))[1], 0.5 * (P + P.T))
    assert K.project(P, np.vstack([C[0], C[0]]))[2] >= 1


def test_kernels_equal_their_python_originals(problem):
    # the compiled kernels run the same operations in the same order, except
    # that the products may use another summation order (BLAS against
    # numpy): a few eps times the scale
    A, P, Q, H, R, nu, C = problem
    Pi = K.project(P, C)[0]
    pairs = [
        (K.predict_covariance, (A, P, Q, 5e-3, EXPM_TOL)),
        (K.propagate_covariance, (expm(5e-3 * A), A, P, Q, 5e-3)),
        (K.kalman_update, (P, H, R, nu, Pi)),
        (K.project, (P, C)),
    ]
    for kernel, args in pairs:
        for a, b in zip(kernel(*args), kernel.py_func(*args)):
            a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
            scale = max(1.0, float(np.abs(b).max(initial=0.0)))
            assert np.abs(a - b).max(initial=0.0) <= 256 * EPS * scale, kernel


def test_complex_points_and_model_assembly():
    # exact: the points are x + i h D[k] entry by entry, and the model's rows
    # are the imaginary parts divided by h (the same IEEE operations)
    rng = np.random.default_rng(5)
    x, D = rng.normal(size=6), rng.normal(size=(4, 6))
    h = 1e-30
    X = K.complex_points(x, D, h, 1)
    assert X.shape == (5, 6) and np.array_equal(X[0], x.astype(complex))
    assert np.array_equal(X[1:], x + 1j * (h * D))
    assert np.array_equal(K.complex_points(x, D, h, 0), X[1:])
    Akin = rng.normal(size=(4, 4))
    Akin0 = Akin.copy()
    vel = np.array([1, 3])
    acc = rng.normal(size=(4, 2)) + 1j * h * rng.normal(size=(4, 2))
    A, Av, a0 = K.assemble_model(Akin, acc, vel, h)
    want = Akin.copy()
    want[vel] = acc.imag.T / h
    assert np.array_equal(A, want) and np.array_equal(Av, want[vel])
    assert np.array_equal(a0, acc[0].real)
    assert np.array_equal(Akin, Akin0)  # the input is not written


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_all_finite(bad):
    M = np.ones((3, 3))
    assert K.all_finite(M)
    M[2, 1] = bad
    assert not K.all_finite(M)


def test_finite_vector_test_survives_an_overflowing_sum():
    from ltvgeo.estimation.filter import _finite

    assert _finite(np.array([1e308, 1e308, -1.0]))  # the sum overflows
    assert not _finite(np.array([1.0, np.nan]))
    assert not _finite(np.array([np.inf, -np.inf]))  # the sum is nan


def test_taylor2_increment_is_the_lie_taylor_formula():
    # θ = hF + h²/2 JF with JF = acc (configuration rows), Av F (velocity
    # rows); only the matrix-vector sum may differ in order: a few eps
    rng = np.random.default_rng(9)
    F, acc, Av = rng.normal(size=6), rng.normal(size=3), rng.normal(size=(3, 6))
    conf, vel = np.array([0, 2, 4]), np.array([1, 3, 5])
    h = 5e-3
    JF = np.empty(6)
    JF[conf], JF[vel] = acc, Av @ F
    want = h * F + 0.5 * h * h * JF
    got = K.taylor2_increment(F, acc, Av, conf, vel, h)
    assert np.abs(got - want).max() <= 8 * EPS * np.abs(want).max()


def test_stacked_update_equals_the_sensors_one_by_one():
    # the stack of shipped linear models written in place (one kernel per
    # sensor into the rows of nu, H) against the concatenation of each
    # sensor's own linearize: the same kernels, so exactly equal
    import ltvgeo as lg
    from ltvgeo.estimation import VariationEKF, body_vector, gyroscope
    from ltvgeo.estimation.filter import _H_CS

    quad = lg.QuadrotorLoad()
    x = quad.space.project(np.r_[np.zeros(6), 0, 0, -1.0, np.zeros(3),
                                 np.eye(3).ravel(), 0.1, -0.2, 0.3])
    ekf = VariationEKF(quad, {"gyro": gyroscope(quad, "R", noise=0.01),
                              "g": body_vector(quad, "R", [0, 0, 1], noise=0.02)},
                       0.1, x0=x, P0=0.01, dt=0.005)
    items = [(ekf.sensors["gyro"], np.array([0.1, -0.2, 0.31])),
             (ekf.sensors["g"], np.array([0.0, 0.6, 0.8]))]
    X = K.complex_points(x, ekf._maps.at(x)[0], _H_CS, 1)
    nu, H, R = ekf._stack(("gyro", "g"), items, X)
    parts = [m.linearize(X, y, _H_CS) for m, y in items]
    assert np.array_equal(nu, np.concatenate([p[0] for p in parts]))
    assert np.array_equal(H, np.concatenate([p[1] for p in parts]))
    assert np.array_equal(R[:3, :3], parts[0][2])
    assert np.array_equal(R[3:, 3:], parts[1][2])
    assert not R[:3, 3:].any()
