"""Tests of ltvgeo.ManifoldSystem."""

import control
import numpy as np
import pytest

from ltvgeo import S2, SO3, Euclidean, ManifoldSystem, ProductSpace, hat

J = np.array([[1.0, 0.1, 0.0], [0.1, 2.0, 0.2], [0.0, 0.2, 3.0]])
EPS = np.finfo(float).eps


def rigid_body_acc(t, x, u, params):
    W = x[9:12]
    return np.linalg.solve(params["J"], u - np.cross(W, params["J"] @ W))


def make_body():
    return ManifoldSystem(ProductSpace([SO3("R")]), rigid_body_acc,
                          inputs=["M[0]", "M[1]", "M[2]"], params={"J": J},
                          name="body")


def test_names_and_sizes():
    body = make_body()
    assert body.nstates == 12 and body.ninputs == 3 and body.noutputs == 12
    assert body.state_labels[:2] == ["R[0,0]", "R[0,1]"]
    assert body.state_labels[9:] == ["Omega[0]", "Omega[1]", "Omega[2]"]
    assert body.input_labels == ["M[0]", "M[1]", "M[2]"]
    assert ManifoldSystem(ProductSpace([S2("q")]), lambda t, x, u, p: 0 * x[3:],
                          inputs=2).input_labels == ["u[0]", "u[1]"]


def test_update_is_kinematics_plus_accelerations(rng):
    body = make_body()
    R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    R *= np.sign(np.linalg.det(R))
    W = rng.normal(size=3)
    u = rng.normal(size=3)
    x = np.r_[R.ravel(), W]
    xdot = body.dynamics(0.0, x, u)
    assert np.allclose(xdot[:9], (R @ hat(W)).ravel(), atol=1e-14)
    assert np.allclose(J @ xdot[9:] + np.cross(W, J @ W), u, atol=1e-13)


def test_input_output_response_conserves_invariants(rng):
    # Torque-free rigid body: kinetic energy and |J Omega| are conserved.
    body = make_body()
    x0 = np.r_[np.eye(3).ravel(), 0.3, -1.0, 0.5]
    T = np.linspace(0, 5, 51)
    resp = control.input_output_response(body, T, 0, x0,
                                         solve_ivp_kwargs=dict(rtol=1e-10, atol=1e-12))
    W = resp.states[9:].T
    energy = 0.5 * np.einsum("ni,ij,nj->n", W, J, W)
    # integrator tolerance 1e-10 relative over 50 steps
    assert np.abs(energy - energy[0]).max() < 1e-8
    assert resp.states.shape == (12, 51)
    assert list(resp.state_labels) == body.state_labels


def test_batched_acceleration_matches_pointwise(rng):
    body = make_body()
    X = rng.normal(size=(4, 12))
    U = rng.normal(size=(4, 3))
    A = body.acceleration(np.zeros(4), X, U)
    assert A.shape == (4, 3)
    assert np.allclose(A[2], body.acceleration(0.0, X[2], U[2]))
    # complex arguments pass through (needed by the complex-step linearization)
    Ac = body.acceleration(0.0, X[0] + 1e-30j * X[1], U[0])
    assert np.iscomplexobj(Ac)


def test_vectorized_flag(rng):
    def acc(t, x, u, params):
        return u - x[..., 3:]

    sys = ManifoldSystem(ProductSpace([Euclidean("x")]), acc, inputs=3,
                         vectorized=True)
    X, U = rng.normal(size=(5, 6)), rng.normal(size=(5, 3))
    assert np.allclose(sys.acceleration(np.zeros(5), X, U), U - X[:, 3:])
    assert np.allclose(sys.vector_field(0.0, X, U)[:, :3], X[:, 3:])


def test_bad_accelerations_shape():
    sys = ManifoldSystem(ProductSpace([SO3("R")]), lambda t, x, u, p: np.zeros(4),
                         inputs=3, name="bad")
    with pytest.raises(ValueError, match=r"must return shape \(3,\).*got \(4,\)"):
        sys.dynamics(0.0, np.r_[np.eye(3).ravel(), 0, 0, 0], np.zeros(3))


