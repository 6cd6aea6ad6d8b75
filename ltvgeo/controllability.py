"""Controllability of LTV models, with and without the S² state constraints.

Paper Section II-B and Section IV (Definition 1, Propositions 1–2,
Lemmas 1–3); measured accuracies and singular-value levels are on the docs
page "Is my reference controllable?".

**Silverman–Meadows sequence.** For ``ṡ = A(t) s + B(t) u`` let
``M₀ = B`` and ``M_{k+1} = Ṁ_k − A M_k``. If
``rank [M₀(t) … M_{n−1}(t)] = n`` at one time ``t`` the system is
controllable on every interval containing ``t`` (Silverman & Meadows 1967;
for analytic A, B the span of all ``M_k(t)`` *is* the controllable subspace).
The paper's Section II-B writes the operator as ``d/dt + A``; that sign is
wrong (errata item 4): with ``+`` the ranks are those of ``ṡ = −A s + B u``.
``sign=+1`` reproduces the printed operator, for comparison.

**Derivatives.** ``M_k`` needs the k-th derivatives of A and B. They come
from :meth:`LTVSystem.taylor` (the reference's Taylor coefficients composed
with the model on complex circles whose radius adapts to the model, exact
spline derivatives for sampled systems, Cauchy integrals for analytic
callables; ``radius=`` sets the first circle) and the recursion runs
*exactly* in truncated Taylor arithmetic: each step differentiates a
truncated series and multiplies it by A's series, consuming one order.
Orders are bounded by 40 (double precision resolves no more).

**Rank decision.** Column block k has the units of B divided by time^k, so
the blocks are scaled by ``τ^k`` with a time scale ``τ`` (a change of time
unit: the rank is unchanged). The default is
``τ = min_k (‖M₀‖/‖|M|_k‖)^(1/k)``, where ``|M|_k`` runs the recursion on
the absolute values of the coefficients (the size of the terms summed into
``M_k``, which bounds its round-off even when the terms cancel): no scaled
block's terms exceed ``‖M₀‖``, so the round-off of a block that should
vanish is never amplified, while the fastest-growing blocks stay comparable
to B. The rank counts the singular values of the scaled matrix above
``rtol · σ_max`` (default ``rtol = 1e-9``). Row scaling (state units) is
left to the user.

**Stopping.** With ``stop=True`` (default) the recursion stops at the first
order where the rank reaches its target (n, or dim N(C) for the constrained
test). A full rank is final; a rank that stalls for one order is *not*
(e.g. ``B = [1, t²]ᵀ``, ``A = 0`` at ``t = 0``), so the test goes on up to
``order`` (default n − 1) before reporting a deficient rank, which at *one*
time is only inconclusive (the condition is sufficient).

**Reduced model.** :func:`reduced_ltv` transports an orthonormal basis of
N(C) by ``Ṅ = (I − N Nᵀ) A N`` on a table of the model (values of A only).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._checks import boolean, nonnegative, positive, real, real_array, times_in_span
from .geometry import check_unit
from .ltv import LTVSystem
from .taylor.cauchy import TaylorError, check_order

__all__ = [
    "CtrbResult",
    "ConstrainedCtrbResult",
    "ltv_ctrb",
    "constrained_controllability",
    "ctrb_gramian",
    "s2_nullspace_basis",
    "reduced_ltv",
]

_DEFAULT_RTOL = 1e-9  # rank tolerance relative to sigma_max (see module doc)
#: Relative residual of the invariance of N(C) accepted as zero, the one
#: tolerance of :func:`invariance_residuals` (constrained_controllability and
#: finite_horizon_lqr(coordinates="reduced")). Analytic and automatic
#: linearizations along flat references give <= 1e-13.
INVARIANCE_RTOL = 1e-8


# ----------------------------------------------------------------------
# argument checks
# ----------------------------------------------------------------------
def _check_ltv(ltv) -> LTVSystem:
    if not isinstance(ltv, LTVSystem):
        raise TypeError(f"ltv must be an LTVSystem, got {type(ltv).__name__}")
    return ltv


def _check_time(ltv, t, name: str = "t") -> float:
    if np.ndim(t) != 0:
        raise ValueError(f"{name} must be a scalar time, got shape {np.shape(t)}")
    t = real(t, name)
    times_in_span(t, ltv.t_span, "ltv.t_span", name=name)
    return t


def _check_order(order, n) -> int:
    return max(n - 1, 0) if order is None else check_order(order)


def _check_sign(sign) -> int:
    if isinstance(sign, bool) or sign not in (-1, 1):
        raise ValueError(f"sign must be -1 (M' - A M, correct) or +1 (the paper's "
                         f"M' + A M), got {sign!r}")
    return int(sign)


def _taylor(ltv, t, K, radius, what):
    """``ltv.taylor`` with the failure said in terms of this function's options."""
    try:
        return ltv.taylor(t, K, radius=radius)
    except TaylorError as exc:
        raise TaylorError(
            f"{what} at t = {t:g}: {exc.detail}",
            exc.hint or "pass radius= a time scale below the smallest radius tried",
            t=exc.t, entry=exc.entry, radii=exc.radii) from exc


