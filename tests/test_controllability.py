"""Tests for ltvgeo.controllability (paper Section II-B, IV; issue 5)."""

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.integrate import solve_ivp
from scipy.linalg import subspace_angles

import ltvgeo.taylor
from ltvgeo import LTVSystem, ltvsys, variation_linearize
from ltvgeo.controllability import (
    ConstrainedCtrbResult,
    CtrbResult,
    _ctrb_blocks,
    constrained_controllability,
    ctrb_gramian,
    ltv_ctrb,
    reduced_ltv,
    s2_nullspace_basis,
)
from ltvgeo.geometry import hat
from ltvgeo.systems import Pendulum3D, QuadrotorLoad, SphericalPendulum

from ._jet_refs import (
    pendulum3d_reference,
    quadrotor_reference,
    spherical_reference,
)


def _random_spd(rng):
    Q = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    return Q @ np.diag(rng.uniform(0.01, 0.2, size=3)) @ Q.T


def _transformed_kalman(rng, n=4, nc=2):
    """ẋ = A(t) x + B(t) u, the Kalman form (Ā, B̄) seen through x = T(t) z.

    (Ā, B̄) has an ``nc``-dimensional controllable part, so the LTV system
    has exactly that many controllable directions at every time, and its
    controllable subspace at t is ``T(t) span(e_1..e_nc)``. T is analytic.
    """
    Ab = rng.normal(size=(n, n))
    Ab[nc:, :nc] = 0.0
    Bb = np.zeros((n, 1))
    Bb[:nc, 0] = rng.normal(size=nc)
    K1, K2 = rng.normal(size=(2, n, n))
    K1 *= 0.3 / np.linalg.norm(K1, 2)
    K2 *= 0.3 / np.linalg.norm(K2, 2)
    w1, w2 = rng.uniform(0.5, 2.0, size=2)

    def T(t):
        t = np.asarray(t)[..., None, None]
        return np.eye(n) + np.sin(w1 * t) * K1 + np.cos(w2 * t) * K2

    def Tdot(t):
        t = np.asarray(t)[..., None, None]
        return w1 * np.cos(w1 * t) * K1 - w2 * np.sin(w2 * t) * K2

    def A(t):
        return (T(t) @ Ab + Tdot(t)) @ np.linalg.inv(T(t))

    def B(t):
        return T(t) @ Bb

    return ltvsys(A, B, t_span=(0.0, 3.0)), T, nc


def _rank(W, rtol=1e-8):
    s = np.linalg.svd(W, compute_uv=False)
    return int(np.sum(s > rtol * s[0]))


