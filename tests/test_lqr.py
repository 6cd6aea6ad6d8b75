"""Tests of ltvgeo.lqr (finite-horizon time-varying LQR)."""

import re
import types

import control
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from ltvgeo.lqr import FiniteHorizonLQR, create_tvlqr_iosystem, finite_horizon_lqr
from ltvgeo.ltv import ltvsys

from ._refs import rz_rx_tumbling


# ----------------------------------------------------------------------
# fixtures
# ----------------------------------------------------------------------
def random_problem(seed, n=3, m=2, stiff=False, T=2.0):
    """Random smooth LTV system and weights. ``stiff``: large B, small R,
    large Qf (closed-loop eigenvalues ~ -1e3 .. -1e4 near T)."""
    rng = np.random.default_rng(seed)
    A0, A1, A2 = rng.normal(size=(3, n, n))
    B0, B1 = rng.normal(size=(2, n, m))
    w1, w2 = rng.uniform(0.5, 3.0, size=2)
    bscale = 10.0 if stiff else 1.0

    def A(t):
        t = np.asarray(t)[..., None, None]
        return A0 + A1 * np.sin(w1 * t) + 0.5 * A2 * np.cos(w2 * t)

    def B(t):
        t = np.asarray(t)[..., None, None]
        return bscale * (B0 + 0.5 * B1 * np.sin(w2 * t))

    L = rng.normal(size=(n, n))
    Q = L @ L.T / n + 0.1 * np.eye(n)
    R = (1e-2 if stiff else 1.0) * np.diag(rng.uniform(0.5, 2.0, size=m))
    Qf = (1e3 if stiff else 1.0) * np.eye(n)
    sys = ltvsys(A, B, t_span=(0.0, T))
    return sys, Q, R, Qf


def reference_S(sys, Q, R, Qf, t_eval, method="Radau"):
    """Tight reference: full (non-symmetrized) Riccati with solve_ivp,
    rtol 1e-12 (Radau handles the stiff end; DOP853 for smooth problems)."""
    n = Q.shape[0]
    Ri = np.linalg.inv(R)

    def rhs(t, y):
        S = y.reshape(n, n)
        A, B = sys.A(t), sys.B(t)
        return -(Q + A.T @ S + S @ A - S @ B @ Ri @ B.T @ S).ravel()

    t0, t1 = sys.t_span
    sol = solve_ivp(rhs, (t1, t0), Qf.ravel(), method=method, rtol=1e-12,
                    atol=1e-14 * max(1.0, np.abs(Qf).max()), dense_output=True)
    assert sol.success
    return sol.sol(t_eval).T.reshape(-1, n, n)


def relerr(S, Sref):
    return np.max(np.linalg.norm(S - Sref, axis=(-2, -1))
                  / np.linalg.norm(Sref, axis=(-2, -1)))


def eval_times(t0, t1, seed=0):
    rng = np.random.default_rng(seed)
    near_end = t1 - (t1 - t0) * np.logspace(-7, -1, 25)
    return np.sort(np.concatenate([rng.uniform(t0, t1, 40), near_end, [t0, t1]]))


# ----------------------------------------------------------------------
# accuracy
# ----------------------------------------------------------------------
@settings(max_examples=5, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1))
def test_matches_tight_reference(seed):
    check_against_reference(seed, stiff=False)


@pytest.mark.slow  # the Radau reference takes ~5 s per stiff example
@settings(max_examples=5, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1))
def test_matches_tight_reference_stiff(seed):
    # closed-loop eigenvalues down to ~ -1e7 s^-1 at T
    check_against_reference(seed, stiff=True)


def test_matches_tight_reference_stiff_example():
    # regression: seed 646 once gave 5e-8 (local error control only);
    # closed-loop eigenvalues -7.6e7 s^-1 at T, -170 s^-1 inside
    check_against_reference(646, stiff=True)


def check_against_reference(seed, stiff):
    sys, Q, R, Qf = random_problem(seed, stiff=stiff)
    lqr = finite_horizon_lqr(sys, Q, R, Qf)
    te = eval_times(*sys.t_span, seed)
    Sref = reference_S(sys, Q, R, Qf, te, "Radau" if stiff else "DOP853")
    # interpolated S (what a user gets) within 1e-8 relative of the reference,
    # itself accurate to ~1e-11 (rtol 1e-12)
    assert relerr(lqr.S(te), Sref) <= 1e-8
    # K consistent with S and B at arbitrary times (K is interpolated separately)
    Kd = -np.linalg.inv(R) @ np.swapaxes(sys.B(te), -1, -2) @ Sref
    assert np.max(np.abs(lqr.K(te) - Kd)) <= 1e-7 * np.abs(Kd).max()


