"""Automatic vs analytic variation-based models, and the ε² verification."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import null_space

from ltvgeo import (
    S2,
    SO3,
    Euclidean,
    ManifoldSystem,
    Pendulum3D,
    ProductSpace,
    QuadrotorLoad,
    Reference,
    SphericalPendulum,
    hat,
    ltvsys,
    variation_linearize,
    variation_matrices,
    verify_linearization,
)
from ltvgeo.testing import strategies as lst

from ._refs import random_state, simulated_reference

E3 = np.array([0.0, 0.0, 1.0])


def spd(seed):
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(3, 3))
    return M @ M.T + 0.05 * np.eye(3)


def random_plant(kind, seed):
    rng = np.random.default_rng(seed)
    if kind == "pendulum3d":
        return Pendulum3D(J=spd(seed), m=rng.uniform(0.1, 2), rho=rng.normal(size=3))
    if kind == "spherical":
        return SphericalPendulum(m=rng.uniform(0.1, 3), l=rng.uniform(0.2, 2))
    return QuadrotorLoad(mQ=rng.uniform(0.2, 2), mL=rng.uniform(0.01, 1),
                         L=rng.uniform(0.3, 2), J=spd(seed) * 1e-2)


KINDS = ["pendulum3d", "spherical", "quadload"]


@pytest.mark.parametrize("kind", KINDS)
@given(seed=st.integers(0, 2**31 - 1), data=st.data())
@settings(max_examples=10)  # x 8 states each: 80 random points per plant
def test_auto_equals_analytic_at_random_states(kind, seed, data):
    plant = random_plant(kind, seed)
    rng = np.random.default_rng(seed + 1)
    X = np.stack([data.draw(lst.states(plant.space, speed=2.0)) for _ in range(8)])
    U = rng.normal(size=(8, plant.ninputs)) * 3
    Aa, Ba, Ca = plant.variation_matrices(X, U)
    Au, Bu, Cu = variation_matrices(plant, X, U)
    # complex step is exact to round-off: 1e-9 relative leaves a wide margin
    assert np.abs(Aa - Au).max() <= 1e-9 * np.abs(Au).max()
    assert np.abs(Ba - Bu).max() <= 1e-9 * np.abs(Bu).max()
    assert np.array_equal(Ca, Cu)


def feasible_reference(plant, seed, T=1.0):
    rng = np.random.default_rng(seed)
    x0 = random_state(plant.space, rng, speed=0.5)
    if isinstance(plant, QuadrotorLoad):
        # near hover: thrust ~ total weight, small moments
        p = plant.params
        x0[6:12] = [0, 0, -1, 0.3, -0.2, 0]
        x0[12:21] = np.eye(3).ravel()
        f0 = (p["mQ"] + p["mL"]) * p["g"]
        a = rng.normal(size=4) * [0.5, 1e-3, 1e-3, 1e-3]
        return simulated_reference(
            plant, x0, lambda t: np.r_[f0, 0, 0, 0] + a * np.sin(2 * t + 1), T)
    a, b = rng.normal(size=(2, plant.ninputs))
    return simulated_reference(plant, x0, lambda t: a * np.sin(1.3 * t) + 0.3 * b, T)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("seed", [0, pytest.param(1, marks=pytest.mark.slow)])
def test_verify_linearization_slope_two(kind, seed):
    plant = random_plant(kind, seed) if seed else {
        "pendulum3d": Pendulum3D, "spherical": SphericalPendulum,
        "quadload": QuadrotorLoad}[kind]()
    ref = feasible_reference(plant, seed)
    rep = verify_linearization(plant, ref, horizon=0.5)
    # slope 2 +- 0.1 for a correct first-order model (issue 3 acceptance)
    assert rep.ok, str(rep)
    for s in rep.slopes.values():
        assert abs(s - 2) <= 0.1
    assert rep.analytic_difference["A"] <= 1e-9
    assert "OK" in str(rep)


def paper_spinning_reference():
    # Section VI-A: R_d(t) = R_z(-1.5 t) as printed, Omega_d = -1.5 e3, u_d = 0.
    def state(t):
        t = np.asarray(t)
        c, s = np.cos(1.5 * t), np.sin(1.5 * t)
        z = 0 * t
        R = np.stack([c, s, z, -s, c, z, z, z, z + 1], -1)
        return np.concatenate([R, np.stack([z, z, z - 1.5], -1)], -1)

    return Reference(state, lambda t: np.zeros(3), (0.0, 10.0))


def test_paper_reference_input_is_zero():
    # errata 9: u_d = 0 on the Section VI-A reference (residual with u = 0)
    p = Pendulum3D()
    ref = paper_spinning_reference()
    x = ref.state(np.linspace(0, 10, 5))
    xdot = p.vector_field(0.0, x, np.zeros(3))
    # Ω̇ = J⁻¹(…) of O(1) terms that cancel exactly: a few eps at scale g/|ρ|
    assert np.abs(xdot[:, 9:]).max() <= 64 * np.finfo(float).eps


def printed_pendulum_model(plant, ref):
    """The paper's printed Section IV-A matrices (no J^-1 on gravity, B=[0; I])."""
    p = plant.params
    J, m, rho, g = p["J"], p["m"], p["rho"], p["g"]

    def AB(t):
        x = ref.state(t)
        W = x[..., 9:]
        A = np.zeros(np.shape(t) + (6, 6))
        A[..., :3, :3] = -hat(W)
        A[..., :3, 3:] = np.eye(3)
        A[..., 3:, :3] = -m * g * hat(rho) @ hat(x[..., 6:9])
        A[..., 3:, 3:] = np.linalg.inv(J) @ (hat(W @ J) - hat(W) @ J)
        B = np.zeros(np.shape(t) + (6, 3))
        B[..., 3:, :] = np.eye(3)
        return A, B

    return ltvsys(lambda t: AB(t)[0], lambda t: AB(t)[1], t_span=ref.t_span)