# ----------------------------------------------------------------------
# LTVSystem.taylor
# ----------------------------------------------------------------------
def test_taylor_of_callables_constants_and_splines():
    sys = ltvsys(lambda t: np.array([[np.sin(t), 1.0], [0.0, np.exp(t)]]),
                 np.array([[0.0], [1.0]]), t_span=(0, 2))
    Ac, Bc, Cc = sys.taylor(0.4, 6)
    fact = np.cumprod(np.r_[1.0, np.arange(1, 7)])
    # derivatives of sin: sin, cos, -sin, -cos, ...; of exp: exp
    sin_d = np.array([np.sin, np.cos, lambda x: -np.sin(x), lambda x: -np.cos(x)] * 2)
    want = np.array([sin_d[k](0.4) for k in range(7)]) / fact
    np.testing.assert_allclose(Ac[:, 0, 0], want, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(Ac[:, 1, 1], np.exp(0.4) / fact, rtol=1e-12)
    assert np.all(Bc[1:] == 0) and np.all(Bc[0] == [[0.0], [1.0]])  # constant: exact
    assert Cc.shape == (7, 0, 2)
    # a 1-D array of times gets a leading axis
    assert sys.taylor([0.1, 0.2, 0.3], 2)[0].shape == (3, 3, 2, 2)

    tp = np.linspace(0, 2, 41)
    samp = ltvsys(np.sin(tp)[:, None, None] * np.ones((1, 1, 1)), np.ones((41, 1, 1)),
                  timepts=tp)
    Ac, _, _ = samp.taylor(1.0, 5)
    # spline derivatives of the interpolant: accurate to the spline error
    # (h = 0.05: h^4 ~ 6e-6 for the value, h^2 for the second derivative),
    # and zero above the cubic degree
    assert abs(Ac[0, 0, 0] - np.sin(1.0)) < 1e-5
    assert abs(Ac[1, 0, 0] - np.cos(1.0)) < 1e-4
    assert abs(2 * Ac[2, 0, 0] + np.sin(1.0)) < 1e-2
    assert np.all(Ac[4:] == 0)


def test_taylor_errors():
    sys = ltvsys(lambda t: np.array([[abs(float(np.real(t)))]]), [[1.0]])
    with pytest.raises((TypeError, ValueError), match="A"):
        sys.taylor(0.5, 3)
    ok = ltvsys([[0.0]], [[1.0]], t_span=(0, 1))
    # order is checked one way: the wrong kind is a TypeError, the wrong
    # value a ValueError, and orders above 40 are refused at once
    for bad, exc in ((-1, ValueError), (1.5, TypeError), (True, TypeError),
                     (1000, ValueError)):
        with pytest.raises(exc, match="order"):
            ok.taylor(0.5, bad)
    with pytest.raises(ValueError, match="t_span"):
        ok.taylor(2.0, 1)
    with pytest.raises(TypeError, match="taylor"):
        LTVSystem(lambda t: t, lambda t: t, nstates=1, ninputs=1, taylor=3)


@pytest.mark.parametrize("method", ["analytic", "auto"])
def test_linearization_taylor_matches_exact_series(method):
    """Coefficients of A along a reference vs an exact Jet evaluation of A.

    The spherical pendulum's A is a polynomial in (q_d, ω_d, f_d), so its
    Taylor coefficients follow exactly from the reference's; measured error
    ≤ 5e-14 relative up to order 12 (both methods): assert 1e-11.
    """
    import ltvgeo.taylor as tl
    from ltvgeo.taylor import Jet

    m, l, g = 1.3, 0.7, 9.81
    p = SphericalPendulum(m=m, l=l)
    rng = np.random.default_rng(3)
    K = 12

    def hatj(v):
        z = 0.0 * v[..., 0]
        return tl.stack([tl.stack([z, -v[..., 2], v[..., 1]], -1),
                         tl.stack([v[..., 2], z, -v[..., 0]], -1),
                         tl.stack([-v[..., 1], v[..., 0], z], -1)], -2)

    for speed in (1.0, 3.0):
        ref = spherical_reference(p, rng, speed=speed)
        xc, uc = ref.taylor(np.array([0.7]), K)
        q = Jet(np.moveaxis(xc[:, :, :3], 1, 0))
        w = Jet(np.moveaxis(xc[:, :, 3:], 1, 0))
        f = Jet(np.moveaxis(uc, 1, 0))
        exact = np.zeros((K + 1, 6, 6))
        exact[:, :3, :3] = hatj(w).coeffs[:, 0]
        exact[:, :3, 3:] = (np.eye(3) - q[..., :, None] * q[..., None, :]).coeffs[:, 0]
        exact[:, 3:, :3] = ((hatj(f - m * g * np.array([0, 0, 1.0])) @ hatj(q))
                            * (1 / (m * l))).coeffs[:, 0]
        Ac, Bc, Cc = variation_linearize(p, ref, method).taylor(0.7, K)
        err = np.abs(Ac - exact).max(axis=(1, 2)) / np.abs(exact).max(axis=(1, 2))
        assert err.max() < 1e-11, err
        assert Bc.shape == (K + 1, 6, 3) and Cc.shape == (K + 1, 2, 6)


# ----------------------------------------------------------------------
# Silverman–Meadows recursion: sign and Gramian
# ----------------------------------------------------------------------
def test_recursion_matches_closed_form_lti():
    """For constant A, B: M_k = (-A)^k B exactly (sign -1), A^k B (sign +1)."""
    rng = np.random.default_rng(0)
    A, B = rng.normal(size=(4, 4)), rng.normal(size=(4, 2))
    sys = ltvsys(A, B)
    M = ltv_ctrb(sys, 0.0, stop=False)
    want = np.hstack([np.linalg.matrix_power(-A, k) @ B for k in range(4)])
    np.testing.assert_allclose(M, want, rtol=1e-12, atol=1e-12)
    Mp = ltv_ctrb(sys, 0.0, stop=False, sign=+1)
    want = np.hstack([np.linalg.matrix_power(A, k) @ B for k in range(4)])
    np.testing.assert_allclose(Mp, want, rtol=1e-12, atol=1e-12)


def test_recursion_blocks_from_series():
    """M_1 = Ḃ - A B and M_2 = B̈ - 2 A Ḃ - Ȧ B + A² B from coefficients."""
    rng = np.random.default_rng(1)
    Ac = rng.normal(size=(3, 3, 3))
    Bc = rng.normal(size=(3, 3, 2))
    M0, M1, M2 = _ctrb_blocks(Ac, Bc, -1)
    A, Ad = Ac[0], Ac[1]
    B, Bd, Bdd = Bc[0], Bc[1], 2 * Bc[2]
    np.testing.assert_allclose(M1, Bd - A @ B, atol=1e-13)
    np.testing.assert_allclose(M2, Bdd - 2 * A @ Bd - Ad @ B + A @ A @ B, atol=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_sign_against_gramian_random_transformed_systems(seed):
    """Errata 4: M_{k+1} = Ṁ_k − A M_k agrees with the Gramian, d/dt + A not.

    Random analytic T(t) applied to a Kalman form with a 2-dimensional
    controllable part: the Gramian has rank 2 (singular values below 1e-8
    relative are zero: the integration error is ~1e-12) and its range is the
    controllable subspace; the correct recursion finds the same rank and the
    same subspace (principal angles < 1e-8); the paper's sign finds rank 4.
    """
    rng = np.random.default_rng(seed)
    sys, T, nc = _transformed_kalman(rng)
    t0 = 0.5
    W = ctrb_gramian(sys, t0, t0 + 1.5)
    assert _rank(W) == nc
    res = ltv_ctrb(sys, t0, full_output=True)
    assert res.rank == nc
    U, s, _ = np.linalg.svd(W)
    Um = np.linalg.svd(res.matrix)[0][:, :nc]
    assert subspace_angles(U[:, :nc], Um).max() < 1e-8
    assert subspace_angles(T(t0) @ np.eye(4)[:, :nc], Um).max() < 1e-8
    paper = ltv_ctrb(sys, t0, sign=+1, full_output=True)
    assert paper.rank == 4 != _rank(W)


def test_sign_both_directions_rotating_input():
    """B(t) = e^{±At} b with A a rotation generator (errata 4, both directions).

    ``B = e^{At} b``: z = e^{-At} x has ż = b u, uncontrollable (Gramian rank
    1); the paper's sign says rank 2, and so does the frozen-time ctrb.
    ``B = e^{-At} b``: controllable (rank 2); the paper's sign says rank 1.
    """
    A = np.array([[0.0, 1.0], [-1.0, 0.0]])
    b = np.array([1.0, 0.0])

    def rot(s):  # e^{A s}
        s = np.asarray(s)
        c, sn = np.cos(s), np.sin(s)
        return np.stack([np.stack([c, sn], -1), np.stack([-sn, c], -1)], -2)

    for direction, want, paper_says in ((+1, 1, 2), (-1, 2, 1)):
        sys = ltvsys(A, lambda t, d=direction: (rot(d * t) @ b)[..., None],
                     t_span=(0, 4))
        assert _rank(ctrb_gramian(sys, 0.2, 2.2)) == want
        assert ltv_ctrb(sys, 0.7, full_output=True).rank == want
        assert ltv_ctrb(sys, 0.7, sign=+1, full_output=True).rank == paper_says
        if direction == +1:  # frozen-time test wrongly says controllable
            assert np.linalg.matrix_rank(control.ctrb(A, sys.B(0.7))) == 2


def test_controllable_only_through_time_variation():
    """A = 0, B = [cos t, sin t]ᵀ: frozen ctrb rank 1 at every time, LTV rank 2."""
    sys = ltvsys(np.zeros((2, 2)),
                 lambda t: np.stack([np.cos(t), np.sin(t)], -1)[..., None],
                 t_span=(0, 3))
    for t in np.linspace(0, 3, 7):
        assert np.linalg.matrix_rank(control.ctrb(sys.A(t), sys.B(t))) == 1
        res = ltv_ctrb(sys, t, full_output=True)
        assert res.rank == 2 and res.full and res.ranks == [1, 2]
    assert _rank(ctrb_gramian(sys, 0.0, 1.0)) == 2


def test_uncontrollable_example_reported_uncontrollable():
    """ẋ₁ = a(t) x₁ + u, ẋ₂ = b(t) x₂: x₂ is never reached (rank 1 up to order 5)."""
    sys = ltvsys(lambda t: np.array([[np.sin(t), 0.0], [0.0, np.cos(t)]]),
                 np.array([[1.0], [0.0]]), t_span=(0, 2))
    res = ltv_ctrb(sys, 1.0, order=5, full_output=True)
    assert res.rank == 1 and not res.full and res.order == 5
    assert res.singular_values[-1] <= res.tol
    assert _rank(ctrb_gramian(sys, 0.0, 2.0)) == 1
    assert not constrained_controllability(sys, 1.0).controllable


def test_stall_is_not_final():
    """A = 0, B = [1, t²]ᵀ at t = 0: M₁ = 0 but M₂ ≠ 0 (rank 1, 1, 2)."""
    sys = ltvsys(np.zeros((2, 2)),
                 lambda t: np.stack([np.ones_like(t), t ** 2], -1)[..., None])
    res = ltv_ctrb(sys, 0.0, full_output=True, order=3)
    assert res.ranks == [1, 1, 2] and res.full


def test_result_object_and_order():
    sys = ltvsys(np.zeros((2, 2)),
                 lambda t: np.stack([np.cos(t), np.sin(t)], -1)[..., None])
    res = ltv_ctrb(sys, 0.1, full_output=True)
    assert isinstance(res, CtrbResult)
    text = str(res)
    for needle in ("rank 2 of 2", "singular values", "tolerance", "orders 0..1"):
        assert needle in text
    assert res.tol == pytest.approx(res.rtol * res.singular_values[0])
    assert ltv_ctrb(sys, 0.1).shape == (2, 2)
    assert ltv_ctrb(sys, 0.1, order=0).shape == (2, 1)
    assert ltv_ctrb(sys, 0.1, order=4, stop=False).shape == (2, 5)


def test_bad_inputs():
    sys = ltvsys(np.zeros((2, 2)), np.eye(2)[:, :1], t_span=(0, 1))
    with pytest.raises(TypeError, match="LTVSystem"):
        ltv_ctrb(control.ss(np.zeros((2, 2)), np.eye(2)[:, :1], np.eye(2), 0), 0.0)
    with pytest.raises(ValueError, match="t_span"):
        ltv_ctrb(sys, 5.0)
    with pytest.raises(ValueError, match="scalar"):
        ltv_ctrb(sys, [0.1, 0.2])
    with pytest.raises(ValueError, match="sign"):
        ltv_ctrb(sys, 0.5, sign=2)
    with pytest.raises(ValueError, match="order"):
        ltv_ctrb(sys, 0.5, order=-1)
    with pytest.raises(ValueError, match="rtol"):
        ltv_ctrb(sys, 0.5, rtol=-1.0)
    with pytest.raises(ValueError, match="t1"):
        ctrb_gramian(sys, 0.5, 0.2)
    with pytest.raises(ValueError, match="inv_tol"):
        constrained_controllability(sys, 0.5, inv_tol=0)
    with pytest.raises(ValueError, match="shape"):
        s2_nullspace_basis([0, 0, 1.0], [1.0, 0])
    with pytest.raises(ValueError, match="unit"):
        s2_nullspace_basis([0, 0, 2.0], [1.0, 0, 0])
    with pytest.raises(ValueError, match="finite t_span"):
        reduced_ltv(ltvsys(np.zeros((2, 2)), np.eye(2)[:, :1]))
    with pytest.raises(ValueError, match="N0"):
        reduced_ltv(sys, N0=np.eye(2)[:, :1])
    from ltvgeo.ltv import _matrix_taylor

    red = reduced_ltv(sys)
    with pytest.raises(TypeError, match="complex"):
        # the reduced basis is a numerical solution: not analytic in t
        _matrix_taylor(ltvgeo.taylor.TimeFunction(red.basis, (2, 2), "basis"),
                       np.array([0.5]), 2, None)


# ----------------------------------------------------------------------
# Gramian
# ----------------------------------------------------------------------
def test_gramian_lti_closed_form_and_restriction():
    """Double integrator on [0, T]: W = [[T³/3, -T²/2], [-T²/2, T]]."""
    sys = ltvsys([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]])
    T = 1.7
    W = ctrb_gramian(sys, 0.0, T)
    np.testing.assert_allclose(W, [[T ** 3 / 3, -T ** 2 / 2], [-T ** 2 / 2, T]],
                               rtol=1e-9)
    con = ltvsys([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]])
    Wr = ctrb_gramian(con, 0.0, T, restrict=True)
    np.testing.assert_allclose(Wr, [[T]], rtol=1e-9)


