"""Tests of Reference and the flat maps of the paper's plants."""

import numpy as np
import pytest

from ltvgeo import (
    Pendulum3D,
    QuadrotorLoad,
    Reference,
    SphericalPendulum,
    hat,
    so3_exp,
)
from ltvgeo.reference import FlatSingularityError
from ltvgeo.testing import assert_on_manifold

from ._refs import rz_rx_tumbling

T = np.linspace(0.0, 10.0, 201)
# A feasible reference satisfies the dynamics to round-off: 1e-8 relative is
# the acceptance level, the flat maps reach ~1e-14.
RESIDUAL_TOL = 1e-8


def paper_attitude(t):
    c, s, z = np.cos(1.5 * t), np.sin(1.5 * t), 0 * t
    return np.array([[c, s, z], [-s, c, z], [z, z, 1 + z]])


def tumbling_attitude(t):
    # R_d(t) = exp(t a^) exp(sin t b^), analytic in t
    a = np.array([0.3, -0.5, 1.5])
    b = np.array([0.6, 0.2, -0.1])
    t = np.asarray(t)
    return so3_exp(t[..., None] * a) @ so3_exp(np.sin(t)[..., None] * b)


def paper_tension(t):
    c = np.cos(np.pi / 6)
    return 5 * np.array([c * np.cos(1.5 * t), c * np.sin(1.5 * t),
                         np.sin(np.pi / 6) + 0 * t])


@pytest.mark.parametrize("attitude", [paper_attitude, tumbling_attitude,
                                      rz_rx_tumbling])
def test_pendulum_references_are_feasible(attitude):
    p = Pendulum3D(J=[[0.1, 0.01, 0.0], [0.01, 0.12, 0.0], [0.0, 0.0, 0.02]])
    ref = p.reference(attitude, (0.0, 10.0))
    assert ref.residual(p, T, relative=True).max() <= RESIDUAL_TOL
    assert_on_manifold(ref.state(T), p.space, atol=1e-12)


def test_paper_pendulum_reference_values():
    p = Pendulum3D()
    ref = p.reference(paper_attitude, (0.0, 10.0))
    x = ref.state(T)
    assert np.allclose(x[:, 9:], [0, 0, -1.5], atol=1e-12)
    assert np.abs(ref.input(T)).max() <= 1e-12  # errata 9: u_d = 0


@pytest.mark.parametrize("tension", [
    paper_tension,
    lambda t: np.array([np.sin(t), 0.5 * np.cos(2 * t), 9.81 + np.sin(3 * t)]),
    lambda t: np.array([2 * np.cos(t), 2 * np.sin(t), 15 + 0 * t]),
])
def test_spherical_references_are_feasible(tension):
    sp = SphericalPendulum(m=0.7, l=1.3)
    ref = sp.reference(tension, (0.0, 10.0))
    assert ref.residual(sp, T, relative=True).max() <= RESIDUAL_TOL
    assert_on_manifold(ref.state(T), sp.space, atol=1e-12)


def test_spherical_paper_reference_is_hanging():
    ref = SphericalPendulum().reference(paper_tension, (0.0, 10.0))
    q = ref.state(T)[:, :3]
    assert np.all(q[:, 2] < 0)  # below the pivot
    assert np.allclose(q[0], [-np.cos(np.pi / 6), 0, -0.5], atol=1e-14)


def figure_eight(t):
    return np.array([np.sin(t), np.sin(t) * np.cos(t), 0.3 * np.cos(0.5 * t)])


@pytest.mark.parametrize("xL, yaw", [
    (lambda t: np.array([np.cos(t), np.sin(t), 0.5 * t]), lambda t: 0.5 * t),
    (figure_eight, lambda t: 0.4 * np.sin(0.7 * t)),
    (lambda t: np.array([0.2 * t, -0.1 * t**2, 1 + 0 * t]), 0.3),
])
def test_quadrotor_references_are_feasible(xL, yaw):
    quad = QuadrotorLoad()
    ref = quad.reference(xL, yaw, (0.0, 10.0))
    assert ref.residual(quad, T, relative=True).max() <= RESIDUAL_TOL
    assert_on_manifold(ref.state(T), quad.space, atol=1e-12)


def test_quadrotor_reference_geometry():
    quad = QuadrotorLoad()
    xL = lambda t: np.array([np.cos(t), np.sin(t), 0.5 * t])  # noqa: E731
    ref = quad.reference(xL, lambda t: 0.5 * t, (0.0, 10.0))
    x, u = ref.state(T), ref.input(T)
    q, R = x[:, 6:9], x[:, 12:21].reshape(-1, 3, 3)
    assert np.all(q[:, 2] < 0)  # load below the quadrotor
    # yaw: b1 lies in the vertical plane of [cos psi, sin psi, 0]
    b1c = np.stack([np.cos(0.5 * T), np.sin(0.5 * T), 0 * T], -1)
    assert np.abs(np.einsum("ni,ni->n", R[:, :, 1], b1c)).max() <= 1e-12
    assert np.all(u[:, 0] > 0)


def test_derivatives_are_consistent_with_states():
    sp = SphericalPendulum()
    ref = sp.reference(paper_tension, (0.0, 10.0))
    xd, ud = ref.derivatives(np.array([1.0, 2.0]), 3)
    assert xd.shape == (2, 4, 6) and ud.shape == (2, 4, 3)
    h = 1e-5
    fd = (ref.state(2.0 + h) - ref.state(2.0 - h)) / (2 * h)
    assert np.abs(fd - xd[1, 1]).max() <= 1e-8  # central difference error ~h^2


