"""Tests of ltvgeo.testing: assertions pass on good cases, fail readably on bad."""

from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings

from ltvgeo import S2, SO3, Euclidean, Pendulum3D, ProductSpace, QuadrotorLoad
from ltvgeo.spaces import S1
from ltvgeo.testing import (
    assert_gain_table_equal,
    assert_linearization_valid,
    assert_on_manifold,
    assert_tracks,
)
from ltvgeo.testing import strategies as lst

from .test_linearize import paper_spinning_reference, printed_pendulum_model

SPACE = ProductSpace([Euclidean("x_L", velocity="v_L"), S2("q"), SO3("R")])


@given(lst.rotations())
def test_rotations_are_orthonormal(R):
    # round-off of Rodrigues' formula: 1e-12 is the issue's acceptance level
    assert np.abs(R.T @ R - np.eye(3)).max() <= 1e-12
    assert abs(np.linalg.det(R) - 1) <= 1e-12


@given(lst.unit_vectors())
def test_unit_vectors(q):
    assert abs(np.linalg.norm(q) - 1) <= 1e-12


@given(lst.spd_matrices(4))
def test_spd_matrices(M):
    assert np.array_equal(M, M) and np.allclose(M, M.T, atol=1e-12)
    assert np.linalg.eigvalsh(M).min() >= 1e-2 * (1 - 1e-9)


@given(lst.states(SPACE))
def test_states_satisfy_constraints(x):
    assert_on_manifold(x, SPACE, atol=1e-12)


@given(lst.smooth_paths())
@settings(max_examples=10)
def test_smooth_paths_give_feasible_quadrotor_references(path):
    quad = QuadrotorLoad()
    # scaled to avoid free fall: accelerations of the random paths are < g
    ref = quad.reference(lambda t: 0.3 * path(t).T if np.ndim(t) else 0.3 * path(t),
                         0.0, (0.0, 2.0))
    t = np.linspace(0, 2, 9)
    assert ref.residual(quad, t, relative=True).max() <= 1e-8


TORUS = ProductSpace([S1("phi"), S1("theta"), Euclidean("x", 1)])


@given(lst.states(TORUS))
def test_states_on_a_new_component(x):
    # the component's own residuals hook: |‖z‖ - 1| within a few eps
    assert_on_manifold(x, TORUS, atol=4 * np.finfo(float).eps)


def test_assert_on_manifold_checks_every_component():
    x = np.r_[1.0, 0.0, 0.2, 0.0, 1.0, -0.1, 0.5, 0.0]
    assert_on_manifold(x, TORUS)
    bad = x.copy()
    bad[4] = 1.5
    with pytest.raises(AssertionError, match=r"theta: \|‖theta‖ - 1\| = 5\.000e-01"):
        assert_on_manifold(bad, TORUS)
    reflection = np.r_[np.zeros(6), 0, 0, 1.0, 0, 0, 0,
                       np.diag([1.0, 1.0, -1.0]).ravel(), np.zeros(3)]
    with pytest.raises(AssertionError, match=r"R: \|det R - 1\| = 2\.0"):
        assert_on_manifold(reflection, SPACE)


def test_assert_on_manifold_reports_numbers():
    x = np.r_[np.zeros(6), 0, 0, 1.0, 0.1, 0.2, 0.0, np.eye(3).ravel(), np.zeros(3)]
    assert_on_manifold(x, SPACE)
    bad = x.copy()
    bad[12] = 1.1
    with pytest.raises(AssertionError, match=r"R: max\|RᵀR - I\| = 2\.1"):
        assert_on_manifold(bad, SPACE)
    bad = x.copy()
    bad[11] = 0.5
    with pytest.raises(AssertionError, match=r"omega·q = 5\.000e-01"):
        assert_on_manifold(bad, SPACE)


