"""Tests of ltvgeo.simulate: integrators, control laws, responses, errors."""

import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ltvgeo import (
    S2,
    SO3,
    Euclidean,
    ManifoldSystem,
    ProductSpace,
    psi_s2,
    psi_so3,
    s2_error,
    s2_transport,
    so3_error,
    so3_exp,
    so3_transport,
)
from ltvgeo.simulate import TrackingResponse, simulate
from ltvgeo.simulate.laws import as_control_law

J0 = np.diag([1.0, 2.0, 3.0])
E3 = np.array([0.0, 0.0, 1.0])


_P1, _P2 = np.array([1, 2, 0]), np.array([2, 0, 1])
J0_INV_T = np.linalg.inv(J0).T


def _cross(a, b):
    return a[..., _P1] * b[..., _P2] - a[..., _P2] * b[..., _P1]


# --------------------------------------------------------------------------
# small plants, references and controllers
# --------------------------------------------------------------------------
def rigid_body(J=J0, vectorized=True):
    """Torque-controlled rigid body on SO(3): J Ω̇ = JΩ × Ω + M."""
    def acc(t, x, u, params):
        J = params["J"]
        W = x[..., 9:12]
        return np.linalg.solve(J, (_cross(W @ J.T, W) + u)[..., None])[..., 0]

    return ManifoldSystem(ProductSpace([SO3("R")]), acc,
                          inputs=["M[0]", "M[1]", "M[2]"],
                          params=dict(J=np.asarray(J, float)), vectorized=vectorized,
                          name="body")


def toy_plant(vectorized=True):
    """ℝ³ × S² × SO(3) with couplings; ω̇ ⟂ q by construction."""
    space = ProductSpace([Euclidean("x"), S2("q"), SO3("R")])

    def acc(t, x, u, params):
        p, v, q = x[..., 0:3], x[..., 3:6], x[..., 6:9]
        R, W = x[..., 12:21], x[..., 21:24]
        Re3 = R[..., 2::3]
        vdot = u[..., 0:3] - 0.1 * v + 0.5 * q - p
        wdot = _cross(q, u[..., 3:6] + 2.0 * Re3 - 9.81 * E3)
        Wdot = (_cross(W @ J0, W) + u[..., 6:9] + 0.3 * _cross(Re3, q)) @ J0_INV_T
        return np.concatenate([vdot, wdot, Wdot], axis=-1)

    return ManifoldSystem(space, acc, inputs=9, vectorized=vectorized, name="toy")


def toy_x0(seed=0):
    rng = np.random.default_rng(seed)
    q = rng.normal(size=3)
    q /= np.linalg.norm(q)
    w = np.cross(q, rng.normal(size=3))
    R = so3_exp(rng.normal(size=3))
    return np.concatenate([rng.normal(size=3) * 0.3, rng.normal(size=3) * 0.3, q, w,
                           R.ravel(), rng.normal(size=3)])


def toy_ctrl(t, x):
    """Smooth state feedback, works on (n,) and (B, n)."""
    p, v, q = x[..., 0:3], x[..., 3:6], x[..., 6:9]
    W = x[..., 21:24]
    return np.concatenate([-2 * p - v + 0.1 * np.sin(t), 0.5 * q + 0.1 * np.cos(t),
                           -0.5 * W], axis=-1)


class FnReference:
    """Duck-typed reference from vectorized callables."""

    def __init__(self, state, inp, t_span):
        self._state, self._input, self.t_span = state, inp, t_span

    def state(self, t):
        return self._state(np.asarray(t, dtype=float))

    def input(self, t):
        return self._input(np.asarray(t, dtype=float))


def body_reference(J=J0, Wd=(0.3, -0.5, 0.8), T=10.0):
    """Steady spin about a non-principal axis: R_d = exp(t Ω̂_d), u_d = Ω_d × JΩ_d."""
    Wd = np.asarray(Wd, float)

    def state(t):
        tt = np.atleast_1d(t)
        R = so3_exp(tt[:, None] * Wd)
        x = np.concatenate([R.reshape(-1, 9), np.broadcast_to(Wd, (len(tt), 3))], 1)
        return x[0] if np.ndim(t) == 0 else x

    ud = np.cross(Wd, J @ Wd)
    return FnReference(state, lambda t: np.broadcast_to(ud, np.shape(t) + (3,)).copy(),
                       (0.0, T))


class GainController:
    """FiniteHorizonLQR stand-in: a vectorized K(t) and .ltv.reference."""

    class _LTV:
        pass

    def __init__(self, K, reference, time_varying=False):
        self._K = np.asarray(K, float)
        self.ltv = self._LTV()
        self.ltv.reference = reference
        self.time_varying = time_varying

    def K(self, t):
        t = np.asarray(t, float)
        K = np.broadcast_to(self._K, t.shape + self._K.shape)
        if self.time_varying:
            K = K * (1 + 0.2 * np.sin(t))[..., None, None]
        return K.copy()


K_BODY = np.hstack([4 * np.eye(3), 3 * np.eye(3)])  # u = u_d - K s


def body_x0():
    return np.concatenate([so3_exp([1.0, 0.5, -0.3]).ravel(), [0.5, 0.2, -1.0]])


def _drift(space, X):
    """Distance of states X (N, n) from the manifold: max |project(x) − x|.

    The projection is the nearest point, so this is ‖RᵀR − I‖/2, |‖q‖ − 1|
    and |ω·q| to first order (whichever is largest)."""
    return {"manifold": np.abs(space.project(X) - X).max()}


def _embedded_rhs(plant, u_fn):
    def rhs(t, x):
        return plant.vector_field(t, x, u_fn(t, x))
    return rhs


# --------------------------------------------------------------------------
# integrator properties
# --------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["rkmk4", "rk4"])
def test_invariants_short(method):
    # 1e3 steps (fast); the 1e5-step requirement is the slow test below
    plant = toy_plant()
    resp = simulate(plant, None, toy_x0(), (0.0, 0.3), dt=1e-3, method=method,
                    save_every=100)
    d = _drift(plant.space, resp.states.T)
    assert not resp.diverged
    assert max(d.values()) <= 1e-12, d


@pytest.mark.slow
def test_invariants_1e5_steps():
    # requirement: ‖RᵀR − I‖, |‖q‖ − 1|, |ω·q| <= 1e-12 after 1e5 steps
    # (measured ~5e-16: the per-step clean-up keeps them at round-off)
    plant = toy_plant()
    resp = simulate(plant, None, toy_x0(), (0.0, 100.0), dt=1e-3, save_every=1000)
    assert resp.nsteps == 100_000
    d = _drift(plant.space, resp.states.T)
    assert max(d.values()) <= 1e-12, d


