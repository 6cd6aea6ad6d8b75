"""Tests of references from sampled data and of references as I/O systems."""

import warnings

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.integrate import solve_ivp

from ltvgeo import Pendulum3D, QuadrotorLoad, Reference, SphericalPendulum, so3_exp
from ltvgeo.spaces import SO3, Euclidean, ProductSpace

from .test_reference import paper_tension, tumbling_attitude

# Acceptance levels of issue 4: reproduce the simulated trajectory to 1e-6
# and stay on the manifold to 1e-12 (the interpolants are on the manifold by
# construction, so the measured error is round-off, ~1e-15).
REPRODUCE_TOL = 1e-6
MANIFOLD_TOL = 1e-12


def _inputs(plant):
    if isinstance(plant, Pendulum3D):
        return lambda t: np.array([0.1 * np.sin(t), 0.2 * np.cos(2 * t), 0.05 + 0 * t])
    if isinstance(plant, SphericalPendulum):
        return lambda t: np.array([np.sin(t), 0.5 * np.cos(t), 9.81 + np.sin(2 * t)])
    return lambda t: np.array([0.587 * 9.81 + 0.1 * np.sin(t), 1e-3 * np.sin(t),
                               1e-3 * np.cos(t), 0 * t])


def _x0(plant):
    if isinstance(plant, Pendulum3D):
        # a fast tumble: the quaternions change sign along the way
        return np.r_[np.eye(3).ravel(), 2.0, -1.0, 3.0]
    if isinstance(plant, SphericalPendulum):
        q = np.array([0.6, 0.0, -0.8])
        return np.r_[q, np.cross(q, [0.3, 1.0, -0.2])]
    q = np.array([0.0, 0.0, -1.0])
    return np.r_[0, 0, 0, 0.1, 0, 0, q, 0.3, 0.1, 0, np.eye(3).ravel(), 0.1, 0.2, 0.3]


def _simulate(plant, T=2.0):
    u_fn = _inputs(plant)
    sol = solve_ivp(lambda t, x: plant.vector_field(t, x, u_fn(t)), (0, T),
                    _x0(plant), method="DOP853", rtol=1e-13, atol=1e-13,
                    dense_output=True)
    assert sol.success
    return sol, u_fn


def _manifold_error(space, x):
    err = 0.0
    for c, o in zip(space.components, space._offsets):
        xc = x[:, o["x"]]
        if c.kind == "so3":
            R = xc[:, :9].reshape(-1, 3, 3)
            err = max(err, np.abs(R.transpose(0, 2, 1) @ R - np.eye(3)).max(),
                      np.abs(np.linalg.det(R) - 1).max())
        elif c.kind == "s2":
            err = max(err, np.abs(np.linalg.norm(xc[:, :3], axis=1) - 1).max(),
                      np.abs(np.sum(xc[:, :3] * xc[:, 3:], axis=1)).max())
    return err


@pytest.mark.parametrize("plant", [Pendulum3D(), SphericalPendulum(), QuadrotorLoad()],
                         ids=["pendulum3d", "spherical", "quadload"])
@pytest.mark.parametrize("h", [1e-3, 1e-2])
def test_from_response_reproduces_simulation(plant, h):
    T = 2.0
    sol, u_fn = _simulate(plant, T)
    ts = np.linspace(0.0, T, round(T / h) + 1)
    X, U = sol.sol(ts).T, u_fn(ts).T
    ref = Reference.from_response((ts, X, U), plant=plant)
    te = np.linspace(0.0, T, 1237)  # mostly between the samples
    x = ref.state(te)
    assert np.abs(x - sol.sol(te).T).max() <= REPRODUCE_TOL
    assert np.abs(ref.input(te) - u_fn(te).T).max() <= REPRODUCE_TOL
    assert _manifold_error(plant.space, x) <= MANIFOLD_TOL
    # the data satisfy the dynamics, so must the spline (measured <= 9e-9)
    assert ref.fit_residual is not None and ref.fit_residual <= 1e-7
    assert ref.state_labels == plant.state_labels
    assert ref.t_span == (0.0, T)


