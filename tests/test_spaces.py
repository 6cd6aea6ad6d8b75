"""Tests of ltvgeo.spaces: the components' maps, their products, their kernels.

Tolerances: entries are O(1) and each map does O(10-100) flops, so
round-off agreement is asserted at ``ROUND = 1e3 eps`` (2.2e-13); the
first-order consistency of error maps by fitted slopes and a bound
``50 eps²`` per step size (the second-order term's constant is O(1)).
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import null_space
from scipy.spatial.transform import Rotation

from ltvgeo import (
    S1,
    S2,
    SO3,
    Euclidean,
    ProductSpace,
    psi_s2,
    psi_so3,
    s2_error,
    s2_transport,
    so3_error,
    so3_exp,
    so3_log,
    so3_transport,
)

EPS = np.logspace(-6, -2, 9)
ROUND = 1e3 * np.finfo(float).eps

SPACES = {
    "euclidean": ProductSpace([Euclidean("x", dim=2)]),
    "s2": ProductSpace([S2("q")]),
    "so3": ProductSpace([SO3("R")]),
    "s1": ProductSpace([S1("z")]),
    "quadload": ProductSpace(
        [Euclidean("x_L", velocity="v_L"), S2("q"), SO3("R")]
    ),
    "chain": ProductSpace([Euclidean("x"), S2("q1"), S2("q2"), SO3("R"), S1("z")]),
}
QUAD = SPACES["quadload"]  # layout: x_L 0:3, v_L 3:6, q 6:9, ω 9:12, R 12:21, Ω 21:24


def random_state(space, rng, size=()):
    """Valid random states: the exact projection of a Gaussian vector."""
    return space.project(rng.normal(size=size + (space.nstates,)))


def random_variation(space, x_d, rng):
    """A random unit variation satisfying the constraints C(x_d) s = 0."""
    C = space.constraint(x_d)
    N = null_space(C) if C.shape[0] else np.eye(space.nerror)
    s = N @ rng.normal(size=N.shape[1])
    return s / np.linalg.norm(s)


def slope(eps, err):
    return np.polyfit(np.log(eps), np.log(err), 1)[0]


def _factory(i, k):
    return [lambda: Euclidean(f"p{i}", dim=1 + i % 3, velocity=f"v{i}"),
            lambda: S2(f"q{i}"), lambda: SO3(f"R{i}"), lambda: S1(f"z{i}")][k]()


random_spaces = st.lists(st.integers(0, 3), min_size=1, max_size=4).map(
    lambda ks: ProductSpace([_factory(i, k) for i, k in enumerate(ks)]))


# ----------------------------------------------------------------------------
# error maps and the retraction
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("key", list(SPACES))
@settings(max_examples=15)
@given(seed=st.integers(0, 2**31 - 1))
def test_error_inverts_retract_to_second_order(key, seed):
    space = SPACES[key]
    rng = np.random.default_rng(seed)
    x_d = random_state(space, rng)
    s = random_variation(space, x_d, rng)
    for conv in ("consistent", "geodesic"):
        res = np.array([np.linalg.norm(
            space.error(space.retract(x_d, e * s), x_d, convention=conv) - e * s)
            for e in EPS])
        # O(eps²): bounded by C eps² plus round-off
        assert np.all(res <= 50 * EPS**2 + 1e-14), (conv, res)
        above = res > 1e-13
        if above.sum() >= 3:  # a first-order-wrong map fits 1 (paper map below)
            assert slope(EPS[above], res[above]) >= 1.9, (conv, res)
    space.validate(space.retract(x_d, 1e-2 * s))


@pytest.mark.parametrize("key", list(SPACES))
def test_geodesic_error_is_the_exact_inverse_of_retract(key, rng):
    # retract(x_d, log(x, x_d)) = x for any x (not antipodal), also far away
    space = SPACES[key]
    x_d = random_state(space, rng, (50,))
    x = random_state(space, rng, (50,))
    s = space.error(x, x_d, convention="geodesic")
    np.testing.assert_allclose(space.retract(x_d, s), x, atol=ROUND)
    # near the reference it agrees with the consistent map to O(|s|²)... and
    # here to O(|s|³) ~ 1e-12 (both are odd in s on S² and SO(3))
    near = space.retract(x_d, 1e-4 * random_variation(space, x_d[0], rng))
    np.testing.assert_allclose(space.error(near, x_d, convention="geodesic"),
                               space.error(near, x_d), atol=1e-11)


def test_geodesic_error_on_s2_and_so3_is_angle_times_axis(rng):
    q_d = np.array([0.0, 0.0, 1.0])
    for angle in (0.3, 2.0, 3.0):  # beyond 90°, where q_d × q saturates
        q = np.array([np.sin(angle), 0.0, np.cos(angle)])
        s = S2("q").error(np.r_[q, 0, 0, 0], np.r_[q_d, 0, 0, 0],
                          convention="geodesic")
        np.testing.assert_allclose(s[:3], [0.0, angle, 0.0], atol=ROUND)
        R_d = so3_exp(rng.normal(size=3))
        eta = angle * np.array([0.6, 0.0, 0.8])
        x = np.r_[(R_d @ so3_exp(eta)).ravel(), 0, 0, 0]
        x_d = np.r_[R_d.ravel(), 0, 0, 0]
        eta_geo = SO3("R").error(x, x_d, convention="geodesic")[:3]
        np.testing.assert_allclose(eta_geo, eta, atol=ROUND)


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
    s = random_variation(space, x_d, rng)
    h = 1e-6
    fd = (space.retract(x_d, h * s) - space.retract(x_d, -h * s)) / (2 * h)
    # central difference: error ~ h² |third derivative| ~ 1e-12, round-off
    # eps/h ~ 1e-10
    assert np.abs(fd - space.tangent(x_d, s)).max() <= 1e-8


@pytest.mark.parametrize("key", list(SPACES))
def test_linear_kinematics_is_the_derivative_of_the_variation(key, rng):
    # along the flow of the kinematics (accelerations a and a + ε δa), the
    # variation s(t) = error(x(t), x_d(t)) obeys ṡ_conf = A_kin s to first
    # order: compare finite differences of the geodesic error over a short
    # time with the kinematic rows of A
    space = SPACES[key]
    x_d = random_state(space, rng)
    s = 1e-5 * random_variation(space, x_d, rng)
    x = space.retract(x_d, s)
    acc = np.zeros(space.nvel)
    h = 1e-5

    def flow(y):  # one explicit step of the kinematics with zero acceleration
        return space.act(y, h * space.algebra(y, acc))

    ds = (space.error(flow(x), flow(x_d), convention="geodesic")
          - space.error(x, x_d, convention="geodesic")) / h
    conf = np.concatenate([np.arange(o["s"].start, o["s"].start + c.nvel)
                           for c, o in zip(space.components, space._offsets)])
    pred = space.linear_kinematics(x_d) @ s
    # residual O(|s|² + h |s|) ~ 1e-10 relative to |s| = 1e-5
    np.testing.assert_allclose(ds[conf], pred[conf], atol=1e-9)


# ----------------------------------------------------------------------------
# the integrator hooks
# ----------------------------------------------------------------------------
def test_group_action_matches_exponential_formulas(rng):
    # positions and velocities additively, q <- exp(ŵ) q, R <- R exp(Ŵ)
    y0 = random_state(QUAD, rng, (3,))
    th = rng.normal(size=(3, 18))
    y = QUAD.act(y0, th)
    np.testing.assert_allclose(y[:, 0:6], y0[:, 0:6] + th[:, 0:6], atol=ROUND)
    np.testing.assert_allclose(
        y[:, 6:9], np.einsum("bij,bj->bi", so3_exp(th[:, 6:9]), y0[:, 6:9]),
        atol=ROUND)
    np.testing.assert_allclose(y[:, 9:12], y0[:, 9:12] + th[:, 9:12], atol=ROUND)
    R0 = y0[:, 12:21].reshape(-1, 3, 3)
    np.testing.assert_allclose(y[:, 12:21].reshape(-1, 3, 3),
                               R0 @ so3_exp(th[:, 12:15]), atol=ROUND)
    np.testing.assert_allclose(y[:, 21:24], y0[:, 21:24] + th[:, 15:18], atol=ROUND)
    # the planar rotation: z <- Rot(φ) z, ω <- ω + δω
    z = np.array([0.6, 0.8, 0.1])
    c, s = np.cos(0.7), np.sin(0.7)
    np.testing.assert_allclose(S1("z").act(z, [0.7, 0.2]),
                               [c * 0.6 - s * 0.8, s * 0.6 + c * 0.8, 0.3], atol=ROUND)


def test_closed_form_dexpinv_inverts_the_exponential(rng):
    # right action R exp(θ): θ̇ = dexp⁻¹_θ(W) means exp(θ + ε θ̇) = exp(θ)
    # exp(ε Ŵ) + O(ε²); left action (S²): exp(θ + ε θ̇) = exp(ε Ŵ) exp(θ).
    # Central differences leave O(ε²) ~ 1e-12 (ε = 1e-6); the angles cover
    # the series branch (|θ|² < 1e-2) and large rotations up to 3 rad
    eps = 1e-6
    for scale in (1e-9, 0.05, 0.099, 0.2, 1.0, 3.0):
        th = rng.normal(size=3)
        th *= scale / np.linalg.norm(th)
        W = rng.normal(size=3)
        for comp, left in ((SO3("R"), False), (S2("q"), True)):
            d = comp.dexpinv(np.r_[th, 0, 0, 0], np.r_[W, 1.0, 2.0, 3.0])
            np.testing.assert_array_equal(d[3:], [1.0, 2.0, 3.0])
            if left:
                want = so3_exp(eps * W) @ so3_exp(th) - so3_exp(-eps * W) @ so3_exp(th)
            else:
                want = so3_exp(th) @ so3_exp(eps * W) - so3_exp(th) @ so3_exp(-eps * W)
            got = so3_exp(th + eps * d[:3]) - so3_exp(th - eps * d[:3])
            np.testing.assert_allclose(got / (2 * eps), want / (2 * eps), atol=1e-8)


def test_truncated_dexpinv_is_fourth_order_accurate(rng):
    # dexp⁻¹ = a ∓ ½ θ×a + 1/12 θ×(θ×a) + O(|θ|⁴ |a|): the truncation error
    # falls like |θ|⁴ (fitted slope 4 ± 0.1)
    a = np.r_[rng.normal(size=3), 0, 0, 0]
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    scales = np.logspace(-2, -0.5, 6)
    err = [np.abs(SO3("R").dexpinv(np.r_[k * d, 0, 0, 0], a)
                  - SO3("R").dexpinv(np.r_[k * d, 0, 0, 0], a, exact=False)).max()
           for k in scales]
    assert abs(slope(scales, err) - 4) < 0.1, err


@pytest.mark.parametrize("key", list(SPACES))
def test_algebra_generates_the_kinematics(key, rng):
    # d/dh exp(h f(x))·x at h = 0 is the vector field (kinematics, accelerations)
    space = SPACES[key]
    x = random_state(space, rng)
    acc = rng.normal(size=space.nvel)
    f = space.algebra(x, acc)
    h = 1e-6
    fd = (space.act(x, h * f) - space.act(x, -h * f)) / (2 * h)
    # central difference O(h²) plus round-off eps/h ~ 1e-10
    np.testing.assert_allclose(fd, space.vector_field(x, acc), atol=1e-8)


@pytest.mark.parametrize("key", list(SPACES))
def test_renormalize_is_cheap_projection(key, rng):
    space = SPACES[key]
    x = random_state(space, rng, (20,))
    # the identity on valid states (to round-off) ...
    np.testing.assert_allclose(space.renormalize(x), x, atol=ROUND)
    # ... and, for states off the manifold by d, within O(d²) of the exact
    # projection (one Newton–Schulz step, a normalization): d = 1e-6 gives
    # ~1e-12
    noisy = x + 1e-6 * rng.normal(size=x.shape)
    np.testing.assert_allclose(space.renormalize(noisy), space.project(noisy),
                               atol=1e-11)


def test_project_is_the_nearest_point(rng):
    x = random_state(QUAD, rng)
    noisy = x + 1e-6 * rng.normal(size=x.shape)
    p = QUAD.project(noisy)
    QUAD.validate(p, tol=1e-12)
    assert np.abs(p - x).max() < 1e-5
    # a reflection-like matrix goes to the nearest *rotation* (det +1)
    M = np.diag([1.0, 1.0, -0.9])
    R = SO3("R").project(np.r_[M.ravel(), 0, 0, 0])[:9].reshape(3, 3)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=ROUND)
    # the nearest rotation of diag(1, 1, -0.9) is a rotation by π about an
    # axis in the plane of the first two: its distance is the minimum over
    # a random sample of rotations
    d = np.linalg.norm(R - M)
    others = Rotation.random(2000, random_state=1).as_matrix()
    assert d <= np.linalg.norm(others - M, axis=(1, 2)).min() + 1e-12


def test_scale_marks_angles_one_and_magnitudes_elsewhere(rng):
    x = random_state(QUAD, rng)
    sc = QUAD.scale(x)
    np.testing.assert_array_equal(sc[:6], np.abs(x[:6]))
    np.testing.assert_array_equal(sc[6:9], 1.0)
    np.testing.assert_array_equal(sc[9:12], np.abs(x[9:12]))
    np.testing.assert_array_equal(sc[12:15], 1.0)
    np.testing.assert_array_equal(sc[15:18], np.abs(x[21:24]))


@settings(max_examples=25)
@given(space=random_spaces, seed=st.integers(0, 2**32 - 1))
def test_single_state_kernels_equal_batch_kernels(space, seed):
    # one implementation, two evaluations: Python floats for a single state,
    # vectorized blocks for a batch; same formulas, so round-off agreement
    rng = np.random.default_rng(seed)
    x = random_state(space, rng, (3,))
    xd = random_state(space, rng, (3,))
    th = rng.normal(size=(3, space.nerror)) * 0.3
    th[1] *= 1e-3  # series branch of dexp⁻¹
    a = rng.normal(size=(3, space.nerror))
    acc = rng.normal(size=(3, space.nvel))
    maps = {
        "act": lambda i: space.act(x[i], th[i]),
        "retract": lambda i: space.retract(xd[i], th[i]),
        "dexpinv": lambda i: space.dexpinv(th[i], a[i]),
        "dexpinv_trunc": lambda i: space.dexpinv(th[i], a[i], exact=False),
        "algebra": lambda i: space.algebra(x[i], acc[i]),
        "renormalize": lambda i: space.renormalize(x[i]),
        "scale": lambda i: space.scale(x[i]),
        "vector_field": lambda i: space.vector_field(x[i], acc[i]),
    }
    for conv in ("consistent", "paper", "geodesic"):
        maps["error_" + conv] = lambda i, c=conv: space.error(x[i], xd[i], convention=c)
    for name, fn in maps.items():
        batch = fn(slice(None))
        for i in range(3):
            np.testing.assert_allclose(fn(i), batch[i], atol=ROUND, err_msg=name)
    one = space.metrics(x[0], xd[0])
    for k, v in space.metrics(x, xd).items():
        np.testing.assert_allclose(one[k], v[0], atol=ROUND, err_msg=k)


@settings(max_examples=25)
@given(space=random_spaces, seed=st.integers(0, 2**32 - 1))
def test_product_composes_its_components(space, seed):
    # every map of the product is the components' maps on their slices
    rng = np.random.default_rng(seed)
    x, xd = random_state(space, rng, (2,)), random_state(space, rng, (2,))
    th = rng.normal(size=(2, space.nerror))
    e = space.error(x, xd, convention="paper")
    y = space.act(x, th)
    for c, o in zip(space.components, space._offsets):
        np.testing.assert_allclose(y[:, o["x"]], c.act(x[:, o["x"]], th[:, o["s"]]),
                                   atol=ROUND)
        np.testing.assert_allclose(
            e[:, o["s"]], c.error(x[:, o["x"]], xd[:, o["x"]], convention="paper"),
            atol=ROUND)


def test_batched_maps_match_loops(rng):
    X = random_state(QUAD, rng, (7,))
    S = np.stack([random_variation(QUAD, x, rng) for x in X]) * 0.1
    Xr = QUAD.retract(X, S)
    assert np.allclose(Xr, np.stack([QUAD.retract(x, s) for x, s in zip(X, S)]))
    E = QUAD.error(Xr, X)
    assert np.allclose(E, np.stack([QUAD.error(a, b) for a, b in zip(Xr, X)]))
    assert QUAD.constraint(X).shape == (7, 2, 18)
    assert QUAD.linear_kinematics(X).shape == (7, 18, 18)
    # leading axes broadcast: one reference against a (2, 7) grid of states
    E2 = QUAD.error(np.stack([Xr, Xr]), X[0])
    assert E2.shape == (2, 7, 18)
    np.testing.assert_allclose(E2[1, 3], QUAD.error(Xr[3], X[0]), atol=ROUND)


def test_interpolate_along_geodesics(rng):
    x_d, x = random_state(QUAD, rng), random_state(QUAD, rng)
    X = QUAD.interpolate(x_d, x, [0.0, 0.5, 1.0])
    assert X.shape == (3, 24)
    np.testing.assert_allclose(X[0], x_d, atol=ROUND)
    np.testing.assert_allclose(X[2], x, atol=ROUND)
    # halfway on SO(3): R_d exp(½ log(R_dᵀR)); positions halfway
    R_d, R = x_d[12:21].reshape(3, 3), x[12:21].reshape(3, 3)
    half = R_d @ so3_exp(0.5 * so3_log(R_d.T @ R))
    np.testing.assert_allclose(X[1, 12:21].reshape(3, 3), half, atol=ROUND)
    np.testing.assert_allclose(X[1, :3], 0.5 * (x_d[:3] + x[:3]), atol=ROUND)
    # halfway on S²: the angle to either end is half the angle between them
    ang = np.arccos(np.clip(x_d[6:9] @ x[6:9], -1, 1))
    assert np.arccos(np.clip(X[1, 6:9] @ x[6:9], -1, 1)) == pytest.approx(ang / 2)
    with pytest.raises(ValueError, match="alpha"):
        QUAD.interpolate(x_d, x, np.ones((2, 2)))


def test_metrics_equal_geometry_functions(rng):
    # the paper's e_R, e_Ω, Ψ_R (eq. (2)), e_q, e_ω, Ψ_q (eq. (4)), e_x, e_v
    x, xd = random_state(QUAD, rng, (5,)), random_state(QUAD, rng, (5,))
    m = QUAD.metrics(x, xd)
    R, Rd = x[:, 12:21].reshape(-1, 3, 3), xd[:, 12:21].reshape(-1, 3, 3)
    q, qd = x[:, 6:9], xd[:, 6:9]
    want = {"e_R": so3_error(R, Rd), "psi_R": psi_so3(R, Rd),
            "e_Omega": x[:, 21:] - so3_transport(R, Rd, xd[:, 21:]),
            "e_q": s2_error(q, qd), "psi_q": psi_s2(q, qd),
            "e_omega": x[:, 9:12] - s2_transport(q, xd[:, 9:12]),
            "e_x": x[:, :3] - xd[:, :3], "e_v": x[:, 3:6] - xd[:, 3:6]}
    assert set(m) == set(want)
    for k in want:
        np.testing.assert_allclose(m[k], want[k], atol=ROUND, err_msg=k)
    # several components of one kind: keys carry the component name
    keys = [k for _, _, k in SPACES["chain"].metric_keys()]
    assert "psi_q_q1" in keys and "psi_q_q2" in keys and "psi_R" in keys
    assert "psi_theta" in keys and "e_x" in keys


# ----------------------------------------------------------------------------
# labels, sizes, checks
# ----------------------------------------------------------------------------
def test_labels_and_sizes():
    sizes = (QUAD.nstates, QUAD.nerror, QUAD.nvel, QUAD.nconstraint)
    assert sizes == (24, 18, 9, 2)
    assert QUAD.state_labels[:6] == ["x_L[0]", "x_L[1]", "x_L[2]",
                                     "v_L[0]", "v_L[1]", "v_L[2]"]
    assert QUAD.state_labels[12:15] == ["R[0,0]", "R[0,1]", "R[0,2]"]
    assert QUAD.error_labels[6:9] == ["xi[0]", "xi[1]", "xi[2]"]
    assert QUAD.error_labels[-3:] == ["dOmega[0]", "dOmega[1]", "dOmega[2]"]
    assert list(QUAD.velocity_indices) == [3, 4, 5, 9, 10, 11, 21, 22, 23]
    assert str(SPACES["chain"]) == "R^3[x] x S2[q1] x S2[q2] x SO(3)[R] x S1[z]"
    # rotation matrices are flattened row-major
    R = Rotation.random(random_state=3).as_matrix()
    x = np.concatenate([np.zeros(12), R.reshape(9), np.zeros(3)])
    assert np.array_equal(SO3("R").rotation(x[12:]), R)
    s1 = SPACES["s1"]
    assert (s1.nstates, s1.nerror, s1.nconstraint) == (3, 2, 0)


def test_constraint_rows_are_papers_eq3():
    q = np.array([0.0, 0.0, 1.0])
    w = np.array([1.0, 2.0, 0.0])
    C = S2("q").constraint(np.concatenate([q, w]))
    hat_q = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 0.0]])
    assert np.allclose(C[0], np.r_[q, 0, 0, 0])
    assert np.allclose(C[1], np.r_[-w @ hat_q, q])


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
    x = random_state(QUAD, rng)
    x[6:9] = [0, 0, -1.0]
    x[9:12] = [0.3, 0.2, 0.0]
    with pytest.raises(exc, match=match):
        QUAD.validate(mutate(x), "x0")
    with pytest.raises(ValueError, match="unit vector in R"):
        SPACES["s1"].validate([1.0, 1.0, 0.0])


def test_bad_construction():
    with pytest.raises(ValueError, match="unique"):
        ProductSpace([S2("q"), S2("q")])
    with pytest.raises(TypeError, match="Component"):
        ProductSpace([S2("q"), "R"])
    with pytest.raises(ValueError, match="dim"):
        Euclidean("x", dim=0)
    with pytest.raises(TypeError, match="dim"):
        Euclidean("x", dim=2.5)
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


def test_deprecated_manifolds_module_reexports():
    from ltvgeo import manifolds

    assert manifolds.ProductSpace is ProductSpace and manifolds.S2 is S2