def _toy_convergence(method):
    plant = toy_plant()
    x0 = toy_x0(3)
    T = 1.0
    sol = solve_ivp(_embedded_rhs(plant, toy_ctrl), (0, T), x0, method="DOP853",
                    rtol=1e-13, atol=1e-14)
    xT = sol.y[:, -1]
    hs = np.array([0.025, 0.0125, 0.00625])  # asymptotic range
    err = [np.abs(simulate(plant, toy_ctrl, x0, (0, T), dt=h, method=method)
                  .states[:, -1] - xT).max() for h in hs]
    return hs, np.array(err)


def test_convergence_order_product_space():
    hs, e_lie = _toy_convergence("rkmk4")
    _, e_emb = _toy_convergence("rk4")
    for err in (e_lie, e_emb):
        slope = np.polyfit(np.log(hs), np.log(err), 1)[0]
        # fourth-order methods; errors 1e-6 .. 1e-10, far above the DOP853
        # reference's ~1e-12, so the fitted slope is 4 within 0.2 (measured
        # 3.95 and 3.98; at h = 0.1 the local slope is still 3.7)
        assert abs(slope - 4) < 0.2, (slope, err)
    # the measurement behind the default: equal cost (4 stages), smaller error
    assert np.all(e_lie <= 1.5 * e_emb), (e_lie, e_emb)


def test_convergence_order_gain_law():
    plant = rigid_body()
    ref = body_reference(T=2.0)
    K = GainController(K_BODY, ref, time_varying=True)
    x0 = body_x0()
    space = plant.space

    def u(t, x):
        return ref.input(t) - K.K(t) @ space.error(x, ref.state(t))

    sol = solve_ivp(_embedded_rhs(plant, u), (0, 2.0), x0, method="DOP853",
                    rtol=1e-13, atol=1e-14)
    hs = np.array([0.1, 0.05, 0.025, 0.0125])
    err = [np.abs(simulate(plant, K, x0, dt=h).states[:, -1] - sol.y[:, -1]).max()
           for h in hs]
    slope = np.polyfit(np.log(hs), np.log(err), 1)[0]
    assert abs(slope - 4) < 0.2, (slope, err)


def test_free_rigid_body_closed_form():
    # torque-free symmetric body (J₁ = J₂): Ω₃ is constant and (Ω₁, Ω₂)
    # rotates at λ = (J₃ − J₁)/J₁ Ω₃; the spatial angular momentum R J Ω is
    # constant. Fourth order at dt = 2e-3 over 2 s: errors ~1e-12.
    J = np.diag([1.0, 1.0, 2.5])
    plant = rigid_body(J)
    W0 = np.array([0.4, -0.3, 1.2])
    x0 = np.concatenate([np.eye(3).ravel(), W0])
    resp = simulate(plant, None, x0, (0.0, 2.0), dt=2e-3, save_every=50)
    lam = (J[2, 2] - J[0, 0]) / J[0, 0] * W0[2]
    c, s = np.cos(lam * resp.time), np.sin(lam * resp.time)
    W = resp.states[9:12]
    np.testing.assert_allclose(W[0], c * W0[0] - s * W0[1], atol=1e-11)
    np.testing.assert_allclose(W[1], s * W0[0] + c * W0[1], atol=1e-11)
    np.testing.assert_allclose(W[2], W0[2], atol=1e-13)
    R = resp.states[:9].T.reshape(-1, 3, 3)
    L = (R @ (W.T @ J)[..., None])[..., 0]
    np.testing.assert_allclose(L, np.broadcast_to(J @ W0, L.shape), atol=1e-11)


# --------------------------------------------------------------------------
# controllers, batch, ZOH
# --------------------------------------------------------------------------
def test_gain_law_equals_callable_and_iosystem():
    plant = rigid_body()
    ref = body_reference(T=1.0)
    lqr = GainController(K_BODY, ref, time_varying=True)
    space = plant.space

    def u(t, x):
        return ref.input(t) - lqr.K(t) @ space.error(x, ref.state(t))

    io = control.nlsys(None, lambda t, x, uu, p: u(t, uu), inputs=plant.state_labels,
                       outputs=plant.input_labels, name="ctrl")
    r1 = simulate(plant, lqr, body_x0(), dt=0.01)
    r2 = simulate(plant, u, body_x0(), reference=ref, dt=0.01)
    r3 = simulate(plant, io, body_x0(), reference=ref, dt=0.01)
    # same arithmetic up to operation order
    np.testing.assert_allclose(r1.states, r2.states, atol=1e-12)
    np.testing.assert_allclose(r1.states, r3.states, atol=1e-12)
    np.testing.assert_allclose(r1.inputs, r2.inputs, atol=1e-12)
    # the LQR-like controller's reference and horizon are picked up
    assert r1.reference is not None and r1.time[-1] == pytest.approx(1.0)


def test_adapter_returns_reference_of_controller():
    plant = rigid_body()
    ref = body_reference()
    law, r = as_control_law(GainController(K_BODY, ref), plant, None)
    assert r is ref and law.uses_error
    with pytest.raises(TypeError, match="controller"):
        as_control_law(42, plant, None)


@pytest.mark.parametrize("vectorized_plant", [True, False])
def test_batch_equals_loop(vectorized_plant):
    plant = toy_plant(vectorized=vectorized_plant)
    X0 = np.stack([toy_x0(k) for k in range(3)])
    rb = simulate(plant, toy_ctrl, X0, (0.0, 0.5), dt=0.01)
    assert rb.states.shape == (24, 3, 51) and rb.ntraces == 3
    for k in range(3):
        rk = simulate(plant, toy_ctrl, X0[k], (0.0, 0.5), dt=0.01)
        # vectorized vs one-by-one evaluation of the same formulas
        np.testing.assert_allclose(rb.states[:, k], rk.states, atol=1e-12)
        np.testing.assert_allclose(rb.inputs[:, k], rk.inputs, atol=1e-12)


def test_batch_non_vectorized_controller_falls_back():
    plant = toy_plant()
    calls = []

    def ctrl(t, x):
        calls.append(np.shape(x))
        if np.ndim(x) != 1:
            raise ValueError("one state at a time")
        return toy_ctrl(t, x)

    X0 = np.stack([toy_x0(k) for k in range(3)])
    rb = simulate(plant, ctrl, X0, (0.0, 0.2), dt=0.01)
    r0 = simulate(plant, toy_ctrl, X0[0], (0.0, 0.2), dt=0.01)
    np.testing.assert_allclose(rb.states[:, 0], r0.states, atol=1e-12)
    assert (24,) in calls


