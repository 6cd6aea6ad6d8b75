"""Finite-horizon time-varying LQR on an LTV error model.

Conventions (design.md §3): the Riccati differential equation

    -dS/dt = Q + Aᵀ S + S A - S B R⁻¹ Bᵀ S,   S(T) = Qf,

is solved backwards on the horizon ``ltv.t_span = (t0, T)``; the gain is
``K(t) = -R⁻¹ B(t)ᵀ S(t)`` and the tracking law ``u = u_d(t) + K(t) s`` with
``s = plant.space.error(x, x_d(t))`` (the manifold error, never ``x - x_d``).
(Q, R, Qf are the paper's Q1, Q2, P_T, Section V.)

Method ``"magnus"`` (default)
-----------------------------
With the costate ``λ = S x`` the pair ``(x, λ)`` obeys the linear
Hamiltonian system ``d/dt (x, λ) = H(t) (x, λ)``,
``H = [[A, -B R⁻¹ Bᵀ], [-Q, -Aᵀ]]``. On each grid interval the transition
matrix Φ of ``H`` is approximated by a sixth-order *modified* Magnus step
(three Gauss points; the frozen midpoint Hamiltonian is exponentiated
exactly and only the variation about it is Magnus-expanded, so the stiff
part is treated exactly). Φ is turned into the interval's Riccati map in
two-point-boundary form

    S_k = W_k + E_kᵀ S_{k+1} (I + Γ_k S_{k+1})⁻¹ E_k,

with ``E = Φ₂₂⁻ᵀ``, ``Γ = -Φ₁₂ Φ₂₂⁻¹``, ``W = -Φ₂₂⁻¹ Φ₂₁`` (Γ, W are the
interval's control and observation Gramians, symmetric positive
semidefinite). This is the Davison–Maki/Möbius step with re-initialisation
on each interval, written in a form whose matrices stay bounded. Maps
compose associatively, so all ``S_k`` are obtained by a vectorized
odd–even reduction (about 2 N compositions, depth 2 log₂ N) instead of a
Python loop over the grid. The scheme is exact for constant coefficients
and unaffected by stiffness (closed-loop eigenvalues ≈ -3e4 s⁻¹ at the end
of the 3D-pendulum problem).

Method ``"solve_ivp"``
----------------------
:func:`scipy.integrate.solve_ivp` on the half-vectorized symmetric S (Radau
with the analytic Jacobian by default), for cross-checking.

Error control and grid
----------------------
The default grid is graded towards the end of the horizon, where S leaves
Qf on the fast time scale ``1/‖B R⁻¹ Bᵀ Qf‖``, and has interior steps tied
to the time scales of A and of the closed loop (``_default_grid``). The
solver then runs a Richardson test: the backward pass is repeated on the grid
with all midpoints added, the difference (global error of the coarse
solution), step doubling (local errors) and the cubic-Hermite midpoint error
are estimated, and intervals are split until the estimates meet ``rtol``;
the finer solution is returned. The Hamiltonian is balanced by a power of two
``d = (‖B R⁻¹ Bᵀ‖/‖Q‖)^(1/4)`` (the problem with ``B/d, d² Q, d² Qf`` has
the solution ``d² S``), which keeps the Magnus commutators small.

Interpolation
-------------
S is stored on the grid together with dS/dt from the Riccati right-hand
side and interpolated by :class:`scipy.interpolate.CubicHermiteSpline`
(piecewise cubic, 4th order). K is interpolated in the same way from the
node gains ``K_k = -R⁻¹ B(t_k)ᵀ S_k`` and their exact slopes
``-R⁻¹ (Ḃᵀ S + Bᵀ Ṡ)`` (Ḃ from a quartic through the node and the three
Gauss-point samples of the adjacent interval), so that a stored table needs
no access to the LTV model.

Measured accuracy (``rtol=1e-9``, the default): max over t of
‖S(t) - S_ref(t)‖_F / ‖S_ref(t)‖_F, *between* the nodes included, is
1.0e-9 on the paper's 3D pendulum (2321 nodes; the worst point is 2e-7 s
before T, inside the fast end transient) and ≤ 1e-9 on random stiff
problems (closed-loop eigenvalues to -7.6e7 s⁻¹ at T); the error scales
linearly with ``rtol``. See ``benchmarks/bench_lqr.py``.

Constrained systems
-------------------
Plants with S² components have ``C(t) s = 0`` with an invariant subspace
N(C(t)) (Lemma 1: ``C B = 0``, ``(C A + Ċ) N = 0``). ``coordinates="full"``
(default, the paper's choice, Section V) solves the Riccati equation on all
n coordinates with Q, Qf. ``coordinates="reduced"`` poses the LQR on z with
``s = N(t) z`` (N(t) an orthonormal basis of N(C(t))), i.e. on
``ż = Nᵀ(A N - Ṅ) z + Nᵀ B u`` with the time-varying weight ``Nᵀ Q N`` and
``Nᵀ Qf N``, and returns ``K_s = K_z Nᵀ``, ``S_s = N S_z Nᵀ``.

*The two coincide on N(C).* With ``y = C s``, invariance gives
``ẏ = (C A + Ċ) C⁺ y``: y evolves on its own, untouched by z and u. A
trajectory that starts in N(C) stays there whatever the input, and its cost
sees only ``Nᵀ Q N`` and ``Nᵀ Qf N``, so the full problem restricted to N(C)
*is* the reduced problem: ``Nᵀ S_full N = S_z`` and ``K_full N = K_z``
exactly, for any Q and Qf (their components along ``Cᵀ`` do not matter).
The two differ only off N(C): ``S_full Cᵀ ≠ 0``, because the full law also
feeds back ``y = C s`` (optimally for the y-driven part of the dynamics and
the cross weights), while the reduced law ``u = K_z Nᵀ s`` ignores it. The
linearized error of a consistent state has ``y = 0``, so the two designs
are the same on the linear model. The consistent S² error map has
``C s = O(|s|²)``, so the closed loops differ at second order; the paper's
printed e_ω is off N(C) at first order, and so is the difference.

Hence the implementation of ``"reduced"``: ``S_s = P S_full P`` and
``K_s = K_full P`` with the orthogonal projector ``P = N Nᵀ = I - C⁺ C``
(``C⁺ = Cᵀ(C Cᵀ)⁻¹``) at the nodes. P needs no basis (no transport along
the horizon, no dependence on the choice of N) and, under invariance, its
slope needs no Ċ: for an orthogonal projector ``Ṗ = (I-P) Ṗ P +
[(I-P) Ṗ P]ᵀ`` and invariance says ``(I-P) Ṗ P = (I-P) A P``, so
``Ṗ = (I-P) A P + P Aᵀ (I-P)``; the slopes ``Ṡ_s = Ṗ S P + P Ṡ P + P S Ṗ``
and ``K̇_s = K̇ P + K Ṗ`` keep the cubic Hermite tables 4th order. The
error control measures the error of the table of ``P S P`` (global,
local and midpoint estimates on the projected solution; the full S may be
much larger than its N(C) block, and the normal block needs no accuracy).
The invariance is checked before solving (``C B`` and ``(C A + Ċ) N`` at
17 times, Ċ from ``ltv.taylor`` or, where the model cannot be
differentiated, from differences of ``ltv.constraint``; relative residual
≤ 1e-6, else ValueError). For a basis of your own, ``S_z = Nᵀ S_s N``,
``K_z = K_s N``.

Measured (``tests/test_lqr.py``, ``rtol=1e-9``): on the paper's spherical
pendulum, S_z agrees with an independent z-Riccati (DOP853 at rtol 1e-11 on
:func:`~ltvgeo.controllability.reduced_ltv` with ``Nᵀ Q N(t)``) to 6.8e-10
(T = 2 s) and 6.7e-10 (T = 10 s) relative between the nodes; the reduced
solve costs what the full one costs (T = 10 s: 1271 nodes against 1693,
time ratio 0.83–0.97 in the same run), where only transporting a basis along
the horizon (``reduced_ltv``) takes 2.7–2.9 times the full solve. On random
systems with a rotating invariant subspace (‖S_full‖/‖S_z‖ up to 175) the
error of S_z is ≤ 9.8e-10 over 154 seeds (it was 3.8e-9 with the error
control on the full S). In closed loop (paper's Fig 4) the two laws differ
by O(ε²) in the initial error ε with the consistent error map and by O(ε)
with the paper's printed map (docs, LQR page: "Full or reduced coordinates?").
"""

from __future__ import annotations

import json
import math
import warnings
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicHermiteSpline

from .controllability import _invariance_residuals

__all__ = ["finite_horizon_lqr", "FiniteHorizonLQR", "create_tvlqr_iosystem"]

