"""Linear limits on the applied input, ``lo ≤ G u ≤ hi``.

A box on u is ``G = I``; per-rotor thrust limits of a quadrotor are ``G`` =
the map from (f, M) to the four rotor thrusts
(:func:`~ltvgeo.mpc.rotor_thrust_limits`). ``G`` is square and invertible,
so that an input is clipped onto the limits exactly, in the coordinates
``y = G u`` (``u ← G⁻¹ clip(G u, lo, hi)``): the MPC's fallback and the
final clean-up of a solver's first move use this.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _checks

__all__ = ["InputLimits", "input_limits"]


@dataclass(frozen=True, eq=False)
class InputLimits:
    """Limits ``lo ≤ G u ≤ hi`` on an input u (``±inf`` for no limit).

    Parameters
    ----------
    G : ndarray, shape (m, m)
        Square and invertible (identity for a box on u).
    lo, hi : ndarray, shape (m,)
        ``lo ≤ hi`` entrywise.
    names : tuple of str
        Names of the limited quantities ``G u`` (for messages and plots).
    """

    G: NDArray
    lo: NDArray
    hi: NDArray
    names: tuple = ()
    Ginv: NDArray = field(init=False, repr=False)
    is_box: bool = field(init=False, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "Ginv", np.linalg.inv(self.G))
        # whether G is the identity (a box on u)
        object.__setattr__(self, "is_box",
                           bool(np.array_equal(self.G, np.eye(len(self.G)))))

    def values(self, u: ArrayLike) -> NDArray:
        """The limited quantities ``G u``.

        Parameters
        ----------
        u : array_like, shape (..., m)

        Returns
        -------
        ndarray, shape (..., m)
        """
        return np.asarray(u, dtype=float) @ self.G.T

    def clip(self, u: ArrayLike) -> NDArray:
        """``G⁻¹ clip(G u, lo, hi)``: u itself where it satisfies the limits.

        Parameters
        ----------
        u : array_like, shape (..., m)

        Returns
        -------
        ndarray, shape (..., m)
        """
        u = np.asarray(u, dtype=float)
        if self.is_box:
            return np.clip(u, self.lo, self.hi)
        y = self.values(u)
        inside = np.all((y >= self.lo) & (y <= self.hi), axis=-1, keepdims=True)
        return np.where(inside, u, np.clip(y, self.lo, self.hi) @ self.Ginv.T)

    def violation(self, u: ArrayLike) -> NDArray:
        """Largest violation ``max(lo − G u, G u − hi, 0)`` over the rows.

        Parameters
        ----------
        u : array_like, shape (..., m)

        Returns
        -------
        ndarray, shape (...)
        """
        y = self.values(u)
        return np.maximum(np.maximum(self.lo - y, y - self.hi), 0.0).max(axis=-1)


def input_limits(bounds: Any, m: int, labels=None,
                 name: str = "input_bounds") -> InputLimits | None:
    """Parse ``input_bounds``: ``None``, ``(lo, hi)``, ``(G, lo, hi)`` or an
    :class:`InputLimits`; scalars broadcast, ``±inf`` means unbounded.

    Parameters
    ----------
    bounds : None, tuple or InputLimits
    m : int
        Number of inputs.
    labels : list of str, optional
        Input names (for messages of a box).
    name : str, optional
        Argument name for messages.

    Returns
    -------
    InputLimits or None

    Raises
    ------
    TypeError
        Not one of the accepted forms.
    ValueError
        Wrong sizes, NaN, ``lo > hi``, ``G`` not square invertible.
    """
    if bounds is None or isinstance(bounds, InputLimits):
        if isinstance(bounds, InputLimits) and bounds.G.shape != (m, m):
            raise ValueError(f"{name} acts on {bounds.G.shape[1]} inputs, the plant "
                             f"has {m}")
        return bounds
    if not isinstance(bounds, (tuple, list)) or len(bounds) not in (2, 3):
        raise TypeError(f"{name} must be None, (lo, hi), (G, lo, hi) or an "
                        f"InputLimits, got {type(bounds).__name__}")
    if len(bounds) == 3:
        G = _checks.real_array(bounds[0], f"{name} G", shape=(m, m))
        if np.linalg.cond(G) > 1e12:
            raise ValueError(f"{name} G must be invertible (condition number "
                             f"{np.linalg.cond(G):.3g})")
        names = tuple(f"(G u)[{i}]" for i in range(m))
    else:
        G = np.eye(m)
        names = tuple(labels) if labels is not None else tuple(
            f"u[{i}]" for i in range(m))
    lo, hi = (limit_vector(v, f"{name} {w}", m) for v, w in zip(bounds[-2:],
                                                                  ("lo", "hi")))
    check_order(lo, hi, name, names)
    return InputLimits(G, lo, hi, names)


def limit_vector(value: Any, name: str, n: int) -> NDArray:
    """A length-n vector of limits (a scalar broadcasts; ±inf allowed)."""
    v = _checks.real_array(value, name, ndim=(0, 1), finite=False)
    if np.isnan(v).any():
        raise ValueError(f"{name} must not contain NaN")
    v = np.broadcast_to(v, (n,)).copy() if v.ndim == 0 else v
    if v.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have length {n}, got {v.shape}")
    return v


def check_order(lo: NDArray, hi: NDArray, name: str, names) -> None:
    """ValueError naming the first row with ``lo > hi``."""
    bad = np.flatnonzero(lo > hi)
    if len(bad):
        i = int(bad[0])
        raise ValueError(f"{name}: lower limit {lo[i]:g} > upper limit {hi[i]:g} "
                         f"for {names[i]} (infeasible bounds)")