# ----------------------------------------------------------------------
# Silverman–Meadows recursion in truncated Taylor arithmetic
# ----------------------------------------------------------------------
def _recursion(Ac: NDArray, Mc: NDArray, sign: int) -> list[NDArray]:
    K = Ac.shape[0] - 1
    blocks = [Mc[0].copy()]
    for _ in range(K):
        L = Mc.shape[0] - 1  # the new series has orders 0..L-1
        dM = Mc[1:] * np.arange(1, L + 1)[:, None, None]
        AM = np.zeros_like(dM)
        for j in range(L):  # Cauchy product, truncated at order L-1
            AM[j] = np.einsum("iab,ibc->ac", Ac[j::-1], Mc[:j + 1])
        Mc = dM + sign * AM
        blocks.append(Mc[0].copy())
    return blocks


def _ctrb_blocks(Ac: NDArray, Bc: NDArray, sign: int) -> list[NDArray]:
    """Blocks M_0..M_K at the expansion point from coefficients of A and B.

    ``Ac`` (K+1, n, n), ``Bc`` (K+1, n, m). Block k is exact given the
    coefficients of order <= k.
    """
    return _recursion(np.asarray(Ac, float), np.array(Bc, dtype=float), sign)


def _magnitude_blocks(Ac: NDArray, Bc: NDArray) -> list[NDArray]:
    """The recursion on |coefficients| with + signs: bounds |M_k| entrywise.

    ``‖|M|_k‖`` is the size of the terms summed into ``M_k``, so the
    round-off of ``M_k`` is ~ (relative accuracy of the coefficients) times
    it, also when the terms cancel (a block that should vanish).
    """
    return _recursion(np.abs(Ac), np.abs(np.asarray(Bc, float)), +1)


def _rank_of(mat: NDArray, rtol: float) -> tuple[int, NDArray, float]:
    if mat.size == 0:
        return 0, np.zeros(0), 0.0
    sv = np.linalg.svd(mat, compute_uv=False)
    tol = rtol * sv[0]
    return int(np.sum(sv > tol)), sv, float(tol)


class CtrbResult:
    """Result of :func:`ltv_ctrb` with ``full_output=True`` (printable).

    Built by :func:`ltv_ctrb`; the constructor arguments are the attributes
    below.

    Parameters
    ----------
    t, matrix, order, rank, n, ranks, singular_values, tol, rtol, timescale, sign
        See Attributes.

    Attributes
    ----------
    t : float
        Time of the test.
    matrix : ndarray, shape (n, m (order + 1))
        ``[M₀ … M_order]`` (unscaled).
    order : int
        Highest order used (blocks ``0..order``).
    rank : int
        Numerical rank of the scaled matrix (projected on ``basis`` if one
        was given).
    n : int
        Target rank (number of states, or dim N(C)).
    full : bool
        ``rank == n``.
    ranks : list of int
        Rank after each block (``ranks[k]`` of ``[M₀ … M_k]``).
    singular_values : ndarray
        Singular values of the scaled (and projected) matrix.
    tol, rtol : float
        Rank threshold ``tol = rtol · σ_max``.
    timescale : float
        τ: block k is scaled by ``τ^k`` for the rank decision.
    sign : int
        −1 (``Ṁ − A M``, correct) or +1 (the paper's ``Ṁ + A M``).
    """

    def __init__(self, t, matrix, order, rank, n, ranks, singular_values, tol, rtol,
                 timescale, sign):
        self.t = t
        self.matrix = matrix
        self.order = order
        self.rank = rank
        self.n = n
        self.full = rank == n
        self.ranks = ranks
        self.singular_values = singular_values
        self.tol = tol
        self.rtol = rtol
        self.timescale = timescale
        self.sign = sign

    def __str__(self) -> str:
        op = "dM/dt - A M" if self.sign < 0 else "dM/dt + A M (paper, wrong sign)"
        sv = " ".join(f"{s:.3e}" for s in self.singular_values)
        return "\n".join([
            f"LTV controllability at t = {self.t:g} (M_k+1 = {op})",
            f"  rank {self.rank} of {self.n} ({'full' if self.full else 'deficient'})"
            f" with orders 0..{self.order}; rank after each order: {self.ranks}",
            f"  singular values (block k scaled by tau^k, tau = {self.timescale:.4g}):",
            f"    {sv}",
            f"  tolerance {self.tol:.3e} (rtol {self.rtol:.1e} x sigma_max)",
        ])

    __repr__ = __str__


def _timescale(mags: list[NDArray]) -> float:
    """τ = min_k (‖M₀‖/‖|M|_k‖)^(1/k): the fastest growth of the block sizes."""
    n0 = np.linalg.norm(mags[0])
    rates = [(n0 / nk) ** (1.0 / k) for k, nk in
             enumerate((np.linalg.norm(b) for b in mags), start=0) if k and nk > 0]
    tau = min(rates) if rates and n0 > 0 else 1.0
    return float(tau) if np.isfinite(tau) and tau > 0 else 1.0


def _stages(K: int, stop: bool) -> list[int]:
    if not stop:
        return [K]
    return sorted({min(K, 3), min(K, 6), K})


