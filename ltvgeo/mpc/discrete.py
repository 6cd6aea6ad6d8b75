"""Exact zero-order-hold discretization of an LTV model and the discrete TV-LQR.

Discretization
--------------
With the input held constant on ``[t_k, t_k + h]``, the augmented state
``(s, u)`` obeys ``d/dt (s, u) = M(t) (s, u)`` with the generator
``M = [[A(t), B(t)], [0, 0]]``, and its transition over the interval is
``[[A_d, B_d], [0, I]]``: ``s_{k+1} = A_d s_k + B_d u_k`` exactly. The
transition is computed with the fourth-order Magnus expansion at the two
Gauss–Legendre points ``c = 1/2 ∓ √3/6``::

    Ω = h/2 (M₁ + M₂) + (√3/12) h² [M₂, M₁],     Φ = exp(Ω)

(Iserles & Nørsett; Blanes, Casas, Oteo & Ros, Phys. Rep. 470 (2009), eq. 4.10). Ω
keeps the zero bottom rows of M, so Φ has the block form above. The local
error is O(h⁵) (measured in the tests and on the MPC page of the docs).
The exponential is the LQR module's batched scaling-and-squaring kernel.

Discrete-time finite-horizon LQR
--------------------------------
On the grid ``t_k = t_0 + k h`` (k = 0..K) the cost

    J = s_Kᵀ Q_f s_K + Σ_k h (s_kᵀ Q s_k + δu_kᵀ R δu_k)

(the rectangle rule of the continuous cost, so that the gains tend to the
continuous TV-LQR's at first order in h) is minimised by ``δu_k = −K_k s_k``
with the backward Riccati recursion, in Joseph form (symmetric positive
semidefinite by construction)::

    S_K = Q_f,   K_k = (h R + B_dᵀ S_{k+1} B_d)⁻¹ B_dᵀ S_{k+1} A_d,
    S_k = h Q + h K_kᵀ R K_k + (A_d − B_d K_k)ᵀ S_{k+1} (A_d − B_d K_k).

Sign: python-control's, ``u = u_d − K s`` (design.md §3).

Constrained models (S² components, ``C(t) s = 0``) may be posed on reduced
coordinates ``s = N_k z`` with an orthonormal basis ``N_k`` of N(C(t_k))
at each node: ``z_{k+1} = N_{k+1}ᵀ A_d N_k z_k + N_{k+1}ᵀ B_d δu_k`` with the
weights ``N_kᵀ Q N_k``; the tables are returned on the full s
(``K_s = K_z N_kᵀ``, ``S_s = N_k S_z N_kᵀ``), as for
:func:`~ltvgeo.finite_horizon_lqr` with ``coordinates="reduced"``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _checks
from ..lqr._expm import expm_multi
from ..spaces.base import check_convention

__all__ = ["zoh_discretize", "discrete_tvlqr", "DiscreteTVLQR", "held_feedforward"]

# Gauss–Legendre points of the fourth-order Magnus step on [0, 1]
_G2 = np.array([0.5 - math.sqrt(3.0) / 6.0, 0.5 + math.sqrt(3.0) / 6.0])
_COORDINATES = ("full", "reduced")


#: Tolerance of the manifold check of the states given to the controllers
#: (simulate keeps states on the manifold to round-off).
STATE_TOL = 1e-8


def sample_grid(t_span: tuple[float, float], dt: Any, name: str = "dt",
                what: str = "the reference's t_span") -> NDArray:
    """The grid ``t0 + k dt`` (k = 0..K) of a span that ``dt`` divides.

    Raises
    ------
    ValueError
        ``dt`` does not divide the span (relative tolerance 1e-9 on K).
    """
    dt = _checks.positive(dt, name)
    t0, t1 = _checks.span(t_span, "t_span")
    ratio = (t1 - t0) / dt
    K = int(round(ratio))
    if K < 1 or abs(ratio - K) > 1e-9 * max(1.0, ratio):
        raise ValueError(
            f"{name} = {dt:g} must divide {what} [{t0:g}, {t1:g}] into a whole "
            f"number of steps, got {ratio:.6g} steps")
    grid = t0 + dt * np.arange(K + 1)
    grid[-1] = t1
    return grid


def check_ltv(ltv) -> None:
    """TypeError unless ``ltv`` is an LTV model (an LTVSystem or compatible:
    ``nstates``, ``ninputs``, ``t_span`` and vectorized ``A(t)``, ``B(t)``)."""
    ok = all(hasattr(ltv, a) for a in ("nstates", "ninputs", "t_span")) and all(
        callable(getattr(ltv, a, None)) for a in ("A", "B"))
    if not ok:
        raise TypeError(f"ltv must be an LTVSystem (or have nstates, ninputs, "
                        f"t_span, A(t) and B(t)), got {_checks._show(ltv)}")


def zoh_discretize(ltv, timepts: ArrayLike) -> tuple[NDArray, NDArray]:
    """Exact zero-order-hold discretization of ``ṡ = A(t) s + B(t) u``.

    Fourth-order Magnus step on the augmented generator ``[[A, B], [0, 0]]``
    at two Gauss points per interval (module docstring); all intervals at
    once.

    Parameters
    ----------
    ltv : LTVSystem or compatible
        Vectorized ``A(t)``, ``B(t)``, ``nstates``, ``ninputs``, ``t_span``.
    timepts : array_like, shape (K+1,)
        Strictly increasing grid inside ``ltv.t_span``.

    Returns
    -------
    Ad : ndarray, shape (K, n, n)
    Bd : ndarray, shape (K, n, m)
        ``s(t_{k+1}) = Ad[k] s(t_k) + Bd[k] u`` for ``u`` held on the interval.

    Examples
    --------
    A double integrator: ``Ad = [[1, h], [0, 1]]``, ``Bd = [h²/2, h]``.

    >>> from ltvgeo import ltvsys
    >>> sys = ltvsys([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], t_span=(0, 1))
    >>> Ad, Bd = zoh_discretize(sys, [0.0, 0.5])
    >>> np.round(Ad[0], 12), np.round(Bd[0, :, 0], 12)
    (array([[1. , 0.5],
           [0. , 1. ]]), array([0.125, 0.5  ]))
    """
    check_ltv(ltv)
    tp = _checks.time_grid(timepts, "timepts", t_span=tuple(ltv.t_span),
                           what="ltv.t_span")
    n, m = int(ltv.nstates), int(ltv.ninputs)
    h = np.diff(tp)
    tg = (tp[:-1, None] + _G2[None, :] * h[:, None]).ravel()
    A = np.asarray(ltv.A(tg), dtype=float).reshape(len(h), 2, n, n)
    B = np.asarray(ltv.B(tg), dtype=float).reshape(len(h), 2, n, m)
    M = np.zeros((len(h), 2, n + m, n + m))
    M[..., :n, :n] = A
    M[..., :n, n:] = B
    M1, M2 = M[:, 0], M[:, 1]
    hh = h[:, None, None]
    # 4th-order Magnus: Ω = h/2 (M1 + M2) + (√3/12) h² [M2, M1]
    Om = 0.5 * hh * (M1 + M2) + (math.sqrt(3.0) / 12.0) * hh**2 * (M2 @ M1 - M1 @ M2)
    Phi = expm_multi(np.ascontiguousarray(Om, dtype=float))[0]
    return Phi[:, :n, :n].copy(), Phi[:, :n, n:].copy()


def held_feedforward(ref, timepts: NDArray) -> NDArray:
    """Feedforward held over each sample: ū_k = mean of u_d on [t_k, t_{k+1}].

    Two-point Gauss rule (error O(h⁴)). With the applied input ``ū_k + δu_k``
    held, the input deviation from ``u_d(t)`` that the ZOH model does not see
    is ``ū_k − u_d(t)``, of zero mean over the sample: its effect on
    ``s_{k+1}`` is O(h³) (holding ``u_d(t_k)`` instead would leave O(h²)).

    Parameters
    ----------
    ref : Reference
    timepts : ndarray, shape (K+1,)

    Returns
    -------
    ndarray, shape (K, m)
    """
    tp = np.asarray(timepts, dtype=float)
    h = np.diff(tp)
    tg = (tp[:-1, None] + _G2[None, :] * h[:, None]).ravel()
    ug = np.asarray(ref.input(tg), dtype=float).reshape(len(h), 2, -1)
    return ug.mean(axis=1)


def nullspace_bases(C: NDArray, n: int) -> NDArray:
    """Orthonormal bases (N, n, n − k) of the null spaces of C (N, k, n).

    From the SVD of each C; with k = 0 the identity. Raises ``ValueError``
    for linearly dependent rows (smallest singular value ≤ 1e-10 × largest).
    """
    C = np.asarray(C, dtype=float)
    N, k = C.shape[0], C.shape[1]
    if k == 0:
        return np.broadcast_to(np.eye(n), (N, n, n)).copy()
    _, sv, Vh = np.linalg.svd(C)
    bad = sv[:, -1] <= 1e-10 * sv[:, 0]
    if np.any(bad):
        raise ValueError(
            f"the constraint rows C(t) are linearly dependent at sample "
            f"{int(np.flatnonzero(bad)[0])} (singular values {sv[bad][0]})")
    return np.swapaxes(Vh[:, k:, :], 1, 2).copy()


def riccati_recursion(Ad: NDArray, Bd: NDArray, Qs: NDArray, Rs: NDArray,
                      Sf: NDArray) -> tuple[NDArray, NDArray]:
    """Backward discrete Riccati recursion in Joseph form (module docstring).

    Parameters
    ----------
    Ad, Bd : ndarray, shapes (K, n, n), (K, n, m)
    Qs : ndarray, shape (K, n, n)
        Stage weights (already multiplied by the step).
    Rs : ndarray, shape (m, m)
        Input weight (already multiplied by the step), positive definite.
    Sf : ndarray, shape (n, n)

    Returns
    -------
    K : ndarray, shape (K, m, n)
        Gains, ``δu_k = −K_k s_k``.
    S : ndarray, shape (K+1, n, n)
    """
    nK, n, m = Bd.shape
    S = np.empty((nK + 1, n, n))
    K = np.empty((nK, m, n))
    S[nK] = Sf
    for k in range(nK - 1, -1, -1):
        A, B, Sn = Ad[k], Bd[k], S[k + 1]
        BS = B.T @ Sn
        Kk = np.linalg.solve(Rs + BS @ B, BS @ A)
        Acl = A - B @ Kk
        Sk = Qs[k] + Kk.T @ Rs @ Kk + Acl.T @ Sn @ Acl
        S[k] = 0.5 * (Sk + Sk.T)
        K[k] = Kk
    return K, S


class DiscreteTVLQR:
    """Discrete-time finite-horizon TV-LQR on a sampled reference.

    Build one with :func:`discrete_tvlqr`. Calling it, ``u = dlqr(t, x)``,
    gives the tracking law ``u = ū_k − K_k s`` with ``s = error(x, x_d(t_k))``
    and the held feedforward ``ū_k`` (:func:`held_feedforward`) at a sample
    instant ``t = t_k`` (use it in :func:`~ltvgeo.simulate` with
    ``sample_time=dt``).

    Parameters
    ----------
    timepts : ndarray, shape (K+1,)
        The sample grid ``t0 + k dt``.
    gains : ndarray, shape (K, m, n)
        ``K_k`` on the full error s (python-control's sign).
    S : ndarray, shape (K+1, n, n)
        Cost-to-go matrices, ``J_k = s_kᵀ S_k s_k``.
    Ad, Bd : ndarray
        The ZOH model (:func:`zoh_discretize`) on the grid.
    Q, R, Qf : ndarray
        The (continuous-time) weights.
    coordinates : {"full", "reduced"}, optional
    bases : ndarray, shape (K+1, n, n − k), optional
        The orthonormal bases of N(C(t_k)) of reduced coordinates.
    plant, reference, ltv : optional
        What the design is along.
    convention : {"consistent", "paper"}, optional
        Error map of :meth:`__call__`.

    Attributes
    ----------
    dt : float
    feedforward : ndarray, shape (K, m) or None
        The held feedforward ``ū_k`` (None without a reference).
    """

    def __init__(self, timepts, gains, S, Ad, Bd, Q, R, Qf, *, coordinates="full",
                 bases=None, plant=None, reference=None, ltv=None,
                 convention="consistent"):
        self.timepts = np.asarray(timepts, dtype=float)
        self.dt = float(self.timepts[1] - self.timepts[0])
        self.gains, self.S, self.Ad, self.Bd = gains, S, Ad, Bd
        self.Q, self.R, self.Qf = Q, R, Qf
        self.coordinates = coordinates
        self.bases = bases
        self.plant, self.reference, self.ltv = plant, reference, ltv
        self.convention = convention
        self._xd = None
        self.feedforward = None if reference is None else held_feedforward(
            reference, self.timepts)

    @property
    def t_span(self) -> tuple[float, float]:
        """``(timepts[0], timepts[-1])``."""
        return float(self.timepts[0]), float(self.timepts[-1])

    def index(self, t: float) -> int:
        """Index k of the sample instant ``t = t_k``.

        Parameters
        ----------
        t : float

        Returns
        -------
        int

        Raises
        ------
        ValueError
            ``t`` is not a sample instant.
        """
        return sample_index(t, self.timepts, "DiscreteTVLQR")

    def gain(self, t: float) -> NDArray:
        """Gain ``K_k`` at the sample instant ``t = t_k``.

        Parameters
        ----------
        t : float
            A sample instant (at ``timepts[-1]`` the last gain is held).

        Returns
        -------
        ndarray, shape (m, n)
        """
        return self.gains[min(self.index(t), len(self.gains) - 1)]

    def __call__(self, t: float, x: ArrayLike) -> NDArray:
        """Applied input ``ū_k − K_k error(x, x_d(t_k))`` at ``t = t_k``.

        Parameters
        ----------
        t : float
            A sample instant.
        x : array_like, shape (nstates,) or (B, nstates)

        Returns
        -------
        ndarray, shape (m,) or (B, m)
        """
        if self.reference is None or self.plant is None:
            raise ValueError("this DiscreteTVLQR has no plant/reference to track")
        k = self.index(t)
        if self._xd is None:
            self._xd = np.asarray(self.reference.state(self.timepts), dtype=float)
        x = _checks.real_array(x, "x", shape=(..., self.plant.nstates), ndim=(1, 2))
        self.plant.space.validate(x, "x", tol=STATE_TOL)
        s = self.plant.space.error(x, self._xd[k], convention=self.convention,
                                    check=False)
        j = min(k, len(self.gains) - 1)
        return self.feedforward[j] - s @ self.gains[j].T

    def __repr__(self) -> str:
        t0, t1 = self.t_span
        n, m = self.gains.shape[2], self.gains.shape[1]
        return (f"<DiscreteTVLQR {len(self.gains)} steps of {self.dt:g} on "
                f"[{t0:g}, {t1:g}], {n} states, {m} inputs, {self.coordinates}>")


def sample_index(t: Any, timepts: NDArray, who: str) -> int:
    """Index k with ``t = timepts[k]`` (to SPAN_RTOL), else ``ValueError``."""
    t = _checks.real(t, "t")
    t0, dt = float(timepts[0]), float(timepts[1] - timepts[0])
    k = int(round((t - t0) / dt))
    tol = 1e-9 * dt + _checks.span_tol(t0, float(timepts[-1]))
    if k < 0 or k >= len(timepts) or abs(t - timepts[k]) > tol:
        raise ValueError(
            f"{who} runs at its sample instants t0 + k dt = {t0:g} + k {dt:g} "
            f"(k = 0..{len(timepts) - 1}), got t = {t:.10g}; in simulate, pass "
            f"sample_time={dt:g} (zero-order hold)")
    return k


def reduced_model(ltv, timepts, Ad, Bd, coordinates):
    """Bases N_k and the model in the chosen coordinates (``z = N_kᵀ s``)."""
    n = Ad.shape[1]
    if coordinates == "full" or not int(getattr(ltv, "nconstraint", 0)):
        return None, Ad, Bd
    Nb = nullspace_bases(ltv.constraint(timepts), n)
    NT = np.swapaxes(Nb, 1, 2)
    return Nb, NT[1:] @ Ad @ Nb[:-1], NT[1:] @ Bd


def discrete_tvlqr(ltv, Q: ArrayLike, R: ArrayLike, Qf: ArrayLike, dt: float, *,
                   coordinates: str = "full", convention: str = "consistent",
                   **kwargs) -> DiscreteTVLQR:
    """Discrete-time finite-horizon TV-LQR on the ZOH discretization of ``ltv``.

    Samples ``ltv`` on the grid ``t0 + k dt`` of its ``t_span``, discretizes
    it exactly (:func:`zoh_discretize`) and runs the backward Riccati
    recursion for the cost ``s_Kᵀ Qf s_K + Σ dt (sᵀ Q s + δuᵀ R δu)``
    (module docstring). As ``dt → 0`` the gains tend to those of
    :func:`~ltvgeo.finite_horizon_lqr` with the same weights, at first order.

    Parameters
    ----------
    ltv : LTVSystem
        Finite ``t_span``; ``plant`` and ``reference`` (set by
        :func:`~ltvgeo.variation_linearize`) make the result callable.
    Q : array_like (n, n)
        State weight per unit time, symmetric positive semidefinite.
    R : array_like (m, m)
        Input weight per unit time, symmetric positive definite.
    Qf : array_like (n, n)
        Terminal weight, symmetric positive semidefinite.
    dt : float
        Sample time; it must divide ``ltv.t_span``.
    coordinates : {"full", "reduced"}, optional
        For models with constraint rows: ``"reduced"`` poses the problem on
        ``z`` with ``s = N_k z`` (N_k an orthonormal basis of N(C(t_k))); the
        tables still act on the full s.
    convention : {"consistent", "paper"}, optional
        Error map used when the result is called as a controller.
    **kwargs
        Unknown keywords raise ``TypeError``.

    Returns
    -------
    DiscreteTVLQR

    Raises
    ------
    ValueError
        Bad weights (size, symmetry, definiteness), ``dt`` not dividing the
        span, unknown coordinates.
    TypeError
        Unknown keyword arguments.

    Examples
    --------
    >>> from ltvgeo import ltvsys
    >>> sys = ltvsys([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], t_span=(0, 20))
    >>> dlqr = discrete_tvlqr(sys, np.eye(2), np.eye(1), np.zeros((2, 2)), 0.01)
    >>> np.round(dlqr.gains[0], 2)      # near the continuous gain [1, √3]
    array([[0.99, 1.72]])
    """
    _checks.no_unknown(kwargs, "discrete_tvlqr()")
    check_ltv(ltv)
    _checks.choice(coordinates, "coordinates", _COORDINATES)
    check_convention(convention)
    n, m = int(ltv.nstates), int(ltv.ninputs)
    Q = _checks.weight(Q, "Q", n)
    R = _checks.weight(R, "R", m, definite=True)
    Qf = _checks.weight(Qf, "Qf", n)
    tp = sample_grid(ltv.t_span, dt, what="ltv.t_span")
    h = float(tp[1] - tp[0])
    Ad, Bd = zoh_discretize(ltv, tp)
    Nb, Ar, Br = reduced_model(ltv, tp, Ad, Bd, coordinates)
    if Nb is None:
        Qs = np.broadcast_to(h * Q, (len(Ad), n, n))
        K, S = riccati_recursion(Ad, Bd, Qs, h * R, Qf)
    else:
        NT = np.swapaxes(Nb, 1, 2)
        Kz, Sz = riccati_recursion(Ar, Br, h * (NT[:-1] @ Q @ Nb[:-1]), h * R,
                                   NT[-1] @ Qf @ Nb[-1])
        K, S = Kz @ NT[:-1], Nb @ Sz @ NT
    return DiscreteTVLQR(tp, K, S, Ad, Bd, Q, R, Qf, coordinates=coordinates,
                         bases=Nb, plant=getattr(ltv, "plant", None),
                         reference=getattr(ltv, "reference", None), ltv=ltv,
                         convention=convention)
