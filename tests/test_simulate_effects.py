"""Tests of simulate's real-plant effects, argument faults and conventions.

Input limits, matched disturbances, measurement noise (design.md §4, issue
16 §3), parameter checks and the fault cases of issue 13, python-control's
time vectors (issue 19 §3), batch members, and the reusable
:class:`~ltvgeo.ManifoldIntegrator`.
"""

import numpy as np
import pytest

from ltvgeo import (
    S2,
    SO3,
    Euclidean,
    ManifoldIntegrator,
    ManifoldSystem,
    Pendulum3D,
    ProductSpace,
    SphericalPendulum,
    so3_exp,
)
from ltvgeo.simulate import simulate

from .test_simulate import (
    K_BODY,
    GainController,
    body_reference,
    body_x0,
    rigid_body,
    toy_ctrl,
    toy_plant,
    toy_x0,
)

ROUND = 1e3 * np.finfo(float).eps


def double_integrator():
    space = ProductSpace([Euclidean("x", dim=1)])
    return ManifoldSystem(space, lambda t, x, u, p: u, inputs=1, vectorized=True)


def pd(k=4.0, c=3.0):
    def ctrl(t, x):
        return -k * x[..., :1] - c * x[..., 1:2]
    return ctrl


# ----------------------------------------------------------------------------
# input limits
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["rkmk4", "rkmk45"])
def test_input_limits_are_never_exceeded(method):
    ref = body_reference(T=2.0)
    lqr = GainController(K_BODY, ref)
    tp = np.linspace(0.0, 2.0, 21)
    free = simulate(rigid_body(), lqr, body_x0(), tp, method=method, dt=0.01)
    lo, hi = -0.5, np.array([0.5, 0.5, np.inf])
    lim = simulate(rigid_body(), lqr, body_x0(), tp, method=method, dt=0.01,
                   input_limits=(lo, hi))
    # the free loop asks for more: the limits act ...
    assert np.abs(free.inputs[:2]).max() > 1.0
    # ... and the applied (recorded) inputs never leave them
    assert lim.inputs[:2].min() >= lo and lim.inputs[:2].max() <= 0.5
    assert np.abs(lim.states - free.states).max() > 1e-2
    # a callable projection: onto the ball ‖u‖ <= 0.4 (single and batch)
    def ball(u):
        n = np.linalg.norm(u, axis=-1, keepdims=True)
        return u * np.minimum(1.0, 0.4 / np.maximum(n, 1e-300))

    X0 = np.stack([body_x0(), ref.state(0.0)])
    for x0 in (X0[0], X0):
        r = simulate(rigid_body(), lqr, x0, method=method, dt=0.02, input_limits=ball)
        assert np.linalg.norm(r.inputs, axis=0).max() <= 0.4 * (1 + ROUND)


def test_input_limit_arguments_are_checked():
    ref = body_reference(T=1.0)
    lqr = GainController(K_BODY, ref)
    with pytest.raises(ValueError, match="lo <= hi"):
        simulate(rigid_body(), lqr, body_x0(), input_limits=(1.0, -1.0))
    with pytest.raises(TypeError, match="input_limits"):
        simulate(rigid_body(), lqr, body_x0(), input_limits=3.0)
    with pytest.raises(ValueError, match="input_limits"):
        simulate(rigid_body(), lqr, body_x0(), input_limits=(np.zeros(2), 1.0))