def test_printed_pendulum_model_fails_with_slope_one():
    # errata 3: with the printed model the mismatch shrinks only like eps
    plant = Pendulum3D()
    ref = paper_spinning_reference()
    good = verify_linearization(plant, ref, horizon=0.5)
    bad = verify_linearization(plant, ref, ltv=printed_pendulum_model(plant, ref),
                               horizon=0.5)
    assert good.ok
    assert not bad.ok and abs(bad.slope - 1) <= 0.15, str(bad)


def printed_quadrotor_model(plant, ref, which):
    """The analytic quadrotor model with one printed (wrong) block restored."""
    p = plant.params
    mQ, L = p["mQ"], p["L"]

    def AB(t):
        A, B, _ = plant.variation_matrices(ref.state(t), ref.input(t))
        x, u = ref.state(t), ref.input(t)
        q = x[..., 6:9]
        R = x[..., 12:21].reshape(np.shape(t) + (3, 3))
        f = u[..., 0][..., None, None]
        if which == "b41":  # printed: -q̂_d R_d e3, no 1/(m_Q L)
            B[..., 9:12, 0] = -np.cross(q, R[..., :, 2])
        else:  # printed A43: -(f/(m_Q L)) R_d ê3 q̂_d
            A[..., 9:12, 6:9] = -f / (mQ * L) * R @ hat(E3) @ hat(q)
        return A, B

    return ltvsys(lambda t: AB(t)[0], lambda t: AB(t)[1], t_span=ref.t_span)


@pytest.mark.parametrize("which", [pytest.param("b41", marks=pytest.mark.slow), "A43"])
def test_printed_quadrotor_blocks_fail(which):
    # errata 8
    plant = QuadrotorLoad()
    ref = feasible_reference(plant, 3)
    ltv = printed_quadrotor_model(plant, ref, which)
    # smaller eps than the default: mismatch = c1 eps + c2 eps^2 is then in its
    # first-order regime, and the fitted slope is 1 +- 0.15
    rep = verify_linearization(plant, ref, ltv=ltv, horizon=0.5,
                               eps=(1e-5, 3e-5, 1e-4, 3e-4, 1e-3))
    assert not rep.ok and abs(rep.slope - 1) <= 0.15, str(rep)


def constraint_rate(space, x_d, xdot_d):
    # C is polynomial in x_d: complex step along x_d' gives dC/dt exactly
    h = 1e-30
    return np.imag(space.constraint(x_d + 1j * h * xdot_d)) / h


@pytest.mark.parametrize("kind", ["spherical", "quadload"])
@pytest.mark.parametrize("method", ["auto", "analytic"])
def test_constraint_invariance(kind, method):
    plant = random_plant(kind, 11)
    ref = feasible_reference(plant, 11)
    ltv = variation_linearize(plant, ref, method)
    for t in np.linspace(0, 1, 5):
        x = ref.state(t)
        xdot = plant.vector_field(t, x, ref.input(t))
        C, A, B = ltv.constraint(t), ltv.A(t), ltv.B(t)
        Cdot = constraint_rate(plant.space, x, xdot)
        N = null_space(C)
        scale = np.abs(A).max()
        # identities of Lemma 1; round-off relative to |A|
        assert np.abs(C @ B).max() <= 1e-13 * np.abs(B).max()
        assert np.abs((C @ A + Cdot) @ N).max() <= 1e-12 * scale
        # with A11 = hat(omega_d), C A + Cdot vanishes on all of R^n (errata 5)
        assert np.abs(C @ A + Cdot).max() <= 1e-12 * scale


