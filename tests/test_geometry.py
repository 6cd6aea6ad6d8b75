"""Tests of ltvgeo.geometry against scipy.spatial.transform.Rotation."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from ltvgeo import (
    check_rotation,
    check_unit,
    hat,
    is_rotation,
    is_unit,
    psi_s2,
    psi_so3,
    s2_error,
    s2_transport,
    so3_error,
    so3_exp,
    so3_log,
    so3_transport,
    vee,
)

# Round-off tolerance: entries are O(1) and each formula does O(10) flops.
TOL = 1e-14 * 10
EPS = np.finfo(float).eps

finite = st.floats(-10, 10, allow_nan=False, width=64)
vec3 = arrays(np.float64, (3,), elements=finite)
batch_vec3 = st.integers(1, 50).flatmap(
    lambda n: arrays(np.float64, (n, 3), elements=finite)
)
unit_axes = vec3.filter(lambda v: np.linalg.norm(v) > 1e-3).map(
    lambda v: v / np.linalg.norm(v)
)
# Angles near the singular points of exp/log: within 1e-8 of 0 and of pi.
special_angle = st.one_of(
    st.floats(0, 1e-8),
    st.floats(np.pi - 1e-8, np.pi),
    st.floats(0, np.pi),
)


@given(batch_vec3)
def test_hat_vee_cross(v):
    y = v[::-1].copy()
    assert np.allclose(hat(v) @ y[..., None], np.cross(v, y)[..., None], atol=1e-12)
    assert np.array_equal(vee(hat(v)), v)
    H = hat(v)
    assert np.array_equal(H, -np.swapaxes(H, -1, -2))


@given(batch_vec3)
def test_so3_exp_matches_scipy(w):
    R_ref = Rotation.from_rotvec(w).as_matrix()
    # Rodrigues at angles up to 17 rad: entries O(1), round-off ~1e-15.
    assert np.abs(so3_exp(w) - R_ref).max() <= TOL


@given(unit_axes, special_angle)
def test_so3_log_matches_scipy_near_singular_angles(axis, theta):
    w = axis * theta
    R = Rotation.from_rotvec(w).as_matrix()
    log = so3_log(R)
    ref = Rotation.from_matrix(R).as_rotvec()
    # Near pi both w and -w (mod 2 pi) are logarithms; compare the rotation
    # and the angle, and the vector itself away from pi.
    assert np.abs(so3_exp(log) - R).max() <= TOL
    assert abs(np.linalg.norm(log) - np.linalg.norm(ref)) <= TOL
    if theta < np.pi - 1e-6:
        assert np.abs(log - ref).max() <= TOL


def test_so3_log_thousands_of_random_rotations():
    rots = Rotation.random(5000, random_state=7)
    R = rots.as_matrix()
    assert np.abs(so3_log(R) - rots.as_rotvec()).max() <= 1e-13
    assert np.abs(so3_exp(so3_log(R)) - R).max() <= 1e-14


def test_so3_exp_small_angle_series_is_exact():
    # At theta ~ 1e-9 the closed form loses digits; the series must not.
    w = np.array([1e-9, -2e-9, 0.5e-9])
    R = so3_exp(w)
    # a few eps at scale 1 (entries of R), a few eps at scale |w| ~ 2e-9
    assert np.abs(R - Rotation.from_rotvec(w).as_matrix()).max() <= 4 * EPS
    assert np.abs(so3_log(R) - w).max() <= 4 * EPS * np.abs(w).max() + 4 * EPS ** 2


def test_so3_exp_complex_step_derivative():
    # so3_exp is analytic: complex step gives d/de exp((w + e v)^) exactly.
    w = np.array([0.3, -0.4, 1.1])
    v = np.array([0.2, 0.5, -0.1])
    h = 1e-30
    d_cs = so3_exp(w + 1j * h * v).imag / h
    e = 1e-6
    d_fd = (so3_exp(w + e * v) - so3_exp(w - e * v)) / (2 * e)
    assert np.abs(d_cs - d_fd).max() <= 1e-9  # central difference error ~ e^2


@given(batch_vec3, batch_vec3)
def test_errors_and_psi(w1, w2):
    n = min(len(w1), len(w2))
    R = Rotation.from_rotvec(w1[:n]).as_matrix()
    R_d = Rotation.from_rotvec(w2[:n]).as_matrix()
    E = Rotation.from_matrix(np.swapaxes(R_d, -1, -2) @ R)
    rv = E.as_rotvec()
    th = np.linalg.norm(rv, axis=-1)
    # e_R = sin(theta) a and Psi_R = 1 - cos(theta)
    assert np.allclose(so3_error(R, R_d), np.sin(th)[:, None] * rv /
                       np.where(th > 0, th, 1)[:, None], atol=1e-12)
    assert np.allclose(psi_so3(R, R_d), 1 - np.cos(th), atol=1e-12)
    Om = w2[:n]
    assert np.allclose(so3_transport(R, R_d, Om),
                       np.einsum("nji,njk,nk->ni", R, R_d, Om), atol=1e-12)


def test_s2_maps():
    q = np.array([0.0, 0.0, 1.0])
    q_d = np.array([1.0, 0.0, 0.0])
    assert np.allclose(s2_error(q, q_d), np.cross(q_d, q))
    assert psi_s2(q, q_d) == 1.0
    w = np.array([1.0, 2.0, 3.0])
    assert np.allclose(s2_transport(q, w), [1.0, 2.0, 0.0])


def test_validity_checks():
    assert is_rotation(np.eye(3))
    assert not is_rotation(np.diag([1.0, 1.0, -1.0]))  # reflection
    assert not is_rotation(np.eye(3) * 1.01)
    assert is_rotation(np.eye(3) * (1 + 1e-6), tol=1e-5)
    batch = np.stack([np.eye(3), 2 * np.eye(3)])
    assert is_rotation(batch).tolist() == [True, False]
    assert is_unit([0.0, 0.0, 1.0]) and not is_unit([0.0, 0.0, 1.1])
    assert is_unit([[0.0, 0.0, 1.0], [1.0, 1.0, 1.0]]).tolist() == [True, False]


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.eye(3) * 2, "rotation matrix"),
        (np.diag([1.0, 1.0, -1.0]), "det"),
        (np.full((3, 3), np.nan), "finite"),
        (np.eye(2), r"shape \(\.\.\., 3, 3\)"),
    ],
)
def test_check_rotation_errors(bad, match):
    with pytest.raises(ValueError, match=match):
        check_rotation(bad, "R0")
    with pytest.raises(ValueError, match="R0"):
        check_rotation(bad, "R0")


def test_check_unit_errors():
    with pytest.raises(ValueError, match=r"q0 must be a unit vector"):
        check_unit([1.0, 1.0, 0.0], "q0")
    with pytest.raises(ValueError, match="finite"):
        check_unit([np.inf, 0.0, 0.0], "q0")
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\)"):
        check_unit([1.0, 0.0], "q0")
    with pytest.raises(TypeError, match="numeric"):
        hat(["a", "b", "c"])
