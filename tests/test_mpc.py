"""Tests of ltvgeo.mpc: ZOH discretization, discrete TV-LQR, rotor map, limits
and the variation MPC (equivalence, convergence, limits, constraint, errors).

Tolerances: the ZOH step is compared with DOP853 at rtol 1e-13 (its own
error is far below the bounds); QP solutions that must equal a Riccati
solution are solved with eps_abs = eps_rel = 1e-10, so 1e-6 leaves four
orders for the solver's tolerance scaled by the input size; limits are
checked to 1e-12 relative (the exact clip onto the limits leaves round-off
of G G⁻¹ only); C s to 1e-9 absolute on unit-scale errors (the reduced
coordinates give round-off, ~1e-16).
"""

import importlib.util
import warnings

import numpy as np
import pytest
import scipy.linalg as sla

import ltvgeo as lg
from ltvgeo.mpc import (
    InputLimits,
    MPCFallbackWarning,
    create_variation_mpc_iosystem,
    discrete_tvlqr,
    rotor_mixer,
    rotor_thrust_limits,
    rotor_thrusts,
    variation_mpc,
    zoh_discretize,
)
from ltvgeo.paper import paper_case

TIGHT = dict(eps_abs=1e-10, eps_rel=1e-10, max_iter=200000)
HOVER = (0.5 + 0.087) * 9.81 / 4  # per-rotor hover thrust of the default plant


@pytest.fixture(scope="module")
def quad():
    case = paper_case("quadload", params="printed", horizon=2.0)
    return case, lg.variation_linearize(case.plant, case.reference)


@pytest.fixture(scope="module")
def pend():
    case = paper_case("pendulum3d", horizon=2.0)
    return case, lg.variation_linearize(case.plant, case.reference)


def _perturbed(case, t, scale, rng):
    sp = case.plant.space
    s = scale * rng.normal(size=sp.nerror)
    return sp.project(sp.retract(case.reference.state(t), s))


# ----------------------------------------------------------------------------
# discretization
# ----------------------------------------------------------------------------
def test_zoh_constant_model_is_the_matrix_exponential(rng):
    A, B = rng.normal(size=(4, 4)), rng.normal(size=(4, 2))
    sys = lg.ltvsys(A, B, t_span=(0.0, 1.0))
    Ad, Bd = zoh_discretize(sys, [0.0, 0.3])
    M = np.zeros((6, 6))
    M[:4, :4], M[:4, 4:] = A, B
    E = sla.expm(0.3 * M)
    # constant generator: Magnus is exact; only the two expm kernels differ
    assert np.abs(Ad[0] - E[:4, :4]).max() <= 1e-13 * np.abs(E).max()
    assert np.abs(Bd[0] - E[:4, 4:]).max() <= 1e-13 * np.abs(E).max()


def _zoh_composed(ltv, t0, h, pieces=128):
    """The ZOH transition over [t0, t0 + h] composed from ``pieces`` substeps:
    error ~pieces⁻⁴ of one step's (a wrong Magnus coefficient would still
    converge under composition, but the ratio test below would see order 3)."""
    Ad, Bd = zoh_discretize(ltv, np.linspace(t0, t0 + h, pieces + 1))
    A, B = np.eye(Ad.shape[1]), np.zeros(Bd.shape[1:])
    for Ai, Bi in zip(Ad, Bd):
        A, B = Ai @ A, Ai @ B + Bi
    return A, B


def test_zoh_fourth_order_on_the_quadrotor_load(quad):
    """Local error O(h⁵): halving h divides the absolute error by ~32; at
    h = 0.02 it is ≤ 1e-8 relative to |A_d|, |B_d| (measured 3.8e-9 on B_d
    and 9e-10 on A_d, also against DOP853 at rtol 1e-13)."""
    _, ltv = quad
    errs, scale = [], None
    for h in (0.02, 0.01):
        Ad, Bd = zoh_discretize(ltv, [0.3, 0.3 + h])
        Ar, Br = _zoh_composed(ltv, 0.3, h)
        if scale is None:
            scale = (np.abs(Ar).max(), np.abs(Br).max())
        errs.append(max(np.abs(Ad[0] - Ar).max() / scale[0],
                        np.abs(Bd[0] - Br).max() / scale[1]))
    assert errs[0] <= 1e-8
    assert errs[0] / errs[1] >= 24.0  # local order ≥ 4.6 (measured ratio ~32)


