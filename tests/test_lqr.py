"""Tests of the finite-horizon LQR solvers (ltvgeo.lqr.api, .riccati, ._expm)."""

import re
import types

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltvgeo.lqr import create_tvlqr_iosystem, finite_horizon_lqr
from ltvgeo.ltv import ltvsys

from ._lqr_problems import (
    eval_times,
    exact_problem,
    random_problem,
    reference_S,
    relerr,
)
from ._refs import rz_rx_tumbling


# ----------------------------------------------------------------------
# accuracy
# ----------------------------------------------------------------------
@settings(max_examples=2)
@given(seed=st.integers(0, 2**31 - 1))
def test_exact_stiff_time_varying_problem(seed):
    # closed-form S(t) with end transients on 1e-4, 3e-3 and 0.2 s, coupled by
    # a rotation: the table (between nodes included) within 2 rtol of the
    # exact solution (the error estimate is a bound up to this slack;
    # measured 7.4e-10 at the default rtol 1e-9)
    sys, Q, R, Qf, S = exact_problem(seed)
    te = eval_times(0.0, 2.0, seed)
    Sx = S(te)
    for rtol in (1e-9, 1e-6):
        lqr = finite_horizon_lqr(sys, Q, R, Qf, rtol=rtol)
        assert relerr(lqr.S(te), Sx) <= 2 * rtol
        Kx = np.swapaxes(sys.B(te), -1, -2) @ Sx  # R = I
        assert np.abs(lqr.K(te) - Kx).max() <= 2 * rtol * np.abs(Kx).max()
        assert lqr.info["error_estimate"] <= rtol


def test_matches_tight_reference():
    # a random time-varying problem against DOP853 at rtol 1e-12 (accurate to
    # ~1e-11): 1e-8 relative between the nodes
    sys, Q, R, Qf = random_problem(11)
    lqr = finite_horizon_lqr(sys, Q, R, Qf)
    te = eval_times(*sys.t_span, 11)
    Sref = reference_S(sys, Q, R, Qf, te, "DOP853")
    assert relerr(lqr.S(te), Sref) <= 1e-8
    # K consistent with S and B at arbitrary times (K is interpolated separately)
    Kd = np.linalg.inv(R) @ np.swapaxes(sys.B(te), -1, -2) @ Sref
    assert np.max(np.abs(lqr.K(te) - Kd)) <= 1e-7 * np.abs(Kd).max()


@pytest.mark.slow  # the Radau reference takes ~5 s per stiff example
@settings(max_examples=5)
@given(seed=st.integers(0, 2**31 - 1))
def test_matches_tight_reference_stiff(seed):
    # closed-loop eigenvalues down to ~ -1e7 s^-1 at T
    sys, Q, R, Qf = random_problem(seed, stiff=True)
    lqr = finite_horizon_lqr(sys, Q, R, Qf)
    te = eval_times(*sys.t_span, seed)
    assert relerr(lqr.S(te), reference_S(sys, Q, R, Qf, te)) <= 1e-8


@pytest.mark.slow
@pytest.mark.parametrize("seed, stiff", [(1, False), (5, True), (646, True)])
def test_loose_and_default_rtol_on_random_problems(seed, stiff):
    # seed 646 once gave 5e-8 (local error control only); closed-loop
    # eigenvalues -7.6e7 s^-1 at T. rtol > 1e-9 takes longer coarse steps;
    # the result must still meet rtol up to the estimator's slack (factor 3)
    sys, Q, R, Qf = random_problem(seed, stiff=stiff)
    te = eval_times(*sys.t_span, seed)
    Sref = reference_S(sys, Q, R, Qf, te, "Radau" if stiff else "DOP853")
    for rtol in (1e-6, 1e-7, 1e-9):
        lqr = finite_horizon_lqr(sys, Q, R, Qf, rtol=rtol)
        assert relerr(lqr.S(te), Sref) <= 3 * rtol


