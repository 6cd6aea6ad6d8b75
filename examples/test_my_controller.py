"""Tests for a spherical-pendulum tracking controller — an ltvgeo user's test file.

This is the complete file shown on the "Testing your controller with pytest"
page. Copy it next to your own design and run ``python -m pytest``. It pins
the properties a controller designed with ltvgeo should keep as the code
around it changes: the linear model is right, the reference is
controllable, the closed loop tracks, the stored gains are the ones
designed, and tracking holds for random initial errors (hypothesis).
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ltvgeo
from ltvgeo.testing import (
    assert_gain_table_equal,
    assert_linearization_valid,
    assert_on_manifold,
    assert_state_constrained_controllable,
    assert_tracks,
)
from ltvgeo.testing.strategies import unit_vectors

HORIZON = 4.0


def make_design():
    """The design under test: the reference, its model and the LQR gains."""
    plant = ltvgeo.SphericalPendulum(m=1.0, l=1.0)

    def tension(t):  # the cable force on the mass: a swinging cone
        return np.stack([2 * np.cos(1.5 * t), 2 * np.sin(1.5 * t), 5 + 0 * t], -1)

    ref = plant.reference(tension, (0.0, HORIZON))
    ltv = ltvgeo.variation_linearize(plant, ref)
    lqr = ltvgeo.finite_horizon_lqr(ltv, np.diag([50.0, 50, 50, 15, 15, 15]),
                                    0.25 * np.eye(3), np.eye(6), rtol=1e-6)
    return plant, ref, ltv, lqr


@pytest.fixture(scope="module")
def design():
    return make_design()


def perturbed_start(plant, ref, xi):
    """A valid state: the reference's initial state with ``q`` turned by ``xi``."""
    x_d0 = ref.state(0.0)
    C = plant.space.constraint(x_d0)
    s = np.r_[xi, 0.0, 0.0, 0.0]
    s -= np.linalg.pinv(C) @ (C @ s)  # keep the variation in N(C)
    return plant.space.retract(x_d0, s)


def test_reference_is_feasible(design):
    plant, ref, _, _ = design
    t = np.linspace(0.0, HORIZON, 41)
    assert ref.residual(plant, t).max() < 1e-8
    assert_on_manifold(ref.state(t), plant.space, atol=1e-12)


def test_linear_model_is_valid(design):
    plant, ref, _, _ = design
    # analytic model == automatic one, and the mismatch falls like eps^2
    assert_linearization_valid(plant, ref, horizon=0.5)


def test_controllable_along_the_reference(design):
    _, _, ltv, _ = design
    assert_state_constrained_controllable(ltv, np.linspace(0.0, HORIZON, 5))


def test_tracks_from_a_large_error(design):
    plant, ref, _, lqr = design
    x0 = perturbed_start(plant, ref, [0.0, 0.6, 0.0])  # ~34 degrees off
    resp = ltvgeo.simulate(plant, lqr, x0, dt=0.005)
    assert_on_manifold(resp.states.T, plant.space, atol=1e-12)
    # Psi_q = 1 - q.q_d below 1e-4 over the last second
    assert_tracks(resp, "psi_q", below=1e-4, after=HORIZON - 1.0)


def test_stored_gains_are_the_designed_ones(design, tmp_path):
    *_, lqr = design
    lqr.save(tmp_path / "gains.npz")
    assert_gain_table_equal(lqr, ltvgeo.FiniteHorizonLQR.load(tmp_path / "gains.npz"))
    # a fresh design reproduces the table (to the Riccati tolerance)
    assert_gain_table_equal(lqr, make_design()[3], rtol=1e-9, atol=1e-9)


@settings(max_examples=5, deadline=None)
@given(axis=unit_vectors(), angle=st.floats(0.05, 0.5))
def test_tracks_from_random_errors(design, axis, angle):
    plant, ref, _, lqr = design
    x0 = perturbed_start(plant, ref, angle * axis)
    resp = ltvgeo.simulate(plant, lqr, x0, dt=0.01)
    assert_tracks(resp, "psi_q", below=1e-3, after=HORIZON - 1.0)
