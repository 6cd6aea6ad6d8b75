"""The quintic Hermite gain tables: the interpolant, the node derivatives
of the model, the second derivative of the Riccati solution and of the
reduced tables, and the table's validation."""

import numpy as np
import pytest

from ltvgeo.lqr import FiniteHorizonLQR, finite_horizon_lqr, reduced
from ltvgeo.lqr.hermite import hermite, quintic_hermite
from ltvgeo.lqr.riccati import GAUSS, node_derivative, rhs, rhs_slope, sandwich

from ._lqr_problems import exact_problem


def _grid(rng, N=9, T=1.3):
    return np.sort(np.r_[0.0, rng.uniform(0.0, T, N - 2), T])


def test_quintic_is_exact_on_degree_five():
    # values, slopes and second derivatives of a degree-5 polynomial fix it
    # on every piece; errors are round-off of coefficients of size ~1e2
    # (bar 1e-11 on the values, looser for the derivatives' cancellations)
    rng = np.random.default_rng(0)
    x = _grid(rng)
    c = rng.normal(size=(6, 2, 3))
    p = [np.polynomial.Polynomial(c[:, i, j]) for i in range(2) for j in range(3)]

    def f(t, k=0):
        return np.stack([q.deriv(k)(t) if k else q(t) for q in p], -1).reshape(
            np.shape(t) + (2, 3))

    h = quintic_hermite(x, f(x), f(x, 1), f(x, 2))
    te = np.linspace(0.0, 1.3, 201)
    for k, bar in ((0, 1e-11), (1, 1e-10), (2, 1e-9)):
        assert np.abs(h(te, k) - f(te, k)).max() <= bar * np.abs(f(te, k)).max()


def test_quintic_order_six_cubic_order_four():
    # halving h divides the error by 2⁶ (quintic) and 2⁴ (cubic) on a
    # smooth function: measured slopes 5.9-6.0 and 4.0; a degree-3 rule
    # posing as quintic would show 4
    def f(t, k=0):
        return (np.sin(3 * t), 3 * np.cos(3 * t), -9 * np.sin(3 * t))[k]

    te = np.linspace(0.0, 2.0, 1001)
    for ddy, order in ((True, 6), (False, 4)):
        err = []
        for N in (16, 32, 64):
            x = np.linspace(0.0, 2.0, N + 1)
            h = hermite(x, f(x), f(x, 1), f(x, 2) if ddy else None)
            err.append(np.abs(h(te) - f(te)).max())
        slopes = np.log2(np.array(err[:-1]) / np.array(err[1:]))
        assert np.all(np.abs(slopes - order) < 0.3), slopes


def test_node_derivatives_exact_on_quartics():
    # the quartic through an interval's ends and Gauss points reproduces a
    # quartic, so its first and second derivatives at the nodes are exact
    # (a jittered uniform grid: round-off grows like eps/h² on tiny pieces)
    rng = np.random.default_rng(1)
    tp = np.linspace(0.0, 1.3, 12) + np.r_[0.0, rng.uniform(-0.03, 0.03, 10), 0.0]
    c = rng.normal(size=5)
    q = np.polynomial.Polynomial(c)
    tg = tp[:-1, None] + GAUSS * np.diff(tp)[:, None]
    d1, d2 = (node_derivative(tp, q(tp), q(tg), order=k) for k in (1, 2))
    assert np.abs(d1 - q.deriv(1)(tp)).max() <= 1e-11 * np.abs(c).sum()
    assert np.abs(d2 - q.deriv(2)(tp)).max() <= 1e-9 * np.abs(c).sum()