def test_expm_kernel_against_scipy():
    # the batched Taylor/Paterson–Stockmeyer exponential (shared powers for
    # several α, norm-of-powers scaling) vs scipy.linalg.expm: relative error
    # within 1e2 x the condition-driven error of expm itself (≤ 1e-12 here)
    from scipy.linalg import expm

    from ltvgeo.lqr._expm import expm_multi

    rng = np.random.default_rng(0)
    cases = [rng.normal(size=(8, 6, 6)) * 3,                  # s up to ~6
             rng.normal(size=(8, 6, 6)) * 1e-6,               # no squaring
             np.triu(rng.normal(size=(8, 6, 6)), 1) * 1e3,    # nilpotent
             np.zeros((2, 4, 4))]
    for X in cases:
        alphas = (0.1127, 0.5, -1.0)
        for alpha, P in zip(alphas, expm_multi(X, alphas)):
            ref = np.stack([expm(alpha * x) for x in X])
            err = (np.linalg.norm(P - ref, axis=(1, 2))
                   / np.linalg.norm(ref, axis=(1, 2)))
            assert err.max() <= 1e-12, (alpha, err.max())
        # the batch can be split without changing a bit (cache-sized chunks)
        whole = expm_multi(X, alphas)
        parts = [np.concatenate(p) for p in zip(*(expm_multi(X[i:i + 3], alphas)
                                                   for i in range(0, len(X), 3)))]
        assert all(np.array_equal(a, b) for a, b in zip(whole, parts))


def test_magnus_step_is_sixth_order_and_symplectic():
    # one Magnus step of a smooth time-varying Hamiltonian against DOP853 at
    # rtol 1e-13 (error ~1e-13, far below the step's): the local error
    # falls like h^7 (measured slopes 6.5-7.2 over h = 0.4, 0.2, 0.1; a
    # wrong conjugation of the Gauss-point terms gives ~2.6), and Φ is
    # symplectic to round-off (ΦᵀJΦ = J within 100 eps x |Φ|², |Φ| ≲ 3)
    from scipy.integrate import solve_ivp

    from ltvgeo.lqr.riccati import GAUSS, hamiltonian, magnus_transition

    rng = np.random.default_rng(3)
    n = 3
    A0, A1, A2 = rng.normal(size=(3, n, n))
    B0, B1 = rng.normal(size=(2, n, 2))
    Q = np.eye(n) + 0.3 * np.ones((n, n))

    def AG(t):
        t = np.asarray(t, dtype=float)[..., None, None]
        B = B0 + np.cos(t) * B1
        return A0 + t * A1 + np.sin(2 * t) * A2, B @ np.swapaxes(B, -1, -2)

    def f(t, y):
        return (hamiltonian(*AG(t), Q) @ y.reshape(2 * n, 2 * n)).ravel()

    J = np.block([[np.zeros((n, n)), np.eye(n)], [-np.eye(n), np.zeros((n, n))]])
    for t0 in (0.0, 0.7):
        errs = []
        for h in (0.4, 0.2, 0.1):
            A3, G3 = AG(t0 + GAUSS * h)
            P = magnus_transition(np.array([h]), A3[None], G3[None], Q)[0]
            ref = solve_ivp(f, (t0, t0 + h), np.eye(2 * n).ravel(),
                            method="DOP853", rtol=1e-13, atol=1e-15).y[:, -1]
            ref = ref.reshape(2 * n, 2 * n)
            errs.append(np.linalg.norm(P - ref) / np.linalg.norm(ref))
            eps = np.finfo(float).eps
            assert np.abs(P.T @ J @ P - J).max() <= 100 * eps * np.abs(P).max() ** 2
        slopes = np.log2(np.array(errs[:-1]) / errs[1:])
        assert slopes.min() >= 6.2, slopes


def test_interval_inverse_marks_breakdown_with_nan():
    # a singular Φ₂₂ in a batch (a conjugate point, or a broken-down coarse
    # pass) becomes NaN for that interval only, so that the error control
    # halves the grid instead of aborting; the others are numpy's inverses
    from ltvgeo.lqr.riccati import inv_or_nan

    rng = np.random.default_rng(1)
    M = rng.normal(size=(4, 3, 3)) + 3 * np.eye(3)
    M[2] = np.outer([1.0, 2.0, 3.0], [1.0, 0.0, 1.0])   # rank one
    out = inv_or_nan(M)
    assert np.isnan(out[2]).all()
    keep = [0, 1, 3]
    np.testing.assert_array_equal(out[keep], np.linalg.inv(M[keep]))
    np.testing.assert_array_equal(inv_or_nan(M[keep]), np.linalg.inv(M[keep]))


@pytest.mark.parametrize("stiff", [False, True])
def test_symmetric_psd_on_grid(stiff):
    sys, Q, R, Qf, _ = exact_problem(3, lam=(1e3, 30.0, 5.0) if stiff else
                                     (2.0, 1.0, 0.5))
    lqr = finite_horizon_lqr(sys, Q, R, Qf)
    S = lqr.S_table
    assert np.array_equal(S, np.swapaxes(S, -1, -2))  # exactly symmetric
    lam = np.linalg.eigvalsh(S)
    assert lam.min() >= -1e-12 * lam.max()
    St = lqr.S(np.linspace(0, 2, 101))
    assert np.array_equal(St, np.swapaxes(St, -1, -2))