_FORMAT = "ltvgeo.FiniteHorizonLQR/1"
_INTERP = "cubic_hermite"
_EXTRAPOLATE = ("error", "hold")
_COORDINATES = ("full", "reduced")
# relative invariance residual of N(C) accepted by coordinates="reduced"
# (analytic and automatic linearizations: <= 1e-13; spline-sampled models
# carry their interpolation error)
_INVARIANCE_RTOL = 1e-6

# Gauss-Legendre nodes on [0, 1] (3 points) for the 6th-order Magnus step.
_C3 = np.array([0.5 - math.sqrt(15.0) / 10.0, 0.5, 0.5 + math.sqrt(15.0) / 10.0])


def _T(M: NDArray) -> NDArray:
    return np.swapaxes(M, -1, -2)


def _sym(M: NDArray) -> NDArray:
    return 0.5 * (M + _T(M))


def _comm(X: NDArray, Y: NDArray) -> NDArray:
    return X @ Y - Y @ X


# ----------------------------------------------------------------------
# input checks
# ----------------------------------------------------------------------
def _weight(M, name: str, n: int, *, definite: bool, allow_indefinite: bool):
    try:
        M = np.array(M, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a real matrix") from exc
    if M.ndim == 0 or (M.ndim == 1 and M.size == 1):
        M = M.reshape(1, 1) * np.eye(n) if M.ndim == 0 else M.reshape(1, 1)
    if M.ndim == 1:  # diagonal given as a vector
        M = np.diag(M)
    if M.shape != (n, n):
        raise ValueError(f"{name} must have shape ({n}, {n}), got {M.shape}")
    if not np.all(np.isfinite(M)):
        raise ValueError(f"{name} contains NaN or inf")
    scale = max(np.abs(M).max(), np.finfo(float).tiny)
    if np.abs(M - M.T).max() > 1e-10 * scale:
        raise ValueError(f"{name} must be symmetric")
    M = _sym(M)
    if definite or not allow_indefinite:
        lam = np.linalg.eigvalsh(M)
        if definite and lam.min() <= 1e-14 * scale:
            raise ValueError(
                f"{name} must be symmetric positive definite "
                f"(smallest eigenvalue {lam.min():.3g})"
            )
        if lam.min() < -1e-12 * scale:
            raise ValueError(
                f"{name} must be symmetric positive semidefinite "
                f"(smallest eigenvalue {lam.min():.3g}); pass "
                "allow_indefinite=True to solve anyway"
            )
    return M


def _check_grid(timepts, t_span) -> NDArray:
    tp = np.asarray(timepts, dtype=float)
    if tp.ndim != 1 or len(tp) < 2:
        raise ValueError("timepts must be a 1-D array of at least 2 times")
    if not np.all(np.isfinite(tp)):
        raise ValueError("timepts contains NaN or inf")
    if not np.all(np.diff(tp) > 0):
        raise ValueError("timepts must be strictly increasing")
    t0, t1 = t_span
    tol = 1e-12 * max(1.0, abs(t0), abs(t1)) if np.isfinite(t1 - t0) else 0.0
    if tp[0] < t0 - tol or tp[-1] > t1 + tol:
        raise ValueError(
            f"timepts [{tp[0]:g}, {tp[-1]:g}] must lie inside ltv.t_span "
            f"[{t0:g}, {t1:g}]"
        )
    return tp


def _sample(ltv, t: NDArray, n: int, m: int):
    A = np.asarray(ltv.A(t), dtype=float)
    B = np.asarray(ltv.B(t), dtype=float)
    if A.shape != (len(t), n, n) or B.shape != (len(t), n, m):
        raise ValueError(
            f"ltv.A/ltv.B must return ({len(t)}, {n}, {n}) and "
            f"({len(t)}, {n}, {m}) for a 1-D array of times, got {A.shape} "
            f"and {B.shape}"
        )
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        bad = ~(np.isfinite(A).all(axis=(1, 2)) & np.isfinite(B).all(axis=(1, 2)))
        raise ValueError(f"ltv.A or ltv.B is not finite at t = {t[bad][0]:g}")
    return A, B


# ----------------------------------------------------------------------
# numerical kernels (vectorized over a leading axis)
# ----------------------------------------------------------------------
def _hamiltonian(A: NDArray, G: NDArray, Q: NDArray) -> NDArray:
    n = A.shape[-1]
    H = np.empty(A.shape[:-2] + (2 * n, 2 * n))
    H[..., :n, :n] = A
    H[..., :n, n:] = -G
    H[..., n:, :n] = -Q
    H[..., n:, n:] = -_T(A)
    return H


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
    log2 of ‖X‖, ‖X²‖, ‖X³‖, ‖X⁴‖ (shape (4, N)). For non-normal X, a can be
    much smaller than ‖X‖ (Al-Mohy & Higham), which saves squarings.
    """
    la = np.log2(abs(alpha)) if alpha else -1e300
    s = _SCALINGS[:, None]
    lt = [lnorm[r - 1] + r * (la - s) + _LOG2_TAIL[r - 1] for r in (1, 2, 3)]
    tail = np.logaddexp2(np.logaddexp2(lt[0], lt[1]), lt[2])
    lb = 4.0 * (lnorm[3] + 4.0 * (la - s)) + tail
    ok = lb <= -53.0
    return np.where(ok.any(axis=0), ok.argmax(axis=0), _SCALINGS[-1])


def _expm(X: NDArray, alphas=(1.0,)) -> list[NDArray]:
    """Batched matrix exponentials ``exp(α X)`` for each α in ``alphas``.

    Scaling and squaring with the degree-16 Taylor polynomial
    (Paterson–Stockmeyer). The powers X², X³, X⁴ are formed once and shared
    by all α (the scaled powers differ by exact powers of two); the number of
    squarings of each matrix comes from :func:`_squarings` (truncation error
    below the unit round-off); squarings only where a matrix needs them.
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
        for lev in range(int(s.max(initial=0))):
            need = s > lev
            if need.all():
                P = P @ P
            else:
                idx = np.nonzero(need)[0]
                P[idx] = P[idx] @ P[idx]
        out.append(P)
    return out


def _sinv(X: NDArray) -> NDArray:
    """Inverse of a symplectic matrix, J^T X^T J (exact up to round-off)."""
    n = X.shape[-1] // 2
    a, b, c, d = X[..., :n, :n], X[..., :n, n:], X[..., n:, :n], X[..., n:, n:]
    return np.concatenate([np.concatenate([_T(d), -_T(b)], -1),
                           np.concatenate([-_T(c), _T(a)], -1)], -2)


def _magnus_transition(h: NDArray, Hg: NDArray) -> NDArray:
    """Forward transition matrices over intervals of length ``h`` from the
    Hamiltonian sampled at the three Gauss points, ``Hg`` of shape
    (N, 3, 2n, 2n): modified Magnus, 6th order (Iserles' interaction picture
    about the midpoint value; the 6th-order Gauss-point Magnus formula of
    Blanes, Casas & Ros applied to the conjugated variation, in which the
    midpoint term vanishes)."""
    hh = h[:, None, None]
    H1, Hm, H3 = Hg[:, 0], Hg[:, 1], Hg[:, 2]
    c1 = _C3[0]
    E1, Eh = _expm(hh * Hm, (c1, 0.5))  # exp(c1 h Hm), exp(h/2 Hm)
    Ef = Eh @ Eh                        # exp(h Hm)
    E3 = Ef @ _sinv(E1)                 # exp(c3 h Hm), c3 = 1 - c1
    K1 = _sinv(E1) @ (H1 - Hm) @ E1
    K3 = _sinv(E3) @ (H3 - Hm) @ E3
    a2 = (math.sqrt(15.0) / 3.0) * hh * (K3 - K1)
    a3 = (10.0 / 3.0) * hh * (K3 + K1)
    Om = a3 / 12.0 + _comm(-a3, a2) / 240.0
    return Ef @ _expm(Om)[0]


def _maps(Phi: NDArray):
    """Riccati map (E, Γ, W) of each interval from its forward transition."""
    n = Phi.shape[-1] // 2
    P22i = np.linalg.inv(Phi[:, n:, n:])
    E = _T(P22i)
    G = _sym(-Phi[:, :n, n:] @ P22i)
    W = _sym(-P22i @ Phi[:, n:, :n])
    return E, G, W


def _compose(a, b):
    """Map of [t_a, t_b] ∪ [t_b, t_c]: S ↦ F_a(F_b(S))."""
    Ea, Ga, Wa = a
    Eb, Gb, Wb = b
    n = Ea.shape[-1]
    M = np.eye(n) + Ga @ Wb
    X = np.linalg.solve(M, np.concatenate([Ea, Ga @ _T(Eb)], -1))
    MEa, MGEbT = X[..., :n], X[..., n:]
    return (Eb @ MEa, _sym(Gb + Eb @ MGEbT), _sym(Wa + _T(Ea) @ Wb @ MEa))


def _apply(E, G, W, S):
    """F(S) = W + Eᵀ S (I + Γ S)⁻¹ E."""
    n = E.shape[-1]
    X = np.linalg.solve(np.eye(n) + G @ S, E)
    return _sym(W + _T(E) @ S @ X)


def _backward(E, G, W, Sf) -> NDArray:
    """All S_k = F_k(F_{k+1}(... F_{N-1}(Sf))) by odd–even reduction."""
    N = len(E)
    if N == 0:
        return Sf[None].copy()
    if N == 1:
        return np.stack([_apply(E, G, W, Sf[None])[0], Sf])
    npair = N // 2
    pe = _compose((E[0:2 * npair:2], G[0:2 * npair:2], W[0:2 * npair:2]),
                  (E[1:2 * npair:2], G[1:2 * npair:2], W[1:2 * npair:2]))
    if N % 2:  # odd count: the last map stays single
        pe = tuple(np.concatenate([p, q[-1:]]) for p, q in zip(pe, (E, G, W)))
    Sc = _backward(*pe, Sf)           # S at nodes 0, 2, 4, ..., (N or N-1), N
    S = np.empty((N + 1,) + Sf.shape)
    S[0:2 * npair + 1:2] = Sc[:npair + 1]
    S[-1] = Sf
    odd = np.arange(1, 2 * npair, 2)
    S[odd] = _apply(E[odd], G[odd], W[odd], S[odd + 1])
    return S


def _rhs(A, G, Q, S):
    """dS/dt = -(Q + AᵀS + SA - SGS)."""
    AtS = _T(A) @ S
    return -(Q + AtS + _T(AtS) - S @ G @ S)


# ----------------------------------------------------------------------
# grids
# ----------------------------------------------------------------------
_C_INT, _C_END = 1.5, 0.028


def _cap(rtol: float) -> float:
    """Bound on h max|Re λ(H)| of the coarse grid: ½ ln(rtol/1e-16), ≥ 8.

    An interval's transition mixes modes growing and decaying like
    exp(±h λ); the decaying part (and the modified-Magnus conjugation) loses
    ~e^(2hλ) x round-off, so the bound is where that loss reaches rtol
    (8 for rtol = 1e-9; 11.5 for 1e-6, which saves ~30 % of the intervals of
    the 3D-pendulum problem there; larger bounds made the Magnus error grow
    faster than the step, measured in benchmarks/bench_lqr.py).
    """
    return max(8.0, 0.5 * math.log(rtol / 1e-16))


def _default_grid(ltv, Q, Rinv, Qf, t0, t1, n, m, rtol):
    """Graded grid: step h(t) with 1/h = ρ(t)/c + 1/(c_end (T - t + τ0)).

    ρ(t) = 2‖A(t)‖_F + 0.2 √(‖G(t)‖_F ‖Q‖_F) (the time scales of the
    open-loop motion and of the closed loop), c = 1.5 (rtol/1e-9)^(1/6); the
    second term grades the grid geometrically (ratio 1 + c_end) towards T
    where S relaxes from Qf on the scale τ0 = 1/(‖G(T) Qf‖ + ‖A(T)‖),
    and h max|Re λ(H(t))| ≤ ``_cap(rtol)`` everywhere (conditioning of the
    interval maps; λ from 65 samples, each interval of them taking the larger
    end value),
    c_end = 0.028 (rtol/1e-9)^(1/4) for the cubic Hermite interpolation. This
    is the coarse grid of the error control in ``_solve_magnus`` (the table is
    stored on the grid with its midpoints added).
    Calibrated on the 3D-pendulum and random stiff problems (tests and
    benchmark); the number of intervals is capped to [16, 200000].
    """
    L = t1 - t0
    tq = np.linspace(t0, t1, 257)
    A, B = _sample(ltv, tq, n, m)
    G = B @ Rinv @ _T(B)
    nA = np.linalg.norm(A, axis=(1, 2))
    nG = np.linalg.norm(G, axis=(1, 2))
    rho = 2.0 * nA + 0.2 * np.sqrt(nG * np.linalg.norm(Q)) + 1.0 / L
    c = _C_INT * (rtol / 1e-9) ** (1.0 / 6.0)
    # keep h max|Re λ(H)| ≤ _cap(rtol) so that the interval maps stay well
    # conditioned (Φ₂₂ of an interval has condition number ~ e^(2 h λ));
    # eigenvalues on every 4th sample (they cost more than everything else
    # here), each sample interval taking the larger of its two end values
    lam4 = np.abs(np.linalg.eigvals(_hamiltonian(A[::4], G[::4], Q)).real).max(axis=1)
    lam = np.repeat(np.maximum(lam4[1:], lam4[:-1]), 4)
    lam = np.concatenate([lam, lam[-1:]])
    rho = np.maximum(rho, lam * c / _cap(rtol))
    c_end = _C_END * (rtol / 1e-9) ** 0.25
    lam_end = np.linalg.norm(G[-1] @ Qf, 2) + nA[-1]
    tau0 = min(L, 1.0 / max(lam_end, 1e-300))
    # stretched time s(t) = ∫_t^T dt'/h(t'), decreasing in t
    dens = rho / c
    seg = 0.5 * (dens[1:] + dens[:-1]) * np.diff(tq)
    s_int = np.concatenate([np.cumsum(seg[::-1])[::-1], [0.0]])
    s_end = np.log((t1 - tq + tau0) / tau0) / c_end
    s_tot = s_int + s_end
    N = int(np.clip(np.ceil(s_tot[0]), 16, 200000))
    # invert s(t) with a fine piecewise description near T
    tfine = np.unique(np.concatenate([
        tq, t1 - tau0 * np.expm1(np.linspace(0.0, np.log1p(L / tau0), 2049))]))
    tfine = tfine[(tfine >= t0) & (tfine <= t1)]
    sfine = np.interp(tfine, tq, s_int) + np.log((t1 - tfine + tau0) / tau0) / c_end
    target = np.linspace(sfine[0], 0.0, N + 1)
    tp = np.interp(target[::-1], sfine[::-1], tfine[::-1])[::-1]
    tp[0], tp[-1] = t0, t1
    tp = np.unique(tp)
    return tp


def _refine(tp: NDArray, hmax: NDArray) -> tuple[NDArray, NDArray]:
    """Subdivide each interval of ``tp`` into equal pieces no longer than the
    local default step; returns the fine grid and the index of ``tp`` in it."""
    h = np.diff(tp)
    k = np.maximum(1, np.ceil(h / hmax - 1e-9)).astype(int)
    idx = np.concatenate([[0], np.cumsum(k)])
    frac = np.concatenate([np.arange(kk) / kk for kk in k])
    start = np.repeat(tp[:-1], k)
    fine = np.concatenate([start + frac * np.repeat(h, k), tp[-1:]])
    fine[idx] = tp
    return fine, idx


# ----------------------------------------------------------------------
# solvers
# ----------------------------------------------------------------------
def _gauss_hamiltonians(ltv, Q, Rinv, tp, n, m):
    """H at the three Gauss points of each interval of ``tp`` (N, 3, 2n, 2n),
    and the B samples there (N, 3, n, m)."""
    h = np.diff(tp)
    tg = (tp[:-1, None] + _C3[None, :] * h[:, None]).ravel()
    Ag, Bg = _sample(ltv, tg, n, m)
    Hg = _hamiltonian(Ag, Bg @ Rinv @ _T(Bg), Q).reshape(len(h), 3, 2 * n, 2 * n)
    return Hg, Bg.reshape(len(h), 3, n, m)


def _maps_from_gauss(tp, Hg):
    with np.errstate(all="ignore"):
        return _maps(_magnus_transition(np.diff(tp), Hg))


def _magnus_maps(ltv, Q, Rinv, tp, n, m):
    """Riccati maps of the intervals of ``tp`` and the Gauss-point samples of B."""
    Hg, Bg = _gauss_hamiltonians(ltv, Q, Rinv, tp, n, m)
    return _maps_from_gauss(tp, Hg), Bg


def _coarse_weights() -> NDArray:
    """Degree-5 Lagrange weights (3, 6): the Gauss points of an interval from
    the Gauss points of its two halves (for the coarse pass of the error
    control, which then needs no samples of its own)."""
    x = np.concatenate([0.5 * _C3, 0.5 + 0.5 * _C3])
    W = np.empty((3, 6))
    for j, c in enumerate(_C3):
        for i in range(6):
            others = np.delete(x, i)
            W[j, i] = np.prod((c - others) / (x[i] - others))
    return W


_WCOARSE = _coarse_weights()


def _relnorm(X, Y):
    with np.errstate(all="ignore"):
        d = np.linalg.norm(X - Y, axis=(1, 2))
        r = d / np.maximum(np.linalg.norm(Y, axis=(1, 2)), 1e-300)
    return np.where(np.isfinite(r), r, np.inf)


def _balance(ltv, Q, Rinv, Qf, t0, t1, n, m) -> float:
    """Scalar symplectic balancing d = (‖G‖/‖Q‖)^(1/4) (median over time).

    Solving with G/d², Q d², Qf d² gives d² S: the same problem, but the
    Hamiltonian's off-diagonal blocks get equal size, which keeps the Magnus
    commutators (and round-off in the maps) small when ‖B R⁻¹ Bᵀ‖ ≫ ‖Q‖.
    """
    tq = np.linspace(t0, t1, 33)
    _, B = _sample(ltv, tq, n, m)
    nG = np.median(np.linalg.norm(B @ Rinv @ _T(B), axis=(1, 2)))
    nQ = np.linalg.norm(Q) or np.linalg.norm(Qf) / max(t1 - t0, 1e-300)
    if not (nG > 0 and nQ > 0):
        return 1.0
    return float(2.0 ** np.round(0.25 * np.log2(nG / nQ)))  # exact power of 2


def _solve_magnus(ltv, Q, Rinv, Qf, tp, n, m, rtol, d=1.0, max_iter=8,
                  proj=None):
    """Backward pass with a-posteriori error control (Richardson by halving).

    Each iteration solves on the grid ``tp`` (coarse) and on ``tp`` with all
    midpoints added (fine), and estimates per node/interval

    * the global error of the coarse solution, ``eg = |S_c - S_f| / |S_f|``
      at the coarse nodes (the fine solution is ≈ 2⁶ times more accurate);
    * the local error of each coarse step by step doubling, ``el``;
    * the cubic Hermite midpoint error of the coarse table, ``ei``.

    The fine solution is accepted when ``eg/20 ≤ rtol`` and ``ei/16 ≤ rtol``
    (the factors are the measured error ratios of one halving, rounded down
    from 2⁶ and 2⁴); otherwise intervals with a large ``ei`` are split
    according to the h⁴ law and, when the global estimate is too large, the
    intervals with the largest local errors are halved. Returns the accepted
    grid, S on it and the Gauss-point samples of B.

    ``proj``: optional ``(t, A(t)) -> (P, dP/dt)`` (N, n, n); the estimates
    then measure the error of the table of ``P S P`` (``coordinates=
    "reduced"``: the accuracy asked for is that of the N(C) block, which may
    be much smaller than S, interpolated with the slopes of ``P S P``).
    """
    d2 = d * d
    Q, Rinv, Qf = Q * d2, Rinv / d2, Qf * d2
    est = np.inf
    for it in range(max_iter):
        mid = 0.5 * (tp[1:] + tp[:-1])
        half = np.empty(2 * len(mid) + 1)
        half[0::2], half[1::2] = tp, mid
        Hh, Bg = _gauss_hamiltonians(ltv, Q, Rinv, half, n, m)
        Anode, Bnode = _sample(ltv, half, n, m)
        if proj is not None:  # right after sampling (cached reference values)
            Ph, dPh = proj(half, Anode)
        Eh, Gh, Wh = _maps_from_gauss(half, Hh)
        with np.errstate(all="ignore"):
            Sf = _backward(Eh, Gh, Wh, Qf)
        _check_escape(Gh, Sf, half, n)
        if it == max_iter - 1:
            break
        Hc = np.einsum("ji,kiab->kjab", _WCOARSE,
                       Hh.reshape(len(tp) - 1, 6, 2 * n, 2 * n))
        E, G, W = _maps_from_gauss(tp, Hc)
        with np.errstate(all="ignore"):
            S = _backward(E, G, W, Qf)
            Smid = _apply(Eh[1::2], Gh[1::2], Wh[1::2], S[1:])
            S2 = _apply(Eh[0::2], Gh[0::2], Wh[0::2], Smid)
            A, B = Anode[0::2], Bnode[0::2]
            dS = _rhs(A, B @ Rinv @ _T(B), Q, S)
            hh = np.diff(tp)[:, None, None]
            Sherm = 0.5 * (S[:-1] + S[1:]) + hh / 8.0 * (dS[:-1] - dS[1:])
        if proj is None:
            eg = _relnorm(S, Sf[0::2]).max()
            el = _relnorm(S2, S[:-1])
            ei = _relnorm(Sherm, Sf[1::2])
        else:
            # the table of P S P interpolates with the slopes of P S P
            Pc, dPc, Pm = Ph[0::2], dPh[0::2], Ph[1::2]
            Sp = Pc @ S @ Pc
            X = dPc @ S @ Pc
            dSp = X + _T(X) + Pc @ dS @ Pc
            Sherm = 0.5 * (Sp[:-1] + Sp[1:]) + hh / 8.0 * (dSp[:-1] - dSp[1:])
            eg = _relnorm(Sp, Pc @ Sf[0::2] @ Pc).max()
            el = _relnorm(Pc[:-1] @ S2 @ Pc[:-1], Sp[:-1])
            ei = _relnorm(Sherm, Pm @ Sf[1::2] @ Pm)
        est = max(eg / 20.0, ei.max() / 16.0)
        if est <= rtol:
            break
        with np.errstate(all="ignore"):
            pieces = np.where(
                ei > 16.0 * rtol,
                np.clip(np.ceil(1.2 * (ei / (16.0 * rtol)) ** 0.25), 2, 8), 1)
            if not np.isfinite(eg):  # coarse pass broke down: halve everywhere
                pieces = np.where(np.isfinite(el) & np.isfinite(ei),
                                  np.maximum(pieces, 2), 8)
            elif eg > 20.0 * rtol:
                pieces = np.where(el >= el.max() * 20.0 * rtol / eg,
                                  np.maximum(pieces, 2), pieces)
        tp, _ = _refine(tp, np.diff(tp) / pieces.astype(int))
    if est > rtol:
        warnings.warn(
            f"finite_horizon_lqr: error control stopped after {max_iter} "
            f"refinements with estimated relative error {est:.2g} > rtol = "
            f"{rtol:.2g}", RuntimeWarning, stacklevel=3)
    return half, Sf / d2, Bg, est, (Anode, Bnode)


def _check_escape(G, S, tp, n):
    """Finite escape: S passes through a pole inside an interval exactly when
    det(I + Γ_k S_{k+1}) changes sign (it is ≥ 1 for PSD Γ and S)."""
    with np.errstate(all="ignore"):
        det = np.linalg.det(np.eye(n) + G @ S[1:])
    esc = ~np.isfinite(det) | (det <= 0) | ~np.isfinite(S[:-1]).all(axis=(1, 2))
    if np.any(esc):
        k = np.nonzero(esc)[0].max()
        raise FloatingPointError(
            "the Riccati solution blows up (finite escape) in "
            f"[{tp[k]:g}, {tp[k + 1]:g}], near t = {0.5 * (tp[k] + tp[k + 1]):g}")


def _half_index(n):
    return np.triu_indices(n)


def _solve_ivp(ltv, Q, Rinv, Qf, tp, n, m, integrator, rtol, atol):
    iu = _half_index(n)
    nh = len(iu[0])

    def full(y):
        S = np.empty((n, n))
        S[iu] = y
        S.T[iu] = y
        return S

    def rhs(t, y):
        A, B = _sample(ltv, np.array([t]), n, m)
        G = B[0] @ Rinv @ B[0].T
        return _rhs(A[0], G, Q, full(y))[iu]

    # Jacobian of the half-vectorized right-hand side: δS ↦ -(Acl^T δS + δS Acl)
    basis = np.zeros((nh, n, n))
    basis[np.arange(nh), iu[0], iu[1]] = 1.0
    basis = basis + _T(basis) - basis * np.eye(n)

    def jac(t, y):
        A, B = _sample(ltv, np.array([t]), n, m)
        Acl = A[0] - B[0] @ Rinv @ B[0].T @ full(y)
        D = _T(Acl)[None] @ basis
        return -(D + _T(D))[:, iu[0], iu[1]].T

    kw = {"jac": jac} if integrator in ("Radau", "BDF", "LSODA") else {}
    sol = solve_ivp(rhs, (tp[-1], tp[0]), Qf[iu], method=integrator,
                    t_eval=tp[::-1], rtol=rtol, atol=atol, **kw)
    if sol.status != 0 or sol.y.shape[1] != len(tp):
        tfail = sol.t[-1] if len(sol.t) else tp[-1]
        raise FloatingPointError(
            f"Riccati integration failed near t = {tfail:g}: {sol.message}")
    Y = sol.y[:, ::-1].T
    S = np.empty((len(tp), n, n))
    S[:, iu[0], iu[1]] = Y
    S[:, iu[1], iu[0]] = Y
    return S


def _node_slopes(ltv, Q, Rinv, Bg, S, tp, n, m, AB=None):
    """dS/dt, B, dB/dt at the nodes (dB from a quartic through the interval's
    end points and Gauss points); ``AB``: A, B at the nodes if known."""
    A, B = _sample(ltv, tp, n, m) if AB is None else AB
    G = B @ Rinv @ _T(B)
    dS = _rhs(A, G, Q, S)
    N = len(tp) - 1
    if Bg is None:
        h = np.diff(tp)
        tg = (tp[:-1, None] + _C3[None, :] * h[:, None]).ravel()
        Bg = _sample(ltv, tg, n, m)[1].reshape(N, 3, n, m)
    c = np.concatenate([[0.0], _C3, [1.0]])
    V = np.vander(c, 5, increasing=True)
    # derivative of the interpolating quartic at 0 and at 1 (per unit step)
    d0 = np.linalg.solve(V.T, np.array([0, 1, 0, 0, 0.0]))
    d1 = np.linalg.solve(V.T, np.array([0, 1, 2, 3, 4.0]))
    pts = np.concatenate([B[:-1, None], Bg, B[1:, None]], axis=1)  # (N,5,n,m)
    h = np.diff(tp)[:, None, None]
    left = np.einsum("j,kjab->kab", d0, pts) / h     # at t_k from [t_k, t_k+1]
    right = np.einsum("j,kjab->kab", d1, pts) / h    # at t_k+1
    dB = np.empty_like(B)
    dB[:-1] = left
    dB[1:-1] = 0.5 * (dB[1:-1] + right[:-1])
    dB[-1] = right[-1]
    return dS, B, dB


# ----------------------------------------------------------------------
# reduced coordinates (constrained systems)
# ----------------------------------------------------------------------
def _projector_only(ltv, tp: NDArray, n: int, C: NDArray | None = None) -> NDArray:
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
    CT = _T(C)
    return _sym(np.eye(n) - CT @ np.linalg.solve(C @ CT, C))


def _check_invariance(ltv, t0: float, t1: float, n: int, m: int) -> float:
    """Relative residuals of ``C B = 0`` and ``(C A + Ċ) N = 0`` at 17 times;
    ValueError above ``_INVARIANCE_RTOL``.

    Ċ from ``ltv.taylor(t, 1)``; where that is not available (no ``taylor``,
    or a model that cannot be differentiated there) from the 4th-order
    central difference of ``ltv.constraint`` with step h = 1e-4 (t1 - t0)
    (truncation ~ (h ω)⁴/30 relative for a constraint turning at ω rad/s,
    round-off ~ 1e-16/h: far below the 1e-6 tolerance unless ω h > 0.05).
    """
    tc = np.linspace(t0, t1, 17)
    try:
        Ac, Bc, Cc = (np.asarray(c, dtype=float) for c in ltv.taylor(tc, 1))
        C, Cd, A, B = Cc[:, 0], Cc[:, 1], Ac[:, 0], Bc[:, 0]
    except (AttributeError, TypeError, ValueError):
        h = 1e-4 * (t1 - t0)
        tc = np.linspace(t0 + 2 * h, t1 - 2 * h, 17)
        Cs = [np.asarray(ltv.constraint(tc + j * h), dtype=float)
              for j in (-2, -1, 0, 1, 2)]
        C = Cs[2]
        Cd = (Cs[0] - 8.0 * Cs[1] + 8.0 * Cs[3] - Cs[4]) / (12.0 * h)
        A, B = _sample(ltv, tc, n, m)
    P = _projector_only(ltv, tc, n, C)
    _, rel = _invariance_residuals(C, Cd, A, B, P)
    rel_cb, rel_inv = rel["CB"].max(), rel["(CA+Cdot)N"].max()
    resid = float(max(rel_cb, rel_inv))
    if not resid <= _INVARIANCE_RTOL:
        which = "C B" if rel_cb >= rel_inv else "(C A + dC/dt) N"
        raise ValueError(
            "coordinates='reduced' needs an invariant constraint subspace "
            f"N(C(t)) (C B = 0 and (C A + dC/dt) N = 0); the relative residual "
            f"of {which} is {resid:.2e} > {_INVARIANCE_RTOL:g}. The reduced "
            "model s = N z does not describe this system; use "
            "coordinates='full'")
    return resid


def _projector(ltv, tp: NDArray, A: NDArray, n: int):
    """Orthogonal projector P = I - C⁺C onto N(C(t)) at the nodes and its
    slope.

    Under invariance (C B = 0, (C A + Ċ) N = 0) the slope needs no Ċ:
    for an orthogonal projector Ṗ = (I-P) Ṗ P + [(I-P) Ṗ P]ᵀ, and
    invariance of N(C) under ṡ = A s says (I-P) Ṗ P = (I-P) A P, so
    ``Ṗ = (I-P) A P + P Aᵀ (I-P)``.
    """
    P = _projector_only(ltv, tp, n)
    eye = np.eye(n)
    X = (eye - P) @ A @ P
    return P, X + _T(X)


def _reduce(ltv, tp, S, dS, K, dK, A, n):
    """Tables of the reduced-coordinate LQR on s from the full-coordinate one.

    With s = N z (N orthonormal, N Nᵀ = P) the reduced solution is
    S_z = Nᵀ S N and K_z = K N exactly when N(C) is invariant (module
    docstring), so S_s = N S_z Nᵀ = P S P and K_s = K_z Nᵀ = K P, with slopes
    from Ṗ. No basis transport is needed.
    """
    P, dP = _projector(ltv, tp, A, n)
    Ss = _sym(P @ S @ P)
    dPSP = dP @ S @ P
    dSs = _sym(dPSP + _T(dPSP) + P @ dS @ P)
    Ks = K @ P
    dKs = dK @ P + K @ dP
    return Ss, dSs, Ks, dKs


# ----------------------------------------------------------------------
# result
# ----------------------------------------------------------------------
class FiniteHorizonLQR:
    """Gain table of a finite-horizon time-varying LQR.

    Created by :func:`finite_horizon_lqr` or :meth:`load`; not meant to be
    modified after construction.

    Parameters
    ----------
    timepts : array_like (N,)
        Strictly increasing grid.
    S, dS : array_like (N, n, n)
        Riccati solution and its time derivative at the nodes.
    K, dK : array_like (N, m, n)
        Gain and its time derivative at the nodes.
    Q, R, Qf : array_like
        Weights (recorded).
    state_labels, input_labels : list of str, optional
        Names of s and u (default ``s[i]``, ``u[i]``).
    params : dict, optional
        Plant parameters, JSON-compatible.
    method : str, optional
        How the table was computed (recorded).
    extrapolate : {"error", "hold"}, optional
        Policy outside ``[timepts[0], timepts[-1]]``.
    interpolation : str, optional
        Only ``"cubic_hermite"``.
    plant, reference : object, optional
        Used by :meth:`controller` (not saved).
    info : dict, optional
        Diagnostics (``internal_nodes``, ``error_estimate``, and for
        ``coordinates="reduced"`` ``constraint_rows``,
        ``invariance_residual``).
    coordinates : {"full", "reduced"}, optional
        Coordinates the LQR problem was posed in (recorded; the table always
        acts on the full error s, see :func:`finite_horizon_lqr`).

    Attributes
    ----------
    timepts : ndarray (N,)
        Grid on which S and K are stored.
    S_table, dS_table : ndarray (N, n, n)
        Riccati solution and its time derivative on the grid.
    K_table, dK_table : ndarray (N, m, n)
        Gain and its time derivative on the grid.
    Q, R, Qf : ndarray
        Weights.
    state_labels, input_labels : list of str
    params : dict
        The plant's parameters (JSON-compatible), empty for a generic LTV.
    method : str
    extrapolate : {"error", "hold"}
        Policy for times outside ``[timepts[0], timepts[-1]]``: raise a
        ``ValueError`` (default) or hold the end values.
    interpolation : str
        ``"cubic_hermite"``.
    coordinates : {"full", "reduced"}
        ``"reduced"``: the gains were computed on z with ``s = N(t) z``;
        ``K(t)`` and ``S(t)`` vanish on the constrained directions
        (``S Cᵀ = 0``, ``K Cᵀ = 0``).
    plant, reference : object or None
        Kept from the LTV system (not saved).
    info : dict
        Diagnostics of the solver (not saved).
    """

    def __init__(self, timepts, S, dS, K, dK, Q, R, Qf, *, state_labels=None,
                 input_labels=None, params=None, method="magnus",
                 extrapolate="error", interpolation=_INTERP, plant=None,
                 reference=None, info=None, coordinates="full"):
        self.timepts = np.asarray(timepts, dtype=float)
        self.S_table = np.asarray(S, dtype=float)
        self.dS_table = np.asarray(dS, dtype=float)
        self.K_table = np.asarray(K, dtype=float)
        self.dK_table = np.asarray(dK, dtype=float)
        self.Q, self.R, self.Qf = (np.asarray(M, dtype=float) for M in (Q, R, Qf))
        N, n = len(self.timepts), self.S_table.shape[-1]
        m = self.K_table.shape[1]
        if (self.S_table.shape != (N, n, n) or self.dS_table.shape != (N, n, n)
                or self.K_table.shape != (N, m, n)
                or self.dK_table.shape != (N, m, n)):
            raise ValueError("inconsistent table shapes")
        if interpolation != _INTERP:
            raise ValueError(f"unknown interpolation {interpolation!r}")
        if extrapolate not in _EXTRAPOLATE:
            raise ValueError(
                f"extrapolate must be one of {_EXTRAPOLATE}, got {extrapolate!r}")
        if not (isinstance(coordinates, str) and coordinates in _COORDINATES):
            raise ValueError(
                f"coordinates must be one of {_COORDINATES}, got {coordinates!r}")
        self.coordinates = coordinates
        self.state_labels = list(state_labels) if state_labels is not None else \
            [f"s[{i}]" for i in range(n)]
        self.input_labels = list(input_labels) if input_labels is not None else \
            [f"u[{i}]" for i in range(m)]
        self.params = dict(params or {})
        self.method = method
        self.extrapolate = extrapolate
        self.interpolation = interpolation
        self.plant = plant
        self.reference = reference
        self.info = dict(info or {})
        tp = self.timepts
        self._Ssp = CubicHermiteSpline(tp, self.S_table.reshape(N, -1),
                                       self.dS_table.reshape(N, -1), axis=0)
        self._Ksp = CubicHermiteSpline(tp, self.K_table.reshape(N, -1),
                                       self.dK_table.reshape(N, -1), axis=0)

    # ------------------------------------------------------------------
    @property
    def nstates(self) -> int:
        return self.S_table.shape[-1]

    @property
    def ninputs(self) -> int:
        return self.K_table.shape[1]

    @property
    def t_span(self) -> tuple[float, float]:
        return float(self.timepts[0]), float(self.timepts[-1])

    def _t(self, t):
        t = np.asarray(t, dtype=float)
        if t.ndim > 1:
            raise ValueError(f"t must be a scalar or a 1-D array, got {t.shape}")
        if not np.all(np.isfinite(t)):
            raise ValueError("t must be finite")
        t0, t1 = self.t_span
        if self.extrapolate == "hold":
            return np.clip(t, t0, t1)
        tol = 1e-12 * max(1.0, abs(t0), abs(t1))
        if np.any(t < t0 - tol) or np.any(t > t1 + tol):
            raise ValueError(
                f"t = {np.min(t):g}..{np.max(t):g} outside the LQR horizon "
                f"[{t0:g}, {t1:g}] (extrapolate='error'; use "
                "extrapolate='hold' to hold the end gains)")
        return np.clip(t, t0, t1)

    def S(self, t: ArrayLike) -> NDArray:
        """Riccati solution ``S(t)``, interpolated from the table.

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Time(s) in the horizon (see ``extrapolate`` beyond it).

        Returns
        -------
        ndarray, shape (n, n) or (N, n, n)
            Symmetric positive semidefinite.
        """
        t = self._t(t)
        n = self.nstates
        return _sym(self._Ssp(t).reshape(t.shape + (n, n)))

    def K(self, t: ArrayLike) -> NDArray:
        """Gain ``K(t) = -R⁻¹ B(t)ᵀ S(t)``, interpolated from the table.

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Time(s) in the horizon (see ``extrapolate`` beyond it).

        Returns
        -------
        ndarray, shape (m, n) or (N, m, n)
        """
        t = self._t(t)
        return self._Ksp(t).reshape(t.shape + (self.ninputs, self.nstates))

    def cost_to_go(self, t: ArrayLike, s: ArrayLike) -> NDArray:
        """Cost to go ``sᵀ S(t) s`` from error state ``s`` at time ``t``.

        Parameters
        ----------
        t : float or array_like, shape (N,)
        s : array_like, shape (n,) or (N, n)
            Error state(s), one per time.

        Returns
        -------
        float or ndarray, shape (N,)
        """
        s = np.asarray(s, dtype=float)
        S = self.S(t)
        if s.shape != S.shape[:-1]:
            raise ValueError(f"s must have shape {S.shape[:-1]}, got {s.shape}")
        return np.einsum("...i,...ij,...j->...", s, S, s)

    # ------------------------------------------------------------------
    def __repr__(self) -> str:
        t0, t1 = self.t_span
        return (f"FiniteHorizonLQR(nstates={self.nstates}, ninputs={self.ninputs}"
                f", t_span=({t0:g}, {t1:g}), nodes={len(self.timepts)}, "
                f"method={self.method!r})")

    def __str__(self) -> str:
        t0, t1 = self.t_span
        ev = np.linalg.eigvalsh(self.S_table)
        kn = np.linalg.norm(self.K_table, 2, axis=(1, 2))
        lines = [
            f"FiniteHorizonLQR: {self.nstates} states, {self.ninputs} inputs, "
            f"horizon [{t0:g}, {t1:g}]",
            f"  method {self.method}, {len(self.timepts)} nodes, "
            f"interpolation {self.interpolation}, extrapolate {self.extrapolate!r}"
            f", coordinates {self.coordinates}",
            f"  eig S in [{ev.min():.4g}, {ev.max():.4g}], "
            f"|K(t)|_2 in [{kn.min():.4g}, {kn.max():.4g}]",
            f"  states {', '.join(self.state_labels)}",
            f"  inputs {', '.join(self.input_labels)}",
        ]
        if self.params:
            lines.append(f"  plant parameters {', '.join(sorted(self.params))}")
        return "\n".join(lines)

    # ------------------------------------------------------------------
    def _record(self) -> dict[str, Any]:
        return {
            "format": _FORMAT, "interpolation": self.interpolation,
            "extrapolate": self.extrapolate, "method": self.method,
            "state_labels": self.state_labels, "input_labels": self.input_labels,
            "params": self.params, "coordinates": self.coordinates,
        }

    _ARRAYS = ("timepts", "S_table", "dS_table", "K_table", "dK_table",
               "Q", "R", "Qf")

    def save(self, path) -> None:
        """Write the table to ``path``: ``.json`` → JSON, otherwise ``.npz``.

        The file records the time grid, S, K and their slopes at the nodes, the
        weights, the interpolation rule, the state and input names and the
        plant's parameters. ``.npz`` files need no pickle; JSON stores floats
        in round-trip ``repr`` form, so both reproduce ``K(t)`` bit for bit.

        Parameters
        ----------
        path : str or os.PathLike
            File name; ``.json`` selects JSON, anything else ``.npz``.
        """
        path = str(path)
        meta = self._record()
        if path.endswith(".json"):
            doc = dict(meta)
            for k in self._ARRAYS:
                doc[k] = getattr(self, k).tolist()
            with open(path, "w", encoding="utf-8") as f:
                json.dump(doc, f, allow_nan=False)
            return
        np.savez(path, meta=np.array(json.dumps(meta)),
                 **{k: getattr(self, k) for k in self._ARRAYS})

    @classmethod
    def load(cls, path) -> FiniteHorizonLQR:
        """Read a table written by :meth:`save` (``.npz`` or ``.json``).

        Parameters
        ----------
        path : str or os.PathLike
            File written by :meth:`save`.

        Returns
        -------
        FiniteHorizonLQR
            The table (without the LTV model; gains need none).
        """
        path = str(path)
        if path.endswith(".json"):
            with open(path, encoding="utf-8") as f:
                doc = json.load(f)
            meta = doc
            arrays = {k: np.array(doc[k], dtype=float) for k in cls._ARRAYS}
        else:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                arrays = {k: z[k] for k in cls._ARRAYS}
        if meta.get("format") != _FORMAT:
            raise ValueError(f"{path} is not a {_FORMAT} file")
        n = arrays["Q"].shape[0]
        m = arrays["R"].shape[0]
        N = len(arrays["timepts"])
        for k, shape in (("S_table", (N, n, n)), ("dS_table", (N, n, n)),
                         ("K_table", (N, m, n)), ("dK_table", (N, m, n))):
            arrays[k] = arrays[k].reshape(shape)
        return cls(arrays["timepts"], arrays["S_table"], arrays["dS_table"],
                   arrays["K_table"], arrays["dK_table"], arrays["Q"],
                   arrays["R"], arrays["Qf"], state_labels=meta["state_labels"],
                   input_labels=meta["input_labels"], params=meta["params"],
                   method=meta["method"], extrapolate=meta["extrapolate"],
                   interpolation=meta["interpolation"],
                   coordinates=meta.get("coordinates", "full"))

    # ------------------------------------------------------------------
    def controller(self, plant=None, reference=None, *, name: str | None = None):
        """Tracking law ``u = u_d(t) + K(t) e(x, x_d(t))`` as an I/O system.

        Parameters
        ----------
        plant, reference : optional
            Default: the ones of the linearized system the gains were computed
            for. ``plant`` needs ``space.error(x, x_d)``, ``state_labels`` and
            ``input_labels``; ``reference`` needs ``state(t)`` and ``input(t)``.
        name : str, optional

        Returns
        -------
        control.NonlinearIOSystem
            No states; inputs named as the plant's states, outputs as its
            inputs. Gains beyond the horizon follow ``self.extrapolate``.
        """
        import control

        plant = self.plant if plant is None else plant
        reference = self.reference if reference is None else reference
        if plant is None or reference is None:
            raise ValueError(
                "controller() needs a plant and a reference (the LTV system "
                "was not a linearization; pass plant= and reference=)")
        if len(plant.input_labels) != self.ninputs:
            raise ValueError(
                f"plant has {len(plant.input_labels)} inputs, the gains "
                f"{self.ninputs}")
        space = plant.space
        lqr = self

        def outfcn(t, x, u, params):
            xd = np.asarray(reference.state(t), dtype=float)
            ud = np.asarray(reference.input(t), dtype=float)
            s = np.asarray(space.error(np.asarray(u, dtype=float), xd))
            return ud + lqr.K(t) @ s

        return control.nlsys(
            None, outfcn, inputs=list(plant.state_labels),
            outputs=list(plant.input_labels),
            name=name or "tvlqr", dt=0)


# ----------------------------------------------------------------------
def finite_horizon_lqr(
    ltv, Q: ArrayLike, R: ArrayLike, Qf: ArrayLike,
    timepts: ArrayLike | None = None, *, method: str = "magnus",
    rtol: float = 1e-9, integrator: str = "Radau", atol: float | None = None,
    extrapolate: str = "error", allow_indefinite: bool = False,
    coordinates: str = "full",
) -> FiniteHorizonLQR:
    """Finite-horizon LQR for ``ṡ = A(t) s + B(t) u`` on ``ltv.t_span``.

    Minimises ``s(T)ᵀ Qf s(T) + ∫ sᵀ Q s + uᵀ R u dt`` by solving
    ``-Ṡ = Q + AᵀS + SA - S B R⁻¹ Bᵀ S``, ``S(T) = Qf``; ``K = -R⁻¹ Bᵀ S``.

    Parameters
    ----------
    ltv : LTVSystem or compatible
        Needs ``A(t)``, ``B(t)`` (vectorized over a 1-D array of times),
        ``t_span`` (finite unless ``timepts`` is given), ``nstates``,
        ``ninputs``; labels, ``plant`` and ``reference`` are used if present.
    Q : array_like (n, n)
        State weight, symmetric positive semidefinite.
    R : array_like (m, m)
        Input weight, symmetric positive definite.
    Qf : array_like (n, n)
        Terminal weight, symmetric positive semidefinite.
    timepts : array_like, optional
        Grid of the stored table, strictly increasing, inside ``ltv.t_span``;
        the horizon is ``[timepts[0], timepts[-1]]``. Default: an adaptive
        grid (graded towards T, refined until the error estimate meets
        ``rtol``, see the module docstring). With ``method="magnus"`` the
        values at user nodes do not depend on the user grid: intervals are
        subdivided internally; the accuracy *between* user nodes is that of
        cubic Hermite interpolation on the user grid.
    method : {"magnus", "solve_ivp"}
        Modified-Magnus Riccati maps (default, see the module docstring) or
        :func:`scipy.integrate.solve_ivp` on the half-vectorized S.
    rtol : float
        Target relative accuracy of S, between the nodes included (default
        1e-9); for ``"solve_ivp"`` it is the integrator's ``rtol``. The
        estimate reached is in ``result.info["error_estimate"]``.
    integrator : str
        ``solve_ivp`` method for ``method="solve_ivp"`` (``"Radau"`` with an
        analytic Jacobian, ``"BDF"``, ``"LSODA"``, ``"RK45"``, ``"DOP853"``...).
    atol : float, optional
        ``solve_ivp`` absolute tolerance (default ``rtol * 1e-3 * max|Qf, Q|``).
    extrapolate : {"error", "hold"}
        Gains for times outside the horizon: raise (default) or hold the end
        values.
    allow_indefinite : bool
        Accept indefinite Q, Qf (no PSD checks); the Riccati solution may then
        escape to infinity, which raises ``FloatingPointError``.
    coordinates : {"full", "reduced"}
        For models with constraint rows ``C(t) s = 0`` (S² components):
        ``"full"`` (default, the paper's choice) poses the LQR on all n
        coordinates of s; ``"reduced"`` poses it on ``z`` with ``s = N(t) z``
        (N an orthonormal basis of N(C(t))), with weights ``Nᵀ Q N`` and
        ``Nᵀ Qf N``. The table still acts on the full s: ``K_s = K_z Nᵀ``,
        ``S_s = N S_z Nᵀ`` (so ``S_s Cᵀ = 0``, ``K_s Cᵀ = 0``; ``S_z = Nᵀ S_s N``
        and ``K_z = K_s N`` for any orthonormal N; with ``method="magnus"``
        ``rtol`` then refers to this N(C) block). It needs an invariant
        N(C) (``C B = 0``, ``(C A + Ċ) N = 0``, checked at 17 times with Ċ
        from ``ltv.taylor`` or differences of ``ltv.constraint``) and
        linearly independent constraint rows; the two choices then agree
        on N(C) and differ only in the response to error components along
        ``Cᵀ`` (module docstring, "Constrained systems").
        Without constraint rows (also for the output of
        :func:`~ltvgeo.controllability.reduced_ltv`) N = I and ``"reduced"``
        returns the full-coordinate table.

    Returns
    -------
    FiniteHorizonLQR

    Warns
    -----
    RuntimeWarning
        The error control did not reach ``rtol`` within its refinement budget.

    Raises
    ------
    ValueError
        Bad weights (shape, symmetry, definiteness, NaN), bad grid or horizon,
        unknown method or coordinates, S not positive semidefinite on the
        grid; for ``coordinates="reduced"``: a constraint subspace that is not
        invariant (relative residual > 1e-6) or dependent constraint rows.
    FloatingPointError
        The Riccati solution blows up (the message names the time).

    Examples
    --------
    >>> import numpy as np
    >>> from ltvgeo.ltv import ltvsys
    >>> sys = ltvsys(np.array([[0.0, 1.0], [0.0, 0.0]]),
    ...              np.array([[0.0], [1.0]]), t_span=(0.0, 20.0))
    >>> lqr = finite_horizon_lqr(sys, np.eye(2), np.eye(1), np.zeros((2, 2)))
    >>> np.round(lqr.K(0.0), 6)        # the infinite-horizon gain [-1, -√3]
    array([[-1.      , -1.732051]])

    With an invariant constraint ``s₃ = 0``, the reduced-coordinate table
    vanishes on the constrained direction:

    >>> con = ltvsys(np.diag([1.0, 0.0], 1), [[0.0], [1.0], [0.0]],
    ...              [[0.0, 0.0, 1.0]], t_span=(0.0, 20.0))
    >>> red = finite_horizon_lqr(con, np.ones((3, 3)) + np.eye(3), np.eye(1),
    ...                          np.eye(3), coordinates="reduced")
    >>> red.coordinates, np.round(red.S(0.0)[:, 2], 12)
    ('reduced', array([0., 0., 0.]))
    """
    if method not in ("magnus", "solve_ivp"):
        raise ValueError(f"method must be 'magnus' or 'solve_ivp', got {method!r}")
    if extrapolate not in _EXTRAPOLATE:
        raise ValueError(
            f"extrapolate must be one of {_EXTRAPOLATE}, got {extrapolate!r}")
    if not (isinstance(coordinates, str) and coordinates in _COORDINATES):
        raise ValueError(
            f"coordinates must be 'full' or 'reduced', got {coordinates!r}")
    if not (isinstance(rtol, (int, float)) and 0 < rtol < 1):
        raise ValueError(f"rtol must be a float in (0, 1), got {rtol!r}")
    n, m = int(ltv.nstates), int(ltv.ninputs)
    Q = _weight(Q, "Q", n, definite=False, allow_indefinite=allow_indefinite)
    Qf = _weight(Qf, "Qf", n, definite=False, allow_indefinite=allow_indefinite)
    R = _weight(R, "R", m, definite=True, allow_indefinite=False)
    Rinv = _sym(np.linalg.inv(R))
    t_span = tuple(float(v) for v in ltv.t_span)
    if timepts is None:
        t0, t1 = t_span
        if not (np.isfinite(t0) and np.isfinite(t1)):
            raise ValueError(
                f"ltv.t_span = {t_span} is unbounded: give timepts or a finite "
                "t_span")
        if not t1 > t0:
            raise ValueError(f"horizon must have positive length, got {t_span}")
        tp = None
    else:
        tp = _check_grid(timepts, t_span)
        t0, t1 = float(tp[0]), float(tp[-1])

    Bg = AB = None
    # reduced coordinates: error control on the N(C) block P S P
    proj = None
    resid = 0.0
    if coordinates == "reduced" and int(getattr(ltv, "nconstraint", 0)):
        resid = _check_invariance(ltv, t0, t1, n, m)

        def proj(t, A):
            return _projector(ltv, t, A, n)
    if method == "magnus":
        grid = _default_grid(ltv, Q, Rinv, Qf, t0, t1, n, m, rtol)
        d = _balance(ltv, Q, Rinv, Qf, t0, t1, n, m)
        if tp is None:
            fine, Sall, Bg, est, AB = _solve_magnus(ltv, Q, Rinv, Qf, grid, n,
                                                    m, rtol, d, proj=proj)
            tp, S = fine, Sall
        else:
            # internal grid: the user nodes plus the default grid's nodes that
            # are not within a quarter of a default step of a user node
            hg = np.diff(grid)
            near = np.searchsorted(tp, grid).clip(1, len(tp) - 1)
            gap = np.minimum(np.abs(grid - tp[near - 1]), np.abs(tp[near] - grid))
            hloc = np.concatenate([hg[:1], np.minimum(hg[1:], hg[:-1]), hg[-1:]])
            keep = (gap > 0.25 * hloc) & (grid > tp[0]) & (grid < tp[-1])
            fine = np.union1d(tp, grid[keep])
            fine, Sall, _, est, ABf = _solve_magnus(ltv, Q, Rinv, Qf, fine, n,
                                                    m, rtol, d, proj=proj)
            idx = np.searchsorted(fine, tp)
            S = Sall[idx]
            AB = (ABf[0][idx], ABf[1][idx])
    else:
        if tp is None:
            tp = _default_grid(ltv, Q, Rinv, Qf, t0, t1, n, m, rtol)
        if atol is None:
            atol = rtol * 1e-3 * max(np.abs(Qf).max(), np.abs(Q).max(), 1e-300)
        Sall = S = _solve_ivp(ltv, Q, Rinv, Qf, tp, n, m, integrator, rtol, atol)
        est = None
        fine = tp

    # blow-up / definiteness checks on the computed grid
    scale = max(np.abs(Qf).max(), np.abs(Q).max() * (t1 - t0), 1e-300)
    nrm = np.abs(Sall).max(axis=(1, 2))
    bad = ~np.isfinite(nrm) | (nrm > 1e12 * scale)
    if np.any(bad):
        k = np.nonzero(bad)[0].max()
        raise FloatingPointError(
            f"the Riccati solution blows up (finite escape) near t = "
            f"{fine[min(k + 1, len(fine) - 1)]:g}: |S| > 1e12 x the weights")
    if not allow_indefinite and not _psd_fast(S, scale):
        lam = np.linalg.eigvalsh(S)
        tol = 1e-8 * np.maximum(np.abs(lam).max(axis=1), scale * 1e-12)
        neg = lam.min(axis=1) < -tol
        if np.any(neg):
            k = np.nonzero(neg)[0].max()
            raise ValueError(
                f"S(t) is not positive semidefinite at t = {tp[k]:g} "
                f"(eigenvalue {lam[k].min():.3g}); the LTV data are inconsistent")

    dS, B, dB = _node_slopes(ltv, Q, Rinv, Bg, S, tp, n, m, AB)
    K = -Rinv @ _T(B) @ S
    dK = -Rinv @ (_T(dB) @ S + _T(B) @ dS)
    info = {"internal_nodes": len(fine), "error_estimate": est,
            "coordinates": coordinates}
    plant = getattr(ltv, "plant", None)
    params = _json_params(getattr(plant, "params", None)) if plant is not None \
        else {}

    def table(S, dS, K, dK, coords):
        return FiniteHorizonLQR(
            tp, S, dS, K, dK, Q, R, Qf,
            state_labels=getattr(ltv, "state_labels", None),
            input_labels=getattr(ltv, "input_labels", None), params=params,
            method=method if method == "magnus" else f"solve_ivp/{integrator}",
            extrapolate=extrapolate, plant=plant,
            reference=getattr(ltv, "reference", None), info=info,
            coordinates=coords)

    if coordinates == "reduced":
        info["constraint_rows"] = int(getattr(ltv, "nconstraint", 0))
        info["invariance_residual"] = resid
        if proj is not None:
            A = AB[0] if AB is not None else _sample(ltv, tp, n, m)[0]
            S, dS, K, dK = _reduce(ltv, tp, S, dS, K, dK, A, n)
            if len(fine) > len(tp):  # the internal solution, projected
                Pf = _projector_only(ltv, fine, n)
                Sall = Pf @ Sall @ Pf
    lqr = table(S, dS, K, dK, coordinates)
    if len(fine) > len(tp):
        _check_user_grid(lqr, fine, Sall, rtol)
    return lqr


def _psd_fast(S: NDArray, scale: float) -> bool:
    """True when every S_k + 1e-8 ‖S_k‖_F I has a Cholesky factor (then
    λ_min(S_k) ≥ -1e-8 ‖S_k‖_F); a cheap pre-test of the eigenvalue check."""
    n = S.shape[-1]
    shift = 1e-8 * np.maximum(np.linalg.norm(S, axis=(1, 2)), scale * 1e-12)
    try:
        np.linalg.cholesky(S + shift[:, None, None] * np.eye(n))
    except np.linalg.LinAlgError:
        return False
    return True


def _check_user_grid(lqr, fine, Sall, rtol):
    """Warn when a user grid is too coarse to interpolate S between its nodes.

    The values at the user's nodes are exact (intervals are subdivided
    internally), but the table interpolates between them; near the stiff end
    of the horizon a coarse grid cannot follow S(t). The internal nodes give
    the interpolation error for free.
    """
    err = np.abs(lqr.S(fine) - Sall).max(axis=(1, 2))
    scale = np.abs(Sall).max()
    k = int(np.argmax(err))
    if err[k] > max(1e3 * rtol, 1e-6) * scale:
        warnings.warn(
            f"timepts is too coarse for the gain table: interpolating S between "
            f"the given nodes is off by {err[k] / scale:.2e} (relative) at t = "
            f"{fine[k]:g}; refine timepts there or pass timepts=None (adaptive "
            f"grid)", RuntimeWarning, stacklevel=3)


def _json_params(params) -> dict:
    out = {}
    for k, v in dict(params or {}).items():
        if isinstance(v, np.ndarray):
            v = v.tolist()
        elif isinstance(v, np.generic):
            v = v.item()
        try:
            json.dumps(v, allow_nan=False)
        except (TypeError, ValueError):
            v = repr(v)
        out[str(k)] = v
    return out


def create_tvlqr_iosystem(plant, lqr: FiniteHorizonLQR, reference=None, *,
                          name: str | None = None):
    """Tracking controller and closed loop, like ``control.create_statefbk_iosystem``.

    Parameters
    ----------
    plant : ManifoldSystem or compatible ``control.NonlinearIOSystem``
        Outputs its full state (named as its states).
    lqr : FiniteHorizonLQR
    reference : optional
        Default ``lqr.reference``.
    name : str, optional
        Name of the closed-loop system.

    Returns
    -------
    ctrl : control.NonlinearIOSystem
        ``lqr.controller(plant, reference)``.
    clsys : control.InterconnectedSystem
        Plant and controller; inputs ``d[i]``, an additive input disturbance
        (plant input = controller output + d; zero for nominal tracking);
        outputs the plant's outputs followed by the controller's u (named
        ``u_cmd[i]``... see ``clsys.output_labels``).
    """
    import control

    ctrl = lqr.controller(plant, reference)
    ulab = list(plant.input_labels)
    clsys = control.interconnect(
        [plant, ctrl],
        connections=[[f"{plant.name}.{u}", f"{ctrl.name}.{u}"] for u in ulab]
        + [[f"{ctrl.name}.{x}", f"{plant.name}.{x}"]
           for x in plant.state_labels],
        inplist=[f"{plant.name}.{u}" for u in ulab],
        inputs=[f"d[{i}]" for i in range(len(ulab))],
        outlist=[f"{plant.name}.{y}" for y in plant.output_labels]
        + [f"{ctrl.name}.{u}" for u in ulab],
        outputs=list(plant.output_labels) + [f"u_cmd[{i}]"
                                             for i in range(len(ulab))],
        name=name or f"{plant.name}_tvlqr")
    return ctrl, clsys