# ----------------------------------------------------------------------------
# disturbances
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["rkmk4", "rkmk853"])
def test_constant_disturbance_gives_the_steady_error(method):
    # ẍ = u + d with u = −k x − c v: the steady state is x = d/k, v = 0, and
    # the recorded (controller's) input there is −d. Over 15 s the slowest
    # mode (rate 1 1/s) has decayed to e^-15 ~ 3e-7 of the offset.
    k, d = 4.0, 0.8
    r = simulate(double_integrator(), pd(k, 5.0), [0.0, 0.0], (0.0, 15.0),
                 method=method, dt=0.03, disturbance=lambda t, x: d)
    assert r.states[0, -1] == pytest.approx(d / k, abs=1e-6)
    assert r.states[1, -1] == pytest.approx(0.0, abs=1e-6)
    assert r.inputs[0, -1] == pytest.approx(-d, abs=1e-5)
    # a state-dependent (batched) disturbance: a spring −2 x adds to k
    rs = simulate(double_integrator(), pd(k, 5.0), np.array([[1.0, 0.0]] * 2),
                  (0.0, 15.0), dt=0.03, disturbance=lambda t, x: -2.0 * x[..., :1] + d)
    np.testing.assert_allclose(rs.states[0, :, -1], d / (k + 2.0), atol=1e-6)
    with pytest.raises(TypeError, match="disturbance"):
        simulate(double_integrator(), pd(), [0.0, 0.0], (0.0, 1.0), disturbance=1.0)


# ----------------------------------------------------------------------------
# measurement noise
# ----------------------------------------------------------------------------
def _recording(controller, seen):
    def ctrl(t, x):
        seen.append(np.array(x))
        return controller(t, x)
    return ctrl


def test_measurement_noise_is_seeded_held_and_on_the_manifold():
    plant = toy_plant()
    x0 = toy_x0(2)
    kw = dict(t_span=(0.0, 0.5), dt=0.01, measurement_noise=0.05)
    seen = []
    a = simulate(plant, _recording(toy_ctrl, seen), x0, seed=7, **kw)
    b = simulate(plant, toy_ctrl, x0, seed=7, **kw)
    c = simulate(plant, toy_ctrl, x0, seed=8, **kw)
    clean = simulate(plant, toy_ctrl, x0, **{k: v for k, v in kw.items()
                                             if k != "measurement_noise"})
    np.testing.assert_array_equal(a.states, b.states)  # same seed: same run
    assert np.abs(a.states - c.states).max() > 1e-4
    assert np.abs(a.states - clean.states).max() > 1e-4
    # what the controller saw is on the manifold, and off the true state by
    # a tangent vector of the given size (the first of the 4 evaluations of
    # each step is at the step's start)
    seen = np.array(seen)
    plant.space.validate(seen, "seen", tol=1e-12)
    n = plant.space.error(seen[0::4], a.states.T, convention="geodesic")
    # 51 x 18 draws of N(0, 0.05²) (ξ's component along q is not seen):
    # the standard deviation within 15 %
    assert n.std() == pytest.approx(0.05, rel=0.15)


def test_measurement_noise_is_held_over_a_step():
    # a state at rest: all stages of a step see the same noisy state, the
    # next step another
    plant = ManifoldSystem(ProductSpace([S2("q")]),
                           lambda t, x, u, p: np.zeros(np.shape(x)[:-1] + (3,)),
                           inputs=1, vectorized=True)
    seen = []
    simulate(plant, _recording(lambda t, x: np.zeros(np.shape(x)[:-1] + (1,)), seen),
             [0.0, 0.0, 1.0, 0.0, 0.0, 0.0], (0.0, 0.05), dt=0.01,
             measurement_noise=0.1, seed=0)
    seen = np.array(seen)[:-1].reshape(5, 4, 6)
    assert np.ptp(seen, axis=1).max() == 0.0
    assert np.abs(np.diff(seen[:, 0], axis=0)).min() > 0.0