def test_zero_order_hold():
    # double integrator ẍ = u with u = −k x(t_k) − c v(t_k) held: the exact
    # sampled solution is x⁺ = x + Ts v + Ts²/2 u, v⁺ = v + Ts u, and RK4
    # is exact on polynomials of degree <= 4, so they agree to round-off
    space = ProductSpace([Euclidean("x", dim=1)])
    plant = ManifoldSystem(space, lambda t, x, u, p: u, inputs=1, vectorized=True)
    Ts, k, c = 0.1, 4.0, 1.5

    def ctrl(t, x):
        return -k * x[..., :1] - c * x[..., 1:2]

    resp = simulate(plant, ctrl, [1.0, 0.0], (0.0, 2.0), dt=0.03, sample_time=Ts)
    assert resp.dt == pytest.approx(Ts / 4)  # 0.03 -> 0.025 so samples fit
    x, v = 1.0, 0.0
    xs = [x]
    for _ in range(20):
        u = -k * x - c * v
        x, v = x + Ts * v + Ts**2 / 2 * u, v + Ts * u
        xs.append(x)
    idx = np.searchsorted(resp.time, np.arange(21) * Ts - 1e-12)
    np.testing.assert_allclose(resp.states[0, idx], xs, atol=1e-13)
    # the applied input is constant inside each sample interval
    u = resp.inputs[0]
    for j in range(20):
        seg = u[idx[j]: idx[j + 1]]
        assert np.ptp(seg) == 0.0
    assert np.ptp(u[idx[0]: idx[2]]) > 0  # and it changes between intervals


def test_perturbed_parameters():
    # controller designed for J0, plant with another inertia: still tracks
    # (PD on SO(3) is robust to this), and differs from the nominal run
    ref = body_reference(T=10.0)
    lqr = GainController(K_BODY, ref)
    nominal = simulate(rigid_body(J0), lqr, body_x0(), dt=0.05)
    heavy = simulate(rigid_body(1.5 * J0), lqr, body_x0(), dt=0.05)
    via_params = simulate(rigid_body(J0), lqr, body_x0(), dt=0.05,
                          params=dict(J=1.5 * J0))
    assert np.abs(heavy.states - nominal.states).max() > 1e-2
    # the same arithmetic: round-off
    np.testing.assert_allclose(via_params.states, heavy.states, atol=1e-13)
    assert heavy.metric_norm("psi_R")[-1] < 1e-2
    assert heavy.params["J"][0, 0] == pytest.approx(1.5)


def test_progress_bar_runs():
    pytest.importorskip("tqdm")
    resp = simulate(rigid_body(), None, body_x0(), (0.0, 0.1), dt=0.01, progress=True)
    assert resp.nsteps == 10


# --------------------------------------------------------------------------
# divergence
# --------------------------------------------------------------------------
def test_divergence_absurd_gain_is_reported():
    ref = body_reference(T=10.0)
    # positive feedback (u = u_d - K s)
    absurd = GainController(-1e3 * np.hstack([np.eye(3), np.eye(3)]), ref)
    resp = simulate(rigid_body(), absurd, body_x0(), dt=0.01, max_error=1e4)
    assert resp.diverged is True
    assert 0 < resp.diverged_time < 10
    assert "max_error" in resp.diverged_cause
    assert f"{resp.diverged_time:.6g}" in resp.diverged_cause
    # truncated at that time, no NaN anywhere in the returned data
    assert resp.time[-1] == pytest.approx(resp.diverged_time)
    for arr in (resp.states, resp.inputs, resp.s, *resp.metrics.values()):
        assert np.isfinite(arr).all()
    assert not resp.success and "max_error" in resp.message
    assert "outcome: diverged" in str(resp) and resp.outcome() == "diverged"


def test_divergence_non_finite_state():
    space = ProductSpace([Euclidean("x", dim=1)])

    def acc(t, x, u, p):  # finite-time blow-up ẍ = x³ ... then inf/NaN
        return x[..., :1] ** 5 * 1e3

    plant = ManifoldSystem(space, acc, inputs=1, vectorized=True)
    resp = simulate(plant, None, [2.0, 0.0], (0.0, 5.0), dt=1e-3, max_error=np.inf)
    assert resp.diverged
    assert "non-finite" in resp.diverged_cause and "'x[0]'" in resp.diverged_cause \
        or "'v[0]'" in resp.diverged_cause
    assert np.isfinite(resp.states).all() and np.isfinite(resp.inputs).all()
    assert resp.time[-1] < resp.diverged_time


def test_divergence_in_batch_keeps_other_members():
    ref = body_reference(T=10.0)
    lqr = GainController(K_BODY, ref)
    X0 = np.stack([body_x0(), body_x0()])
    X0[1, 9:] = [1e4, 0, 0]  # starts above max_error
    resp = simulate(rigid_body(), lqr, X0, dt=0.05, max_error=1e3)
    assert resp.diverged.tolist() == [False, True]
    assert np.isnan(resp.diverged_time[0]) and resp.diverged_time[1] == 0.0
    assert resp.diverged_cause[0] == "" and "member 1" in resp.diverged_cause[1]
    assert np.isfinite(resp.states[:, 0]).all()
    assert np.isnan(resp.states[:, 1, 1:]).all()  # documented NaN padding
    assert resp.metric_norm("psi_R")[0, -1] < 1e-3


def test_outcome_words():
    """converged / not converged / diverged: one definition, per member."""
    ref = body_reference(T=10.0)
    lqr = GainController(K_BODY, ref)
    X0 = np.stack([body_x0(), ref.state(0.0), body_x0(), body_x0()])
    X0[3, 9:] = [1e4, 0, 0]  # starts above max_error
    resp = simulate(rigid_body(), lqr, X0, dt=0.05, max_error=1e3)
    words = resp.outcome()
    assert words.tolist()[:2] == ["converged", "converged"]
    assert words[3] == "diverged"
    assert resp.converged.tolist() == [True, True, True, False]
    # the same run stopped at 1 s has not converged yet (Ψ_R(1) > 1e-3)
    short = simulate(rigid_body(), lqr, body_x0(), (0.0, 1.0), dt=0.05)
    assert short.metric_norm("psi_R")[-1] > 1e-3
    assert short.outcome() == "not converged" and short.converged is False
    # a threshold can be relaxed by name; unknown names are refused
    assert short.outcome(tol={"psi_R": 1.0}) == "converged"
    with pytest.raises(ValueError, match="unknown metrics"):
        short.outcome(tol={"psi": 1.0})
    # bounded but growing: the error ends larger than it began
    grow = GainController(-0.5 * K_BODY, ref)  # positive feedback
    g = simulate(rigid_body(), grow, body_x0(), (0.0, 1.0), dt=0.05)
    assert not g.diverged and g.metric_norm("s")[-1] > g.metric_norm("s")[0]
    assert g.outcome(tol={"psi_R": 10.0}) == "not converged"
    assert "outcome: not converged" in str(g)