def test_byo_system_free_rigid_body():
    # A plant the paper does not treat: rigid body in free space, R^3 x SO(3).
    J = np.diag([1.0, 2.0, 3.0])
    mass = 2.0

    def acc(t, x, u, params):
        W = x[15:18]
        R = x[6:15].reshape(3, 3)
        vdot = R @ u[:3] / mass  # body-frame force
        Wdot = np.linalg.solve(J, u[3:] - np.cross(W, J @ W))
        return np.r_[vdot, Wdot]

    plant = ManifoldSystem(ProductSpace([Euclidean("x"), SO3("R")]), acc,
                           inputs=["F[0]", "F[1]", "F[2]", "M[0]", "M[1]", "M[2]"],
                           name="rigid_body")
    ref = feasible_reference(plant, 5)
    rep = verify_linearization(plant, ref, horizon=0.5)
    assert rep.ok and rep.analytic_difference is None, str(rep)


def test_non_analytic_accelerations_rejected():
    def acc(t, x, u, params):
        q = x[:3]
        # norm of u: not complex-analytic (drops the imaginary part)
        return np.cross(q, [0.0, 0.0, 1.0]) * np.linalg.norm(u)

    plant = ManifoldSystem(ProductSpace([S2("q")]), acc, inputs=3, name="bad")
    x = np.r_[1.0, 0, 0, 0, 0.5, 0]
    with pytest.raises(ValueError, match="not complex-analytic"):
        variation_matrices(plant, x, np.r_[1.0, 2.0, 3.0])


def test_bad_inputs():
    plant = Pendulum3D()
    ref = paper_spinning_reference()
    with pytest.raises(ValueError, match="eps"):
        verify_linearization(plant, ref, eps=[0.0, 1e-3])
    with pytest.raises(ValueError, match="method"):
        variation_linearize(plant, ref, method="numeric")
    off = Reference(lambda t: np.r_[2 * np.eye(3).ravel(), 0, 0, 0],
                    lambda t: np.zeros(3), (0, 1))
    with pytest.raises(ValueError, match="rotation"):
        variation_linearize(plant, off)
    wrong = Reference(lambda t: np.zeros(6), lambda t: np.zeros(3), (0, 1))
    with pytest.raises(ValueError, match="12 states"):
        variation_linearize(plant, wrong)
    user = ManifoldSystem(ProductSpace([S2("q")]), lambda t, x, u, p: np.zeros(3),
                          inputs=3)
    with pytest.raises(ValueError, match="no analytic model"):
        variation_linearize(user, Reference(lambda t: np.r_[0, 0, 1.0, 0, 0, 0],
                                            lambda t: np.zeros(3), (0, 1)),
                            method="analytic")
    with pytest.raises(ValueError, match=r"x_d must have shape"):
        variation_matrices(plant, np.zeros(5), np.zeros(3))


# --------------------------------------------------------------------------
# faults on the linearization path (issues 13, 19 §3): each with a clear error
# --------------------------------------------------------------------------
def _swing_plant(bad=None):
    """Spherical pendulum written by a user; ``bad`` corrupts its output."""
    def acc(t, x, u, params):
        q = x[..., :3]
        a = np.cross(q, u - 9.81 * E3)
        if bad == "nan" and np.all(np.real(t) > 0.5):
            a = a * np.nan
        if bad == "nan0":
            a = a * np.nan
        return a

    return ManifoldSystem(ProductSpace([S2("q")]), acc, inputs=3, name="swing",
                          vectorized=True)


def _swing_reference(plant, offset=0.0):
    sp = SphericalPendulum()
    T = lambda t: np.array([np.sin(t), np.cos(t), 10.0 + 0 * t])  # noqa: E731
    ref = sp.reference(T, (0.0, 1.0))
    if not offset:
        return ref
    return Reference(ref.state, lambda t: ref.input(t) + offset, ref.t_span)


def test_nan_accelerations_reported_as_nan_with_where():
    plant = _swing_plant("nan0")
    with pytest.raises(ValueError, match=r"plant 'swing' returned nan for d/dt "
                                         r"omega\[0\] at the start.*t = 0"):
        variation_linearize(plant, _swing_reference(plant))
    # NaN later along the span: named at its time, not blamed on analyticity
    plant = _swing_plant("nan")
    ltv = variation_linearize(plant, _swing_reference(plant))
    with pytest.raises(ValueError, match=r"not finite near the reference at "
                                         r"t = 0\.7.*NaN or inf") as exc:
        ltv.A(0.7)
    assert "analytic" not in str(exc.value)


