"""Tests for ltvgeo.taylor: Cauchy-FFT coefficients, layouts, protocol, Jet."""

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from ltvgeo import taylor as tl
from ltvgeo.taylor import (
    FlatOutput,
    Jet,
    SlowCallableWarning,
    TimeFunction,
    derivatives,
    evaluate,
    taylor_coefficients,
)

EPS8 = 8 * np.finfo(float).eps  # a few eps: coefficients of O(1)

K = 12
FACT = np.array([math.factorial(k) for k in range(K + 1)], dtype=float)


def cos_coeffs(t, w=1.0, phase=0.0, order=K):
    # cos(x + k pi/2) from cos x and sin x: adding k pi/2 in floating point
    # would itself cost eps |x| (1e-14 at t = 100)
    k = np.arange(order + 1)
    x = w * t + phase
    ck = np.array([1.0, 0.0, -1.0, 0.0])[k % 4]
    sk = np.array([0.0, 1.0, 0.0, -1.0])[k % 4]
    return w**k * (np.cos(x) * ck - np.sin(x) * sk) / FACT[: order + 1]


def runge_coeffs(t, order=K):
    # 1/(1+t^2) = Im 1/(t - i); the k-th coefficient of 1/(t - i) is
    # (-1)^k / (t - i)^(k+1)
    k = np.arange(order + 1)
    return (((-1.0) ** k) / (t - 1j) ** (k + 1)).imag


POLY = np.array([0.5, -1.0, 2.0, 0.25, -0.75, 0.1])


def poly_coeffs(t, order=K):
    p = np.polynomial.Polynomial(POLY)
    return np.array([p.deriv(k)(t) / FACT[k] for k in range(order + 1)])


def load_path(t):
    return np.array([np.cos(t), np.sin(t), 0.5 * t])


def load_coeffs(t, order=K):
    lin = np.zeros(order + 1)
    lin[0], lin[1] = 0.5 * t, 0.5
    return np.stack(
        [cos_coeffs(t, order=order), cos_coeffs(t, 1.0, -np.pi / 2, order), lin],
        axis=-1,
    )


CASES = {
    "cos": (np.cos, 0.3, cos_coeffs),
    "exp": (np.exp, 0.3, lambda t: np.exp(t) / FACT),
    "sin5t": (lambda t: np.sin(5 * t), 0.3, lambda t: cos_coeffs(t, 5.0, -np.pi / 2)),
    "runge_t0": (lambda t: 1 / (1 + t**2), 0.0, runge_coeffs),
    "runge_t07": (lambda t: 1 / (1 + t**2), 0.7, runge_coeffs),
    "poly5": (lambda t: np.polynomial.polynomial.polyval(t, POLY), 0.3, poly_coeffs),
    "load_path": (load_path, 7.0, load_coeffs),
    "cos_t100": (np.cos, 100.0, cos_coeffs),
    "cos_t1e5": (np.cos, 1e5 + 0.3, cos_coeffs),
}


def rel_errors(c, exact):
    """Per-order max error relative to |exact|; where the exact value is 0,
    relative to the order's scale: max over components of |exact_k| or of the
    geometric mean of the neighbouring orders (1/k! if those vanish too)."""
    c = np.asarray(c).reshape(len(exact), -1)
    ex = np.abs(np.asarray(exact).reshape(len(exact), -1))
    nb = np.zeros_like(ex)
    nb[1:-1] = np.sqrt(ex[:-2] * ex[2:])
    scale = np.maximum(ex, nb).max(axis=1, keepdims=True)
    scale = np.where(scale > 0, scale, 1.0 / FACT[: len(ex), None])
    den = np.where(ex > 0, ex, scale)
    return (np.abs(c - np.asarray(exact).reshape(c.shape)) / den).max(axis=1)


# --------------------------------------------------------------------------
# accuracy of the Cauchy-FFT coefficients
# --------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(CASES))
def test_accuracy_per_order(name):
    f, t, exact = CASES[name]
    c = taylor_coefficients(f, t, K)
    rel = rel_errors(c, exact(t))
    # acceptance: orders 1-6 within 1e-8 relative (the flat maps need x_L^(6)
    # with a reference residual <= 1e-8); measured <= 1e-13 (module docstring)
    assert rel[1:7].max() <= 1e-8
    # documented accuracy: orders 1-6 ~1e-14, up to order 12 <= 1e-10 (worst
    # case: singularity at 1.2, ladder radius 0.5, round-off eps * 2.4^12)
    assert rel[1:7].max() <= 1e-12
    assert rel.max() <= 1e-10


@pytest.mark.parametrize("name", sorted(CASES))
def test_error_estimate_is_honest(name):
    f, t, exact = CASES[name]
    c, info = taylor_coefficients(f, t, K, full_output=True)
    err = np.abs(c - exact(t))
    # the estimate may be pessimistic but should not undershoot by more than
    # a small factor (it models round-off as ~4 eps max|f|); + tiny for zeros
    assert np.all(err <= 5 * info["error"] + 1e-300)
    assert info["method"] == "cauchy"
    assert info["error"].shape == c.shape == info["radius"].shape


def test_vector_times_and_shape():
    t = np.linspace(0.0, 10.0, 57)
    c = taylor_coefficients(load_path, t, 6)
    assert c.shape == (57, 7, 3)
    exact = np.stack([load_coeffs(ti, 6) for ti in t])
    # same 1e-8 acceptance as above; measured ~1e-14
    assert np.max(np.abs(c - exact)) <= 1e-12


def test_derivatives_scale_by_factorial():
    t = np.array([0.1, 0.2])
    d = derivatives(np.sin, t, 5)
    k = np.arange(6)
    exact = np.sin(t[:, None] + k * np.pi / 2)
    # derivatives are k! c_k; 1e-12 absolute at these unit-size values
    np.testing.assert_allclose(d, exact, atol=1e-12)
    d, info = derivatives(np.sin, 0.1, 5, full_output=True)
    assert d.shape == (6,) and info["error"].shape == (6,)
    assert np.all(np.abs(d - exact[0]) <= 5 * info["error"] + 1e-300)


def test_fast_time_scale_uses_smaller_radii():
    # cos(100 t): the ladder (default radius 1) is extended downwards
    c, info = taylor_coefficients(lambda t: np.cos(100 * t), 0.3, 8, full_output=True)
    rel = rel_errors(c, cos_coeffs(0.3, 100.0, order=8))
    assert rel.max() <= 1e-12  # measured ~1e-14
    assert info["radius"][1:].max() < 0.25
    # passing the time scale gives the same accuracy
    c2 = taylor_coefficients(lambda t: np.cos(100 * t), 0.3, 8, radius=0.01)
    assert rel_errors(c2, cos_coeffs(0.3, 100.0, order=8)).max() <= 1e-12