def _ctrb(ltv, t, order, sign, rtol, timescale, stop, basis=None, target=None,
          min_order=0, radius=None, what="ltv_ctrb"):
    """Shared driver: returns (CtrbResult, Ac, Bc, Cc) of the last stage."""
    n = ltv.nstates
    K = _check_order(order, n)
    sign = _check_sign(sign)
    rtol = _DEFAULT_RTOL if rtol is None else positive(rtol, "rtol")
    timescale = positive(timescale, "timescale", allow_none=True)
    radius = positive(radius, "radius", allow_none=True)
    stop = boolean(stop, "stop")
    target = n if target is None else target
    for Ks in _stages(K, stop):
        Ac, Bc, Cc = _taylor(ltv, t, max(Ks, min_order), radius, what)
        blocks = _ctrb_blocks(Ac[:Ks + 1], Bc[:Ks + 1], sign)
        if timescale is None:
            tau = _timescale(_magnitude_blocks(Ac[:Ks + 1], Bc[:Ks + 1]))
        else:
            tau = timescale
        ranks = []
        for k in range(len(blocks)):
            scaled = np.hstack([tau ** j * blocks[j] for j in range(k + 1)])
            if basis is not None:
                scaled = basis.T @ scaled
            r, sv, tol = _rank_of(scaled, rtol)
            ranks.append(r)
            if stop and r >= target:
                break
        if stop and ranks[-1] >= target:
            break
    kmax = len(ranks) - 1
    res = CtrbResult(t, np.hstack(blocks[:kmax + 1]), kmax, ranks[-1], target, ranks,
                     sv, tol, rtol, tau, sign)
    return res, Ac, Bc, Cc


def ltv_ctrb(
    ltv: LTVSystem, t: float, *, order: int | None = None, sign: int = -1,
    rtol: float | None = None, timescale: float | None = None, stop: bool = True,
    radius: float | None = None, full_output: bool = False,
) -> NDArray | CtrbResult:
    """LTV controllability matrix ``[M₀ … M_k]`` at time ``t``.

    ``M₀ = B`` and ``M_{j+1} = Ṁ_j − A M_j`` (Silverman–Meadows), computed
    exactly in truncated Taylor arithmetic from :meth:`LTVSystem.taylor`.
    Full rank n at one time implies controllability on every interval
    containing it. See the module documentation for the accuracy, the
    scaled rank tolerance and the stopping rule.

    Parameters
    ----------
    ltv : LTVSystem
    t : float
        Time in ``ltv.t_span``.
    order : int, optional
        Highest order k (default n − 1; at most 40, the highest order whose
        derivatives double precision resolves).
    sign : {-1, +1}, optional
        −1: ``Ṁ − A M`` (correct). +1: the paper's printed ``Ṁ + A M``
        (errata item 4), for comparison only.
    rtol : float, optional
        Rank threshold relative to the largest singular value (default 1e-9).
    timescale : float, optional
        τ scaling block j by ``τ^j`` for the rank decision (default
        ``min_j (‖M₀‖/‖M_j‖)^(1/j)``, see the module documentation).
    stop : bool, optional
        Stop at the first order where the rank is n (default True).
    radius : float, optional
        First circle radius for the time derivatives of A and B (see
        :meth:`LTVSystem.taylor`); default guessed and adapted.
    full_output : bool, optional
        Return a :class:`CtrbResult` (rank, singular values, tolerance,
        orders) instead of the matrix.

    Returns
    -------
    ndarray, shape (n, m (k + 1)), or CtrbResult

    Raises
    ------
    TypeError
        If ``ltv`` is not an :class:`LTVSystem`.
    ValueError
        For a time outside ``t_span``, a bad ``order``, ``sign`` or ``rtol``,
        or matrices whose derivatives cannot be computed (the message says
        which entry, where, and the radii tried).

    Examples
    --------
    Controllable only through time variation: at every frozen time
    ``[B, A B]`` has rank 1, but the LTV test finds rank 2.

    >>> from ltvgeo import ltvsys
    >>> sys = ltvsys(np.zeros((2, 2)),
    ...              lambda t: np.stack([np.cos(t), np.sin(t)])[:, None])
    >>> res = ltv_ctrb(sys, 0.3, full_output=True)
    >>> res.rank, res.ranks
    (2, [1, 2])
    """
    _check_ltv(ltv)
    t = _check_time(ltv, t)
    res = _ctrb(ltv, t, order, sign, rtol, timescale, stop, radius=radius)[0]
    return res if full_output else res.matrix


