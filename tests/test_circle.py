"""The S¹ component as the proof that a new component is one file.

A planar pendulum on S¹ (``ltvgeo/spaces/circle.py`` and nothing else):
the generic spaces tests run on it (tests/test_spaces.py), and here the
automatic linearization (ε² slope against the nonlinear error dynamics,
and the closed-form model), the finite-horizon LQR and closed-loop
simulation with every integrator.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import ltvgeo as lg

M, L, G = 0.8, 1.2, 9.81


def pendulum():
    """m l² φ̈ = −m g l cos φ + τ with z = (cos φ, sin φ): cos φ = z₀."""
    def acc(t, x, u, p):
        return (u[..., :1] - p["m"] * p["g"] * p["l"] * x[..., :1]) / (
            p["m"] * p["l"] ** 2)

    space = lg.ProductSpace([lg.S1("z")])
    return lg.ManifoldSystem(space, acc, inputs=["tau"], params=dict(m=M, l=L, g=G),
                             vectorized=True, name="planar")


def phi_d(t):
    return -np.pi / 2 + 0.8 * np.sin(t)  # swinging through ±46° about hanging


def reference(T=4.0):
    def state(t):
        t = np.asarray(t)
        p = phi_d(t)
        return np.stack([np.cos(p), np.sin(p), 0.8 * np.cos(t)], axis=-1)

    def inp(t):
        t = np.asarray(t)
        return (-0.8 * M * L**2 * np.sin(t) + M * G * L * np.cos(phi_d(t)))[..., None]

    return lg.Reference(state, inp, (0.0, T))


@pytest.fixture(scope="module")
def case():
    plant, ref = pendulum(), reference()
    ltv = lg.variation_linearize(plant, ref)
    lqr = lg.finite_horizon_lqr(ltv, np.diag([50.0, 5.0]), np.eye(1),
                                np.diag([50.0, 5.0]))
    return plant, ref, ltv, lqr


def test_reference_is_a_trajectory(case):
    plant, ref, _, _ = case
    # the closed-form reference satisfies the dynamics to round-off
    assert np.abs(ref.residual(plant, np.linspace(0.0, 4.0, 9))).max() < 1e-12


def test_automatic_linearization_has_the_eps_squared_slope(case):
    plant, ref, _, _ = case
    rep = lg.verify_linearization(plant, ref)
    assert rep.ok and abs(rep.slope - 2) < 0.1, str(rep)


def test_automatic_model_equals_the_closed_form(case):
    # s = (δφ, δω): δφ̇ = δω, δω̇ = (g/l) sin φ_d δφ + δτ/(m l²)
    _, _, ltv, _ = case
    t = np.linspace(0.0, 4.0, 7)
    A, B = ltv.A(t), ltv.B(t)
    A_want = np.zeros((7, 2, 2))
    A_want[:, 0, 1] = 1.0
    A_want[:, 1, 0] = G / L * np.sin(phi_d(t))
    # complex-step derivatives: round-off of O(10) flops on O(10) entries
    np.testing.assert_allclose(A, A_want, atol=1e-12)
    np.testing.assert_allclose(B[:, 1, 0], 1 / (M * L**2), rtol=1e-13)
    assert ltv.constraint(0.5).shape == (0, 2)


@pytest.fixture(scope="module")
def tight(case):
    """A tight integration of the closed loop in the embedding ℝ³."""
    plant, ref, _, lqr = case
    x0 = plant.space.retract(ref.state(0.0), [1.5, 0.0])  # 86° off
    te = np.linspace(0.0, 4.0, 41)
    space = plant.space

    def rhs(t, x):
        u = ref.input(t) - lqr.K(t) @ space.error(x, ref.state(t))
        return plant.vector_field(t, x, u)

    sol = solve_ivp(rhs, (0.0, 4.0), x0, method="DOP853", rtol=1e-12, atol=1e-13,
                    t_eval=te)
    return x0, te, sol.y


@pytest.mark.parametrize("method", ["rkmk4", "rk4", "rkmk45", "rkmk853"])
def test_lqr_tracks_from_a_large_error(case, tight, method):
    plant, ref, _, lqr = case
    x0, te, y = tight
    kw = dict(dt=5e-3) if method in ("rkmk4", "rk4") else dict(rtol=1e-9)
    r = lg.simulate(plant, lqr, x0, te, method=method, **kw)
    assert r.outcome() == "converged", str(r)
    # on the manifold to round-off
    z = r.states[:2]
    assert np.abs(np.hypot(z[0], z[1]) - 1).max() <= 1e3 * np.finfo(float).eps
    # and the same trajectory as the tight integration in the embedding:
    # 4th order at dt = 5e-3 (error ~1e-8), or rtol 1e-9
    np.testing.assert_allclose(r.states, y, atol=1e-7)


def test_metrics_of_the_circle(case):
    plant, ref, _, lqr = case
    x0 = plant.space.retract(ref.state(0.0), [0.4, 0.0])
    r = lg.simulate(plant, lqr, x0, dt=0.01)
    assert set(r.metrics) == {"e_theta", "e_dtheta", "psi_theta"}
    # Ψ = 1 − cos(δφ) and e_θ = sin(δφ)
    assert r.metric_norm("psi_theta")[0] == pytest.approx(1 - np.cos(0.4))
    assert r.metrics["e_theta"][0, 0] == pytest.approx(np.sin(0.4))
