"""Tests of the LQR in reduced coordinates of constrained models (lqr.reduced)."""

import types

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from ltvgeo.lqr import FiniteHorizonLQR, finite_horizon_lqr
from ltvgeo.ltv import ltvsys

from ._lqr_problems import eval_times, random_problem, relerr


@pytest.fixture
def small():
    return random_problem(1)


# ----------------------------------------------------------------------
SPH_Q = np.diag([50.0] * 3 + [15.0] * 3)  # paper Section VI-B weights
SPH_R = 0.25 * np.eye(3)
SPH_QF = np.eye(6)


def spherical_ltv(T):
    """The paper's spherical pendulum reference (tension 5 [c cos 1.5t,
    c sin 1.5t, 0.5], c = cos(π/6)) on (0, T), analytic linearization."""
    from ltvgeo.linearize import variation_linearize
    from ltvgeo.systems import SphericalPendulum

    sp = SphericalPendulum()
    c = np.cos(np.pi / 6)

    def tension(t):
        return 5 * np.stack([c * np.cos(1.5 * t), c * np.sin(1.5 * t),
                             0.5 + 0 * t], -1)

    return variation_linearize(sp, sp.reference(tension, (0.0, T)),
                               method="analytic")


@pytest.fixture(scope="module")
def spherical():
    ltv = spherical_ltv(1.0)
    full = finite_horizon_lqr(ltv, SPH_Q, SPH_R, SPH_QF)
    red = finite_horizon_lqr(ltv, SPH_Q, SPH_R, SPH_QF, coordinates="reduced")
    return ltv, full, red


def z_riccati(A, B, Qz, Qfz, R, t_span, t_eval, rtol=1e-12):
    """Independent reference: the Riccati equation in z with a time-varying
    state weight Qz(t), DOP853 on the full (non-symmetrized) matrix."""
    Ri = np.linalg.inv(R)
    d = Qfz.shape[0]

    def rhs(t, y):
        S = y.reshape(d, d)
        At, Bt = A(t), B(t)
        return -(Qz(t) + At.T @ S + S @ At - S @ Bt @ Ri @ Bt.T @ S).ravel()

    t0, t1 = t_span
    sol = solve_ivp(rhs, (t1, t0), Qfz.ravel(), method="DOP853", rtol=rtol,
                    atol=rtol * 1e-3 * np.abs(Qfz).max(), dense_output=True)
    assert sol.success
    return sol.sol(t_eval).T.reshape(-1, d, d)


@pytest.mark.slow  # reduced_ltv's basis transport and a DOP853 z-Riccati: ~7 s
def test_reduced_matches_independent_z_riccati(spherical):
    # S_z from an independent solver: reduced_ltv's transported basis N(t)
    # (DOP853, ~1e-10) and the z-Riccati with Q_z(t) = Nᵀ Q N at rtol 1e-11.
    from ltvgeo.controllability import reduced_ltv

    ltv, full, red = spherical
    zsys = reduced_ltv(ltv)
    te = eval_times(0.0, 1.0, 7)

    def Qz(t):
        N = zsys.basis(t)
        return N.T @ SPH_Q @ N

    NT = zsys.basis(1.0)
    Sz = z_riccati(zsys.A, zsys.B, Qz, NT.T @ SPH_QF @ NT, SPH_R, (0.0, 1.0), te,
                   rtol=1e-11)
    N = zsys.basis(te)
    Nt = np.swapaxes(N, -1, -2)
    # interpolated table (between nodes included) within 1e-8 relative; the
    # reference is good to ~1e-10 (measured 7e-10 at T = 2 for the table)
    assert relerr(Nt @ red.S(te) @ N, Sz) <= 1e-8
    Kz = np.linalg.inv(SPH_R) @ np.swapaxes(zsys.B(te), -1, -2) @ Sz
    assert np.abs(red.K(te) @ N - Kz).max() <= 1e-8 * np.abs(Kz).max()
    # the full-coordinate solution restricted to N(C) is the same S_z (theory:
    # trajectories from N(C) never leave it, so both problems coincide there)
    assert relerr(Nt @ full.S(te) @ N, Sz) <= 1e-8
    assert np.abs(full.K(te) @ N - Kz).max() <= 1e-8 * np.abs(Kz).max()
    assert red.coordinates == "reduced" and full.coordinates == "full"
    assert red.info["coordinates"] == "reduced"
    assert red.info["constraint_rows"] == 2
    assert red.info["invariance_residual"] <= 1e-14