# --------------------------------------------------------------------------
# response contents
# --------------------------------------------------------------------------
def test_metrics_equal_geometry_functions():
    plant = rigid_body()
    ref = body_reference(T=2.0)
    resp = simulate(plant, GainController(K_BODY, ref), body_x0(), dt=0.01)
    R = resp.states[:9].T.reshape(-1, 3, 3)
    W = resp.states[9:].T
    xd = ref.state(resp.time)
    Rd, Wd = xd[:, :9].reshape(-1, 3, 3), xd[:, 9:]
    # the components' metrics equal the geometry functions to round-off
    tol = 1e3 * np.finfo(float).eps
    np.testing.assert_allclose(resp.metrics["e_R"], so3_error(R, Rd).T, atol=tol)
    np.testing.assert_allclose(resp.metrics["psi_R"], psi_so3(R, Rd), atol=tol)
    np.testing.assert_allclose(resp.metrics["e_Omega"],
                               (W - so3_transport(R, Rd, Wd)).T, atol=tol)
    np.testing.assert_allclose(resp.x_d, xd.T)
    np.testing.assert_allclose(resp.s, plant.space.error(resp.states.T, xd).T)
    assert set(resp.metrics) == {"e_R", "e_Omega", "psi_R"}


def test_metrics_product_space_and_paper_convention():
    plant = toy_plant()
    xd0 = toy_x0(7)

    def state(t):
        return np.broadcast_to(xd0, np.shape(t) + (24,)).copy()

    ref = FnReference(state, lambda t: np.zeros(np.shape(t) + (9,)), (0.0, 1.0))
    resp = simulate(plant, toy_ctrl, toy_x0(1), reference=ref, dt=0.01,
                    convention="paper")
    assert set(resp.metrics) == {"e_x", "e_v", "e_q", "e_omega", "psi_q", "e_R",
                                 "e_Omega", "psi_R"}
    X = resp.states.T
    q, w, qd, wd = X[:, 6:9], X[:, 9:12], xd0[6:9], xd0[9:12]
    tol = 1e3 * np.finfo(float).eps  # round-off of the same formulas
    np.testing.assert_allclose(resp.metrics["e_q"], s2_error(q, qd).T, atol=tol)
    np.testing.assert_allclose(resp.metrics["psi_q"], psi_s2(q, qd), atol=tol)
    np.testing.assert_allclose(resp.metrics["e_omega"], (w - s2_transport(q, wd)).T,
                               atol=tol)
    np.testing.assert_allclose(resp.metrics["e_x"], (X[:, :3] - xd0[:3]).T, atol=tol)
    np.testing.assert_allclose(
        resp.s, plant.space.error(X, xd0, convention="paper").T, atol=tol)
    assert resp.error_labels == plant.space.error_labels
    assert resp.s.shape == (18, len(resp.time))


def test_metric_keys_disambiguated_by_component_name():
    space = ProductSpace([S2("q1"), S2("q2")])

    def acc(t, x, u, p):
        return np.zeros(x.shape[:-1] + (6,))

    plant = ManifoldSystem(space, acc, inputs=1, vectorized=True)
    x = np.array([1.0, 0, 0, 0, 0, 0.5, 0, 1.0, 0, 0, 0, 0])
    ref = FnReference(lambda t: np.broadcast_to(x, np.shape(t) + (12,)).copy(),
                      lambda t: np.zeros(np.shape(t) + (1,)), (0.0, 0.1))
    resp = simulate(plant, None, x, reference=ref, dt=0.01)
    assert set(resp.metrics) == {"e_q_q1", "e_omega_q1", "psi_q_q1", "e_q_q2",
                                 "e_omega_q2", "psi_q_q2"}


def test_response_is_timeresponsedata_with_labels():
    plant = rigid_body()
    ref = body_reference(T=1.0)
    resp = simulate(plant, GainController(K_BODY, ref), body_x0(), dt=0.01)
    assert isinstance(resp, control.TimeResponseData)
    assert isinstance(resp, TrackingResponse)
    assert resp.state_labels == plant.state_labels
    assert resp.input_labels == plant.input_labels
    np.testing.assert_array_equal(resp.states["Omega[2]"], resp.states[11])
    t, y = resp
    assert y.shape == (12, 101)
    assert resp.reference.source is ref


def test_settling_time():
    plant = rigid_body()
    ref = body_reference(T=10.0)
    resp = simulate(plant, GainController(K_BODY, ref), body_x0(), dt=0.05)
    ts = resp.settling_time("psi_R", 1e-3)
    v = resp.metric_norm("psi_R")
    i = np.searchsorted(resp.time, ts)
    assert np.all(v[i:] < 1e-3) and v[i - 1] >= 1e-3
    assert resp.settling_time("psi_R", 1e-30) == np.inf
    assert resp.settling_time("s", 1e9) == 0.0
    with pytest.raises(KeyError):
        resp.settling_time("e_q", 1.0)


def test_summary_prints_metrics():
    ref = body_reference(T=1.0)
    text = str(simulate(rigid_body(), GainController(K_BODY, ref), body_x0(), dt=0.01))
    assert "psi_R" in text and "rkmk4" in text and "final" in text


def test_open_loop_without_reference():
    resp = simulate(rigid_body(), None, body_x0(), (0.0, 0.5), dt=0.01)
    assert resp.reference is None and resp.s is None and resp.metrics == {}
    assert np.all(resp.inputs == 0)


def test_t_span_from_reference_and_save_every():
    ref = body_reference(T=1.0)
    resp = simulate(rigid_body(), GainController(K_BODY, ref), body_x0(), dt=0.01,
                    save_every=7)
    assert resp.time[0] == 0.0 and resp.time[-1] == 1.0
    np.testing.assert_allclose(np.diff(resp.time[:-1]), 0.07)


