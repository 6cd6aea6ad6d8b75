"""Compiled kernels of the filter cycle: the linear algebra on one error state.

A filter cycle is a chain of some forty small-matrix operations (18 × 18 for
the quadrotor with its load); in numpy each costs a few µs of dispatch, far
more than its arithmetic. These kernels (:mod:`ltvgeo._jit`) run each chain
as one compiled call:

* :func:`predict_covariance` — ``Φ = exp(hA)`` by its Taylor series
  (Paterson–Stockmeyer, truncated where ``‖hA‖₁^(m+1)/(m+1)! ≤ tol``) and
  ``P ← Φ P Φᵀ + hQ + h²/2 (AQ + QAᵀ)``;
* :func:`kalman_update` — ``S = H P Hᵀ + R``, its Cholesky factor, the gain
  ``K = P Hᵀ S⁻¹``, the correction ``Π K ν``, the NIS and Joseph's form
  ``(I − KH) P (I − KH)ᵀ + K R Kᵀ``;
* :func:`project` — the projector ``Π = I − Cᵀ(CCᵀ)⁻¹C`` onto N(C) and
  ``Π P Π`` symmetrized.

Failures (a matrix not positive definite, a step too long for the series)
come back as flags; the filter raises with the context. Cholesky factors and
triangular solves are written out, and so are the products (explicit loops:
numba compiles them in about a second, where array expressions and LAPACK
calls take five to ten, and runs them faster at these sizes); the matrices
are at most a few dozen rows.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit

__all__: list[str] = []


@njit
def _mm(A, B, C):
    """``C = A B`` (rows of A against rows of B, summed in index order)."""
    n, k = A.shape
    m = B.shape[1]
    for i in range(n):
        for j in range(m):
            C[i, j] = 0.0
        for p in range(k):
            a = A[i, p]
            for j in range(m):
                C[i, j] += a * B[p, j]


@njit
def _mmt(A, B, C):
    """``C = A Bᵀ``."""
    n, k = A.shape
    m = B.shape[0]
    for i in range(n):
        for j in range(m):
            v = 0.0
            for p in range(k):
                v += A[i, p] * B[j, p]
            C[i, j] = v


@njit
def _symmetrize(M):
    """``M ← (M + Mᵀ)/2`` in place."""
    n = M.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            v = 0.5 * (M[i, j] + M[j, i])
            M[i, j] = v
            M[j, i] = v


@njit
def cholesky_solve(S, B):
    """``X = S⁻¹ B`` for symmetric ``S`` by its Cholesky factor; ``info`` is 0,
    or the 1-based order of the first leading minor that is not positive."""
    k = S.shape[0]
    L = np.zeros((k, k))
    X = B.copy()
    for j in range(k):
        d = S[j, j]
        for p in range(j):
            d -= L[j, p] * L[j, p]
        if not d > 0.0:
            return X, j + 1
        L[j, j] = math.sqrt(d)
        for i in range(j + 1, k):
            v = S[i, j]
            for p in range(j):
                v -= L[i, p] * L[j, p]
            L[i, j] = v / L[j, j]
    for c in range(X.shape[1]):  # L y = b, then Lᵀ x = y
        for i in range(k):
            v = X[i, c]
            for p in range(i):
                v -= L[i, p] * X[p, c]
            X[i, c] = v / L[i, i]
        for i in range(k - 1, -1, -1):
            v = X[i, c]
            for p in range(i + 1, k):
                v -= L[p, i] * X[p, c]
            X[i, c] = v / L[i, i]
    return X, 0


@njit
def expm_taylor(M, tol):
    """``(exp(M), True)`` by the Taylor series for ``‖M‖₁ ≤ 1/2``, else
    ``(M, False)``: ``m`` terms, the fewest with ``‖M‖₁^(m+1)/(m+1)! ≤ tol``,
    summed as ``B₀ + Mˢ(B₁ + Mˢ(B₂ + ...))`` with ``s = ⌊√m⌋ + 1``."""
    n = M.shape[0]
    norm = 0.0
    for j in range(n):
        col = 0.0
        for i in range(n):
            col += abs(M[i, j])
        norm = max(norm, col)
    if not norm <= 0.5:
        return M.copy(), False
    m, bound = 1, norm * norm / 2.0
    while bound > tol:
        m += 1
        bound *= norm / (m + 1)
    s = int(math.sqrt(m)) + 1
    r = -(-(m + 1) // s)
    pw = np.zeros((s, n, n))  # I, M, ..., M^(s-1)
    for i in range(n):
        pw[0, i, i] = 1.0
        for j in range(n):
            pw[1, i, j] = M[i, j]
    for k in range(2, s):
        _mm(pw[k - 1], M, pw[k])
    B = np.zeros((r, n, n))  # B_q = Σ_p M^p/(sq + p)!
    fact = 1.0
    for k in range(m + 1):
        if k:
            fact *= k
        c = 1.0 / fact
        q, p = k // s, k % s
        for i in range(n):
            for j in range(n):
                B[q, i, j] += pw[p, i, j] * c
    out = B[r - 1].copy()
    if r > 1:
        Ms = np.empty((n, n))
        _mm(pw[s - 1], M, Ms)
        tmp = np.empty((n, n))
        for q in range(r - 2, -1, -1):
            _mm(Ms, out, tmp)
            for i in range(n):
                for j in range(n):
                    out[i, j] = B[q, i, j] + tmp[i, j]
    return out, True


@njit
def propagate_covariance(Phi, A, P, Q, h):
    """``Φ P Φᵀ + hQ + h²/2 (AQ + QAᵀ)`` (Van Loan's series to second order)."""
    n = A.shape[0]
    T = np.empty((n, n))
    out = np.empty((n, n))
    AQ = np.empty((n, n))
    _mm(Phi, P, T)
    _mmt(T, Phi, out)
    _mm(A, Q, AQ)
    c = 0.5 * h * h
    for i in range(n):
        for j in range(n):
            out[i, j] += h * Q[i, j] + c * (AQ[i, j] + AQ[j, i])
    return out


@njit
def predict_covariance(A, P, Q, h, tol):
    """``(propagate_covariance(exp(hA), A, P, Q, h), True)`` with the Taylor
    exponential; ``(P, False)`` when ``‖hA‖₁ > 1/2`` (the caller takes the
    long way)."""
    n = A.shape[0]
    hA = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            hA[i, j] = h * A[i, j]
    Phi, ok = expm_taylor(hA, tol)
    if not ok:
        return P.copy(), False
    return propagate_covariance(Phi, A, P, Q, h), True


@njit
def kalman_update(P, H, R, nu, Pi):
    """The update's algebra: ``(δs, S, nis, P⁺, info)``.

    ``δs = Π P Hᵀ S⁻¹ ν`` (``Π`` skipped when ``Pi`` has no rows), ``S = H P
    Hᵀ + R`` symmetrized, ``nis = νᵀ S⁻¹ ν`` and Joseph's form; ``info > 0``
    when ``S`` is not positive definite (the other outputs are then void).
    """
    ne, k = P.shape[0], H.shape[0]
    PHt = np.empty((ne, k))
    _mmt(P, H, PHt)
    S = np.empty((k, k))
    _mm(H, PHt, S)
    for i in range(k):
        for j in range(k):
            S[i, j] += R[i, j]
    _symmetrize(S)
    rhs = np.empty((k, ne + 1))
    for i in range(k):
        for j in range(ne):
            rhs[i, j] = PHt[j, i]
        rhs[i, ne] = nu[i]
    W, info = cholesky_solve(S, rhs)
    if info:
        return nu.copy(), S, 0.0, P.copy(), info
    g = np.zeros(ne)  # P Hᵀ S⁻¹ ν
    for i in range(ne):
        for j in range(k):
            g[i] += PHt[i, j] * W[j, ne]
    if Pi.shape[0]:
        ds = np.zeros(ne)
        for i in range(ne):
            for j in range(ne):
                ds[i] += Pi[i, j] * g[j]
    else:
        ds = g
    nis = 0.0
    for i in range(k):
        nis += nu[i] * W[i, ne]
    IKH = np.empty((ne, ne))  # I − K H, K = Wᵀ (columns 0..ne-1)
    for i in range(ne):
        for j in range(ne):
            v = 1.0 if i == j else 0.0
            for p in range(k):
                v -= W[p, i] * H[p, j]
            IKH[i, j] = v
    KR = np.empty((ne, k))
    for i in range(ne):
        for j in range(k):
            v = 0.0
            for p in range(k):
                v += W[p, i] * R[p, j]
            KR[i, j] = v
    T = np.empty((ne, ne))
    Pn = np.empty((ne, ne))
    _mm(IKH, P, T)
    _mmt(T, IKH, Pn)
    for i in range(ne):
        for j in range(ne):
            v = 0.0
            for p in range(k):
                v += KR[i, p] * W[p, j]
            Pn[i, j] += v
    return ds, S, nis, Pn, 0


@njit
def projector(C):
    """``(Π, info)``: the orthogonal projector ``I − Cᵀ(CCᵀ)⁻¹C`` onto N(C)
    (rows ≥ 1); ``info > 0`` when ``CCᵀ`` is not positive definite."""
    k, n = C.shape
    CCt = np.empty((k, k))
    _mmt(C, C, CCt)
    X, info = cholesky_solve(CCt, C)
    Pi = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            v = 1.0 if i == j else 0.0
            for p in range(k):
                v -= C[p, i] * X[p, j]
            Pi[i, j] = v
    return Pi, info


@njit
def project(P, C):
    """``(Π, Π P Π symmetrized, info)`` (:func:`projector`); without rows
    ``Π`` is empty and ``P`` only symmetrized."""
    n = P.shape[0]
    out = P.copy()
    if C.shape[0] == 0:
        _symmetrize(out)
        return np.zeros((0, 0)), out, 0
    Pi, info = projector(C)
    if info:
        return Pi, out, info
    T = np.empty((n, n))
    _mm(Pi, P, T)
    _mm(T, Pi, out)
    _symmetrize(out)
    return Pi, out, 0


@njit
def complex_points(x, D, h, base):
    """The complex-step points ``x + i h D[k]`` (rows of ``D``), after ``x``
    itself when ``base`` (shape (len(D) + base, len(x)), complex)."""
    k, n = D.shape
    X = np.empty((k + base, n), dtype=np.complex128)
    if base:
        for c in range(n):
            X[0, c] = x[c]
    for r in range(k):
        for c in range(n):
            X[r + base, c] = complex(x[c], h * D[r, c])
    return X


@njit
def assemble_model(Akin, acc, vel, h):
    """The variation model from its kinematic rows and the complex-step
    accelerations ``acc`` (one row per error coordinate): ``(A, A[vel],
    Re acc[0])`` with ``A[vel, k] = Im acc[k]/h``."""
    A = Akin.copy()
    ne, nv = acc.shape
    Av = np.empty((nv, ne))
    for i in range(nv):
        r = vel[i]
        for k in range(ne):
            v = acc[k, i].imag / h
            A[r, k] = v
            Av[i, k] = v
    a0 = np.empty(nv)
    for i in range(nv):
        a0[i] = acc[0, i].real
    return A, Av, a0


@njit
def all_finite(M):
    """True when every entry of ``M`` is finite."""
    for v in M.ravel():
        if not math.isfinite(v):
            return False
    return True


@njit
def taylor2_increment(F, acc, Av, conf, vel, h):
    """``θ = h F + h²/2 J F`` of the second-order Lie–Taylor step: ``J F``
    is ``acc`` in the configuration rows ``conf`` and ``Av F`` in the
    velocity rows ``vel``."""
    n = F.shape[0]
    c = 0.5 * h * h
    th = np.empty(n)
    for i in range(n):
        th[i] = h * F[i]
    for i in range(conf.shape[0]):
        th[conf[i]] += c * acc[i]
    for i in range(vel.shape[0]):
        v = 0.0
        for j in range(n):
            v += Av[i, j] * F[j]
        th[vel[i]] += c * v
    return th
