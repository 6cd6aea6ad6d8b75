"""The shared argument validators (ltvgeo._checks)."""

import numpy as np
import pytest

from ltvgeo import _checks as ck


@pytest.mark.parametrize("value", [1e-6, np.float32(1e-6), np.float64(0.5), 1,
                                   np.int64(2), np.array(0.25)])
def test_real_accepts_numpy_scalars(value):
    assert ck.real(value, "rtol") == pytest.approx(float(value))


@pytest.mark.parametrize("value", ["1e-6", 1j, True, np.bool_(False), None, [1.0],
                                   np.array([1.0])])
def test_real_refuses_other_kinds_with_type_error(value):
    with pytest.raises(TypeError, match="rtol must be a real number"):
        ck.real(value, "rtol")


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_real_refuses_non_finite(value):
    with pytest.raises(ValueError, match="rtol must be a finite"):
        ck.real(value, "rtol")


def test_real_range_messages():
    assert ck.fraction(np.float32(1e-6), "rtol") == pytest.approx(1e-6)
    with pytest.raises(ValueError, match=r"rtol must lie in \(0, 1\), got 1\.5"):
        ck.fraction(1.5, "rtol")
    with pytest.raises(ValueError, match=r"dt must lie in \(0, inf\)"):
        ck.positive(0.0, "dt")
    with pytest.raises(ValueError, match=r"x0_tol must lie in \[0, inf\)"):
        ck.nonnegative(-1, "x0_tol")
    assert ck.positive(None, "dt", allow_none=True) is None


def test_integer():
    assert ck.integer(np.int32(3), "order", lo=0) == 3
    for bad in (2.0, True, "3", None):
        with pytest.raises(TypeError, match="order must be an integer"):
            ck.integer(bad, "order")
    with pytest.raises(ValueError, match=r"order must be an integer >= 0, got -1"):
        ck.integer(-1, "order", lo=0)
    with pytest.raises(ValueError, match=r"in \[1, 5\]"):
        ck.integer(9, "k", lo=1, hi=5)


def test_choice_is_exact_not_substring():
    assert ck.choice("paper", "convention", ("consistent", "paper")) == "paper"
    with pytest.raises(ValueError, match="convention must be one of"):
        ck.choice("pap", "convention", ("consistent", "paper"))
    with pytest.raises(TypeError, match="convention must be one of"):
        ck.choice(3, "convention", ("consistent", "paper"))


def test_real_array_shapes_and_kinds():
    a = ck.real_array([[1, 2, 3]], "x", shape=(..., 3))
    assert a.dtype == float and a.shape == (1, 3)
    with pytest.raises(ValueError, match=r"x must have shape \(\.\.\., 4\)"):
        ck.real_array([1, 2, 3], "x", shape=(..., 4))
    with pytest.raises(ValueError, match=r"x must have shape \(N, 3\)"):
        ck.real_array(np.zeros(3), "x", shape=(None, 3))
    with pytest.raises(TypeError, match="x must be real, got complex"):
        ck.real_array([1j], "x")
    with pytest.raises(TypeError, match="x must be a real"):
        ck.real_array("abc", "x")
    with pytest.raises(ValueError, match=r"x must be finite, got nan at index \(1,\)"):
        ck.real_array([0.0, np.nan], "x")


@pytest.mark.parametrize("bad", [[np.inf, 1.0, 2.0], [1.0, -np.inf, np.inf],
                                 [np.nan, 0.0, 0.0], [0.0] * 31 + [np.nan]])
def test_real_array_fast_path_refuses_every_non_finite_entry(bad):
    # a float array of the wanted shape takes the fast path; a non-finite
    # entry still gets the full check's message with its index
    with pytest.raises(ValueError, match=r"x must be finite.*at index"):
        ck.real_array(np.array(bad), "x", shape=(len(bad),))


def test_real_array_fast_path_accepts_finite_entries_whose_sum_overflows():
    a = np.array([1e308, 1e308, -1e308])  # sum overflows to inf; all finite
    assert ck.real_array(a, "x", shape=(3,)) is a
    b = np.full(40, 1.0)  # (a longer vector: np.isfinite)
    assert ck.real_array(b, "x", shape=(40,)) is b


def test_span_and_times():
    assert ck.span((0, np.float32(2.0))) == (0.0, 2.0)
    for bad, exc in (((1.0, 1.0), ValueError), ((2.0, 1.0), ValueError),
                     ((0.0,), ValueError), ("ab", TypeError), (3.0, TypeError),
                     ((0.0, np.nan), ValueError)):
        with pytest.raises(exc, match="t_span"):
            ck.span(bad)
    # inside the span up to SPAN_RTOL, clipped back onto it
    t = ck.times_in_span([0.0, 1.0 + 1e-12], (0.0, 1.0), clip=True)
    assert t[-1] == 1.0
    with pytest.raises(ValueError, match=r"t must lie in t_span = \[0, 1\]"):
        ck.times_in_span(1.1, (0.0, 1.0))
    with pytest.raises(ValueError, match="strictly increasing"):
        ck.time_grid([0.0, 1.0, 1.0])


def test_weight():
    np.testing.assert_array_equal(ck.weight(2.0, "Q", 2), 2.0 * np.eye(2))
    np.testing.assert_array_equal(ck.weight([1, 2], "Q", 2), np.diag([1.0, 2.0]))
    with pytest.raises(TypeError, match="Q must be real, got complex"):
        ck.weight(np.eye(2) * (1 + 1j), "Q", 2)
    with pytest.raises(ValueError, match="Q must be symmetric"):
        ck.weight([[1.0, 1.0], [0.0, 1.0]], "Q", 2)
    with pytest.raises(ValueError, match="semidefinite"):
        ck.weight(np.diag([1.0, -1.0]), "Q", 2)
    with pytest.raises(ValueError, match="R must be symmetric positive definite"):
        ck.weight(np.diag([1.0, 0.0]), "R", 2, definite=True)
    # scale-free: 1e300 I and 1e-300 I are fine weights
    assert ck.weight(1e300 * np.eye(2), "Q", 2)[0, 0] == 1e300
    assert ck.weight(1e-300 * np.eye(2), "R", 2, definite=True)[0, 0] == 1e-300


def test_no_unknown_and_function():
    ck.no_unknown({}, "simulate()")
    with pytest.raises(TypeError, match=r"simulate\(\) got unexpected keyword "
                                        r"argument\(s\) 'dtt'"):
        ck.no_unknown({"dtt": 1}, "simulate()")
    with pytest.raises(TypeError, match=r"h must be a callable h\(x\)"):
        ck.function(3, "h", "h(x)")
    assert ck.boolean(np.bool_(True), "check") is True
    with pytest.raises(TypeError, match="check must be True or False"):
        ck.boolean(1, "check")