# --------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------
def test_bad_input():
    plant = rigid_body()
    ref = body_reference(T=1.0)
    lqr = GainController(K_BODY, ref)
    x0 = body_x0()
    bad = x0.copy()
    bad[0] += 1e-3
    with pytest.raises(ValueError, match="x0"):
        simulate(plant, lqr, bad)
    with pytest.raises(ValueError, match="x0"):
        simulate(plant, lqr, x0[:11])
    with pytest.raises(ValueError, match="x0"):
        simulate(plant, lqr, x0[None, None])
    for dt in (0.0, -1e-3, np.nan):
        with pytest.raises(ValueError, match="dt"):
            simulate(plant, lqr, x0, dt=dt)
    with pytest.raises(ValueError, match="t_span"):
        simulate(plant, lqr, x0, (0.0, 2.0))
    with pytest.raises(ValueError, match="t_span"):
        simulate(plant, lqr, x0, (1.0, 0.5))
    with pytest.raises(ValueError, match="t_span"):
        simulate(plant, None, x0)
    with pytest.raises(ValueError, match="method"):
        simulate(plant, lqr, x0, method="euler")
    with pytest.raises(ValueError, match="convention"):
        simulate(plant, lqr, x0, convention="mine")
    with pytest.raises(ValueError, match="sample_time"):
        simulate(plant, lqr, x0, sample_time=-1.0)
    with pytest.raises(ValueError, match="save_every"):
        simulate(plant, lqr, x0, save_every=0)
    with pytest.raises(ValueError, match="3 inputs"):
        simulate(plant, lambda t, x: np.zeros(2), x0, (0.0, 0.1))
    with pytest.raises(TypeError, match="plant"):
        simulate("plant", lqr, x0)
    with pytest.raises(ValueError, match="K"):
        simulate(plant, GainController(np.zeros((3, 5)), ref), x0)
    io = control.nlsys(None, lambda t, x, u, p: u[:3], inputs=5, outputs=3)
    with pytest.raises(ValueError, match="12 plant states"):
        simulate(plant, io, x0, (0.0, 0.1))


# --------------------------------------------------------------------------
# the paper's plants with their flat-output references
# --------------------------------------------------------------------------
def _paper_cases():
    from ltvgeo import Pendulum3D, QuadrotorLoad, SphericalPendulum

    def R_d(t):
        c, s, z = np.cos(1.5 * t), np.sin(1.5 * t), 0 * t
        return np.array([[c, -s, z], [s, c, z], [z, z, 1 + z]])

    def T_d(t):
        return 5 * np.array([np.cos(np.pi / 6) * np.cos(1.5 * t),
                             np.cos(np.pi / 6) * np.sin(1.5 * t),
                             np.sin(np.pi / 6) + 0 * t])

    def x_L(t):
        return np.array([np.cos(t), np.sin(t), 0.5 * t])

    p3, sp, quad = Pendulum3D(), SphericalPendulum(), QuadrotorLoad()
    return [(p3, p3.reference(R_d, (0.0, 1.0))),
            (sp, sp.reference(T_d, (0.0, 1.0))),
            (quad, quad.reference(x_L, 0.0, (0.0, 1.0)))]


@pytest.mark.parametrize("case", [0, 1, 2], ids=["pendulum3d", "spherical", "quad"])
def test_paper_plants_feedforward_follows_reference(case):
    # open loop from x_d(0) with u = u_d(t): the state stays on the reference
    # up to the integration error (4th order, dt = 5e-3 over 1 s; the
    # unstable references amplify it at most moderately on this horizon)
    plant, ref = _paper_cases()[case]
    resp = simulate(plant, None, ref.state(0.0), reference=ref, dt=5e-3)
    assert not resp.diverged
    assert np.abs(resp.s).max() < 1e-9  # measured 4e-16, 4e-11, 4e-12
    d = _drift(plant.space, resp.states.T)
    assert max(d.values()) <= 1e-12
    np.testing.assert_allclose(resp.inputs, resp.u_d, atol=0)


def _python_control_body_loop(T=1.0):
    """The rigid body under a time-varying gain law, both as ltvgeo objects
    and as a python-control closed loop (interconnected plant and static
    controller u = u_d - K e(x, x_d)), and its RK45 response at rtol 1e-10."""
    plant = rigid_body()
    ref = body_reference(T=T)
    lqr = GainController(K_BODY, ref, time_varying=True)
    space = plant.space

    def out(t, x, u, params):
        # check=False: python-control first evaluates static outputs at zero
        # inputs (the interconnection's fixed-point iteration)
        return ref.input(t) - lqr.K(t) @ space.error(u, ref.state(t), check=False)

    ctrl = control.nlsys(None, out, inputs=plant.state_labels,
                         outputs=plant.input_labels, name="ctrl")
    cl = control.interconnect([plant, ctrl], inputs=[], outputs=plant.state_labels)

    def respond(times):
        return control.input_output_response(
            cl, times, X0=body_x0(), solve_ivp_method="RK45",
            solve_ivp_kwargs=dict(rtol=1e-10, atol=1e-12))

    return plant, ref, lqr, respond


def test_agrees_with_input_output_response():
    # the same closed loop through python-control (RK45 at rtol 1e-10):
    # agreement to its tolerance
    plant, ref, lqr, respond = _python_control_body_loop()
    resp = simulate(plant, lqr, body_x0(), dt=0.01)
    np.testing.assert_allclose(respond(resp.time).states, resp.states, atol=1e-7)


def test_exception_at_non_finite_stage_is_divergence():
    space = ProductSpace([Euclidean("x", dim=1)])

    def acc(t, x, u, p):
        x = np.asarray(x)
        if not np.isfinite(x).all():
            raise np.linalg.LinAlgError("singular at a NaN state")
        return np.where(t > 0.5, np.inf, 0.0) + 0 * x[..., :1]

    plant = ManifoldSystem(space, acc, inputs=1, vectorized=True)
    resp = simulate(plant, None, [0.0, 0.0], (0.0, 1.0), dt=0.01, max_error=np.inf)
    assert resp.diverged and "LinAlgError" in resp.diverged_cause
    assert np.isfinite(resp.states).all() and resp.time[-1] <= 0.52

    def broken(t, x, u, p):
        raise ValueError("a bug, not a divergence")

    plant = ManifoldSystem(space, broken, inputs=1, vectorized=True)
    with pytest.raises(ValueError, match="a bug"):
        simulate(plant, None, [0.0, 0.0], (0.0, 1.0), dt=0.01)


def test_zero_order_hold_with_gain_law():
    ref = body_reference(T=3.0)
    lqr = GainController(K_BODY, ref, time_varying=True)
    fast = simulate(rigid_body(), lqr, body_x0(), dt=0.01)
    held = simulate(rigid_body(), lqr, body_x0(), dt=0.01, sample_time=0.05)
    u = held.inputs
    # constant over each 0.05 s interval (5 steps), different between them
    for j in range(0, 300, 5):
        assert np.ptp(u[:, j:j + 5], axis=1).max() == 0.0
    assert np.abs(u[:, 5] - u[:, 0]).max() > 0
    # a 20 Hz hold on this slow loop still tracks, a little worse
    assert held.metric_norm("psi_R")[-1] < 10 * fast.metric_norm("psi_R")[-1] + 1e-6
    assert held.metric_norm("psi_R")[-1] != fast.metric_norm("psi_R")[-1]


