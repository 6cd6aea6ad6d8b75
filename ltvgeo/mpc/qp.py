"""The condensed horizon QP of the variation MPC, tabulated along the
reference, and the sparse QP solvers behind it.

Condensing
----------
For one MPC step at sample k with horizon N, stage coordinates w (size nz),
the model ``w_{j+1} = Ā_{k+j} w_j + B̄_{k+j} δu_j`` and the cost
``Σ_{j=1..N} w_jᵀ W_{k+j} w_j + Σ_j δu_jᵀ (hR) δu_j`` (``W_{k+N}`` the terminal
weight), eliminating the predicted states leaves a QP in
``δu = (δu_0, …, δu_{N−1})`` only::

    minimise ½ δuᵀ H_k δu + (F_k w_0)ᵀ δu

with, for l ≤ j (the backward sweep of the cost, the forward sweep of the
input's effect)::

    M_N = W_{k+N},  M_j = W_{k+j} + Ā_{k+j}ᵀ M_{j+1} Ā_{k+j}
    Γ_{j,l} = Ā_{k+j} ⋯ Ā_{k+l+1} B̄_{k+l}          (effect of δu_l on w_{j+1})
    H_{lj} = Γ_{j,l}ᵀ M_{j+1} B̄_{k+j} + δ_{lj} hR,   F_l = B̄_{k+l}ᵀ M_{l+1} Φ_{l+1,0}

(``Φ_{j,0} = Ā_{k+j−1} ⋯ Ā_k``). The predictions are then exact
functions of δu (no equality constraint left to a solver's tolerance), and
the QP is small (N m variables) and dense. H, F and the state-bound rows
depend only on the reference, so they are computed once for every sample
k, vectorized over k, and stored in the solver's CSC order: a control step
only copies a row of each table, forms ``F_k w_0`` and the bounds, and
calls the solver. Memory: ``(K + 1) (N m)² / 2`` floats for H (13 MB for
the quadrotor-load at N = 20 over 500 samples).

Constraints: ``lo − G ū_{k+j} ≤ G δu_j ≤ hi − G ū_{k+j}`` (block diagonal,
constant values) and ``lo_s − D_j w_0 ≤ T_rows Γ δu ≤ hi_s − D_j w_0`` for
state bounds (dense block lower triangular, tabulated).

Solvers
-------
:class:`OSQPSolver` (ADMM, OSQP ≥ 1.0): set up once on the fixed pattern;
each step calls ``update(Px=, q=, l=, u=)`` (and ``Ax=`` with state bounds)
— values only, a numeric refactorization, never a new setup — warm-starts
with the previous solution shifted by one stage, and solves.
:class:`PIQPSolver` (proximal interior point, PIQP, dense backend) takes
the same data (for the comparison on the benchmark).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

__all__ = ["condense"]


def _upper_csc(n: int) -> tuple[NDArray, NDArray]:
    """Row and column indices of a dense upper triangle in CSC order."""
    col, row = np.tril_indices(n)  # sorted by col, then row; row <= col
    return row, col


def condense(Abar: NDArray, Bbar: NDArray, W: NDArray, Pt: NDArray, Rh: NDArray,
             N: int, nk: int, Trows: NDArray | None = None):
    """Condensed QP data for every sample k = 0..nk−1 (module docstring).

    Parameters
    ----------
    Abar, Bbar : ndarray, shapes (nk + N − 1, nz, nz), (nk + N − 1, nz, m)
        Stage model by absolute sample index.
    W, Pt : ndarray, shape (nk + N, nz, nz)
        Stage and terminal weights by absolute index of the weighted state.
    Rh : ndarray, shape (m, m)
        Input weight times the step.
    N, nk : int
        Horizon and number of samples.
    Trows : ndarray, shape (nk + N, r, nz), optional
        State-bound rows on w by absolute index.

    Returns
    -------
    H : ndarray, shape (nk, N m, N m)
    F : ndarray, shape (nk, N m, nz)
    S : ndarray, shape (nk, N r, N m) or None
        State-bound rows on δu (block lower triangular).
    D : ndarray, shape (nk, N r, nz) or None
        Their dependence on w_0.
    """
    nz, m = Bbar.shape[1], Bbar.shape[2]

    def At(j):
        return Abar[j:j + nk]

    def Bt(j):
        return Bbar[j:j + nk]

    def T_(X):
        return np.swapaxes(X, -1, -2)

    M = [None] * (N + 1)
    M[N] = Pt[N:N + nk]
    for j in range(N - 1, 0, -1):
        M[j] = W[j:j + nk] + T_(At(j)) @ M[j + 1] @ At(j)
    MB = [M[j + 1] @ Bt(j) for j in range(N)]
    H = np.zeros((nk, N * m, N * m))
    r = 0 if Trows is None else Trows.shape[1]
    S = None if Trows is None else np.zeros((nk, N * r, N * m))
    for l in range(N):
        G = Bt(l)  # Γ_{l,l}
        for j in range(l, N):
            H[:, l * m:(l + 1) * m, j * m:(j + 1) * m] = T_(G) @ MB[j]
            if S is not None:
                S[:, j * r:(j + 1) * r, l * m:(l + 1) * m] = Trows[j + 1:j + 1 + nk] @ G
            if j + 1 < N:
                G = At(j + 1) @ G
        H[:, l * m:(l + 1) * m, l * m:(l + 1) * m] += Rh
    F = np.empty((nk, N * m, nz))
    D = None if Trows is None else np.empty((nk, N * r, nz))
    Phi = At(0)  # Φ_{1,0}
    for l in range(N):
        F[:, l * m:(l + 1) * m] = T_(MB[l]) @ Phi
        if D is not None:
            D[:, l * r:(l + 1) * r] = Trows[l + 1:l + 1 + nk] @ Phi
        if l + 1 < N:
            Phi = At(l + 1) @ Phi
    return H, F, S, D


class CondensedQP:
    """Fixed-pattern tables of the condensed QP of every sample.

    Parameters
    ----------
    H, F, S, D : ndarray
        From :func:`condense`.
    N, m : int
        Horizon and inputs.
    G : ndarray (p, m) or None
        Input-limit rows.
    """

    def __init__(self, H, F, S, D, N: int, m: int, G=None):
        self.N, self.m = N, m
        self.nvar = N * m
        nk = H.shape[0]
        rows, cols = _upper_csc(self.nvar)
        self.P_pattern = sp.csc_matrix(
            (np.ones(len(rows)), (rows, cols)), shape=(self.nvar, self.nvar))
        self.P_pattern.sort_indices()
        self.Ptab = np.ascontiguousarray(H[:, rows, cols])
        self.F = F
        self.D = D
        p = 0 if G is None else G.shape[0]
        r = 0 if S is None else S.shape[1] // N
        self.p, self.r = p, r
        self.groups = [(0, N * p, p), (N * p, N * (p + r), r)]
        self.nrow = N * (p + r)
        blocks = []
        if p:
            blocks.append(sp.block_diag([G] * N, format="csc"))
        if r:
            # lower block triangle with explicit entries (zeros included)
            lower = np.kron(np.tril(np.ones((N, N))), np.ones((r, m)))
            blocks.append(sp.csc_matrix(lower))
        if blocks:
            A = sp.vstack(blocks, format="csc")
        else:
            A = sp.csc_matrix((0, self.nvar))
        A.sort_indices()
        self.A_pattern = A
        self.Atab = None
        if r:
            # values per sample in A's CSC order: constant G part, tabulated S
            Gvals = sp.block_diag([G] * N, format="csc") if p else None
            full = np.zeros((nk, self.nrow, self.nvar))
            if p:
                full[:, :N * p] = Gvals.toarray()
            full[:, N * p:] = S
            ri, ci = _csc_entries(A)
            self.Atab = np.ascontiguousarray(full[:, ri, ci])

    def values(self, k: int):
        """(Px, Ax or None) of sample k (views of the tables)."""
        return self.Ptab[k], None if self.Atab is None else self.Atab[k]

    def matrices(self, k: int) -> tuple[sp.csc_matrix, sp.csc_matrix]:
        """P (upper triangle) and A of sample k as CSC matrices."""
        P = self.P_pattern.copy()
        P.data = self.Ptab[k].copy()
        A = self.A_pattern.copy()
        if self.Atab is not None:
            A.data = self.Atab[k].copy()
        return P, A

    def shift(self, x: NDArray, y: NDArray) -> tuple[NDArray, NDArray]:
        """Primal and dual guesses for the next sample: one stage earlier,
        the last stage repeated."""
        m = self.m
        xs = np.concatenate([x[m:], x[-m:]])
        ys = np.empty_like(y)
        for r0, r1, s in self.groups:
            if r1 > r0:
                ys[r0:r1 - s] = y[r0 + s:r1]
                ys[r1 - s:r1] = y[r1 - s:r1]
        return xs, ys


def _csc_entries(A: sp.csc_matrix) -> tuple[NDArray, NDArray]:
    """Row and column of each stored entry, in CSC data order."""
    cols = np.repeat(np.arange(A.shape[1]), np.diff(A.indptr))
    return A.indices.copy(), cols


@dataclass
class QPResult:
    """Outcome of one solve (times in seconds)."""

    x: NDArray
    y: NDArray
    status: str
    ok: bool
    iterations: int
    update_time: float
    solve_time: float


class OSQPSolver:
    """OSQP set up once on the fixed pattern; values updated between steps.

    ``settings`` are OSQP settings; the defaults here are ``eps_abs =
    eps_rel = 1e-4``, ``check_termination=5``, ``adaptive_rho_interval=25``,
    ``warm_starting=True``, ``polishing=False``, ``max_iter=4000``,
    ``verbose=False`` (chosen on ``benchmarks/bench_mpc.py``: they cut the
    99th percentile of the iterations in saturated phases about threefold
    against OSQP's defaults at a median first-move error of ~1e-5 relative;
    OSQP prints a polishing message even with ``verbose=False``). Accepted
    statuses: ``"solved"`` and ``"solved inaccurate"`` (recorded as such).
    """

    name = "osqp"
    DEFAULTS = dict(eps_abs=1e-4, eps_rel=1e-4, check_termination=5,
                    adaptive_rho_interval=25, warm_starting=True, polishing=False,
                    max_iter=4000, verbose=False)
    OK = ("solved", "solved inaccurate")

    def __init__(self, P, A, q, l, u, settings=None):
        import osqp

        opts = dict(self.DEFAULTS)
        opts.update(settings or {})
        self.prob = osqp.OSQP()
        self.prob.setup(P, q, A, l, u, **opts)

    def solve(self, Px, Ax, q, l, u, x0=None, y0=None) -> QPResult:
        t0 = time.perf_counter()
        if Ax is None:
            self.prob.update(Px=Px, q=q, l=l, u=u)
        else:
            self.prob.update(Px=Px, Ax=Ax, q=q, l=l, u=u)
        if x0 is not None:
            self.prob.warm_start(x=x0, y=y0)
        t1 = time.perf_counter()
        res = self.prob.solve(raise_error=False)
        t2 = time.perf_counter()
        status = str(res.info.status)
        return QPResult(res.x, res.y, status, status in self.OK, int(res.info.iter),
                        t1 - t0, t2 - t1)


class PIQPSolver:
    """PIQP (proximal interior point, dense backend) on the same data; the
    limit rows as ``h_l ≤ G x ≤ h_u``. Interior-point methods gain little
    from warm starts: the guesses are ignored."""

    name = "piqp"
    OK = ("solved",)

    def __init__(self, P, A, q, l, u, settings=None):
        import piqp

        self.solver = piqp.DenseSolver()
        self.solver.settings.verbose = False
        for k, v in (settings or {}).items():
            setattr(self.solver.settings, k, v)
        self._P = P.toarray()
        self._P = self._P + np.triu(self._P, 1).T
        self._iu = _csc_entries(P)
        self._G = A.toarray()
        self._ia = _csc_entries(A)
        self._rows = A.shape[0]
        self.solver.setup(self._P, q, None, None, *self._ineq(l, u))

    def _ineq(self, l, u):
        if not self._rows:
            return None, None, None
        return self._G, np.maximum(l, -1e30), np.minimum(u, 1e30)

    def solve(self, Px, Ax, q, l, u, x0=None, y0=None) -> QPResult:
        t0 = time.perf_counter()
        r, c = self._iu
        self._P[r, c] = Px
        self._P[c, r] = Px
        if Ax is not None:
            self._G[self._ia] = Ax
        G, hl, hu = self._ineq(l, u)
        kw = {} if G is None else dict(G=G, h_l=hl, h_u=hu)
        self.solver.update(P=self._P, c=q, **kw)
        t1 = time.perf_counter()
        st = self.solver.solve()
        t2 = time.perf_counter()
        res = self.solver.result
        status = str(st).split(".")[-1].lower().replace("piqp_", "")
        y = (np.asarray(res.z_u) - np.asarray(res.z_l)) if self._rows else np.zeros(0)
        return QPResult(np.asarray(res.x).copy(), y, status, status in self.OK,
                        int(res.info.iter), t1 - t0, t2 - t1)


#: Solver names accepted by :func:`~ltvgeo.variation_mpc` and their packages.
SOLVERS = {"osqp": "osqp", "piqp": "piqp"}


def make_solver(name: str, P, A, q, l, u, settings):
    """The solver object, or an ImportError naming the install command."""
    import importlib.util

    if importlib.util.find_spec(SOLVERS[name]) is None:
        extra = "" if name == "osqp" else f" {SOLVERS[name]}"
        raise ImportError(
            f"variation_mpc(solver={name!r}) needs the {SOLVERS[name]!r} package: "
            f'pip install "ltvgeo[mpc]"{extra}')
    if name == "osqp":
        return OSQPSolver(P, A, q, l, u, settings)
    return PIQPSolver(P, A, q, l, u, settings)