def test_riccati_second_derivative_on_the_exact_solution():
    # rhs_slope(S) against the central second difference of the closed-form
    # S(t) (step 1e-4: truncation ~ h² |S⁗|/12 ~ 1e-8 relative, round-off
    # ~ 1e-16/h² ~ 1e-8; bar 1e-6 relative)
    ltv, Q, R, Qf, S = exact_problem(1, lam=(30.0, 5.0, 1.0))
    t = np.linspace(0.2, 1.8, 9)
    h = 1e-4
    A, B = ltv.A(t), ltv.B(t)
    dA = (ltv.A(t + h) - ltv.A(t - h)) / (2 * h)
    dB = (ltv.B(t + h) - ltv.B(t - h)) / (2 * h)
    G = B @ np.swapaxes(B, -1, -2)
    dG = dB @ np.swapaxes(B, -1, -2)
    dG = dG + np.swapaxes(dG, -1, -2)
    dS = rhs(A, G, Q, S(t))
    ddS = rhs_slope(A, dA, G, dG, Q, S(t), dS)
    fd = (S(t + h) - 2 * S(t) + S(t - h)) / h ** 2
    assert np.abs(ddS - fd).max() <= 1e-6 * np.abs(fd).max()


def test_table_second_derivatives_match_the_exact_solution():
    # the stored d²S/dt² (from the Riccati equation and the model's node
    # derivatives) against the closed form's second difference (as above);
    # the solver's own error is 1e-9 relative (default rtol)
    ltv, Q, R, Qf, S = exact_problem(0, lam=(30.0, 5.0, 1.0))
    lqr = finite_horizon_lqr(ltv, Q, R, Qf)
    assert lqr.interpolation == "quintic_hermite"
    tp = lqr.timepts[1:-1]
    h = 1e-4
    fd = (S(tp + h) - 2 * S(tp) + S(tp - h)) / h ** 2
    assert np.abs(lqr.ddS_table[1:-1] - fd).max() <= 1e-5 * np.abs(fd).max()
    te = np.linspace(0.0, 2.0, 401)
    assert np.abs(lqr.S(te) - S(te)).max() <= 1e-8 * np.abs(S(te)).max()


def test_sandwich_and_projector_derivatives():
    # P S P by the product rule, and Ṗ, P̈ of the invariant projector from
    # the invariance identity, against second differences of P(t) S(t) P(t)
    # on a model with an exactly invariant rotating constraint (step 1e-4;
    # bar 1e-6 relative as above)
    from .test_lqr_reduced import rotating_invariant_problem

    ltv = rotating_invariant_problem(0)[0]
    n = ltv.nstates
    t = np.linspace(0.2, 1.2, 6)
    h = 1e-4
    P, dP, ddP = reduced.projector_derivatives(
        ltv, t, ltv.A(t), (ltv.A(t + h) - ltv.A(t - h)) / (2 * h), n)

    def Pt(s):
        return reduced.projector(ltv, s, n)

    for X, fd in ((dP, (Pt(t + h) - Pt(t - h)) / (2 * h)),
                  (ddP, (Pt(t + h) - 2 * Pt(t) + Pt(t - h)) / h ** 2)):
        assert np.abs(X - fd).max() <= 1e-6 * max(np.abs(fd).max(), 1.0)

    def S(s):
        s = np.asarray(s)[..., None, None]
        return np.eye(n) * (2 + np.sin(s)) + np.cos(2 * s) * np.ones((n, n))

    dS = (S(t + h) - S(t - h)) / (2 * h)
    ddS = (S(t + h) - 2 * S(t) + S(t - h)) / h ** 2
    Y, dY, ddY = sandwich(P, dP, ddP, S(t), dS, ddS)

    def PSP(s):
        return Pt(s) @ S(s) @ Pt(s)

    assert np.abs(Y - PSP(t)).max() <= 1e-13
    assert np.abs(dY - (PSP(t + h) - PSP(t - h)) / (2 * h)).max() <= 1e-6
    assert np.abs(ddY - (PSP(t + h) - 2 * PSP(t) + PSP(t - h)) / h ** 2
                  ).max() <= 1e-5


