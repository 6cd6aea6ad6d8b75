"""Fast evaluation of the space's maps that are polynomials in the state.

The push-forward ``T(x) e_k`` (affine in ``x``), the kinematic rows of the
variation model (``ω̂``, ``I − qqᵀ``, ``−Ω̂``: degree ≤ 2) and the constraint
rows of eq. (3) (``q``, ``ω̂ᵀq̂``: degree ≤ 2) are polynomials of degree at
most two in the flattened state for every shipped component. A filter
evaluates them at every step; :class:`QuadraticMap` tabulates such a map
exactly once — ``F(x) = c + Lx + xᵀQx`` from its values at ``0``, ``±e_i``
and ``e_i + e_j`` (one batched call; exact in floating point, the entries
are sums of products of 0 and ±1) — and evaluates it from the table's
nonzero entries alone (a few per output: a compiled kernel forms the
monomials ``(1, x, x_a x_b)`` in use and sums ``coefficient × monomial``
into each output, in table order). It is checked against the map itself at
random states; a map that is not of degree ≤ 2 (a future component) is
called directly.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from .._jit import njit

__all__: list[str] = []

_FLOAT = np.dtype(float)


@njit
def _polynomial(x, pairs, terms, coef, out):
    """Write ``F(x)`` into ``out`` (K,): the monomials ``m = (1, x, x_a x_b)``
    for the pairs ``(a, b)`` of ``pairs`` (2, P), then
    ``out[k] = Σ coef[t] m[i]`` over the nonzero table entries
    ``(i, k) = terms[:, t]`` (2, T), in their order."""
    n = x.shape[0]
    m = np.empty(1 + n + pairs.shape[1])
    m[0] = 1.0
    for i in range(n):
        m[1 + i] = x[i]
    for p in range(pairs.shape[1]):
        m[1 + n + p] = x[pairs[0, p]] * x[pairs[1, p]]
    out[:] = 0.0
    for t in range(terms.shape[1]):
        out[terms[1, t]] += coef[t] * m[terms[0, t]]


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
        # one product per evaluation: F(x) = (1, x, x_a x_b for a ≤ b) @ table,
        # each pair once with the coefficient of x_a x_b (Q_ab + Q_ba)
        a, b = np.triu_indices(n)
        W = np.where((a == b)[:, None], Q[a, b], Q[a, b] + Q[b, a])
        keep = np.abs(W).max(axis=1) > 0
        self._pairs = np.stack([a[keep], b[keep]])
        table = np.concatenate([c[None], L, W[keep]])
        self._terms = np.stack(np.nonzero(table))  # (monomial, output), by row
        self._coef = table[tuple(self._terms)]
        self._size = table.shape[1]
        self.tabulated = True
        rng = np.random.default_rng(0)
        X = rng.normal(size=(3, n))
        direct = np.asarray(fn(X), dtype=float).reshape(3, -1)
        mine = np.stack([self._eval(x) for x in X])
        scale = max(1.0, float(np.abs(direct).max()))
        self.tabulated = bool(np.abs(mine - direct).max() <= 1e-12 * scale)

    def _eval(self, x: NDArray) -> NDArray:
        if x.dtype != _FLOAT:  # the kernel takes float64 (a complex x: the map)
            return np.asarray(self.fn(x[None]))[0].reshape(-1)
        if not x.flags.c_contiguous:
            x = np.ascontiguousarray(x)
        out = np.empty(self._size)
        _polynomial(x, self._pairs, self._terms, self._coef, out)
        return out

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
        n, ne, nc = space.nstates, space.nerror, space.nconstraint
        E = np.eye(ne)
        self.directions = QuadraticMap(
            lambda X: space.tangent(X[:, None, :], E, check=False), n)
        self.kinematics = QuadraticMap(space.linear_kinematics, n)
        self.constraint = QuadraticMap(
            lambda X: space.constraint(X, check=False), n) if nc else None
        self._sizes = (ne * n, ne * ne, nc * ne)
        self._shapes = ((ne, n), (ne, ne), (nc, ne))
        maps = [self.directions, self.kinematics] + (
            [self.constraint] if nc else [])
        self._all = None
        if all(m.tabulated for m in maps):
            self._all = QuadraticMap(lambda X: np.concatenate(
                [m.fn(X).reshape(len(X), -1) for m in maps], axis=1), n)

    def at(self, x: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """``(directions, kinematics, constraint)`` at ``x`` in one evaluation
        (fresh arrays; the constraint (0, ne) without rows)."""
        if self._all is None or not self._all.tabulated:
            C = self.constraint(x) if self.constraint is not None \
                else np.zeros(self._shapes[2])
            return self.directions(x), self.kinematics(x), C
        y = self._all(x)
        i, j, _ = self._sizes
        return (y[:i].reshape(self._shapes[0]), y[i:i + j].reshape(self._shapes[1]),
                y[i + j:].reshape(self._shapes[2]))