def test_x0_within_tolerance_is_projected():
    x0 = body_x0()
    x0[:9] += 1e-11  # off SO(3) by round-off-sized noise, inside x0_tol
    resp = simulate(rigid_body(), None, x0, (0.0, 0.01), dt=0.01)
    R = resp.states[:9, 0].reshape(3, 3)
    # round-off of a 3x3 product
    assert np.abs(R.T @ R - np.eye(3)).max() <= 8 * np.finfo(float).eps
    with pytest.raises(ValueError, match="x0"):
        simulate(rigid_body(), None, x0, (0.0, 0.01), dt=0.01, x0_tol=1e-13)


def test_default_t_span_is_controller_horizon():
    ref = body_reference(T=10.0)
    lqr = GainController(K_BODY, ref)
    lqr.timepts = np.linspace(0.0, 4.0, 9)  # gains end before the reference
    resp = simulate(rigid_body(), lqr, body_x0(), dt=0.01)
    assert resp.time[-1] == pytest.approx(4.0)
    with pytest.raises(ValueError, match="horizon"):
        simulate(rigid_body(), lqr, body_x0(), (0.0, 5.0), dt=0.01)


# --------------------------------------------------------------------------
# adaptive RKMK pairs (rkmk45, rkmk853)
# --------------------------------------------------------------------------
ADAPTIVE_ORDERS = {"rkmk45": 5, "rkmk853": 8}


@pytest.mark.parametrize("method", list(ADAPTIVE_ORDERS))
def test_adaptive_convergence_order(method):
    # fixed steps through dt = max_step = h and tolerances that accept every
    # step: the classical order of the tableau must survive on the group
    # (closed-form dexp⁻¹). Errors 1e-6 .. 1e-11, above the DOP853
    # reference (~1e-12); measured slopes 5.4 (rkmk45) and 8.2 (rkmk853) in
    # this pre-asymptotic range (local slopes 5.8 → 5.25 and 8.0 → 8.5)
    plant = toy_plant()
    x0 = toy_x0(3)
    T = 1.0
    sol = solve_ivp(_embedded_rhs(plant, toy_ctrl), (0, T), x0, method="DOP853",
                    rtol=1e-13, atol=1e-14)
    order = ADAPTIVE_ORDERS[method]
    hs = np.array([0.05, 0.025, 0.0125]) if order == 5 else \
        np.array([0.25, 0.125, 0.0625])
    err = []
    for h in hs:
        r = simulate(plant, toy_ctrl, x0, (0, T), method=method, dt=h, max_step=h,
                     rtol=1e3, atol=1e3)
        assert r.stats["nrejected"] == 0 and r.stats["nsteps"] == round(T / h)
        err.append(np.abs(r.states[:, -1] - sol.y[:, -1]).max())
    slope = np.polyfit(np.log(hs), np.log(err), 1)[0]
    assert abs(slope - order) < 0.6, (slope, err)


@pytest.mark.slow
def test_truncated_dexpinv_would_lower_the_order(monkeypatch):
    # the reason for the closed form: with dexp⁻¹ truncated after the 1/12
    # term (enough for order 4) the 8th-order pair falls to a low order
    # (measured slope 4.8, errors ~1e3 times larger than with the closed form)
    import ltvgeo.geometry as geometry

    coefficient = geometry._dexpinv_coefficient
    monkeypatch.setattr(geometry, "_dexpinv_coefficient",
                        lambda p2, exact: coefficient(p2, False))
    plant = toy_plant()
    x0 = toy_x0(3)
    sol = solve_ivp(_embedded_rhs(plant, toy_ctrl), (0, 1.0), x0, method="DOP853",
                    rtol=1e-13, atol=1e-14)
    hs = np.array([0.25, 0.125, 0.0625])
    err = [np.abs(simulate(plant, toy_ctrl, x0, (0, 1.0), method="rkmk853", dt=h,
                           max_step=h, rtol=1e3, atol=1e3).states[:, -1]
                  - sol.y[:, -1]).max() for h in hs]
    slope = np.polyfit(np.log(hs), np.log(err), 1)[0]
    assert slope < 6.5, (slope, err)


@pytest.mark.parametrize("method", list(ADAPTIVE_ORDERS))
def test_adaptive_error_within_tolerance(method):
    # smooth closed loop on R³ × S² × SO(3) over 1 s, rtol = atol, compared
    # with DOP853 at rtol 1e-13 in the embedding at 41 dense-output times:
    # the global error stays within 10 rtol max|x| (max|x| = 4.4; measured
    # at most 5.1 rtol max|x| for rkmk45, 2.8 for rkmk853)
    plant = toy_plant()
    x0 = toy_x0(3)
    T = 1.0
    te = np.linspace(0.0, T, 41)
    sol = solve_ivp(_embedded_rhs(plant, toy_ctrl), (0, T), x0, method="DOP853",
                    rtol=1e-13, atol=1e-14, t_eval=te)
    xmax = np.abs(sol.y).max()
    nsteps = []
    for rtol in (1e-4, 1e-6, 1e-8, 1e-10):
        r = simulate(plant, toy_ctrl, x0, (0, T), method=method, rtol=rtol,
                     atol=rtol, t_eval=te)
        np.testing.assert_array_equal(r.time, te)
        err = np.abs(r.states - sol.y).max()
        assert err <= 10 * rtol * xmax, (rtol, err)
        nsteps.append(r.stats["nsteps"])
    assert np.all(np.diff(nsteps) > 0)  # tighter tolerance, more steps


@pytest.mark.parametrize("method", [
    "rkmk45", pytest.param("rkmk853", marks=pytest.mark.slow)])
def test_adaptive_invariants_short(method):
    # many steps (max_step) on the coupled plant: the group action and the
    # per-step clean-up keep the invariants at round-off
    plant = toy_plant()
    resp = simulate(plant, None, toy_x0(), (0.0, 0.5), method=method,
                    max_step=1e-3, rtol=1e-8)
    assert resp.stats["nsteps"] >= 500
    d = _drift(plant.space, resp.states.T)
    assert max(d.values()) <= 1e-12, d


