"""Variation-based linear MPC: a sparse QP per sample on the LTV error model.

At each sample instant ``t_k = t_0 + k h`` of the reference grid the
controller measures the manifold error ``s = error(x, x_d(t_k))`` and solves

    minimise   Σ_{j<N} h (s_jᵀ Q s_j + δu_jᵀ R δu_j) + s_Nᵀ P_{k+N} s_N
    subject to s_{j+1} = A_d s_j + B_d δu_j      (exact ZOH along the reference)
               C s_j = 0                          (S² constraints, exactly)
               lo ≤ G (ū_{k+j} + δu_j) ≤ hi        (limits on the applied input)
               lo_s ≤ s_j ≤ hi_s                  (optional, on the error)

with the held feedforward ``ū_i`` = the mean of u_d over ``[t_i, t_i + h]``
(two-point Gauss rule), and applies ``u = ū_k + δu_0`` until the next
sample (zero-order hold). The terminal weight ``P_{k+N}`` is by default the
discrete TV-LQR's cost-to-go on the same model (:func:`discrete_tvlqr`),
computed once backwards from ``Qf`` at the end of the reference; with no
active limit the first move is then exactly the discrete TV-LQR's
(Bellman's principle). Past the end of the reference the horizon shrinks:
stages beyond it have the dynamics ``s_{j+1} = s_j``, no weight and no
input, so the fixed-size QP is the shrinking-horizon problem.

The S² constraint is kept by posing the QP in reduced coordinates
``s_j = N_{k+j} w_j`` (N an orthonormal basis of N(C(t_{k+j}))) and by
eliminating the predicted states (condensing, :mod:`.qp`): the predictions
satisfy ``C s = 0`` to round-off whatever the solver's tolerance, and the QP
has only the N m input corrections as variables. (Equality rows
``C s_j = 0`` on the full s hold only to the solver's primal tolerance,
and in full coordinates without them the discretization's tiny
non-invariance leaks in; both measured on the MPC docs page.) The measured
error is projected onto N(C(t_k)) first (for the consistent error map
``C s = O(|s|²)``), as the reduced-coordinates LQR does.

Everything that depends only on the reference — the discretization, the
bases, the terminal costs, the held feedforward, the input bounds and the
condensed QP matrices of every sample — is tabulated once on the grid; a
step reads its rows of these tables into the QP's fixed sparsity pattern
(:mod:`.qp`). At the last sample ``t_K`` (the end of the reference)
nothing is left to optimise and the correction is zero.

Failed solves (any status other than ``solved``/``solved inaccurate``) are
recorded and replaced by a fallback: the previous accepted plan shifted to
the current sample (``"shift"``) while it lasts, else the discrete TV-LQR's
move (``"lqr"``); either is clipped onto the input limits. The first
fallback of a controller warns (:class:`MPCFallbackWarning`); every step is
in :attr:`VariationMPC.records`.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _checks
from ..linearize import variation_linearize
from ..plant import ManifoldSystem
from ..spaces.base import check_convention
from .discrete import (
    STATE_TOL,
    check_ltv,
    discrete_tvlqr,
    held_feedforward,
    reduced_model,
    sample_grid,
    sample_index,
)
from .limits import InputLimits, check_order, input_limits, limit_vector
from .qp import SOLVERS, CondensedQP, condense, make_solver

__all__ = ["variation_mpc", "VariationMPC", "MPCPlan", "MPCStepRecord",
           "MPCFallbackWarning", "create_variation_mpc_iosystem"]

_TERMINALS = ("lqr", "none")


class MPCFallbackWarning(RuntimeWarning):
    """A QP solve failed and the MPC applied its fallback input."""


class MPCStepRecord(NamedTuple):
    """One control step of a :class:`VariationMPC` (times in seconds).

    Parameters
    ----------
    t : float
        Sample instant.
    k : int
        Its index on the reference grid.
    status : str
        The solver's status.
    iterations : int
    build_time : float
        Error map and the step's QP data.
    update_time : float
        The solver's value update and refactorization.
    solve_time : float
        Its iterations.
    fallback : str
        ``""`` (the QP solution was applied), ``"shift"`` or ``"lqr"``.
    """

    t: float
    k: int
    status: str
    iterations: int
    build_time: float
    update_time: float
    solve_time: float
    fallback: str


@dataclass
class MPCPlan:
    """The solution of one MPC step.

    Attributes
    ----------
    t : ndarray, shape (N+1,)
        Prediction times ``t_k … t_{k+N}`` (they may pass the reference's end).
    du : ndarray, shape (N, m)
        Input corrections δu_j (NaN where the solve failed).
    u : ndarray, shape (N, m)
        Planned applied inputs ``ū_{k+j} + δu_j``.
    s : ndarray, shape (N+1, n)
        Predicted errors, ``s[0]`` the (projected) measured one.
    u_applied : ndarray, shape (m,)
        The input applied now (limits included; the fallback's if it failed).
    status : str
    fallback : str
    """

    t: NDArray
    du: NDArray
    u: NDArray
    s: NDArray
    u_applied: NDArray
    status: str
    fallback: str


def _extend(X: NDArray, total: int, fill: NDArray) -> NDArray:
    """``X`` followed by copies of ``fill`` up to ``total`` entries."""
    out = np.empty((total,) + X.shape[1:])
    out[:len(X)] = X
    out[len(X):] = fill
    return out


def _state_bounds(bounds: Any, n: int, labels) -> tuple | None:
    if bounds is None:
        return None
    if not isinstance(bounds, (tuple, list)) or len(bounds) != 2:
        raise TypeError(f"state_bounds must be None or (lo, hi) on the error s, got "
                        f"{type(bounds).__name__}")
    lo, hi = (limit_vector(v, f"state_bounds {w}", n) for v, w in
              zip(bounds, ("lo", "hi")))
    check_order(lo, hi, "state_bounds", labels)
    bad = np.flatnonzero((lo > 0) | (hi < 0))
    if len(bad):
        i = int(bad[0])
        raise ValueError(f"state_bounds [{lo[i]:g}, {hi[i]:g}] on {labels[i]} exclude "
                         f"the reference (s = 0)")
    rows = np.flatnonzero(np.isfinite(lo) | np.isfinite(hi))
    return (lo[rows], hi[rows], rows) if len(rows) else None


class VariationMPC:
    """Variation-based linear MPC along a reference (see :func:`variation_mpc`).

    Call it as ``u = mpc(t, x)`` at the sample instants ``t0 + k dt`` (in
    :func:`~ltvgeo.simulate`, pass ``sample_time=mpc.dt``); :meth:`solve`
    returns the whole plan. Build it with :func:`variation_mpc`, which
    checks the arguments.

    Parameters
    ----------
    plant, ref, ltv
        The plant, reference and LTV error model.
    Q, R, Qf : ndarray
        Weights (checked).
    horizon : int
    dt : float
    limits : InputLimits or None
    sbounds : tuple or None
        ``(lo, hi, rows)`` of the finite state bounds.
    terminal : str or ndarray
    solver : str
    convention : str
    solver_options : dict or None
    warm_start : bool

    Attributes
    ----------
    reference : Reference
    timepts : ndarray, shape (K+1,)
        Sample instants of the reference grid.
    input_limits : InputLimits or None
    dlqr : DiscreteTVLQR
        The discrete TV-LQR on the same model (terminal cost, fallback).
    records : list of MPCStepRecord
        One per step since construction or :meth:`reset`.
    terminal, solver_name : str
    setup_time : dict
        Seconds spent once at construction: ``"model"`` (discretization,
        bases, discrete Riccati), ``"condense"`` (QP tables), ``"solver"``.
    """

    def __init__(self, plant, ref, ltv, Q, R, Qf, horizon, dt, limits, sbounds,
                 terminal, solver, convention, solver_options, warm_start):
        c0 = time.perf_counter()
        self.plant, self.reference, self.ltv = plant, ref, ltv
        self.horizon, self.input_limits = horizon, limits
        self.convention = convention
        self.solver_name, self.warm_start = solver, warm_start
        self.terminal = terminal if isinstance(terminal, str) else "matrix"
        self.timepts = sample_grid(ref.t_span, dt, what="the reference's t_span")
        self.dt = float(self.timepts[1] - self.timepts[0])
        self.dlqr = discrete_tvlqr(ltv, Q, R, Qf, self.dt, coordinates="reduced",
                                   convention=convention)
        self.Q, self.R, self.Qf = self.dlqr.Q, self.dlqr.R, self.dlqr.Qf
        c1 = time.perf_counter()
        self._tabulate(terminal, sbounds)
        c2 = time.perf_counter()
        self._setup_solver(solver_options)
        self.setup_time = {"model": c1 - c0, "condense": c2 - c1,
                           "solver": time.perf_counter() - c2}
        self.records: list[MPCStepRecord] = []
        self._plan = None
        self._warned = False

    # ------------------------------------------------------------------
    def _tabulate(self, terminal, sbounds) -> None:
        """Tables on the reference grid, extended past its end (module doc)."""
        N, h, d = self.horizon, self.dt, self.dlqr
        tp, K = self.timepts, len(self.timepts) - 1
        n, m = d.Ad.shape[1], d.Bd.shape[2]
        Nb, Ar, Br = reduced_model(self.ltv, tp, d.Ad, d.Bd, "reduced")
        T = np.broadcast_to(np.eye(n), (K + 1, n, n)) if Nb is None else Nb
        nz = T.shape[2]
        self.n, self.m, self.nz = n, m, nz
        TT = np.swapaxes(T, 1, 2)
        self._T = _extend(T, K + N + 1, T[-1])
        self._TT = np.swapaxes(self._T, 1, 2)
        self._Abar = _extend(Ar, K + N, np.eye(nz))
        self._Bbar = _extend(Br, K + N, np.zeros((nz, m)))
        W = h * (TT @ self.Q @ T)
        S_end = TT[-1] @ self.Qf @ T[-1]
        if isinstance(terminal, str) and terminal == "lqr":
            Pt = TT @ d.S @ T
        elif isinstance(terminal, str):  # "none"
            Pt = W.copy()
        else:
            Pt = TT @ terminal @ T
        Pt[-1] = S_end
        Wx = _extend(W[:K], K + N + 1, np.zeros((nz, nz)))
        Ptx = _extend(Pt, K + N + 1, S_end)
        ub = held_feedforward(self.reference, tp)
        self._ubar = _extend(ub, K + N, ub[-1])
        self._xd = np.asarray(self.reference.state(tp), dtype=float)
        lim = self.input_limits
        if lim is not None:
            self._check_feedforward(lim)
            Gu = self._ubar @ lim.G.T
            self._lo_in, self._hi_in = lim.lo - Gu, lim.hi - Gu
        self._sb = sbounds
        Trows = None if sbounds is None else self._T[:, sbounds[2], :]
        H, F, S, D = condense(self._Abar, self._Bbar, Wx, Ptx, h * self.R, N, K + 1,
                              Trows)
        self.qp = CondensedQP(H, F, S, D, N, m,
                              None if lim is None else lim.G)

    def _check_feedforward(self, lim: InputLimits) -> None:
        K = len(self.timepts) - 1
        ud = np.asarray(self.reference.input(self.timepts), dtype=float)
        for what, U, times in (("u_d(t)", ud, self.timepts),
                               ("the held feedforward (mean of u_d over a sample)",
                                self._ubar[:K], self.timepts[:-1])):
            Y = U @ lim.G.T
            bad = (Y < lim.lo) | (Y > lim.hi)
            if bad.any():
                k, r = (int(v) for v in np.argwhere(bad)[0])
                raise ValueError(
                    f"the reference violates input_bounds: {what} at t = "
                    f"{times[k]:g} has {lim.names[r]} = {Y[k, r]:.6g} outside "
                    f"[{lim.lo[r]:g}, {lim.hi[r]:g}] (e.g. hover thrust outside the "
                    f"limits); widen the limits or slow the reference")

    def _setup_solver(self, options) -> None:
        qp = self.qp
        self._l = np.zeros(qp.nrow)
        self._u = np.zeros(qp.nrow)
        if self._sb is not None:
            r0, r1, _ = qp.groups[1]
            self._lo_s = np.tile(self._sb[0], self.horizon)
            self._hi_s = np.tile(self._sb[1], self.horizon)
        q = self._bounds(0, np.zeros(self.nz))
        P, A = qp.matrices(0)
        self.solver = make_solver(self.solver_name, P, A, q, self._l, self._u,
                                  options)

    def _bounds(self, k: int, w0: NDArray) -> NDArray:
        """l, u of sample k in place; returns the linear cost term q."""
        N, qp = self.horizon, self.qp
        if self.input_limits is not None:
            r0, r1, _ = qp.groups[0]
            self._l[r0:r1] = self._lo_in[k:k + N].ravel()
            self._u[r0:r1] = self._hi_in[k:k + N].ravel()
        if self._sb is not None:
            r0, r1, _ = qp.groups[1]
            off = qp.D[k] @ w0
            self._l[r0:r1] = self._lo_s - off
            self._u[r0:r1] = self._hi_s - off
        return qp.F[k] @ w0

    # ------------------------------------------------------------------
    @property
    def t_span(self) -> tuple[float, float]:
        """The reference grid's span."""
        return float(self.timepts[0]), float(self.timepts[-1])

    def error(self, t: float, x: ArrayLike) -> NDArray:
        """Measured error at the sample instant t, projected onto N(C(t)).

        Parameters
        ----------
        t : float
            A sample instant.
        x : array_like, shape (nstates,)

        Returns
        -------
        ndarray, shape (n,)
        """
        k = sample_index(t, self.timepts, "variation_mpc")
        return self._T[k] @ self._coords(k, x)

    def _coords(self, k: int, x) -> NDArray:
        x = _checks.real_array(x, "x", shape=(self.plant.nstates,),
                               what=f"state of {self.plant.space}")
        self.plant.space.validate(x, "x", tol=STATE_TOL)
        s = self.plant.space.error(x, self._xd[k], convention=self.convention,
                                    check=False)
        return self._TT[k] @ s

    def solve(self, t: float, x: ArrayLike) -> MPCPlan:
        """Solve the MPC step at the sample instant ``t`` from the state ``x``.

        Parameters
        ----------
        t : float
            A sample instant ``t0 + k dt`` (ValueError otherwise).
        x : array_like, shape (nstates,)
            Plant state.

        Returns
        -------
        MPCPlan
            With the predicted errors (a forward pass of the model).
        """
        k, w0, du, u0, status, fallback = self._step(t, x)
        N = self.horizon
        w = np.empty((N + 1, self.nz))
        w[0] = w0
        if np.isfinite(du).all():
            for j in range(N):
                w[j + 1] = self._Abar[k + j] @ w[j] + self._Bbar[k + j] @ du[j]
        else:
            w[1:] = np.nan
        s = (self._T[k:k + N + 1] @ w[..., None])[..., 0]
        ub = self._ubar[k:k + N]
        tt = self.timepts[0] + self.dt * np.arange(k, k + N + 1)
        return MPCPlan(tt, du, ub + du, s, u0, status, fallback)

    def _step(self, t, x):
        """One control step: (k, w0, δu plan, applied u, status, fallback)."""
        c0 = time.perf_counter()
        k = sample_index(t, self.timepts, "variation_mpc")
        w0 = self._coords(k, x)
        q = self._bounds(k, w0)
        Px, Ax = self.qp.values(k)
        x0 = y0 = None
        prev = self._plan
        if self.warm_start and prev is not None and prev[0] == k - 1:
            x0, y0 = self.qp.shift(prev[1], prev[2])
        c1 = time.perf_counter()
        res = self.solver.solve(Px, Ax, q, self._l, self._u, x0, y0)
        N, m = self.horizon, self.m
        ub0 = self._ubar[k]
        fallback = ""
        if res.ok and np.all(np.isfinite(res.x)):
            du = res.x.reshape(N, m)
            self._plan = (k, res.x, res.y, du)
            u0 = ub0 + du[0]
        else:
            du = np.full((N, m), np.nan)
            prev = self._plan
            if prev is not None and 0 < k - prev[0] < N:
                fallback, u0 = "shift", ub0 + prev[3][k - prev[0]]
            else:
                K = len(self.dlqr.gains)
                s0 = self._T[k] @ w0
                fallback, u0 = "lqr", ub0 - self.dlqr.gains[min(k, K - 1)] @ s0
            self._warn(t, res.status, fallback)
        if self.input_limits is not None:
            u0 = self.input_limits.clip(u0)
        self.records.append(MPCStepRecord(float(t), k, res.status, res.iterations,
                                          c1 - c0, res.update_time,
                                          res.solve_time, fallback))
        return k, w0, du, u0, res.status, fallback

    def _warn(self, t, status, fallback) -> None:
        if not self._warned:
            self._warned = True
            warnings.warn(
                f"variation_mpc: the QP at t = {t:g} returned status {status!r}; "
                f"applied the fallback {fallback!r}. Later failures are recorded "
                f"in mpc.records without a warning.", MPCFallbackWarning,
                stacklevel=4)

    def __call__(self, t: float, x: ArrayLike) -> NDArray:
        """Applied input ``u`` at the sample instant ``t`` (limits included).

        Parameters
        ----------
        t : float
            A sample instant ``t0 + k dt``.
        x : array_like, shape (nstates,)

        Returns
        -------
        ndarray, shape (m,)
        """
        return self._step(t, x)[3]

    def reset(self) -> None:
        """Forget the warm start, the records and the fallback warning."""
        self.records = []
        self._plan = None
        self._warned = False

    def history(self) -> dict[str, NDArray]:
        """The records as arrays.

        Returns
        -------
        dict of str to ndarray
            Keyed by the fields of :class:`MPCStepRecord`.
        """
        cols = list(zip(*self.records)) if self.records else [()] * 8
        return {f: np.asarray(c) for f, c in zip(MPCStepRecord._fields, cols)}

    def __repr__(self) -> str:
        t0, t1 = self.t_span
        return (f"<VariationMPC N={self.horizon}, dt={self.dt:g} on [{t0:g}, {t1:g}],"
                f" {self.n} errors ({self.nz} on N(C)), {self.m} inputs, solver "
                f"{self.solver_name!r}, {len(self.records)} steps recorded>")


def variation_mpc(plant, ref, Q: ArrayLike, R: ArrayLike, horizon: int, dt: float, *,
                  input_bounds: Any = None, state_bounds: Any = None,
                  terminal: Any = "lqr", solver: str = "osqp",
                  Qf: ArrayLike | None = None, convention: str = "consistent", ltv=None,
                  solver_options: dict | None = None, warm_start: bool = True,
                  **kwargs) -> VariationMPC:
    """Variation-based linear MPC with input and state limits (module docstring).

    Parameters
    ----------
    plant : ManifoldSystem
    ref : Reference
        Its ``t_span`` must be a whole number of samples ``dt``.
    Q : array_like (n, n)
        Error weight per unit time (n = ``plant.space.nerror``), PSD.
    R : array_like (m, m)
        Input weight per unit time, positive definite.
    horizon : int
        Prediction horizon N ≥ 1 (samples).
    dt : float
        Sample time (the controller's rate).
    input_bounds : None, (lo, hi), (G, lo, hi) or InputLimits, optional
        Limits on the *applied* input: ``lo ≤ u ≤ hi`` or ``lo ≤ G u ≤ hi``
        (G square invertible; e.g. :func:`~ltvgeo.mpc.rotor_thrust_limits`);
        scalars broadcast, ``±inf`` for none. The reference input must
        satisfy them.
    state_bounds : None or (lo, hi), optional
        Bounds on the predicted error s (length n, ``±inf`` for none,
        ``lo ≤ 0 ≤ hi``), imposed on s_1 … s_N; hard constraints (an
        infeasible QP triggers the fallback).
    terminal : {"lqr", "none"} or array_like (n, n), optional
        Terminal weight of the horizon: the discrete TV-LQR cost-to-go
        (default: without active limits the MPC is that LQR), the stage
        weight only, or a fixed matrix. At the end of the reference it is
        always ``Qf``.
    solver : {"osqp", "piqp"}, optional
    Qf : array_like (n, n), optional
        Weight on the error at the end of the reference (default ``Q``).
    convention : {"consistent", "paper"}, optional
        Error map of the measured state.
    ltv : LTVSystem, optional
        The error model (default ``variation_linearize(plant, ref)``).
    solver_options : dict, optional
        Solver settings (OSQP: ``eps_abs``, ``eps_rel``, ``max_iter``,
        ``polishing``, ``time_limit`` …; defaults in
        ``ltvgeo.mpc.qp.OSQPSolver``).
    warm_start : bool, optional
        Start each solve from the previous solution shifted by one sample.
    **kwargs
        Unknown keywords raise ``TypeError``.

    Returns
    -------
    VariationMPC
        Callable ``u = mpc(t, x)``; use it in :func:`~ltvgeo.simulate` with
        ``sample_time=dt``.

    Raises
    ------
    TypeError
        Wrong kinds of arguments, unknown keywords.
    ValueError
        Infeasible bounds (``lo > hi``, a reference outside the limits),
        ``horizon < 1``, ``dt`` not dividing the reference span, weights of
        the wrong size or not (semi)definite.
    ImportError
        The solver's package is missing (``pip install "ltvgeo[mpc]"``).

    Examples
    --------
    >>> import numpy as np, ltvgeo as lg
    >>> from ltvgeo.paper import paper_case
    >>> case = paper_case("pendulum3d", horizon=1.0)
    >>> mpc = lg.variation_mpc(case.plant, case.reference, case.Q, case.R,
    ...                        horizon=10, dt=0.02, input_bounds=(-2.0, 2.0))
    >>> x0 = case.reference.state(0.0)
    >>> bool(np.abs(mpc(0.0, x0)).max() < 1e-6)      # on the reference: u = u_d = 0
    True
    """
    _checks.no_unknown(kwargs, "variation_mpc()")
    if not isinstance(plant, ManifoldSystem):
        raise TypeError(f"plant must be a ManifoldSystem, got {type(plant).__name__}")
    _check_reference(ref, plant)
    horizon = _checks.integer(horizon, "horizon", lo=1)
    _checks.positive(dt, "dt")
    _checks.choice(solver, "solver", tuple(SOLVERS))
    _checks.boolean(warm_start, "warm_start")
    check_convention(convention)
    n, m = plant.space.nerror, plant.ninputs
    Q = _checks.weight(Q, "Q", n)
    Qf = Q if Qf is None else _checks.weight(Qf, "Qf", n)
    if isinstance(terminal, str):
        _checks.choice(terminal, "terminal", _TERMINALS)
    else:
        terminal = _checks.weight(terminal, "terminal", n)
    if solver_options is not None and not isinstance(solver_options, dict):
        raise TypeError(f"solver_options must be a dict, got "
                        f"{type(solver_options).__name__}")
    limits = input_limits(input_bounds, m, plant.input_labels)
    sb = _state_bounds(state_bounds, n, plant.space.error_labels)
    grid = sample_grid(ref.t_span, dt, what="the reference's t_span")
    _check_qp_size(horizon, m, len(grid), sb)
    if ltv is None:
        ltv = variation_linearize(plant, ref)
    else:
        check_ltv(ltv)
    return VariationMPC(plant, ref, ltv, Q, R, Qf, horizon, dt, limits, sb,
                        terminal, solver, convention, solver_options, warm_start)


def _check_reference(ref, plant) -> None:
    """TypeError unless ``ref`` is a reference; ValueError unless it is the
    plant's (sizes, state names)."""
    from ..reference import Reference
    from ..reference.core import check_plant

    if not (hasattr(ref, "t_span") and callable(getattr(ref, "state", None))
            and callable(getattr(ref, "input", None))):
        raise TypeError(f"ref must be a Reference (with t_span, state(t) and "
                        f"input(t)), got {_checks._show(ref)}")
    if isinstance(ref, Reference):
        check_plant(ref, plant)


#: Memory budget of the condensed QP tables (:mod:`ltvgeo.mpc.qp`).
MAX_QP_BYTES = 2 ** 30


def _check_qp_size(horizon: int, m: int, nk: int, sbounds) -> None:
    """ValueError, before any computing, if the condensed tables (K + 1
    dense (N m)² blocks, and the state-bound rows) exceed MAX_QP_BYTES."""
    r = 0 if sbounds is None else len(sbounds[2])
    nbytes = 8.0 * nk * (horizon * m) * (horizon * m + horizon * r)
    if nbytes > MAX_QP_BYTES:
        raise ValueError(
            f"horizon = {horizon} is too long for this reference: the condensed "
            f"QP tables of its {nk} samples need {nbytes / 2**30:.3g} GiB (> "
            f"{MAX_QP_BYTES / 2**30:g} GiB; (K + 1)(N m)² floats); shorten the "
            f"horizon, or use a larger dt")


def create_variation_mpc_iosystem(mpc: VariationMPC, *, name: str | None = None):
    """The MPC as a discrete-time python-control system (like
    ``control.create_mpc_iosystem``).

    A static ``control.NonlinearIOSystem`` with ``dt = mpc.dt``: inputs the
    plant state (named as the plant's states), outputs the applied input
    (named as the plant's inputs), output function ``mpc(t, x)``.
    :func:`~ltvgeo.simulate` accepts it (with ``sample_time=mpc.dt``), and so
    does :func:`control.input_output_response` on the sample times.

    Parameters
    ----------
    mpc : VariationMPC
    name : str, optional
        System name (default ``"variation_mpc"``).

    Returns
    -------
    control.NonlinearIOSystem
    """
    import control

    if not isinstance(mpc, VariationMPC):
        raise TypeError(f"mpc must be a VariationMPC, got {type(mpc).__name__}")

    def outfcn(t, x, u, params):
        return mpc(t, u)

    return control.nlsys(None, outfcn, inputs=list(mpc.plant.state_labels),
                         outputs=list(mpc.plant.input_labels), dt=mpc.dt,
                         name=name or "variation_mpc")