def test_close_singularity():
    # poles at +-0.01 i: the ladder shrinks to radii ~1/128
    f = lambda t: 1 / (t**2 + 1e-4)  # noqa: E731
    c = taylor_coefficients(f, 0.0, 6)
    exact = np.zeros(7)
    exact[::2] = 1e4 * (-1e4) ** np.arange(4)
    assert rel_errors(c, exact).max() <= 1e-10


def test_fixed_radius_and_npoints():
    c = taylor_coefficients(np.exp, 0.0, 6, radius=1.0, adapt=False, npoints=32)
    # single unit circle, 32 points: aliasing 1/32! ~ 4e-36, round-off e*eps
    np.testing.assert_allclose(c, 1 / FACT[:7], rtol=1e-12)
    with pytest.raises(ValueError, match="npoints"):
        taylor_coefficients(np.exp, 0.0, 12, npoints=16)
    with pytest.raises(ValueError, match="radius"):
        taylor_coefficients(np.exp, 0.0, 3, radius=-1.0)


def test_high_order_default_npoints():
    c = taylor_coefficients(np.exp, 0.0, 20)
    assert c.shape == (21,)
    # orders up to 20 still ~1e-13 for exp (r ~ k is available)
    np.testing.assert_allclose(
        c, [1 / math.factorial(k) for k in range(21)], rtol=1e-12
    )


def test_order_zero_and_empty_times():
    assert taylor_coefficients(np.cos, 0.5, 0).shape == (1,)
    assert taylor_coefficients(np.cos, 0.5, 0)[0] == np.cos(0.5)
    assert taylor_coefficients(load_path, np.array([]), 3, shape=3).shape == (0, 4, 3)


def test_large_batch_is_chunked():
    t = np.linspace(0, 1, 3000)
    calls = []

    def f(t):
        calls.append(np.size(t))
        return np.stack([np.cos(t + i) for i in range(9)]).reshape(3, 3, *np.shape(t))

    c = taylor_coefficients(f, t, 3)
    assert c.shape == (3000, 4, 3, 3)
    assert len(calls) >= 3  # scalar probe + several vectorized chunks
    k = np.arange(4)[None, :, None]
    phase = np.arange(9)[None, None, :]
    exact = np.cos(t[:, None, None] + phase + k * np.pi / 2) / FACT[:4, None]
    # unit-size values: 1e-13 absolute (measured ~1e-15)
    assert np.max(np.abs(c.reshape(3000, 4, 9) - exact)) <= 1e-13


def test_matrix_valued_attitude():
    def R(t):
        c, s = np.cos(t), np.sin(t)
        z, o = 0 * t, 1 + 0 * t
        return np.array([[c, -s, z], [s, c, z], [z, z, o]])

    t = np.array([0.1, 0.5, 0.9])  # M = 3 collides with the 3x3 shape
    c = taylor_coefficients(R, t, 4)
    assert c.shape == (3, 5, 3, 3)
    for i, ti in enumerate(t):
        cc = cos_coeffs(ti, order=4)
        ss = cos_coeffs(ti, 1.0, -np.pi / 2, 4)
        np.testing.assert_allclose(c[i, :, 0, 0], cc, atol=1e-14)
        np.testing.assert_allclose(c[i, :, 1, 0], ss, atol=1e-14)
        np.testing.assert_allclose(c[i, :, 0, 1], -ss, atol=1e-14)
        np.testing.assert_allclose(c[i, :, 2, 2], [1, 0, 0, 0, 0], atol=1e-14)