def test_arguments_named_both():
    plant = SphericalPendulum()
    with pytest.raises(TypeError, match=r"plant must be a ManifoldSystem, got "
                                        r"ProductSpace; ref must be a Reference, "
                                        r"got str"):
        variation_linearize(plant.space, "x")
    ref3d = Pendulum3D().reference(lambda t: so3_exp_z(t), (0.0, 1.0))
    with pytest.raises(ValueError, match=r"has 12 states.*plant 'spherical_pendulum'"
                                         r" has 6 states"):
        variation_linearize(plant, ref3d)
    # same sizes, another plant's states: refused, both named
    user = ManifoldSystem(ProductSpace([Euclidean("p", velocity="v")]),
                          lambda t, x, u, p: u,
                          inputs=3, name="point")
    ref = SphericalPendulum().reference(
        lambda t: np.array([np.sin(t), np.cos(t), 10.0 + 0 * t]), (0.0, 1.0))
    with pytest.raises(ValueError, match=r"made for states \['q\[0\]'.*plant "
                                         r"'point' has states \['p\[0\]'"):
        variation_linearize(user, ref)


def so3_exp_z(t):
    c, s, z = np.cos(t), np.sin(t), 0 * t
    return np.array([[c, -s, z], [s, c, z], [z, z, 1 + z]])


def test_residual_of_another_plants_reference_warned():
    plant = SphericalPendulum()
    with pytest.warns(UserWarning, match=r"not a trajectory of plant "
                                         r"'spherical_pendulum': relative dynamics "
                                         r"residual"):
        variation_linearize(plant, _swing_reference(plant, offset=3.0))


def test_eager_check_names_the_plant():
    def acc(t, x, u, params):  # wrong length: checked at t0, not deep inside
        return np.zeros(2)

    plant = ManifoldSystem(ProductSpace([S2("q")]), acc, inputs=3, name="mine")
    with pytest.raises(ValueError, match=r"accelerations of 'mine' must return "
                                         r"shape \(3,\)"):
        variation_linearize(plant, _swing_reference(plant))


def test_verify_s0_shape_and_constraint_direction():
    plant = SphericalPendulum()
    ref = plant.reference(lambda t: np.array([np.sin(t), np.cos(t), 10.0 + 0 * t]),
                          (0.0, 1.0))
    with pytest.raises(ValueError, match=r"s0 must have shape \(6,\) \(a variation"):
        verify_linearization(plant, ref, s0=np.ones(4))
    C0 = plant.space.constraint(ref.state(0.0))
    with pytest.raises(ValueError, match=r"s0 must have a component in N\(C\(t0\)\)"):
        verify_linearization(plant, ref, s0=C0.T @ np.array([1.0, -2.0]))
    with pytest.raises(ValueError, match=r"du must have shape \(3,\)"):
        verify_linearization(plant, ref, du=np.ones(2))


def test_ltv_linearize_keywords():
    sys = ltvsys(np.zeros((2, 2)), np.ones((2, 1)), t_span=(0, 1), name="sys")
    ss = sys.linearize([0.0, 0.0], [0.0], t=0.5, eps=1e-8, copy_names=True)
    assert ss.name == "sys$linearized"
    assert sys.linearize(None, None, 0.5, name="frozen").name == "frozen"
    with pytest.raises(TypeError, match="bogus"):
        sys.linearize([0.0, 0.0], [0.0], t=0.5, bogus=1)
    with pytest.raises(ValueError, match=r"x0 must have shape \(2,\)"):
        sys.linearize(np.zeros(3), [0.0])
    with pytest.raises(ValueError, match="no parameters"):
        sys.linearize(None, None, 0.5, params={"m": 1.0})


@pytest.mark.parametrize("kind", KINDS)
def test_params_overrides_equal_a_plant_built_with_them(kind):
    # variation_matrices(params=) is the model of the plant with those
    # parameters: the same arithmetic as a plant constructed with them
    # (the same accelerations on the same complex steps), to round-off of
    # the models' O(1..1e3) entries (measured 0; bound 1e-12 relative)
    base, other = random_plant(kind, 1), random_plant(kind, 2)
    rng = np.random.default_rng(3)
    x = np.stack([random_state(other.space, rng) for _ in range(4)])
    u = rng.normal(size=(4, other.ninputs))
    A1, B1, C1 = variation_matrices(other, x, u)
    A2, B2, C2 = variation_matrices(base, x, u, params=other.params)
    for M1, M2 in ((A1, A2), (B1, B2)):
        assert np.abs(M1 - M2).max() <= 1e-12 * max(1.0, np.abs(M1).max())
    np.testing.assert_array_equal(C1, C2)
    # and they are checked like the constructor's
    with pytest.raises(ValueError, match="unknown parameter"):
        variation_matrices(base, x, u, params={"nope": 1.0})
