"""Tests of ltvgeo.simulate.solvers: the tableaus are the published methods.

The constants are typed from the literature; these tests check them
independently: row sums, the quadrature and linear order conditions, the
empirical order of the solution, of the embedded error estimates and of the
dense output on a nonlinear test equation, and (where scipy has copies of
the same published constants) equality with scipy's.
"""

import math

import numpy as np
import pytest

from ltvgeo.simulate.solvers import DOP853, DOPRI5, RK4, TABLEAUS

ALL = [RK4, DOPRI5, DOP853]
EPS = np.finfo(float).eps


def f(t, y):  # a nonlinear, non-autonomous scalar test equation
    return -2.0 * y + np.exp(-t) * y * y + t


def exact(t1, y0=0.5):
    from scipy.integrate import solve_ivp

    return solve_ivp(f, (0.0, t1), [y0], method="DOP853", rtol=3e-14,
                     atol=1e-15).y[0, -1]


def rk_step(tab, t, y, h):
    """One step; returns the new value, the derivatives (FSAL one last)."""
    K = np.zeros(tab.nstages + 1)
    for i in range(tab.nstages):
        K[i] = f(t + tab.c[i] * h, y + h * (tab.A[i, :i] @ K[:i]))
    y1 = y + h * (tab.b @ K[: tab.nstages])
    K[-1] = f(t + h, y1)
    return y1, K


def order_of(hs, errs):
    return np.polyfit(np.log(hs), np.log(errs), 1)[0]


@pytest.mark.parametrize("tab", ALL, ids=lambda t: t.name)
def test_row_sums_and_linear_order_conditions(tab):
    A, b, c = tab.A, tab.b, tab.c
    assert np.all(np.triu(A) == 0)  # explicit
    # c_i = Σ_j a_ij (the constants carry ~30 digits; double round-off)
    np.testing.assert_allclose(A.sum(axis=1), c, atol=20 * EPS)
    one = np.ones(len(b))
    for k in range(1, tab.order + 1):
        # quadrature: Σ b_i c_i^(k-1) = 1/k; linear problems: bᵀ A^(k-1) 1 = 1/k!
        assert b @ c ** (k - 1) == pytest.approx(1 / k, abs=100 * EPS)
        assert b @ np.linalg.matrix_power(A, k - 1) @ one == pytest.approx(
            1 / math.factorial(k), abs=100 * EPS)
    if tab.order == 4:  # the two remaining order-4 trees
        assert b @ (c * (A @ c)) == pytest.approx(1 / 8)
        assert b @ (A @ (A @ c)) == pytest.approx(1 / 24)


@pytest.mark.parametrize("tab", ALL, ids=lambda t: t.name)
def test_empirical_order_of_the_solution(tab):
    # the error of a generic nonlinear equation involves every elementary
    # differential: the fitted order is the classical one (within 0.5) in a
    # range of steps where the errors (1e-5 ... 1e-12) stay well above the
    # reference's ~1e-14 (measured 4.06, 4.9, 8.4)
    T = 1.0
    hs = {4: [0.1, 0.05, 0.025], 5: [0.05, 0.025, 0.0125],
          8: [0.5, 0.25, 0.125]}[tab.order]
    ref = exact(T)
    errs = []
    for h in hs:
        y, t = 0.5, 0.0
        for _ in range(round(T / h)):
            y, _ = rk_step(tab, t, y, h)
            t += h
        errs.append(abs(y - ref))
    assert abs(order_of(hs, errs) - tab.order) < 0.5, errs


@pytest.mark.parametrize("tab", [DOPRI5, DOP853], ids=lambda t: t.name)
def test_embedded_error_estimate(tab):
    # the estimate h Σ e_i k_i of one step falls at least like h^(q+1)
    # (q = 4, resp. 5 for DOP853's leading estimate; measured 5.3 and 6.8)
    hs = np.array([0.4, 0.2, 0.1])
    est = [abs(h * (tab.E @ rk_step(tab, 0.3, 0.7, h)[1])) for h in hs]
    q = {5: 4, 8: 5}[tab.order]
    assert order_of(hs, est) > q + 0.8, est
    assert abs(tab.E.sum()) < 100 * EPS  # consistent: zero for y' = const
    if tab.E3 is not None:
        assert abs(tab.E3.sum()) < 100 * EPS


def _dense(tab, t, y, h, sigma):
    y1, K = rk_step(tab, t, y, h)
    dn = tab.dense
    Kx = np.zeros(tab.nstages + 1 + len(dn.c_extra))
    Kx[: len(K)] = K
    for e, (a, ce) in enumerate(zip(dn.a_extra, dn.c_extra)):
        j = tab.nstages + 1 + e
        Kx[j] = f(t + ce * h, y + h * (a[:j] @ Kx[:j]))
    d = y1 - y
    r = [d, h * K[0] - d, 2 * d - h * (K[-1] + K[0])] + list(h * (dn.D @ Kx))
    th = 0.0
    for k in range(len(r) + 1, 1, -1):
        th = (th + r[k - 2]) * (sigma if k % 2 == 0 else 1 - sigma)
    return y + th, y1


@pytest.mark.parametrize("tab", [DOPRI5, DOP853], ids=lambda t: t.name)
def test_dense_output(tab):
    # the interpolant passes through both ends and, inside the step, is
    # accurate to its degree: local error O(h^(degree + 1))
    y0, t0 = 0.5, 0.0
    y_end, y1 = _dense(tab, t0, y0, 0.3, 1.0)
    assert _dense(tab, t0, y0, 0.3, 0.0)[0] == y0
    assert y_end == pytest.approx(y1, abs=10 * EPS)
    hs = np.array([0.4, 0.2, 0.1])
    errs = [abs(_dense(tab, t0, y0, h, 0.5)[0] - exact(0.5 * h)) for h in hs]
    assert order_of(hs, errs) > tab.dense.degree + 0.5, errs


def test_tableaus_are_scipys_published_constants():
    # scipy ships the same published coefficients (as private attributes; a
    # later scipy may move them: then only the checks above remain)
    sp = pytest.importorskip("scipy.integrate")
    rk45, dop = sp.RK45, sp.DOP853
    if not all(hasattr(rk45, a) for a in ("A", "B", "C", "E")):
        pytest.skip("scipy.integrate.RK45 has no tableau attributes")
    np.testing.assert_allclose(DOPRI5.A[:, :5], rk45.A, atol=EPS)
    np.testing.assert_allclose(DOPRI5.b, rk45.B, atol=EPS)
    np.testing.assert_allclose(np.abs(DOPRI5.E), np.abs(rk45.E), atol=EPS)
    if all(hasattr(dop, a) for a in ("A", "B", "E5", "E3", "A_EXTRA", "D")):
        np.testing.assert_allclose(DOP853.A, dop.A[:12, :12], atol=EPS)
        np.testing.assert_allclose(DOP853.b, dop.B, atol=EPS)
        np.testing.assert_allclose(DOP853.E, dop.E5, atol=EPS)
        np.testing.assert_allclose(DOP853.E3, dop.E3, atol=EPS)
        np.testing.assert_allclose(DOP853.dense.a_extra, dop.A_EXTRA, atol=EPS)
        np.testing.assert_allclose(DOP853.dense.D, dop.D, atol=EPS)
    assert set(TABLEAUS) == {"RK4", "DOPRI5", "DOP853"}
    assert all(t.source for t in ALL)
