"""Riccati differential equation of the finite-horizon LQR, solved backwards.

The equation (design.md §3) is

    -dS/dt = Q + Aᵀ S + S A - S G S,   G = B R⁻¹ Bᵀ,   S(T) = Qf.

Magnus maps
-----------
With the costate ``λ = S x`` the pair ``(x, λ)`` obeys the linear
Hamiltonian system ``d/dt (x, λ) = H(t) (x, λ)``,
``H = [[A, -G], [-Q, -Aᵀ]]``. On each grid interval the transition matrix
Φ of ``H`` is approximated by a sixth-order *modified* Magnus step (three
Gauss points; the frozen midpoint Hamiltonian ``H_m`` is exponentiated
exactly and only the variation about it is Magnus-expanded — Iserles'
interaction picture with the 6th-order Gauss-point formula of Blanes, Casas
& Ros — so the stiff part is treated exactly). The picture is centred at
the midpoint, ``Φ = e^(h H_m/2) e^Ω e^(h H_m/2)``: the Gauss points sit at
``±a h`` about it (``a = √15/10``), so one exponential ``e^(a h H_m)`` and
its symplectic inverse give both conjugations, and ``e^(h H_m/2)`` shares
its powers of ``h H_m``. Φ is symplectic, so its inverse is ``Jᵀ Φᵀ J``
(no solve). Φ becomes the interval's Riccati map in two-point-boundary form

    S_k = W_k + E_kᵀ S_{k+1} (I + Γ_k S_{k+1})⁻¹ E_k,

``E = Φ₂₂⁻ᵀ``, ``Γ = -Φ₁₂ Φ₂₂⁻¹``, ``W = -Φ₂₂⁻¹ Φ₂₁`` (Γ, W the interval's
control and observation Gramians, symmetric positive semidefinite): the
Davison–Maki step re-initialised on each interval, in a form whose matrices
stay bounded. Maps compose associatively, so all ``S_k`` follow from a
vectorized odd–even reduction (about 2 N compositions, depth 2 log₂ N).
The scheme is exact for constant coefficients and unaffected by stiffness.
The Hamiltonian is balanced by a power of two
``d = (‖G‖/‖Q‖)^(1/4)`` (the problem with ``G/d², d² Q, d² Qf`` has the
solution ``d² S``), which keeps the Magnus commutators small.

Grid and error control
----------------------
The first grid is graded towards T, where S leaves Qf on the fast time
scale ``1/‖G Qf‖``, with interior steps tied to the time scales of A and of
the closed loop, and ``h max|Re λ(H)|`` bounded (conditioning of the
interval maps). The solver then runs a Richardson test: the backward pass
on the grid with all midpoints added (fine) against the pass on the grid
itself (coarse, whose Gauss-point Hamiltonians are interpolated from the
fine ones), giving the global error, the local errors (step doubling) and
the quintic-Hermite midpoint error; intervals are split until the estimates
meet ``rtol``, and the fine solution is returned.

Model samples
-------------
The model is sampled in one place, :func:`sample_model`, once per Gauss
point of the fine grid: the samples of intervals that a refinement keeps
are reused, the coarse pass interpolates, and A, B and dB/dt at the nodes
come from the degree-5 interpolant through the Gauss points of the two
adjacent intervals (one-sided, with an exact sample, at t0 and T). A
tabulated model plugs in at :func:`sample_model`.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from ._expm import expm_multi, expm_near_identity
from .hermite import quintic_hermite

__all__: list[str] = []

#: Gauss–Legendre nodes on [0, 1] (3 points) of the 6th-order Magnus step.
GAUSS = np.array([0.5 - math.sqrt(15.0) / 10.0, 0.5, 0.5 + math.sqrt(15.0) / 10.0])
#: bytes of one 2n x 2n matrix batch in the Magnus kernels: batches that
#: fit the L2 cache run the memory-bound parts 2-4x faster than large ones
CHUNK_BYTES = 2 ** 18


def T(M: NDArray) -> NDArray:
    """Transpose of the last two axes."""
    return np.swapaxes(M, -1, -2)


def sym(M: NDArray) -> NDArray:
    """Symmetric part of the last two axes."""
    return 0.5 * (M + T(M))


# ----------------------------------------------------------------------
# the model
# ----------------------------------------------------------------------
def sample_model(ltv, t: NDArray, n: int, m: int) -> tuple[NDArray, NDArray]:
    """A(t), B(t) of ``ltv`` at a 1-D array of times: the one place the
    Riccati solvers evaluate the model (shapes and finiteness checked)."""
    sample = getattr(ltv, "sample", None)
    if callable(sample):  # A and B from one evaluation of the model
        A, B = (np.asarray(M, dtype=float) for M in sample(t)[:2])
    else:
        A = np.asarray(ltv.A(t), dtype=float)
        B = np.asarray(ltv.B(t), dtype=float)
    if A.shape != (len(t), n, n) or B.shape != (len(t), n, m):
        raise ValueError(
            f"ltv.A/ltv.B must return ({len(t)}, {n}, {n}) and "
            f"({len(t)}, {n}, {m}) for a 1-D array of times, got {A.shape} "
            f"and {B.shape}")
    ok = np.isfinite(A).all(axis=(1, 2)) & np.isfinite(B).all(axis=(1, 2))
    if not ok.all():
        raise ValueError(f"ltv.A or ltv.B is not finite at t = {t[~ok][0]:g}")
    return A, B


class Model:
    """An LTV model with the count of its samples (``samples``)."""

    def __init__(self, ltv, n: int, m: int):
        self.ltv, self.n, self.m = ltv, n, m
        self.samples = 0

    def sample(self, t: NDArray) -> tuple[NDArray, NDArray]:
        """A, B at the times ``t`` (counted)."""
        t = np.asarray(t, dtype=float)
        self.samples += len(t)
        return sample_model(self.ltv, t, self.n, self.m)


@dataclass(frozen=True)
class Weights:
    """Q, R⁻¹, Qf of the problem."""

    Q: NDArray
    Rinv: NDArray
    Qf: NDArray

    def balanced(self, d: float) -> Weights:
        """The weights of the problem with solution d² S (d a power of 2)."""
        d2 = d * d
        return Weights(self.Q * d2, self.Rinv / d2, self.Qf * d2)

    def G(self, B: NDArray) -> NDArray:
        """B R⁻¹ Bᵀ."""
        return B @ self.Rinv @ T(B)

    def dG(self, B: NDArray, dB: NDArray) -> NDArray:
        """d/dt (B R⁻¹ Bᵀ) from dB/dt."""
        X = dB @ self.Rinv @ T(B)
        return X + T(X)


def rhs(A: NDArray, G: NDArray, Q: NDArray, S: NDArray) -> NDArray:
    """dS/dt = -(Q + AᵀS + SA - SGS)."""
    AtS = T(A) @ S
    return -(Q + AtS + T(AtS) - S @ G @ S)


# ----------------------------------------------------------------------
# Magnus step and interval maps
# ----------------------------------------------------------------------
def hamiltonian(A: NDArray, G: NDArray, Q) -> NDArray:
    """H = [[A, -G], [-Q, -Aᵀ]] (vectorized over leading axes)."""
    n = A.shape[-1]
    H = np.empty(A.shape[:-2] + (2 * n, 2 * n))
    H[..., :n, :n] = A
    H[..., :n, n:] = -G
    H[..., n:, :n] = -Q
    H[..., n:, n:] = -T(A)
    return H


def sinv(X: NDArray) -> NDArray:
    """Inverse of a symplectic matrix, Jᵀ Xᵀ J (exact up to round-off)."""
    n = X.shape[-1] // 2
    out = np.empty_like(X)
    out[..., :n, :n] = T(X[..., n:, n:])
    out[..., :n, n:] = -T(X[..., :n, n:])
    out[..., n:, :n] = -T(X[..., n:, :n])
    out[..., n:, n:] = T(X[..., :n, :n])
    return out


def magnus_transition(h: NDArray, A3: NDArray, G3: NDArray, Q: NDArray) -> NDArray:
    """Forward transition matrices over intervals of length ``h`` from A and
    G at the three Gauss points (shapes (N, 3, n, n)): modified Magnus of
    order 6 about the midpoint Hamiltonian, in the interaction picture
    centred at the midpoint (module docstring).

    With Φ = e^(h Hm/2) Z(h) e^(h Hm/2), Z' = K(t) Z and
    K(t) = e^(-(t - h/2) Hm) (H(t) - Hm) e^((t - h/2) Hm): K vanishes at the
    middle Gauss point and needs e^(∓a h Hm) at the outer ones (a = √15/10);
    Z(h) = e^Ω by the Gauss-point formula with K2 = 0. The formula is
    equivariant under a constant conjugation, so this is the same map in
    exact arithmetic as the picture centred at the interval's start.
    """
    hh = h[:, None, None]
    Hm = hamiltonian(A3[:, 1], G3[:, 1], Q)
    zero = np.zeros_like(Q)
    Ea, Eh = expm_multi(hh * Hm, (GAUSS[2] - 0.5, 0.5))  # exp(a h Hm), exp(h/2 Hm)
    Eai = sinv(Ea)                                       # exp(-a h Hm)
    K1 = Ea @ hamiltonian(A3[:, 0] - A3[:, 1], G3[:, 0] - G3[:, 1], zero) @ Eai
    K3 = Eai @ hamiltonian(A3[:, 2] - A3[:, 1], G3[:, 2] - G3[:, 1], zero) @ Ea
    a2 = (math.sqrt(15.0) / 3.0) * hh * (K3 - K1)
    a3 = (10.0 / 3.0) * hh * (K3 + K1)
    Om = a3 / 12.0 + (a2 @ a3 - a3 @ a2) / 240.0
    return Eh @ expm_near_identity(Om) @ Eh


def inv_or_nan(M: NDArray) -> NDArray:
    """Batched inverse, NaN for the matrices whose elimination breaks down.

    A singular Φ₂₂ is a conjugate point inside the interval (a finite
    escape of an indefinite problem) or, on a coarse pass, a pass that broke
    down (LAPACK's elimination overflows to NaN on a wildly scaled Φ, which
    numpy reports as a singular matrix). Either way the NaN shows in the
    estimates and in :func:`check_escape` instead of aborting the batch.
    """
    try:
        return np.linalg.inv(M)
    except np.linalg.LinAlgError:
        out = np.full_like(M, np.nan)
        for i, Mi in enumerate(M):
            try:
                out[i] = np.linalg.inv(Mi)
            except np.linalg.LinAlgError:
                pass
        return out


def transition_maps(Phi: NDArray):
    """Riccati map (E, Γ, W) of each interval from its forward transition."""
    n = Phi.shape[-1] // 2
    P22i = inv_or_nan(Phi[:, n:, n:])
    return T(P22i), sym(-Phi[:, :n, n:] @ P22i), sym(-P22i @ Phi[:, n:, :n])


def interval_maps(h: NDArray, A3: NDArray, G3: NDArray, Q: NDArray,
                  progress=None):
    """Riccati maps (E, Γ, W) of intervals of lengths ``h`` from A, G at
    their Gauss points, in batches of :data:`CHUNK_BYTES` per matrix stack."""
    N, n = len(h), Q.shape[0]
    E, G, W = (np.empty((N, n, n)) for _ in range(3))
    chunk = max(8, CHUNK_BYTES // (8 * (2 * n) ** 2))
    with np.errstate(all="ignore"):
        for a in range(0, N, chunk):
            b = min(N, a + chunk)
            Phi = magnus_transition(h[a:b], A3[a:b], G3[a:b], Q)
            E[a:b], G[a:b], W[a:b] = transition_maps(Phi)
            if progress is not None:
                progress.update(b - a)
    return E, G, W


class Maps:
    """The Riccati maps of the last grid's intervals, kept for the next
    grid: intervals it shares with the last one (both ends equal) reuse
    their maps (their Gauss-point samples are the same too)."""

    def __init__(self):
        self.tp = self.maps = None

    def on(self, tp: NDArray, A3: NDArray, G3: NDArray, Q: NDArray,
           progress=None):
        """(E, Γ, W) of the intervals of ``tp`` (:func:`interval_maps` for
        the ones the last grid did not have)."""
        N, n = len(tp) - 1, Q.shape[0]
        have = np.zeros(N, dtype=bool)
        if self.tp is not None:
            k = np.searchsorted(self.tp, tp[:-1]).clip(0, len(self.tp) - 2)
            have = (self.tp[k] == tp[:-1]) & (self.tp[k + 1] == tp[1:])
        new = np.nonzero(~have)[0]
        if not have.any():
            maps = interval_maps(np.diff(tp), A3, G3, Q, progress)
        else:
            maps = tuple(np.empty((N, n, n)) for _ in range(3))
            for M, old in zip(maps, self.maps):
                M[have] = old[k[have]]
            if len(new):
                for M, M_new in zip(maps, interval_maps(
                        tp[new + 1] - tp[new], A3[new], G3[new], Q, progress)):
                    M[new] = M_new
            if progress is not None:
                progress.update(int(have.sum()))
        self.tp, self.maps = tp, maps
        return maps


def compose(a, b):
    """Map of [t_a, t_b] ∪ [t_b, t_c]: S ↦ F_a(F_b(S))."""
    Ea, Ga, Wa = a
    Eb, Gb, Wb = b
    n = Ea.shape[-1]
    M = np.eye(n) + Ga @ Wb
    X = np.linalg.solve(M, np.concatenate([Ea, Ga @ T(Eb)], -1))
    MEa, MGEbT = X[..., :n], X[..., n:]
    return (Eb @ MEa, sym(Gb + Eb @ MGEbT), sym(Wa + T(Ea) @ Wb @ MEa))


def apply(E, G, W, S):
    """F(S) = W + Eᵀ S (I + Γ S)⁻¹ E."""
    n = E.shape[-1]
    X = np.linalg.solve(np.eye(n) + G @ S, E)
    return sym(W + T(E) @ S @ X)


def backward(E, G, W, Sf) -> NDArray:
    """All S_k = F_k(F_{k+1}(... F_{N-1}(Sf))) by odd–even reduction."""
    N = len(E)
    if N == 0:
        return Sf[None].copy()
    if N == 1:
        return np.stack([apply(E, G, W, Sf[None])[0], Sf])
    npair = N // 2
    pe = compose((E[0:2 * npair:2], G[0:2 * npair:2], W[0:2 * npair:2]),
                 (E[1:2 * npair:2], G[1:2 * npair:2], W[1:2 * npair:2]))
    if N % 2:  # odd count: the last map stays single
        pe = tuple(np.concatenate([p, q[-1:]]) for p, q in zip(pe, (E, G, W)))
    Sc = backward(*pe, Sf)           # S at nodes 0, 2, 4, ..., (N or N-1), N
    S = np.empty((N + 1,) + Sf.shape)
    S[0:2 * npair + 1:2] = Sc[:npair + 1]
    S[-1] = Sf
    odd = np.arange(1, 2 * npair, 2)
    S[odd] = apply(E[odd], G[odd], W[odd], S[odd + 1])
    return S


def check_escape(G, S, tp, n):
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


# ----------------------------------------------------------------------
# interpolation of the samples
# ----------------------------------------------------------------------
def _coarse_weights() -> NDArray:
    """Degree-5 Lagrange weights (3, 6): the Gauss points of an interval from
    the Gauss points of its two halves (the coarse pass of the error control
    needs no samples of its own)."""
    x = np.concatenate([0.5 * GAUSS, 0.5 + 0.5 * GAUSS])
    W = np.empty((3, 6))
    for j, c in enumerate(GAUSS):
        for i in range(6):
            others = np.delete(x, i)
            W[j, i] = np.prod((c - others) / (x[i] - others))
    return W


WCOARSE = _coarse_weights()


def coarse_samples(X3: NDArray) -> NDArray:
    """Gauss-point values of the coarse intervals from those of the fine
    ones (pairs of halves), (2N, 3, ...) → (N, 3, ...)."""
    X6 = X3.reshape((len(X3) // 2, 6) + X3.shape[2:])
    return np.einsum("ji,ki...->kj...", WCOARSE, X6)


def _node_weights() -> NDArray:
    """Weights (2, 2, 5) of the first and second derivatives at 0 and at 1
    (per unit step) of the quartic through an interval's ends and its three
    Gauss points."""
    c = np.concatenate([[0.0], GAUSS, [1.0]])
    V = np.vander(c, 5, increasing=True)
    rows = [[0, 1, 0, 0, 0.0], [0, 1, 2, 3, 4.0],     # d/dx at 0, at 1
            [0, 0, 2, 0, 0.0], [0, 0, 2, 6, 12.0]]    # d²/dx² at 0, at 1
    return np.linalg.solve(V.T, np.array(rows).T).T.reshape(2, 2, 5)


_NODE_W = _node_weights()


def node_derivative(tp: NDArray, X: NDArray, X3: NDArray, order: int = 1
                    ) -> NDArray:
    """d^order X/dt^order (order 1 or 2) at the nodes from the quartic
    through each interval's end samples ``X`` and Gauss samples ``X3`` (the
    mean of the two one-sided values at interior nodes)."""
    pts = np.concatenate([X[:-1, None], X3, X[1:, None]], axis=1)  # (N,5,...)
    h = np.diff(tp).reshape((-1,) + (1,) * (X.ndim - 1)) ** order
    W = _NODE_W[order - 1]
    D = np.empty_like(X)
    D[:-1] = np.einsum("j,kj...->k...", W[0], pts) / h            # at t_k
    right = np.einsum("j,kj...->k...", W[1], pts) / h             # at t_k+1
    D[1:-1] = 0.5 * (D[1:-1] + right[:-1])
    D[-1] = right[-1]
    return D


def rhs_slope(A, dA, G, dG, Q, S, dS) -> NDArray:
    """d²S/dt² from the Riccati equation differentiated once (Q constant):
    ``-(ȦᵀS + AᵀṠ + ṠA + SȦ - ṠGS - SĠS - SGṠ)``."""
    X = T(dA) @ S + T(A) @ dS
    Y = dS @ G @ S
    return -(X + T(X) - Y - T(Y) - S @ dG @ S)


def sandwich(P, dP, ddP, S, dS, ddS) -> tuple[NDArray, NDArray, NDArray]:
    """``P S P`` (P, S symmetric) and its first two time derivatives."""
    X = dP @ S @ P
    Y = ddP @ S @ P + 2.0 * dP @ dS @ P + dP @ S @ dP
    return (sym(P @ S @ P), sym(X + T(X) + P @ dS @ P),
            sym(Y + T(Y) + P @ ddS @ P))


# ----------------------------------------------------------------------
# default grid
# ----------------------------------------------------------------------
_C_INT, _C_END = 4.0, 0.1
_GRID_SAMPLES = 257


def cap(rtol: float) -> float:
    """Bound on h max|Re λ(H)| of the coarse grid: ½ ln(rtol/1e-16), ≥ 8.

    An interval's transition mixes modes growing and decaying like
    exp(±h λ); the decaying part (and the modified-Magnus conjugation) loses
    ~e^(2hλ) x round-off, so the bound is where that loss reaches rtol.
    """
    return max(8.0, 0.5 * math.log(rtol / 1e-16))


def _density(A, G, W: Weights, L: float, rtol: float) -> NDArray:
    """Interior grid density 1/h(t) = ρ(t)/c on the sample times.

    ρ = 2‖A‖_F + 0.2 √(‖G‖_F ‖Q‖_F) + 1/L (the time scales of the
    open-loop motion and of the closed loop), c = 4 (rtol/1e-9)^(1/6),
    and ``h max|Re λ(H)| ≤ cap(rtol)`` (eigenvalues on every 4th sample,
    each sample interval taking the larger of its two end values).
    Calibrated with the quintic tables on the benchmark problems (the LQR
    docs page gives the trade-off).
    """
    c = _C_INT * (rtol / 1e-9) ** (1.0 / 6.0)
    with np.errstate(all="ignore"):  # overflow: inf density, refused later
        nA = np.linalg.norm(A, axis=(1, 2))
        nG = np.linalg.norm(G, axis=(1, 2))
        rho = 2.0 * nA + 0.2 * np.sqrt(nG * np.linalg.norm(W.Q)) + 1.0 / L
        H = hamiltonian(A[::4], G[::4], W.Q)
        ok = np.isfinite(H).all(axis=(1, 2))
        lam4 = np.full(len(H), np.inf)
        lam4[ok] = np.abs(np.linalg.eigvals(H[ok]).real).max(axis=1)
        lam4 = np.where(np.isfinite(lam4), lam4, np.inf)
        lam = np.repeat(np.maximum(lam4[1:], lam4[:-1]), 4)
        lam = np.concatenate([lam, lam[-1:]])
        dens = np.maximum(rho, lam * c / cap(rtol)) / c
    return np.where(np.isnan(dens), np.inf, dens)


def default_grid(A, B, tq, W: Weights, rtol: float, max_nodes: int) -> NDArray:
    """Graded first grid from the model sampled at ``tq`` (uniform).

    Step h(t) with 1/h = ρ(t)/c + 1/(c_end (T - t + τ0)) (:func:`_density`);
    the second term grades the grid geometrically (ratio 1 + c_end) towards
    T, where S relaxes from Qf on the scale τ0 = 1/(‖G(T) Qf‖ + ‖A(T)‖);
    c_end = 0.1 (rtol/1e-9)^(1/6) for the quintic Hermite interpolation.
    Calibrated on the 3D-pendulum and random stiff problems (tests and
    benchmark); at least 16 intervals.
    """
    t0, t1 = tq[0], tq[-1]
    L = t1 - t0
    G = W.G(B)
    dens = _density(A, G, W, L, rtol)
    c_end = _C_END * (rtol / 1e-9) ** (1.0 / 6.0)
    with np.errstate(all="ignore"):
        lam_end = np.linalg.norm(G[-1] @ W.Qf, 2) + np.linalg.norm(A[-1])
        tau0 = min(L, 1.0 / max(lam_end, 1e-300))
        # stretched time s(t) = ∫_t^T dt'/h(t'), decreasing in t
        seg = 0.5 * (dens[1:] + dens[:-1]) * np.diff(tq)
        s_int = np.concatenate([np.cumsum(seg[::-1])[::-1], [0.0]])
        s_tot = s_int[0] + math.log((L + tau0) / tau0) / c_end
    if not s_tot <= (max_nodes - 1) // 2:
        k = int(np.argmax(dens))
        if np.isfinite(dens[k]):
            need = (f"the first grid needs {s_tot:.3g} intervals, more than "
                    f"(max_nodes - 1)/2 = {(max_nodes - 1) // 2}: the shortest "
                    f"time scale of the problem, {1.0 / dens[k]:.3g} s near t = "
                    f"{tq[k]:g} (closed loop, ‖A‖ or the Hamiltonian's "
                    f"eigenvalues), is far below the horizon {L:g} s")
        else:  # the Hamiltonian [[A, -B R⁻¹ Bᵀ], [-Q, -Aᵀ]] overflows
            need = (f"the problem's time scales overflow near t = {tq[k]:g}: the "
                    f"Hamiltonian [[A, -B R⁻¹ Bᵀ], [-Q, -Aᵀ]] has non-finite "
                    f"entries or eigenvalues (the ratio of the weights Q/R is "
                    f"too extreme to be resolved on any grid)")
        raise RuntimeError(
            f"finite_horizon_lqr: {need}. Check the weights' scales (Q, R, Qf; "
            "scaled together they give the same gains), loosen rtol or raise "
            "max_nodes")
    N = max(16, int(math.ceil(s_tot)))
    # invert s(t) with a fine piecewise description near T
    tfine = np.unique(np.concatenate([
        tq, t1 - tau0 * np.expm1(np.linspace(0.0, np.log1p(L / tau0), 2049))]))
    tfine = tfine[(tfine >= t0) & (tfine <= t1)]
    sfine = np.interp(tfine, tq, s_int) + np.log((t1 - tfine + tau0) / tau0) / c_end
    target = np.linspace(sfine[0], 0.0, N + 1)
    tp = np.interp(target[::-1], sfine[::-1], tfine[::-1])[::-1]
    tp[0], tp[-1] = t0, t1
    return np.unique(tp)


def balance(B: NDArray, W: Weights, L: float) -> float:
    """Scalar symplectic balancing d = (‖G‖/‖Q‖)^(1/4) (median over the
    samples ``B``), rounded to a power of 2 so that the scaling is exact.

    Solving with G/d², Q d², Qf d² gives d² S: the same problem, but the
    Hamiltonian's off-diagonal blocks get equal size, which keeps the Magnus
    commutators (and round-off in the maps) small when ‖G‖ ≫ ‖Q‖.
    """
    with np.errstate(all="ignore"):
        nG = np.median(np.linalg.norm(W.G(B), axis=(1, 2)))
        nQ = np.linalg.norm(W.Q) or np.linalg.norm(W.Qf) / max(L, 1e-300)
    if not (nG > 0 and nQ > 0 and np.isfinite(nG / nQ)):
        return 1.0
    return float(2.0 ** np.round(0.25 * np.log2(nG / nQ)))


def refine(tp: NDArray, pieces: NDArray) -> NDArray:
    """Split interval k of ``tp`` into ``pieces[k]`` equal parts."""
    h = np.diff(tp)
    k = pieces.astype(int)
    idx = np.concatenate([[0], np.cumsum(k)])
    frac = np.concatenate([np.arange(kk) / kk for kk in k])
    start = np.repeat(tp[:-1], k)
    fine = np.concatenate([start + frac * np.repeat(h, k), tp[-1:]])
    fine[idx] = tp
    return fine


def bisect(tp: NDArray) -> NDArray:
    """``tp`` with all midpoints added."""
    half = np.empty(2 * len(tp) - 1)
    half[0::2], half[1::2] = tp, 0.5 * (tp[1:] + tp[:-1])
    return half


# ----------------------------------------------------------------------
# error-controlled Magnus solver
# ----------------------------------------------------------------------
class Samples:
    """Samples of A, B kept across the refinements of a solve: at the nodes
    of a grid (:meth:`nodes`) and at the Gauss points of its intervals
    (:meth:`gauss`). Nodes and intervals that a refined grid shares with the
    last one reuse their samples (exact matches of the times)."""

    def __init__(self, model: Model):
        self.model = model
        self.tn = self.An = self.Bn = None
        self.tg = self.A3 = self.B3 = None

    def nodes(self, tp: NDArray) -> tuple[NDArray, NDArray]:
        """A, B at the times ``tp`` (N, n, ·)."""
        n, m = self.model.n, self.model.m
        A = np.empty((len(tp), n, n))
        B = np.empty((len(tp), n, m))
        have = np.zeros(len(tp), dtype=bool)
        if self.tn is not None:
            k = np.searchsorted(self.tn, tp).clip(0, len(self.tn) - 1)
            have = self.tn[k] == tp
            A[have], B[have] = self.An[k[have]], self.Bn[k[have]]
        new = np.nonzero(~have)[0]
        if len(new):
            A[new], B[new] = self.model.sample(tp[new])
        self.tn, self.An, self.Bn = tp, A, B
        return A, B

    def gauss(self, tp: NDArray) -> tuple[NDArray, NDArray]:
        """A, B at the Gauss points of the intervals of ``tp`` (N, 3, n, ·)."""
        n, m = self.model.n, self.model.m
        N = len(tp) - 1
        A3 = np.empty((N, 3, n, n))
        B3 = np.empty((N, 3, n, m))
        have = np.zeros(N, dtype=bool)
        if self.tg is not None:
            k = np.searchsorted(self.tg, tp[:-1]).clip(0, len(self.tg) - 2)
            have = (self.tg[k] == tp[:-1]) & (self.tg[k + 1] == tp[1:])
            A3[have], B3[have] = self.A3[k[have]], self.B3[k[have]]
        new = np.nonzero(~have)[0]
        if len(new):
            tg = (tp[new, None] + GAUSS[None, :] * np.diff(tp)[new, None]).ravel()
            A, B = self.model.sample(tg)
            A3[new] = A.reshape(len(new), 3, n, n)
            B3[new] = B.reshape(len(new), 3, n, m)
        self.tg, self.A3, self.B3 = tp, A3, B3
        return A3, B3


@dataclass
class MagnusSolution:
    """Result of :func:`solve_magnus`: S on the grid ``tp``, A, B at its
    nodes and at the Gauss points of its intervals (A3, B3)."""

    tp: NDArray
    S: NDArray
    A: NDArray
    B: NDArray
    A3: NDArray
    B3: NDArray
    estimate: float
    passes: int


def _estimates(tp, half, fine_maps, Sf, A, B, W: Weights, A3, G3, proj,
               coarse: Maps, progress=None):
    """Richardson estimates on the coarse grid ``tp`` (module docstring):
    global ``eg`` (scalar), local ``el`` and Hermite midpoint ``ei`` (per
    coarse interval), from the coarse pass (maps kept in ``coarse``) and
    the fine solution ``Sf``."""
    Eh, Gh, Wh = fine_maps
    E, G, Wc = coarse.on(tp, coarse_samples(A3), coarse_samples(G3), W.Q,
                         progress)
    mid = 0.5 * (tp[1:] + tp[:-1])
    with np.errstate(all="ignore"):
        S = backward(E, G, Wc, W.Qf)
        Smid = apply(Eh[1::2], Gh[1::2], Wh[1::2], S[1:])
        S2 = apply(Eh[0::2], Gh[0::2], Wh[0::2], Smid)
        Gn = W.G(B)
        dA = node_derivative(half, A, A3)
        dG = node_derivative(half, Gn, G3)
        dS = rhs(A[0::2], Gn[0::2], W.Q, S)
        ddS = rhs_slope(A[0::2], dA[0::2], Gn[0::2], dG[0::2], W.Q, S, dS)
        if proj is None:
            Sherm = quintic_hermite(tp, S, dS, ddS)(mid)
            return (_relnorm(S, Sf[0::2]).max(), _relnorm(S2, S[:-1]),
                    _relnorm(Sherm, Sf[1::2]))
        # the table of P S P interpolates with the derivatives of P S P
        Ph, dPh, ddPh = proj(half, A, dA)
        P, dP, ddP, Pm = Ph[0::2], dPh[0::2], ddPh[0::2], Ph[1::2]
        Sp, dSp, ddSp = sandwich(P, dP, ddP, S, dS, ddS)
        Sherm = quintic_hermite(tp, Sp, dSp, ddSp)(mid)
        return (_relnorm(Sp, P @ Sf[0::2] @ P).max(),
                _relnorm(P[:-1] @ S2 @ P[:-1], Sp[:-1]),
                _relnorm(Sherm, Pm @ Sf[1::2] @ Pm))


def _relnorm(X, Y):
    with np.errstate(all="ignore"):
        d = np.linalg.norm(X - Y, axis=(1, 2))
        r = d / np.maximum(np.linalg.norm(Y, axis=(1, 2)), 1e-300)
    return np.where(np.isfinite(r), r, np.inf)


#: error ratios of one halving, coarse grid over fine grid, for the Magnus
#: maps and for the quintic Hermite table (both 2⁶ in the limit; measured
#: 26-70 and 39-70 on the benchmark problems, rounded down)
_HALVING_MAGNUS, _HALVING_HERMITE = 20.0, 32.0


def _pieces(eg, el, ei, rtol):
    """How many pieces each coarse interval is split into: intervals with a
    large Hermite error ``ei`` by the h⁶ law; when the global estimate is
    too large, the intervals with the largest local errors are halved, as
    many as carry the excess: the largest ``el`` whose sum reaches the
    fraction ``1 - ½ target/eg`` of all local errors (halving an interval
    removes ~98 % of its local error)."""
    fm, fh = _HALVING_MAGNUS, _HALVING_HERMITE
    with np.errstate(all="ignore"):
        pieces = np.where(
            ei > fh * rtol,
            np.clip(np.ceil(1.2 * (ei / (fh * rtol)) ** (1.0 / 6.0)), 2, 8), 1)
        if not np.isfinite(eg):  # coarse pass broke down: halve everywhere
            pieces = np.where(np.isfinite(el) & np.isfinite(ei),
                              np.maximum(pieces, 2), 8)
        elif eg > fm * rtol:
            order = np.argsort(el)[::-1]
            mass = np.cumsum(el[order])
            m = np.searchsorted(mass, (1.0 - 0.5 * fm * rtol / eg) * mass[-1])
            mark = order[:m + 1]
            pieces[mark] = np.maximum(pieces[mark], 2)
    return pieces.astype(int)


def _out_of_nodes(tp, el, ei, est, rtol, max_nodes, wanted):
    k = int(np.argmax(ei if ei.max() > _HALVING_HERMITE * rtol else el))
    return RuntimeError(
        f"finite_horizon_lqr ran out of nodes: the error control needs "
        f"{wanted} nodes, more than max_nodes = {max_nodes}, to reach rtol = "
        f"{rtol:.2g} (estimate so far {est:.2g}); the error is largest in "
        f"[{tp[k]:.10g}, {tp[k + 1]:.10g}] s. Loosen rtol, raise max_nodes, or "
        "check the model there (a non-smooth or noisy A(t), B(t) needs many "
        "nodes)")


def solve_magnus(model: Model, W: Weights, tp: NDArray, rtol: float, *,
                 d: float = 1.0, samples: Samples | None = None, proj=None,
                 max_iter: int = 8,
                 max_nodes: int = 100_000, progress=None) -> MagnusSolution:
    """Backward pass with a-posteriori error control (Richardson by halving).

    Each pass solves on ``tp`` with all midpoints added (fine) and on ``tp``
    (coarse) and accepts the fine solution when ``eg/20 ≤ rtol`` and
    ``ei/16 ≤ rtol`` (:func:`_estimates`); otherwise it refines by
    :func:`_pieces`, within ``max_nodes`` nodes of the fine grid. ``d``:
    balancing factor; ``samples``: a :class:`Samples` store (new if None);
    ``progress``: a tqdm bar counting intervals.
    ``proj``: optional ``(t, A) -> (P, dP/dt)``; the estimates then measure
    the table of ``P S P`` (reduced coordinates).
    """
    if 2 * len(tp) - 1 > max_nodes:
        raise RuntimeError(
            f"finite_horizon_lqr: the first grid of {len(tp)} nodes needs "
            f"{2 * len(tp) - 1} nodes with its midpoints, more than max_nodes "
            f"= {max_nodes}; raise max_nodes or give fewer timepts")
    Wb = W.balanced(d)
    store = Samples(model) if samples is None else samples
    fine_maps, coarse_maps = Maps(), Maps()
    est, it = np.inf, 0
    while True:
        half = bisect(tp)
        A3, B3 = store.gauss(half)
        G3 = Wb.G(B3)
        if progress is not None:
            progress.total = progress.n + (len(half) - 1) + (len(tp) - 1)
            progress.set_postfix(refinement=it, nodes=len(half), refresh=False)
        fine = fine_maps.on(half, A3, G3, Wb.Q, progress)
        with np.errstate(all="ignore"):
            Sf = backward(*fine, Wb.Qf)
        check_escape(fine[1], Sf, half, model.n)
        A, B = store.nodes(half)
        if it == max_iter - 1:
            break
        eg, el, ei = _estimates(tp, half, fine, Sf, A, B, Wb, A3, G3, proj,
                                coarse_maps, progress)
        est = max(eg / _HALVING_MAGNUS, ei.max() / _HALVING_HERMITE)
        if est <= rtol:
            break
        pieces = _pieces(eg, el, ei, rtol)
        wanted = 2 * int(pieces.sum()) + 1
        if wanted > max_nodes:
            raise _out_of_nodes(tp, el, ei, est, rtol, max_nodes, wanted)
        tp, it = refine(tp, pieces), it + 1
    if est > rtol:
        warnings.warn(
            f"finite_horizon_lqr: error control stopped after {max_iter} "
            f"refinements with estimated relative error {est:.2g} > rtol = "
            f"{rtol:.2g}", RuntimeWarning, stacklevel=4)
    return MagnusSolution(half, Sf / (d * d), A, B, A3, B3, float(est),
                          it + 1)


# ----------------------------------------------------------------------
# cross-check: scipy's solve_ivp on the half-vectorized S
# ----------------------------------------------------------------------
def solve_riccati_ivp(model: Model, W: Weights, tp: NDArray, integrator: str,
                      rtol: float, atol: float) -> NDArray:
    """S on ``tp`` from :func:`scipy.integrate.solve_ivp` (Radau, BDF and
    LSODA with the analytic Jacobian δS ↦ -(A_clᵀ δS + δS A_cl)); a
    terminal event stops a finite escape where |S| > 1e12 x the weights."""
    n = model.n
    iu = np.triu_indices(n)
    nh = len(iu[0])

    def full(y):
        S = np.empty((n, n))
        S[iu] = y
        S.T[iu] = y
        return S

    def f(t, y):
        A, B = model.sample(np.array([t]))
        return rhs(A[0], W.G(B[0]), W.Q, full(y))[iu]

    basis = np.zeros((nh, n, n))
    basis[np.arange(nh), iu[0], iu[1]] = 1.0
    basis = basis + T(basis) - basis * np.eye(n)

    def jac(t, y):
        A, B = model.sample(np.array([t]))
        Acl = A[0] - W.G(B[0]) @ full(y)
        D = T(Acl)[None] @ basis
        return -(D + T(D))[:, iu[0], iu[1]].T

    def escape(t, y):  # finite escape: stop where |S| > 1e12 x the weights
        return 1e12 * scale - np.abs(y).max()

    escape.terminal = True
    scale = max(np.abs(W.Qf).max(), np.abs(W.Q).max() * (tp[-1] - tp[0]), 1e-300)
    kw = {"jac": jac} if integrator in ("Radau", "BDF", "LSODA") else {}
    sol = solve_ivp(f, (tp[-1], tp[0]), W.Qf[iu], method=integrator,
                    t_eval=tp[::-1], rtol=rtol, atol=atol, events=escape, **kw)
    if sol.status == 1:
        raise FloatingPointError(
            f"the Riccati solution blows up (finite escape) near t = "
            f"{sol.t_events[0][0]:g}: |S| > 1e12 x the weights")
    if sol.status != 0 or sol.y.shape[1] != len(tp):
        tfail = sol.t[-1] if len(sol.t) else tp[-1]
        raise FloatingPointError(
            f"Riccati integration failed near t = {tfail:g}: {sol.message}")
    Y = sol.y[:, ::-1].T
    S = np.empty((len(tp), n, n))
    S[:, iu[0], iu[1]] = Y
    S[:, iu[1], iu[0]] = Y
    return S