# ----------------------------------------------------------------------
# State-constrained controllability (paper Definition 1)
# ----------------------------------------------------------------------
class ConstrainedCtrbResult:
    """Result of :func:`constrained_controllability` (printable).

    Built by :func:`constrained_controllability`.

    Parameters
    ----------
    t, N, N_perp, leak, ctrb
        See Attributes.
    res, rel : dict
        The absolute and relative invariance residuals.
    inv_tol : float
        Tolerance on the relative residuals for ``invariant``.

    Attributes
    ----------
    t : float
    N : ndarray, shape (n, dim)
        Orthonormal basis of N(C(t)).
    N_perp : ndarray, shape (n, n - dim)
        Orthonormal basis of its complement, the row space of C(t).
    dim : int
        dim N(C(t)).
    invariance_residual : dict
        ``"CB"``: ``‖C B‖₂``; ``"(CA+Cdot)N"``: ``‖(C A + Ċ) N‖₂``.
    invariance_relative : dict
        The same divided by ``‖C‖ ‖B‖`` and ``‖C‖ ‖A‖ + ‖Ċ‖``.
    invariant : bool
        Both relative residuals ≤ ``inv_tol``.
    rank : int
        Rank of ``Nᵀ [M₀ … M_k]`` (the controllable part on N(C)).
    singular_values, tol : ndarray, float
        Of the projected, scaled matrix.
    leak : float
        ``‖N⊥ᵀ M‖ / ‖M‖`` of the scaled matrix: ~0 when the controllable
        subspace stays in N(C), as invariance implies.
    controllable : bool
        State-constrained controllable at ``t``: ``invariant and rank == dim``.
    ctrb : CtrbResult
        The underlying test (its ``rank`` is the rank on N(C)).
    """

    def __init__(self, t, N, N_perp, res, rel, inv_tol, ctrb, leak):
        self.t = t
        self.N = N
        self.N_perp = N_perp
        self.dim = N.shape[1]
        self.invariance_residual = res
        self.invariance_relative = rel
        self.inv_tol = inv_tol
        self.invariant = bool(max(rel.values(), default=0.0) <= inv_tol)
        self.ctrb = ctrb
        self.rank = ctrb.rank
        self.singular_values = ctrb.singular_values
        self.tol = ctrb.tol
        self.leak = leak
        self.controllable = bool(self.invariant and self.rank == self.dim)

    def __bool__(self) -> bool:
        return self.controllable

    def __str__(self) -> str:
        r, rel = self.invariance_residual, self.invariance_relative
        inv = ", ".join(f"|{k}| = {r[k]:.2e} (rel {rel[k]:.1e})" for k in r)
        sv = " ".join(f"{s:.3e}" for s in self.singular_values)
        verdict = "state-constrained controllable" if self.controllable else \
            "NOT state-constrained controllable"
        return "\n".join([
            f"State-constrained controllability at t = {self.t:g}: {verdict}",
            f"  N(C): dim {self.dim} of {self.N.shape[0]}; invariance "
            f"{'holds' if self.invariant else 'FAILS'} (tol {self.inv_tol:.0e}): "
            + (inv if inv else "no constraint"),
            f"  rank on N(C): {self.rank} of {self.dim} with orders "
            f"0..{self.ctrb.order}"
            f"; rank after each order: {self.ctrb.ranks}",
            f"  singular values (scaled, tau = {self.ctrb.timescale:.4g}): {sv}",
            f"  tolerance {self.tol:.3e}; leak out of N(C) {self.leak:.1e}",
        ])

    __repr__ = __str__


def _nullspace(C: NDArray, n: int) -> tuple[NDArray, NDArray]:
    if C.shape[0] == 0:
        return np.eye(n), np.zeros((n, 0))
    U, s, Vt = np.linalg.svd(C)
    r = int(np.sum(s > max(C.shape) * np.finfo(float).eps * s[0])) if s.size else 0
    return Vt[r:].T.copy(), Vt[:r].T.copy()


def invariance_residuals(C: NDArray, Cdot: NDArray, A: NDArray, B: NDArray,
                         N: NDArray, *, tol: float = INVARIANCE_RTOL
                         ) -> tuple[dict, dict, bool]:
    """Residuals of the invariance of N(C): ``C B = 0``, ``(C A + Ċ) N = 0``.

    The one invariance check of the package (used by
    :func:`constrained_controllability` and by
    ``finite_horizon_lqr(coordinates="reduced")``). Spectral norms,
    vectorized over leading axes (times). ``N`` may be an orthonormal basis
    of N(C) or the orthogonal projector onto it (same norms).

    Parameters
    ----------
    C, Cdot : ndarray, shape (..., k, n)
        Constraint rows and their time derivative.
    A : ndarray, shape (..., n, n)
    B : ndarray, shape (..., n, m)
    N : ndarray, shape (..., n, d) or (..., n, n)
        Basis of, or projector onto, N(C).
    tol : float, optional
        Relative residual accepted as zero (default :data:`INVARIANCE_RTOL`).

    Returns
    -------
    absolute, relative : dict
        Keys ``"CB"`` and ``"(CA+Cdot)N"``; relative to ``‖C‖‖B‖`` and
        ``‖C‖‖A‖ + ‖Ċ‖``.
    invariant : bool
        Every relative residual ≤ ``tol``.
    """
    def nrm(X):
        return np.linalg.norm(X, 2, axis=(-2, -1))

    nC = nrm(C)
    res = {"CB": nrm(C @ B), "(CA+Cdot)N": nrm((C @ A + Cdot) @ N)}
    rel = {"CB": res["CB"] / np.maximum(nC * nrm(B), 1e-300),
           "(CA+Cdot)N": res["(CA+Cdot)N"] / np.maximum(nC * nrm(A) + nrm(Cdot),
                                                        1e-300)}
    ok = all(bool(np.all(v <= tol)) for v in rel.values())
    return res, rel, ok