def test_gramian_steers_state_to_zero():
    """u(τ) = -Bᵀ Φ(t0,τ)ᵀ W⁻¹ s₀ drives s₀ to 0 at t1 (defines W's meaning)."""
    rng = np.random.default_rng(5)
    sys, _, _ = _transformed_kalman(rng, n=3, nc=3)
    t0, t1 = 0.2, 1.4
    W = ctrb_gramian(sys, t0, t1)
    s0 = rng.normal(size=3)
    lam = np.linalg.solve(W, s0)

    def rhs(t, y):
        s, Psi = y[:3], y[3:].reshape(3, 3)  # Psi = Φ(t0, t)
        u = -sys.B(t).T @ Psi.T @ lam
        return np.concatenate([sys.A(t) @ s + sys.B(t) @ u, (-Psi @ sys.A(t)).ravel()])

    sol = solve_ivp(rhs, (t0, t1), np.concatenate([s0, np.eye(3).ravel()]),
                    rtol=1e-11, atol=1e-12, method="DOP853")
    assert np.linalg.norm(sol.y[:3, -1]) < 1e-7 * np.linalg.norm(s0)


# ----------------------------------------------------------------------
# Proposition 1: 3D pendulum
# ----------------------------------------------------------------------
@pytest.mark.parametrize("method", ["analytic", "auto"])
def test_proposition1_pendulum3d_full_rank(method):
    """Rank 6 with [M₀ M₁] along random references (random SPD J, attitudes).

    The sixth singular value is ≥ 1e-4 σ_max in all cases (measured
    ≥ 2e-2), far above the 1e-9 tolerance.
    """
    rng = np.random.default_rng(10)
    for _ in range(6):
        p = Pendulum3D(J=_random_spd(rng), m=rng.uniform(0.1, 1),
                       rho=rng.normal(size=3) * 0.3)
        ref = pendulum3d_reference(p, rng, speed=rng.uniform(0.5, 3))
        ltv = variation_linearize(p, ref, method)
        for t in rng.uniform(0, 2, size=3):
            res = ltv_ctrb(ltv, t, full_output=True)
            assert res.rank == 6 and res.order == 1, str(res)
            assert res.singular_values[-1] > 1e-4 * res.singular_values[0]
            # B = [0; J⁻¹] and M₁ = Ḃ − A B has the top block −J⁻¹ (rank 3)
            Jinv = np.linalg.inv(p.params["J"])
            np.testing.assert_allclose(res.matrix[:3, 3:], -Jinv, rtol=1e-12,
                                       atol=1e-12 * np.abs(Jinv).max())