@pytest.mark.slow
def test_adaptive_invariants_1e5_steps():
    # requirement: invariants <= 1e-12 after 1e5 steps (rkmk45, 6 stages)
    plant = toy_plant()
    resp = simulate(plant, None, toy_x0(), (0.0, 100.0), method="rkmk45",
                    max_step=1e-3, rtol=1e-6, save_every=1000)
    assert resp.stats["nsteps"] >= 100_000
    d = _drift(plant.space, resp.states.T)
    assert max(d.values()) <= 1e-12, d


@pytest.mark.parametrize("method", list(ADAPTIVE_ORDERS))
def test_adaptive_free_rigid_body_closed_form(method):
    # as test_free_rigid_body_closed_form, at rtol 1e-10 (dense output)
    J = np.diag([1.0, 1.0, 2.5])
    plant = rigid_body(J)
    W0 = np.array([0.4, -0.3, 1.2])
    x0 = np.concatenate([np.eye(3).ravel(), W0])
    te = np.linspace(0.0, 5.0, 101)
    resp = simulate(plant, None, x0, (0.0, 5.0), method=method, rtol=1e-10,
                    atol=1e-12, t_eval=te)
    lam = (J[2, 2] - J[0, 0]) / J[0, 0] * W0[2]
    c, s = np.cos(lam * te), np.sin(lam * te)
    W = resp.states[9:12]
    np.testing.assert_allclose(W[0], c * W0[0] - s * W0[1], atol=1e-8)
    np.testing.assert_allclose(W[1], s * W0[0] + c * W0[1], atol=1e-8)
    np.testing.assert_allclose(W[2], W0[2], atol=1e-12)
    R = resp.states[:9].T.reshape(-1, 3, 3)
    L = (R @ (W.T @ J)[..., None])[..., 0]
    np.testing.assert_allclose(L, np.broadcast_to(J @ W0, L.shape), atol=1e-8)


@pytest.mark.parametrize("method", list(ADAPTIVE_ORDERS))
def test_adaptive_gain_law_agrees_with_input_output_response(method):
    # time-varying gain law on SO(3): same loop as test_agrees_with_..., the
    # adaptive run at rtol 1e-9 against python-control at rtol 1e-10
    plant, ref, lqr, respond = _python_control_body_loop()
    te = np.linspace(0.0, 1.0, 11)
    resp = simulate(plant, lqr, body_x0(), method=method, rtol=1e-9, t_eval=te)
    np.testing.assert_allclose(respond(te).states, resp.states, atol=1e-7)
    # the inputs reported at the dense-output times are the law's
    u = ref.input(te) - np.einsum("tij,tj->ti", lqr.K(te),
                                  plant.space.error(resp.states.T, ref.state(te)))
    np.testing.assert_allclose(resp.inputs, u.T, atol=1e-12)


def test_adaptive_batch():
    # one step size for the batch: each member accurate against its own
    # reference solution, and a batch of copies equals the single run
    plant = toy_plant()
    X0 = np.stack([toy_x0(k) for k in range(3)])
    te = np.linspace(0.0, 1.0, 11)
    rb = simulate(plant, toy_ctrl, X0, (0.0, 1.0), method="rkmk853", rtol=1e-9,
                  t_eval=te)
    assert rb.states.shape == (24, 3, 11) and rb.ntraces == 3
    for k in range(3):
        sol = solve_ivp(_embedded_rhs(plant, toy_ctrl), (0, 1.0), X0[k],
                        method="DOP853", rtol=1e-13, atol=1e-14, t_eval=te)
        assert np.abs(rb.states[:, k] - sol.y).max() < 1e-7
    r1 = simulate(plant, toy_ctrl, X0[1], (0.0, 1.0), method="rkmk853", rtol=1e-9,
                  t_eval=te)
    rc = simulate(plant, toy_ctrl, np.stack([X0[1]] * 2), (0.0, 1.0),
                  method="rkmk853", rtol=1e-9, t_eval=te)
    assert rc.stats["nsteps"] == r1.stats["nsteps"]
    # numpy kernels (batch) vs float kernels (single run): round-off
    np.testing.assert_allclose(rc.states[:, 0], r1.states, atol=1e-12)
    np.testing.assert_allclose(rc.states[:, 1], r1.states, atol=1e-12)


@pytest.mark.parametrize("method", list(ADAPTIVE_ORDERS))
def test_adaptive_zero_order_hold(method):
    # ẍ = u with u held over Ts: the exact sampled solution is a quadratic
    # per interval, integrated exactly (order >= 5); the integrator stops at
    # every sample instant
    space = ProductSpace([Euclidean("x", dim=1)])
    plant = ManifoldSystem(space, lambda t, x, u, p: u, inputs=1, vectorized=True)
    Ts, k, c = 0.1, 4.0, 1.5

    def ctrl(t, x):
        return -k * x[..., :1] - c * x[..., 1:2]

    te = np.arange(21) * Ts
    resp = simulate(plant, ctrl, [1.0, 0.0], (0.0, 2.0), method=method,
                    sample_time=Ts, t_eval=te)
    x, v = 1.0, 0.0
    xs, us = [x], []
    for _ in range(20):
        u = -k * x - c * v
        us.append(u)
        x, v = x + Ts * v + Ts**2 / 2 * u, v + Ts * u
        xs.append(x)
    np.testing.assert_allclose(resp.states[0], xs, atol=1e-13)
    np.testing.assert_allclose(resp.inputs[0, :20], us, atol=1e-13)
    # every sample instant is a step end: at least one step per interval
    assert resp.stats["nsteps"] >= 20
    # dense output inside an interval reports the held input
    mid = simulate(plant, ctrl, [1.0, 0.0], (0.0, 2.0), method=method,
                   sample_time=Ts, t_eval=te[:-1] + 0.05)
    np.testing.assert_allclose(mid.inputs[0], us, atol=1e-13)


@pytest.mark.parametrize("method", list(ADAPTIVE_ORDERS))
def test_adaptive_divergence_absurd_gain(method):
    ref = body_reference(T=10.0)
    # positive feedback (u = u_d - K s)
    absurd = GainController(-1e3 * np.hstack([np.eye(3), np.eye(3)]), ref)
    resp = simulate(rigid_body(), absurd, body_x0(), method=method, max_error=1e4)
    assert resp.diverged is True
    assert 0 < resp.diverged_time < 10
    assert "max_error" in resp.diverged_cause
    assert f"{resp.diverged_time:.6g}" in resp.diverged_cause
    assert resp.time[-1] == pytest.approx(resp.diverged_time)
    for arr in (resp.states, resp.inputs, resp.s, *resp.metrics.values()):
        assert np.isfinite(arr).all()