# ----------------------------------------------------------------------------
# discrete TV-LQR
# ----------------------------------------------------------------------------
def test_discrete_tvlqr_reaches_the_dare_on_a_constant_model():
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    sys = lg.ltvsys(A, B, t_span=(0.0, 30.0))
    h = 0.05
    dl = discrete_tvlqr(sys, np.eye(2), 2.0 * np.eye(1), np.zeros((2, 2)), h)
    Ad, Bd = dl.Ad[0], dl.Bd[0]
    S = sla.solve_discrete_are(Ad, Bd, h * np.eye(2), 2.0 * h * np.eye(1))
    K = np.linalg.solve(2.0 * h + Bd.T @ S @ Bd, Bd.T @ S @ Ad)
    # 30 s of a contracting recursion from S = 0: converged to round-off
    assert np.abs(dl.S[0] - S).max() <= 1e-10 * np.abs(S).max()
    assert np.abs(dl.gains[0] - K).max() <= 1e-10 * np.abs(K).max()


def test_discrete_tvlqr_reduced_equals_full_on_the_constraint_subspace(quad):
    """The exact discretization keeps N(C) invariant (to its own error), so
    the full and reduced designs agree on N(C) (measured 2e-10 relative)."""
    case, ltv = quad
    full = discrete_tvlqr(ltv, case.Q, case.R, case.Qf, 0.02)
    red = discrete_tvlqr(ltv, case.Q, case.R, case.Qf, 0.02, coordinates="reduced")
    N = red.bases[:-1]
    d = np.abs((full.gains - red.gains) @ N).max()
    assert d <= 1e-7 * np.abs(full.gains).max()
    C = ltv.constraint(red.timepts[:-1])
    assert np.abs(red.gains @ np.swapaxes(C, 1, 2)).max() <= 1e-12 * np.abs(
        red.gains).max()


def test_discrete_tvlqr_bad_input(pend):
    case, ltv = pend
    with pytest.raises(ValueError, match="divide"):
        discrete_tvlqr(ltv, case.Q, case.R, case.Qf, 0.3)
    with pytest.raises(ValueError, match="shape"):
        discrete_tvlqr(ltv, np.eye(5), case.R, case.Qf, 0.02)
    with pytest.raises(TypeError, match="unexpected"):
        discrete_tvlqr(ltv, case.Q, case.R, case.Qf, 0.02, horizon=3)
    with pytest.raises(ValueError, match="coordinates"):
        discrete_tvlqr(ltv, case.Q, case.R, case.Qf, 0.02, coordinates="half")


# ----------------------------------------------------------------------------
# rotors and limits
# ----------------------------------------------------------------------------
def test_rotor_mixer_is_the_sum_of_forces_and_moments(rng):
    d, c = 0.21, 0.013
    G = rotor_mixer(d, c)
    f = rng.uniform(0.5, 2.0, size=4)
    e3 = np.array([0.0, 0.0, 1.0])
    pos = d * np.array([[1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0]], float)
    spin = np.array([-1.0, 1.0, -1.0, 1.0])
    M = sum(np.cross(pos[i], f[i] * e3) + spin[i] * c * f[i] * e3 for i in range(4))
    # four products and sums per entry against another order of the same sums
    want = np.r_[f.sum(), M]
    assert np.abs(G @ f - want).max() <= 8 * np.finfo(float).eps * np.abs(want).max()
    u = G @ f
    assert np.allclose(rotor_thrusts(u, d, c), f, rtol=0, atol=1e-14)


def test_input_limits_clip_is_exact_and_idempotent(rng):
    lim = rotor_thrust_limits(1.3 * HOVER)
    U = rng.normal(scale=3.0, size=(200, 4)) + [4 * HOVER, 0, 0, 0]
    Uc = lim.clip(U)
    assert lim.violation(Uc).max() <= 1e-12 * 1.3 * HOVER
    inside = lim.violation(U) == 0
    assert np.array_equal(Uc[inside], U[inside])
    assert np.abs(lim.clip(Uc) - Uc).max() <= 1e-14 * np.abs(Uc).max()
    with pytest.raises(ValueError, match="lower limit"):
        rotor_thrust_limits(1.0, f_min=2.0)


