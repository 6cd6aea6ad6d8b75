"""Finite-horizon LQR along a reference: :func:`finite_horizon_lqr` and
:func:`create_tvlqr_iosystem`.

Minimises ``s(T)ᵀ Qf s(T) + ∫ sᵀ Q s + uᵀ R u dt`` for ``ṡ = A(t) s +
B(t) u`` on the horizon: the Riccati equation is solved backwards
(:mod:`ltvgeo.lqr.riccati`: modified-Magnus interval maps with Richardson
error control, or :func:`scipy.integrate.solve_ivp` for cross-checking),
optionally in the reduced coordinates of a constrained model
(:mod:`ltvgeo.lqr.reduced`), and stored as a :class:`FiniteHorizonLQR`
table with ``K = R⁻¹ Bᵀ S`` and the tracking law ``u = u_d - K s``
(python-control's and Drake's sign; Q, R, Qf are the paper's Q1, Q2, P_T,
Section V).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _checks
from . import reduced, riccati
from .riccati import Model, T, Weights, sym
from .table import FiniteHorizonLQR, check_plant, json_params

__all__ = ["finite_horizon_lqr", "create_tvlqr_iosystem"]

METHODS = ("magnus", "solve_ivp")
INTEGRATORS = ("Radau", "BDF", "LSODA", "RK45", "RK23", "DOP853")
#: range of rtol the solvers can deliver in double precision (see
#: finite_horizon_lqr: below 1e-12 the interval maps' round-off and the
#: error estimates themselves reach the requested accuracy)
RTOL_RANGE = (1e-12, 1e-2)
#: seconds before a solve shows a progress bar
PROGRESS_DELAY = 2.0


@dataclass
class _Problem:
    """A checked problem: the model, the weights and the horizon."""

    model: Model
    W: Weights
    R: NDArray
    scale: int
    t0: float
    t1: float
    timepts: NDArray | None
    rtol: float


def _check_ltv(ltv) -> tuple[int, int, tuple[float, float]]:
    need = ("A", "B", "nstates", "ninputs", "t_span")
    if ltv is None or not all(hasattr(ltv, a) for a in need) or not (
            callable(ltv.A) and callable(ltv.B)):
        raise TypeError(
            "ltv must be an LTVSystem (or have A(t), B(t), nstates, ninputs and "
            f"t_span), got {_checks._show(ltv)}")
    n = _checks.integer(ltv.nstates, "ltv.nstates", lo=1)
    m = _checks.integer(ltv.ninputs, "ltv.ninputs", lo=1)
    t_span = tuple(_checks.real(v, "ltv.t_span", finite=False) for v in ltv.t_span)
    return n, m, t_span


def _check_rtol(rtol) -> float:
    rtol = _checks.real(rtol, "rtol")
    lo, hi = RTOL_RANGE
    if not lo <= rtol <= hi:
        raise ValueError(
            f"rtol must lie in [{lo:g}, {hi:g}], got {rtol:g}: "
            + ("the Riccati maps are computed in double precision, each "
               "interval map loses ~1e-16 x e^(2 h |λ|) to round-off and the "
               "Richardson error estimates are themselves at that level, so "
               "a smaller error cannot be certified" if rtol < lo else
               "the error estimates are asymptotic and do not hold for such "
               "a loose tolerance"))
    return rtol


def _problem(ltv, Q, R, Qf, timepts, rtol, allow_indefinite) -> _Problem:
    n, m, t_span = _check_ltv(ltv)
    hint = "; pass allow_indefinite=True to use it anyway"
    Q = _checks.weight(Q, "Q", n, allow_indefinite=allow_indefinite, hint=hint)
    Qf = _checks.weight(Qf, "Qf", n, allow_indefinite=allow_indefinite, hint=hint)
    R = _checks.weight(R, "R", m, definite=True)
    # the problem (αQ, αR, αQf) has the solution αS and the same gains: solve
    # it with α = 4^k, max|αR| ~ 1 (an even power of 2 leaves every bit of
    # the solution as it is, balancing included; it only avoids overflow)
    k = -2 * int(np.round(np.log2(np.abs(R).max()) / 2.0))
    with np.errstate(all="ignore"):
        Rinv = sym(np.linalg.inv(np.ldexp(R, k)))
        W = Weights(np.ldexp(Q, k), Rinv, np.ldexp(Qf, k))
    if not all(np.isfinite(M).all() for M in (Rinv, W.Q, W.Qf)):
        raise ValueError(f"R⁻¹ overflows double precision (max|R| = "
                         f"{np.abs(R).max():.3g}, max|Q| = {np.abs(Q).max():.3g}):"
                         " the weights' ratio is too extreme")
    if timepts is None:
        t0, t1 = t_span
        if not (np.isfinite(t0) and np.isfinite(t1)):
            raise ValueError(f"ltv.t_span = {t_span} is unbounded: give timepts "
                             "or a finite t_span")
        if not t1 > t0:
            raise ValueError(f"horizon must have positive length, got {t_span}")
    else:
        timepts = _checks.time_grid(timepts, "timepts", t_span=t_span,
                                    what="ltv.t_span")
        t0, t1 = float(timepts[0]), float(timepts[-1])
    return _Problem(Model(ltv, n, m), W, R, k, t0, t1, timepts,
                    _check_rtol(rtol))


def finite_horizon_lqr(
    ltv, Q: ArrayLike, R: ArrayLike, Qf: ArrayLike,
    timepts: ArrayLike | None = None, *, method: str = "magnus",
    rtol: float = 1e-9, integrator: str = "Radau", atol: float | None = None,
    extrapolate: str = "error", allow_indefinite: bool = False,
    coordinates: str = "full", max_nodes: int = 100_000, progress: bool = True,
    tabulate: bool = True,
) -> FiniteHorizonLQR:
    """Finite-horizon LQR for ``ṡ = A(t) s + B(t) u`` on ``ltv.t_span``.

    Minimises ``s(T)ᵀ Qf s(T) + ∫ sᵀ Q s + uᵀ R u dt`` by solving
    ``-Ṡ = Q + AᵀS + SA - S B R⁻¹ Bᵀ S``, ``S(T) = Qf``; the gain is
    ``K = R⁻¹ Bᵀ S`` and the tracking law ``u = u_d - K s``
    (python-control's and Drake's sign: for an LTI system on a long
    horizon ``K(t0)`` is ``control.lqr(A, B, Q, R)[0]``).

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
        ``rtol``). With ``method="magnus"`` the values at user nodes do not
        depend on the user grid (intervals are subdivided internally); the
        accuracy *between* user nodes is that of cubic Hermite
        interpolation on the user grid (a warning says when it is poor).
    method : {"magnus", "solve_ivp"}
        Modified-Magnus Riccati maps (default, :mod:`ltvgeo.lqr.riccati`) or
        :func:`scipy.integrate.solve_ivp` on the half-vectorized S.
    rtol : float
        Target relative accuracy of S, between the nodes included (default
        1e-9), in [1e-12, 1e-2]: below 1e-12 double precision cannot
        certify the error; for ``"solve_ivp"`` it is the integrator's
        ``rtol``. The estimate reached is ``result.info["error_estimate"]``.
    integrator : {"Radau", "BDF", "LSODA", "RK45", "RK23", "DOP853"}
        ``solve_ivp`` method for ``method="solve_ivp"`` (the first three with
        the analytic Jacobian).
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
        coordinates of s; ``"reduced"`` on ``z`` with ``s = N(t) z`` (N an
        orthonormal basis of N(C(t))), weights ``Nᵀ Q N`` and ``Nᵀ Qf N``.
        The table still acts on the full s: ``K_s = K_z Nᵀ``,
        ``S_s = N S_z Nᵀ`` (``S_s Cᵀ = 0``, ``K_s Cᵀ = 0``; ``rtol`` then
        refers to this N(C) block). It needs an invariant N(C) (``C B = 0``,
        ``(C A + Ċ) N = 0``, checked at 17 times) and linearly independent
        constraint rows; the two choices agree on N(C) (docs, LQR page).
        Without constraint rows N = I and ``"reduced"`` returns the
        full-coordinate table.
    max_nodes : int
        Node budget of the ``"magnus"`` error control (default 100000).
    progress : bool
        Show a progress bar (tqdm) when a solve takes more than a few
        seconds (default True).
    tabulate : bool
        Solve on a checked table of the model (default True):
        ``ltv.tabulate(rtol=max(1e-12, 1e-3 rtol))`` (:meth:`LTVSystem.tabulate`,
        one pass of model samples; the solver's several samples per node
        then cost microseconds); the table's ``reference`` becomes a table
        too on first use (:attr:`FiniteHorizonLQR.reference`; smooth
        references only, a spline copy is kept as it is).
        Models without ``tabulate``, already tabulated models and unbounded
        spans are used as they are; ``False`` samples ``ltv`` directly.

    Returns
    -------
    FiniteHorizonLQR
        ``info`` holds ``internal_nodes``, ``error_estimate``,
        ``refinements``, ``model_samples`` and ``samples_per_node`` (samples
        the solver took of its model, the table when tabulated) and
        ``table_evaluations`` (evaluations of ``ltv`` to build the table;
        None when not tabulated).

    Warns
    -----
    RuntimeWarning
        The error control did not reach ``rtol`` within its refinement
        passes, or a user ``timepts`` is too coarse to interpolate S.

    Raises
    ------
    TypeError
        ``ltv`` is not an LTV model, a weight or an option of the wrong kind
        (complex weights included), unknown keyword arguments.
    ValueError
        Bad weights (shape, symmetry, definiteness, non-finite), bad grid or
        horizon, ``rtol`` out of range, S not positive semidefinite on the
        grid; for ``coordinates="reduced"``: a constraint subspace that is not
        invariant or dependent constraint rows.
    RuntimeError
        The error control needs more than ``max_nodes`` nodes (the message
        names the interval where the error is largest).
    FloatingPointError
        The Riccati solution blows up (the message names the time).

    Examples
    --------
    >>> import numpy as np
    >>> from ltvgeo.ltv import ltvsys
    >>> sys = ltvsys(np.array([[0.0, 1.0], [0.0, 0.0]]),
    ...              np.array([[0.0], [1.0]]), t_span=(0.0, 20.0))
    >>> lqr = finite_horizon_lqr(sys, np.eye(2), np.eye(1), np.zeros((2, 2)))
    >>> np.round(lqr.K(0.0), 6)        # the infinite-horizon gain [1, √3]
    array([[1.      , 1.732051]])

    With an invariant constraint ``s₃ = 0``, the reduced-coordinate table
    vanishes on the constrained direction:

    >>> con = ltvsys(np.diag([1.0, 0.0], 1), [[0.0], [1.0], [0.0]],
    ...              [[0.0, 0.0, 1.0]], t_span=(0.0, 20.0))
    >>> red = finite_horizon_lqr(con, np.ones((3, 3)) + np.eye(3), np.eye(1),
    ...                          np.eye(3), coordinates="reduced")
    >>> red.coordinates, np.round(red.S(0.0)[:, 2], 12)
    ('reduced', array([0., 0., 0.]))
    """
    method = _checks.choice(method, "method", METHODS)
    integrator = _checks.choice(integrator, "integrator", INTEGRATORS)
    extrapolate = _checks.choice(extrapolate, "extrapolate", ("error", "hold"))
    coordinates = _checks.choice(coordinates, "coordinates", ("full", "reduced"))
    _checks.positive(atol, "atol", allow_none=True)  # used by method="solve_ivp"
    max_nodes = _checks.integer(max_nodes, "max_nodes", lo=33)
    _check_ltv(ltv)
    tabulate = _checks.boolean(tabulate, "tabulate")
    reference = getattr(ltv, "reference", None)
    if tabulate:
        ltv = _tabulated(ltv, _check_rtol(rtol))
    prob = _problem(ltv, Q, R, Qf, timepts, rtol,
                    _checks.boolean(allow_indefinite, "allow_indefinite"))
    proj, resid = None, 0.0
    if coordinates == "reduced" and int(getattr(ltv, "nconstraint", 0)):
        n, m = prob.model.n, prob.model.m
        resid = reduced.check_invariance(ltv, prob.t0, prob.t1, n, m)

        def proj(t, A, dA):
            return reduced.projector_derivatives(ltv, t, A, dA, n)
    with _progress_bar(_checks.boolean(progress, "progress")) as bar:
        if method == "magnus":
            sol = _solve_magnus(prob, proj, max_nodes, bar)
        else:
            sol = _solve_ivp(prob, integrator, atol)
    _check_solution(prob, sol, allow_indefinite)
    info = {"internal_nodes": len(sol.fine), "error_estimate": sol.estimate,
            "refinements": sol.passes - 1, "coordinates": coordinates,
            "model_samples": prob.model.samples,
            "samples_per_node": prob.model.samples / len(sol.fine),
            "table_evaluations": (getattr(ltv, "table_info", None) or {}).get(
                "evaluations")}
    if coordinates == "reduced":
        info.update(constraint_rows=int(getattr(ltv, "nconstraint", 0)),
                    invariance_residual=resid)
    return _table(ltv, prob, sol, proj, info, method, integrator, extrapolate,
                  coordinates, reference, tabulate)


def _tabulated(ltv, rtol: float):
    """A checked table of the model, accurate to ``max(1e-12, 1e-3 rtol)``
    (its error then moves S by a small fraction of the solver's own)."""
    if getattr(ltv, "table", None) is None \
            and callable(getattr(ltv, "tabulate", None)) \
            and np.all(np.isfinite(ltv.t_span)):
        ltv = ltv.tabulate(rtol=max(1e-12, 1e-3 * rtol))
    return ltv


@dataclass
class _Solution:
    """S on the table grid ``tp`` (with A, B and dB/dt there) and on the
    internal grid ``fine`` ⊇ ``tp``."""

    tp: NDArray
    S: NDArray
    AB: tuple
    fine: NDArray
    S_fine: NDArray
    estimate: float | None
    passes: int


def _solve_magnus(prob: _Problem, proj, max_nodes: int, bar) -> _Solution:
    model, W = prob.model, prob.W
    tq = np.linspace(prob.t0, prob.t1, riccati._GRID_SAMPLES)
    Aq, Bq = model.sample(tq)
    grid = riccati.default_grid(Aq, Bq, tq, W, prob.rtol, max_nodes)
    d = riccati.balance(Bq[::8], W, prob.t1 - prob.t0)
    tp = prob.timepts
    if tp is not None:
        # internal grid: the user nodes plus the default grid's nodes that
        # are not within a quarter of a default step of a user node
        hg = np.diff(grid)
        near = np.searchsorted(tp, grid).clip(1, len(tp) - 1)
        gap = np.minimum(np.abs(grid - tp[near - 1]), np.abs(tp[near] - grid))
        hloc = np.concatenate([hg[:1], np.minimum(hg[1:], hg[:-1]), hg[-1:]])
        keep = (gap > 0.25 * hloc) & (grid > tp[0]) & (grid < tp[-1])
        grid = np.union1d(tp, grid[keep])
    samples = riccati.Samples(model)
    ms = riccati.solve_magnus(model, W, grid, prob.rtol, d=d, samples=samples,
                              proj=proj, max_nodes=max_nodes, progress=bar)
    if tp is None:
        AB = _node_model(ms.tp, ms.A, ms.B, ms.A3, ms.B3)
        return _Solution(ms.tp, ms.S, AB, ms.tp, ms.S, ms.estimate, ms.passes)
    idx = np.searchsorted(ms.tp, tp)
    AB = _node_model(tp, ms.A[idx], ms.B[idx], *samples.gauss(tp))
    return _Solution(tp, ms.S[idx], AB, ms.tp, ms.S, ms.estimate, ms.passes)


def _node_model(tp, A, B, A3, B3) -> tuple:
    """A, B, dA/dt, dB/dt, d²B/dt² at the nodes ``tp`` (from the samples at
    the nodes and at the Gauss points of the intervals)."""
    return (A, B, riccati.node_derivative(tp, A, A3),
            riccati.node_derivative(tp, B, B3),
            riccati.node_derivative(tp, B, B3, order=2))


def _solve_ivp(prob: _Problem, integrator: str, atol) -> _Solution:
    W = prob.W
    tp = prob.timepts
    if tp is None:
        tq = np.linspace(prob.t0, prob.t1, riccati._GRID_SAMPLES)
        tp = riccati.default_grid(*prob.model.sample(tq), tq, W, prob.rtol,
                                  10**7)
    if atol is None:
        atol = prob.rtol * 1e-3 * max(np.abs(W.Qf).max(), np.abs(W.Q).max(),
                                      1e-300)
    else:  # the solved problem's S is 2^scale S
        atol = float(np.ldexp(_checks.positive(atol, "atol"), prob.scale))
    S = riccati.solve_riccati_ivp(prob.model, W, tp, integrator, prob.rtol, atol)
    samples = riccati.Samples(prob.model)
    AB = _node_model(tp, *samples.nodes(tp), *samples.gauss(tp))
    return _Solution(tp, S, AB, tp, S, None, 1)


def _check_solution(prob: _Problem, sol: _Solution, allow_indefinite: bool):
    """Blow-up and definiteness checks on the computed grid."""
    W = prob.W
    scale = max(np.abs(W.Qf).max(), np.abs(W.Q).max() * (prob.t1 - prob.t0),
                1e-300)
    nrm = np.abs(sol.S_fine).max(axis=(1, 2))
    bad = ~np.isfinite(nrm) | (nrm > 1e12 * scale)
    if np.any(bad):
        k = min(np.nonzero(bad)[0].max() + 1, len(sol.fine) - 1)
        raise FloatingPointError(
            f"the Riccati solution blows up (finite escape) near t = "
            f"{sol.fine[k]:g}: |S| > 1e12 x the weights")
    if allow_indefinite or _psd_fast(sol.S, scale):
        return
    lam = np.linalg.eigvalsh(sol.S)
    tol = 1e-8 * np.maximum(np.abs(lam).max(axis=1), scale * 1e-12)
    neg = lam.min(axis=1) < -tol
    if np.any(neg):
        k = np.nonzero(neg)[0].max()
        raise ValueError(
            f"S(t) is not positive semidefinite at t = {sol.tp[k]:g} "
            f"(eigenvalue {lam[k].min():.3g}); the LTV data are inconsistent")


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


def _table(ltv, prob: _Problem, sol: _Solution, proj, info: dict, method: str,
           integrator: str, extrapolate: str, coordinates: str, reference,
           tabulate_reference: bool):
    """The gain table: S, K = R⁻¹ Bᵀ S and their first two time derivatives
    at the nodes, from the Riccati equation (projected for reduced
    coordinates)."""
    W, tp, S = prob.W, sol.tp, sol.S
    A, B, dA, dB, ddB = sol.AB
    G, dG = W.G(B), W.dG(B, dB)
    dS = riccati.rhs(A, G, W.Q, S)
    ddS = riccati.rhs_slope(A, dA, G, dG, W.Q, S, dS)
    K = W.Rinv @ T(B) @ S
    dK = W.Rinv @ (T(dB) @ S + T(B) @ dS)
    ddK = W.Rinv @ (T(ddB) @ S + 2.0 * T(dB) @ dS + T(B) @ ddS)
    S_fine = sol.S_fine
    if proj is not None:
        S, dS, ddS, K, dK, ddK = reduced.reduce_table(
            ltv, tp, (S, dS, ddS), (K, dK, ddK), A, dA, prob.model.n)
        if len(sol.fine) > len(tp):  # the internal solution, projected
            Pf = reduced.projector(ltv, sol.fine, prob.model.n)
            S_fine = Pf @ S_fine @ Pf
    plant = getattr(ltv, "plant", None)
    def unscale(M):  # the solved problem's S is 2^scale S
        return np.ldexp(M, -prob.scale)

    lqr = FiniteHorizonLQR(
        tp, unscale(S), unscale(dS), K, dK, unscale(W.Q), prob.R, unscale(W.Qf),
        ddS=unscale(ddS), ddK=ddK,
        state_labels=getattr(ltv, "state_labels", None),
        input_labels=getattr(ltv, "input_labels", None),
        params=json_params(getattr(plant, "params", None)) if plant is not None
        else {}, method=method if method == "magnus" else f"solve_ivp/{integrator}",
        extrapolate=extrapolate, plant=plant,
        reference=reference, info=info,
        coordinates=coordinates, tabulate_reference=tabulate_reference)
    if len(sol.fine) > len(tp):
        _check_user_grid(lqr, sol.fine, unscale(S_fine), prob.rtol)
    return lqr


def _check_user_grid(lqr, fine, Sall, rtol):
    """Warn when a user grid is too coarse to interpolate S between its nodes.

    The values at the user's nodes are exact (intervals are subdivided
    internally), but the table interpolates between them; near the stiff end
    of the horizon a coarse grid cannot follow S(t). The internal nodes give
    the interpolation error for free.
    """
    import warnings

    err = np.abs(lqr.S(fine) - Sall).max(axis=(1, 2))
    scale = np.abs(Sall).max()
    k = int(np.argmax(err))
    if err[k] > max(1e3 * rtol, 1e-6) * scale:
        warnings.warn(
            f"timepts is too coarse for the gain table: interpolating S between "
            f"the given nodes is off by {err[k] / scale:.2e} (relative) at t = "
            f"{fine[k]:g}; refine timepts there or pass timepts=None (adaptive "
            f"grid)", RuntimeWarning, stacklevel=4)


class _progress_bar:
    """A tqdm bar (counting Magnus intervals) shown after PROGRESS_DELAY s."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.bar = None

    def __enter__(self):
        if self.enabled:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=0, unit="interval", desc="finite_horizon_lqr",
                            delay=PROGRESS_DELAY, leave=False)
        return self.bar

    def __exit__(self, *exc: Any):
        if self.bar is not None:
            self.bar.close()
        return False


def create_tvlqr_iosystem(plant, lqr: FiniteHorizonLQR, reference=None, *,
                          name: str | None = None):
    """Tracking controller and closed loop, like ``control.create_statefbk_iosystem``.

    Parameters
    ----------
    plant : ManifoldSystem or compatible ``control.NonlinearIOSystem``
        Outputs its full state (named as its states).
    lqr : FiniteHorizonLQR
        Gain table for this plant (its error states and inputs must match
        the plant's, checked).
    reference : optional
        Default ``lqr.reference``.
    name : str, optional
        Name of the closed-loop system.

    Returns
    -------
    ctrl : control.NonlinearIOSystem
        ``lqr.controller(plant, reference)``: ``u = u_d - K s``.
    clsys : control.InterconnectedSystem
        Plant and controller; inputs ``d[i]``, an additive input disturbance
        (plant input = controller output + d; zero for nominal tracking);
        outputs the plant's outputs followed by the controller's u (named
        ``u_cmd[i]``... see ``clsys.output_labels``).

    Raises
    ------
    TypeError
        ``lqr`` is not a gain table, ``plant`` not a plant.
    ValueError
        Plant and table do not match (sizes or labels; both sides named).
    """
    import control

    if not isinstance(lqr, FiniteHorizonLQR):
        raise TypeError(f"lqr must be a FiniteHorizonLQR, got {_checks._show(lqr)}")
    check_plant(plant, lqr)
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