def test_reduced_table_lives_on_constraint_subspace(spherical):
    ltv, full, red = spherical
    tp = red.timepts
    C = ltv.constraint(tp)
    CT = np.swapaxes(C, -1, -2)
    S, K = red.S_table, red.K_table
    assert np.array_equal(S, np.swapaxes(S, -1, -2))
    lam = np.linalg.eigvalsh(S)
    # PSD of rank 4 = dim N(C): two eigenvalues at round-off (~1e-14 here)
    assert lam.min() >= -1e-12 * lam.max()
    assert np.all(lam[:, 2] > 1e-3 * lam.max())
    assert np.all(np.abs(lam[:, :2]) <= 1e-12 * lam.max())
    # C-directions in the null space at the nodes (round-off: 1e-14)
    assert np.abs(S @ CT).max() <= 1e-12 * np.abs(S).max()
    assert np.abs(K @ CT).max() <= 1e-12 * np.abs(K).max()
    # and between the nodes to the interpolation accuracy (measured 6e-10)
    te = eval_times(0.0, 1.0, 3)
    Ce = np.swapaxes(ltv.constraint(te), -1, -2)
    assert np.abs(red.S(te) @ Ce).max() <= 1e-8 * np.abs(S).max()
    assert np.abs(red.K(te) @ Ce).max() <= 1e-8 * np.abs(K).max()
    # K = R⁻¹ Bᵀ S also on the reduced table (C B = 0)
    B = ltv.B(tp)
    assert np.allclose(K, np.linalg.inv(SPH_R) @ np.swapaxes(B, -1, -2) @ S,
                       rtol=0, atol=1e-12 * np.abs(K).max())
    # the full table does react to the constrained directions (measured:
    # |S Cᵀ| ≈ 1.1 max|S|, |K Cᵀ| ≈ 0.8 max|K|)
    CT = np.swapaxes(ltv.constraint(full.timepts), -1, -2)
    assert np.abs(full.S_table @ CT).max() >= 0.1 * np.abs(full.S_table).max()
    assert np.abs(full.K_table @ CT).max() >= 0.1 * np.abs(full.K_table).max()


