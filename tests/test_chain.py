"""A user's multi-body chain (issue 18): a cart with two spherical links on
ℝ³ × S² × S², accelerations only (rational in the state), reference from
``Reference.from_response`` on a sampled nominal run (``tests/_chain.py``).
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import ltvgeo as lg

from . import _chain as ch


@pytest.fixture(scope="module")
def chain():
    plant = ch.plant()
    ref = ch.reference(T=2.0, p=plant)
    return plant, ref, lg.variation_linearize(plant, ref)


def test_equations_of_motion_conserve_energy():
    """E - F·x is constant for a constant force F (work of F), and the links
    stay unit with ω ⊥ q; DOP853 at rtol 1e-12 over 1 s keeps both to ~1e-10."""
    p = ch.plant()
    F = np.array([0.3, -0.2, (ch.M + ch.M1 + ch.M2) * ch.G + 0.5])

    def energy(x):
        v, q1, w1, q2, w2 = x[3:6], x[6:9], x[9:12], x[12:15], x[15:18]
        p1d = v + ch.L1 * np.cross(w1, q1)
        p2d = p1d + ch.L2 * np.cross(w2, q2)
        z = x[2]
        z1 = z + ch.L1 * q1[2]
        z2 = z1 + ch.L2 * q2[2]
        kin = 0.5 * (ch.M * v @ v + ch.M1 * p1d @ p1d + ch.M2 * p2d @ p2d)
        return kin + ch.G * (ch.M * z + ch.M1 * z1 + ch.M2 * z2) - F @ x[:3]

    sol = solve_ivp(lambda t, x: p.vector_field(t, x, F), (0, 1), ch.initial_state(),
                    method="DOP853", rtol=1e-12, atol=1e-12)
    E = np.array([energy(x) for x in sol.y.T])
    assert np.abs(E - E[0]).max() <= 1e-9 * max(1.0, abs(E[0]))
    X = sol.y.T
    for sl in (slice(6, 9), slice(12, 15)):
        assert np.abs(np.linalg.norm(X[:, sl], axis=1) - 1).max() <= 1e-9
    # the scalar-only version is the same function
    x, u = ch.initial_state(), F
    np.testing.assert_allclose(ch.accelerations_scalar(0.0, x, u, None),
                               ch.accelerations(0.0, x, u, None), rtol=1e-13,
                               atol=1e-13)


def test_constrained_controllability_verdict(chain):
    """rank = dim N(C) = 14, invariant, controllable: the time derivatives of
    the rational model need circles smaller than the reference's time scale
    (the verdict the issue found with 4x smaller circles)."""
    plant, ref, ltv = chain
    for t in (0.5, 1.5):
        res = lg.constrained_controllability(ltv, t)
        assert res.dim == 14 and res.rank == 14 and res.invariant, str(res)
        assert res.controllable
        # the 14th singular value stands far above the 1e-9 rank threshold
        assert res.singular_values[13] > 1e-6 * res.singular_values[0]


def test_linearization_against_finite_differences(chain):
    """A(t), B(t) of the automatic model against central differences of the
    accelerations along the pushed-forward variations (h = 1e-6: error
    ~h² ≈ 1e-12 plus round-off eps/h ≈ 1e-10, relative)."""
    plant, ref, ltv = chain
    t = 0.7
    x, u = ref.sample(t)
    A, B, _ = ltv.sample(t)
    space = plant.space
    vel = space.error_velocity_indices
    h = 1e-6
    for k in range(space.nerror):
        e = np.zeros(space.nerror)
        e[k] = 1.0
        dx = space.tangent(x, e)
        fd = (plant.acceleration(t, x + h * dx, u) - plant.acceleration(t, x - h * dx,
                                                                        u)) / (2 * h)
        assert np.abs(A[vel, k] - fd).max() <= 1e-7 * max(1.0, np.abs(fd).max())
    for j in range(plant.ninputs):
        du = np.eye(plant.ninputs)[j]
        fd = (plant.acceleration(t, x, u + h * du)
              - plant.acceleration(t, x, u - h * du)) / (2 * h)
        assert np.abs(B[vel, j] - fd).max() <= 1e-7 * max(1.0, np.abs(fd).max())


def test_reduced_model(chain):
    """The transported basis stays orthonormal and in N(C) (to the transport
    tolerance 1e-10 and the spline's invariance residual) and the reduced
    model keeps the verdict: rank 14 of 14 without constraints."""
    plant, ref, ltv = chain
    red = lg.reduced_ltv(ltv)
    tt = np.linspace(*ref.t_span, 11)
    N = red.basis(tt)
    C = ltv.constraint(tt)
    assert np.abs(C @ N).max() <= 1e-8 * np.abs(C).max()
    assert np.abs(np.swapaxes(N, -1, -2) @ N - np.eye(14)).max() <= 1e-8
    A, B, _ = red.sample(tt)
    Af, Bf, _ = ltv.sample(tt)
    NT = np.swapaxes(N, -1, -2)
    # the table behind the transport: 1e-12 relative to the model's size
    assert np.abs(A - NT @ Af @ N).max() <= 1e-10 * np.abs(Af).max()
    assert np.abs(B - NT @ Bf).max() <= 1e-10 * np.abs(Bf).max()
    assert lg.ltv_ctrb(red, 1.0, full_output=True).rank == 14


def test_scalar_plant_matches_vectorized(chain):
    """A scalar-only version of the plant gives the same model (same
    arithmetic per point: agreement to a few eps) and a table of it."""
    plant, ref, ltv = chain
    ps = ch.plant(vectorized=False)
    refs = lg.Reference.from_response((ref.breakpoints, *ref.sample(ref.breakpoints)),
                                      plant=ps)
    ltvs = lg.variation_linearize(ps, refs)
    tt = np.linspace(0.1, 1.9, 5)
    for a, b in zip(ltvs.sample(tt), ltv.sample(tt)):
        assert np.abs(a - b).max() <= 1e-12 * max(1.0, np.abs(b).max())


@pytest.mark.slow
def test_scalar_plant_lqr():
    """The scalar-only plant over 4 s: table of its model, then today's
    finite_horizon_lqr on the table, equal to the vectorized plant's (the same
    table values to round-off)."""
    ps, pv = ch.plant(vectorized=False), ch.plant()
    data = ch.nominal_run(T=4.0, p=pv)
    tabs = lg.variation_linearize(ps, lg.Reference.from_response(data, plant=ps)
                                  ).tabulate()
    tabv = lg.variation_linearize(pv, lg.Reference.from_response(data, plant=pv)
                                  ).tabulate()
    Q, R = np.eye(18), np.eye(3)
    Ks = lg.finite_horizon_lqr(tabs, Q, R, Q).K(np.linspace(0, 4, 9))
    Kv = lg.finite_horizon_lqr(tabv, Q, R, Q).K(np.linspace(0, 4, 9))
    assert np.abs(Ks - Kv).max() <= 1e-9 * np.abs(Kv).max()


def test_tutorial_plant_resampled(monkeypatch):
    """examples/byo_cart_pendulum.py's plant with its reference resampled by
    from_response: constrained controllable (rank 10 = dim N(C))."""
    import importlib.util
    import pathlib

    path = pathlib.Path(__file__).parents[1] / "examples" / "byo_cart_pendulum.py"
    spec = importlib.util.spec_from_file_location("byo_cart_pendulum", path)
    byo = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(byo)
    t = np.linspace(0.0, 3.0, 301)
    ref = lg.Reference.from_response((t, *byo.ref.sample(t)), plant=byo.plant)
    ltv = lg.variation_linearize(byo.plant, ref)
    res = lg.constrained_controllability(ltv, 1.0)
    assert res.controllable and res.rank == res.dim == 10, str(res)
