"""The quadrotor-load accelerations: one compiled kernel for every shape.

The kernel (``quadrotor_load._accelerations_kernel``) serves one real state,
the complex step's batch and the studies' batches. It is checked against
its Python original and against the numpy formula it replaced (kept here
as the reference), in the shapes and dtypes the package uses.
"""

import numpy as np
import pytest

from ltvgeo import QuadrotorLoad
from ltvgeo.linearize import variation_matrices
from ltvgeo.systems import quadrotor_load as ql

EPS = np.finfo(float).eps
FULL_J = [[2.3e-3, 1e-4, -2e-4], [1e-4, 2.4e-3, 3e-4], [-2e-4, 3e-4, 4e-3]]


def _array_formula(x, u, p):
    """The accelerations as the package computed them before the kernel:
    batch-first numpy (``np.cross`` order, ``@`` for the inertia)."""
    mQ, mL, L, g, J = p["mQ"], p["mL"], p["L"], p["g"], p["J"]
    q, w, W = x[..., 6:9], x[..., 9:12], x[..., 21:24]
    F = u[..., 0:1] * x[..., 14:21:3]
    JW = W @ J.T
    qdot = np.stack([w[..., 1] * q[..., 2] - w[..., 2] * q[..., 1],
                     w[..., 2] * q[..., 0] - w[..., 0] * q[..., 2],
                     w[..., 0] * q[..., 1] - w[..., 1] * q[..., 0]], -1)
    Fq = np.stack([F[..., 1] * q[..., 2] - F[..., 2] * q[..., 1],
                   F[..., 2] * q[..., 0] - F[..., 0] * q[..., 2],
                   F[..., 0] * q[..., 1] - F[..., 1] * q[..., 0]], -1)
    WJW = np.stack([W[..., 1] * JW[..., 2] - W[..., 2] * JW[..., 1],
                    W[..., 2] * JW[..., 0] - W[..., 0] * JW[..., 2],
                    W[..., 0] * JW[..., 1] - W[..., 1] * JW[..., 0]], -1)

    def dot(a, b):
        ab = a * b
        return (ab[..., 0] + ab[..., 1] + ab[..., 2])[..., None]

    vdot = (dot(q, F) - mQ * L * dot(qdot, qdot)) * q / (mQ + mL) \
        - g * np.array([0.0, 0.0, 1.0])
    Wdot = (u[..., 1:4] - WJW) @ np.linalg.inv(J).T
    return np.concatenate([vdot, Fq / (mQ * L), Wdot], axis=-1)


def _states(rng, n):
    return 3 * rng.normal(size=(n, 24)), 5 * rng.normal(size=(n, 4))


def _rel(a, b):
    """Largest difference in units of the largest entry, real and imaginary
    parts separately (the complex step's imaginary parts are ~1e-30)."""
    def part(x, y):
        return np.abs(x - y).max() / max(np.abs(y).max(), np.finfo(float).tiny)
    return max(part(a.real, b.real), part(np.imag(a), np.imag(b)))


def test_compiled_kernel_equals_its_python_original(rng):
    # the same IEEE operations in the same order: real results are equal to
    # the last bit. Complex: numba divides a complex by a real correctly
    # rounded, numpy's complex division multiplies by the rounded
    # reciprocal, so the entries divided by the masses (v̇_L, ω̇) may differ
    # by 1-2 ulp in each part: 2 eps of each part's largest entry.
    c = ql._parameters(QuadrotorLoad(J=FULL_J).params, ())
    X, U = _states(rng, 7)
    X, U = np.ascontiguousarray(X.T), np.ascontiguousarray(U.T)  # entries first
    kernel = ql._accelerations_kernel
    got, want = np.empty((9, 7)), np.empty((9, 7))
    kernel(X, U, c, got)
    kernel.py_func(X, U, c, want)
    assert np.array_equal(got, want)
    Xc = X + 1e-30j * rng.normal(size=X.shape)
    Uc = U + 1e-30j * rng.normal(size=U.shape)
    got, want = np.empty((9, 7), complex), np.empty((9, 7), complex)
    kernel(Xc, Uc, c, got)
    kernel.py_func(Xc, Uc, c, want)
    assert np.array_equal(got[6:], want[6:])  # no division: bit-equal
    assert _rel(got, want) <= 2 * EPS


