"""Accurate time derivatives of flat outputs and truncated Taylor arithmetic.

Flat outputs are given as plain numpy callables of time, e.g.
``lambda t: np.array([np.cos(t), np.sin(t), 0.5 * t])``.  The flat maps need
their derivatives up to order 6 (quadrotor with load) and LTV controllability
tests need Taylor coefficients up to order ~12.  Nested finite differences
lose ~3 digits per order; this module instead uses

* :func:`taylor_coefficients` / :func:`derivatives` -- the Cauchy integral of
  an *analytic* callable on complex circles around each real time, evaluated
  with one FFT per circle (Lyness & Moler 1967, Fornberg 1981);
* a **derivative protocol**: objects that know their own derivatives
  (``numpy.polynomial`` series, scipy splines, :class:`FlatOutput`, any object
  with a ``__ltvgeo_taylor__`` method) are differentiated exactly, no circle;
* :class:`Jet` -- truncated Taylor series arithmetic (Taylor-mode automatic
  differentiation) for writing flat maps exactly on top of the coefficients.

Accuracy model of the Cauchy-FFT method
---------------------------------------
For a time ``t`` and a radius ``r`` the Cauchy integral on the circle
``z_j = t + r exp(2 pi i j / N)``, ``j = 0..N-1`` (``N = npoints``, default
64), ``a = fft(f(z)) / N``, gives ``a_k = c_k r^k + sum_m c_{k+mN} r^{k+mN}``.
A real-analytic ``f`` satisfies ``f(conj z) = conj f(z)`` (Schwarz
reflection), so only the upper half circle ``j = 0..N/2`` is evaluated and
``a`` is one real inverse FFT of it (the reflection itself is verified on the
full circles of the first time of every call).  ``c_k = a_k / r^k`` up to two
errors:

* **aliasing** ``c_{k+N} r^N``: negligible when the trailing coefficients
  ``|a_j|``, ``j >= 7N/8`` (the *tail*) have decayed to round-off.  The tail is
  used as the aliasing estimate.
* **round-off** ``eps (4 max|f| + sum_k k |a_k|) / r^k`` on the circle: the
  FFT and function-evaluation error, plus the effect of rounding the points
  (the second term; the rounding of the real part ``t + r cos(theta)``, which
  grows with ``|t|``, is computed exactly by a two-sum and removed to first
  order with the spectral derivative, so accuracy does not degrade with
  ``|t|``).

Large radii reduce round-off for high orders, small radii keep ``max|f|`` (and
thus round-off for low orders) small and keep singularities outside the
circle.  For a function whose nearest complex singularity is at distance
``rho`` the error of every order decreases as ``r -> rho`` (so the rule is
"largest radius whose tail has decayed"); for entire functions the best radius
grows with the order (``r ~ k`` for ``exp``).  Therefore the radius is chosen
**per time, per order and per output component**:

1. ``f`` is evaluated once, vectorized, on the real times and on a geometric
   ladder of 3 radii ``radius * 2**m``, ``m = -1..1`` (default ``radius = 1``,
   i.e. unit time scale; pass ``radius`` for other time scales).
2. A circle is *eligible* for a component if its tail is below ``1e-8
   max|f|`` (a singularity inside the circle, or a non-analytic ``f``, shows
   up as a large tail of negative powers).  For each order the eligible
   radius with the smallest error estimate (tail + round-off) / ``r^k`` is
   taken; ``c_0`` is the real value ``f(t)`` itself.
3. If the best radius of some order is at an end of the ladder and its
   estimated error is still above ``1e-13`` times the scale of that order
   (``max(|c_k|, sqrt(|c_(k-1) c_(k+1)|))``), or no radius is eligible, the
   ladder is extended by radii ``1/4, 1/2`` and ``2, 4`` times its ends, for
   those times only (one more vectorized call per round, at most 4 rounds:
   radii from ``radius/512`` to ``512 radius``). Starting from 3 radii and
   extending on demand halves the cost at order 6 (57 vs 119 ms per 1000
   times) with the same accuracy table as a fixed 6-radius ladder.

``adapt=False`` uses the single circle of radius ``radius``.
``full_output=True`` returns the error estimates and the chosen radii.

Measured accuracy (``N = 64``, default radius 1; maximum over 201 times of
the relative error of ``c_k`` per group of orders; relative to
``max(|c_k|, sqrt(|c_(k-1) c_(k+1)|))``, so that zeros of ``f^(k)`` do not
count as failures; regenerate with ``benchmarks/taylor_accuracy.py``):

================================  ==========  ==========  ===========
function, times                   orders 1-6  orders 7-9  orders 10-12
================================  ==========  ==========  ===========
``cos t``, t in [-3, 3]           9e-16       9e-16       1e-15
``exp t``, t in [-3, 3]           5e-16       4e-16       6e-16
``sin 5t``, t in [-3, 3]          3e-15       3e-15       3e-15
polynomial of degree 5            1e-15       exact 0     exact 0
``[cos t, sin t, t/2]``, [0, 10]  8e-16       9e-16       1e-15
``cos t``, t in [100, 106]        8e-16       9e-16       1e-15
``1/(1+t^2)``, poles at +-i       3e-14       2e-12       3e-11
``sqrt(2+t)``, t in [-1, 3]       7e-13       2e-11       7e-10
================================  ==========  ==========  ===========

Entire functions reach round-off at every order (the ladder offers
``r ~ k``).  With a singularity at distance ``rho`` the usable radius is the
largest ladder radius below ``~0.7 rho`` (the tail must decay within
``N`` points), i.e. ``rho/2 <= r`` in the worst case, and the error grows
like ``eps (rho / r)^k <= eps 2^k``: ~1e-12 at order 12 for a pole at unit
distance, worse next to a branch point (last row: ``rho = 1`` at
``t = -1``).  ``npoints=128`` admits radii up to ``~0.85 rho`` and gains about
one digit there (``3e-11 -> 1e-12`` and ``7e-10 -> 2e-10`` at orders 10-12)
at twice the cost.  The error estimate returned with ``full_output=True``
was never below the true error in these cases (1.1 to ~15 times above it).  Cost: one
vectorized call on ``M (1 + 6 (N/2 + 1))`` points (1000 times of a 3-vector:
~0.08 s, independent of the order; ~4000 real evaluations of ``f``).

The tests assert ``1e-12`` for orders 1-6 of these functions (the contract
asks for ``1e-8``) and ``1e-10`` up to order 12 for the test functions
above without branch points.

Which callables work
--------------------
The callable must be an *analytic* (complex-differentiable) numpy expression
of ``t`` that is real for real ``t``: polynomials, ``exp``, ``sin``, ``cos``,
``sqrt`` and ``log`` away from their branch cuts, rational functions,
compositions, ``np.array([...])`` / ``np.stack`` of such components.  It
must accept a complex 1-D array (see :func:`evaluate` for the accepted output
layouts).  ``abs``, ``np.linalg.norm``, ``np.real``, ``np.conj``, ``np.clip``,
comparisons and ``if`` on values, ``np.arctan2`` and interpolation tables are
not analytic.  Detected, with an explanatory error:

* an exception for complex input -> :class:`TypeError`;
* real-valued, non-constant output for complex input (``abs``, ``norm``,
  ``.real``) -> :class:`TypeError`;
* a complex value at a real time (``f`` not real) -> :class:`ValueError`;
* ``f(conj z) != conj f(z)`` on a circle whose tail has decayed, checked at
  the first time of each call -> :class:`ValueError`;
* a tail that does not decay on any circle (non-analytic expressions such as
  ``t.real`` mixed with analytic parts, or a singularity closer than the
  smallest radius) -> :class:`ValueError`;
* non-finite values at a real time -> :class:`ValueError` naming the time.

Not detected: functions analytic on the circles but not equal to the
intended function on the real line (e.g. piecewise definitions whose branch
is selected with real-valued data fixed at construction time).  Such
callables, and everything that is not analytic (splines, tables), should use
the derivative protocol.

Derivative protocol
-------------------
:func:`taylor_coefficients` first checks, in this order:

1. an object with a method ``__ltvgeo_taylor__(t, order)`` taking a 1-D float
   array ``t`` of ``M`` times and returning Taylor coefficients
   ``f^(k)(t)/k!`` of shape ``(M, order + 1, *shape)`` (this is the one
   protocol name; :class:`FlatOutput` implements it);
2. ``numpy.polynomial`` series (``Polynomial``, ``Chebyshev``, ``Legendre``,
   ``Laguerre``, ``Hermite``, ``HermiteE``) and ``numpy.poly1d``, or a list
   or tuple of them (one per component): exact ``.deriv(k)``;
3. a real constant (number or array, e.g. ``yaw = 0.0``): derivatives 0;
4. scipy ``BSpline``, ``PPoly`` (``CubicSpline``, ``Akima1DInterpolator``,
   ``PchipInterpolator``, ...) and ``BPoly``: ``spline(t, nu=k)``.  Orders
   above the degree are exactly 0.  A spline is only piecewise polynomial:
   derivatives of order >= its degree are discontinuous at the knots (a
   :class:`UserWarning` is issued), so use a spline of degree > the highest
   order needed (e.g. degree >= 7 for the quadrotor-load map).

References
----------
J. N. Lyness and C. B. Moler, "Numerical differentiation of analytic
functions", SIAM J. Numer. Anal. 4 (1967).  B. Fornberg, "Numerical
differentiation of analytic functions", ACM TOMS 7 (1981).  A. Griewank and
A. Walther, "Evaluating Derivatives", 2nd ed., SIAM (2008), ch. 13 (Taylor
arithmetic).
"""

