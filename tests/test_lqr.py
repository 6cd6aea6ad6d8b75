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