def test_from_time_response_data_and_derivatives():
    # samples of an exact (flat) reference: the spline's derivatives must
    # agree with the exact ones to interpolation error (h = 0.01, degree 7:
    # ~h^6 |x^(8)| for order 1-2)
    sp = SphericalPendulum()
    exact = sp.reference(paper_tension, (0.0, 3.0))
    ts = np.linspace(0.0, 3.0, 301)
    resp = control.TimeResponseData(ts, exact.state(ts).T, states=exact.state(ts).T,
                                    inputs=exact.input(ts).T,
                                    state_labels=sp.state_labels,
                                    input_labels=sp.input_labels)
    ref = Reference.from_response(resp, plant=sp)
    assert ref.input_labels == sp.input_labels
    tt = np.linspace(0.2, 2.8, 57)
    xa, ua = exact.derivatives(tt, 3)
    xb, ub = ref.derivatives(tt, 3)
    for k, tol in [(0, 1e-10), (1, 1e-8), (2, 1e-7), (3, 1e-5)]:
        assert np.abs(xa[:, k] - xb[:, k]).max() <= tol * max(1, np.abs(xa[:, k]).max())
        assert np.abs(ua[:, k] - ub[:, k]).max() <= tol * max(1, np.abs(ua[:, k]).max())
    assert ref.residual(sp, tt, relative=True).max() <= 1e-8


def test_attitude_interpolation_on_the_group():
    # a tumbling attitude sampled every 20 ms, through rotation angles > pi
    p = Pendulum3D()
    exact = p.reference(tumbling_attitude, (0.0, 6.0))
    ts = np.linspace(0.0, 6.0, 301)
    ref = Reference.from_response((ts, exact.state(ts), exact.input(ts)),
                                  space=p.space)
    assert ref.fit_residual is None  # no plant given
    tt = np.linspace(0.0, 6.0, 401)
    x = ref.state(tt)
    assert _manifold_error(p.space, x) <= MANIFOLD_TOL
    assert np.abs(x - exact.state(tt)).max() <= 1e-7
    # the attitude's Taylor coefficients are those of the on-group curve:
    # R' from the hook agrees with a central difference of R(t)
    h = 1e-5
    xc, _ = ref.taylor(np.array([2.345]), 1)
    fd = (ref.state(2.345 + h) - ref.state(2.345 - h)) / (2 * h)
    assert np.abs(xc[0, 1] - fd).max() <= 1e-8  # central difference ~h^2
    # and orders 1-3 agree with the exact (flat) derivatives to interpolation
    # error (h = 0.02, degree 7: measured 3e-14, 3e-12, 1e-10 relative)
    tk = np.linspace(0.5, 5.5, 11)
    xa, _ = exact.derivatives(tk, 3)
    xb, _ = ref.derivatives(tk, 3)
    for k, tol in [(1, 1e-11), (2, 1e-9), (3, 1e-7)]:
        assert np.abs(xa[:, k] - xb[:, k]).max() <= tol * np.abs(xa[:, k]).max()


def test_kinematic_velocities_are_exactly_consistent():
    quad = QuadrotorLoad()
    sol, u_fn = _simulate(quad, 1.0)
    ts = np.linspace(0.0, 1.0, 101)
    ref = Reference.from_response((ts, sol.sol(ts), u_fn(ts)), plant=quad,
                                  velocities="kinematic")
    tt = np.linspace(0.0, 1.0, 77)
    xdot = ref.rate(tt)
    kin = np.concatenate(quad.space.kinematics(ref.state(tt)), axis=-1)
    conf = np.r_[0:3, 6:9, 12:21]
    # configuration rates equal the kinematics of the state to round-off
    assert np.abs(xdot[:, conf] - kin).max() <= 1e-12
    assert np.abs(ref.state(tt) - sol.sol(tt).T).max() <= REPRODUCE_TOL


def test_fit_residual_warns_on_inconsistent_data():
    sp = SphericalPendulum()
    sol, u_fn = _simulate(sp, 1.0)
    ts = np.linspace(0.0, 1.0, 101)
    with pytest.warns(UserWarning, match="residual"):
        ref = Reference.from_response((ts, sol.sol(ts).T, 1.5 * u_fn(ts).T), plant=sp)
    assert ref.fit_residual > 1e-2
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Reference.from_response((ts, sol.sol(ts).T, 1.5 * u_fn(ts).T), plant=sp,
                                warn_residual=None)


