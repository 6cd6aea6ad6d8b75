"""Batched matrix exponentials for the Magnus steps of the Riccati solver.

Method: scaling and squaring with the degree-16 Taylor polynomial
evaluated by Paterson–Stockmeyer, vectorized over a leading batch axis
(numpy's stacked ``matmul``). :func:`expm_multi` returns ``exp(α X)`` for
several α sharing the powers X², X³, X⁴ (the scaled powers differ by exact
powers of two), with the number of squarings of each matrix chosen from the
norms of the powers (Al-Mohy & Higham, 2009: for non-normal X,
``‖X⁴‖^(1/4)`` can be much smaller than ``‖X‖``, which saves squarings).
The work per matrix does not depend on the batch, so a batch can be split
into cache-sized pieces without changing a bit of the result.

:func:`expm_near_identity` is for the small exponents of the Magnus
corrections: the Taylor polynomial of the lowest degree whose truncation
error is below the unit round-off, chosen per matrix from its norm
(m - 1 products for degree m, against six for :func:`expm_multi`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

__all__: list[str] = []

_TAYLOR = 1.0 / np.array([math.factorial(k) for k in range(20)])
# Paterson–Stockmeyer blocks of the degree-16 Taylor polynomial: row j holds
# the coefficients of X, X², X³ in B_j = c_4j I + c_4j+1 X + c_4j+2 X² + c_4j+3 X³
_PS = np.ascontiguousarray(_TAYLOR[:16].reshape(4, 4)[:, 1:])
_LOG2_TAIL = np.log2(1.1 * _TAYLOR[17:20])   # 1/17!, 1/18!, 1/19! (with 10 %)
_SCALINGS = np.arange(65)


def _squarings(lnorm: NDArray, alpha: float) -> NDArray:
    """Number of squarings s for exp(α X) with the degree-16 Taylor polynomial.

    The truncation error of the scaled matrix Y = α X / 2^s is bounded with
    ‖Y^(4j+r)‖ ≤ ‖Y⁴‖^j ‖Y^r‖ (submultiplicativity, Frobenius norm) by
    a^16 (‖Y‖/17! + ‖Y²‖/18! + ‖Y³‖/19!) x 1.1, a = ‖Y⁴‖^(1/4) (the factor
    covers the terms beyond degree 19, since the chosen s makes a < 1); s is
    the smallest value in 0..64 with a bound ≤ 2^-53. ``lnorm`` holds
    log2 of ‖X‖, ‖X²‖, ‖X³‖, ‖X⁴‖ (shape (4, N)).
    """
    la = np.log2(abs(alpha)) if alpha else -1e300
    # s = 0..7 first (enough for the Magnus steps), then 0..64 where not
    ok = _bound_ok(lnorm, la, _SCALINGS[:8, None])
    s = np.where(ok.any(axis=0), ok.argmax(axis=0), -1)
    wide = s < 0
    if wide.any():
        ok = _bound_ok(lnorm[:, wide], la, _SCALINGS[:, None])
        s[wide] = np.where(ok.any(axis=0), ok.argmax(axis=0), _SCALINGS[-1])
    return s


def _bound_ok(lnorm: NDArray, la: float, s: NDArray) -> NDArray:
    """Whether the truncation bound of :func:`_squarings` is ≤ 2^-53 for each
    number of squarings in the column ``s`` (shape (len(s), N))."""
    lt = [lnorm[r - 1] + r * (la - s) + _LOG2_TAIL[r - 1] for r in (1, 2, 3)]
    tail = np.logaddexp2(np.logaddexp2(lt[0], lt[1]), lt[2])
    return 4.0 * (lnorm[3] + 4.0 * (la - s)) + tail <= -53.0


def _square(P: NDArray, s: NDArray) -> NDArray:
    """Square each P[i] s[i] times (only the matrices that need it)."""
    for lev in range(int(s.max(initial=0))):
        need = s > lev
        if need.all():
            P = P @ P
        else:
            idx = np.nonzero(need)[0]
            P[idx] = P[idx] @ P[idx]
    return P


def expm_multi(X: NDArray, alphas=(1.0,)) -> list[NDArray]:
    """Batched ``exp(α X)`` for each α in ``alphas``; X of shape (N, k, k).

    Degree-16 Taylor polynomial (Paterson–Stockmeyer: three products for
    X², X³, X⁴ shared by all α, three per α for the Horner steps in X⁴),
    then the squarings chosen by :func:`_squarings` (truncation error below
    the unit round-off).
    """
    N, k = X.shape[0], X.shape[-1]
    X2 = X @ X
    X3 = X2 @ X
    X4 = X2 @ X2
    with np.errstate(divide="ignore"):
        lnorm = 0.5 * np.log2(np.stack([np.einsum("nij,nij->n", P, P)
                                        for P in (X, X2, X3, X4)]))
    diag = np.arange(k)
    out = []
    for alpha in alphas:
        s = _squarings(lnorm, alpha)
        f = (alpha * np.ldexp(1.0, -s))[:, None, None]
        f2 = f * f
        Y = np.empty((3, N, k, k))
        np.multiply(X, f, out=Y[0])
        np.multiply(X2, f2, out=Y[1])
        np.multiply(X3, f2 * f, out=Y[2])
        Y4 = X4 * (f2 * f2)
        Bj = np.dot(_PS, Y.reshape(3, -1)).reshape(4, N, k, k)
        Bj[:, :, diag, diag] += _TAYLOR[0:16:4, None, None]
        P = Bj[3] + _TAYLOR[16] * Y4
        for j in (2, 1, 0):
            P = Bj[j] + P @ Y4
        out.append(_square(P, s))
    return out


#: Taylor degree m = 1, 2, ... may be used for ‖X‖_F ≤ _THETA[m - 1]: the
#: remainder Σ_{j>m} ‖X‖^j/j! ≤ 1.2 ‖X‖^(m+1)/(m+1)! stays ≤ 2^-53
#: (the factor 1.2 bounds the tail's geometric sum for ‖X‖ ≤ 1/2; with
#: ‖e^X‖_F ≥ √k |det e^X|^(1/k) ≥ √k e^(-‖X‖/√k) ≥ 1 for k x k, k ≥ 2, that
#: is below u relative to the result too)
_THETA = np.array([(2.0 ** -53 * math.factorial(m + 1) / 1.2) ** (1.0 / (m + 1))
                   for m in range(1, 13)])


def expm_near_identity(X: NDArray) -> NDArray:
    """Batched ``exp(X)`` for matrices of small norm (N, k, k).

    The Taylor series summed from low to high degree, each matrix to the
    lowest degree m ≤ 12 whose truncation error ``1.2 ‖X‖^(m+1)/(m+1)!``
    (Frobenius norm) is below 2^-53; matrices with ``‖X‖_F`` above the
    degree-12 limit (0.33) go to :func:`expm_multi`. A matrix's result does
    not depend on the rest of the batch.
    """
    nrm = np.sqrt(np.einsum("nij,nij->n", X, X))
    deg = np.searchsorted(_THETA, nrm) + 1            # 13: too large
    big = deg > len(_THETA)
    P = X.copy()
    P[:, np.arange(X.shape[-1]), np.arange(X.shape[-1])] += 1.0
    term = X
    for k in range(2, int(deg[~big].max(initial=1)) + 1):
        need = (deg >= k) & ~big
        if need.all():
            term = (term @ X) * (1.0 / k)
            P += term
        else:
            idx = np.nonzero(need)[0]
            tk = term[idx] @ X[idx] * (1.0 / k)
            P[idx] += tk
            term = term.copy() if term is X else term
            term[idx] = tk
    if big.any():
        idx = np.nonzero(big)[0]
        P[idx] = expm_multi(X[idx])[0]
    return P