@pytest.mark.parametrize("seed, stiff", [(1, False), (5, True)])
def test_loose_rtol_is_honoured(seed, stiff):
    # rtol > 1e-9 takes longer coarse steps (the step bound h max|Re λ(H)|
    # grows like ½ ln(rtol/1e-16)); the result must still meet rtol up to the
    # estimator's slack (factor 3), between the nodes included
    sys, Q, R, Qf = random_problem(seed, stiff=stiff)
    te = eval_times(*sys.t_span, seed)
    Sref = reference_S(sys, Q, R, Qf, te, "Radau" if stiff else "DOP853")
    for rtol in (1e-6, 1e-7):
        lqr = finite_horizon_lqr(sys, Q, R, Qf, rtol=rtol)
        assert relerr(lqr.S(te), Sref) <= 3 * rtol


def test_expm_kernel_against_scipy():
    # the batched Taylor/Paterson–Stockmeyer exponential (shared powers for
    # several α, norm-of-powers scaling) vs scipy.linalg.expm: relative error
    # within 1e2 x the condition-driven error of expm itself (≤ 1e-12 here)
    from scipy.linalg import expm

    from ltvgeo.lqr import _expm

    rng = np.random.default_rng(0)
    cases = [rng.normal(size=(20, 6, 6)) * 3,                 # s up to ~6
             rng.normal(size=(20, 6, 6)) * 1e-6,              # no squaring
             np.triu(rng.normal(size=(20, 6, 6)), 1) * 1e3,   # nilpotent
             np.zeros((2, 4, 4))]
    for X in cases:
        alphas = (0.1127, 0.5, -1.0)
        for alpha, P in zip(alphas, _expm(X, alphas)):
            ref = np.stack([expm(alpha * x) for x in X])
            err = (np.linalg.norm(P - ref, axis=(1, 2))
                   / np.linalg.norm(ref, axis=(1, 2)))
            assert err.max() <= 1e-12, (alpha, err.max())


@pytest.mark.parametrize("stiff", [False, True])
def test_symmetric_psd_on_grid(stiff):
    sys, Q, R, Qf = random_problem(3, stiff=stiff)
    lqr = finite_horizon_lqr(sys, Q, R, Qf)
    S = lqr.S_table
    assert np.array_equal(S, np.swapaxes(S, -1, -2))  # exactly symmetric
    lam = np.linalg.eigvalsh(S)
    assert lam.min() >= -1e-12 * lam.max()
    St = lqr.S(np.linspace(0, 2, 101))
    assert np.array_equal(St, np.swapaxes(St, -1, -2))