def test_from_response_bad_input():
    sp = SphericalPendulum()
    sol, u_fn = _simulate(sp, 1.0)
    ts = np.linspace(0.0, 1.0, 51)
    X, U = sol.sol(ts).T, u_fn(ts).T
    with pytest.raises(TypeError, match="space="):
        Reference.from_response((ts, X, U))
    with pytest.raises(TypeError, match="TimeResponseData"):
        Reference.from_response(X, plant=sp)
    with pytest.raises(ValueError, match="strictly increasing"):
        Reference.from_response((ts[::-1], X, U), plant=sp)
    with pytest.raises(ValueError, match="sampled states"):
        Reference.from_response((ts, X[:, :5], U), plant=sp)
    with pytest.raises(ValueError, match="sampled inputs"):
        Reference.from_response((ts, X, U[:-1]), plant=sp)
    with pytest.raises(ValueError, match="at least 8 samples"):
        Reference.from_response((ts[:5], X[:5], U[:5]), plant=sp)
    with pytest.raises(ValueError, match="degree"):
        Reference.from_response((ts, X, U), plant=sp, degree=2)
    with pytest.raises(ValueError, match="velocities"):
        Reference.from_response((ts, X, U), plant=sp, velocities="spline")
    with pytest.raises(ValueError, match="unit"):
        Reference.from_response((ts, 2 * X, U), plant=sp)
    # not a rotation
    space = ProductSpace([SO3("R")])
    R = np.tile(np.r_[2 * np.eye(3).ravel(), 0, 0, 0], (20, 1))
    with pytest.raises(ValueError, match="rotation"):
        Reference.from_response((np.arange(20.0), R, np.zeros((20, 1))), space=space)
    # attitude samples too sparse (a half turn between samples)
    Rz = [np.r_[np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0],
                          [0, 0, 1]]).ravel(), 0, 0, 0] for a in 2.0 * np.arange(20)]
    with pytest.raises(ValueError, match="more densely"):
        Reference.from_response((np.arange(20.0), np.array(Rz), np.zeros((20, 1))),
                                space=space)
    ref = Reference.from_response((ts, X, U), plant=sp)
    with pytest.raises(ValueError, match="t_span"):
        ref.state(1.5)


def test_euclidean_layout_and_transposed_arrays():
    space = ProductSpace([Euclidean("x", dim=2)])
    ts = np.linspace(0.0, 1.0, 41)
    X = np.stack([np.sin(ts), ts**2, np.cos(ts), 2 * ts])  # (n, N), v = x'
    ref = Reference.from_response((ts, X, np.cos(ts)), space=space, degree=5)
    assert ref.nstates == 4 and ref.ninputs == 1
    assert ref.state_labels == ["x[0]", "x[1]", "v[0]", "v[1]"]
    tt = np.linspace(0, 1, 13)
    # interpolation error of sin with h = 0.025, degree 5 (measured ~1e-11)
    assert np.abs(ref.state(tt)[:, 0] - np.sin(tt)).max() <= 1e-9
    # t^2 is reproduced exactly by a degree-5 spline
    assert np.abs(ref.state(tt)[:, 1] - tt**2).max() <= 1e-13


# ---------------------------------------------------------------- to_iosystem


def test_to_iosystem_outputs_and_names():
    sp = SphericalPendulum()
    ref = sp.reference(paper_tension, (0.0, 2.0))
    gen = ref.to_iosystem("gen")
    assert gen.nstates == 0 and gen.ninputs == 0 and gen.name == "gen"
    assert gen.output_labels == [f"xd[{i}]" for i in range(6)] + \
        [f"ud[{i}]" for i in range(3)]
    T = np.linspace(0.0, 2.0, 11)
    resp = control.input_output_response(gen, T)
    # the generator returns the same evaluation: equal up to a few eps of scale
    eps = np.finfo(float).eps
    xs, us = ref.state(T), ref.input(T)
    assert np.abs(resp.outputs[:6].T - xs).max() <= 4 * eps * max(1.0, np.abs(xs).max())
    assert np.abs(resp.outputs[6:].T - us).max() <= 4 * eps * max(1.0, np.abs(us).max())
    named = ref.to_iosystem(xd_labels="{label}_d", ud_labels=["fx", "fy", "fz"])
    assert named.output_labels[0] == "q[0]_d" and named.output_labels[-1] == "fz"
    with pytest.raises(ValueError, match="3 names"):
        ref.to_iosystem(ud_labels=["a", "b"])
    with pytest.raises(ValueError, match="distinct"):
        ref.to_iosystem(xd_labels="s", ud_labels="t")
    with pytest.raises(ValueError, match="format string"):
        ref.to_iosystem(xd_labels="x{j}")