def test_measurement_noise_with_a_gain_law_and_zoh():
    ref = body_reference(T=2.0)
    lqr = GainController(K_BODY, ref)
    kw = dict(dt=0.01, sample_time=0.05, measurement_noise=[0.01] * 3 + [0.02] * 3)
    a = simulate(rigid_body(), lqr, body_x0(), seed=3, **kw)
    b = simulate(rigid_body(), lqr, body_x0(), seed=3, **kw)
    np.testing.assert_array_equal(a.inputs, b.inputs)
    # the held input changes only at sample instants
    for j in range(0, 200, 5):
        assert np.ptp(a.inputs[:, j:j + 5], axis=1).max() == 0.0
    ad = simulate(rigid_body(), lqr, body_x0(), method="rkmk45", seed=3,
                  **{k: v for k, v in kw.items() if k != "dt"})
    clean = simulate(rigid_body(), lqr, body_x0(), method="rkmk45", sample_time=0.05)
    # small noise, small effect on the attitude error (Ψ_R(2) ≈ 0.41)
    dpsi = ad.metric_norm("psi_R")[-1] - clean.metric_norm("psi_R")[-1]
    assert 0 < abs(dpsi) < 0.05
    with pytest.raises(ValueError, match="sample_time"):
        simulate(rigid_body(), lqr, body_x0(), method="rkmk45",
                 measurement_noise=0.01)
    with pytest.raises(ValueError, match="measurement_noise"):
        simulate(rigid_body(), lqr, body_x0(), measurement_noise=[0.1, 0.2])
    with pytest.raises(ValueError, match="measurement_noise"):
        simulate(rigid_body(), lqr, body_x0(), measurement_noise=-0.1)


# ----------------------------------------------------------------------------
# faults (issue 13)
# ----------------------------------------------------------------------------
def test_params_are_checked_like_the_constructor():
    sp = SphericalPendulum()
    x0 = np.r_[0.0, 0.0, -1.0, 0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match=r"params\['m'\] must be a finite positive"):
        simulate(sp, None, x0, (0.0, 0.1), params={"m": -1})
    with pytest.raises(TypeError, match=r"params\['m'\] must be a real number"):
        simulate(sp, None, x0, (0.0, 0.1), params={"m": "abc"})
    with pytest.raises(ValueError, match="unknown parameter 'mass'"):
        simulate(sp, None, x0, (0.0, 0.1), params={"mass": 2.0})
    with pytest.raises(TypeError, match="params must be a dict"):
        simulate(sp, None, x0, (0.0, 0.1), params=[("m", 1.0)])
    heavy = simulate(sp, None, x0, (0.0, 0.1), params={"m": np.float32(2)})
    assert not heavy.diverged


def test_step_longer_than_the_horizon_is_refused():
    with pytest.raises(ValueError, match="dt = 100 is longer than the horizon"):
        simulate(double_integrator(), pd(), [1.0, 0.0], (0.0, 5.0), dt=100.0)
    with pytest.raises(ValueError, match="horizon"):
        simulate(double_integrator(), pd(), [1.0, 0.0], (0.0, 5.0), dt=100.0,
                 method="rkmk45")
    r = simulate(double_integrator(), pd(), [1.0, 0.0], (0.0, 5.0), dt=5.0)
    assert r.nsteps == 1  # a step of exactly the horizon is allowed


def test_argument_messages_name_the_argument():
    body, x0 = rigid_body(), body_x0()
    with pytest.raises(ValueError, match=r"x0_tol must lie in \(0, inf\), got -1"):
        simulate(body, None, x0, (0.0, 0.1), x0_tol=-1)
    with pytest.raises(ValueError, match=r"method must be one of .* got 'bogus'"):
        simulate(body, None, x0, (0.0, 0.1), method="bogus")
    with pytest.raises(TypeError, match="progress must be True or False"):
        simulate(body, None, x0, (0.0, 0.1), progress="yes")
    with pytest.raises(ValueError, match="seed"):
        simulate(body, None, x0, (0.0, 0.1), measurement_noise=0.1, seed=-3)


@pytest.mark.parametrize("method", ["rkmk4", "rk4", "rkmk45", "rkmk853"])
def test_overflowing_accelerations_are_divergence(method):
    # accelerations that overflow to inf: reported as divergence with the
    # time, for every method (no "math domain error" from the float kernels)
    space = ProductSpace([SO3("R")])

    def acc(t, x, u, p):
        return 1e308 * np.exp(50.0 * t) * np.ones(np.shape(x)[:-1] + (3,))

    plant = ManifoldSystem(space, acc, inputs=3, vectorized=True)
    x0 = np.r_[np.eye(3).ravel(), 0.0, 0.0, 0.0]
    r = simulate(plant, None, x0, (0.0, 1.0), method=method, dt=0.01,
                 max_error=np.inf)
    assert r.diverged and r.outcome() == "diverged"
    assert "non-finite" in r.diverged_cause or "step size" in r.diverged_cause
    assert np.isfinite(r.states).all()