def constrained_controllability(
    ltv: LTVSystem, t: float, *, order: int | None = None, sign: int = -1,
    rtol: float | None = None, timescale: float | None = None, stop: bool = True,
    inv_tol: float = INVARIANCE_RTOL, radius: float | None = None,
) -> ConstrainedCtrbResult:
    """State-constrained controllability at ``t`` (paper Definition 1).

    Checks that the constraint subspace N(C(t)) is invariant — ``C B = 0``
    and ``(C A + Ċ) N = 0``, so ``d/dt (C s) = 0`` for ``s ∈ N(C)`` — and
    that the controllable subspace covers it: ``rank Nᵀ [M₀ … M_k] =
    dim N(C)``. ``Ċ`` comes from the Taylor coefficients of the constraint.
    Without constraint rows this is :func:`ltv_ctrb` with ``N = I``.

    Parameters
    ----------
    ltv : LTVSystem
    t : float
    order, sign, rtol, timescale, stop
        As in :func:`ltv_ctrb` (``stop`` at rank ``dim N(C)``).
    inv_tol : float, optional
        Relative invariance residual accepted as zero (default 1e-8).
    radius : float, optional
        As in :func:`ltv_ctrb`.

    Returns
    -------
    ConstrainedCtrbResult

    Raises
    ------
    TypeError, ValueError
        As :func:`ltv_ctrb`.

    Examples
    --------
    A double integrator with the constraint ``s₂ = 0`` is not invariant
    (``C B ≠ 0``):

    >>> from ltvgeo import ltvsys
    >>> sys = ltvsys([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[0.0, 1.0]])
    >>> res = constrained_controllability(sys, 0.0)
    >>> res.dim, res.invariant, res.controllable
    (1, False, False)
    """
    _check_ltv(ltv)
    t = _check_time(ltv, t)
    inv_tol = positive(inv_tol, "inv_tol")
    n = ltv.nstates
    C = ltv.constraint(t)
    N, N_perp = _nullspace(C, n)
    res, Ac, Bc, Cc = _ctrb(ltv, t, order, sign, rtol, timescale, stop, basis=N,
                            target=N.shape[1], min_order=1, radius=radius,
                            what="constrained_controllability")
    A, B, Cdot = Ac[0], Bc[0], Cc[1]
    resid = {}
    rel = {}
    if C.shape[0]:
        r, q, _ = invariance_residuals(C, Cdot, A, B, N, tol=inv_tol)
        resid = {k: float(v) for k, v in r.items()}
        rel = {k: float(v) for k, v in q.items()}
    tau = res.timescale
    blocks = np.hsplit(res.matrix, res.order + 1)
    scaled = np.hstack([tau ** j * b for j, b in enumerate(blocks)])
    total = np.linalg.norm(scaled)
    leak = float(np.linalg.norm(N_perp.T @ scaled) / total) if total > 0 else 0.0
    return ConstrainedCtrbResult(t, N, N_perp, resid, rel, inv_tol, res, leak)