# --------------------------------------------------------------------------
# errors and analyticity checks
# --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "f",
    [
        lambda t: np.arctan2(np.sin(t), np.cos(t)),  # fails on complex
        lambda t: np.abs(t) ** 2,  # real-valued for complex t
        lambda t: np.real(t) + 1.0,
        lambda t: np.interp(t, [0.0, 1.0], [0.0, 2.0]),
    ],
)
def test_non_analytic_type_errors(f):
    with pytest.raises(TypeError, match="analytic"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            taylor_coefficients(f, 0.3, 4)


@pytest.mark.parametrize(
    "f",
    [
        lambda t: np.abs(t) + np.sin(t),  # complex output, but not analytic
        lambda t: np.real(t) + np.sin(t),
        lambda t: np.conj(t) * t + t,
        lambda t: np.sin(t) / np.linalg.norm(np.stack([np.cos(t), 1 + 0 * t]), axis=0),
    ],
)
def test_non_analytic_value_errors(f):
    # detected by the tail of negative powers that does not decay
    with pytest.raises(ValueError, match="analytic"):
        taylor_coefficients(f, 0.3, 4)


def test_complex_valued_flat_output_rejected():
    with pytest.raises(ValueError, match="complex at the real time"):
        taylor_coefficients(lambda t: np.exp(1j * t), 0.3, 4)


def test_symmetry_violation_detected():
    # analytic on the upper half plane, different below: only the Schwarz
    # reflection check (full circles of the first time) can see this
    def f(t):
        return np.where(np.imag(t) >= 0, np.cos(t), np.cos(t) + 1e-3)

    with pytest.raises(ValueError, match=r"f\(conj z\) = conj f\(z\)"):
        taylor_coefficients(f, [0.3, 0.4], 4)
    # non-analytic but reflection-symmetric: caught by the tail instead
    with pytest.raises(ValueError, match="analytic"):
        taylor_coefficients(lambda t: 1j * (np.conj(t) ** 2 - t**2) + t, 0.3, 4)


def test_non_finite_names_time():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(ValueError, match=r"not finite at t=0\.29999"):
            taylor_coefficients(lambda t: np.log(t - 0.3), [0.4, 0.3], 3)
        # NaN (log of a negative number) is named with its time and entry
        with pytest.raises(ValueError, match=r"not finite at t=0\.1.*entry 1 = nan"):
            taylor_coefficients(lambda t: np.array([t, np.log(t - 0.3)]), [0.1], 3)


def test_wrong_shape_message():
    with pytest.raises(
        ValueError, match=r"must return shape \(3,\), got shape \(2,\)"
    ):
        taylor_coefficients(lambda t: np.array([np.cos(t), np.sin(t)]), 0.3, 4, shape=3)


def test_argument_validation():
    with pytest.raises(TypeError, match="order"):
        taylor_coefficients(np.cos, 0.0, 2.5)
    with pytest.raises(ValueError, match="order"):
        taylor_coefficients(np.cos, 0.0, -1)
    with pytest.raises(TypeError, match="real times"):
        taylor_coefficients(np.cos, 1j, 2)
    with pytest.raises(ValueError, match="1 dimension"):
        taylor_coefficients(np.cos, np.zeros((2, 2)), 2)
    with pytest.raises(TypeError, match="callable"):
        taylor_coefficients(object(), 0.0, 2)
    with pytest.raises(TypeError):
        taylor_coefficients(np.cos, 0.0, 2, bogus=1)


# --------------------------------------------------------------------------
# evaluate: layouts
# --------------------------------------------------------------------------


@pytest.mark.parametrize("m", [1, 2, 3, 4, 9])
def test_evaluate_layouts(m):
    t = np.linspace(0.0, 1.0, m)
    expected = np.stack([np.cos(t), np.sin(t), 0.5 * t], axis=-1)
    layouts = {
        "(3,M)": lambda t: np.array([np.cos(t), np.sin(t), 0.5 * t]),
        "(M,3)": lambda t: np.stack([np.cos(t), np.sin(t), 0.5 * t], axis=-1),
        "ragged": lambda t: np.array([np.cos(t), np.sin(t), 0.5 * t + 0 * t]),
        "list": lambda t: [np.cos(t), np.sin(t), 0.5 * t],
    }
    for name, f in layouts.items():
        out = evaluate(f, t)
        assert out.shape == (m, 3), name
        np.testing.assert_allclose(out, expected, rtol=0, atol=0, err_msg=name)


def test_evaluate_constant_components():
    t = np.array([0.0, 0.5, 1.0])  # M == 3 == shape[0]
    f_ragged = lambda t: np.array([np.cos(t), np.sin(t), 0.5])  # noqa: E731
    f_list = lambda t: [np.cos(t), np.sin(t), 0.5]  # noqa: E731
    for f in (f_ragged, f_list):
        out = evaluate(f, t)
        np.testing.assert_array_equal(out[:, 2], 0.5)
        np.testing.assert_array_equal(out[:, 0], np.cos(t))
    const = evaluate(lambda t: np.array([0.0, 0.0, 1.0]), t)
    np.testing.assert_array_equal(const, np.tile([0.0, 0.0, 1.0], (3, 1)))
    assert evaluate(lambda t: 2.0, t).shape == (3,)


def test_evaluate_m_equals_dim_collision():
    # (M,3) vs (3,M) with M == 3: transposed layouts must both be recognized
    t = np.array([0.1, 0.2, 0.3])
    a = lambda t: np.array([t, 2 * t, 3 * t])  # (3, M)  # noqa: E731
    b = lambda t: np.stack([t, 2 * t, 3 * t], axis=-1)  # (M, 3)  # noqa: E731
    expected = t[:, None] * np.array([1.0, 2.0, 3.0])
    np.testing.assert_array_equal(evaluate(a, t), expected)
    np.testing.assert_array_equal(evaluate(b, t), expected)


def test_evaluate_matrix_layouts():
    t = np.array([0.1, 0.2, 0.3])

    def r_last(t):
        c, s, z, o = np.cos(t), np.sin(t), 0 * t, 1 + 0 * t
        return np.array([[c, -s, z], [s, c, z], [z, z, o]])  # (3, 3, M)

    def r_first(t):
        return np.moveaxis(r_last(t), -1, 0)  # (M, 3, 3)

    for f in (r_last, r_first):
        out = evaluate(f, t)
        assert out.shape == (3, 3, 3)
        np.testing.assert_array_equal(out[1], r_last(0.2))
    assert evaluate(r_last, 0.2).shape == (3, 3)


def test_evaluate_loop_fallback_and_errors():
    calls = []

    def scalar_only(t):
        calls.append(1)
        return np.array([float(t), 2.0]) if np.ndim(t) == 0 else None

    out = evaluate(scalar_only, np.array([1.0, 2.0, 3.0]))
    np.testing.assert_array_equal(out, [[1, 2], [2, 2], [3, 2]])
    assert len(calls) >= 4  # probe + vector attempt + loop
    with pytest.raises(ValueError, match=r"must return shape \(3,\), got shape \(2,\)"):
        evaluate(lambda t: np.zeros(2), [0.0, 1.0], shape=3)
    with pytest.raises(TypeError, match="callable"):
        evaluate(1.0, [0.0])
    with pytest.raises(ValueError, match="1-D"):
        evaluate(np.cos, np.zeros((2, 2)))


# --------------------------------------------------------------------------
# derivative protocol
# --------------------------------------------------------------------------


def test_numpy_polynomial_protocol():
    p = np.polynomial.Chebyshev([0.3, -1.0, 0.5, 0.25], domain=[0, 2])
    t = np.array([0.2, 1.3])
    c, info = taylor_coefficients(p, t, 6, full_output=True)
    assert info["method"] == "protocol"
    pp = p.convert(kind=np.polynomial.Polynomial)
    exact = np.array([[pp.deriv(k)(ti) / FACT[k] for k in range(7)] for ti in t])
    np.testing.assert_allclose(c, exact, rtol=1e-12, atol=1e-14)  # exact algebra
    assert np.all(c[:, 4:] == 0.0)  # above the degree: exactly 0
    c1 = taylor_coefficients(np.poly1d([1.0, 2.0, 3.0]), 0.5, 3)
    np.testing.assert_allclose(c1, [4.25, 3.0, 1.0, 0.0], rtol=1e-15)


def test_polynomial_sequence_protocol():
    P = np.polynomial.Polynomial
    comps = [P([1.0, 2.0]), P([0.0, 0.0, 3.0]), P([5.0])]
    c = taylor_coefficients(comps, np.array([1.0]), 3)
    assert c.shape == (1, 4, 3)
    np.testing.assert_allclose(
        c[0], [[3, 3, 5], [2, 6, 0], [0, 3, 0], [0, 0, 0]], rtol=1e-15
    )


def test_scipy_spline_protocol():
    from scipy.interpolate import BPoly, CubicSpline, make_interp_spline

    x = np.linspace(0, 3, 12)
    y = np.stack([np.sin(x), np.cos(x)], axis=-1)
    spl = make_interp_spline(x, y, k=7)
    t = np.array([0.4, 1.7])
    c = taylor_coefficients(spl, t, 6)
    assert c.shape == (2, 7, 2)
    exact = np.stack([spl(t, nu=k) / FACT[k] for k in range(7)], axis=1)
    np.testing.assert_allclose(c, exact, rtol=1e-12)  # same evaluations
    cs = CubicSpline(x, y)
    with pytest.warns(UserWarning, match="discontinuous"):
        c = taylor_coefficients(cs, t, 5)
    assert np.all(c[:, 4:] == 0.0)
    np.testing.assert_allclose(c[:, 2], cs(t, nu=2) / 2, rtol=1e-12)
    bp = BPoly.from_derivatives([0, 1], [[0, 1], [1, 0]])
    with pytest.warns(UserWarning):
        c = taylor_coefficients(bp, 0.5, 5)
    assert c.shape == (6,) and np.all(c[4:] == 0)
    # axis != 0
    spl1 = make_interp_spline(x, y.T, k=5, axis=1)
    np.testing.assert_allclose(
        taylor_coefficients(spl1, t, 3)[:, :, 0],
        taylor_coefficients(make_interp_spline(x, y, k=5), t, 3)[:, :, 0],
        rtol=1e-10,
    )


class _Custom:
    def __ltvgeo_taylor__(self, t, order):
        out = np.zeros((t.size, order + 1, 2))
        out[:, 0, 0] = t
        out[:, 1, 0] = 1.0
        out[:, 0, 1] = 7.0
        return out


def test_custom_protocol():
    c, info = taylor_coefficients(_Custom(), [1.0, 2.0], 3, full_output=True)
    assert info["method"] == "protocol" and np.all(info["error"] == 0)
    np.testing.assert_array_equal(c[1], [[2, 7], [1, 0], [0, 0], [0, 0]])
    with pytest.raises(ValueError, match="expected"):
        taylor_coefficients(_Custom(), [1.0], 3, shape=3)


def test_flat_output_explicit_derivs():
    x = FlatOutput(
        load_path,
        derivs=[
            lambda t: np.array([-np.sin(t), np.cos(t), 0.5 + 0 * t]),
            lambda t: np.array([-np.cos(t), -np.sin(t), 0 * t]),
        ],
    )
    t = np.array([0.3, 7.0])
    c = taylor_coefficients(x, t, 8)
    exact = np.stack([load_coeffs(ti, 8) for ti in t])
    # orders 0-2 from the callables (exact), 3-8 via the FFT of the 2nd
    # derivative; 1e-13 absolute on unit-size data
    np.testing.assert_allclose(c, exact, atol=1e-13)
    np.testing.assert_array_equal(x(0.3), load_path(0.3))
    with pytest.raises(TypeError):
        FlatOutput(load_path, derivs=[1.0])
    with pytest.raises(TypeError):
        FlatOutput(load_path, bogus=1)


def test_flat_output_non_analytic_via_derivs():
    # |t|^3 is not analytic at 0 but has known derivatives on t > 0
    f = FlatOutput(
        lambda t: np.abs(t) ** 3,
        derivs=[
            lambda t: 3 * t * np.abs(t),
            lambda t: 6 * np.abs(t),
            lambda t: 6 * np.sign(t),
        ],
    )
    c = taylor_coefficients(f, 0.5, 3)
    np.testing.assert_allclose(c, [0.125, 0.75, 1.5, 1.0], rtol=1e-15)


def test_flat_output_jet_mode():
    x = FlatOutput(
        lambda t: tl.stack([np.cos(t), np.sin(t), 0.5 * t], axis=-1), jet=True
    )
    t = np.array([0.3, 7.0])
    c = taylor_coefficients(x, t, K)
    exact = np.stack([load_coeffs(ti) for ti in t])
    assert rel_errors(c[0], exact[0]).max() <= 1e-13  # exact recurrences
    assert rel_errors(c[1], exact[1]).max() <= 1e-13


# --------------------------------------------------------------------------
# Jet arithmetic
# --------------------------------------------------------------------------


def _fft_ref(f, t0, order):
    return taylor_coefficients(f, t0, order)


def jet_rel(jet, ref):
    """Max error relative to the per-order scale (max |ref_k| over values,
    floored at 1e-3 of the overall max so that exactly-zero orders, where the
    FFT reference is ~1e-17, are compared absolutely)."""
    c = jet.coeffs.reshape(jet.order + 1, -1)
    r = np.asarray(ref).reshape(jet.order + 1, -1)
    scale = np.maximum(np.abs(r).max(axis=1, keepdims=True), 1e-3 * np.abs(r).max())
    return (np.abs(c - r) / scale).max()


T0 = 0.4
KJ = 8


@pytest.mark.parametrize(
    "name, jf, nf",
    [
        ("sqrt(1+t^2)", lambda t: tl.sqrt(1 + t * t), lambda t: np.sqrt(1 + t**2)),
        ("1/cos", lambda t: 1 / np.cos(t), lambda t: 1 / np.cos(t)),
        ("exp(sin)", lambda t: np.exp(np.sin(t)), lambda t: np.exp(np.sin(t))),
        ("log(2+t)", lambda t: np.log(2 + t), lambda t: np.log(2 + t)),
        ("(2+t)^-2", lambda t: (2 + t) ** -2.0, lambda t: (2 + t) ** -2.0),
        ("t^3-t", lambda t: t**3 - t, lambda t: t**3 - t),
        ("(1+t)/(2-t)", lambda t: (1 + t) / (2 - t), lambda t: (1 + t) / (2 - t)),
        (
            "np.square",
            lambda t: np.square(np.cos(t)) - 1.0 / (3 + t),
            lambda t: np.cos(t) ** 2 - 1 / (3 + t),
        ),
    ],
)
def test_jet_scalar_functions_vs_fft(name, jf, nf):
    jet = jf(Jet.variable(T0, KJ))
    # the FFT reference is ~1e-14 accurate at these orders; Jets are exact
    # recurrences, so agreement to 1e-12 relative (per order) is expected
    assert jet_rel(jet, _fft_ref(nf, T0, KJ)) <= 1e-12, name


def test_jet_closed_forms():
    t = Jet.variable(0.0, 10)
    # 2^t = exp(t log 2), and jet ** jet
    np.testing.assert_allclose(
        (2.0**t).coeffs, np.log(2.0) ** np.arange(11) / FACT[:11], rtol=1e-14
    )
    np.testing.assert_allclose(
        ((1 + t) ** (0 * t + 2.0)).coeffs[:3], [1, 2, 1], rtol=1e-14
    )
    # sqrt(1+t^2) at 0: binomial series (1/2 choose j) t^(2j)
    s = tl.sqrt(1 + t * t)
    exact = np.zeros(11)
    for j in range(6):
        exact[2 * j] = math.comb(2 * j, j) * (-1) ** (j + 1) / ((2 * j - 1) * 4**j)
    np.testing.assert_allclose(s.coeffs, exact, rtol=1e-14, atol=EPS8 / 2)
    # 1/(1-t) = sum t^k
    np.testing.assert_allclose((1 / (1 - t)).coeffs, np.ones(11), rtol=EPS8)
    # (1+t)^1.5 binomial
    p = (1 + t) ** 1.5
    ex = [
        math.gamma(2.5) / (math.gamma(k + 1) * math.gamma(2.5 - k)) for k in range(11)
    ]
    np.testing.assert_allclose(p.coeffs, ex, rtol=1e-13)
    # exp, sin, cos, log(1+t)
    np.testing.assert_allclose(np.exp(t).coeffs, 1 / FACT[:11], rtol=EPS8)
    np.testing.assert_allclose(
        np.sin(t).derivatives(), np.sin(np.arange(11) * np.pi / 2), atol=EPS8
    )
    logc = [0.0] + [(-1) ** (k + 1) / k for k in range(1, 11)]
    np.testing.assert_allclose(np.log(1 + t).coeffs, logc, rtol=1e-15)


def _vec(t):
    return tl.stack([np.cos(t), np.sin(t), 0.5 * t + 1.0], axis=-1)


def _vec_np(t):
    return np.array([np.cos(t), np.sin(t), 0.5 * t + 1.0])


def test_jet_normalized_vector():
    t = Jet.variable(T0, KJ)
    q = tl.normalize(_vec(t))

    def ref(t):
        v = _vec_np(t)
        return v / np.sqrt((v * v).sum(axis=0))

    assert q.shape == (3,)
    assert jet_rel(q, _fft_ref(ref, T0, KJ)) <= 1e-12
    # unit norm to all orders: dot(q, q) = 1 + 0 tau + ...
    np.testing.assert_allclose(
        tl.dot(q, q).coeffs, np.r_[1.0, np.zeros(KJ)], atol=1e-14
    )


def test_jet_rotation_from_columns():
    # R = [b1 b2 b3] with b3 = normalized v, b1c = [cos psi, sin psi, 0],
    # b2 = b3 x b1c / |.|, b1 = b2 x b3 (design section 3)
    t = Jet.variable(np.array([0.2, 1.1]), KJ)  # a batch of 2 times
    psi = 0.3 * t
    b3 = tl.normalize(_vec(t))
    b1c = tl.stack([np.cos(psi), np.sin(psi), 0.0], axis=-1)
    b2 = tl.normalize(tl.cross(b3, b1c))
    b1 = tl.cross(b2, b3)
    R = tl.stack([b1, b2, b3], axis=-1)
    assert R.shape == (2, 3, 3)

    def ref(t):
        v = _vec_np(t)
        b3 = v / np.sqrt((v * v).sum(0))
        b1c = np.array([np.cos(0.3 * t), np.sin(0.3 * t), 0 * t])
        b2 = np.cross(b3, b1c, axis=0)
        b2 = b2 / np.sqrt((b2 * b2).sum(0))
        b1 = np.cross(b2, b3, axis=0)
        return np.stack([b1, b2, b3], axis=1)  # (3, 3, M): columns

    refc = taylor_coefficients(ref, np.array([0.2, 1.1]), KJ)  # (2, K+1, 3, 3)
    assert jet_rel(R, np.moveaxis(refc, 1, 0)) <= 1e-11
    # R^T R = I at every order
    RtR = R.mT @ R
    ident = np.zeros((KJ + 1, 2, 3, 3))
    ident[0] = np.eye(3)
    np.testing.assert_allclose(RtR.coeffs, ident, atol=1e-13)
    np.testing.assert_allclose(
        tl.matmul(R.swapaxes(-1, -2), R).coeffs, ident, atol=1e-13
    )


def test_jet_matmul_variants():
    t = Jet.variable(T0, 6)
    v = _vec(t)
    A = np.array([[1.0, 2, 0], [0, 1, 3], [1, 0, 1]])
    M = tl.stack([v, 2 * v, np.cos(t) * v], axis=0)  # (3, 3) Jet
    refs = {
        "A@v": (A @ v, lambda t: A @ _vec_np(t)),
        "v@A": (v @ A, lambda t: _vec_np(t) @ A),
        "M@v": (
            M @ v,
            lambda t: np.einsum(
                "ij...,j...->i...",
                np.stack([_vec_np(t), 2 * _vec_np(t), np.cos(t) * _vec_np(t)]),
                _vec_np(t),
            ),
        ),
        "v@v": (v @ v, lambda t: (_vec_np(t) ** 2).sum(0)),
        "A@M": (
            A @ M,
            lambda t: np.einsum(
                "ij,jk...->ik...",
                A,
                np.stack([_vec_np(t), 2 * _vec_np(t), np.cos(t) * _vec_np(t)]),
            ),
        ),
        "np.matmul": (
            np.matmul(M, A),
            lambda t: np.einsum(
                "ij...,jk->ik...",
                np.stack([_vec_np(t), 2 * _vec_np(t), np.cos(t) * _vec_np(t)]),
                A,
            ),
        ),
    }
    for name, (jet, f) in refs.items():
        assert jet_rel(jet, _fft_ref(f, T0, 6)) <= 1e-12, name
    # a batch of constant matrices against a single Jet vector
    AA = np.stack([A, 2 * A])
    out = AA @ v
    assert out.shape == (2, 3)
    np.testing.assert_allclose(out.coeffs[:, 1], 2 * (A @ v).coeffs, rtol=1e-15)


def test_jet_cross_dot_and_constants():
    t = Jet.variable(T0, 6)
    v = _vec(t)
    w = np.array([0.0, 0.0, 1.0])

    def col(t):  # w as a column matching _vec_np(t)'s layout
        return w.reshape((3,) + (1,) * np.ndim(t))

    for name, jet, f in [
        (
            "cross jj",
            tl.cross(v, np.cos(t) * v[::-1]),
            lambda t: np.cross(_vec_np(t), np.cos(t) * _vec_np(t)[::-1], axis=0),
        ),
        ("cross jc", np.cross(v, w), lambda t: np.cross(_vec_np(t), col(t), axis=0)),
        ("cross cj", tl.cross(w, v), lambda t: np.cross(col(t), _vec_np(t), axis=0)),
        (
            "dot",
            tl.dot(v, w + v),
            lambda t: (_vec_np(t) * (col(t) + _vec_np(t))).sum(0),
        ),
        ("norm", tl.norm(v), lambda t: np.sqrt((_vec_np(t) ** 2).sum(0))),
        ("sub", 1.0 - v / 2.0, lambda t: 1.0 - _vec_np(t) / 2.0),
        ("rdiv", 2.0 / (v + 3), lambda t: 2.0 / (_vec_np(t) + 3)),
    ]:
        assert jet_rel(jet, _fft_ref(f, T0, 6)) <= 1e-12, name


def test_jet_structure_ops():
    t = Jet.variable(np.array([0.1, 0.2]), 4)
    v = _vec(t)  # (2, 3)
    assert v[..., 0].shape == (2,)
    np.testing.assert_array_equal(v[..., 0].coeffs, np.cos(t).coeffs)
    np.testing.assert_array_equal(v[1].coeffs, v.coeffs[:, 1])
    assert v.T.shape == (3, 2) and v.transpose(1, 0).shape == (3, 2)
    assert np.transpose(v).shape == (3, 2)
    assert np.swapaxes(v, 0, 1).shape == (3, 2)
    cat = tl.concatenate([v, v[:, :2]], axis=-1)
    assert cat.shape == (2, 5)
    assert np.concatenate([v, v], axis=0).shape == (4, 3)
    assert np.stack([v, v], axis=1).shape == (2, 2, 3)
    assert v.sum(axis=-1).shape == (2,) and np.sum(v).shape == ()
    assert v.reshape(6).shape == (6,)
    d = v.derivative()
    assert d.order == 3
    np.testing.assert_allclose(d.coeffs[0], v.derivatives()[1])
    np.testing.assert_allclose(d.coeffs[2], v.derivatives()[3] / 2)
    np.testing.assert_allclose(v.value, v.coeffs[0])
    j = Jet.from_taylor(np.moveaxis(v.coeffs, 0, 1), axis=1)
    np.testing.assert_array_equal(j.coeffs, v.coeffs)
    c = Jet.constant(np.ones(3), 2)
    assert c.order == 2 and np.all(c.coeffs[1:] == 0)
    assert (v + Jet.variable(0.0, 2)).order == 2  # truncates to lower order
    with pytest.raises(ValueError):
        Jet.constant(1.0, 0).derivative()
    with pytest.raises(ValueError):
        Jet(np.zeros((0, 3)))
    with pytest.raises(ValueError, match="axis"):
        tl.stack([v, v], axis=3)
    assert "order=4" in repr(v)
    assert len(v) == 2


def test_jet_from_callable():
    j = Jet.from_callable(load_path, np.array([0.3, 7.0]), 6)
    assert j.shape == (2, 3) and j.order == 6
    np.testing.assert_allclose(j.coeffs[:, 1], load_coeffs(7.0, 6), atol=1e-13)
    j0 = Jet.from_callable(np.cos, 0.3, 4)
    np.testing.assert_allclose(j0.coeffs, cos_coeffs(0.3, order=4), atol=EPS8)


def test_jet_unsupported_numpy_raises():
    t = Jet.variable(0.0, 2)
    with pytest.raises(TypeError):
        np.arctan2(t, t)
    with pytest.raises(TypeError):
        np.add(t, t, out=np.zeros(3))


# ---- hypothesis: random polynomial inputs ----------------------------------

coef_arrays = hnp.arrays(
    float,
    st.integers(1, 7).map(lambda k: (k, 3)),
    elements=st.floats(-2.0, 2.0, allow_nan=False),
)


def _poly_jet(c):
    return Jet(c)


def _trunc_product(a, b):
    """Truncated product of polynomial coefficient columns (numpy.polynomial)."""
    k = a.shape[0]
    return np.stack(
        [np.convolve(a[:, i], b[:, i])[:k] for i in range(a.shape[1])], axis=-1
    )


@settings(max_examples=60, deadline=None)
@given(coef_arrays, st.data())
def test_hypothesis_mul_div_sqrt(a, data):
    b = data.draw(hnp.arrays(float, a.shape, elements=st.floats(-2.0, 2.0)))
    ja, jb = _poly_jet(a), _poly_jet(b)
    scale = 1.0 + np.abs(a).max() * (1 + np.abs(b).max()) * a.shape[0]
    prod = (ja * jb).coeffs
    # exact-algebra check vs numpy.polymul; round-off ~ K eps * scale
    np.testing.assert_allclose(prod, _trunc_product(a, b), atol=1e-13 * scale)
    # division inverts multiplication when the divisor's value is away from 0
    b2 = b.copy()
    b2[0] = np.where(np.abs(b2[0]) < 0.5, 1.0 + np.abs(b2[0]), b2[0])
    jb2 = Jet(b2)
    back = ((ja * jb2) / jb2).coeffs
    cond = (1 + np.abs(b2).max() / np.abs(b2[0]).min()) ** a.shape[0]
    np.testing.assert_allclose(back, a, atol=1e-13 * scale * cond)
    # sqrt of a square with positive value
    a2 = a.copy()
    a2[0] = 1.0 + np.abs(a2[0])
    ja2 = Jet(a2)
    root = tl.sqrt(ja2 * ja2).coeffs
    cond = (1 + np.abs(a2).max()) ** a.shape[0]
    np.testing.assert_allclose(root, a2, atol=1e-13 * cond)


@settings(max_examples=40, deadline=None)
@given(coef_arrays, st.data())
def test_hypothesis_cross_dot_matmul(a, data):
    b = data.draw(hnp.arrays(float, a.shape, elements=st.floats(-2.0, 2.0)))
    ja, jb = Jet(a), Jet(b)
    k = a.shape[0]
    scale = 1.0 + np.abs(a).max() * np.abs(b).max() * k
    cr = tl.cross(ja, jb).coeffs
    ref = sum(
        np.cross(a[i], b[j]) * ((i + j) == np.arange(k))[:, None]
        for i in range(k)
        for j in range(k)
    )
    np.testing.assert_allclose(cr, ref, atol=1e-13 * scale)
    # dot = sum of componentwise products; v x w is orthogonal to v
    np.testing.assert_allclose(
        tl.dot(ja, jb).coeffs, _trunc_product(a, b).sum(-1), atol=1e-13 * scale
    )
    np.testing.assert_allclose(
        tl.dot(ja, tl.cross(ja, jb)).coeffs,
        0.0,
        atol=1e-13 * scale * (1 + np.abs(a).max()) * k,
    )
    # matmul of outer products: (a b^T) b = a (b.b)
    outer = ja[..., None] * jb[None, :]
    lhs = (outer @ jb).coeffs
    rhs = (ja * tl.dot(jb, jb)[..., None]).coeffs
    np.testing.assert_allclose(lhs, rhs, atol=1e-12 * scale * (1 + np.abs(b).max()) * k)


@settings(max_examples=40, deadline=None)
@given(hnp.arrays(float, st.integers(2, 8), elements=st.floats(-1.0, 1.0)))
def test_hypothesis_exp_log_sincos_identities(a):
    j = Jet(a)
    k = a.size
    # exp(log(exp(a))) = exp(a); sin^2 + cos^2 = 1; derivative commutes
    e = np.exp(j)
    cond = np.exp(2 * k * (1 + np.abs(a).max()))
    np.testing.assert_allclose(np.exp(np.log(e)).coeffs, e.coeffs, atol=1e-14 * cond)
    one = np.sin(j) ** 2 + np.cos(j) ** 2
    np.testing.assert_allclose(
        one.coeffs, np.r_[1.0, np.zeros(k - 1)], atol=1e-14 * cond
    )
    # d/dt exp(a) = a' exp(a)
    np.testing.assert_allclose(
        e.derivative().coeffs,
        (j.derivative() * e.truncate(k - 2)).coeffs,
        atol=1e-14 * cond,
    )


def test_jet_array_conversion_and_iteration():
    t = Jet.variable(np.zeros(3), 2)
    with pytest.raises(TypeError, match="stack"):
        np.array([np.cos(t), np.sin(t)])
    parts = list(tl.stack([t, 2 * t], axis=-1))
    assert len(parts) == 3 and parts[0].shape == (2,)
    with pytest.raises(TypeError):
        len(Jet.variable(0.0, 2))


def test_radius_per_time_and_scalar_probe_errors():
    t = np.array([0.3, 0.4])
    c, info = taylor_coefficients(
        lambda t: np.cos(50 * t), t, 6, radius=[0.02, 1.0], full_output=True
    )
    exact = np.stack([cos_coeffs(ti, 50.0, order=6) for ti in t])
    assert rel_errors(c[0], exact[0]).max() <= 1e-12
    assert rel_errors(c[1], exact[1]).max() <= 1e-12
    assert info["radius"][0, 1:].max() <= 0.16  # ladder centred on 0.02
    with pytest.raises(TypeError, match="pass shape="):
        taylor_coefficients(lambda t: np.array([t[0], t[1]]), 0.0, 3)
    # array-only callables work once the shape is given
    c = taylor_coefficients(lambda t: np.array([t, t * t]), [0.0, 1.0], 2, shape=2)
    np.testing.assert_allclose(c[1], [[1, 1], [1, 2], [0, 1]], atol=1e-14)


def test_quadrotor_load_chain_with_jets():
    """q_d = -(a + g e3)/|a + g e3| from Jets of x_L vs the composed callable.

    x_L'' enters the flat map, so Taylor coefficients of x_L up to order 8
    give q_d to order 6; the Jet pipeline and the FFT of the composed
    function must agree (both are ~1e-14 accurate; 1e-11 relative per order).
    """
    g = 9.81
    e3 = np.array([0.0, 0.0, 1.0])
    t = np.array([0.0, 1.3, 4.0])
    xl = Jet.from_callable(load_path, t, 8)  # value shape (3 times, 3)
    acc = xl.derivative().derivative()  # order 6
    q = -tl.normalize(acc + g * e3)

    def q_ref(t):
        a = np.array([-np.cos(t), -np.sin(t), 0 * t])
        a = a + g * e3.reshape((3,) + (1,) * np.ndim(t))
        return -a / np.sqrt((a * a).sum(axis=0))

    ref = taylor_coefficients(q_ref, t, 6)
    assert jet_rel(q, np.moveaxis(ref, 1, 0)) <= 1e-11


def test_constant_flat_outputs():
    # yaw = 0.0 or a fixed vector: derivatives exactly 0
    c, info = taylor_coefficients(0.0, [0.0, 1.0], 3, full_output=True)
    assert info["method"] == "protocol"
    np.testing.assert_array_equal(c, np.zeros((2, 4)))
    c = taylor_coefficients([0.0, 0.0, 1.0], 0.5, 2)
    np.testing.assert_array_equal(c, [[0, 0, 1], [0, 0, 0], [0, 0, 0]])
    for f in (lambda t: 0.0, lambda t: 0 * t, lambda t: np.array([1.0, 2.0])):
        c = taylor_coefficients(f, [0.0, 1.0], 2)
        assert np.all(c[:, 1:] == 0)
    with pytest.raises(TypeError):
        taylor_coefficients("abc", 0.0, 2)


def test_one_vectorized_call():
    calls = []

    def f(t):
        calls.append(np.shape(t))
        return np.array([np.cos(t), np.sin(t), 0.5 * t])

    t = np.linspace(0.0, 10.0, 100)
    tf = TimeFunction(f)
    taylor_coefficients(tf, t, 6)
    # a scalar probe for the shape, the 100 real times, then ONE call on all
    # circles: order 6 (+1) takes 32 points per circle, 17 on the upper half,
    # a ladder of 3 radii; the Schwarz reflection of the first time is checked
    # once (17 + 15 points); further rounds only for the times that need them
    assert calls[:3] == [(), (100,), (100 * 3 * 17,)]
    assert calls[3:5] == [(17,), (15,)]
    assert len(calls) <= 5 + 4 + 8
    calls.clear()
    taylor_coefficients(tf, t, 6)  # known vectorized and symmetric
    assert calls[:2] == [(100,), (100 * 3 * 17,)] and (17,) not in calls


def test_scalar_callable_learned_once_and_warned(monkeypatch):
    import importlib

    # the module (ltvgeo.taylor.evaluate the attribute is the function)
    ev = importlib.import_module("ltvgeo.taylor.evaluate")

    # warn once the loop has cost _WARN_SECONDS (0.5 s): here at once
    monkeypatch.setattr(ev, "_WARN_SECONDS", 0.0)
    calls = []

    def f(t):  # scalar only: float() fails on arrays of more than one time
        calls.append(np.shape(t))
        return np.array([np.cos(float(np.real(t))) if np.isrealobj(t) else np.cos(t),
                         2.0 + 0 * t])

    tf = TimeFunction(f, name="my_f", hint="tabulate it")
    with pytest.warns(SlowCallableWarning, match=r"my_f is not vectorized.*tabulate"):
        for _ in range(30):
            tf(np.linspace(0.0, 1.0, 100))
    assert tf.vectorized is False
    # one failed vectorized attempt in all (the first call), then loops only
    assert sum(1 for c in calls if c == (100,)) == 1
    assert tf.calls == len(calls)


@settings(max_examples=50, deadline=None)
@given(
    hnp.arrays(
        float, st.integers(1, 9), elements=st.floats(-3.0, 3.0, allow_subnormal=False)
    ),
    st.floats(-5.0, 5.0),
)
def test_hypothesis_random_polynomials(coef, t0):
    # Taylor coefficients of a polynomial at t0 are exact shifted coefficients
    p = np.polynomial.Polynomial(coef)
    c = taylor_coefficients(lambda t: p(t), t0, 10)
    exact = np.zeros(11)
    shifted = [p.deriv(k)(t0) / math.factorial(k) for k in range(len(coef))]
    exact[: len(shifted)] = shifted
    # round-off relative to the polynomial's size near t0 (Cauchy bound scale)
    scale = np.abs(coef).sum() * (1 + abs(t0)) ** len(coef)
    np.testing.assert_allclose(c, exact, rtol=0, atol=1e-13 * scale + 1e-300)


@settings(max_examples=40, deadline=None)
@given(
    hnp.arrays(float, 3, elements=st.floats(-2.0, 2.0)),
    hnp.arrays(float, 3, elements=st.floats(0.2, 4.0)),
    st.floats(-3.0, 3.0),
)
def test_hypothesis_random_trig_sums(amp, freq, t0):
    # sum_i a_i sin(w_i t + i): exact coefficients from the closed form
    def f(t):
        return sum(a * np.sin(w * t + i) for i, (a, w) in enumerate(zip(amp, freq)))

    c = taylor_coefficients(f, t0, 8)
    k = np.arange(9)
    exact = sum(
        a * w**k * np.sin(w * t0 + i + k * np.pi / 2) / FACT[:9]
        for i, (a, w) in enumerate(zip(amp, freq))
    )
    # absolute tolerance on the order's Cauchy scale sum |a| w^k / k!
    scale = sum(abs(a) * w**k / FACT[:9] for a, w in zip(amp, freq))
    # the acceptance criterion (1e-8) with margin: measured ~1e-15 * scale
    assert np.all(np.abs(c - exact) <= 1e-12 * scale + 1e-300)


# --------------------------------------------------------------------------
# adaptive radius, noise floors relative to each entry / its group (issue 18)
# --------------------------------------------------------------------------
def test_entries_judged_on_their_own_scale():
    # a tiny entry among large ones: its coefficients are accurate relative
    # to itself (1e-12; measured ~1e-15), not lost under the large entry
    f = lambda t: np.array([1e6 * np.cos(t), 1e-7 * np.sin(2 * t)])  # noqa: E731
    c = taylor_coefficients(f, 0.4, 6)
    exact = 1e-7 * cos_coeffs(0.4, 2.0, -np.pi / 2, order=6)
    assert rel_errors(c[:, 1], exact)[1:].max() <= 1e-12


def test_group_noise_floor_and_shrinking_for_compositions():
    """cauchy_series with groups: an entry of size 1e-11 that carries its
    group's round-off (1e-16 x the group's O(1) size, which never decays) is
    resolved at the group's noise floor instead of failing; without groups it
    fails, because relative to its own size it is noise (1e-5)."""
    from ltvgeo.taylor.cauchy import TaylorError, cauchy_series

    rng = np.random.default_rng(0)
    t = np.array([0.3, 1.1])

    def g(idx, w):
        z = t[idx, None] + w
        noise = 1e-16 * (rng.normal(size=z.shape) + 1j * rng.normal(size=z.shape))
        return np.stack([np.exp(z), 1e-11 * np.exp(2 * z) + noise], axis=-1)

    center = np.stack([np.exp(t), 1e-11 * np.exp(2 * t)], axis=-1)
    coef, err, rad, _ = cauchy_series(g, t, center, 4, np.ones(2), absolute=False,
                                      groups=[slice(0, 2)])
    exact = 1e-11 * np.exp(2 * t)[:, None] * 2.0 ** np.arange(5) / FACT[:5]
    # accurate to the group's floor: 1e-13 absolute on entries of O(1)
    assert np.abs(coef[:, :, 1] - exact).max() <= 1e-13
    assert np.all(np.abs(coef[:, :, 1] - exact) <= 5 * err[:, :, 1] + 1e-300)
    with pytest.raises(TaylorError, match="entry 1 do not decay"):
        cauchy_series(g, t, center, 4, np.ones(2), absolute=False)


def test_shrink_ladder_reaches_a_close_pole_and_reports_failure():
    # poles at ±1e-3 i around t = 0: shrinking by 4 from radius 1 (5 rounds)
    f = lambda t: 1.0 / (t**2 + 1e-6)  # noqa: E731
    c, info = taylor_coefficients(f, 0.0, 4, full_output=True)
    exact = np.array([1e6, 0.0, -1e12, 0.0, 1e18])
    assert rel_errors(c, exact).max() <= 1e-10
    assert info["radius"][1:].max() < 1e-3
    # a branch point at t = 0: no circle helps; the smallest radius is said
    with pytest.raises(ValueError, match=r"do not decay on any circle around t=0 "
                                         r"\(radii 1 down to 1\.53e-05\)"):
        taylor_coefficients(np.sqrt, 0.0, 3)


def test_radius_learned_once_per_function():
    from ltvgeo.taylor.cauchy import estimate_radius

    tf = TimeFunction(lambda t: np.cos(40 * t))
    r = estimate_radius(tf, (0.0, 1.0), 2)
    assert r == tf.radius and r <= 1 / 16  # a fast function: small circles
    c = taylor_coefficients(tf, 0.3, 2)
    assert rel_errors(c, cos_coeffs(0.3, 40.0, order=2)).max() <= 1e-12


# --------------------------------------------------------------------------
# piecewise polynomial tables
# --------------------------------------------------------------------------
def _trig(t, K):
    """Taylor coefficients of [cos 2t, sin t / (2 + cos t)] (exact for cos)."""
    c = np.stack([cos_coeffs(ti, 2.0, order=K) for ti in np.atleast_1d(t)])
    s = taylor_coefficients(lambda z: np.sin(z) / (2 + np.cos(z)), t, K)
    return np.stack([c, s], axis=-1)


def test_hermite_table_is_checked_and_exact_at_nodes():
    from ltvgeo.taylor.table import fit_taylor

    tab, info = fit_taylor(_trig, (0.0, 6.0), p=5, order=1, rtol=1e-12)
    # node data reproduced to a few eps (exact rational inverse, norm 20)
    nodes = tab.breaks
    np.testing.assert_allclose(tab(nodes), _trig(nodes, 0)[:, 0], rtol=0,
                               atol=64 * np.finfo(float).eps)
    t = np.linspace(0.0, 6.0, 1237)
    exact = _trig(t, 1)
    # checked at three points per interval to rtol/4; between them 1e-11
    # (scale 1 for both entries and orders)
    assert np.abs(tab(t) - exact[:, 0]).max() <= 1e-11
    assert np.abs(tab(t, 1) - exact[:, 1]).max() <= 1e-11
    np.testing.assert_allclose(tab.taylor(t[:5], 1), exact[:5], rtol=0, atol=1e-11)
    assert info["evaluations"] < 400 and tab.nbytes < 1e5
    # the table follows the derivative protocol
    np.testing.assert_array_equal(taylor_coefficients(tab, t[:3], 2),
                                  tab.taylor(t[:3], 2))
    with pytest.raises(ValueError, match=r"max_nodes=10 nodes for rtol=1e-12"):
        fit_taylor(_trig, (0.0, 6.0), rtol=1e-12, max_nodes=10)


def test_chebyshev_table_keeps_breaks_and_meets_rtol():
    from ltvgeo.taylor.table import fit_values

    f = lambda t: np.stack([np.abs(t - 1.5) ** 3, np.exp(np.sin(t))], -1)  # noqa
    tab, info = fit_values(f, (0.0, 3.0), rtol=1e-12, breaks=[1.5])
    assert 1.5 in tab.breaks  # a kink of |t - 1.5|^3: kept as a break
    t = np.linspace(0.0, 3.0, 1001)
    # Chebyshev tails below rtol/4 of each entry's scale (3.4, e)
    assert np.abs(tab(t) - f(t)).max() <= 1e-11 * np.e
    dx = np.stack([3 * (t - 1.5) * np.abs(t - 1.5), np.cos(t) * np.exp(np.sin(t))], -1)
    assert np.abs(tab(t, 1) - dx).max() <= 1e-9  # derivatives: not certified