def test_table_validates_second_derivatives():
    ltv, Q, R, Qf, _ = exact_problem(0)
    lqr = finite_horizon_lqr(ltv, Q, R, Qf, rtol=1e-6)
    args = (lqr.timepts, lqr.S_table, lqr.dS_table, lqr.K_table, lqr.dK_table,
            Q, R, Qf)
    with pytest.raises(ValueError, match="ddS and ddK must be given together"):
        FiniteHorizonLQR(*args, ddS=lqr.ddS_table)
    with pytest.raises(ValueError, match="interpolation='quintic_hermite' needs "
                                         "ddS and ddK"):
        FiniteHorizonLQR(*args, interpolation="quintic_hermite")
    with pytest.raises(ValueError, match="ddK must have shape"):
        FiniteHorizonLQR(*args, ddS=lqr.ddS_table, ddK=lqr.ddK_table[:, :2])
    cubic = FiniteHorizonLQR(*args)
    assert cubic.interpolation == "cubic_hermite" and cubic.ddS_table is None
    quintic = FiniteHorizonLQR(*args, ddS=lqr.ddS_table, ddK=lqr.ddK_table)
    t = np.linspace(0.0, 2.0, 77)
    assert np.array_equal(quintic.K(t), lqr.K(t))


def test_maps_of_kept_intervals_are_reused_bit_for_bit(monkeypatch):
    # a refinement recomputes only the intervals it splits; the kept ones
    # reuse their maps, which equal a fresh computation exactly (the maps
    # of an interval do not depend on the rest of the batch)
    from ltvgeo.lqr import riccati

    from ._lqr_problems import random_problem

    ltv, Q, R, Qf = random_problem(4)
    model = riccati.Model(ltv, 3, 2)
    W = riccati.Weights(Q, np.linalg.inv(R), Qf)
    store = riccati.Samples(model)
    tp = np.linspace(0.0, 2.0, 17)
    maps = riccati.Maps()
    A3, B3 = store.gauss(tp)
    maps.on(tp, A3, W.G(B3), Q)
    pieces = np.ones(16, dtype=int)
    pieces[[2, 9, 10]] = (2, 3, 2)
    tp2 = riccati.refine(tp, pieces)
    A3, B3 = store.gauss(tp2)
    computed = []
    real = riccati.interval_maps
    monkeypatch.setattr(riccati, "interval_maps",
                        lambda h, *a, **k: computed.append(len(h)) or real(h, *a, **k))
    got = maps.on(tp2, A3, W.G(B3), Q)
    assert computed == [7]  # the 2 + 3 + 2 pieces of the split intervals
    fresh = real(np.diff(tp2), A3, W.G(B3), Q)
    assert all(np.array_equal(g, f) for g, f in zip(got, fresh))


def test_global_refinement_marks_the_intervals_carrying_the_excess():
    # the global estimate 1.25x too large: the largest local errors are
    # halved until they carry 1 - 0.5/1.25 = 60 % of the local error mass
    # (the rule before halved only those within 1/1.25 of the largest)
    from ltvgeo.lqr.riccati import _HALVING_MAGNUS, _pieces

    rtol = 1e-9
    el = np.array([1.0, 8.0, 0.5, 4.0, 2.0, 0.25, 0.25]) * 1e-9
    ei = np.zeros_like(el)
    eg = 1.25 * _HALVING_MAGNUS * rtol
    p = _pieces(eg, el, ei, rtol)
    # mass 16: 8 < 9.6 = 0.6 x 16 ≤ 8 + 4
    assert p.tolist() == [1, 2, 1, 2, 1, 1, 1]
    # the Hermite estimate splits by the h⁶ law, at most 8 pieces
    ei = np.array([0, 0, 0, 0, 0, 0, 1e3]) * 32.0 * rtol
    p = _pieces(0.0, el, ei, rtol)
    assert p.tolist() == [1, 1, 1, 1, 1, 1, int(np.ceil(1.2 * 1e3 ** (1 / 6)))]


def test_paper_spherical_pendulum_meets_the_default_rtol():
    # from the quintic tables' coarser first grid, the earlier rule (halve
    # the few largest local errors) left the global estimate at 1.01 rtol
    # and stopped after 8 passes with a warning (measured); now 2 passes
    import warnings

    from ltvgeo import variation_linearize
    from ltvgeo.paper import paper_case

    case = paper_case("spherical")
    ltv = variation_linearize(case.plant, case.reference)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        lqr = finite_horizon_lqr(ltv, case.Q, case.R, case.Qf)
    assert lqr.info["error_estimate"] <= 1e-9
    assert lqr.info["refinements"] <= 3