def test_lti_long_horizon_is_python_control_lqr():
    # K(t0) on a long horizon is control.lqr's gain, with python-control's sign
    # (u = -K x): after 40 s the gap to the stationary solution is far below
    # round-off, so 1e-6 (the bar) holds with margin (measured 3e-13)
    rng = np.random.default_rng(7)
    A = rng.normal(size=(4, 4))
    B = rng.normal(size=(4, 2))
    Q, R = np.eye(4), np.diag([1.0, 2.0])
    K, X, E = control.lqr(A, B, Q, R)
    lqr = finite_horizon_lqr(ltvsys(A, B, t_span=(0.0, 40.0)), Q, R,
                             np.zeros((4, 4)))
    assert relerr(lqr.S(0.0), X) < 1e-9
    assert np.abs(lqr.K(0.0) - K).max() <= 1e-6 * np.abs(K).max()
    # python-control's own state feedback with ltvgeo's gain is stable, with
    # the poles control.lqr reports
    plant = control.ss(A, B, np.eye(4), 0, name="plant")
    _, clsys = control.create_statefbk_iosystem(plant, lqr.K(0.0))
    poles = np.linalg.eigvals(clsys.A)
    assert poles.real.max() < 0
    assert np.allclose(np.sort_complex(poles), np.sort_complex(E), atol=1e-6)
    # and a response through control.interconnect decays
    ctrl = control.ss([], [], [], -lqr.K(0.0), inputs=plant.output_labels,
                      outputs=plant.input_labels, name="lqr")
    loop = control.interconnect([plant, ctrl], inputs=[],
                                outputs=plant.output_labels)
    resp = control.initial_response(loop, np.linspace(0, 20, 201),
                                    np.ones(4))
    assert np.abs(resp.outputs[:, -1]).max() < 1e-3 * np.abs(resp.outputs[:, 0]
                                                             ).max()


@pytest.mark.parametrize("integrator", [
    "LSODA", "DOP853", pytest.param("Radau", marks=pytest.mark.slow)])
def test_methods_agree(integrator):
    # the two methods on the same (cheap, duck-typed) model and grid, at
    # rtol 1e-10 against the default 1e-9: 1e-8 (measured 6e-12 LSODA,
    # 6e-11 DOP853, 2e-12 Radau)
    sys, Q, R, Qf = random_problem(11, T=1.0)
    duck = types.SimpleNamespace(A=sys.A, B=sys.B, t_span=sys.t_span,
                                 nstates=3, ninputs=2)
    a = finite_horizon_lqr(duck, Q, R, Qf)
    tp = np.r_[a.timepts[:-1:8], 1.0]
    b = finite_horizon_lqr(duck, Q, R, Qf, tp, method="solve_ivp",
                           integrator=integrator, rtol=1e-10)
    assert b.method == f"solve_ivp/{integrator}"
    assert relerr(a.S(tp), b.S_table) < 1e-8
    assert np.abs(a.K(tp) - b.K_table).max() <= 1e-8 * np.abs(b.K_table).max()


def test_user_grid_nodes_accurate():
    sys, Q, R, Qf, S = exact_problem(5)
    tp = np.linspace(0.0, 2.0, 11)  # coarse: subdivided internally
    # exact at the nodes; the table says it cannot be interpolated between them
    with pytest.warns(RuntimeWarning, match="too coarse"):
        lqr = finite_horizon_lqr(sys, Q, R, Qf, tp)
    assert np.array_equal(lqr.timepts, tp)
    assert relerr(lqr.S_table, S(tp)) < 2e-9
    assert lqr.info["internal_nodes"] > len(tp)
    assert lqr.info["error_estimate"] <= 1e-9  # the default rtol was met