def test_adaptive_finite_time_blow_up_and_max_steps():
    space = ProductSpace([Euclidean("x", dim=1)])
    plant = ManifoldSystem(space, lambda t, x, u, p: x[..., :1] ** 5 * 1e3,
                           inputs=1, vectorized=True)
    resp = simulate(plant, None, [2.0, 0.0], (0.0, 5.0), method="rkmk853",
                    max_error=np.inf)
    assert resp.diverged
    # the step size collapses at the singularity (or the state overflows)
    assert ("step size" in resp.diverged_cause
            or "non-finite" in resp.diverged_cause), resp.diverged_cause
    assert np.isfinite(resp.states).all()
    assert resp.time[-1] <= resp.diverged_time
    # a stiff stable loop with a small max_steps: reported, not a hang
    stiff = ManifoldSystem(space, lambda t, x, u, p: -1e6 * x[..., :1]
                           - 2e3 * x[..., 1:2], inputs=1, vectorized=True)
    resp = simulate(stiff, None, [1.0, 0.0], (0.0, 1.0), method="rkmk45",
                    max_steps=200)
    assert resp.diverged and "max_steps = 200" in resp.diverged_cause
    assert np.isfinite(resp.states).all() and resp.time[-1] < 1.0


def test_adaptive_divergence_in_batch_keeps_other_members():
    ref = body_reference(T=10.0)
    lqr = GainController(K_BODY, ref)
    X0 = np.stack([body_x0(), body_x0()])
    X0[1, 9:] = [1e4, 0, 0]  # starts above max_error
    resp = simulate(rigid_body(), lqr, X0, method="rkmk853", max_error=1e3,
                    t_eval=np.linspace(0.0, 10.0, 11))
    assert resp.diverged.tolist() == [False, True]
    assert resp.diverged_time[1] == 0.0 and "member 1" in resp.diverged_cause[1]
    assert np.isfinite(resp.states[:, 0]).all()
    assert np.isnan(resp.states[:, 1, 1:]).all()
    assert resp.metric_norm("psi_R")[0, -1] < 1e-3


def test_adaptive_outputs_and_arguments():
    plant = rigid_body()
    ref = body_reference(T=2.0)
    lqr = GainController(K_BODY, ref)
    r = simulate(plant, lqr, body_x0(), method="rkmk853")
    # without t_eval: every accepted step, from t0 to t1
    assert r.time[0] == 0.0 and r.time[-1] == 2.0
    assert len(r.time) == r.stats["nsteps"] + 1 and np.all(np.diff(r.time) > 0)
    assert r.method == "rkmk853" and "rkmk853" in str(r)
    assert r.stats["nfev"] >= 12 * r.stats["nsteps"]
    r2 = simulate(plant, lqr, body_x0(), method="rkmk853", save_every=3)
    assert len(r2.time) == r.stats["nsteps"] // 3 + 1 + (r.stats["nsteps"] % 3 > 0)
    # t_eval not starting at t0: no initial sample
    r3 = simulate(plant, lqr, body_x0(), method="rkmk853", t_eval=[0.5, 1.0])
    np.testing.assert_array_equal(r3.time, [0.5, 1.0])
    x0 = body_x0()
    bad = [dict(rtol=0.0), dict(rtol=1e-16), dict(atol=-1.0), dict(max_step=0.0),
           dict(max_steps=0), dict(t_eval=[1.0, 0.5]), dict(t_eval=[0.0, 3.0]),
           dict(t_eval=[]), dict(reference_dt=0.0)]
    for kw in bad:
        with pytest.raises(ValueError):
            simulate(plant, lqr, x0, method="rkmk853", **kw)
    with pytest.raises(ValueError, match="t_eval"):
        simulate(plant, lqr, x0, dt=0.01, t_eval=[0.0, 1.0])
    # a duck-typed reference cannot be tabulated
    with pytest.raises(TypeError, match="resample"):
        simulate(plant, lqr, x0, method="rkmk853", reference_dt=0.05)


def test_reference_dt_tabulates_a_reference():
    # a spline copy of a smooth Reference (every 0.05 s, degree 7): the run
    # matches the exact-reference run to the interpolation error (~1e-11
    # here); the response is still measured against the original reference
    from ltvgeo import Reference

    body = body_reference(T=2.0)
    ref = Reference(body.state, body.input, (0.0, 2.0))
    lqr = GainController(K_BODY, ref, time_varying=True)
    te = np.linspace(0.0, 2.0, 11)
    exact = simulate(rigid_body(), lqr, body_x0(), method="rkmk853", rtol=1e-10,
                     t_eval=te)
    tab = simulate(rigid_body(), lqr, body_x0(), method="rkmk853", rtol=1e-10,
                   t_eval=te, reference_dt=0.05)
    np.testing.assert_allclose(tab.states, exact.states, atol=1e-8)
    assert tab.reference.source is ref
    np.testing.assert_array_equal(tab.x_d, ref.state(te).T)
    # fixed-step methods accept it too
    fx = simulate(rigid_body(), lqr, body_x0(), dt=0.01, reference_dt=0.05)
    fe = simulate(rigid_body(), lqr, body_x0(), dt=0.01)
    np.testing.assert_allclose(fx.states, fe.states, atol=1e-8)


@pytest.mark.parametrize("convention", ["consistent", "paper", "geodesic"])
def test_adaptive_single_run_equals_batch(convention):
    # a gain law on R³ × S² × SO(3): the single run evaluates the kernels on
    # floats, a batch of two copies on arrays; same formulas, so the same
    # steps and states up to round-off
    plant = toy_plant()
    xd = toy_x0(5)
    ref = FnReference(lambda t: np.broadcast_to(xd, np.shape(t) + (24,)).copy(),
                      lambda t: np.zeros(np.shape(t) + (9,)), (0.0, 1.0))
    K = 0.5 * np.random.default_rng(0).uniform(0.5, 1.5, size=(9, 18))
    lqr = GainController(K, ref, time_varying=True)
    te = np.linspace(0.0, 1.0, 6)
    kw = dict(method="rkmk853", rtol=1e-9, t_eval=te, convention=convention)
    r1 = simulate(plant, lqr, toy_x0(1), (0.0, 1.0), **kw)
    r2 = simulate(plant, lqr, np.stack([toy_x0(1)] * 2), (0.0, 1.0), **kw)
    assert r1.stats["nsteps"] == r2.stats["nsteps"]
    np.testing.assert_allclose(r2.states[:, 0], r1.states, atol=1e-11)
    np.testing.assert_allclose(r2.inputs[:, 1], r1.inputs, atol=1e-11)