def test_lti_long_horizon_is_care():
    rng = np.random.default_rng(7)
    A = rng.normal(size=(4, 4))
    B = rng.normal(size=(4, 2))
    Q, R = np.eye(4), np.diag([1.0, 2.0])
    X, _, _ = control.care(A, B, Q, R)
    sys = ltvsys(A, B, t_span=(0.0, 40.0))
    lqr = finite_horizon_lqr(sys, Q, R, np.zeros((4, 4)))
    # exponential convergence: after 40 s the gap is far below round-off
    assert relerr(lqr.S(0.0), X) < 1e-9
    K, _, _ = control.lqr(A, B, Q, R)
    assert np.allclose(lqr.K(0.0), -K, rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("integrator", ["Radau", "LSODA", "DOP853"])
def test_methods_agree(integrator):
    sys, Q, R, Qf = random_problem(11)
    a = finite_horizon_lqr(sys, Q, R, Qf)
    b = finite_horizon_lqr(sys, Q, R, Qf, a.timepts, method="solve_ivp",
                           integrator=integrator, rtol=1e-11)
    assert b.method == f"solve_ivp/{integrator}"
    assert relerr(a.S_table, b.S_table) < 1e-8  # both ~1e-10 accurate


def test_user_grid_nodes_accurate():
    sys, Q, R, Qf = random_problem(5)
    tp = np.linspace(0.0, 2.0, 11)  # coarse: subdivided internally
    # exact at the nodes; the table says it cannot be interpolated between them
    with pytest.warns(RuntimeWarning, match="too coarse"):
        lqr = finite_horizon_lqr(sys, Q, R, Qf, tp)
    assert np.array_equal(lqr.timepts, tp)
    Sref = reference_S(sys, Q, R, Qf, tp, "DOP853")
    assert relerr(lqr.S_table, Sref) < 1e-8
    assert lqr.info["internal_nodes"] > len(tp)
    assert lqr.info["error_estimate"] <= 1e-9  # the default rtol was met


def test_cost_to_go_and_printing():
    sys, Q, R, Qf = random_problem(2)
    lqr = finite_horizon_lqr(sys, Q, R, Qf)
    s = np.array([1.0, -2.0, 0.5])
    assert np.isclose(lqr.cost_to_go(0.3, s), s @ lqr.S(0.3) @ s, rtol=1e-14)
    t = np.array([0.1, 0.2])
    ss = np.stack([s, 2 * s])
    assert np.allclose(lqr.cost_to_go(t, ss), [s @ lqr.S(0.1) @ s,
                                               4 * s @ lqr.S(0.2) @ s])
    assert lqr.cost_to_go(2.0, s) == pytest.approx(s @ Qf @ s, rel=1e-13)
    assert "nstates=3" in repr(lqr) and "magnus" in repr(lqr)
    txt = str(lqr)
    assert "horizon [0, 2]" in txt and "s[0]" in txt and "u[1]" in txt


# ----------------------------------------------------------------------
# gain tables
# ----------------------------------------------------------------------
@pytest.mark.parametrize("suffix", [".npz", ".json"])
def test_save_load_bit_exact(tmp_path, suffix):
    sys, Q, R, Qf = random_problem(4)
    sys.plant = types.SimpleNamespace(params={"J": np.diag([1.0, 2.0]),
                                              "m": np.float64(0.3)})
    lqr = finite_horizon_lqr(sys, Q, R, Qf, extrapolate="hold")
    path = tmp_path / f"gains{suffix}"
    lqr.save(path)
    back = FiniteHorizonLQR.load(path)
    t = np.random.default_rng(0).uniform(-0.5, 2.5, 300)
    assert np.array_equal(back.K(t), lqr.K(t))
    assert np.array_equal(back.S(t), lqr.S(t))
    assert np.array_equal(back.timepts, lqr.timepts)
    assert back.interpolation == "cubic_hermite"
    assert back.extrapolate == "hold"
    assert back.state_labels == lqr.state_labels
    assert back.input_labels == lqr.input_labels
    assert back.params == {"J": [[1.0, 0.0], [0.0, 2.0]], "m": 0.3}
    if suffix == ".npz":  # no pickled objects inside
        with np.load(path, allow_pickle=False) as z:
            assert all(z[k].dtype != object for k in z.files)


def test_load_rejects_foreign_file(tmp_path):
    path = tmp_path / "x.npz"
    np.savez(path, meta=np.array('{"format": "other"}'), timepts=np.zeros(2),
             S_table=np.zeros(2), dS_table=np.zeros(2), K_table=np.zeros(2),
             dK_table=np.zeros(2), Q=np.zeros(1), R=np.zeros(1), Qf=np.zeros(1))
    with pytest.raises(ValueError, match="not a"):
        FiniteHorizonLQR.load(path)


def test_extrapolation_policy():
    sys, Q, R, Qf = random_problem(6)
    lqr = finite_horizon_lqr(sys, Q, R, Qf)
    with pytest.raises(ValueError, match="outside the LQR horizon"):
        lqr.K(2.5)
    with pytest.raises(ValueError, match="outside the LQR horizon"):
        lqr.S([-0.1, 1.0])
    hold = finite_horizon_lqr(sys, Q, R, Qf, extrapolate="hold")
    assert np.array_equal(hold.K(2.5), hold.K(2.0))
    assert np.array_equal(hold.K(-3.0), hold.K(0.0))


# ----------------------------------------------------------------------
# bad input
# ----------------------------------------------------------------------
@pytest.fixture
def small():
    return random_problem(1)


@pytest.mark.parametrize("which, value, match", [
    ("Q", np.array([[1.0, 0.5, 0], [0, 1, 0], [0, 0, 1]]), "Q must be symmetric"),
    ("Q", -np.eye(3), "Q must be symmetric positive semidefinite"),
    ("Qf", np.diag([1.0, -1.0, 1.0]), "Qf must be symmetric positive semidef"),
    ("R", np.diag([1.0, 0.0]), "R must be symmetric positive definite"),
    ("R", np.eye(3), r"R must have shape \(2, 2\)"),
    ("Q", np.eye(2), r"Q must have shape \(3, 3\)"),
    ("Qf", np.full((3, 3), np.nan), "Qf contains NaN"),
])
def test_bad_weights(small, which, value, match):
    sys, Q, R, Qf = small
    kw = {"Q": Q, "R": R, "Qf": Qf, which: value}
    with pytest.raises(ValueError, match=match):
        finite_horizon_lqr(sys, kw["Q"], kw["R"], kw["Qf"])


def test_non_numeric_weight(small):
    sys, Q, R, Qf = small
    with pytest.raises(TypeError, match="Q must be a real matrix"):
        finite_horizon_lqr(sys, "abc", R, Qf)


@pytest.mark.parametrize("timepts, match", [
    ([0.0, 1.0, 1.0, 2.0], "strictly increasing"),
    ([0.0, 2.0, 1.0], "strictly increasing"),
    ([0.0, np.nan, 2.0], "NaN"),
    ([0.0, 1.0, 3.0], "inside ltv.t_span"),
    ([1.0], "at least 2"),
])
def test_bad_timepts(small, timepts, match):
    sys, Q, R, Qf = small
    with pytest.raises(ValueError, match=match):
        finite_horizon_lqr(sys, Q, R, Qf, timepts)


def test_bad_options_and_horizon(small):
    sys, Q, R, Qf = small
    with pytest.raises(ValueError, match="method must be"):
        finite_horizon_lqr(sys, Q, R, Qf, method="euler")
    with pytest.raises(ValueError, match="extrapolate must be"):
        finite_horizon_lqr(sys, Q, R, Qf, extrapolate="linear")
    with pytest.raises(TypeError):
        finite_horizon_lqr(sys, Q, R, Qf, bogus=1)
    duck = types.SimpleNamespace(nstates=3, ninputs=2, t_span=(1.0, 1.0),
                                 A=sys.A, B=sys.B)
    with pytest.raises(ValueError, match="positive length"):
        finite_horizon_lqr(duck, Q, R, Qf)
    unbounded = ltvsys(np.eye(3), np.ones((3, 2)))
    with pytest.raises(ValueError, match="unbounded"):
        finite_horizon_lqr(unbounded, Q, R, Qf)
    wrong = types.SimpleNamespace(nstates=3, ninputs=2, t_span=(0.0, 1.0),
                                  A=lambda t: np.zeros((len(t), 2, 2)), B=sys.B)
    with pytest.raises(ValueError, match="ltv.A/ltv.B must return"):
        finite_horizon_lqr(wrong, Q, R, Qf)


def test_blow_up_reports_time():
    # -s' = q - s^2 with q = -1, s(3) = 0: s(t) = tan(t - 3) escapes at
    # t = 3 - pi/2 = 1.4292
    sys = ltvsys(np.zeros((1, 1)), np.ones((1, 1)), t_span=(0.0, 3.0))
    # magnus locates the pole to within one grid interval; solve_ivp stops
    # where S becomes too large to integrate, shortly after the pole
    for method, tol in (("magnus", 0.05), ("solve_ivp", 0.15)):
        with pytest.raises(FloatingPointError, match="t = ") as info:
            finite_horizon_lqr(sys, -np.eye(1), np.eye(1), np.zeros((1, 1)),
                               method=method, allow_indefinite=True)
        t = float(re.search(r"t = ([-0-9.e+]+)", str(info.value)).group(1))
        assert abs(t - (3 - np.pi / 2)) < tol, str(info.value)
    # before the escape time the indefinite problem is solvable and accurate
    sys2 = ltvsys(np.zeros((1, 1)), np.ones((1, 1)), t_span=(2.0, 3.0))
    lqr = finite_horizon_lqr(sys2, -np.eye(1), np.eye(1), np.zeros((1, 1)),
                             allow_indefinite=True)
    assert np.isclose(lqr.S(2.0)[0, 0], np.tan(-1.0), rtol=1e-9)


# ----------------------------------------------------------------------
# tracking controller on a duck-typed plant on R^2 (x, v), x'' = u / mass
# ----------------------------------------------------------------------
def fake_plant_and_ltv(T=6.0):
    mass = 2.0
    plant = control.nlsys(lambda t, x, u, p: np.array([x[1], u[0] / mass]),
                          None, states=["x", "v"], inputs=["f"],
                          outputs=["x", "v"], name="cart")
    plant.space = types.SimpleNamespace(error=lambda x, xd: np.asarray(x) - xd)
    plant.params = {"mass": mass}
    ref = types.SimpleNamespace(
        state=lambda t: np.stack([np.sin(t), np.cos(t)], axis=-1),
        input=lambda t: np.atleast_1d(-mass * np.sin(t)),
        t_span=(0.0, T))
    sys = ltvsys(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1 / mass]]),
                 t_span=(0.0, T), states=["dx", "dv"], inputs=["df"])
    sys.plant, sys.reference = plant, ref
    return plant, ref, sys