def test_to_iosystem_with_statefbk_in_interconnect():
    # u = u_d - K (x - x_d) through python-control's state feedback; the
    # generator feeds xd, ud by name. Starting on the reference the plant
    # must follow it (to integration error); a missing connection would
    # leave u = -K x and the pendulum would fall.
    sp = SphericalPendulum()
    ref = sp.reference(paper_tension, (0.0, 2.0))
    K = np.hstack([4 * np.eye(3), 2 * np.eye(3)])
    _, clsys = control.create_statefbk_iosystem(sp, K)
    # the generator of a table of the reference (microseconds per call; the
    # same outputs to 1e-12)
    closed = control.interconnect([ref.tabulate().to_iosystem("gen"), clsys],
                                  inplist=[], outlist=clsys.output_labels)
    assert closed.ninputs == 0
    T = np.linspace(0.0, 2.0, 41)
    resp = control.input_output_response(
        closed, T, 0, ref.state(0.0), solve_ivp_method="DOP853",
        solve_ivp_kwargs=dict(rtol=1e-10, atol=1e-10))
    assert np.abs(resp.states.T - ref.state(T)).max() <= 1e-7
    assert np.abs(resp.outputs[6:].T - ref.input(T)).max() <= 1e-6


def test_to_iosystem_with_plant_labels():
    p = Pendulum3D()
    ref = p.reference(tumbling_attitude, (0.0, 1.0))
    assert ref.state_labels == p.state_labels and ref.input_labels == p.input_labels
    xd = [lab + "_d" for lab in p.state_labels]
    ud = [lab + "_d" for lab in p.input_labels]
    gen = ref.tabulate().to_iosystem(xd_labels="{label}_d", ud_labels="{label}_d")
    assert gen.output_labels == xd + ud
    _, clsys = control.create_statefbk_iosystem(p, np.zeros((3, 12)), xd_labels=xd,
                                                ud_labels=ud)
    closed = control.interconnect([gen, clsys], inplist=[], outlist=clsys.output_labels)
    T = np.linspace(0.0, 1.0, 11)
    resp = control.input_output_response(
        closed, T, 0, ref.state(0.0), solve_ivp_method="DOP853",
        solve_ivp_kwargs=dict(rtol=1e-11, atol=1e-11))
    # zero gain: pure feedforward u_d reproduces the reference
    assert np.abs(resp.states.T - ref.state(T)).max() <= 1e-7


def test_reference_label_checks():
    with pytest.raises(ValueError, match="state_labels must have 2 names"):
        Reference(lambda t: np.array([np.cos(t), np.sin(t)]), lambda t: np.array([t]),
                  (0.0, 1.0), state_labels=["a"])
    with pytest.raises(TypeError, match="input_labels"):
        Reference(lambda t: np.array([np.cos(t)]), lambda t: np.array([t]),
                  (0.0, 1.0), input_labels="u")


# ------------------------------------------------------------------- resample


def test_resample_is_an_accurate_fast_copy():
    quad = QuadrotorLoad()
    ref = quad.reference(lambda t: np.array([np.cos(t), np.sin(t), 0.5 * t]),
                         lambda t: 0.5 * t, (0.0, 4.0), name="helix")
    fast = ref.resample(quad, dt=0.02)
    assert fast.name == "helix" and fast.state_labels == quad.state_labels
    tm = 0.01 + 0.02 * np.arange(200)  # midway between the samples
    # degree-7 interpolation error at h = 0.02 (measured 4e-13)
    assert np.abs(fast.state(tm) - ref.state(tm)).max() <= 1e-10
    assert np.abs(fast.input(tm) - ref.input(tm)).max() <= 1e-10
    assert fast.fit_residual <= 1e-9
    assert _manifold_error(quad.space, fast.state(tm)) <= MANIFOLD_TOL
    same = ref.resample(quad.space, dt=0.02)
    assert same.fit_residual is None
    assert np.abs(same.state(tm) - fast.state(tm)).max() == 0.0
    with pytest.raises(ValueError, match="dt"):
        ref.resample(quad, dt=0.0)


