"""Tests of ltvgeo.manifolds: retraction/error consistency, constraints, checks."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.linalg import null_space
from scipy.spatial.transform import Rotation

from ltvgeo import S2, SO3, Euclidean, ProductSpace

EPS = np.logspace(-6, -2, 9)

SPACES = {
    "euclidean": ProductSpace([Euclidean("x", dim=2)]),
    "s2": ProductSpace([S2("q")]),
    "so3": ProductSpace([SO3("R")]),
    "quadload": ProductSpace(
        [Euclidean("x_L", velocity="v_L"), S2("q"), SO3("R")]
    ),
    "chain": ProductSpace([Euclidean("x"), S2("q1"), S2("q2"), SO3("R")]),
}


def random_state(space, rng):
    """A random valid state of ``space`` (velocities of order 1)."""
    parts = []
    for c in space.components:
        if c.kind == "euclidean":
            parts.append(rng.normal(size=2 * c.dim))
        elif c.kind == "s2":
            q = rng.normal(size=3)
            q /= np.linalg.norm(q)
            w = np.cross(q, rng.normal(size=3))
            parts.append(np.concatenate([q, w]))
        else:
            R = Rotation.random(random_state=rng.integers(1 << 31)).as_matrix()
            parts.append(np.concatenate([R.ravel(), rng.normal(size=3)]))
    return np.concatenate(parts)


def random_variation(space, x_d, rng):
    """A random unit variation satisfying the constraints C(x_d) s = 0."""
    C = space.constraint(x_d)
    N = null_space(C) if C.shape[0] else np.eye(space.nerror)
    s = N @ rng.normal(size=N.shape[1])
    return s / np.linalg.norm(s)


def slope(eps, err):
    return np.polyfit(np.log(eps), np.log(err), 1)[0]


@pytest.mark.parametrize("key", list(SPACES))
@given(seed=st.integers(0, 2**31 - 1))
def test_error_inverts_retract_to_second_order(key, seed):
    space = SPACES[key]
    rng = np.random.default_rng(seed)
    x_d = random_state(space, rng)
    s = random_variation(space, x_d, rng)
    res = np.array([np.linalg.norm(space.error(space.retract(x_d, e * s), x_d) - e * s)
                    for e in EPS])
    # Residual is O(eps^2): bounded by C eps^2 plus round-off (1e-15 per entry).
    assert np.all(res <= 50 * EPS**2 + 1e-14), res
    # Fitted order over the points above the round-off floor: >= 2 - 0.1.
    # (A first-order-wrong map fits 1, see the paper-convention test below.)
    # S^2 alone has a genuine, dominant second-order term (projection of omega
    # onto q-perp): its slope is 2 +- 0.1. In products, third-order terms of
    # the other factors may dominate at large eps, so only >= 1.9 is asserted.
    above = res > 1e-13
    if above.sum() >= 3:
        k = slope(EPS[above], res[above])
        assert k >= 1.9, (k, res)
    # On S^2 alone the leading term is the eps^2 one; fit it where it
    # dominates the eps^3 term of e_q (eps <= 1e-4, above round-off).
    small = above & (EPS <= 1e-4)
    if key == "s2" and small.sum() >= 3:
        k = slope(EPS[small], res[small])
        assert abs(k - 2) <= 0.1, (k, res)
    # The retracted state is on the manifold.
    space.validate(space.retract(x_d, 1e-2 * s))


@pytest.mark.parametrize("key", ["so3", "s2", "quadload"])
def test_paper_error_map_is_only_first_order_wrong(key, rng):
    # The paper's transported velocity errors differ from the variation at
    # first order when the reference rotates (errata item 2): slope ~1.
    space = SPACES[key]
    x_d = random_state(space, rng)
    s = random_variation(space, x_d, rng)
    res = np.array([
        np.linalg.norm(space.error(space.retract(x_d, e * s), x_d, convention="paper")
                       - e * s) for e in EPS])
    assert abs(slope(EPS, res) - 1) <= 0.1


@pytest.mark.parametrize("key", list(SPACES))
def test_constraint_of_error_is_second_order(key, rng):
    space = SPACES[key]
    x_d = random_state(space, rng)
    s = random_variation(space, x_d, rng)
    C = space.constraint(x_d)
    assert C.shape == (space.nconstraint, space.nerror)
    res = np.array([np.linalg.norm(C @ space.error(space.retract(x_d, e * s), x_d))
                    for e in EPS])
    assert np.all(res <= 50 * EPS**2 + 1e-14)
    if space.nconstraint:
        assert abs(slope(EPS, res) - 2) <= 0.1


@pytest.mark.parametrize("key", list(SPACES))
def test_tangent_is_derivative_of_retract(key, rng):
    space = SPACES[key]
    x_d = random_state(space, rng)
    s = rng.normal(size=space.nerror)
    C = space.constraint(x_d)
    if C.shape[0]:
        s = random_variation(space, x_d, rng)
    h = 1e-6
    fd = (space.retract(x_d, h * s) - space.retract(x_d, -h * s)) / (2 * h)
    # central difference: error ~ h^2 |third derivative| ~ 1e-11
    assert np.abs(fd - space.tangent(x_d, s)).max() <= 1e-8


def test_batched_maps_match_loops(rng):
    space = SPACES["quadload"]
    X = np.stack([random_state(space, rng) for _ in range(7)])
    S = np.stack([random_variation(space, x, rng) for x in X]) * 0.1
    Xr = space.retract(X, S)
    assert np.allclose(Xr, np.stack([space.retract(x, s) for x, s in zip(X, S)]))
    E = space.error(Xr, X)
    assert np.allclose(E, np.stack([space.error(a, b) for a, b in zip(Xr, X)]))
    C = space.constraint(X)
    assert C.shape == (7, 2, 18)
    assert space.linear_kinematics(X).shape == (7, 18, 18)


def test_labels_and_sizes():
    space = SPACES["quadload"]
    sizes = (space.nstates, space.nerror, space.nvel, space.nconstraint)
    assert sizes == (24, 18, 9, 2)
    assert space.state_labels[:6] == ["x_L[0]", "x_L[1]", "x_L[2]",
                                      "v_L[0]", "v_L[1]", "v_L[2]"]
    assert space.state_labels[12:15] == ["R[0,0]", "R[0,1]", "R[0,2]"]
    assert space.error_labels[6:9] == ["xi[0]", "xi[1]", "xi[2]"]
    assert space.error_labels[-3:] == ["dOmega[0]", "dOmega[1]", "dOmega[2]"]
    assert list(space.velocity_indices) == [3, 4, 5, 9, 10, 11, 21, 22, 23]
    # rotation matrices are flattened row-major
    R = Rotation.random(random_state=3).as_matrix()
    x = np.concatenate([np.zeros(12), R.reshape(9), np.zeros(3)])
    assert np.array_equal(SO3("R").rotation(x[12:]), R)


def test_constraint_rows_are_papers_eq3(rng):
    q = np.array([0.0, 0.0, 1.0])
    w = np.array([1.0, 2.0, 0.0])
    C = S2("q").constraint(np.concatenate([q, w]))
    hat_q = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 0.0]])
    assert np.allclose(C[0], np.r_[q, 0, 0, 0])
    assert np.allclose(C[1], np.r_[-w @ hat_q, q])


def test_project(rng):
    space = SPACES["quadload"]
    x = random_state(space, rng)
    noisy = x + 1e-6 * rng.normal(size=x.shape)
    p = space.project(noisy)
    space.validate(p, tol=1e-12)
    assert np.abs(p - x).max() < 1e-5


@pytest.mark.parametrize(
    "mutate, exc, match",
    [
        (lambda x: x[:-1], ValueError, r"shape \(\.\.\., 24\)"),
        (lambda x: np.where(np.arange(24) == 12, 2.0, x), ValueError, "rotation"),
        (lambda x: np.where(np.arange(24) == 6, 3.0, x), ValueError, "unit vector"),
        (lambda x: np.where(np.arange(24) == 11, 1.0, x), ValueError,
         "orthogonal"),
        (lambda x: np.where(np.arange(24) == 0, np.nan, x), ValueError, "finite"),
        (lambda x: x.astype(str), TypeError, "numeric"),
    ],
)
def test_validate_errors(mutate, exc, match, rng):
    space = SPACES["quadload"]
    x = random_state(space, rng)
    x[6:9] = [0, 0, -1.0]
    x[9:12] = [0.3, 0.2, 0.0]
    with pytest.raises(exc, match=match):
        space.validate(mutate(x), "x0")


def test_bad_construction():
    with pytest.raises(ValueError, match="unique"):
        ProductSpace([S2("q"), S2("q")])
    with pytest.raises(TypeError, match="Component"):
        ProductSpace([S2("q"), "R"])
    with pytest.raises(ValueError, match="dim"):
        Euclidean("x", dim=0)
    with pytest.raises(ValueError, match="convention"):
        SPACES["s2"].error(np.r_[0, 0, 1.0, 0, 0, 0], np.r_[0, 0, 1.0, 0, 0, 0],
                           convention="transported")


def test_label_collision_names_the_component():
    # Euclidean("p") has velocity "dp", which is also the error label of p
    with pytest.raises(ValueError, match=r"repeated labels.*'p' \(velocity 'dp'"):
        ProductSpace([Euclidean("p")])
    with pytest.raises(ValueError, match=r"repeated labels: .*'R\[0,0\]'"):
        ProductSpace([SO3("R"), SO3("R")])
    space = ProductSpace([Euclidean("p", velocity="v")])
    assert space.error_labels[:1] == ["dp[0]"] and space.state_labels[3] == "v[0]"