# ----------------------------------------------------------------------
# Analytic S² basis (paper Lemma 2, corrected)
# ----------------------------------------------------------------------
def s2_nullspace_basis(q_d: ArrayLike, omega_d: ArrayLike, *, tol: float = 1e-12
                       ) -> tuple[NDArray, NDArray]:
    """Orthonormal bases of N(C) and N(C)⊥ for one S² component (Lemma 2).

    For ``C = [[q_dᵀ, 0], [−ω_dᵀ q̂_d, q_dᵀ]]`` (eq. (3)) on ``s = (ξ, δω)``
    and ``w`` the unit vector along ω_d (any unit vector ⊥ q_d when
    ``ω_d = 0``), the columns

    ``(0, w), (0, q̂_d w), (w, 0), (q̂_d w, −(ω_d·w) q_d)/√(1 + ‖ω_d‖²)``

    are an orthonormal basis of N(C), and ``(q_d, 0)``,
    ``(q̂_d ω_d, q_d)/√(1 + ‖ω_d‖²)`` (the normalized columns of Cᵀ) of its
    complement. The paper's Lemma 2 prints ``−q_d`` for the last entry of
    N's fourth column and ``(q̂_d ω̃, q_d)`` for N⊥, right only when
    ``‖ω_d‖ = 1`` (errata item 6).

    Parameters
    ----------
    q_d : array_like, shape (..., 3)
        Unit vectors.
    omega_d : array_like, shape (..., 3)
        Angular velocities, ``ω_d · q_d = 0``.
    tol : float, optional
        ``‖ω_d‖`` below which ω_d counts as zero.

    Returns
    -------
    N : ndarray, shape (..., 6, 4)
    N_perp : ndarray, shape (..., 6, 2)

    Raises
    ------
    TypeError
        Non-numeric or complex arguments.
    ValueError
        If the shapes are not (..., 3), ``q_d`` is not a unit vector, or
        ``omega_d`` is not finite or not orthogonal to it.

    Examples
    --------
    >>> N, Np = s2_nullspace_basis([0.0, 0.0, 1.0], [0.0, 2.0, 0.0])
    >>> N.shape, Np.shape, np.allclose(N.T @ N, np.eye(4))
    ((6, 4), (6, 2), True)
    """
    q = check_unit(q_d, "q_d", tol=1e-8)
    w = real_array(omega_d, "omega_d", shape=(..., 3))
    tol = nonnegative(tol, "tol")
    try:
        q, w = np.broadcast_arrays(q, w)
    except ValueError:
        raise ValueError(f"q_d and omega_d must have broadcastable shapes, got "
                         f"{q.shape} and {w.shape}") from None
    nw = np.linalg.norm(w, axis=-1, keepdims=True)
    dot = np.abs(np.sum(q * w, axis=-1))
    if np.any(dot > 1e-8 * np.maximum(1.0, nw[..., 0])):
        raise ValueError(f"omega_d must be orthogonal to q_d (ω_d · q_d = 0 within "
                         f"1e-8), got |ω_d · q_d| = {dot.max():.3g}")
    # ω_d = 0: any unit vector ⊥ q_d (q × the axis least aligned with q).
    axis = np.eye(3)[np.argmin(np.abs(q), axis=-1)]
    kappa = np.cross(q, axis)
    kappa /= np.linalg.norm(kappa, axis=-1, keepdims=True)
    small = nw <= tol
    u = np.where(small, kappa, w / np.where(small, 1.0, nw))
    qu = np.cross(q, u)
    z = np.zeros_like(q)
    c4 = np.concatenate([qu, -np.sum(w * u, -1, keepdims=True) * q], -1)
    c4 /= np.sqrt(1 + nw ** 2)
    N = np.stack([np.concatenate([z, u], -1), np.concatenate([z, qu], -1),
                  np.concatenate([u, z], -1), c4], axis=-1)
    p2 = np.concatenate([np.cross(q, w), q], -1) / np.sqrt(1 + nw ** 2)
    N_perp = np.stack([np.concatenate([q, z], -1), p2], axis=-1)
    return N, N_perp


# ----------------------------------------------------------------------
# Finite-interval Gramian
# ----------------------------------------------------------------------
def ctrb_gramian(
    ltv: LTVSystem, t0: float, t1: float, *, restrict: bool = False,
    rtol: float = 1e-10, atol: float = 1e-12,
) -> NDArray:
    """Controllability Gramian ``W = ∫_{t0}^{t1} Φ(t0,τ) B Bᵀ Φ(t0,τ)ᵀ dτ``.

    ``Ψ(τ) = Φ(t0, τ)`` solves ``dΨ/dτ = −Ψ A(τ)``, ``Ψ(t0) = I``; it is
    integrated together with ``dW/dτ = Ψ B Bᵀ Ψᵀ`` by
    :func:`scipy.integrate.solve_ivp` (DOP853). The system is controllable
    on [t0, t1] iff W is nonsingular; ``s₀`` can be steered to 0 at t1 iff
    ``s₀ ∈ range W``.

    Parameters
    ----------
    ltv : LTVSystem
    t0, t1 : float
        Interval inside ``ltv.t_span``, ``t0 < t1``.
    restrict : bool, optional
        Return ``N(t0)ᵀ W N(t0)`` with N an orthonormal basis of N(C(t0))
        (the Gramian on the constraint subspace).
    rtol, atol : float, optional
        Integration tolerances.

    Returns
    -------
    ndarray, shape (n, n) (or (dim N(C), dim N(C)) with ``restrict``)

    Raises
    ------
    TypeError, ValueError
        For a non-LTVSystem, a bad interval, or a failed integration.

    Examples
    --------
    Double integrator on [0, 1]: ``W = [[1/3, -1/2], [-1/2, 1]]``.

    >>> from ltvgeo import ltvsys
    >>> sys = ltvsys([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]])
    >>> np.round(ctrb_gramian(sys, 0.0, 1.0), 8)
    array([[ 0.33333333, -0.5       ],
           [-0.5       ,  1.        ]])
    """
    from scipy.integrate import solve_ivp

    _check_ltv(ltv)
    t0, t1 = _check_time(ltv, t0, "t0"), _check_time(ltv, t1, "t1")
    restrict = boolean(restrict, "restrict")
    if not t1 > t0:
        raise ValueError(f"t1 must be larger than t0, got t0={t0:g}, t1={t1:g}")
    rtol = positive(rtol, "rtol")
    atol = positive(atol, "atol")
    n = ltv.nstates
    nn = n * n

    def rhs(tau, y):
        Psi = y[:nn].reshape(n, n)
        PB = Psi @ ltv.B(tau)
        return np.concatenate([(-Psi @ ltv.A(tau)).ravel(), (PB @ PB.T).ravel()])

    y0 = np.concatenate([np.eye(n).ravel(), np.zeros(nn)])
    sol = solve_ivp(rhs, (t0, t1), y0, method="DOP853", rtol=rtol, atol=atol)
    if not sol.success:
        raise ValueError(f"Gramian integration failed: {sol.message}")
    W = sol.y[nn:, -1].reshape(n, n)
    W = 0.5 * (W + W.T)
    if restrict:
        N, _ = _nullspace(ltv.constraint(t0), n)
        W = N.T @ W @ N
    return W