# ----------------------------------------------------------------------
# Lemmas 1-3: spherical pendulum
# ----------------------------------------------------------------------
def _spherical_cases(n_refs=5, seed=20):
    rng = np.random.default_rng(seed)
    for _ in range(n_refs):
        p = SphericalPendulum(m=rng.uniform(0.5, 2), l=rng.uniform(0.5, 2))
        ref = spherical_reference(p, rng, speed=rng.uniform(0.5, 3))
        yield p, ref, rng.uniform(0, 2, size=2)


@pytest.mark.parametrize("method", ["analytic", "auto"])
def test_lemmas_spherical_pendulum(method):
    """Lemma 1: C B = 0 and (C A + Ċ) N = 0 (relative residual < 1e-12;
    measured ≤ 4e-15). Lemma 3: rank 4 on the 4-dimensional N(C); the
    unconstrained rank never exceeds 4 up to order 5; the paper's + sign
    reads 6."""
    for p, ref, times in _spherical_cases():
        ltv = variation_linearize(p, ref, method)
        for t in times:
            res = constrained_controllability(ltv, t)
            assert isinstance(res, ConstrainedCtrbResult)
            assert res.dim == 4 and res.rank == 4 and res.controllable, str(res)
            assert max(res.invariance_relative.values()) < 1e-12
            assert res.leak < 1e-12
            full = ltv_ctrb(ltv, t, stop=False, full_output=True)
            assert max(full.ranks) == 4
            assert ltv_ctrb(ltv, t, sign=+1, full_output=True).rank == 6
            # with A₁₁ = ω̂_d, C A + Ċ vanishes identically, not only on N(C)
            Ac, Bc, Cc = ltv.taylor(t, 1)
            assert np.abs(Cc[0] @ Ac[0] + Cc[1]).max() < 1e-12 * np.abs(Ac[0]).max()