def test_controller_output_is_ud_plus_K_e():
    plant, ref, sys = fake_plant_and_ltv()
    lqr = finite_horizon_lqr(sys, np.eye(2), np.eye(1), np.eye(2))
    assert lqr.params == {"mass": 2.0}
    ctrl = lqr.controller()
    assert ctrl.nstates == 0
    assert ctrl.input_labels == ["x", "v"] and ctrl.output_labels == ["f"]
    x = np.array([0.3, -0.2])
    for t in (0.0, 1.7, 6.0):
        u = ctrl.output(t, [], x)
        expect = ref.input(t) + lqr.K(t) @ (x - ref.state(t))
        assert np.allclose(u, expect, rtol=1e-14, atol=1e-14)
    with pytest.raises(ValueError, match="outside the LQR horizon"):
        ctrl.output(6.5, [], x)


def test_controller_needs_plant():
    sys, Q, R, Qf = random_problem(0)
    lqr = finite_horizon_lqr(sys, Q, R, Qf)
    with pytest.raises(ValueError, match="needs a plant and a reference"):
        lqr.controller()


def test_closed_loop_tracks_reference():
    plant, ref, sys = fake_plant_and_ltv()
    lqr = finite_horizon_lqr(sys, np.eye(2), 0.1 * np.eye(1), np.eye(2))
    ctrl, clsys = create_tvlqr_iosystem(plant, lqr)
    assert clsys.input_labels == ["d[0]"]
    assert clsys.output_labels == ["x", "v", "u_cmd[0]"]
    t = np.linspace(0.0, 6.0, 301)
    x0 = np.array([1.0, 1.0])  # 1 m off the reference (sin 0, cos 0) = (0, 1)
    resp = control.input_output_response(clsys, t, 0.0, x0,
                                         solve_ivp_kwargs={"rtol": 1e-9})
    err = resp.outputs[:2] - ref.state(t).T
    assert np.linalg.norm(err[:, 0]) == pytest.approx(1.0)
    # the error decays like exp(-t) (closed-loop poles ≈ -1.19 ± 0.41j s⁻¹)
    assert np.linalg.norm(err[:, -1]) < 1e-2
    # the reported command is u_d + K e along the response
    u = ref.input(t) + np.einsum("kij,jk->ik", lqr.K(t), err)
    assert np.allclose(resp.outputs[2], u[0], atol=1e-9)
    # the controller also interconnects by signal names on its own
    loop = control.interconnect([plant, ctrl], inputs=[], outputs=["x", "v"])
    r2 = control.input_output_response(loop, t, 0.0, x0,
                                       solve_ivp_kwargs={"rtol": 1e-9})
    assert np.allclose(r2.outputs, resp.outputs[:2], atol=1e-6)