# ----------------------------------------------------------------------
# Reduced (constraint-free) model
# ----------------------------------------------------------------------
def _series_mul(a: NDArray, b: NDArray) -> NDArray:
    """Truncated product of matrix series (T, K+1, p, q) @ (T, K+1, q, r)."""
    K = min(a.shape[1], b.shape[1]) - 1
    out = np.zeros(a.shape[:1] + (K + 1, a.shape[2], b.shape[3]))
    for j in range(K + 1):
        out[:, j] = np.einsum("tiab,tibc->tac", a[:, j::-1], b[:, :j + 1])
    return out


def _series_inv(s: NDArray) -> NDArray:
    """Series of the inverse of a matrix series (T, K+1, p, p)."""
    K = s.shape[1] - 1
    inv0 = np.linalg.inv(s[:, 0])
    x = np.zeros_like(s)
    x[:, 0] = inv0
    for j in range(1, K + 1):
        acc = np.einsum("tiab,tibc->tac", s[:, j:0:-1], x[:, :j])
        x[:, j] = -inv0 @ acc
    return x


def _transport(tab: LTVSystem, N0: NDArray, rtol: float, atol: float):
    """Dense solution of ``Ṅ = (I - N Nᵀ) A N`` over the span from ``N0``."""
    from scipy.integrate import solve_ivp

    n, d = N0.shape
    t0, t1 = tab.t_span

    def rhs(t, y):
        N = y.reshape(n, d)
        AN = tab.A(t) @ N
        return (AN - N @ (N.T @ AN)).ravel()

    sol = solve_ivp(rhs, (t0, t1), N0.ravel(), method="DOP853", rtol=rtol, atol=atol,
                    dense_output=True)
    if not sol.success:
        raise ValueError(f"transport of the basis failed: {sol.message}")
    return sol.sol, sol.t


def _check_transport(tab: LTVSystem, basis, tgrid: NDArray, tol: float) -> None:
    """The transported basis must stay in N(C): else N(C) is not invariant."""
    tt = np.unique(np.r_[tgrid, np.linspace(*tab.t_span, 201)])
    C = tab.constraint(tt)
    Nt = basis(tt)
    drift = np.linalg.norm(C @ Nt, 2, axis=(-2, -1)) / np.maximum(
        np.linalg.norm(C, 2, axis=(-2, -1)), 1e-300)
    if drift.max() > tol:
        i = int(np.argmax(drift))
        raise ValueError(
            f"the basis of N(C) transported by the dynamics leaves N(C): |C N| / |C| "
            f"= {drift[i]:.2e} at t = {tt[i]:g} (> {tol:g}), so N(C) is not invariant "
            "and the reduced model is not valid; see "
            "constrained_controllability(...).invariance_relative")


