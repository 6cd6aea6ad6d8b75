"""Objects whose derivatives are known exactly: the derivative protocol.

:func:`ltvgeo.taylor.taylor_coefficients` differentiates these without any
circle in the complex plane, checked in this order:

1. an object with a method ``__ltvgeo_taylor__(t, order)`` taking a 1-D
   float array of ``M`` times and returning the Taylor coefficients
   ``f^(k)(t)/k!``, shape ``(M, order + 1, *shape)``;
2. ``numpy.polynomial`` series and ``numpy.poly1d``, or a list or tuple of
   them (one per component): exact ``.deriv(k)``;
3. a real constant (number or array, e.g. ``yaw = 0.0``): derivatives 0;
4. scipy ``BSpline``, ``PPoly`` (``CubicSpline``, ``Akima1DInterpolator``,
   ...) and ``BPoly``: ``spline(t, nu=k)``.

Numerical method: exact derivatives of piecewise polynomials. A spline is
only piecewise polynomial: derivatives of order ≥ its degree are
discontinuous at its knots (orders above the degree are 0), and
:func:`spline_taylor` warns when they are asked for. This is the one place
in ltvgeo where a spline is turned into Taylor coefficients.
"""

from __future__ import annotations

import math
import numbers
import sys
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = ["TAYLOR_PROTOCOL", "protocol", "spline_taylor", "spline_breakpoints",
           "spline_smoothness"]

#: Name of the method that makes an object a "function with its own
#: derivatives": ``obj.__ltvgeo_taylor__(t, order)`` returns the Taylor
#: coefficients ``f^(k)(t)/k!`` with shape ``(len(t), order + 1, *shape)``.
TAYLOR_PROTOCOL = "__ltvgeo_taylor__"

_POLY_TYPES = (
    np.polynomial.Polynomial,
    np.polynomial.Chebyshev,
    np.polynomial.Legendre,
    np.polynomial.Laguerre,
    np.polynomial.Hermite,
    np.polynomial.HermiteE,
    np.poly1d,
)


def _spline_types() -> tuple[type, ...]:
    mod = sys.modules.get("scipy.interpolate")
    if mod is None:  # nothing from scipy.interpolate can have been built
        return ()
    return (mod.BSpline, mod.PPoly, mod.BPoly)


def _spline_degree(spl: Any) -> int:
    mod = sys.modules["scipy.interpolate"]
    return int(spl.k) if isinstance(spl, mod.BSpline) else spl.c.shape[0] - 1


def spline_taylor(spl: Any, t: np.ndarray, order: int, *, warn: bool = True
                  ) -> np.ndarray:
    """Taylor coefficients of a scipy spline at times ``t``.

    Parameters
    ----------
    spl : scipy.interpolate.BSpline, PPoly or BPoly
        The spline (any ``axis``).
    t : ndarray, shape (M,)
        Real times.
    order : int
        Highest order K.
    warn : bool, optional
        Warn (``UserWarning``) when ``order`` reaches the degree, where the
        derivatives jump at the knots.

    Returns
    -------
    ndarray, shape (M, K + 1, *shape)
        ``spl^(k)(t) / k!``; exactly 0 above the degree.
    """
    degree = _spline_degree(spl)
    axis = int(getattr(spl, "axis", 0))
    if warn and order >= degree:
        warnings.warn(
            f"derivatives of order >= {degree} of a degree-{degree} spline are "
            "piecewise constant (or 0) and discontinuous at its knots; use a "
            "spline of higher degree for smooth derivatives",
            UserWarning,
            stacklevel=4,
        )
    first = np.moveaxis(np.asarray(spl(t), dtype=float), axis, 0)
    out = np.zeros((first.shape[0], order + 1) + first.shape[1:])
    out[:, 0] = first
    fact = 1.0
    for k in range(1, min(order, degree) + 1):
        fact *= k
        out[:, k] = np.moveaxis(np.asarray(spl(t, nu=k), dtype=float), axis, 0) / fact
    return out


def spline_breakpoints(spl: Any) -> np.ndarray:
    """Distinct knots (breakpoints) of a scipy spline, ascending.

    Parameters
    ----------
    spl : scipy.interpolate.BSpline, PPoly or BPoly

    Returns
    -------
    ndarray
        The points where the polynomial pieces meet (ends included).
    """
    mod = sys.modules["scipy.interpolate"]
    knots = spl.t if isinstance(spl, mod.BSpline) else spl.x
    return np.unique(np.asarray(knots, dtype=float))


def spline_smoothness(f: Any) -> tuple[np.ndarray, int] | None:
    """Breakpoints and continuity order of a scipy spline, else None.

    Parameters
    ----------
    f : Any

    Returns
    -------
    (ndarray, int) or None
        The distinct knots and the highest derivative order that is
        continuous across them (degree - 1), for scipy splines; None for
        anything else (analytic or unknown).
    """
    splines = _spline_types()
    if not splines or not isinstance(f, splines):
        return None
    return spline_breakpoints(f), _spline_degree(f) - 1


def _poly_taylor(polys: Sequence, t: np.ndarray, order: int) -> np.ndarray:
    out = np.zeros((t.size, order + 1, len(polys)))
    for i, p in enumerate(polys):
        for k in range(order + 1):
            out[:, k, i] = np.asarray(p.deriv(k)(t), dtype=float) / math.factorial(k)
    return out


def _is_numeric_constant(f: Any) -> bool:
    if isinstance(f, (numbers.Real, np.ndarray)) and not isinstance(f, bool):
        return np.asarray(f).dtype.kind in "iuf"
    if isinstance(f, (list, tuple)) and f:
        try:
            return np.asarray(f).dtype.kind in "iuf"
        except ValueError:
            return False
    return False


def protocol(f: Any) -> Callable[[np.ndarray, int], np.ndarray] | None:
    """Return ``g(t, order) -> coefficients`` if ``f`` has known derivatives.

    Parameters
    ----------
    f : Any
        A candidate function of time.

    Returns
    -------
    callable or None
        ``g(t, order)`` returning ``(M, order + 1, *shape)``, or None when
        ``f`` must be differentiated numerically.
    """
    if getattr(type(f), TAYLOR_PROTOCOL, None) is not None:
        return lambda t, order: np.asarray(getattr(f, TAYLOR_PROTOCOL)(t, order))
    if isinstance(f, _POLY_TYPES):
        return lambda t, order: _poly_taylor([f], t, order)[..., 0]
    if (isinstance(f, (list, tuple)) and len(f) > 0
            and all(isinstance(p, _POLY_TYPES) for p in f)):
        return lambda t, order: _poly_taylor(f, t, order)
    splines = _spline_types()
    if splines and isinstance(f, splines):
        return lambda t, order: spline_taylor(f, t, order)
    if not callable(f) and _is_numeric_constant(f):
        value = np.asarray(f, dtype=float)

        def const(t: np.ndarray, order: int) -> np.ndarray:
            out = np.zeros((t.size, order + 1) + value.shape)
            out[:, 0] = value
            return out

        return const
    return None