def test_lemma3_corrected_structure():
    """Errata 7: [B, M₁] = (1/ml)[[0, −q̂_d], [q̂_d, (q̇_d)^]], C [B M₁] = 0, rank 4."""
    for p, ref, times in _spherical_cases(3, seed=21):
        ml = p.params["m"] * p.params["l"]
        ltv = variation_linearize(p, ref, "analytic")
        for t in times:
            x, dx = ref.derivatives(t, 1)[0]
            q, qdot = x[:3], dx[:3]
            want = np.block([[np.zeros((3, 3)), -hat(q)], [hat(q), hat(qdot)]]) / ml
            M = ltv_ctrb(ltv, t, order=1, stop=False)
            np.testing.assert_allclose(M, want, atol=1e-12 * np.abs(want).max())
            assert np.abs(ltv.constraint(t) @ M).max() < 1e-12 * np.abs(M).max()
            assert np.linalg.matrix_rank(M) == 4
            # the printed "[B 𝒜B] N⊥ = 0" is false: [B M₁](q̂ω, q) = −2ω/(ml)
            w = x[3:]
            v = M @ np.r_[np.cross(q, w), q]
            np.testing.assert_allclose(v, np.r_[0, 0, 0, -2 * w / ml],
                                       atol=1e-12 * np.abs(M).max())
            assert np.linalg.norm(w) > 1e-3


def _projector(N):
    return N @ np.linalg.pinv(N)