# ----------------------------------------------------------- bad input, misc


def test_callable_with_wrong_shape():
    def state(t):
        return np.zeros(3) if np.ndim(t) == 0 and t < 0.5 else np.zeros(4)

    ref = Reference(state, lambda t: np.zeros(1), (0.0, 1.0))
    with pytest.raises(ValueError, match=r"state\(t\) must return shape \(3,\)"):
        ref.state(np.array([0.2, 0.7]))


def test_generator_outside_span():
    ref = SphericalPendulum().reference(paper_tension, (0.0, 1.0))
    with pytest.raises(ValueError, match="t_span"):
        control.input_output_response(ref.to_iosystem(), np.linspace(0.0, 2.0, 5))


@settings(max_examples=20, deadline=None)
@given(a=arrays(float, 3, elements=st.floats(-3, 3)),
       b=arrays(float, 3, elements=st.floats(-2, 2)))
def test_attitude_spline_property(a, b):
    # random tumbling attitudes R(t) = exp(t a) exp(sin t b), sampled every
    # 20 ms: the spline interpolates the samples, stays on SO(3) and is
    # within interpolation error (|Ω| h <= 0.14 rad: ~1e-10) in between
    def R(t):
        return so3_exp(t[:, None] * a) @ so3_exp(np.sin(t)[:, None] * b)

    ts = np.linspace(0.0, 2.0, 101)
    X = np.hstack([R(ts).reshape(-1, 9), np.zeros((101, 3))])
    ref = Reference.from_response((ts, X, np.zeros((101, 1))),
                                  space=ProductSpace([SO3("R")]))
    assert np.abs(ref.state(ts)[:, :9] - X[:, :9]).max() <= 1e-13
    tm = 0.5 * (ts[1:] + ts[:-1])
    x = ref.state(tm)
    Rm = x[:, :9].reshape(-1, 3, 3)
    assert np.abs(Rm.transpose(0, 2, 1) @ Rm - np.eye(3)).max() <= MANIFOLD_TOL
    assert np.abs(Rm - R(tm)).max() <= 1e-7


def test_layout_inferred_from_response_labels():
    # a TimeResponseData of an ltvgeo plant carries its state labels, from
    # which the layout (R^3 x S^2 x SO(3) for the quadrotor) is inferred
    quad = QuadrotorLoad()
    T = np.linspace(0.0, 0.5, 51)
    U = np.zeros((4, 51))
    U[0] = 0.587 * 9.81
    resp = control.input_output_response(
        quad, T, U, _x0(quad), solve_ivp_method="DOP853",
        solve_ivp_kwargs=dict(rtol=1e-12, atol=1e-12))
    ref = Reference.from_response(resp)
    assert ref.state_labels == quad.state_labels
    assert ref.input_labels == quad.input_labels
    tm = 0.5 * (T[1:] + T[:-1])
    assert _manifold_error(quad.space, ref.state(tm)) <= MANIFOLD_TOL
    # the same fit as with the plant's space
    same = Reference.from_response(resp, quad.space)
    assert np.abs(ref.state(tm) - same.state(tm)).max() == 0.0
    # generic labels: no inference
    generic = control.TimeResponseData(T, resp.x, states=resp.x, inputs=resp.u)
    with pytest.raises(TypeError, match="space="):
        Reference.from_response(generic)


def test_samples_off_the_manifold_hint():
    p = Pendulum3D()
    sol, u_fn = _simulate(p, 1.0)
    ts = np.linspace(0.0, 1.0, 51)
    X = sol.sol(ts).T
    X[:, :9] *= 1 + 1e-5  # R off SO(3) by 1e-5 (a loosely integrated response)
    with pytest.raises(ValueError, match="larger tol="):
        Reference.from_response((ts, X, u_fn(ts)), plant=p)
    ref = Reference.from_response((ts, X, u_fn(ts)), plant=p, tol=1e-4,
                                  warn_residual=None)
    assert _manifold_error(p.space, ref.state(ts + 0.01 * (ts < 0.5))) <= MANIFOLD_TOL