def test_controller_on_pendulum3d():
    """The real plant: u = u_d + K(t) error(x, x_d) with the SO(3) error map."""
    from ltvgeo.linearize import variation_linearize
    from ltvgeo.systems import Pendulum3D

    p = Pendulum3D()

    def attitude(t):  # R_z(1.5 t), analytic in t
        t = np.asarray(t)
        c, s, o, z = np.cos(1.5 * t), np.sin(1.5 * t), np.ones_like(t), 0 * t
        return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1),
                         np.stack([z, z, o], -1)], -2)

    ref = p.reference(attitude, (0.0, 2.0))
    ltv = variation_linearize(p, ref, method="analytic")
    lqr = finite_horizon_lqr(ltv, np.diag([2.0, 2, 2, 5, 5, 5]), 0.5 * np.eye(3),
                             2.5 * np.eye(6))
    assert lqr.state_labels == ltv.state_labels
    assert lqr.params["m"] == pytest.approx(0.2827)
    ctrl, clsys = create_tvlqr_iosystem(p, lqr)
    assert ctrl.input_labels == p.state_labels
    t = 0.7
    xd = ref.state(t)
    assert np.allclose(ctrl.output(t, [], xd), ref.input(t), atol=1e-12)
    # perturb: rotate by 0.1 rad about x and add 0.2 rad/s
    x = p.space.retract(xd, np.array([0.1, 0, 0, 0, 0.2, 0]))
    s = p.space.error(x, xd)
    assert np.allclose(ctrl.output(t, [], x), ref.input(t) + lqr.K(t) @ s,
                       rtol=1e-13, atol=1e-13)
    tt = np.linspace(0.0, 2.0, 101)
    x0 = p.space.retract(ref.state(0.0), np.array([0.2, -0.1, 0.0, 0, 0, 0.3]))
    resp = control.input_output_response(clsys, tt, 0.0, x0,
                                         solve_ivp_kwargs={"rtol": 1e-8})
    e0 = np.linalg.norm(p.space.error(x0, ref.state(0.0)))
    xT = resp.outputs[:12, -1]
    eT = np.linalg.norm(p.space.error(xT, ref.state(2.0)))
    assert eT < 0.3 * e0  # the tracking error shrinks under feedback