def reduced_ltv(ltv: LTVSystem, *, N0: ArrayLike | None = None, rtol: float = 1e-10,
                atol: float = 1e-12, radius: float | None = None,
                name: str | None = None) -> LTVSystem:
    """The LTV model restricted to N(C(t)), in unconstrained coordinates z.

    With ``s = N(t) z`` for an orthonormal basis N(t) of N(C(t)) that is
    smooth in t, ``ż = Nᵀ(A N − Ṅ) z + Nᵀ B δu``, valid when N(C) is
    invariant (check :func:`constrained_controllability`). SVD null spaces
    are not smooth in t (sign flips, rotations within the subspace), so N is
    transported along the span from ``N(t_span[0])`` by the dynamics itself:
    ``Ṅ = (I − N Nᵀ) A N``. Invariance carries the columns of ``A N`` (the
    velocities of solutions in N(C)) into N(C), the projection keeps
    ``Nᵀ N = I``, and ``Nᵀ Ṅ = 0`` (parallel transport), so the reduced
    state matrix is ``Nᵀ A N``. Only values of A are needed: the transport
    runs on a table of the model (:meth:`LTVSystem.tabulate`, made here if
    ``ltv`` is not one) with DOP853 (``rtol``, ``atol``) and is evaluated by
    dense output; the basis is checked to stay in N(C) over the span
    (``|C N| ≤ 1e-6 |C|``), which fails when N(C) is not invariant.

    Parameters
    ----------
    ltv : LTVSystem
        Model with a finite ``t_span`` (and typically constraint rows).
    N0 : array_like, shape (n, n - k), optional
        Orthonormal basis of N(C) at ``t_span[0]`` (default from the SVD).
    rtol, atol : float, optional
        Tolerances of the transport of N.
    radius : float, optional
        Passed to the full model's :meth:`LTVSystem.taylor` by the reduced
        model's :meth:`~LTVSystem.taylor`.
    name : str, optional

    Returns
    -------
    LTVSystem
        States ``z[i]``, the same inputs, no constraint rows; extra
        attributes ``basis(t)`` → N(t) ((n, d) or (N, n, d)) and
        ``full_system`` (``ltv``). Its :meth:`~LTVSystem.taylor` is exact
        given the full model's: the series of N follows from
        ``Ṅ = −C⁺Ċ N`` (equal to the transport under invariance) around
        N(t), so :func:`ltv_ctrb` applies to it (its blocks are ``Nᵀ`` times
        the full model's).

    Raises
    ------
    TypeError, ValueError
        For a non-LTVSystem, an unbounded span, a bad ``N0``, rank deficient
        constraint rows, or a constraint subspace that is not invariant.

    Examples
    --------
    >>> from ltvgeo import ltvsys
    >>> sys = ltvsys([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]],
    ...              [[0.0], [1.0], [0.0]], [[0.0, 0.0, 1.0]], t_span=(0, 1))
    >>> red = reduced_ltv(sys)
    >>> red.nstates, red.basis(0.5).shape
    (2, (3, 2))
    """
    _check_ltv(ltv)
    t0, t1 = ltv.t_span
    if not (np.isfinite(t0) and np.isfinite(t1)):
        raise ValueError("ltv must have a finite t_span for reduced_ltv")
    rtol, atol = positive(rtol, "rtol"), positive(atol, "atol")
    n, k = ltv.nstates, ltv.nconstraint
    N0 = _initial_basis(ltv, N0)
    d = N0.shape[1]
    tab = ltv if ltv.table is not None else ltv.tabulate()
    if k:
        dense, tgrid = _transport(tab, N0, rtol, atol)
    else:
        dense, tgrid = None, np.array([t0, t1])

    def basis(t):
        tt = np.asarray(ltv._times(t), dtype=float)
        if dense is None:
            return np.broadcast_to(np.eye(n), tt.shape + (n, n)).copy()
        Nt = np.moveaxis(np.asarray(dense(np.atleast_1d(tt))), -1, 0).reshape(-1, n, d)
        return Nt[0] if tt.ndim == 0 else Nt

    if k:
        _check_transport(tab, basis, tgrid, 1e-6)

    def sampler(t):
        # Nᵀ(A N − Ṅ) with Nᵀ Ṅ = 0 for the transported basis
        A, B, _ = tab.sample(t)
        Nt = basis(t)
        NT = np.swapaxes(Nt, -1, -2)
        return NT @ A @ Nt, NT @ B, np.zeros((len(t), 0, d))

    red = LTVSystem(_unused, _unused, None, ltv.t_span, nstates=d, ninputs=ltv.ninputs,
                    states=[f"z[{i}]" for i in range(d)], inputs=ltv.input_labels,
                    name=name or (f"{ltv.name}_reduced" if ltv.name else None),
                    plant=ltv.plant, reference=ltv.reference,
                    taylor=_reduced_taylor(ltv, basis, n, k, d, radius),
                    sampler=sampler, breakpoints=tab.breakpoints)
    red.basis = basis
    red.full_system = ltv
    return red


def _unused(t):
    raise AssertionError("not called: the matrices come from the sampler")


def _initial_basis(ltv: LTVSystem, N0) -> NDArray:
    n, k = ltv.nstates, ltv.nconstraint
    C0 = ltv.constraint(ltv.t_span[0])
    Nsvd, _ = _nullspace(C0, n)
    if Nsvd.shape[1] != n - k:
        raise ValueError(f"the constraint rows must be linearly independent; C(t0) "
                         f"has rank {n - Nsvd.shape[1]} < {k}")
    if N0 is None:
        return Nsvd
    d = n - k
    N0 = np.asarray(N0, dtype=float)
    if N0.shape != (n, d):
        raise ValueError(f"N0 must have shape ({n}, {d}), got {N0.shape}")
    if not (np.allclose(N0.T @ N0, np.eye(d), atol=1e-10)
            and np.allclose(C0 @ N0, 0, atol=1e-10 * max(1, np.abs(C0).max()))):
        raise ValueError("N0 must be an orthonormal basis of N(C(t_span[0]))")
    return N0


def _reduced_taylor(ltv, basis, n, k, d, radius):
    """Series of Nᵀ A N and Nᵀ B from the full model's and ``Ṅ = −C⁺Ċ N``."""

    def taylor(tt, K, radius=radius):
        Ac, Bc, Cc = _taylor(ltv, tt, K + 1, radius, "reduced_ltv")
        Nc = np.zeros((len(tt), K + 1, n, d))
        Nc[:, 0] = basis(tt)
        if k:
            CT = np.swapaxes(Cc, -1, -2)
            X = _series_inv(_series_mul(Cc, CT))[:, :K + 1]
            Cd = Cc[:, 1:] * np.arange(1, K + 2)[None, :, None, None]
            G = -_series_mul(_series_mul(CT[:, :K + 1], X), Cd)
            for j in range(K):
                acc = np.einsum("tiab,tibc->tac", G[:, j::-1], Nc[:, :j + 1])
                Nc[:, j + 1] = acc / (j + 1)
        NT = np.swapaxes(Nc, -1, -2)
        Ar = _series_mul(_series_mul(NT, Ac[:, :K + 1]), Nc)
        Br = _series_mul(NT, Bc[:, :K + 1])
        return Ar, Br, np.zeros((len(tt), K + 1, 0, d))

    return taylor