def test_plant_controller_reference_mismatch_names_both_sides():
    # a Pendulum3D (12 states) with a spherical pendulum's controller
    sp = SphericalPendulum()
    sp_ref = body_reference()  # 12 states ...
    x6 = np.r_[0.0, 0.0, -1.0, 0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match=r"states of shape \(12,\) but plant "
                       r"'spherical_pendulum' has 6 states \(q\[0\]"):
        simulate(sp, None, x6, (0.0, 0.1), reference=sp_ref)
    six_ref = type(sp_ref)(lambda t: np.broadcast_to(x6, np.shape(t) + (6,)).copy(),
                           lambda t: np.zeros(np.shape(t) + (3,)), (0.0, 1.0))
    six = GainController(np.zeros((3, 6)), six_ref)
    with pytest.raises(ValueError, match=r"controller's reference has states of "
                       r"shape \(6,\) but plant 'pendulum3d' has 12"):
        simulate(Pendulum3D(), six, np.r_[np.eye(3).ravel(), 0, 0, 0])
    with pytest.raises(ValueError, match=r"controller's reference has states of "
                       r"shape \(6,\)"):  # ... also when measured against another
        simulate(Pendulum3D(), six, np.r_[np.eye(3).ravel(), 0, 0, 0], (0.0, 1.0),
                 reference=body_reference())
    # same sizes, other system: the gains' error labels give it away
    lqr = GainController(K_BODY, body_reference())
    lqr.state_labels = ProductSpace([S2("q")]).error_labels
    with pytest.raises(ValueError, match=r"gains are for error states \(xi\[0\].*"
                       r"but plant 'body' has error states \(eta\[0\]"):
        simulate(rigid_body(), lqr, body_x0())
    lqr.state_labels = [f"s[{i}]" for i in range(6)]  # generic labels: accepted
    assert not simulate(rigid_body(), lqr, body_x0(), (0.0, 0.1)).diverged


# ----------------------------------------------------------------------------
# python-control conventions (issue 19)
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["rkmk4", "rkmk853"])
def test_python_control_time_vector(method):
    ref = body_reference(T=1.0)
    lqr = GainController(K_BODY, ref)
    tp = np.linspace(0.0, 1.0, 101)
    r = simulate(rigid_body(), lqr, body_x0(), tp, method=method,
                 **({"dt": 0.01} if method == "rkmk4" else {}))
    np.testing.assert_array_equal(r.time, tp)  # exactly those times
    spanned = simulate(rigid_body(), lqr, body_x0(), (0.0, 1.0), method=method,
                       **({"dt": 0.01} if method == "rkmk4" else {"t_eval": tp}))
    # the same integration (fixed steps 0.01 end at every sample) or the same
    # dense output: round-off
    np.testing.assert_allclose(r.states, spanned.states, atol=1e-12)
    # dt stays the integrator step: 4 steps per sample interval
    fine = simulate(rigid_body(), lqr, body_x0(), tp, dt=0.0026)
    assert fine.nsteps == 4 * 100 and len(fine.time) == 101
    with pytest.raises(ValueError, match="strictly increasing"):
        simulate(rigid_body(), lqr, body_x0(), tp[::-1])
    with pytest.raises(ValueError, match="not both"):
        simulate(rigid_body(), lqr, body_x0(), tp, method="rkmk45", t_eval=tp)