def test_bad_construction():
    space = ProductSpace([SO3("R")])
    with pytest.raises(TypeError, match="ProductSpace"):
        ManifoldSystem([SO3("R")], rigid_body_acc, inputs=3)
    with pytest.raises(TypeError, match="callable"):
        ManifoldSystem(space, None, inputs=3)
    with pytest.raises(TypeError, match="inputs"):
        ManifoldSystem(space, rigid_body_acc, inputs="M")
    with pytest.raises(ValueError, match="inputs"):
        ManifoldSystem(space, rigid_body_acc, inputs=-1)


def test_check_params_uses_the_plants_validators():
    from ltvgeo import Pendulum3D, QuadrotorLoad, SphericalPendulum

    sp = SphericalPendulum()
    assert sp.check_params({"m": np.float32(2)}) == {"m": 2.0}
    with pytest.raises(ValueError, match=r"params\['m'\] must be a finite positive"):
        sp.check_params({"m": -1})
    with pytest.raises(TypeError, match=r"params\['m'\] must be a real number"):
        sp.check_params({"m": "abc"})
    with pytest.raises(ValueError, match=r"unknown parameter 'M'.*\['g', 'l', 'm'\]"):
        sp.check_params({"M": 1.0})
    with pytest.raises(ValueError, match=r"params\['J'\] must be positive definite"):
        QuadrotorLoad().check_params({"J": -np.eye(3)})
    with pytest.raises(ValueError, match="rho"):
        Pendulum3D().check_params({"rho": [1.0, 2.0]})
    # constructors use the same checks, naming the keyword
    with pytest.raises(ValueError, match="^m must be a finite positive"):
        SphericalPendulum(m=-1)
    # a user plant without validators: any str-keyed dict
    body = make_body()
    got = body.check_params({"J": 2 * J, "extra": 1})
    assert set(got) == {"J", "extra"} and got["J"][0, 0] == 2.0
    with pytest.raises(TypeError, match="keys must be str"):
        body.check_params({1: 2})
    assert body.resolve_params({"J": 2 * J})["J"][0, 0] == 2.0
    assert body.resolve_params()["J"] is body.params["J"]


def test_acceleration_function_equals_acceleration(rng):
    body = make_body()
    X, U = rng.normal(size=(4, 12)), rng.normal(size=(4, 3))
    acc = body.acceleration_function({"J": 2 * J})
    want = body.acceleration(np.zeros(4), X, U, {"J": 2 * J})
    np.testing.assert_allclose(acc(0.0, X, U), want, atol=1e-14)
    np.testing.assert_allclose(acc(0.0, X[1], U[1]), want[1], atol=1e-14)
    vec = ManifoldSystem(ProductSpace([Euclidean("x")]),
                         lambda t, x, u, p: u - p["c"] * x[..., 3:], inputs=3,
                         params={"c": 0.5}, vectorized=True)
    Xe, Ue = rng.normal(size=(5, 6)), rng.normal(size=(5, 3))
    want = Ue - 0.5 * Xe[:, 3:]  # the same two operations: equal to the bit
    assert np.array_equal(vec.acceleration_function()(1.0, Xe, Ue), want)


def test_quadrotor_load_single_state_kernel_equals_the_array_formula(rng):
    # one real state and a batch go through the plant's compiled kernel in
    # different layouts (a vector, (24, B) entry rows): the same operations in
    # the same order, so with a diagonal J the results are identical bit for
    # bit; with a full J the budget of the former array formula is kept (its
    # products' sums ordered by BLAS: 8 eps of the largest entry).
    from ltvgeo import QuadrotorLoad

    full = [[2.3e-3, 1e-4, -2e-4], [1e-4, 2.4e-3, 3e-4], [-2e-4, 3e-4, 4e-3]]
    for plant, exact in ((QuadrotorLoad(), True), (QuadrotorLoad(J=full), False)):
        X, U = 3 * rng.normal(size=(50, 24)), 5 * rng.normal(size=(50, 4))
        batch = plant.acceleration(np.zeros(50), X, U)
        single = np.array([plant.acceleration(0.0, x, u) for x, u in zip(X, U)])
        if exact:
            assert np.array_equal(single, batch)
        else:
            assert np.abs(single - batch).max() <= 8 * EPS * np.abs(batch).max()