# ----------------------------------------------------------------------------
# the MPC
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["pendulum3d", "quadload"])
def test_first_move_equals_the_discrete_tvlqr_without_active_limits(name, quad,
                                                                   pend, rng):
    """Bellman: with the discrete TV-LQR's cost-to-go as terminal weight the
    unconstrained MPC is that LQR, also in the shrinking horizon at the end
    (measured ≤ 2e-11)."""
    case, ltv = pend if name == "pendulum3d" else quad
    mpc = variation_mpc(case.plant, case.reference, case.Q, case.R, 20, 0.02,
                        Qf=case.Qf, ltv=ltv, solver_options=TIGHT)
    K = len(mpc.timepts) - 1
    for k in (0, 37, K - 5, K - 1):
        t = mpc.timepts[k]
        x = _perturbed(case, t, 0.2, rng)
        u = mpc(t, x)
        ul = mpc.dlqr(t, x)
        assert np.abs(u - ul).max() <= 1e-6 * max(1.0, np.abs(ul).max())
        assert mpc.records[-1].status == "solved"


def test_predictions_satisfy_the_constraint_and_the_model(quad, rng):
    case, ltv = quad
    lim = rotor_thrust_limits(1.3 * HOVER)
    mpc = variation_mpc(case.plant, case.reference, case.Q, case.R, 20, 0.02,
                        Qf=case.Qf, ltv=ltv, input_bounds=lim)
    for k in (0, 50, 95):  # 95: the horizon passes the end of the reference
        t = mpc.timepts[k]
        plan = mpc.solve(t, _perturbed(case, t, 0.5, rng))
        inside = plan.t <= case.reference.t_span[1] + 1e-12
        C = ltv.constraint(plan.t[inside])
        Cs = np.einsum("nij,nj->ni", C, plan.s[inside])
        assert np.abs(Cs).max() <= 1e-9
        # the planned applied inputs respect the limits (solver tolerance)
        assert lim.violation(plan.u).max() <= 1e-3 * HOVER
        # the prediction is the ZOH model driven by the plan
        dl = mpc.dlqr
        j = min(3, int(inside.sum()) - 2)
        s_next = dl.Ad[k + j] @ plan.s[j] + dl.Bd[k + j] @ plan.du[j]
        assert np.abs(s_next - plan.s[j + 1]).max() <= 1e-9 * max(
            1.0, np.abs(plan.s).max())


def test_tends_to_the_continuous_tvlqr_at_first_order(pend):
    """First move against u_d − K s of the continuous TV-LQR as dt → 0.

    Slower closed loop than the paper's (R = 50 I: the fastest mode is then
    ≈ −25 s⁻¹ instead of −249 s⁻¹, so that dt = 0.01 … 0.0025 is in the
    asymptotic range h|λ| < 1). Fitted order 0.9–1.1 (measured 1.0).
    """
    case = paper_case("pendulum3d", horizon=0.5)
    ltv = lg.variation_linearize(case.plant, case.reference)
    R = 50.0 * np.eye(3)
    # rtol 1e-7: far below the discretization errors resolved here (≥ 1e-3)
    lqr = lg.finite_horizon_lqr(ltv, case.Q, R, case.Qf, rtol=1e-7)
    x = case.plant.space.project(case.plant.space.retract(
        case.reference.state(0.0), np.array([0.3, -0.2, 0.1, 0.5, 0.2, -0.4])))
    s0 = case.plant.space.error(x, case.reference.state(0.0))
    uc = case.reference.input(0.0) - lqr.K(0.0) @ s0
    dts = np.array([0.01, 0.005, 0.0025])
    errs = []
    for dt in dts:
        mpc = variation_mpc(case.plant, case.reference, case.Q, R, 8, dt, Qf=case.Qf,
                            ltv=ltv, solver_options=TIGHT)
        errs.append(np.abs(mpc(0.0, x) - uc).max())
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert 0.9 <= slope <= 1.1, (errs, slope)


def _closed_loop_violations(case, ltv, lim, trials, rng, T, scale):
    mpc = variation_mpc(case.plant, case.reference, case.Q, case.R, 20, 0.02,
                        Qf=case.Qf, ltv=ltv, input_bounds=lim)
    worst, active = 0.0, 0
    for _ in range(trials):
        mpc.reset()
        x0 = _perturbed(case, 0.0, scale, rng)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", MPCFallbackWarning)
            resp = lg.simulate(case.plant, mpc, x0, (0.0, T), sample_time=0.02,
                               dt=0.01, reference=case.reference, max_error=1e3)
        U = resp.inputs.T
        worst = max(worst, float(lim.violation(U).max()))
        active += int(np.sum(lim.violation(U * [1.05, 1, 1, 1] if U.shape[1] == 4
                                           else 1.05 * U) > 0))
    return worst, active


