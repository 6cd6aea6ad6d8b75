"""Merge-time adapters of the MPC package (the only two; repoint or delete).

* :func:`expm`: the batched matrix exponential of the LQR module. The lqr
  branch moves it to ``ltvgeo/lqr/_expm.py``: change the one import line.
* :func:`tvlqr_gain`: the continuous TV-LQR gain in python-control's sign,
  ``K = R⁻¹ Bᵀ S`` with ``u = u_d − K s``. Until the lqr branch lands,
  ``FiniteHorizonLQR.K`` returns ``−R⁻¹ Bᵀ S``; this helper decides the sign
  from the table itself, so it is right before and after the merge and can
  be replaced by ``lqr.K(t)`` then.
"""

from __future__ import annotations

import weakref

import numpy as np
from numpy.typing import ArrayLike, NDArray

# MERGE: repoint to `from ..lqr._expm import _expm` when lqr/ is a package.
from ..lqr import _expm  # noqa: E402


def expm(X: NDArray) -> NDArray:
    """Batched ``exp(X)`` for X of shape (N, k, k) (the LQR module's kernel)."""
    return _expm(np.ascontiguousarray(X, dtype=float))[0]


# MERGE: delete with the lqr branch (K = R⁻¹BᵀS there); callers use lqr.K(t).
def tvlqr_gain(lqr, t: ArrayLike) -> NDArray:
    """Gain of a :class:`~ltvgeo.FiniteHorizonLQR` in python-control's sign.

    Returns ``K(t)`` with ``u = u_d − K s``, whichever sign convention the
    installed LQR module uses: the sign is read off the table by comparing
    ``lqr.K`` with ``R⁻¹ Bᵀ S`` at the first node.

    Parameters
    ----------
    lqr : FiniteHorizonLQR
        With its ``plant`` and ``reference`` (the sign check linearizes
        along them once per table).
    t : float or array_like
        Time(s) in the table's horizon.

    Returns
    -------
    ndarray, shape (m, n) or (N, m, n)
    """
    return _gain_sign(lqr) * np.asarray(lqr.K(t), dtype=float)


_SIGNS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _gain_sign(lqr) -> float:
    if lqr in _SIGNS:
        return _SIGNS[lqr]
    from ..linearize import variation_linearize

    t0 = float(lqr.timepts[0])
    ltv = variation_linearize(lqr.plant, lqr.reference)
    Bt = np.asarray(ltv.B(t0)).T
    Kpc = np.linalg.solve(np.asarray(lqr.R, dtype=float), Bt @ lqr.S(t0))
    K = np.asarray(lqr.K(t0), dtype=float)
    scale = max(np.abs(Kpc).max(), 1e-300)
    if np.abs(K - Kpc).max() <= 1e-6 * scale:
        sign = 1.0
    elif np.abs(K + Kpc).max() <= 1e-6 * scale:
        sign = -1.0
    else:  # pragma: no cover - neither convention: a foreign table
        raise ValueError("lqr.K(t) is neither R⁻¹BᵀS nor -R⁻¹BᵀS")
    _SIGNS[lqr] = sign
    return sign
