"""Consistency statistics of a filter: NEES, NIS and their χ² bounds.

For a consistent filter the normalized estimation error squared
``NEES = eᵀ P⁻¹ e`` (``e`` the error of the truth relative to the
estimate) and the normalized innovation squared ``NIS = νᵀ S⁻¹ ν`` are χ²
distributed with as many degrees of freedom as the error (the innovation)
has; averaged over ``M`` independent runs, ``M · mean`` is χ² with
``M · dof`` degrees of freedom (Bar-Shalom, Li & Kirubarajan, *Estimation
with Applications to Tracking and Navigation*, 2001, §5.4).

On a manifold with constraints (S²), ``e`` is the geodesic error
``error(x, x̂, convention="geodesic")`` (the exact inverse of the
retraction) and both it and ``P`` are taken in an orthonormal basis ``N``
of N(C(x̂)): ``NEES = (Nᵀe)ᵀ (NᵀPN)⁻¹ (Nᵀe)`` with ``ne − nconstraint``
degrees of freedom (``e`` leaves N(C(x̂)) only at second order).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _checks

__all__ = ["nees", "chi2_bounds"]


def nees(space, x: ArrayLike, x_hat: ArrayLike, P: ArrayLike) -> NDArray:
    """Normalized estimation error squared of estimates ``x̂`` with covariances P.

    Parameters
    ----------
    space : ProductSpace
    x, x_hat : array_like, shape (..., nstates)
        True states and estimates.
    P : array_like, shape (..., nerror, nerror)
        Error covariances of the estimates.

    Returns
    -------
    ndarray, shape (...)
        ``eᵀ P⁻¹ e`` on N(C(x̂)), ``ne − nconstraint`` degrees of freedom.

    Examples
    --------
    >>> from ltvgeo.estimation import nees
    >>> from ltvgeo import SO3, ProductSpace, so3_exp
    >>> space = ProductSpace([SO3("R")])
    >>> xh = np.r_[np.eye(3).ravel(), 0.0, 0.0, 0.0]
    >>> x = np.r_[so3_exp([0.1, 0.0, 0.0]).ravel(), 0.0, 0.0, 0.0]
    >>> float(np.round(nees(space, x, xh, 0.01 * np.eye(6)), 12))
    1.0
    """
    x = _checks.real_array(x, "x", shape=(..., space.nstates))
    x_hat = _checks.real_array(x_hat, "x_hat", shape=(..., space.nstates))
    P = _checks.real_array(P, "P", shape=(..., space.nerror, space.nerror))
    e = space.error(x, x_hat, convention="geodesic")
    lead = np.broadcast_shapes(e.shape[:-1], P.shape[:-2])
    ne = space.nerror
    e = np.broadcast_to(e, lead + (ne,)).reshape(-1, ne)
    Pf = np.broadcast_to(P, lead + (ne, ne)).reshape(-1, ne, ne)
    xh = np.broadcast_to(x_hat, lead + x_hat.shape[-1:]).reshape(-1, space.nstates)
    k = space.nconstraint
    if k:  # an orthonormal basis of N(C(x̂)): the last rows of Vᵀ in C = UΣVᵀ
        N = np.linalg.svd(space.constraint(xh), full_matrices=True)[2][:, k:, :]
        e = np.einsum("bij,bj->bi", N, e)
        Pf = N @ Pf @ np.swapaxes(N, -1, -2)
    out = np.einsum("bi,bi->b", e, np.linalg.solve(Pf, e[..., None])[..., 0])
    return out.reshape(lead)


def chi2_bounds(dof: int, runs: int = 1, level: float = 0.95) -> tuple[float, float]:
    """Two-sided χ² bounds of a run-averaged NEES or NIS.

    Parameters
    ----------
    dof : int
        Degrees of freedom of one NEES (NIS).
    runs : int, optional
        Number ``M`` of independent runs averaged.
    level : float, optional
        Probability inside the bounds (default 0.95).

    Returns
    -------
    (float, float)
        ``χ²_{M·dof}((1 ∓ level)/2) / M``: the average lies inside with
        probability ``level`` for a consistent filter.

    Examples
    --------
    >>> from ltvgeo.estimation import chi2_bounds
    >>> lo, hi = chi2_bounds(4, runs=50)
    >>> bool(lo < 4 < hi), round(lo, 2), round(hi, 2)
    (True, 3.25, 4.82)
    """
    from scipy.stats import chi2

    dof = _checks.integer(dof, "dof", lo=1)
    runs = _checks.integer(runs, "runs", lo=1)
    level = _checks.fraction(level, "level")
    a = (1.0 - level) / 2.0
    return (float(chi2.ppf(a, runs * dof)) / runs,
            float(chi2.ppf(1.0 - a, runs * dof)) / runs)