def test_limits_hold_in_closed_loop(quad, rng):
    """Random initial errors large enough to saturate the rotors: the applied
    input never leaves the limits (the first move is clipped exactly)."""
    case, ltv = quad
    lim = rotor_thrust_limits(1.3 * HOVER)
    worst, active = _closed_loop_violations(case, ltv, lim, 4, rng, 0.6, 0.6)
    assert worst <= 1e-12 * 1.3 * HOVER
    assert active > 0  # the limits were reached (else the test proves nothing)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["pendulum3d", "quadload"])
def test_limits_hold_in_closed_loop_many_trials(name, quad, pend, rng):
    case, ltv = pend if name == "pendulum3d" else quad
    lim = rotor_thrust_limits(1.3 * HOVER) if name == "quadload" else \
        lg.mpc.limits.input_limits((-0.3, 0.3), 3)
    worst, active = _closed_loop_violations(case, ltv, lim, 60, rng, 2.0, 0.8)
    bound = 1.3 * HOVER if name == "quadload" else 0.3
    assert worst <= 1e-12 * bound
    assert active > 0


def test_simulate_route_holds_the_input_between_samples(pend, rng):
    case, ltv = pend
    mpc = variation_mpc(case.plant, case.reference, case.Q, case.R, 10, 0.02,
                        Qf=case.Qf, ltv=ltv, input_bounds=(-0.5, 0.5))
    x0 = _perturbed(case, 0.0, 0.5, rng)
    resp = lg.simulate(case.plant, mpc, x0, (0.0, 0.2), sample_time=0.02,
                       dt=0.005, reference=case.reference)
    U = resp.inputs.T
    assert len(mpc.records) == 10  # one solve per sample instant
    # zero-order hold: 4 integrator steps per sample share one input
    assert np.array_equal(U[0:4], np.repeat(U[0:1], 4, axis=0))
    ctrl = create_variation_mpc_iosystem(mpc)
    assert ctrl.dt == 0.02 and ctrl.ninputs == case.plant.nstates
    u_sys = ctrl.output(0.0, np.zeros(0), x0)
    # the same QP (solver warm start differs: equal to the solver tolerance)
    assert np.abs(u_sys - mpc(0.0, x0)).max() <= 1e-4
    with pytest.raises(ValueError, match="sample_time=0.02"):
        mpc(0.013, x0)


def test_failed_solves_fall_back_and_are_reported(pend, rng):
    """A state bound that the current error violates makes the QP infeasible:
    the previous plan shifted is applied, then the discrete TV-LQR once the
    plan runs out; a warning is raised once and every step is recorded."""
    case, ltv = pend
    lo, hi = -0.05 * np.ones(6), 0.05 * np.ones(6)
    mpc = variation_mpc(case.plant, case.reference, case.Q, case.R, 3, 0.02,
                        Qf=case.Qf, ltv=ltv, state_bounds=(lo, hi),
                        input_bounds=(-1.0, 1.0))
    tp = mpc.timepts
    u0 = mpc(tp[0], _perturbed(case, tp[0], 1e-3, rng))
    assert mpc.records[-1].fallback == "" and np.isfinite(u0).all()
    big = [_perturbed(case, tp[k], 0.5, rng) for k in (1, 2, 3)]
    with pytest.warns(MPCFallbackWarning, match="fallback 'shift'"):
        u1 = mpc(tp[1], big[0])
    assert mpc.records[-1].fallback == "shift"
    assert "infeasible" in mpc.records[-1].status
    with warnings.catch_warnings():
        warnings.simplefilter("error", MPCFallbackWarning)  # warned once only
        mpc(tp[2], big[1])
        u3 = mpc(tp[3], big[2])
    assert [r.fallback for r in mpc.records] == ["", "shift", "shift", "lqr"]
    ul = np.clip(mpc.dlqr(tp[3], big[2]), -1.0, 1.0)
    assert np.allclose(u3, ul, rtol=0, atol=1e-14)
    assert np.abs(u1).max() <= 1.0
    h = mpc.history()
    assert list(h["fallback"]) == ["", "shift", "shift", "lqr"]