def test_reduced_slopes_are_the_derivatives(spherical):
    # the stored dS, dK of the projected table are the exact slopes:
    # centred differences of the table's own interpolant at interior nodes
    # agree with them to O(h²) + round-off (h = 1e-6 s)
    _, _, red = spherical
    tp = red.timepts
    k = np.arange(5, len(tp) - 5, max(1, len(tp) // 20))
    h = 1e-6
    for dM, f in ((red.dS_table, red.S), (red.dK_table, red.K)):
        fd = (f(tp[k] + h) - f(tp[k] - h)) / (2 * h)
        assert np.abs(fd - dM[k]).max() <= 1e-5 * np.abs(dM).max()


def test_reduced_ignores_normal_weights(spherical):
    # theory: the reduced problem sees Q, Qf only through Nᵀ Q N, Nᵀ Qf N.
    # A terminal weight along the constrained directions C(T)ᵀ C(T) changes
    # the full-coordinate S (its normal block) but not the reduced one.
    ltv, full, red = spherical
    CT1 = ltv.constraint(1.0)
    Qf2 = SPH_QF + 10.0 * CT1.T @ CT1
    full2 = finite_horizon_lqr(ltv, SPH_Q, SPH_R, Qf2, timepts=full.timepts)
    # both reduced solves on the same user grid (and so the same internal
    # grid; the fixture's own solve has another)
    red, red2 = (finite_horizon_lqr(ltv, SPH_Q, SPH_R, Qf_, timepts=red.timepts,
                                    coordinates="reduced") for Qf_ in (SPH_QF, Qf2))
    scale = np.abs(red.S_table).max()
    # (measured: the normal block changes by 16.9, max |S| = 24)
    assert np.abs(full2.S_table - full.S_table).max() >= 0.5 * scale
    # equal up to round-off on the same grid (measured 7e-16 relative: the
    # N(C) block of the discrete maps does not see the normal weight either)
    assert np.abs(red2.S_table - red.S_table).max() <= 1e-10 * scale
    assert np.abs(red2.K_table - red.K_table).max() <= 1e-10 * np.abs(
        red.K_table).max()


def rotating_invariant_problem(seed, T=1.5):
    """Random 3-state LTV system with an exactly invariant, rotating
    constraint: s = R(t) s̃ with R(t) = exp(ω t â), s̃ = (z̃, y),
    d/dt s̃ = [[A_z(t), f], [0, μ]] s̃ + [[B_z], [0]] u, C(t) = e₃ᵀ R(t)ᵀ.
    Known reduced coordinates z̃ with basis N̂(t) = R(t)[:, :2]."""
    rng = np.random.default_rng(seed)
    a = rng.normal(size=3)
    a /= np.linalg.norm(a)
    Ka = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    om = rng.uniform(0.5, 3.0)
    Az0, Az1 = rng.normal(size=(2, 2, 2))
    f = rng.normal(size=2)
    mu = rng.normal()
    Bz = rng.normal(size=(2, 2))
    w = rng.uniform(0.5, 3.0)

    def Rot(t):
        t = np.asarray(t)[..., None, None]
        return np.eye(3) + np.sin(om * t) * Ka + (1 - np.cos(om * t)) * (Ka @ Ka)

    def Az(t):
        return Az0 + Az1 * np.sin(w * np.asarray(t)[..., None, None])

    def Atil(t):
        z = Az(t)
        out = np.zeros(z.shape[:-2] + (3, 3), dtype=z.dtype)
        out[..., :2, :2] = z
        out[..., :2, 2] = f
        out[..., 2, 2] = mu
        return out

    Bt = np.vstack([Bz, np.zeros((1, 2))])

    def A(t):
        Rt = Rot(t)
        return Rt @ Atil(t) @ np.swapaxes(Rt, -1, -2) + om * Ka

    def B(t):
        return Rot(t) @ Bt

    def C(t):
        return np.swapaxes(Rot(t), -1, -2)[..., 2:, :]

    sys = ltvsys(A, B, C, t_span=(0.0, T))
    L = rng.normal(size=(3, 3))
    Q = L @ L.T / 3 + 0.1 * np.eye(3)
    R = np.diag(rng.uniform(0.5, 2.0, size=2))
    Lf = rng.normal(size=(3, 3))
    Qf = Lf @ Lf.T / 3
    return sys, Q, R, Qf, Az, Bz, lambda t: Rot(t)[..., :, :2]


@settings(max_examples=2)
@given(seed=st.integers(0, 2**31 - 1))
def test_reduced_on_rotating_invariant_subspace(seed):
    # independent of reduced_ltv and of the projection: the z̃-Riccati of the
    # known reduced model with the time-varying weight N̂ᵀ Q N̂
    sys, Q, R, Qf, Az, Bz, Nh = rotating_invariant_problem(seed)
    red = finite_horizon_lqr(sys, Q, R, Qf, coordinates="reduced")
    te = eval_times(0.0, 1.5, seed)
    NT = Nh(1.5)
    Sz = z_riccati(Az, lambda t: Bz, lambda t: Nh(t).T @ Q @ Nh(t),
                   NT.T @ Qf @ NT, R, (0.0, 1.5), te)
    N = Nh(te)
    Nt = np.swapaxes(N, -1, -2)
    # 1e-8 relative between the nodes (rtol 1e-9 table, 1e-12 reference).
    # The full S can be much larger than its N(C) block (here up to 175x);
    # the error control measures the projected table: over 154 seeds the
    # relative error of S_z measured ≤ 9.8e-10 (3.8e-9 with the error control
    # on the full S), of the full S (relative to its own norm) ≤ 9e-10.
    assert relerr(Nt @ red.S(te) @ N, Sz) <= 1e-8
    # the normal direction (the third column of R(t)) is in the null space
    nrm = sys.constraint(te)[:, 0, :]
    assert np.abs(np.einsum("kij,kj->ki", red.S(te), nrm)).max() <= \
        1e-8 * np.abs(Sz).max()
    # the full-coordinate table agrees on N(C) even though the normal state
    # y is driven (μ ≠ 0) and drives z̃ (f ≠ 0)
    # (to the full solver's accuracy, relative to the full S)
    full = finite_horizon_lqr(sys, Q, R, Qf)
    Sf = full.S(te)
    assert np.max(np.linalg.norm(Nt @ Sf @ N - Sz, axis=(1, 2))
                  / np.linalg.norm(Sf, axis=(1, 2))) <= 1e-8


def test_reduced_user_grid_and_solve_ivp(spherical):
    ltv, _, red = spherical
    tp = np.unique(np.r_[np.linspace(0.0, 1.0, 60), 1.0 - np.logspace(-6, -1, 40)])
    user = finite_horizon_lqr(ltv, SPH_Q, SPH_R, SPH_QF, timepts=tp,
                              coordinates="reduced")
    assert np.array_equal(user.timepts, tp) and user.coordinates == "reduced"
    # values at the user's nodes do not depend on the grid (1e-8: both 1e-9)
    assert relerr(user.S_table, red.S(tp)) <= 1e-8
    # method="solve_ivp" projects in the same way (cheap callables: the
    # rotating problem); LSODA at rtol 1e-10 against the Magnus table
    sys, Q, R, Qf, *_ = rotating_invariant_problem(11)
    mag = finite_horizon_lqr(sys, Q, R, Qf, coordinates="reduced")
    tp = np.linspace(0.0, 1.5, 31)
    ivp = finite_horizon_lqr(sys, Q, R, Qf, method="solve_ivp", rtol=1e-10,
                             integrator="LSODA", timepts=tp,
                             coordinates="reduced")
    assert relerr(ivp.S_table, mag.S(tp)) <= 1e-7
    C = sys.constraint(tp)
    assert np.abs(ivp.S_table @ np.swapaxes(C, -1, -2)).max() <= \
        1e-12 * np.abs(ivp.S_table).max()


@pytest.mark.parametrize("suffix", [".npz", ".json"])
def test_reduced_save_load(tmp_path, suffix, spherical):
    _, _, red = spherical
    path = tmp_path / f"red{suffix}"
    red.save(path)
    back = FiniteHorizonLQR.load(path)
    assert back.coordinates == "reduced"
    t = np.linspace(0.0, 1.0, 77)
    assert np.array_equal(back.K(t), red.K(t))
    assert "coordinates reduced" in str(back)


def test_load_file_without_coordinates_is_full(tmp_path):
    import json

    sys, Q, R, Qf = random_problem(4)
    lqr = finite_horizon_lqr(sys, Q, R, Qf)
    path = tmp_path / "old.json"
    lqr.save(path)
    doc = json.loads(path.read_text())
    del doc["coordinates"]  # a file written before the option existed
    path.write_text(json.dumps(doc))
    assert FiniteHorizonLQR.load(path).coordinates == "full"


def test_reduced_without_constraint_rows_equals_full(small):
    sys, Q, R, Qf = small
    full = finite_horizon_lqr(sys, Q, R, Qf)
    red = finite_horizon_lqr(sys, Q, R, Qf, coordinates="reduced")
    assert np.array_equal(red.S_table, full.S_table)
    assert np.array_equal(red.K_table, full.K_table)
    assert red.coordinates == "reduced" and red.info["constraint_rows"] == 0


@pytest.mark.parametrize("value", ["Reduced", "z", None, 1, ("full",)])
def test_bad_coordinates(small, value):
    sys, Q, R, Qf = small
    # a str that is not an option: ValueError; another kind: TypeError
    err = ValueError if isinstance(value, str) else TypeError
    with pytest.raises(err, match=r"coordinates must be one of \('full', 'reduced'\)"):
        finite_horizon_lqr(sys, Q, R, Qf, coordinates=value)
    lqr = finite_horizon_lqr(sys, Q, R, Qf)
    with pytest.raises(ValueError, match="coordinates must be one of"):
        FiniteHorizonLQR(lqr.timepts, lqr.S_table, lqr.dS_table, lqr.K_table,
                         lqr.dK_table, Q, R, Qf, coordinates="z")


def test_reduced_refuses_non_invariant_constraint():
    # double integrator with the constraint s₂ = 0: C B ≠ 0, not invariant
    sys = ltvsys([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[0.0, 1.0]],
                 t_span=(0.0, 1.0))
    with pytest.raises(ValueError, match=r"invariant.*C B is 1\.00e\+00"):
        finite_horizon_lqr(sys, np.eye(2), np.eye(1), np.eye(2),
                           coordinates="reduced")
    # C B = 0 but (C A + Ċ) N ≠ 0: s₁ = 0 with ṡ₁ = s₂
    sys = ltvsys([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]],
                 t_span=(0.0, 1.0))
    with pytest.raises(ValueError, match=r"\(C A \+ dC/dt\) N"):
        finite_horizon_lqr(sys, np.eye(2), np.eye(1), np.eye(2),
                           coordinates="reduced")
    # the full-coordinate LQR of the same model is fine
    finite_horizon_lqr(sys, np.eye(2), np.eye(1), np.eye(2))


def test_reduced_refuses_dependent_constraint_rows():
    A = np.zeros((3, 3))
    B = np.array([[1.0], [0.0], [0.0]])
    sys = ltvsys(A, B, [[0.0, 0.0, 1.0], [0.0, 0.0, 2.0]], t_span=(0.0, 1.0))
    with pytest.raises(ValueError, match="linearly independent constraint rows"):
        finite_horizon_lqr(sys, np.eye(3), np.eye(1), np.eye(3),
                           coordinates="reduced")


def test_reduced_closed_loop_fig4():
    # the paper's Fig 4 case (q₀ = [-√2/2, 0, -√2/2]) on a 2 s horizon with
    # the fast step of reproduce_fig4: both laws converge; they differ because
    # the nonlinear error has a component along the constrained directions
    # (C s ≠ 0 at second order), which only the full law feeds back
    from ltvgeo import simulate, variation_linearize
    from ltvgeo.paper import paper_case

    case = paper_case("spherical", horizon=2.0)
    ltv = variation_linearize(case.plant, case.reference)
    ref = case.reference.resample(case.plant, dt=0.01)
    x0 = case.initial_states["fig4"]
    out = {}
    for coords in ("full", "reduced"):
        lqr = finite_horizon_lqr(ltv, case.Q, case.R, case.Qf, rtol=1e-6,
                                 coordinates=coords)
        resp = simulate(case.plant, lqr, x0, reference=ref, dt=5e-3)
        psi = np.asarray(resp.metric_norm("psi_q"))
        assert not np.any(resp.diverged)
        # converged: Ψ_q from 3.4e-2 (peak) to 6.9e-6 (full), 5.5e-6
        # (reduced) at T = 2 s (3.5e-8, 3.8e-8 at T = 3 s)
        assert psi[-1] <= 1e-4 and psi.max() >= 1e-2
        out[coords] = (resp.settling_time("psi_q", 1e-3), np.asarray(resp.states))
    # settling times (Ψ_q ≤ 1e-3) measured 0.825 s (full), 0.815 s (reduced)
    assert abs(out["full"][0] - out["reduced"][0]) <= 0.2
    assert np.abs(out["full"][1] - out["reduced"][1]).max() >= 1e-3


@pytest.mark.slow  # eight closed-loop runs
def test_full_and_reduced_closed_loops_differ_at_the_predicted_order():
    # theory: the laws differ only through C s. The consistent error map has
    # C s = O(|s|²), so the closed loops from x0 = retract(x_d, ε s0), s0 in
    # N(C), differ by O(ε²); the paper's printed e_ω is off N(C) at first
    # order, so they differ by O(ε). Measured ratios for ε = 0.1 → 0.05:
    # 3.99 (consistent), 2.00 (paper).
    from ltvgeo import simulate, variation_linearize
    from ltvgeo.paper import paper_case

    case = paper_case("spherical", horizon=3.0)
    ltv = variation_linearize(case.plant, case.reference)
    ref = case.reference.resample(case.plant, dt=0.01)
    lqrs = [finite_horizon_lqr(ltv, case.Q, case.R, case.Qf, rtol=1e-6,
                               coordinates=c) for c in ("full", "reduced")]
    C0 = ltv.constraint(0.0)
    P0 = np.eye(6) - C0.T @ np.linalg.solve(C0 @ C0.T, C0)
    s0 = P0 @ np.array([0.3, -0.2, 0.1, 0.5, 0.2, -0.4])
    for conv, order in (("consistent", 2), ("paper", 1)):
        gap = []
        for eps in (0.1, 0.05):
            x0 = case.plant.space.retract(ref.state(0.0), eps * s0)
            X = [np.asarray(simulate(case.plant, lqr, x0, reference=ref, dt=5e-3,
                                     convention=conv).states) for lqr in lqrs]
            gap.append(np.abs(X[0] - X[1]).max())
        assert gap[0] / gap[1] == pytest.approx(2.0 ** order, rel=0.1)


def test_reduced_invariance_check_without_taylor():
    # a duck-typed model without taylor(): dC/dt from 4th-order differences
    # of constraint(t) (measured residual 1e-12 on the rotating problem)
    sys, Q, R, Qf, Az, Bz, Nh = rotating_invariant_problem(5)
    duck = types.SimpleNamespace(A=sys.A, B=sys.B, constraint=sys.constraint,
                                 t_span=sys.t_span, nstates=3, ninputs=2,
                                 nconstraint=1)
    red = finite_horizon_lqr(duck, Q, R, Qf, coordinates="reduced")
    assert red.info["invariance_residual"] <= 1e-9
    ref = finite_horizon_lqr(sys, Q, R, Qf, coordinates="reduced", tabulate=False)
    assert np.array_equal(red.S_table, ref.S_table)
    # and a non-invariant duck is still refused: s₁ = 0 with ṡ₁ = s₂
    dbl = ltvsys([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]],
                 t_span=(0.0, 1.0))
    duck = types.SimpleNamespace(A=dbl.A, B=dbl.B, constraint=dbl.constraint,
                                 t_span=dbl.t_span, nstates=2, ninputs=1,
                                 nconstraint=1)
    with pytest.raises(ValueError, match=r"\(C A \+ dC/dt\) N"):
        finite_horizon_lqr(duck, np.eye(2), np.eye(1), np.eye(2), coordinates="reduced")
