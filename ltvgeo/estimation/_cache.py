"""Fast evaluation of the space's maps that are polynomials in the state.

The push-forward ``T(x) e_k`` (affine in ``x``), the kinematic rows of the
variation model (``ω̂``, ``I − qqᵀ``, ``−Ω̂``: degree ≤ 2) and the constraint
rows of eq. (3) (``q``, ``ω̂ᵀq̂``: degree ≤ 2) are polynomials of degree at
most two in the flattened state for every shipped component. A filter
evaluates them at every step; :class:`QuadraticMap` tabulates such a map
exactly once — ``F(x) = c + Lx + xᵀQx`` from its values at ``0``, ``±e_i``
and ``e_i + e_j`` (one batched call; exact in floating point, the entries
are sums of products of 0 and ±1) — and evaluates it with two small
products. It is checked against the map itself at random states; a map
that is not of degree ≤ 2 (a future component) is called directly.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

__all__: list[str] = []


class QuadraticMap:
    """``F(x)`` for a batched map of the state, tabulated if of degree ≤ 2.

    Parameters
    ----------
    fn : callable
        ``fn(X)`` for states ``X`` of shape (B, n), returning (B, ...).
    n : int
        Size of the state.
    """

    def __init__(self, fn: Callable[[NDArray], NDArray], n: int):
        self.fn = fn
        iu, ju = np.triu_indices(n, 1)
        E = np.eye(n)
        pts = np.concatenate([np.zeros((1, n)), E, -E, E[iu] + E[ju]])
        F = np.asarray(fn(pts), dtype=float)
        self.shape = F.shape[1:]
        F = F.reshape(len(pts), -1)
        c, Fp, Fm, Fij = F[0], F[1:n + 1], F[n + 1:2 * n + 1], F[2 * n + 1:]
        L = 0.5 * (Fp - Fm)  # (n, K)
        Qd = 0.5 * (Fp + Fm) - c
        Q = np.zeros((n, n, F.shape[1]))
        Q[np.arange(n), np.arange(n)] = Qd
        Qij = 0.5 * (Fij - c - L[iu] - L[ju] - Qd[iu] - Qd[ju])
        Q[iu, ju] = Qij
        Q[ju, iu] = Qij
        self.c, self.L = c, L
        var = np.flatnonzero(np.abs(Q).max(axis=(1, 2)) > 0)
        out = np.flatnonzero(np.abs(Q).max(axis=(0, 1)) > 0)
        self.var, self.out = var, out
        self.Q = Q[np.ix_(var, var, out)].reshape(len(var), len(var) * len(out))
        self.tabulated = True
        rng = np.random.default_rng(0)
        X = rng.normal(size=(3, n))
        direct = np.asarray(fn(X), dtype=float).reshape(3, -1)
        mine = np.stack([self._eval(x) for x in X])
        scale = max(1.0, float(np.abs(direct).max()))
        self.tabulated = bool(np.abs(mine - direct).max() <= 1e-12 * scale)

    def _eval(self, x: NDArray) -> NDArray:
        y = self.c + x @ self.L
        if len(self.var):
            xv = x[self.var]
            y[self.out] += xv @ (xv @ self.Q).reshape(len(self.var), len(self.out))
        return y

    def __call__(self, x: NDArray) -> NDArray:
        """``F(x)`` for one state ``x`` of shape (n,)."""
        if self.tabulated:
            return self._eval(x).reshape(self.shape)
        return np.asarray(self.fn(x[None]), dtype=float)[0]


class SpaceMaps:
    """The per-step maps of a product space at one state, fast.

    Parameters
    ----------
    space : ProductSpace

    Attributes
    ----------
    directions : QuadraticMap
        ``x -> T(x) [e_1 ... e_ne]``, shape (nerror, nstates).
    kinematics : QuadraticMap
        ``x -> linear_kinematics(x)``, shape (nerror, nerror).
    constraint : QuadraticMap or None
        ``x -> C(x)``, shape (nconstraint, nerror) (None without rows).
    """

    def __init__(self, space):
        n, ne = space.nstates, space.nerror
        E = np.eye(ne)
        self.directions = QuadraticMap(
            lambda X: space.tangent(X[:, None, :], E, check=False), n)
        self.kinematics = QuadraticMap(space.linear_kinematics, n)
        self.constraint = QuadraticMap(lambda X: space.constraint(X, check=False), n) \
            if space.nconstraint else None