@pytest.mark.parametrize("make, match", [
    (lambda: SphericalPendulum().reference(
        lambda t: np.array([np.cos(t), 0 * t, 0 * t]), (0.0, 3.0)).state(np.pi / 2),
     r"t = 1\.5708.*tension"),
    (lambda: QuadrotorLoad().reference(
        lambda t: np.array([0 * t, 0 * t, -4.905 * t**2]), 0.0, (0.0, 1.0)).state(0.5),
     "free fall"),
    (lambda: QuadrotorLoad(g=0.0).reference(
        lambda t: np.array([t**2, 0 * t, 0 * t]), 0.0, (0.0, 1.0)).state(0.5),
     "parallel"),
])
def test_singular_flat_outputs(make, match):
    with pytest.raises(FlatSingularityError, match=match):
        make()


def test_non_rotation_attitude():
    with pytest.raises(ValueError, match="rotation"):
        Pendulum3D().reference(lambda t: 2 * paper_attitude(t), (0, 1)).state(0.5)


def test_reference_from_callables_and_span_checks():
    ref = Reference(lambda t: np.array([np.cos(t), np.sin(t)]),
                    lambda t: np.array([0 * t]), (0.0, 2.0), name="circle")
    assert ref.state(np.array([0.0, 1.0])).shape == (2, 2)
    assert ref.input(1.0).shape == (1,)
    xd, _ = ref.derivatives(1.0, 2)
    assert np.allclose(xd[2], -ref.state(1.0), atol=1e-12)
    with pytest.raises(ValueError, match="t_span"):
        ref.state(2.5)
    with pytest.raises(ValueError, match="t1 > t0"):
        Reference(np.cos, np.sin, (1.0, 1.0))
    with pytest.raises(TypeError, match="callable"):
        Reference(None, np.sin, (0.0, 1.0))
    with pytest.raises(ValueError, match="1-D"):
        Reference(lambda t: np.eye(2), lambda t: np.zeros(1), (0.0, 1.0))
    with pytest.raises(ValueError, match="has 2 states.*has 12 states"):
        ref.residual(Pendulum3D(), 0.5)


def test_hat_used_in_flat_map_is_consistent():
    # Omega_d from the flat map equals vee(R^T Rdot) by finite differences
    p = Pendulum3D()
    ref = p.reference(tumbling_attitude, (0.0, 10.0))
    h = 1e-6
    R = tumbling_attitude(3.0)
    Rdot = (tumbling_attitude(3.0 + h) - tumbling_attitude(3.0 - h)) / (2 * h)
    W = ref.state(3.0)[9:]
    assert np.abs(R.T @ Rdot - hat(W)).max() <= 1e-8


# ---------------------------------------------------------------- tables
@pytest.mark.parametrize("make", [
    lambda: (Pendulum3D(), Pendulum3D().reference(rz_rx_tumbling, (0.0, 4.0))),
    lambda: (QuadrotorLoad(), QuadrotorLoad().reference(figure_eight,
                                                         lambda t: 0.3 * t,
                                                         (0.0, 3.0))),
], ids=["pendulum3d-tumbling", "quadload-figure-eight"])
def test_tabulated_reference_certified(make):
    """The table agrees with the flat reference to rtol = 1e-12 relative to
    each entry's largest size (checked at three points per interval with a
    margin of 4, so 1e-11 anywhere) for x_d, u_d, and to 1e-10 for ẋ_d
    (checked at 1e-10/4: 4e-10 anywhere), stays a solution (residual
    <= 1e-9), and gives higher orders from the source exactly."""
    plant, ref = make()
    tab = ref.tabulate()
    assert tab.source is ref and tab.table.degree == 11
    t = np.linspace(*ref.t_span, 997)
    x, u = ref.sample(t)
    xt, ut = tab.sample(t)
    for a, b in ((xt, x), (ut, u)):
        scale = np.maximum(np.abs(b).max(axis=0), 1e-3 * np.abs(b).max())
        assert (np.abs(a - b) / scale).max() <= 1e-11
    xd = ref.rate(t)
    scale = np.maximum(np.abs(xd).max(axis=0), 1e-3 * np.abs(xd).max())
    assert (np.abs(tab.rate(t) - xd) / scale).max() <= 4e-10
    assert tab.residual(plant, t, relative=True).max() <= 1e-9
    # orders above the certified one come from the source
    np.testing.assert_array_equal(tab.taylor(t[:3], 3)[0], ref.taylor(t[:3], 3)[0])
    # one evaluation for both signals; the copy of a copy is tabulated anew
    assert tab.tabulate(rtol=1e-10).source is ref


def test_tabulate_spline_reference_keeps_knots():
    p = SphericalPendulum()
    ref = p.reference(paper_tension, (0.0, 2.0)).resample(p, dt=0.05)
    tab = ref.tabulate()
    assert set(ref.breakpoints) <= set(tab.breakpoints)
    t = np.linspace(0.0, 2.0, 301)
    assert np.abs(tab.state(t) - ref.state(t)).max() <= 1e-11


def test_yaw_and_load_position_types():
    quad = QuadrotorLoad()
    with pytest.raises(TypeError, match="yaw must be a real number"):
        quad.reference(figure_eight, "abc", (0.0, 1.0))
    with pytest.raises(TypeError, match="load_position"):
        quad.reference("path", 0.0, (0.0, 1.0))
    ref = quad.reference(figure_eight, np.float32(0.3), (0.0, 1.0))  # numpy scalar
    assert ref.nstates == 24
