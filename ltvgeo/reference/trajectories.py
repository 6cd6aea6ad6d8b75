"""Smooth flat outputs through waypoints (what a motion planner gives).

:func:`waypoint_trajectory` passes an odd-degree interpolating B-spline
through timed waypoints; :func:`yaw_trajectory` does the same for a yaw
angle. Both return a :class:`scipy.interpolate.BSpline`, which
:mod:`ltvgeo.taylor` differentiates exactly, so the result can be passed
directly as a flat output, e.g. to :meth:`ltvgeo.QuadrotorLoad.reference`.

Optimality and continuity
-------------------------
With knots at the waypoint times and the derivatives of orders
``1 … m-1`` fixed at both ends, the interpolating spline of degree
``2m - 1`` is the unique minimizer of ``∫ ‖y⁽ᵐ⁾(t)‖² dt`` over all
interpolants with those end conditions (Holladay's theorem; de Boor, *A
Practical Guide to Splines*, ch. XIII). Degree 7 is therefore the
minimum-snap trajectory (``m = 4``), degree 9 (the default) the
minimum-crackle one (``m = 5``), with all interior derivatives free.

A degree-``k`` spline is ``C^(k-1)``: derivatives of order ``< k`` are
continuous, order ``k`` is piecewise constant and jumps at the waypoints,
higher orders are 0. The quadrotor-load flat map needs ``x_L`` up to order
6 for the input ``M`` and up to order 7 for ``Ṁ``/the residual of the
state, so degree 9 (``C^8``) keeps ``M(t)`` and its derivative continuous;
degree 7 (``C^6``) keeps ``M`` continuous only.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.interpolate import BSpline, make_interp_spline

from .._checks import boolean, integer, real_array, time_grid

__all__ = ["waypoint_trajectory", "yaw_trajectory"]

#: Highest spline degree: interpolation of higher degree is ill-conditioned
#: (measured on 4 random waypoints: missed by 7e-14 at degree 21, 4e-11 at
#: 31, 0.2 at 99).
MAX_DEGREE = 21


def _end_conditions(spec, nd: int, dim: tuple[int, ...], what: str) -> list:
    """``[(order, value), ...]`` for derivatives 1..nd at one end."""
    if isinstance(spec, (int, float)) and not isinstance(spec, bool) and spec == 0:
        vals = np.zeros((nd,) + dim)
    else:
        vals = real_array(spec, what, what=f"0 or the derivatives of orders 1..{nd}")
        if vals.shape != (nd,) + dim:
            raise ValueError(
                f"{what} must be 0 or an array of the derivatives of orders "
                f"1..{nd}, shape {(nd,) + dim}, got {vals.shape}"
            )
    return [(k + 1, vals[k]) for k in range(nd)]


def check_degree(degree, name: str = "degree", *, odd: bool = False) -> int:
    """A spline degree in ``[3, MAX_DEGREE]`` (odd if asked)."""
    what = "an odd integer" if odd else "an integer"
    try:
        k = integer(degree, name)
    except TypeError:
        raise TypeError(f"{name} must be {what} >= 3 and <= {MAX_DEGREE}, got "
                        f"{degree!r}") from None
    if not 3 <= k <= MAX_DEGREE or (odd and k % 2 == 0):
        raise ValueError(f"{name} must be {what} >= 3 and <= {MAX_DEGREE} (higher "
                         f"degrees interpolate ill-conditioned), got {degree!r}")
    return k


def waypoint_trajectory(
    times: ArrayLike,
    waypoints: ArrayLike,
    *,
    degree: int = 9,
    derivatives_at_ends=0,
) -> BSpline:
    """Smooth trajectory through timed waypoints (minimum snap/crackle).

    Parameters
    ----------
    times : array_like, shape (N,)
        Strictly increasing waypoint times, ``N >= 2``.
    waypoints : array_like, shape (N, d) or (N,)
        Waypoints (e.g. load positions, d = 3), or scalars.
    degree : int, optional
        Odd spline degree ``2m - 1 >= 3`` (default 9: minimum crackle,
        ``C^8``; 7 is minimum snap, ``C^6``). See the module notes.
    derivatives_at_ends : 0, None or (start, end), optional
        End conditions on the derivatives of orders ``1 … m-1``
        (``m = (degree + 1)/2``). ``0`` (default): all zero at both ends
        (rest to rest). ``None``: no end conditions (not-a-knot; needs
        ``N >= degree + 1`` waypoints; not the minimum-norm spline). A pair
        ``(start, end)``: each 0 or an array of shape ``(m - 1, d)`` (or
        ``(m - 1,)`` for scalar waypoints) with the derivatives of orders
        ``1 … m-1`` at that end.

    Returns
    -------
    scipy.interpolate.BSpline
        ``y(t)`` of shape (d,) for scalar t (``()`` for scalar waypoints);
        ``y(t, nu=k)`` is the k-th derivative. Recognised as a flat output
        with exact derivatives by :mod:`ltvgeo.taylor`.

    Raises
    ------
    TypeError
        Non-numeric times, waypoints or end conditions, or a degree that is
        not an integer.
    ValueError
        On non-increasing or non-finite times, mismatched shapes, an even
        degree or one outside ``[3, 21]``, or malformed end conditions.

    Examples
    --------
    A rest-to-rest load path for the quadrotor with its load:

    >>> import numpy as np
    >>> from ltvgeo import QuadrotorLoad
    >>> xL = waypoint_trajectory([0.0, 2.0, 4.0],
    ...                          [[0, 0, 0], [1, 1, 0.5], [2, 0, 0]])
    >>> bool(np.allclose(xL(2.0), [1, 1, 0.5]))
    True
    >>> bool(np.allclose(xL(0.0, nu=1), 0.0))     # at rest at the start
    True
    >>> ref = QuadrotorLoad().reference(xL, 0.0, (0.0, 4.0))
    >>> bool(ref.residual(QuadrotorLoad(), np.linspace(0, 4, 9),
    ...                   relative=True).max() < 1e-8)
    True
    """
    t = real_array(times, "times")
    if t.ndim != 1 or t.size < 2:
        raise ValueError(
            f"times must be a 1-D array of >= 2 times, got shape {t.shape}")
    t = time_grid(t, "times")
    y = real_array(waypoints, "waypoints")
    if y.ndim not in (1, 2) or y.shape[0] != t.size:
        raise ValueError(
            f"waypoints must have shape ({t.size}, d) or ({t.size},) to match times, "
            f"got {y.shape}"
        )
    degree = check_degree(degree, odd=True)
    nd = (degree - 1) // 2
    dim = y.shape[1:]
    if derivatives_at_ends is None:
        if t.size < degree + 1:
            raise ValueError(
                f"derivatives_at_ends=None (not-a-knot) needs at least {degree + 1} "
                f"waypoints for degree {degree}, got {t.size}"
            )
        bc = None
    else:
        if isinstance(derivatives_at_ends, tuple) and len(derivatives_at_ends) == 2:
            start, end = derivatives_at_ends
        elif isinstance(derivatives_at_ends, (int, float)) and derivatives_at_ends == 0:
            start = end = 0
        else:
            kind = ValueError if isinstance(derivatives_at_ends,
                                           (int, float, tuple, str)) else TypeError
            raise kind(
                "derivatives_at_ends must be 0, None or a pair (start, end), got "
                f"{derivatives_at_ends!r}"
            )
        bc = (_end_conditions(start, nd, dim, "derivatives_at_ends[0]"),
              _end_conditions(end, nd, dim, "derivatives_at_ends[1]"))
    return make_interp_spline(t, y, k=int(degree), bc_type=bc, axis=0)


def yaw_trajectory(
    times: ArrayLike,
    yaw: ArrayLike,
    *,
    degree: int = 9,
    derivatives_at_ends=0,
    unwrap: bool = True,
) -> BSpline:
    """Smooth yaw angle ``ψ(t)`` through timed yaw waypoints (radians).

    The same spline as :func:`waypoint_trajectory` for a scalar, after
    :func:`numpy.unwrap` of the angles (so that ``[3.1, -3.1]`` turns by
    0.08 rad, not by 6.2 rad) unless ``unwrap=False``.

    Parameters
    ----------
    times : array_like, shape (N,)
        Strictly increasing times, ``N >= 2``.
    yaw : array_like, shape (N,)
        Yaw angles in radians.
    degree : int, optional
        Odd degree (default 9).
    derivatives_at_ends : 0, None or (start, end), optional
        As in :func:`waypoint_trajectory` (arrays of shape ``(m - 1,)``).
    unwrap : bool, optional
        Unwrap the angles first (default True).

    Returns
    -------
    scipy.interpolate.BSpline
        Scalar-valued.

    Examples
    --------
    >>> psi = yaw_trajectory([0.0, 1.0, 2.0], [3.0, -3.0, -2.5])
    >>> round(float(psi(1.0)), 6)      # -3.0 unwrapped to 2 pi - 3
    3.283185
    """
    y = real_array(yaw, "yaw", ndim=1, what="yaw angles in radians")
    if len(y) != np.size(times):
        raise ValueError(f"yaw must hold one angle per time ({np.size(times)}), got "
                         f"{len(y)}")
    if boolean(unwrap, "unwrap"):
        y = np.unwrap(y)
    return waypoint_trajectory(times, y, degree=degree,
                               derivatives_at_ends=derivatives_at_ends)