from __future__ import annotations

import math
import numbers
import sys
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = [
    "FlatOutput",
    "Jet",
    "TAYLOR_PROTOCOL",
    "concatenate",
    "cos",
    "cross",
    "derivatives",
    "dot",
    "evaluate",
    "exp",
    "log",
    "matmul",
    "norm",
    "normalize",
    "reciprocal",
    "sin",
    "sqrt",
    "stack",
    "taylor_coefficients",
]

#: Name of the method that makes an object a "flat output with its own
#: derivatives": ``obj.__ltvgeo_taylor__(t, order)`` returns the Taylor
#: coefficients ``f^(k)(t)/k!`` with shape ``(len(t), order + 1, *shape)``.
TAYLOR_PROTOCOL = "__ltvgeo_taylor__"

_EPS = np.finfo(float).eps
_LADDER = np.arange(-1, 2)  # radius * 2**m, m = -1..1 (extended on demand)
_MAX_ROUNDS = 4  # ladder extensions by 1/4, 1/2, 2, 4 per round
_TARGET_RTOL = 1e-13  # extend the ladder while an end radius misses this
_CONVERGED = 1e-8  # tail / max|f| below which a circle counts as converged
_SYMMETRY_TOL = 1e-8  # |f(conj z) - conj f(z)| / max|f| allowed
_MAX_CHUNK = 1 << 21  # complex values per vectorized call (~32 MB)
_ROUNDING_CORRECTION = True  # remove the rounding of t + r cos(theta)

_POLY_TYPES = (
    np.polynomial.Polynomial,
    np.polynomial.Chebyshev,
    np.polynomial.Legendre,
    np.polynomial.Laguerre,
    np.polynomial.Hermite,
    np.polynomial.HermiteE,
    np.poly1d,
)


# --------------------------------------------------------------------------
# evaluation of user callables
# --------------------------------------------------------------------------


def _normalize_shape(shape: Any) -> tuple[int, ...] | None:
    if shape is None:
        return None
    if isinstance(shape, numbers.Integral):
        shape = (shape,)
    try:
        out = tuple(int(s) for s in shape)
    except TypeError as exc:
        raise TypeError(
            f"shape must be None, an int or a tuple of ints, got {shape!r}"
        ) from exc
    if any(s < 0 for s in out):
        raise ValueError(f"shape must have non-negative entries, got {out}")
    return out


def _to_array(obj: Any) -> np.ndarray:
    """Convert a callable's output to an array, broadcasting list components."""
    if isinstance(obj, (list, tuple)):
        if len(obj) == 0:
            return np.asarray(obj, dtype=float)
        parts = [_to_array(o) for o in obj]
        parts = np.broadcast_arrays(*parts)
        return np.stack(parts)
    if isinstance(obj, Jet):
        raise TypeError("expected an array-valued callable, got a Jet")
    return np.asarray(obj)


def _match_layout(y: np.ndarray, m: int, shape: tuple[int, ...]) -> np.ndarray | None:
    if y.dtype == object:
        return None
    if y.shape == shape:  # constant output
        return np.broadcast_to(y, (m,) + shape).copy()
    if y.shape == (m,) + shape:
        return y
    if y.shape == shape + (m,):
        return np.moveaxis(y, -1, 0)
    return None