def test_terminal_options_and_solvers(pend, rng):
    case, ltv = pend
    x = _perturbed(case, 0.0, 0.2, rng)
    args = (case.plant, case.reference, case.Q, case.R, 10, 0.02)
    u_none = variation_mpc(*args, ltv=ltv, terminal="none")(0.0, x)
    u_mat = variation_mpc(*args, ltv=ltv, terminal=np.eye(6))(0.0, x)
    u_lqr = variation_mpc(*args, ltv=ltv)(0.0, x)
    assert np.isfinite(u_none).all() and np.isfinite(u_mat).all()
    assert np.abs(u_none - u_lqr).max() > 1e-6  # a different problem
    if importlib.util.find_spec("piqp") is not None:
        lim = (-0.05, 0.05)
        a = variation_mpc(*args, ltv=ltv, input_bounds=lim, solver_options=TIGHT)
        b = variation_mpc(*args, ltv=ltv, input_bounds=lim, solver="piqp")
        ua, ub = a(0.0, x), b(0.0, x)
        assert np.abs(ua).max() == pytest.approx(0.05)  # limits active
        assert np.abs(ua - ub).max() <= 1e-6


def test_bad_input(pend, quad, monkeypatch):
    case, ltv = pend
    P, ref, Q, R = case.plant, case.reference, case.Q, case.R
    with pytest.raises(ValueError, match="lower limit"):
        variation_mpc(P, ref, Q, R, 10, 0.02, ltv=ltv, input_bounds=(1.0, -1.0))
    with pytest.raises(ValueError, match="horizon"):
        variation_mpc(P, ref, Q, R, 0, 0.02, ltv=ltv)
    with pytest.raises(ValueError, match="horizon"):
        variation_mpc(P, ref, Q, R, -3, 0.02, ltv=ltv)
    with pytest.raises(TypeError, match="horizon"):
        variation_mpc(P, ref, Q, R, 2.5, 0.02, ltv=ltv)
    with pytest.raises(ValueError, match="divide"):
        variation_mpc(P, ref, Q, R, 10, 0.03, ltv=ltv)
    with pytest.raises(ValueError, match=r"Q must .*shape \(6, 6\)"):
        variation_mpc(P, ref, np.eye(4), R, 10, 0.02, ltv=ltv)
    with pytest.raises(ValueError, match=r"R must .*shape \(3, 3\)"):
        variation_mpc(P, ref, Q, np.eye(4), 10, 0.02, ltv=ltv)
    with pytest.raises(ValueError, match="state_bounds"):
        variation_mpc(P, ref, Q, R, 10, 0.02, ltv=ltv, state_bounds=(0.1, 1.0))
    with pytest.raises(TypeError, match="unexpected"):
        variation_mpc(P, ref, Q, R, 10, 0.02, ltv=ltv, horizon_length=3)
    with pytest.raises(ValueError, match="solver"):
        variation_mpc(P, ref, Q, R, 10, 0.02, ltv=ltv, solver="cvxpy")
    with pytest.raises(TypeError, match="ManifoldSystem"):
        variation_mpc(ltv, ref, Q, R, 10, 0.02)
    qcase, qltv = quad
    with pytest.raises(ValueError, match="hover"):
        variation_mpc(qcase.plant, qcase.reference, qcase.Q, qcase.R, 10, 0.02,
                      ltv=qltv, input_bounds=rotor_thrust_limits(0.9 * HOVER))
    with pytest.raises(ValueError, match="invertible"):
        variation_mpc(P, ref, Q, R, 10, 0.02, ltv=ltv,
                      input_bounds=(np.zeros((3, 3)), -1.0, 1.0))
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "osqp" else real(name, *a))
    with pytest.raises(ImportError, match=r'pip install "ltvgeo\[mpc\]"'):
        variation_mpc(P, ref, Q, R, 10, 0.02, ltv=ltv)


def test_input_limits_forms():
    from ltvgeo.mpc.limits import input_limits

    box = input_limits((-1.0, [1.0, 2.0, np.inf]), 3)
    assert box.is_box and box.hi[1] == 2.0
    G = np.diag([2.0, 1.0, 1.0])
    lin = input_limits((G, -1.0, 1.0), 3)
    assert not lin.is_box
    assert np.allclose(lin.clip([3.0, 0.0, 0.0]), [0.5, 0.0, 0.0])
    assert input_limits(lin, 3) is lin
    with pytest.raises(TypeError, match="input_bounds"):
        input_limits("wide", 3)
    with pytest.raises(ValueError, match="length 3"):
        input_limits(([0.0, 0.0], 1.0), 3)
    assert isinstance(rotor_thrust_limits(2.0), InputLimits)