def test_model_samples_reused_across_refinements():
    # one sample per Gauss point of the final grid, one per node, plus the
    # 257 of the first grid; refinements reuse the samples of the intervals
    # and nodes they keep (a counting model checks the report; seed 0 needs
    # one refinement at rtol 1e-9, measured)
    sys, Q, R, Qf, _ = exact_problem(0)
    calls = []
    A0 = sys.A

    def counting_A(t):
        calls.append(len(np.atleast_1d(t)))
        return A0(t)

    duck = types.SimpleNamespace(A=counting_A, B=sys.B, t_span=sys.t_span,
                                 nstates=3, ninputs=3)
    lqr = finite_horizon_lqr(duck, Q, R, Qf, rtol=1e-9)
    n = lqr.info["internal_nodes"]
    assert lqr.info["refinements"] >= 1
    assert lqr.info["model_samples"] == sum(calls)
    assert sum(calls) <= 4 * n + 257 + 3 * (n // 2)
    assert lqr.info["samples_per_node"] == pytest.approx(sum(calls) / n)


def test_cost_to_go_and_printing():
    sys, Q, R, Qf = random_problem(2)
    lqr = finite_horizon_lqr(sys, Q, R, Qf, rtol=1e-6)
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
    assert "u = u_d - K s" in txt


def test_extrapolation_policy():
    sys, Q, R, Qf = random_problem(6)
    lqr = finite_horizon_lqr(sys, Q, R, Qf, rtol=1e-6)
    with pytest.raises(ValueError, match="outside the LQR horizon"):
        lqr.K(2.5)
    with pytest.raises(ValueError, match="outside the LQR horizon"):
        lqr.S([-0.1, 1.0])
    hold = finite_horizon_lqr(sys, Q, R, Qf, rtol=1e-6, extrapolate="hold")
    assert np.array_equal(hold.K(2.5), hold.K(2.0))
    assert np.array_equal(hold.K(-3.0), hold.K(0.0))


def test_blow_up_reports_time():
    # -s' = q - s^2 with q = -1, s(T) = 0: s(t) = tan(t - T) escapes at
    # T - pi/2; magnus locates the pole to within one grid interval
    sys = types.SimpleNamespace(A=lambda t: np.zeros((len(t), 1, 1)),
                                B=lambda t: np.ones((len(t), 1, 1)),
                                t_span=(1.0, 3.0), nstates=1, ninputs=1)
    # solve_ivp stops at |S| = 1e12 (a terminal event), 1e-12 before the pole
    # (the message shows 6 digits)
    for method, tol in (("magnus", 0.05), ("solve_ivp", 1e-4)):
        with pytest.raises(FloatingPointError, match="t = ") as info:
            finite_horizon_lqr(sys, -np.eye(1), np.eye(1), np.zeros((1, 1)),
                               method=method, allow_indefinite=True, rtol=1e-6,
                               integrator="LSODA")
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


def test_controller_output_is_ud_minus_K_e():
    plant, ref, sys = fake_plant_and_ltv()
    lqr = finite_horizon_lqr(sys, np.eye(2), np.eye(1), np.eye(2), rtol=1e-6)
    assert lqr.params == {"mass": 2.0}
    ctrl = lqr.controller()
    assert ctrl.nstates == 0 and ctrl.lqr is lqr
    assert ctrl.input_labels == ["x", "v"] and ctrl.output_labels == ["f"]
    x = np.array([0.3, -0.2])
    for t in (0.0, 1.7, 6.0):
        u = ctrl.output(t, [], x)
        expect = ref.input(t) - lqr.K(t) @ (x - ref.state(t))
        assert np.allclose(u, expect, rtol=1e-14, atol=1e-14)
    # python-control's sign: K is positive for position and velocity errors
    assert np.all(lqr.K(0.0) > 0)
    with pytest.raises(ValueError, match="outside the LQR horizon"):
        ctrl.output(6.5, [], x)


def test_controller_needs_plant():
    sys, Q, R, Qf = random_problem(0)
    lqr = finite_horizon_lqr(sys, Q, R, Qf, rtol=1e-6)
    with pytest.raises(ValueError, match="needs a plant and a reference"):
        lqr.controller()


def test_closed_loop_tracks_reference():
    plant, ref, sys = fake_plant_and_ltv()
    lqr = finite_horizon_lqr(sys, np.eye(2), 0.1 * np.eye(1), np.eye(2), rtol=1e-6)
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
    # the reported command is u_d - K e along the response
    u = ref.input(t) - np.einsum("kij,jk->ik", lqr.K(t), err)
    assert np.allclose(resp.outputs[2], u[0], atol=1e-9)
    # the controller also interconnects by signal names on its own
    loop = control.interconnect([plant, ctrl], inputs=[], outputs=["x", "v"])
    r2 = control.input_output_response(loop, t, 0.0, x0,
                                       solve_ivp_kwargs={"rtol": 1e-9})
    assert np.allclose(r2.outputs, resp.outputs[:2], atol=1e-6)


def _pendulum3d_tracking():
    from ltvgeo.linearize import variation_linearize
    from ltvgeo.systems import Pendulum3D

    p = Pendulum3D()

    def attitude(t):  # R_z(1.5 t), analytic in t
        t = np.asarray(t)
        c, s, o, z = np.cos(1.5 * t), np.sin(1.5 * t), np.ones_like(t), 0 * t
        return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1),
                         np.stack([z, z, o], -1)], -2)

    ref = p.reference(attitude, (0.0, 2.0)).resample(p, dt=0.01)
    ltv = variation_linearize(p, ref, method="analytic")
    lqr = finite_horizon_lqr(ltv, np.diag([2.0, 2, 2, 5, 5, 5]), 0.5 * np.eye(3),
                             2.5 * np.eye(6), rtol=1e-6)
    return p, ref, ltv, lqr