def test_s2_nullspace_basis_corrected_lemma2():
    """Errata 6: the corrected basis spans N(C) for any ‖ω_d‖ (and ω_d = 0);
    the printed one only when ‖ω_d‖ = 1. Tolerances: round-off (1e-12)."""
    rng = np.random.default_rng(30)
    space = SphericalPendulum().space
    for scale in (0.0, 1e-14, 0.3, 1.0, 4.0):
        q = rng.normal(size=3)
        q /= np.linalg.norm(q)
        w = np.cross(q, rng.normal(size=3))
        w *= scale / max(np.linalg.norm(w), 1e-300)
        C = space.constraint(np.r_[q, w])
        N, Np = s2_nullspace_basis(q, w)
        np.testing.assert_allclose(N.T @ N, np.eye(4), atol=1e-12)
        np.testing.assert_allclose(Np.T @ Np, np.eye(2), atol=1e-12)
        assert np.abs(N.T @ Np).max() < 1e-12
        assert np.abs(C @ N).max() < 1e-12
        # N⊥ spans the row space of C (it is Cᵀ normalized)
        np.testing.assert_allclose(_projector(Np), _projector(C.T), atol=1e-12)
        # same subspace as the numerical null space
        num = np.linalg.svd(C)[2][2:].T
        np.testing.assert_allclose(_projector(N), _projector(num), atol=1e-12)
        # the printed Lemma 2 (4th column (q̂ω̃, −q), N⊥ = [[q, q̂ω̃], [0, q]])
        wt = w if scale > 0 else N[3:, 0]
        printed = np.column_stack([np.r_[0, 0, 0, wt], np.r_[0, 0, 0, np.cross(q, wt)],
                                   np.r_[wt, 0, 0, 0], np.r_[np.cross(q, wt), -q]])
        if scale == 1.0:
            assert np.abs(C @ printed).max() < 1e-12
        else:
            assert np.abs(C @ printed).max() > 1e-3
    # vectorized over a batch
    qs = rng.normal(size=(5, 3))
    qs /= np.linalg.norm(qs, axis=-1, keepdims=True)
    ws = np.cross(qs, rng.normal(size=(5, 3)))
    N, Np = s2_nullspace_basis(qs, ws)
    assert N.shape == (5, 6, 4) and Np.shape == (5, 6, 2)
    C = space.constraint(np.concatenate([qs, ws], -1))
    assert np.abs(C @ N).max() < 1e-12


def test_s2_basis_matches_constrained_result():
    p = SphericalPendulum()
    ref = spherical_reference(p, np.random.default_rng(31))
    ltv = variation_linearize(p, ref)
    res = constrained_controllability(ltv, 0.9)
    x = ref.state(0.9)
    N, Np = s2_nullspace_basis(x[:3], x[3:])
    np.testing.assert_allclose(_projector(N), _projector(res.N), atol=1e-12)
    np.testing.assert_allclose(_projector(Np), _projector(res.N_perp), atol=1e-12)
    text = str(res)
    assert "state-constrained controllable" in text and "dim 4" in text


def test_not_invariant_reported():
    """Double integrator with the constraint s₂ = 0: C B ≠ 0, not invariant."""
    sys = ltvsys([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[0.0, 1.0]])
    res = constrained_controllability(sys, 0.0)
    assert not res.invariant and not res.controllable
    assert res.invariance_residual["CB"] == pytest.approx(1.0)
    assert "FAILS" in str(res)


# ----------------------------------------------------------------------
# Quadrotor with load
# ----------------------------------------------------------------------
def test_quadrotor_load_state_constrained_controllable():
    """Paper reference and random ones: invariant (rel. residual < 1e-12),
    rank 16 on the 16-dim N(C) with orders 0..4; the unconstrained rank
    stays 16 (of 18) while the paper's + sign reads 18 > dim N(C); the
    smallest singular value ≥ 1e-7 σ_max (measured ≥ 2.7e-6, while the
    blocks are accurate to ~1e-13)."""
    p = QuadrotorLoad()
    refs = [quadrotor_reference(p)]
    rng = np.random.default_rng(40)
    refs += [quadrotor_reference(p, rng) for _ in range(2)]
    for ref in refs:
        ltv = variation_linearize(p, ref, "analytic")
        for t in (0.3, 1.6):
            res = constrained_controllability(ltv, t)
            assert res.controllable and res.dim == 16 and res.rank == 16, str(res)
            assert res.ctrb.order == 4
            assert max(res.invariance_relative.values()) < 1e-12
            assert res.singular_values[-1] > 1e-7 * res.singular_values[0]
            assert ltv_ctrb(ltv, t, order=6, stop=False, full_output=True).rank == 16
            assert ltv_ctrb(ltv, t, order=6, sign=+1, full_output=True).rank > 16


