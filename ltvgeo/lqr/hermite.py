"""Piecewise Hermite interpolation of the gain tables (quintic and cubic).

A quintic Hermite piece matches the value and the first two derivatives at
both ends of its interval, so it is exact for polynomials of degree 5 and
its error is ``h⁶/46080 max|f⁽⁶⁾|`` (h the interval); the cubic piece
matches values and slopes, error ``h⁴/384 max|f⁽⁴⁾|``. Both are returned as
:class:`scipy.interpolate.PPoly` (compiled evaluation, ``p(t, nu)`` and
``p.derivative(nu)``), built in one vectorized pass.

With ``Δ₀ = y₁ - (y₀ + h y₀' + h² y₀''/2)``, ``Δ₁ = h (y₁' - y₀' - h y₀'')``
and ``Δ₂ = h² (y₁'' - y₀'')``, the quintic piece in the local time
``x ∈ [0, h]`` is ``y₀ + y₀' x + y₀'' x²/2 + Σ_{k=3..5} c_k (x/h)^k`` with
``c₃ = 10Δ₀ - 4Δ₁ + Δ₂/2``, ``c₄ = -15Δ₀ + 7Δ₁ - Δ₂``,
``c₅ = 6Δ₀ - 3Δ₁ + Δ₂/2`` (the 3 x 3 system of the end conditions at
``x = h``, solved once by hand and checked by the tests on degree-5
polynomials).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicHermiteSpline, PPoly

__all__: list[str] = []


def quintic_hermite(x: NDArray, y: NDArray, dy: NDArray, ddy: NDArray) -> PPoly:
    """Quintic Hermite interpolant of ``y`` (N, ...) with derivatives ``dy``
    and ``ddy`` on the strictly increasing grid ``x`` (N,)."""
    x = np.asarray(x, dtype=float)
    y, dy, ddy = (np.asarray(a, dtype=float) for a in (y, dy, ddy))
    h = np.diff(x).reshape((-1,) + (1,) * (y.ndim - 1))
    d0 = y[1:] - (y[:-1] + h * (dy[:-1] + 0.5 * h * ddy[:-1]))
    d1 = h * (dy[1:] - dy[:-1] - h * ddy[:-1])
    d2 = h * h * (ddy[1:] - ddy[:-1])
    c = np.empty((6,) + y[1:].shape)
    c[0] = (6.0 * d0 - 3.0 * d1 + 0.5 * d2) / h ** 5
    c[1] = (-15.0 * d0 + 7.0 * d1 - d2) / h ** 4
    c[2] = (10.0 * d0 - 4.0 * d1 + 0.5 * d2) / h ** 3
    c[3] = 0.5 * ddy[:-1]
    c[4] = dy[:-1]
    c[5] = y[:-1]
    return PPoly(c, x)


def hermite(x: NDArray, y: NDArray, dy: NDArray, ddy: NDArray | None = None
            ) -> PPoly:
    """Quintic Hermite interpolant when ``ddy`` is given, else cubic."""
    if ddy is None:
        return CubicHermiteSpline(x, y, dy, axis=0)
    return quintic_hermite(x, y, dy, ddy)