def test_coarse_user_grid_warns_where_interpolation_fails():
    # Near T the Riccati solution of the 3D pendulum changes on a 1e-4 s scale;
    # a uniform 0.05 s user grid is exact at its nodes but cannot be
    # interpolated between them: the table must say so, naming the time.
    from ltvgeo import Pendulum3D, variation_linearize

    plant = Pendulum3D()

    def attitude(t):
        c, s, z = np.cos(1.5 * t), np.sin(1.5 * t), 0 * t
        return np.array([[c, s, z], [-s, c, z], [z, z, 1 + z]])

    ref = plant.reference(attitude, (0.0, 5.0)).resample(plant, dt=0.01)
    ltv = variation_linearize(plant, ref)
    eye = np.eye(6)
    with pytest.warns(RuntimeWarning, match=r"too coarse.*at t = 4\.9"):
        finite_horizon_lqr(ltv, eye, np.eye(3), eye, timepts=np.linspace(0, 5, 101))


# ----------------------------------------------------------------------
# constrained systems: coordinates="reduced" (LQR on z, s = N(t) z)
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
    Kz = -np.linalg.inv(SPH_R) @ np.swapaxes(zsys.B(te), -1, -2) @ Sz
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
    # K = -R⁻¹ Bᵀ S also on the reduced table (C B = 0)
    B = ltv.B(tp)
    assert np.allclose(K, -np.linalg.inv(SPH_R) @ np.swapaxes(B, -1, -2) @ S,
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
    red2 = finite_horizon_lqr(ltv, SPH_Q, SPH_R, Qf2, timepts=red.timepts,
                              coordinates="reduced")
    scale = np.abs(red.S_table).max()
    # (measured: the normal block changes by 16.9, max |S| = 24)
    assert np.abs(full2.S_table - full.S_table).max() >= 0.5 * scale
    # equal up to round-off on the same grid (measured 1.2e-13 relative: the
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


@settings(max_examples=5, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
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
    # rotating problem); Radau at rtol 1e-10 against the Magnus table
    sys, Q, R, Qf, *_ = rotating_invariant_problem(11)
    mag = finite_horizon_lqr(sys, Q, R, Qf, coordinates="reduced")
    tp = np.linspace(0.0, 1.5, 31)
    ivp = finite_horizon_lqr(sys, Q, R, Qf, method="solve_ivp", rtol=1e-10,
                             timepts=tp, coordinates="reduced")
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
    with pytest.raises(ValueError, match="coordinates must be 'full' or 'reduced'"):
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
    # the paper's Fig 4 case (q₀ = [-√2/2, 0, -√2/2]) on a 3 s horizon with
    # the fast step of reproduce_fig4: both laws converge; they differ because
    # the nonlinear error has a component along the constrained directions
    # (C s ≠ 0 at second order), which only the full law feeds back
    from ltvgeo import simulate, variation_linearize
    from ltvgeo.demos import paper_case

    case = paper_case("spherical", horizon=3.0)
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
        # converged: Ψ_q from 3.4e-2 (peak) to ~4e-8 at T (measured 3.5e-8
        # full, 3.8e-8 reduced)
        assert psi[-1] <= 1e-6 and psi.max() >= 1e-2
        out[coords] = (resp.settling_time("psi_q", 1e-3), np.asarray(resp.states))
    # settling times (Ψ_q ≤ 1e-3) measured 0.825 s (full), 0.810 s (reduced)
    assert abs(out["full"][0] - out["reduced"][0]) <= 0.2
    assert np.abs(out["full"][1] - out["reduced"][1]).max() >= 1e-3


def test_full_and_reduced_closed_loops_differ_at_the_predicted_order():
    # theory: the laws differ only through C s. The consistent error map has
    # C s = O(|s|²), so the closed loops from x0 = retract(x_d, ε s0), s0 in
    # N(C), differ by O(ε²); the paper's printed e_ω is off N(C) at first
    # order, so they differ by O(ε). Measured ratios for ε = 0.1 → 0.05:
    # 3.99 (consistent), 2.00 (paper).
    from ltvgeo import simulate, variation_linearize
    from ltvgeo.demos import paper_case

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
    ref = finite_horizon_lqr(sys, Q, R, Qf, coordinates="reduced")
    assert np.array_equal(red.S_table, ref.S_table)
    # and a non-invariant duck is still refused: s₁ = 0 with ṡ₁ = s₂
    dbl = ltvsys([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]],
                 t_span=(0.0, 1.0))
    duck = types.SimpleNamespace(A=dbl.A, B=dbl.B, constraint=dbl.constraint,
                                 t_span=dbl.t_span, nstates=2, ninputs=1,
                                 nconstraint=1)
    with pytest.raises(ValueError, match=r"\(C A \+ dC/dt\) N"):
        finite_horizon_lqr(duck, np.eye(2), np.eye(1), np.eye(2),
                           coordinates="reduced")


# ----------------------------------------------------------------------
# the paper's problems against an independent integrator
# ----------------------------------------------------------------------
def _paper_problem(name):
    from ltvgeo import Pendulum3D, QuadrotorLoad, variation_linearize

    if name == "pendulum3d":   # paper Section VI-A weights, J33 = 0.0127
        p, T = Pendulum3D(), 2.0
        ref = p.reference(rz_rx_tumbling, (0.0, T))
        W = (np.diag([2.0, 2, 2, 5, 5, 5]), 0.5 * np.eye(3), 2.5 * np.eye(6))
    else:                      # paper Section VI-C weights, 18 states
        p, T = QuadrotorLoad(), 1.0
        ref = p.reference(lambda t: np.stack([np.cos(t), np.sin(t), 0.5 * t], -1),
                          lambda t: 0.5 * t, (0.0, T))
        W = (np.diag([0.5] * 6 + [1.0] * 3 + [0.75] * 9), 0.2 * np.eye(4),
             0.01 * np.eye(18))
    # a spline copy of the reference makes the model cheap to evaluate for the
    # per-step reference integrator; both solvers see the same LTV model
    ltv = variation_linearize(p, ref.resample(p, dt=0.01, warn_residual=None))
    return ltv, W, T


@pytest.mark.parametrize("name", ["pendulum3d", "quadload"])
def test_paper_problems_match_radau(name):
    # Magnus tables (default rtol 1e-9) against Radau at rtol 1e-10 on the
    # same model, at every 7th node, between nodes and clustered at the stiff
    # end (closed-loop eigenvalues ~ -3e4 s^-1 for the pendulum): the issue's
    # bar is 1e-8; measured 9.7e-10 and 7.5e-10
    ltv, (Q, R, Qf), T = _paper_problem(name)
    lqr = finite_horizon_lqr(ltv, Q, R, Qf)
    tp = lqr.timepts
    te = np.unique(np.concatenate([tp[::7], 0.5 * (tp[1::7] + tp[:-1:7]),
                                   T - T * np.logspace(-7, -1, 13), [T]]))
    ref = finite_horizon_lqr(ltv, Q, R, Qf, timepts=te, method="solve_ivp",
                             rtol=1e-10)
    assert relerr(lqr.S(te), ref.S_table) <= 1e-8
    lam = np.linalg.eigvalsh(lqr.S_table)
    assert lam.min() >= -1e-10 * lam.max()