# ----------------------------------------------------------------------
# Reduced model
# ----------------------------------------------------------------------
def test_reduced_model_responses():
    """z(t) = N(t)ᵀ s(t) for s(0) ∈ N(C(0)) and the same input (tolerance
    1e-7: both integrations run at rtol 1e-10 over 1 s); N stays orthonormal
    and in N(C) (1e-8)."""
    p = SphericalPendulum()
    ref = spherical_reference(p, np.random.default_rng(50), T=1.0)
    ltv = variation_linearize(p, ref)
    red = reduced_ltv(ltv)
    assert red.nstates == 4 and red.nconstraint == 0 and red.ninputs == 3
    tt = np.linspace(0, 1, 9)
    Nt = red.basis(tt)
    assert np.abs(np.swapaxes(Nt, -1, -2) @ Nt - np.eye(4)).max() < 1e-8
    assert np.abs(ltv.constraint(tt) @ Nt).max() < 1e-8
    rng = np.random.default_rng(51)
    z0 = rng.normal(size=4)
    s0 = red.basis(0.0) @ z0
    du = rng.normal(size=3)

    def u(t):
        return du * np.cos(2 * t)

    tol = dict(rtol=1e-10, atol=1e-12, method="DOP853", t_eval=tt)
    def rhs(t, s):
        A, B, _ = ltv.sample(t)  # one evaluation of the model
        return A @ s + B @ u(t)

    full = solve_ivp(rhs, (0, 1), s0, **tol)
    rdc = solve_ivp(lambda t, z: red.A(t) @ z + red.B(t) @ u(t), (0, 1), z0, **tol)
    s, z = full.y.T, rdc.y.T
    Ns = np.einsum("kij,ki->kj", Nt, s)
    np.testing.assert_allclose(z, Ns, atol=1e-7 * np.abs(s).max())
    np.testing.assert_allclose(np.einsum("kij,kj->ki", Nt, z), s,
                               atol=1e-7 * np.abs(s).max())
    # the reduced model is also an LTVSystem for python-control
    resp = control.input_output_response(red, tt, np.zeros((3, len(tt))), z0)
    assert resp.states.shape == (4, len(tt))


# ----------------------------------------------------------------------
# properties
# ----------------------------------------------------------------------

_vec = arrays(np.float64, 3, elements=st.floats(-10, 10))


@given(_vec, _vec, st.floats(0, 20))
def test_s2_basis_property(qv, wv, scale):
    """For any q_d and ω_d ⊥ q_d: [N N⊥] is orthogonal, C N = 0 (1e-12 rel.)."""
    if np.linalg.norm(qv) < 1e-3:
        qv = np.array([0.0, 0.0, 1.0])
    q = qv / np.linalg.norm(qv)
    w = np.cross(q, wv)
    nw = np.linalg.norm(w)
    w = w * (scale / nw) if nw > 1e-6 else np.zeros(3)
    N, Np = s2_nullspace_basis(q, w)
    Q = np.hstack([N, Np])
    np.testing.assert_allclose(Q.T @ Q, np.eye(6), atol=1e-12)
    C = SphericalPendulum().space.constraint(np.r_[q, w])
    assert np.abs(C @ N).max() <= 1e-12 * max(1.0, scale)


@settings(max_examples=40)
@given(st.integers(0, 2 ** 31 - 1))
def test_random_kalman_forms_any_seed(seed):
    """Transformed Kalman forms: rank = controllable dimension, and the
    controllable subspace is T(t) span(e₁, e₂) (angles < 1e-8), at any time."""
    rng = np.random.default_rng(seed)
    sys, T, nc = _transformed_kalman(rng, n=3, nc=2)
    t = float(rng.uniform(0, 3))
    res = ltv_ctrb(sys, t, full_output=True)
    assert res.rank == nc
    U = np.linalg.svd(res.matrix)[0][:, :nc]
    assert subspace_angles(T(t)[:, :nc], U).max() < 1e-8


def test_linearization_taylor_shapes_and_bad_reference():
    """Vectorized times; a reference without Taylor coefficients is refused."""
    from ._refs import random_state, simulated_reference

    p = SphericalPendulum()
    ltv = variation_linearize(p, spherical_reference(p, np.random.default_rng(60)))
    Ac, Bc, Cc = ltv.taylor([0.1, 0.2], 3)
    assert Ac.shape == (2, 4, 6, 6) and Bc.shape == (2, 4, 6, 3)
    assert Cc.shape == (2, 4, 2, 6)
    np.testing.assert_allclose(Ac[:, 0], ltv.A([0.1, 0.2]), atol=1e-13)
    rng = np.random.default_rng(61)
    ref = simulated_reference(p, random_state(p.space, rng), lambda t: np.zeros(3))
    with pytest.raises((TypeError, ValueError), match="reference"):
        ltv_ctrb(variation_linearize(p, ref), 0.5)


