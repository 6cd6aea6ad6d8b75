"""The LQR in reduced coordinates of a constrained model (S² components).

Plants with S² components have ``C(t) s = 0`` with an invariant subspace
N(C(t)) (Lemma 1: ``C B = 0``, ``(C A + Ċ) N = 0``).
``coordinates="reduced"`` poses the LQR on z with ``s = N(t) z``
(N(t) an orthonormal basis of N(C(t))): ``ż = Nᵀ(A N - Ṅ) z + Nᵀ B u``
with the weights ``Nᵀ Q N(t)`` and ``Nᵀ Qf N``.

*The full and the reduced problems coincide on N(C).* With ``y = C s``,
invariance gives ``ẏ = (C A + Ċ) C⁺ y``: y evolves on its own, untouched by
z and u. A trajectory that starts in N(C) stays there whatever the input,
and its cost sees only ``Nᵀ Q N`` and ``Nᵀ Qf N``, so the full problem
restricted to N(C) *is* the reduced problem: ``Nᵀ S_full N = S_z`` and
``K_full N = K_z`` exactly, for any Q and Qf.

Method: hence ``S_s = P S_full P`` and ``K_s = K_full P`` with the
orthogonal projector ``P = N Nᵀ = I - C⁺ C`` at the nodes — no basis, no
transport along the horizon. Under invariance its slope needs no Ċ: for an
orthogonal projector ``Ṗ = (I-P) Ṗ P + [(I-P) Ṗ P]ᵀ`` and invariance says
``(I-P) Ṗ P = (I-P) A P``, so ``Ṗ = (I-P) A P + P Aᵀ (I-P)`` holds at all
times and can be differentiated once more for P̈ (needs Ȧ only). The
derivatives of ``S_s`` and ``K_s`` by the product rule keep the quintic
Hermite tables 6th order. The invariance is checked first, at 17 times,
with :func:`ltvgeo.controllability.invariance_residuals` (Ċ from
``ltv.taylor`` or, where the model cannot be differentiated, 4th-order
differences of ``ltv.constraint``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..controllability import INVARIANCE_RTOL, invariance_residuals
from .riccati import T, sample_model, sandwich, sym

__all__: list[str] = []


def projector(ltv, tp: NDArray, n: int, C: NDArray | None = None) -> NDArray:
    """P = I - Cᵀ(C Cᵀ)⁻¹ C at the times ``tp`` (ValueError for bad shapes or
    dependent constraint rows)."""
    k = int(getattr(ltv, "nconstraint", 0))
    if C is None:
        C = np.asarray(ltv.constraint(tp), dtype=float)
    if C.shape != (len(tp), k, n):
        raise ValueError(
            f"ltv.constraint must return ({len(tp)}, {k}, {n}) for a 1-D array "
            f"of times, got {C.shape}")
    sv = np.linalg.svd(C, compute_uv=False)
    deficient = ~(sv[:, -1] > 1e-10 * sv[:, 0])
    if np.any(deficient):
        raise ValueError(
            "coordinates='reduced' needs linearly independent constraint rows; "
            f"C(t) is rank deficient at t = {tp[np.argmax(deficient)]:g}")
    CT = T(C)
    return sym(np.eye(n) - CT @ np.linalg.solve(C @ CT, C))


def projector_derivatives(ltv, tp: NDArray, A: NDArray, dA: NDArray, n: int):
    """P at the nodes, ``Ṗ = X + Xᵀ`` with ``X = (I-P) A P`` and ``P̈ = Ẋ + Ẋᵀ``,
    ``Ẋ = -Ṗ A P + (I-P) (Ȧ P + A Ṗ)`` (module docstring)."""
    P = projector(ltv, tp, n)
    I_P = np.eye(n) - P
    X = I_P @ A @ P
    dP = X + T(X)
    dX = -dP @ A @ P + I_P @ (dA @ P + A @ dP)
    return P, dP, dX + T(dX)


def _constraint_derivative(ltv, t0: float, t1: float, n: int, m: int):
    """C, Ċ, A, B at 17 times: from ``ltv.taylor(t, 1)``, else Ċ from the
    4th-order central difference of ``ltv.constraint`` with step
    h = 1e-4 (t1 - t0) (truncation ~ (h ω)⁴/30 relative for a constraint
    turning at ω rad/s, round-off ~ 1e-16/h)."""
    tc = np.linspace(t0, t1, 17)
    try:
        Ac, Bc, Cc = (np.asarray(c, dtype=float) for c in ltv.taylor(tc, 1))
        return Cc[:, 0], Cc[:, 1], Ac[:, 0], Bc[:, 0], tc
    except (AttributeError, TypeError, ValueError):
        pass
    h = 1e-4 * (t1 - t0)
    tc = np.linspace(t0 + 2 * h, t1 - 2 * h, 17)
    Cs = [np.asarray(ltv.constraint(tc + j * h), dtype=float)
          for j in (-2, -1, 0, 1, 2)]
    Cd = (Cs[0] - 8.0 * Cs[1] + 8.0 * Cs[3] - Cs[4]) / (12.0 * h)
    A, B = sample_model(ltv, tc, n, m)
    return Cs[2], Cd, A, B, tc


def check_invariance(ltv, t0: float, t1: float, n: int, m: int) -> float:
    """Largest relative invariance residual at 17 times; ValueError above
    :data:`~ltvgeo.controllability.INVARIANCE_RTOL`."""
    C, Cd, A, B, tc = _constraint_derivative(ltv, t0, t1, n, m)
    P = projector(ltv, tc, n, C)
    _, rel, ok = invariance_residuals(C, Cd, A, B, P)
    rel_cb, rel_inv = rel["CB"].max(), rel["(CA+Cdot)N"].max()
    resid = float(max(rel_cb, rel_inv))
    if not ok:
        which = "C B" if rel_cb >= rel_inv else "(C A + dC/dt) N"
        raise ValueError(
            "coordinates='reduced' needs an invariant constraint subspace "
            f"N(C(t)) (C B = 0 and (C A + dC/dt) N = 0); the relative residual "
            f"of {which} is {resid:.2e} > {INVARIANCE_RTOL:g}. The reduced "
            "model s = N z does not describe this system (a spline-sampled "
            "reference carries its interpolation error: sample it finer); use "
            "coordinates='full'")
    return resid


def reduce_table(ltv, tp, S3, K3, A, dA, n):
    """Tables of the reduced-coordinate LQR from the full-coordinate one:
    ``S_s = P S P``, ``K_s = K P`` and their first two derivatives from the
    projector's (module docstring). ``S3``, ``K3``: S and K with their
    first and second derivatives at the nodes ``tp``."""
    P, dP, ddP = projector_derivatives(ltv, tp, A, dA, n)
    K, dK, ddK = K3
    return (*sandwich(P, dP, ddP, *S3), K @ P, dK @ P + K @ dP,
            ddK @ P + 2.0 * dK @ dP + K @ ddP)