def test_assert_linearization_valid():
    plant = Pendulum3D()
    ref = paper_spinning_reference()
    assert_linearization_valid(plant, ref, horizon=0.5)
    # the paper's printed model fails with slope ~1 (errata 3)
    with pytest.raises(AssertionError, match=r"slope 1\.0"):
        assert_linearization_valid(plant, ref, horizon=0.5,
                                   ltv=printed_pendulum_model(plant, ref))


def fake_response(decay):
    t = np.linspace(0, 10, 101)
    return SimpleNamespace(time=t, metrics={"psi_R": 2 * np.exp(-decay * t)},
                           diverged=False)


def test_assert_tracks():
    assert_tracks(fake_response(1.0), "psi_R", below=1e-3, after=8.0)
    with pytest.raises(AssertionError,
                       match=r"psi_R = 1\.646e-02 at t = 6 exceeds 1\.000e-03 "
                             r"\(after t = 6\); it stays below from t = 9\.6"):
        assert_tracks(fake_response(0.8), "psi_R", below=1e-3, after=6.0)
    with pytest.raises(AssertionError, match="not in response.metrics"):
        assert_tracks(fake_response(1.0), "e_q", below=1.0)


def fake_table(K):
    t = np.linspace(0, 1, 5)
    return SimpleNamespace(timepts=t, K=lambda tt: K, S=lambda tt: K * 2,
                           state_labels=["a"], input_labels=["u"])


def test_assert_gain_table_equal():
    K = np.ones((5, 1, 1))
    assert_gain_table_equal(fake_table(K), fake_table(K.copy()))
    K2 = K.copy()
    K2[3] += 1e-15
    with pytest.raises(AssertionError, match=r"K tables differ: max \|ΔK\| = 1\.1"
                                             r"\d*e-15 at t = 0\.75"):
        assert_gain_table_equal(fake_table(K), fake_table(K2))
    assert_gain_table_equal(fake_table(K), fake_table(K2), atol=1e-14)


def test_assert_state_constrained_controllable():
    from ltvgeo import SphericalPendulum, ltvsys, variation_linearize
    from ltvgeo.testing import assert_state_constrained_controllable

    sp = SphericalPendulum()

    def tension(t):
        c = np.cos(np.pi / 6)
        return 5 * np.array([c * np.cos(1.5 * t), c * np.sin(1.5 * t),
                             np.sin(np.pi / 6) + 0 * t])

    ltv = variation_linearize(sp, sp.reference(tension, (0.0, 5.0)))
    assert_state_constrained_controllable(ltv, [0.0, 2.5])
    # x3 is constrained to 0 and invariant, but x2 is not reachable
    bad = ltvsys(np.zeros((3, 3)), [[1.0], [0.0], [0.0]], constraint=[[0, 0, 1.0]],
                 t_span=(0, 1))
    with pytest.raises(AssertionError, match=r"not state-constrained controllable "
                                             r"at t = 0\.5"):
        assert_state_constrained_controllable(bad, [0.5])


def test_assertions_on_real_lqr_and_response(tmp_path):
    from ltvgeo import finite_horizon_lqr, simulate, variation_linearize
    from ltvgeo.lqr import FiniteHorizonLQR

    plant = Pendulum3D()
    ref = paper_spinning_reference()
    ltv = variation_linearize(plant, ref)
    lqr = finite_horizon_lqr(ltv, np.eye(6), np.eye(3), np.eye(6), rtol=1e-6)
    lqr.save(tmp_path / "gains.npz")
    assert_gain_table_equal(lqr, FiniteHorizonLQR.load(tmp_path / "gains.npz"))
    x0 = ref.state(0.0)
    x0[9:] += [0.3, -0.2, 0.1]
    resp = simulate(plant, lqr, x0, t_span=(0.0, 4.0), dt=2e-3)
    assert_tracks(resp, "psi_R", below=1e-6, after=3.0)
    with pytest.raises(AssertionError, match=r"e_Omega = .* exceeds 1\.000e-12"):
        assert_tracks(resp, "e_Omega", below=1e-12, after=0.0)