def test_controller_on_pendulum3d():
    """The real plant: u = u_d - K(t) error(x, x_d) with the SO(3) error map."""
    p, ref, ltv, lqr = _pendulum3d_tracking()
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
    assert np.allclose(ctrl.output(t, [], x), ref.input(t) - lqr.K(t) @ s,
                       rtol=1e-13, atol=1e-13)
    # the feedback opposes the error: along δΩ it is a damping (K's δΩ block
    # is positive definite)
    Kw = lqr.K(t)[:, 3:]
    assert np.linalg.eigvalsh(0.5 * (Kw + Kw.T)).min() > 0


@pytest.mark.slow  # python-control's closed loop: ~1000 calls of 4 ms
def test_controller_on_pendulum3d_closed_loop():
    p, ref, _, lqr = _pendulum3d_tracking()
    _, clsys = create_tvlqr_iosystem(p, lqr)
    tt = np.linspace(0.0, 2.0, 21)
    x0 = p.space.retract(ref.state(0.0), np.array([0.2, -0.1, 0.0, 0, 0, 0.3]))
    resp = control.input_output_response(clsys, tt, 0.0, x0,
                                         solve_ivp_kwargs={"rtol": 1e-6})
    e0 = np.linalg.norm(p.space.error(x0, ref.state(0.0)))
    eT = np.linalg.norm(p.space.error(resp.outputs[:12, -1], ref.state(2.0)))
    assert eT < 0.3 * e0  # the tracking error shrinks under feedback (0.16 e0)


def test_coarse_user_grid_warns_where_interpolation_fails():
    # near T the exact problem's S changes on a 1e-4 s scale; a uniform
    # 0.02 s user grid is exact at its nodes but cannot be interpolated
    # between them: the table must say so, naming the time
    sys, Q, R, Qf, _ = exact_problem(1)
    with pytest.warns(RuntimeWarning, match=r"too coarse.*at t = 1\.9"):
        finite_horizon_lqr(sys, Q, R, Qf, timepts=np.linspace(0, 2, 101))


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


@pytest.mark.slow  # Radau on the paper's models: 15-35 s each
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


def test_tabulated_model_by_default():
    # the solver samples a checked table of the model (one pass of model
    # evaluations) and keeps a table of a smooth reference; the gains agree
    # with the directly sampled model to the table's accuracy (rtol 1e-12 of
    # the model moves S by ~1e-15 relative here; bar 1e-11). At rtol 1e-10
    # the direct solve samples the model ~1300 times (measured), the table
    # ~130.
    from ltvgeo import Pendulum3D, variation_linearize
    from ltvgeo.geometry import so3_exp

    plant = Pendulum3D()
    w = np.array([0.3, -0.2, 1.5])
    ref = plant.reference(lambda t: so3_exp(np.multiply.outer(t, w)), (0.0, 2.0))
    ltv = variation_linearize(plant, ref)
    Q, R = np.eye(6), np.eye(3)
    tab = finite_horizon_lqr(ltv, Q, R, Q, rtol=1e-10)
    direct = finite_horizon_lqr(ltv, Q, R, Q, rtol=1e-10, tabulate=False)
    assert direct.info["table_evaluations"] is None
    assert 0 < tab.info["table_evaluations"] < 0.1 * direct.info["model_samples"]
    tt = np.linspace(0.0, 2.0, 41)
    scale = np.abs(direct.S(tt)).max()
    assert np.abs(tab.S(tt) - direct.S(tt)).max() <= 1e-11 * scale
    assert tab.reference.table is not None and tab.reference.source is ref
    assert direct.reference is ref
    x, u = ref.sample(tt)
    xt, ut = tab.reference.sample(tt)
    assert np.abs(xt - x).max() <= 1e-11 and np.abs(ut - u).max() <= 1e-11
    with pytest.raises(TypeError, match="tabulate"):
        finite_horizon_lqr(ltv, Q, R, Q, tabulate="yes")