def test_automatic_model_at_complex_batches():
    """Regression: variation_matrices at a batch of complex base points (used
    for the Taylor coefficients) broadcasts correctly; for the spherical
    pendulum (bilinear accelerations) it equals the analytic model there
    (1e-12: ε-Cauchy round-off)."""
    from ltvgeo.linearize import variation_matrices

    from ._refs import random_state

    p = SphericalPendulum()
    rng = np.random.default_rng(62)
    x = np.array([random_state(p.space, rng) for _ in range(4)])
    x = x + 0.05j * rng.normal(size=x.shape)
    u = rng.normal(size=(4, 3)) + 0.05j * rng.normal(size=(4, 3))
    A, B, C = variation_matrices(p, x, u)
    Aa, Ba, Ca = p.variation_matrices(x, u)
    assert A.shape == (4, 6, 6)
    np.testing.assert_allclose(A, Aa, atol=1e-12 * np.abs(Aa).max())
    np.testing.assert_allclose(B, Ba, atol=1e-12 * np.abs(Ba).max())


def test_reduced_model_taylor_and_ctrb():
    """The reduced model's Taylor series: value = A_r(t); its Silverman–Meadows
    blocks are Nᵀ times the full model's (M_full = N M_red, exact given
    invariance; 1e-8 relative: transport tolerance); rank 4 = dim N(C)."""
    p = SphericalPendulum()
    ref = spherical_reference(p, np.random.default_rng(52), T=1.0)
    ltv = variation_linearize(p, ref)
    red = reduced_ltv(ltv)
    t = 0.6
    Ar, Br, Cr = red.taylor(t, 3)
    np.testing.assert_allclose(Ar[0], red.A(t), atol=1e-12 * np.abs(Ar[0]).max())
    np.testing.assert_allclose(Br[0], red.B(t), atol=1e-12 * np.abs(Br[0]).max())
    assert Cr.shape == (4, 0, 4)
    Mr = ltv_ctrb(red, t, order=3, stop=False)
    Mf = ltv_ctrb(ltv, t, order=3, stop=False)
    np.testing.assert_allclose(red.basis(t) @ Mr, Mf, atol=1e-8 * np.abs(Mf).max())
    assert ltv_ctrb(red, t, full_output=True).rank == 4


def test_linearization_taylor_invariant_to_position_offset():
    """A, B do not depend on x_L: a 1e4 m offset of the flat output leaves the
    coefficients unchanged (1e-12 relative; the circle radii are chosen per
    component, so the large position does not hide the rotation's rate)."""
    import ltvgeo.taylor as tl

    p = QuadrotorLoad()

    def coeffs(off):
        ref = quadrotor_reference(p, xL=lambda t: tl.stack(
            [off + np.cos(t), np.sin(t), off + 0.5 * t], axis=-1))
        return variation_linearize(p, ref, "auto").taylor(1.0, 8)[0]

    a, b = coeffs(0.0), coeffs(1e4)
    scale = np.abs(a).max(axis=(1, 2), keepdims=True)
    assert np.all(np.abs(a - b) <= 1e-12 * scale)


# ----------------------------------------------------------------------
# faults (issues 13, 18): bounded orders, messages that name the options
# ----------------------------------------------------------------------
def test_order_bound_and_failure_messages():
    B = np.array([[0.0], [1.0]])
    sys = ltvsys(lambda t: np.array([[0.0, 1.0], [-np.cos(t), 0.0]]), B, t_span=(0, 1))
    with pytest.raises(ValueError, match=r"order=1000 is above 40"):
        ltv_ctrb(sys, 0.5, order=1000)
    with pytest.raises(TypeError, match="order"):
        ltv_ctrb(sys, 0.5, order=2.0)
    # sqrt has a branch point at t = 0: no circle resolves it; the message
    # names the entry, the time, the radii tried and an option ltv_ctrb takes
    bad = ltvsys(lambda t: np.array([[np.sqrt(t), 1.0], [0.0 * t, 0.0 * t]]), B,
                 t_span=(0, 1))
    with pytest.raises(ValueError, match=r"entry \[0, 0\] of A\(t\) do not decay on "
                                         r"any circle around t=0 \(radii 1 down to "
                                         r"1\.53e-05\).*radius=") as exc:
        ltv_ctrb(bad, 0.0)
    assert "flat output" not in str(exc.value) and "FlatOutput(" not in str(exc.value)
    with pytest.raises(ValueError, match="do not decay"):
        ltv_ctrb(bad, 0.0, radius=1e-3)  # the option exists on this path
    res = ltv_ctrb(bad, 0.5, radius=0.1, full_output=True)  # away from the branch
    assert res.rank == 2
    with pytest.raises(ValueError, match="radius"):
        constrained_controllability(sys, 0.5, radius=-1.0)
    assert reduced_ltv(sys, radius=0.5).nstates == 2