def test_member_of_a_batch_and_float_final_errors():
    ref = body_reference(T=2.0)
    lqr = GainController(K_BODY, ref)
    X0 = np.stack([body_x0(), ref.state(0.0)])
    rb = simulate(rigid_body(), lqr, X0, dt=0.02)
    r1 = simulate(rigid_body(), lqr, X0[1], dt=0.02)
    m = rb.member(1)
    assert not m.batch and m.states.shape == r1.states.shape
    # float kernels (single run) and array kernels (batch): round-off
    np.testing.assert_allclose(m.states, r1.states, atol=1e-12)
    np.testing.assert_allclose(m.s, r1.s, atol=1e-12)
    assert m.outcome() == r1.outcome() and m.reference.source is ref
    fe = r1.final_errors()
    assert all(type(v) is float for v in fe.values())
    assert rb.final_errors()["psi_R"].shape == (2,)
    assert rb.member(-1).final_errors()["psi_R"] == pytest.approx(fe["psi_R"],
                                                                  abs=1e-12)
    with pytest.raises(ValueError, match="batch"):
        r1.member(0)
    with pytest.raises(ValueError, match="b must be"):
        rb.member(2)


def test_geodesic_convention_is_the_gain_law_on_the_log():
    ref = body_reference(T=1.0)
    lqr = GainController(K_BODY, ref, time_varying=True)
    space = rigid_body().space

    def u(t, x):
        return ref.input(t) - lqr.K(t) @ space.error(x, ref.state(t),
                                                     convention="geodesic")

    a = simulate(rigid_body(), lqr, body_x0(), dt=0.01, convention="geodesic")
    b = simulate(rigid_body(), u, body_x0(), reference=ref, dt=0.01,
                 convention="geodesic")
    np.testing.assert_allclose(a.states, b.states, atol=1e-12)
    assert a.convention == "geodesic"


# ----------------------------------------------------------------------------
# the reusable integrator
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["rkmk4", "rk4", "rkmk45", "rkmk853"])
def test_manifold_integrator_steps_like_simulate(method):
    plant = toy_plant()
    integ = ManifoldIntegrator(plant, method)
    X0 = np.stack([toy_x0(k) for k in range(3)])
    u = np.tile(np.linspace(-1, 1, 9), (3, 1))
    X1 = integ.propagate(0.0, 0.2, X0, u, dt=0.01)
    assert X1.shape == (3, 24)
    plant.space.validate(X1, tol=1e-12)
    x1 = integ.propagate(0.0, 0.2, X0[2], u[2], dt=0.01)
    np.testing.assert_allclose(x1, X1[2], atol=1e-12)  # single == batch
    # the same as simulate with the constant input (fixed steps 0.01)
    if method in ("rkmk4", "rk4"):
        r = simulate(plant, lambda t, x: u[2], X0[2], (0.0, 0.2), dt=0.01,
                     method=method)
        np.testing.assert_allclose(r.states[:, -1], x1, atol=1e-12)
    # and it converges to the exact flow: 4th order or better
    fine = integ.propagate(0, 0.2, X0[0], u[0], dt=0.005)
    e1 = np.abs(integ.propagate(0, 0.2, X0[0], u[0], dt=0.02) - fine).max()
    e2 = np.abs(integ.propagate(0, 0.2, X0[0], u[0], dt=0.01) - fine).max()
    assert e2 <= max(e1 / 10, 1e-14)  # (rkmk853: both at round-off)
    with pytest.raises(ValueError, match="method"):
        ManifoldIntegrator(plant, "euler")
    with pytest.raises(TypeError, match="plant"):
        ManifoldIntegrator("plant")


def test_manifold_integrator_on_a_rigid_rotation():
    # constant body rate: R(t) = exp(t Ω̂) exactly, whatever the step
    body = rigid_body(np.eye(3))
    integ = ManifoldIntegrator(body)
    x0 = np.r_[np.eye(3).ravel(), 0.3, -0.2, 0.9]
    x1 = integ.step(0.0, x0, np.zeros(3), 0.7)
    np.testing.assert_allclose(x1[:9].reshape(3, 3), so3_exp(0.7 * x0[9:]),
                               atol=ROUND)
