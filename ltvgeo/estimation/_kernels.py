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
triangular solves are written out (no LAPACK call inside a kernel: it would
multiply the compile time); the matrices are at most a few dozen rows.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit

__all__: list[str] = []


@njit
def cholesky_solve(S, B):
    """``X = S⁻¹ B`` for symmetric ``S`` by its Cholesky factor; ``info`` is 0,
    or the 1-based order of the first leading minor that is not positive."""
    k = S.shape[0]
    L = np.zeros((k, k))
    for j in range(k):
        d = S[j, j]
        for p in range(j):
            d -= L[j, p] * L[j, p]
        if not d > 0.0:
            return B.copy(), j + 1
        L[j, j] = math.sqrt(d)
        for i in range(j + 1, k):
            v = S[i, j]
            for p in range(j):
                v -= L[i, p] * L[j, p]
            L[i, j] = v / L[j, j]
    X = B.copy()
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
        return M, False
    m, bound = 1, norm * norm / 2.0
    while bound > tol:
        m += 1
        bound *= norm / (m + 1)
    s = int(math.sqrt(m)) + 1
    r = -(-(m + 1) // s)
    powers = np.empty((s, n, n))  # I, M, ..., M^(s-1)
    powers[0] = np.eye(n)
    powers[1] = M
    for k in range(2, s):
        powers[k] = powers[k - 1] @ M
    fact = 1.0
    B = np.zeros((r, n, n))
    for k in range(m + 1):
        if k:
            fact *= k
        B[k // s] += powers[k % s] * (1.0 / fact)
    out = B[r - 1].copy()
    if r > 1:
        Ms = powers[s - 1] @ M
        for j in range(r - 2, -1, -1):
            out = B[j] + Ms @ out
    return out, True


@njit
def predict_covariance(A, P, Q, h, tol):
    """``(Φ P Φᵀ + hQ + h²/2 (AQ + QAᵀ), True)``, ``Φ = exp(hA)``; ``(P,
    False)`` when ``‖hA‖₁ > 1/2`` (the caller takes the long way)."""
    Phi, ok = expm_taylor(h * A, tol)
    if not ok:
        return P, False
    AQ = A @ Q
    return Phi @ P @ Phi.T + h * Q + (0.5 * h * h) * (AQ + AQ.T), True


@njit
def kalman_update(P, H, R, nu, Pi):
    """The update's algebra: ``(δs, S, nis, P⁺, info)``.

    ``δs = Π P Hᵀ S⁻¹ ν`` (``Π`` skipped when ``Pi`` has no rows), ``S = H P
    Hᵀ + R`` symmetrized, ``nis = νᵀ S⁻¹ ν`` and Joseph's form; ``info > 0``
    when ``S`` is not positive definite (the other outputs are then void).
    """
    ne, k = P.shape[0], H.shape[0]
    PHt = P @ H.T
    S = H @ PHt + R
    S = 0.5 * (S + S.T)
    rhs = np.empty((k, ne + 1))
    rhs[:, :ne] = PHt.T
    rhs[:, ne] = nu
    W, info = cholesky_solve(S, rhs)
    if info:
        return nu, S, 0.0, P, info
    w = W[:, ne].copy()
    ds = PHt @ w
    if Pi.shape[0]:
        ds = Pi @ ds
    nis = 0.0
    for i in range(k):
        nis += nu[i] * w[i]
    K = W[:, :ne].T.copy()
    IKH = np.eye(ne) - K @ H
    Pn = IKH @ P @ IKH.T + (K @ R) @ K.T
    return ds, S, nis, Pn, 0


@njit
def projector(C):
    """``(Π, info)``: the orthogonal projector ``I − Cᵀ(CCᵀ)⁻¹C`` onto N(C)
    (rows ≥ 1); ``info > 0`` when ``CCᵀ`` is not positive definite."""
    X, info = cholesky_solve(C @ C.T, C)
    return np.eye(C.shape[1]) - C.T @ X, info


@njit
def project(P, C):
    """``(Π, Π P Π symmetrized, info)`` (:func:`projector`); without rows
    ``Π`` is empty and ``P`` only symmetrized."""
    if C.shape[0] == 0:
        return np.zeros((0, 0)), 0.5 * (P + P.T), 0
    Pi, info = projector(C)
    if info:
        return Pi, P, info
    out = Pi @ P @ Pi
    return Pi, 0.5 * (out + out.T), 0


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