@pytest.mark.parametrize("J", [None, FULL_J], ids=["diagonal J", "full J"])
def test_kernel_equals_the_array_formula(rng, J):
    # One real state and a real batch: the same operations as the array
    # formula; with a diagonal J (products with exact zeros) equal to the
    # bit, with a full J the formula's BLAS products may sum in another
    # order (1-2 roundings, twice in sequence): 8 eps of the largest entry.
    # The complex step: the complex divisions round differently (see the
    # test above): 8 eps of each part's largest entry.
    plant = QuadrotorLoad() if J is None else QuadrotorLoad(J=J)
    p = plant.params
    X, U = _states(rng, 50)
    want = _array_formula(X, U, p)
    batch = plant.acceleration(np.zeros(50), X, U)
    single = np.array([plant.acceleration(0.0, x, u) for x, u in zip(X, U)])
    assert np.array_equal(single, batch)  # one kernel, row by row
    if J is None:
        assert np.array_equal(batch, want)
    else:
        assert _rel(batch, want) <= 8 * EPS
    Xc = X[:18] + 1e-30j * rng.normal(size=(18, 24))  # the filter's shapes
    acc = plant.acceleration_function()
    assert _rel(acc(0.0, Xc, U[:18]), _array_formula(Xc, U[:18], p)) <= 8 * EPS


def test_batch_shapes_and_dtypes(rng):
    # leading axes, broadcast inputs, transposed (non-contiguous) rows and
    # integer inputs all reach the one kernel; equal to the row-by-row
    # values to the bit (the same kernel on the same rows)
    plant = QuadrotorLoad()
    X, U = _states(rng, 6)
    rows = plant.acceleration(np.zeros(6), X, U)
    got = plant.acceleration(np.zeros((2, 3)), X.reshape(2, 3, 24), U.reshape(2, 3, 4))
    assert got.shape == (2, 3, 9) and np.array_equal(got.reshape(6, 9), rows)
    acc = plant.acceleration_function()
    assert np.array_equal(acc(0.0, np.ascontiguousarray(X.T).T, U), rows)
    one = plant.acceleration(np.zeros(6), X, U[0])
    tiled = plant.acceleration(np.zeros(6), X, np.tile(U[0], (6, 1)))
    assert np.array_equal(one, tiled)
    ui = np.array([7, 0, 1, -1])
    assert np.array_equal(plant.acceleration(0.0, X[0], ui),
                          plant.acceleration(0.0, X[0], ui.astype(float)))
    assert plant.acceleration(0.0, X[0] + 0j, U[0]).dtype == complex


def test_member_parameters_equal_single_plants(rng):
    # one parameter row per member (a leading batch axis): each member equal
    # to the bit to the plant built with its parameters
    X, U = _states(rng, 3)
    plants = [QuadrotorLoad(), QuadrotorLoad(mQ=0.7, L=0.8, J=FULL_J),
              QuadrotorLoad(mL=0.2, g=9.0)]
    stacked = {k: np.stack([np.asarray(p.params[k], dtype=float) for p in plants])
               for k in ("mQ", "mL", "L", "g", "J")}
    got = plants[0].acceleration(np.zeros(3), X, U, stacked)
    for k, plant in enumerate(plants):
        assert np.array_equal(got[k], plant.acceleration(0.0, X[k], U[k]))
    # with a direction axis behind the member axis (a complex step per member)
    Xd = np.stack([X, X + 1e-3], axis=1)
    got = plants[0].acceleration(np.zeros((3, 2)), Xd, U[:, None], stacked)
    for k, plant in enumerate(plants):
        assert np.array_equal(got[k, 1], plant.acceleration(0.0, Xd[k, 1], U[k]))


def test_complex_step_model_equals_the_analytic_model(rng):
    # the automatic linearization through the kernel against the plant's
    # closed-form variation matrices (paper eq. (7), errata 8) at random
    # states on the manifold: complex-step derivatives are exact to
    # round-off, 1e-12 of the entries' scale covers the ~1e3 condition of
    # the attitude rows (J⁻¹ ~ 4e2)
    plant = QuadrotorLoad(J=FULL_J)
    space = plant.space
    x = space.project(space.retract(space.project(rng.normal(size=24)),
                                    rng.normal(size=18)))
    u = np.array([6.0, 0.01, -0.02, 0.005])
    A, B = variation_matrices(plant, x, u)[:2]
    Aa, Ba, _ = plant.variation_matrices(x, u)
    assert np.abs(A - Aa).max() <= 1e-12 * np.abs(Aa).max()
    assert np.abs(B - Ba).max() <= 1e-12 * np.abs(Ba).max()