def _loop(f: Callable, t: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    rows = []
    for ti in t:
        yi = _to_array(f(ti))
        if yi.shape != shape:
            tr = ti.real if np.iscomplexobj(ti) else ti
            raise ValueError(
                f"the callable returned shape {yi.shape} at t={tr:.17g}; "
                f"expected shape {shape}"
            )
        rows.append(yi)
    return np.stack(rows)


def evaluate(
    f: Callable, t: Any, shape: int | Sequence[int] | None = None
) -> np.ndarray:
    """Evaluate a user callable at many times with a normalized layout.

    Parameters
    ----------
    f : callable
        ``f(t)`` for a scalar or 1-D array ``t`` (real or complex).  For an
        array of ``M`` times it may return ``(M, *shape)``, ``(*shape, M)``
        (e.g. ``np.array([np.cos(t), np.sin(t), 0.5 * t])`` gives ``(3, M)``),
        a constant array of shape ``shape``, or a (nested) list of components
        some of which are constants (these are broadcast).  If the vectorized
        call raises or returns any other layout (e.g. a ragged
        ``np.array([np.cos(t), 0.5])``), ``f`` is called once per time
        (correct but slow).
    t : float, complex or array_like
        Scalar or 1-D array of ``M`` times.
    shape : int or tuple of int, optional
        Output shape at one time.  If omitted it is learned from one scalar
        call ``f(t[0])``.

    Returns
    -------
    numpy.ndarray
        ``(M, *shape)`` for 1-D ``t``, ``shape`` for scalar ``t``.

    Raises
    ------
    TypeError
        If ``f`` is not callable or ``t`` is not numeric.
    ValueError
        If ``t`` is not 0-D or 1-D, or the output shape is not ``shape``.

    Notes
    -----
    When ``M`` equals every entry of ``shape`` (e.g. 3 times of a 3-vector)
    the layouts ``(M, *shape)`` and ``(*shape, M)`` cannot be told apart;
    ``f`` is then called with one extra (repeated) time that is dropped.

    Examples
    --------
    >>> import numpy as np
    >>> from ltvgeo.taylor import evaluate
    >>> f = lambda t: np.array([np.cos(t), np.sin(t), 0.5 * t])
    >>> evaluate(f, np.linspace(0.0, 1.0, 5)).shape
    (5, 3)
    >>> evaluate(lambda t: np.eye(3), [0.0, 1.0]).shape
    (2, 3, 3)
    """
    if not callable(f):
        raise TypeError(f"f must be callable, got {type(f).__name__}")
    t_arr = np.asarray(t)
    if t_arr.dtype.kind not in "biufc":
        raise TypeError(f"t must be real or complex numbers, got dtype {t_arr.dtype}")
    if t_arr.ndim > 1:
        raise ValueError(f"t must be a scalar or a 1-D array, got shape {t_arr.shape}")
    scalar = t_arr.ndim == 0
    tv = np.atleast_1d(t_arr)
    if tv.dtype.kind in "biu":
        tv = tv.astype(float)
    shape = _normalize_shape(shape)
    if shape is None:
        if tv.size == 0:
            raise ValueError(
                "cannot learn the output shape from zero times; pass shape"
            )
        shape = _to_array(f(tv[0])).shape
    out = _evaluate_vector(f, tv, shape)
    return out[0] if scalar else out


def _evaluate_vector(f: Callable, tv: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    m = tv.size
    if m == 0:
        return np.empty((0,) + shape, dtype=np.result_type(tv.dtype, float))
    tcall = tv
    if shape and all(d == m for d in shape):
        tcall = np.append(tv, tv[-1])  # make the time axis identifiable
    try:
        y = _to_array(f(tcall))
    except Exception:  # vectorized call unsupported: per-point fallback
        y = None
    if y is not None:
        res = _match_layout(y, tcall.size, shape)
        if res is not None:
            return res[:m]
    return _loop(f, tv, shape)


# --------------------------------------------------------------------------
# derivative protocol
# --------------------------------------------------------------------------


def _spline_types() -> tuple[type, ...]:
    mod = sys.modules.get("scipy.interpolate")
    if mod is None:  # nothing from scipy.interpolate can have been built
        return ()
    return (mod.BSpline, mod.PPoly, mod.BPoly)


def _poly_taylor(polys: Sequence, t: np.ndarray, order: int) -> np.ndarray:
    out = np.zeros((t.size, order + 1, len(polys)))
    for i, p in enumerate(polys):
        for k in range(order + 1):
            out[:, k, i] = np.asarray(p.deriv(k)(t), dtype=float) / math.factorial(k)
    return out


def _spline_taylor(spl: Any, t: np.ndarray, order: int) -> np.ndarray:
    mod = sys.modules["scipy.interpolate"]
    degree = int(spl.k) if isinstance(spl, mod.BSpline) else spl.c.shape[0] - 1
    axis = int(getattr(spl, "axis", 0))
    if order >= degree:
        warnings.warn(
            f"derivatives of order >= {degree} of a degree-{degree} spline are "
            "piecewise constant (or 0) and discontinuous at its knots; use a "
            "spline of higher degree for smooth derivatives",
            UserWarning,
            stacklevel=4,
        )
    cols = []
    for k in range(order + 1):
        if k > degree:
            cols.append(np.zeros_like(cols[0]))
            continue
        v = np.moveaxis(np.asarray(spl(t, nu=k), dtype=float), axis, 0)
        cols.append(v / math.factorial(k))
    return np.stack(cols, axis=1)


def _protocol(f: Any) -> Callable[[np.ndarray, int], np.ndarray] | None:
    """Return ``g(t, order) -> coefficients`` if ``f`` has known derivatives."""
    method = getattr(type(f), TAYLOR_PROTOCOL, None)
    if method is not None:
        return lambda t, order: np.asarray(getattr(f, TAYLOR_PROTOCOL)(t, order))
    if isinstance(f, _POLY_TYPES):
        return lambda t, order: _poly_taylor([f], t, order)[..., 0]
    if (
        isinstance(f, (list, tuple))
        and len(f) > 0
        and all(isinstance(p, _POLY_TYPES) for p in f)
    ):
        return lambda t, order: _poly_taylor(f, t, order)
    splines = _spline_types()
    if splines and isinstance(f, splines):
        return lambda t, order: _spline_taylor(f, t, order)
    if not callable(f) and _is_numeric_constant(f):
        value = np.asarray(f, dtype=float)

        def const(t: np.ndarray, order: int) -> np.ndarray:
            out = np.zeros((t.size, order + 1) + value.shape)
            out[:, 0] = value
            return out

        return const
    return None


def _is_numeric_constant(f: Any) -> bool:
    if isinstance(f, (numbers.Real, np.ndarray)) and not isinstance(f, bool):
        return np.asarray(f).dtype.kind in "iuf"
    if isinstance(f, (list, tuple)) and f:
        try:
            return np.asarray(f).dtype.kind in "iuf"
        except ValueError:
            return False
    return False


# --------------------------------------------------------------------------
# Cauchy-FFT coefficients
# --------------------------------------------------------------------------


def _circle(n: int) -> np.ndarray:
    """Roots of unity with exact conjugate symmetry w[n-j] = conj(w[j])."""
    half = np.exp(2j * np.pi * np.arange(n // 2 + 1) / n)
    half[0] = 1.0
    half[-1] = -1.0
    return np.concatenate([half, np.conj(half[1:-1][::-1])])


def _analyticity_hint() -> str:
    return (
        "flat outputs must be analytic (complex-differentiable) numpy "
        "expressions of t that accept complex arrays (no abs, np.linalg.norm, "
        "np.real, comparisons, if/else on values, arctan2 or tables); "
        "otherwise supply the derivatives yourself: wrap the function in "
        "FlatOutput(f, derivs=[df, d2f, ...]), use a numpy.polynomial series "
        "or a scipy spline, or give the object a "
        f"{TAYLOR_PROTOCOL}(t, order) method"
    )


def _eval_complex(f: Callable, z: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    try:
        with np.errstate(all="ignore"):
            vals = evaluate(f, z, shape)
    except ValueError as exc:
        if "expected shape" in str(exc):
            raise
        raise TypeError(
            f"evaluating the callable at complex times failed ({exc}); "
            + _analyticity_hint()
        ) from exc
    except Exception as exc:
        raise TypeError(
            f"evaluating the callable at complex times failed "
            f"({type(exc).__name__}: {exc}); " + _analyticity_hint()
        ) from exc
    if vals.dtype.kind not in "biufc":
        raise TypeError(
            f"the callable returned dtype {vals.dtype} for complex times; "
            + _analyticity_hint()
        )
    return vals.reshape(z.size, -1)


def _check_center(t: np.ndarray, center: np.ndarray) -> None:
    """The values at the real times must be finite and real."""
    bad_t = ~np.isfinite(center).all(axis=1)
    if np.any(bad_t):
        raise ValueError(f"the callable is not finite at t={t[bad_t][0]:.17g}")
    scale = np.abs(center).max(axis=1, initial=0.0)
    imag = np.abs(center.imag).max(axis=1, initial=0.0)
    imag_bad = (imag > 1e-10 * scale) | ((scale == 0) & (imag > 0))
    if np.any(imag_bad):
        raise ValueError(
            f"the callable is complex at the real time t={t[imag_bad][0]:.17g}; "
            "flat outputs must be real for real t"
        )


def _cauchy_round(
    f: Callable,
    t: np.ndarray,
    radii: np.ndarray,
    w: np.ndarray,
    order: int,
    shape: tuple[int, ...],
    center: bool,
) -> dict[str, np.ndarray]:
    """One vectorized evaluation on circles ``radii`` (M, R) around ``t``.

    Only the upper half circles ``j = 0..N/2`` are evaluated; the lower half
    follows from the Schwarz reflection ``f(conj z) = conj f(z)``, which is
    verified on the full circles of the first time when ``center`` is set.
    """
    n = w.size
    h = n // 2
    m, nr = radii.shape
    wh = w[: h + 1]
    x = radii[:, :, None] * wh.real  # (M, R, h + 1)
    y = radii[:, :, None] * wh.imag
    tt = t[:, None, None]
    s = tt + x  # rounded real part; two-sum error e: tt + x = s + e exactly
    bb = s - tt
    e = (tt - (s - bb)) + (x - bb)
    parts = [(s + 1j * y).ravel()]
    if center:
        low = t[0] + radii[0, :, None] * w[h + 1 :]  # lower half, first time
        parts = [t.astype(complex), parts[0], low.ravel()]
    raw = _eval_complex(f, np.concatenate(parts), shape)
    p = raw.shape[1]
    out: dict[str, np.ndarray] = {}
    if center:
        out["center"] = raw[:m]
        _check_center(t, out["center"])
        low_vals = raw[m + m * nr * (h + 1) :].reshape(nr, h - 1, p)
        raw = raw[m : m + m * nr * (h + 1)]
    # layout (M, R, P, h + 1): the circle axis last and contiguous
    vals = np.ascontiguousarray(
        raw.reshape(m, nr, h + 1, p).transpose(0, 1, 3, 2), dtype=complex
    )
    finite = np.isfinite(vals).all(axis=-1)  # (M, R, P)
    if not finite.all():
        vals = np.where(finite[..., None], vals, 0.0)
    realvalued = ~np.any(vals.imag[..., 1:h], axis=-1) & finite
    if realvalued.any():
        dev = np.abs(vals - vals[..., :1]).max(axis=-1)
        if np.any(realvalued & (dev > 0)):
            raise TypeError(
                "the callable returns real values for complex times, so it is "
                "not analytic (it probably uses abs, norm or .real); "
                + _analyticity_hint()
            )
    # a_k = (1/N) sum_j f_j w_j^-k for conjugate-symmetric f_j: a real
    # inverse FFT of the conjugated half (numpy's irfft includes the 1/N)
    a = np.fft.irfft(np.conj(vals), n=n, axis=-1)
    if _ROUNDING_CORRECTION and np.any(e):
        # first-order correction for the rounding of the points' real parts:
        # f(exact point) = f(computed point) + f'(point) e, with the spectral
        # derivative f'(z_j) = sum_k k a_k w_j^(k-1) / r
        fprime = np.fft.ifft(a * np.arange(n), axis=-1)[..., : h + 1] * n
        fprime /= radii[:, :, None, None] * wh
        fprime *= e[:, :, None, :]
        a += np.fft.irfft(np.conj(fprime), n=n, axis=-1)
    absa = np.abs(a)
    fmax = np.abs(vals).max(axis=-1)  # (M, R, P)
    ksum = absa[..., :h] @ np.arange(h, dtype=float)
    noise = _EPS * (4.0 * fmax + ksum)
    tail = absa[..., n - max(4, n // 8) :].max(axis=-1)
    converged = finite & ((tail <= _CONVERGED * fmax) | (fmax == 0))
    if center:
        # Schwarz reflection on the full circles of the first time
        lv = np.ascontiguousarray(low_vals.transpose(0, 2, 1), dtype=complex)
        mirror = np.conj(vals[0, :, :, h - 1 : 0 : -1])  # j = N-1 .. h+1 -> 1..h-1
        with np.errstate(invalid="ignore"):
            asym = np.abs(lv - mirror).max(axis=-1, initial=0.0)  # (R, P)
        bad = converged[0] & ~(asym <= _SYMMETRY_TOL * fmax[0] + noise[0])
        if np.any(bad):
            i = np.argwhere(bad)[0]
            raise ValueError(
                f"the callable violates f(conj z) = conj f(z) near t={t[0]:.17g} "
                f"(radius {radii[0, i[0]]:.3g}), so it is not a real-analytic "
                "function of t; " + _analyticity_hint()
            )
    # only circles whose tail has decayed are eligible (an enclosed
    # singularity shows up as a large tail of negative powers)
    err_a = np.where(converged, tail + noise, np.inf)[..., None]  # (M,R,P,1)
    rk = radii[:, :, None, None] ** np.arange(order + 1)  # (M, R, 1, K+1)
    coef = a[..., : order + 1] / rk
    err = err_a / rk
    best = np.argmin(err, axis=1)[:, None]  # (M, 1, P, K+1)
    rad = np.broadcast_to(radii[:, :, None, None], err.shape)
    for key, arr in (("coef", coef), ("err", err), ("radius", rad)):
        out[key] = np.take_along_axis(arr, best, axis=1)[:, 0].transpose(0, 2, 1)
    out["converged"] = converged.any(axis=1)  # (M, P)
    out["finite"] = finite.any(axis=1)
    return out


def _merge(old: dict, new: dict, idx: np.ndarray) -> None:
    better = new["err"] < old["err"][idx]
    for key in ("coef", "err", "radius"):
        sub = old[key][idx]
        old[key][idx] = np.where(better, new[key], sub)
    old["converged"][idx] |= new["converged"]
    old["finite"][idx] |= new["finite"]


def _cauchy(
    f: Callable,
    t: np.ndarray,
    order: int,
    shape: tuple[int, ...],
    r0: np.ndarray,
    n: int,
    adapt: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    w = _circle(n)
    ladder = _LADDER if adapt else np.zeros(1)
    radii = r0[:, None] * 2.0**ladder
    # one extra order so that every order has two neighbours (error scale)
    res = _cauchy_round(f, t, radii, w, order + 1, shape, center=True)
    center = res.pop("center")
    lo = radii.min(axis=1)
    hi = radii.max(axis=1)
    for _ in range(_MAX_ROUNDS if adapt else 0):
        c, err, rad = res["coef"], res["err"], res["radius"]
        # error scale of c_k: |c_k|, or the geometric mean of its neighbours
        # near a zero of f^(k) (relative error there says nothing)
        ac = np.where(np.abs(c) > 2.0 * err, np.abs(c), 0.0)
        scl = ac.copy()
        scl[:, 1:-1] = np.maximum(ac[:, 1:-1], np.sqrt(ac[:, :-2] * ac[:, 2:]))
        signif = scl > 2.0 * err
        miss = signif & (err > _TARGET_RTOL * scl)
        miss[:, 0] = False
        miss[:, -1] = False
        at_hi = miss & (rad == hi[:, None, None])
        at_lo = miss & (rad == lo[:, None, None])
        need = at_hi.any(axis=(1, 2)) | at_lo.any(axis=(1, 2))
        need |= ~res["converged"].all(axis=1)
        if not need.any():
            break
        idx = np.flatnonzero(need)
        new_r = np.stack([lo[idx] / 4, lo[idx] / 2, hi[idx] * 2, hi[idx] * 4], axis=1)
        new = _cauchy_round(f, t[idx], new_r, w, order + 1, shape, center=False)
        _merge(res, new, idx)
        lo[idx] /= 4
        hi[idx] *= 4
    if not res["finite"].all():
        i = np.argwhere(~res["finite"])[0]
        raise ValueError(
            f"the callable is not finite on any circle around t={t[i[0]]:.17g} "
            f"(radii {lo[i[0]]:.3g} to {hi[i[0]]:.3g}); a singularity is "
            "closer than the smallest radius: pass a smaller radius="
        )
    if not res["converged"].all():
        i = np.argwhere(~res["converged"])[0]
        raise ValueError(
            f"the Cauchy coefficients of the callable do not decay on any "
            f"circle around t={t[i[0]]:.17g} (radii {lo[i[0]]:.3g} to "
            f"{hi[i[0]]:.3g}): it is not analytic there, or it has a "
            "singularity closer than the smallest radius (then pass a smaller "
            "radius=); " + _analyticity_hint()
        )
    coef, err, rad = (res[k][:, : order + 1] for k in ("coef", "err", "radius"))
    # c_0 from the real evaluation itself
    coef[:, 0] = center.real
    slope = np.abs(coef[:, 1]) if order else 0.0
    err[:, 0] = _EPS * (np.abs(center.real) + np.abs(t)[:, None] * slope)
    rad[:, 0] = 0.0
    return coef, err, rad


def _probe_shape(f: Callable, t0: Any) -> tuple[int, ...]:
    """Output shape from one call at a scalar time."""
    try:
        return _to_array(f(t0)).shape
    except Exception as exc:
        raise TypeError(
            f"calling the flat output at the scalar time t={float(t0):.17g} failed "
            f"({type(exc).__name__}: {exc}); make it accept scalars or pass shape="
        ) from exc


def _check_order(order: Any) -> int:
    if isinstance(order, bool) or not isinstance(order, numbers.Integral):
        raise TypeError(f"order must be a non-negative int, got {order!r}")
    if order < 0:
        raise ValueError(f"order must be a non-negative int, got {order}")
    return int(order)


def _check_times(t: Any) -> tuple[np.ndarray, bool]:
    t_arr = np.asarray(t)
    if t_arr.dtype.kind not in "biuf":
        raise TypeError(f"t must be real times, got dtype {t_arr.dtype}")
    if t_arr.ndim > 1:
        raise ValueError(f"t must be a scalar or a 1-D array, got shape {t_arr.shape}")
    tv = np.atleast_1d(t_arr).astype(float)
    if not np.isfinite(tv).all():
        raise ValueError("t must be finite")
    return tv, t_arr.ndim == 0


def taylor_coefficients(
    f: Callable | Any,
    t: Any,
    order: int,
    *,
    shape: int | Sequence[int] | None = None,
    radius: float | Any = None,
    npoints: int | None = None,
    adapt: bool = True,
    full_output: bool = False,
) -> np.ndarray | tuple[np.ndarray, dict[str, Any]]:
    """Taylor coefficients ``c_k = f^(k)(t) / k!`` of a flat output.

    Objects following the derivative protocol (see the module documentation)
    are differentiated exactly; any other callable must be analytic and is
    differentiated with the Cauchy integral on complex circles (one FFT per
    circle, radius chosen per time, order and component).

    Parameters
    ----------
    f : callable, protocol object or constant
        ``f(t)`` returning an array of shape ``shape`` per time (layouts as in
        :func:`evaluate`), an object with known derivatives, or a real
        constant (number or array).
    t : float or array_like
        Real time or 1-D array of ``M`` real times.
    order : int
        Highest order ``K >= 0``.
    shape : int or tuple of int, optional
        Output shape of ``f`` at one time; learned from ``f(t[0])`` if omitted.
    radius : float or array_like, optional
        Time scale of ``f`` (per time if an array): the centre of the ladder
        of circle radii.  Default 1.0.  With ``adapt=False`` the single
        radius used.
    npoints : int, optional
        Points per circle ``N`` (even, >= ``2 (K + 1) + 8``).  Default 64, or
        the next power of two >= ``4 (K + 1)`` for ``K > 15``.
    adapt : bool, default True
        Choose the radius from a ladder (see the module documentation).
    full_output : bool, default False
        Also return a dictionary with ``"error"`` (estimated absolute error,
        same shape as the coefficients), ``"radius"`` (radius used per
        coefficient; 0 for ``c_0``, NaN for protocol objects) and
        ``"method"`` (``"cauchy"`` or ``"protocol"``).

    Returns
    -------
    coeffs : numpy.ndarray
        ``(M, K + 1, *shape)`` for 1-D ``t``; ``(K + 1, *shape)`` for scalar
        ``t``.  Real.
    info : dict
        Only if ``full_output``.

    Raises
    ------
    TypeError
        If ``f`` fails on complex input or is visibly not analytic, or for
        arguments of the wrong type.
    ValueError
        If ``f`` is not finite or not real at some time, has the wrong output
        shape, its coefficients do not converge on any circle, or for
        invalid arguments.

    Examples
    --------
    >>> import numpy as np
    >>> from ltvgeo.taylor import taylor_coefficients
    >>> c = taylor_coefficients(np.exp, 0.0, 4)
    >>> np.allclose(c, [1, 1, 1 / 2, 1 / 6, 1 / 24], rtol=1e-14)
    True
    >>> f = lambda t: np.array([np.cos(t), np.sin(t), 0.5 * t])
    >>> taylor_coefficients(f, np.linspace(0, 1, 5), 6).shape
    (5, 7, 3)
    """
    order = _check_order(order)
    tv, scalar = _check_times(t)
    shape = _normalize_shape(shape)
    proto = _protocol(f)
    m = tv.size
    if proto is not None:
        coef = np.asarray(proto(tv, order), dtype=float)
        if shape is not None and coef.shape != (m, order + 1) + shape:
            raise ValueError(
                f"the {TAYLOR_PROTOCOL} result has shape {coef.shape}; "
                f"expected {(m, order + 1) + shape}"
            )
        if coef.shape[:2] != (m, order + 1):
            raise ValueError(
                f"the {TAYLOR_PROTOCOL} result has shape {coef.shape}; "
                f"expected ({m}, {order + 1}, *shape)"
            )
        err = np.zeros_like(coef)
        rad = np.full(coef.shape, np.nan)
        method = "protocol"
    else:
        if not callable(f):
            raise TypeError(
                f"f must be callable or follow the derivative protocol, got "
                f"{type(f).__name__}"
            )
        if shape is None:
            if m == 0:
                raise ValueError("cannot learn the output shape from zero times")
            shape = _probe_shape(f, tv[0])
        r0 = 1.0 if radius is None else radius
        r0 = np.broadcast_to(np.asarray(r0, dtype=float), tv.shape).copy()
        if not (np.isfinite(r0).all() and (r0 > 0).all()):
            raise ValueError(f"radius must be positive and finite, got {radius!r}")
        n = npoints
        if n is None:
            n = 64 if order <= 15 else 1 << int(math.ceil(math.log2(4 * (order + 1))))
        if isinstance(n, bool) or not isinstance(n, numbers.Integral):
            raise TypeError(f"npoints must be an int, got {npoints!r}")
        if n % 2 or n < 2 * (order + 1) + 8:
            raise ValueError(
                f"npoints must be even and >= 2*(order+1)+8 = {2 * order + 10}, got {n}"
            )
        p = max(1, math.prod(shape))
        per_time = p * (1 + len(_LADDER) * (n // 2 + 1))
        step = max(1, _MAX_CHUNK // per_time)
        parts = (
            [
                _cauchy(
                    f, tv[i : i + step], order, shape, r0[i : i + step], int(n), adapt
                )
                for i in range(0, max(m, 1), step)
            ]
            if m
            else []
        )
        full = (m, order + 1) + shape
        if parts:
            coef, err, rad = (
                np.concatenate([q[j] for q in parts]).reshape(full) for j in range(3)
            )
        else:
            coef = err = rad = np.zeros(full)
        method = "cauchy"
    if scalar:
        coef, err, rad = coef[0], err[0], rad[0]
    if full_output:
        return coef, {"error": err, "radius": rad, "method": method}
    return coef


def derivatives(
    f: Callable | Any,
    t: Any,
    order: int,
    **kwargs: Any,
) -> np.ndarray | tuple[np.ndarray, dict[str, Any]]:
    """Time derivatives ``f^(k)(t)``, ``k = 0..order``, of a flat output.

    Same as :func:`taylor_coefficients` (same keyword arguments) but scaled by
    ``k!``.  With ``full_output=True`` the error estimate is scaled too.

    Parameters
    ----------
    f : callable or protocol object
        The flat output.
    t : float or array_like
        Real time or 1-D array of times.
    order : int
        Highest derivative order.
    **kwargs
        ``shape``, ``radius``, ``npoints``, ``adapt``, ``full_output`` as in
        :func:`taylor_coefficients`.

    Returns
    -------
    numpy.ndarray or tuple
        ``(M, order + 1, *shape)`` (``(order + 1, *shape)`` for scalar ``t``),
        and the info dictionary if ``full_output``.

    Examples
    --------
    >>> import numpy as np
    >>> from ltvgeo.taylor import derivatives
    >>> d = derivatives(np.sin, 0.0, 3)
    >>> np.allclose(d, [0, 1, 0, -1], atol=1e-14)
    True
    """
    res = taylor_coefficients(f, t, order, **kwargs)
    coef = res[0] if isinstance(res, tuple) else res
    axis = 0 if np.ndim(t) == 0 else 1
    fact = np.array([math.factorial(k) for k in range(order + 1)], dtype=float)
    fact = fact.reshape((-1,) + (1,) * (coef.ndim - axis - 1))
    out = coef * fact
    if isinstance(res, tuple):
        info = dict(res[1])
        info["error"] = info["error"] * fact
        return out, info
    return out


class FlatOutput:
    """A flat output with optional explicit derivatives.

    Implements the derivative protocol ``__ltvgeo_taylor__``: orders up to
    ``len(derivs)`` come from the given callables, higher orders from the
    Cauchy-FFT method applied to the highest given derivative (or to ``f``).
    With ``jet=True``, ``f`` is evaluated on a :class:`Jet` of time and all
    orders are exact.

    Parameters
    ----------
    f : callable
        ``f(t)``, layouts as in :func:`evaluate`.
    derivs : sequence of callable, optional
        ``[df, d2f, ...]``: the first, second, ... derivative of ``f``.
    shape : int or tuple of int, optional
        Output shape at one time (learned from ``f`` if omitted).
    jet : bool, default False
        ``f`` accepts a :class:`Jet` of time (value shape ``(M,)``) and returns
        a Jet of value shape ``(M, *shape)``, e.g. written with
        ``np.cos`` and :func:`stack` (``axis=-1``).
    **taylor_kw
        Keyword arguments (``radius``, ``npoints``) for the Cauchy fallback.

    Examples
    --------
    >>> import numpy as np
    >>> from ltvgeo.taylor import FlatOutput, derivatives
    >>> x = FlatOutput(np.sin, derivs=[np.cos])
    >>> d = derivatives(x, 0.0, 3)  # f, f' exact; f'', f''' via the FFT of cos
    >>> np.allclose(d, [0, 1, 0, -1], atol=1e-13)
    True
    """

    def __init__(
        self,
        f: Callable,
        derivs: Sequence[Callable] | None = None,
        *,
        shape: int | Sequence[int] | None = None,
        jet: bool = False,
        **taylor_kw: Any,
    ) -> None:
        if not callable(f):
            raise TypeError(f"f must be callable, got {type(f).__name__}")
        derivs = tuple(derivs or ())
        for i, d in enumerate(derivs):
            if not callable(d):
                raise TypeError(f"derivs[{i}] must be callable, got {type(d).__name__}")
        unknown = set(taylor_kw) - {"radius", "npoints", "adapt"}
        if unknown:
            raise TypeError(f"unexpected keyword arguments {sorted(unknown)}")
        self.f = f
        self.derivs = derivs
        self.shape = _normalize_shape(shape)
        self.jet = bool(jet)
        self.taylor_kw = dict(taylor_kw)

    def __call__(self, t: Any) -> Any:
        """Evaluate ``f(t)``.

        Parameters
        ----------
        t : float or array_like
            Time(s).

        Returns
        -------
        Any
            Whatever ``f`` returns.
        """
        return self.f(t)

    def __repr__(self) -> str:
        return f"FlatOutput({self.f!r}, derivs={len(self.derivs)}, jet={self.jet})"

    def __ltvgeo_taylor__(self, t: np.ndarray, order: int) -> np.ndarray:
        """Return the Taylor coefficients at times ``t`` (derivative protocol).

        Parameters
        ----------
        t : array_like
            1-D array of ``M`` real times.
        order : int
            Highest order.

        Returns
        -------
        numpy.ndarray
            ``(M, order + 1, *shape)``.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if self.jet:
            out = self.f(Jet.variable(t, order))
            if not isinstance(out, Jet):
                raise TypeError("with jet=True, f must return a Jet")
            if out.shape[:1] != t.shape:
                raise ValueError(
                    f"f returned a Jet of value shape {out.shape}; expected "
                    f"({t.size}, *shape)"
                )
            return np.moveaxis(out.coeffs, 0, 1)
        shape = self.shape
        if shape is None:
            shape = _probe_shape(self.f, t[0])
        nd = min(order, len(self.derivs))
        cols = [evaluate(self.f, t, shape)]
        for k in range(1, nd + 1):
            cols.append(evaluate(self.derivs[k - 1], t, shape) / math.factorial(k))
        out = np.stack(cols, axis=1).astype(float)
        if order > nd:
            g = self.derivs[nd - 1] if nd else self.f
            b = taylor_coefficients(g, t, order - nd, shape=shape, **self.taylor_kw)
            j = np.arange(1, order - nd + 1)
            scale = np.array(
                [math.factorial(i) / math.factorial(nd + i) for i in j]
            ).reshape((1, -1) + (1,) * len(shape))
            out = np.concatenate([out, b[:, 1:] * scale], axis=1)
        return out


# --------------------------------------------------------------------------
# Jet: truncated Taylor arithmetic
# --------------------------------------------------------------------------


def _expand(c: np.ndarray, nd: int) -> np.ndarray:
    """Insert axes after the coefficient axis so that c has value ndim nd."""
    extra = nd - (c.ndim - 1)
    if extra <= 0:
        return c
    return c.reshape(c.shape[:1] + (1,) * extra + c.shape[1:])


def _coef_pair(a: Jet, b: Jet) -> tuple[np.ndarray, np.ndarray]:
    k = min(a.order, b.order)
    nd = max(a.ndim, b.ndim)
    return _expand(a.coeffs[: k + 1], nd), _expand(b.coeffs[: k + 1], nd)


def _cauchy_product(
    a: np.ndarray, b: np.ndarray, op: Callable = np.multiply
) -> np.ndarray:
    k = a.shape[0]
    first = op(a[0], b[0])
    out = np.empty((k,) + first.shape, dtype=first.dtype)
    out[0] = first
    for j in range(1, k):
        out[j] = op(a[: j + 1], b[j::-1]).sum(axis=0)
    return out


def _const(x: Any) -> np.ndarray:
    arr = np.asarray(x)
    if arr.dtype.kind not in "biufc":
        raise TypeError(f"cannot combine a Jet with {type(x).__name__}")
    return arr


def _add(a: Any, b: Any) -> Jet:
    if isinstance(a, Jet) and isinstance(b, Jet):
        ca, cb = _coef_pair(a, b)
        return Jet(ca + cb)
    if isinstance(b, Jet):
        a, b = b, a
    x = _const(b)
    nd = max(a.ndim, x.ndim)
    c = _expand(a.coeffs, nd)
    bshape = np.broadcast_shapes(c.shape[1:], x.shape)
    out = np.array(np.broadcast_to(c, c.shape[:1] + bshape), dtype=np.result_type(c, x))
    out[0] += x
    return Jet(out)


def _neg(a: Jet) -> Jet:
    return Jet(-a.coeffs)


def _sub(a: Any, b: Any) -> Jet:
    if isinstance(b, Jet):
        return _add(a, _neg(b))
    return _add(a, -_const(b))


def _mul(a: Any, b: Any) -> Jet:
    if isinstance(a, Jet) and isinstance(b, Jet):
        return Jet(_cauchy_product(*_coef_pair(a, b)))
    if isinstance(b, Jet):
        a, b = b, a
    x = _const(b)
    return Jet(_expand(a.coeffs, x.ndim) * x)


def _div(a: Any, b: Any) -> Jet:
    if not isinstance(b, Jet):
        x = _const(b)
        return Jet(_expand(a.coeffs, x.ndim) / x)
    if not isinstance(a, Jet):
        a = Jet.constant(a, b.order)
    ca, cb = _coef_pair(a, b)
    shape = np.broadcast_shapes(ca.shape, cb.shape)
    q = np.empty(shape, dtype=np.result_type(ca, cb, float))
    inv0 = 1.0 / cb[0]
    q[0] = ca[0] * inv0
    for k in range(1, shape[0]):
        q[k] = (ca[k] - (cb[1 : k + 1] * q[k - 1 :: -1]).sum(axis=0)) * inv0
    return Jet(q)


class Jet:
    """Truncated Taylor series ``sum_k c[k] tau^k`` with array coefficients.

    The coefficient axis is FIRST: ``coeffs`` has shape ``(K + 1, *shape)``
    where ``shape`` is the value shape (batch and value axes, e.g. ``(M, 3)``
    for ``M`` times of a 3-vector).  All operations act on the value shape
    with numpy semantics and are exact truncated-series operations (Cauchy
    products, ``O(K^2)`` vectorized over the value axes); binary operations
    between Jets of different orders truncate to the lower order.  Constants
    (arrays, scalars) combine with Jets by broadcasting.

    numpy ufuncs ``add, subtract, multiply, divide, negative, positive,
    reciprocal, square, sqrt, exp, log, sin, cos, power`` (scalar exponent),
    ``matmul`` and the functions ``np.stack, np.concatenate, np.cross,
    np.transpose, np.swapaxes, np.sum`` dispatch to Jets, so numpy
    expressions such as ``np.cos(psi)`` work.  ``np.array([jet, ...])`` does
    not (it builds an object array): use :func:`stack`.

    Parameters
    ----------
    coeffs : array_like
        Coefficients, shape ``(K + 1, *shape)``.

    Examples
    --------
    >>> import numpy as np
    >>> from ltvgeo.taylor import Jet
    >>> t = Jet.variable(0.0, 4)
    >>> (1 / (1 - t)).coeffs
    array([1., 1., 1., 1., 1.])
    >>> np.round(np.sin(t).derivatives(), 12) + 0.0
    array([ 0.,  1.,  0., -1.,  0.])
    """

    __slots__ = ("_c",)

    def __init__(self, coeffs: Any) -> None:
        c = np.asarray(coeffs)
        if c.ndim < 1 or c.shape[0] < 1:
            raise ValueError(
                f"coeffs must have shape (K + 1, *shape) with K >= 0, got {c.shape}"
            )
        if c.dtype.kind not in "biufc":
            raise TypeError(f"coeffs must be numeric, got dtype {c.dtype}")
        if c.dtype.kind in "biu":
            c = c.astype(float)
        self._c = c

    # ---- construction -----------------------------------------------------
    @classmethod
    def constant(cls, x: Any, order: int) -> Jet:
        """Make a constant Jet: value ``x``, higher coefficients 0.

        Parameters
        ----------
        x : array_like
            The value (its shape is the value shape).
        order : int
            Truncation order ``K``.

        Returns
        -------
        Jet
        """
        order = _check_order(order)
        x = _const(x)
        c = np.zeros((order + 1,) + x.shape, dtype=np.result_type(x, float))
        c[0] = x
        return cls(c)

    @classmethod
    def variable(cls, t: Any, order: int) -> Jet:
        """Make the independent variable: value ``t``, first coefficient 1.

        Parameters
        ----------
        t : array_like
            Expansion point(s), e.g. a 1-D array of times (value shape
            ``t.shape``).
        order : int
            Truncation order ``K``.

        Returns
        -------
        Jet
            ``t + tau``; functions of it give their Taylor series in ``tau``.
        """
        j = cls.constant(t, order)
        if order >= 1:
            j._c[1] = 1.0
        return j

    @classmethod
    def from_taylor(cls, coeffs: Any, axis: int = 0) -> Jet:
        """Make a Jet from Taylor coefficients whose coefficient axis is ``axis``.

        Parameters
        ----------
        coeffs : array_like
            Taylor coefficients ``c_k``.
        axis : int, default 0
            Position of the coefficient axis in ``coeffs``; e.g. ``axis=1`` for
            ``taylor_coefficients(f, t, K)`` at an array of times (value shape
            ``(M, *shape)``).

        Returns
        -------
        Jet
        """
        return cls(np.moveaxis(np.asarray(coeffs), axis, 0))

    @classmethod
    def from_callable(cls, f: Callable | Any, t: Any, order: int, **kwargs: Any) -> Jet:
        """Make the Jet of a flat output at times ``t`` via :func:`taylor_coefficients`.

        Parameters
        ----------
        f : callable or protocol object
            The flat output.
        t : float or array_like
            Real time or 1-D array of ``M`` times.
        order : int
            Truncation order ``K``.
        **kwargs
            Passed to :func:`taylor_coefficients` (``shape``, ``radius``, ...).

        Returns
        -------
        Jet
            Value shape ``(M, *shape)`` (``shape`` for scalar ``t``).
        """
        c = taylor_coefficients(f, t, order, **kwargs)
        return cls.from_taylor(c, axis=0 if np.ndim(t) == 0 else 1)

    # ---- properties -------------------------------------------------------
    @property
    def coeffs(self) -> np.ndarray:
        """Coefficient array ``(K + 1, *shape)`` (do not modify in place)."""
        return self._c

    @property
    def order(self) -> int:
        """Truncation order ``K``."""
        return self._c.shape[0] - 1

    @property
    def shape(self) -> tuple[int, ...]:
        """Value shape."""
        return self._c.shape[1:]

    @property
    def ndim(self) -> int:
        """Number of value axes."""
        return self._c.ndim - 1

    @property
    def dtype(self) -> np.dtype:
        """Coefficient dtype."""
        return self._c.dtype

    @property
    def value(self) -> np.ndarray:
        """The value ``c[0]``."""
        return self._c[0]

    def derivatives(self) -> np.ndarray:
        """Return the derivatives ``k! c[k]``.

        Returns
        -------
        numpy.ndarray
            Shape ``(K + 1, *shape)``.
        """
        fact = np.array([math.factorial(k) for k in range(self.order + 1)], dtype=float)
        return self._c * fact.reshape((-1,) + (1,) * self.ndim)

    def derivative(self) -> Jet:
        """Differentiate: ``d[k] = (k + 1) c[k + 1]``.

        Returns
        -------
        Jet
            The derivative series, of order ``K - 1``.

        Raises
        ------
        ValueError
            For a Jet of order 0.
        """
        if self.order == 0:
            raise ValueError("cannot differentiate a Jet of order 0")
        k = np.arange(1, self.order + 1, dtype=float).reshape((-1,) + (1,) * self.ndim)
        return Jet(self._c[1:] * k)

    def truncate(self, order: int) -> Jet:
        """Truncate the series to a lower order.

        Parameters
        ----------
        order : int
            New order, ``<= K``.

        Returns
        -------
        Jet
        """
        order = _check_order(order)
        if order > self.order:
            raise ValueError(f"order {order} exceeds the Jet's order {self.order}")
        return Jet(self._c[: order + 1])

    def __repr__(self) -> str:
        return f"Jet(order={self.order}, shape={self.shape})"

    def __len__(self) -> int:
        if self.ndim == 0:
            raise TypeError("len() of a scalar Jet")
        return self.shape[0]

    def __iter__(self) -> Any:
        for i in range(len(self)):
            yield self[i]

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        raise TypeError(
            "a Jet cannot be converted to a numpy array (np.array([jet, ...]) "
            "would build an object array): use ltvgeo.taylor.stack([...]) to "
            "combine Jets, or .coeffs / .value / .derivatives() for arrays"
        )

    # ---- indexing and shape ----------------------------------------------
    def __getitem__(self, key: Any) -> Jet:
        if not isinstance(key, tuple):
            key = (key,)
        return Jet(self._c[(slice(None),) + key])

    def _axis(self, axis: int, nd: int | None = None) -> int:
        nd = self.ndim if nd is None else nd
        if not -nd <= axis < nd:
            raise ValueError(f"axis {axis} out of range for value ndim {nd}")
        return axis % nd + 1

    def transpose(self, *axes: Any) -> Jet:
        """Permute value axes (reversed if none given), like ``ndarray.transpose``.

        Parameters
        ----------
        *axes : int or tuple of int, optional
            Permutation of the value axes.

        Returns
        -------
        Jet
        """
        if len(axes) == 1 and (axes[0] is None or isinstance(axes[0], (tuple, list))):
            axes = axes[0]
        if not axes:
            perm = tuple(range(self.ndim, 0, -1))
        else:
            perm = tuple(self._axis(a) for a in axes)
        return Jet(self._c.transpose((0,) + perm))

    @property
    def T(self) -> Jet:  # noqa: N802
        """Value axes reversed."""
        return self.transpose()

    @property
    def mT(self) -> Jet:  # noqa: N802
        """Last two value axes swapped (matrix transpose)."""
        return self.swapaxes(-1, -2)

    def swapaxes(self, axis1: int, axis2: int) -> Jet:
        """Swap two value axes.

        Parameters
        ----------
        axis1, axis2 : int
            Value axes (negative counts from the end).

        Returns
        -------
        Jet
        """
        return Jet(self._c.swapaxes(self._axis(axis1), self._axis(axis2)))

    def reshape(self, *shape: Any) -> Jet:
        """Reshape the value axes.

        Parameters
        ----------
        *shape : int or tuple of int
            New value shape (one entry may be -1).

        Returns
        -------
        Jet
        """
        if len(shape) == 1 and isinstance(shape[0], (tuple, list)):
            shape = tuple(shape[0])
        return Jet(self._c.reshape(self._c.shape[:1] + tuple(shape)))

    def sum(self, axis: int | tuple[int, ...] | None = None) -> Jet:
        """Sum over value axes.

        Parameters
        ----------
        axis : int or tuple of int, optional
            Value axes to sum over (all if None).

        Returns
        -------
        Jet
        """
        if axis is None:
            ax = tuple(range(1, self._c.ndim))
        elif isinstance(axis, tuple):
            ax = tuple(self._axis(a) for a in axis)
        else:
            ax = self._axis(axis)
        return Jet(self._c.sum(axis=ax))

    # ---- arithmetic --------------------------------------------------------
    def __neg__(self) -> Jet:
        return _neg(self)

    def __pos__(self) -> Jet:
        return self

    def __add__(self, other: Any) -> Jet:
        return _add(self, other)

    __radd__ = __add__

    def __sub__(self, other: Any) -> Jet:
        return _sub(self, other)

    def __rsub__(self, other: Any) -> Jet:
        return _add(_neg(self), other)

    def __mul__(self, other: Any) -> Jet:
        return _mul(self, other)

    __rmul__ = __mul__

    def __truediv__(self, other: Any) -> Jet:
        return _div(self, other)

    def __rtruediv__(self, other: Any) -> Jet:
        return _div(other, self)

    def __pow__(self, p: Any) -> Jet:
        return _power(self, p)

    def __rpow__(self, base: Any) -> Jet:
        return _power(base, self)

    def __matmul__(self, other: Any) -> Jet:
        return matmul(self, other)

    def __rmatmul__(self, other: Any) -> Jet:
        return matmul(other, self)

    # ---- numpy interoperability -------------------------------------------
    def __array_ufunc__(
        self, ufunc: Any, method: str, *inputs: Any, **kwargs: Any
    ) -> Any:
        if method != "__call__" or kwargs:
            return NotImplemented
        handler = _UFUNCS.get(ufunc)
        if handler is None:
            return NotImplemented
        return handler(*inputs)

    def __array_function__(self, func: Any, types: Any, args: Any, kwargs: Any) -> Any:
        handler = _FUNCTIONS.get(func)
        if handler is None:
            return NotImplemented
        return handler(*args, **kwargs)


def _power(a: Any, p: Any) -> Jet:
    if not isinstance(a, Jet) or isinstance(p, Jet):
        return exp(log(a) * p)
    if isinstance(p, numbers.Integral) and p >= 0:
        out = Jet.constant(np.ones(a.shape, dtype=a.dtype), a.order)
        base, e = a, int(p)
        while e:  # exact repeated squaring (works for a_0 = 0)
            if e & 1:
                out = out * base
            e >>= 1
            if e:
                base = base * base
        return out
    p = float(p) if not np.ndim(p) else np.asarray(p, dtype=float)
    c = a.coeffs
    b = np.empty(
        np.broadcast_shapes(c.shape, np.shape(p)), dtype=np.result_type(c, float)
    )
    b[0] = c[0] ** p
    inv0 = 1.0 / c[0]
    i = np.arange(1, a.order + 1, dtype=float).reshape((-1,) + (1,) * a.ndim)
    for k in range(1, a.order + 1):
        wts = (p + 1.0) * i[:k] - k
        b[k] = (wts * c[1 : k + 1] * b[k - 1 :: -1]).sum(axis=0) * inv0 / k
    return Jet(b)


def _weights(k: int, nd: int) -> np.ndarray:
    return np.arange(1, k + 1, dtype=float).reshape((-1,) + (1,) * nd)


def sqrt(a: Any) -> Any:
    """Square root of a Jet (exact recurrence) or an array (``np.sqrt``).

    Parameters
    ----------
    a : Jet or array_like
        Argument; a Jet gives the exact truncated series, an array the
        plain numpy result.

    Returns
    -------
    Jet or numpy.ndarray
        Same type and value shape as ``a``.
    """
    if not isinstance(a, Jet):
        return np.sqrt(a)
    c = a.coeffs
    s = np.empty(c.shape, dtype=np.result_type(c, float))
    s[0] = np.sqrt(c[0])
    inv = 0.5 / s[0]
    for k in range(1, a.order + 1):
        acc = c[k] - (s[1:k] * s[k - 1 : 0 : -1]).sum(axis=0) if k > 1 else c[k]
        s[k] = acc * inv
    return Jet(s)


def reciprocal(a: Any) -> Any:
    """Compute ``1 / a`` for a Jet (exact recurrence) or an array.

    Parameters
    ----------
    a : Jet or array_like
        Argument; a Jet gives the exact truncated series, an array the
        plain numpy result.

    Returns
    -------
    Jet or numpy.ndarray
        Same type and value shape as ``a``.
    """
    if not isinstance(a, Jet):
        return 1.0 / np.asarray(a)
    return _div(1.0, a)


def exp(a: Any) -> Any:
    """Exponential of a Jet or an array.

    Parameters
    ----------
    a : Jet or array_like
        Argument; a Jet gives the exact truncated series, an array the
        plain numpy result.

    Returns
    -------
    Jet or numpy.ndarray
        Same type and value shape as ``a``.
    """
    if not isinstance(a, Jet):
        return np.exp(a)
    c = a.coeffs
    e = np.empty(c.shape, dtype=np.result_type(c, float))
    e[0] = np.exp(c[0])
    i = _weights(a.order, a.ndim)
    for k in range(1, a.order + 1):
        e[k] = (i[:k] * c[1 : k + 1] * e[k - 1 :: -1]).sum(axis=0) / k
    return Jet(e)


def log(a: Any) -> Any:
    """Natural logarithm of a Jet or an array.

    Parameters
    ----------
    a : Jet or array_like
        Argument; a Jet gives the exact truncated series, an array the
        plain numpy result.

    Returns
    -------
    Jet or numpy.ndarray
        Same type and value shape as ``a``.
    """
    if not isinstance(a, Jet):
        return np.log(a)
    c = a.coeffs
    out = np.empty(c.shape, dtype=np.result_type(c, float))
    out[0] = np.log(c[0])
    inv0 = 1.0 / c[0]
    for k in range(1, a.order + 1):
        acc = c[k]
        if k > 1:
            wts = (k - _weights(k - 1, a.ndim)) / k  # (k - i)/k, i = 1..k-1
            acc = acc - (wts * c[1:k] * out[k - 1 : 0 : -1]).sum(axis=0)
        out[k] = acc * inv0
    return Jet(out)


def _sincos(a: Jet) -> tuple[Jet, Jet]:
    c = a.coeffs
    s = np.empty(c.shape, dtype=np.result_type(c, float))
    co = np.empty_like(s)
    s[0] = np.sin(c[0])
    co[0] = np.cos(c[0])
    i = _weights(a.order, a.ndim)
    for k in range(1, a.order + 1):
        ia = i[:k] * c[1 : k + 1]
        s[k] = (ia * co[k - 1 :: -1]).sum(axis=0) / k
        co[k] = -(ia * s[k - 1 :: -1]).sum(axis=0) / k
    return Jet(s), Jet(co)


def sin(a: Any) -> Any:
    """Sine of a Jet or an array.

    Parameters
    ----------
    a : Jet or array_like
        Argument; a Jet gives the exact truncated series, an array the
        plain numpy result.

    Returns
    -------
    Jet or numpy.ndarray
        Same type and value shape as ``a``.
    """
    return _sincos(a)[0] if isinstance(a, Jet) else np.sin(a)


def cos(a: Any) -> Any:
    """Cosine of a Jet or an array.

    Parameters
    ----------
    a : Jet or array_like
        Argument; a Jet gives the exact truncated series, an array the
        plain numpy result.

    Returns
    -------
    Jet or numpy.ndarray
        Same type and value shape as ``a``.
    """
    return _sincos(a)[1] if isinstance(a, Jet) else np.cos(a)


def dot(a: Any, b: Any) -> Any:
    """Inner product over the last (value) axis, with broadcasting.

    Parameters
    ----------
    a, b : Jet or array_like
        Operands; their value shapes broadcast.  For arrays this is
        ``(a * b).sum(-1)`` (not ``np.dot``).

    Returns
    -------
    Jet or numpy.ndarray
        The broadcast value shape without its last axis.
    """
    if not isinstance(a, Jet) and not isinstance(b, Jet):
        return (np.asarray(a) * np.asarray(b)).sum(axis=-1)
    return _mul(a, b).sum(axis=-1)


def norm(a: Any) -> Any:
    """Euclidean norm over the last axis, ``sqrt(dot(a, a))`` (exact for Jets).

    Parameters
    ----------
    a : Jet or array_like
        Vectors along the last axis (must not vanish for Jets of order > 0).

    Returns
    -------
    Jet or numpy.ndarray
        Value shape of ``a`` without its last axis.
    """
    return sqrt(dot(a, a))


def normalize(a: Any) -> Any:
    """Normalize vectors, ``a / norm(a)`` over the last axis (exact for Jets).

    Parameters
    ----------
    a : Jet or array_like
        Non-zero vectors along the last axis.

    Returns
    -------
    Jet or numpy.ndarray
        Unit vectors, same shape as ``a``.
    """
    n = norm(a)
    if isinstance(n, Jet):
        return a * reciprocal(n)[..., None]
    return np.asarray(a) / n[..., None]


def cross(a: Any, b: Any) -> Any:
    """Cross product over the last axis (length 3) of Jets and/or arrays.

    Parameters
    ----------
    a, b : Jet or array_like
        3-vectors along the last axis; the other axes broadcast.

    Returns
    -------
    Jet or numpy.ndarray
        ``a x b`` (a Jet if either operand is one).
    """
    if not isinstance(a, Jet) and not isinstance(b, Jet):
        return np.cross(a, b)
    if isinstance(a, Jet) and isinstance(b, Jet):
        return Jet(_cauchy_product(*_coef_pair(a, b), op=lambda x, y: np.cross(x, y)))
    if isinstance(a, Jet):
        x = _const(b)
        return Jet(np.cross(_expand(a.coeffs, x.ndim), x))
    x = _const(a)
    return Jet(np.cross(x, _expand(b.coeffs, x.ndim)))


def matmul(a: Any, b: Any) -> Any:
    """Matrix product over the last two value axes (numpy ``matmul`` rules).

    Parameters
    ----------
    a, b : Jet or array_like
        Either side may be a Jet or a constant array; a 1-D value shape is a
        vector as in ``np.matmul``.  For a batch of vectors use
        ``v[..., None]``.  Leading (batch) axes broadcast.

    Returns
    -------
    Jet or numpy.ndarray
        ``a @ b`` (a Jet if either operand is one).
    """
    ja, jb = isinstance(a, Jet), isinstance(b, Jet)
    if not ja and not jb:
        return np.matmul(a, b)
    xa = a.coeffs if ja else _const(a)
    xb = b.coeffs if jb else _const(b)
    nda = a.ndim if ja else xa.ndim
    ndb = b.ndim if jb else xb.ndim
    if nda == 0 or ndb == 0:
        raise ValueError("matmul: operands must have at least one value axis")
    a_vec, b_vec = nda == 1, ndb == 1
    if a_vec:
        xa = xa[..., None, :]
        nda = 2
    if b_vec:
        xb = xb[..., None]
        ndb = 2
    nd = max(nda, ndb)
    if ja:
        xa = _expand(xa, nd)
    if jb:
        xb = _expand(xb, nd)
    if ja and jb:
        k = min(a.order, b.order)
        h = _cauchy_product(xa[: k + 1], xb[: k + 1], op=np.matmul)
    else:
        h = np.matmul(xa, xb)
    if a_vec and b_vec:
        h = h[..., 0, 0]
    elif a_vec:
        h = h[..., 0, :]
    elif b_vec:
        h = h[..., 0]
    return Jet(h)


def _as_jets(seq: Sequence[Any]) -> list[Jet]:
    seq = list(seq)
    orders = [s.order for s in seq if isinstance(s, Jet)]
    if not orders:
        raise TypeError("expected at least one Jet")
    k = min(orders)
    jets = [s.truncate(k) if isinstance(s, Jet) else Jet.constant(s, k) for s in seq]
    shape = np.broadcast_shapes(*(j.shape for j in jets))
    return [
        Jet(np.broadcast_to(_expand(j.coeffs, len(shape)), (k + 1,) + shape))
        for j in jets
    ]


def stack(arrays: Sequence[Any], axis: int = 0) -> Any:
    """Stack Jets (and constants, broadcast to a common shape) on a new value axis.

    Parameters
    ----------
    arrays : sequence of Jet or array_like
        Items to stack; constants and Jets of different value shapes are
        broadcast, Jets of different orders truncated to the lowest.
    axis : int, default 0
        Position of the new axis among the value axes.

    Returns
    -------
    Jet or numpy.ndarray
        A Jet if any item is one, else ``np.stack`` of the broadcast arrays.

    Examples
    --------
    >>> import numpy as np
    >>> from ltvgeo.taylor import Jet, stack
    >>> t = Jet.variable(np.zeros(4), 3)
    >>> stack([np.cos(t), np.sin(t), 0.5 * t], axis=-1).shape
    (4, 3)
    """
    arrays = list(arrays)
    if not any(isinstance(a, Jet) for a in arrays):
        return np.stack(np.broadcast_arrays(*arrays), axis=axis)
    jets = _as_jets(arrays)
    nd = jets[0].ndim + 1
    ax = jets[0]._axis(axis, nd)
    return Jet(np.stack([j.coeffs for j in jets], axis=ax))


def concatenate(arrays: Sequence[Any], axis: int = 0) -> Any:
    """Concatenate Jets (and constants) along an existing value axis.

    Parameters
    ----------
    arrays : sequence of Jet or array_like
        Items with equal value shapes except along ``axis``.
    axis : int, default 0
        Value axis to join along.

    Returns
    -------
    Jet or numpy.ndarray
        A Jet if any item is one, else ``np.concatenate(arrays, axis)``.
    """
    arrays = list(arrays)
    if not any(isinstance(a, Jet) for a in arrays):
        return np.concatenate(arrays, axis=axis)
    seq = []
    k = min(a.order for a in arrays if isinstance(a, Jet))
    for a in arrays:
        seq.append(a.truncate(k) if isinstance(a, Jet) else Jet.constant(a, k))
    nd = seq[0].ndim
    ax = seq[0]._axis(axis, nd)
    return Jet(np.concatenate([j.coeffs for j in seq], axis=ax))


def _np_transpose(a: Jet, axes: Any = None) -> Jet:
    return a.transpose(axes)


def _np_sum(a: Jet, axis: Any = None) -> Jet:
    return a.sum(axis)


_UFUNCS: dict[Any, Callable] = {
    np.add: _add,
    np.subtract: _sub,
    np.multiply: _mul,
    np.true_divide: _div,
    np.negative: _neg,
    np.positive: lambda a: a,
    np.reciprocal: reciprocal,
    np.square: lambda a: _mul(a, a),
    np.sqrt: sqrt,
    np.exp: exp,
    np.log: log,
    np.sin: sin,
    np.cos: cos,
    np.power: _power,
    np.matmul: matmul,
}

_FUNCTIONS: dict[Any, Callable] = {
    np.stack: stack,
    np.concatenate: concatenate,
    np.cross: cross,
    np.transpose: _np_transpose,
    np.swapaxes: lambda a, axis1, axis2: a.swapaxes(axis1, axis2),
    np.sum: _np_sum,
}
