"""Piecewise polynomial tables of functions of time, built adaptively.

:class:`PiecewisePolynomial` stores, per interval ``[a, b]`` of a grid, the
coefficients of one polynomial in the local variable ``s = (t - m)/(h/2)``
∈ [-1, 1] (``m`` the midpoint, ``h = b - a``) for every entry of an array
value, and evaluates it (and its derivatives, and Taylor coefficients) at
many times in one vectorized pass: a binary search for the intervals, then
Horner's rule (monomial basis) or Clenshaw's recurrence (Chebyshev basis).

Two adaptive builders:

* :func:`fit_taylor` — two-point Hermite interpolation from *exact Taylor
  coefficients* ``c_0 … c_p`` at the nodes (degree ``2p + 1`` per
  interval, C^p at the nodes). The coefficients in ``s`` solve the
  ``2(p + 1)`` interpolation conditions with the exact rational inverse of
  their matrix (its ∞-norm is 20 for p = 5, so the table reproduces the
  node data to a few eps). Each interval is checked against exact values
  and derivatives (orders ``0 … order``) at ``s = -1/2, 0, 1/2``, where the
  Hermite error kernel ``((s² - 1)/4)^(p+1)`` and its derivative are
  largest; an interval whose relative error exceeds ``rtol/4`` is split at
  its midpoint, and every evaluation is reused (the midpoint becomes a
  node, the quarter points the children's midpoints).
* :func:`fit_values` — Chebyshev interpolation from *values* at the
  Chebyshev points of the second kind of each interval (degree 8, then 16
  on the nested grid, then bisection), accepted when the last two
  Chebyshev coefficients are below ``rtol/4`` times the entry's scale (the
  interpolation error of a function analytic around the interval is of
  the size of the first neglected coefficients; Trefethen, *Approximation
  Theory and Approximation Practice*, SIAM 2013, ch. 8). Used for the
  matrices of linear models, whose values are cheap and whose derivatives
  would need circles.

Errors are relative to each entry's largest size over the samples, floored
at ``max(1e-6, 50 eps/rtol)`` times the largest entry of its group (the
state, the input; each matrix of a model): an entry cannot be resolved
more finely than the round-off of the computation it shares with its
group, ~eps times the group's size (so entries that vanish identically do
not drive refinement).
"""

from __future__ import annotations

import bisect
from collections.abc import Callable, Sequence
from fractions import Fraction
from functools import cache
from math import comb, factorial

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import integer, real_array

__all__ = ["PiecewisePolynomial", "fit_taylor", "fit_values"]

_SAFETY = 4.0  # tables are refined until the checked error is below rtol / 4
_FLOOR = 50 * np.finfo(float).eps  # / rtol: floor of an entry's scale (x group)


@cache
def _hermite_inverse(p: int) -> NDArray:
    """Exact inverse of the two-point Hermite conditions at s = -1, 1."""
    d = 2 * p + 2
    V = [[Fraction(0)] * d for _ in range(d)]
    for side, s0 in enumerate((-1, 1)):
        for k in range(p + 1):
            for j in range(k, d):
                V[side * (p + 1) + k][j] = Fraction(comb(j, k) * s0 ** (j - k))
    inv = [[Fraction(int(i == j)) for j in range(d)] for i in range(d)]
    for c in range(d):  # Gauss-Jordan in exact rational arithmetic
        piv = next(r for r in range(c, d) if V[r][c] != 0)
        V[c], V[piv] = V[piv], V[c]
        inv[c], inv[piv] = inv[piv], inv[c]
        f = V[c][c]
        V[c] = [v / f for v in V[c]]
        inv[c] = [v / f for v in inv[c]]
        for r in range(d):
            if r != c and V[r][c] != 0:
                g = V[r][c]
                V[r] = [a - g * b for a, b in zip(V[r], V[c])]
                inv[r] = [a - g * b for a, b in zip(inv[r], inv[c])]
    return np.array([[float(v) for v in row] for row in inv])


@cache
def _chebyshev_points(n: int) -> NDArray:
    """Chebyshev points of the second kind, cos(πj/n), j = 0..n (descending)."""
    s = np.cos(np.pi * np.arange(n + 1) / n)
    s[np.abs(s) < 1e-15] = 0.0
    return s


def _chebyshev_coefficients(vals: NDArray) -> NDArray:
    """Coefficients of the interpolant at ``_chebyshev_points``, axis 1 (DCT-I)."""
    n = vals.shape[1] - 1
    ext = np.concatenate([vals, vals[:, -2:0:-1]], axis=1)
    c = np.fft.rfft(ext, axis=1).real / n
    c[:, 0] /= 2
    c[:, n] /= 2
    return c[:, : n + 1]


class PiecewisePolynomial:
    """A piecewise polynomial function of time with array values.

    Parameters
    ----------
    breaks : array_like, shape (I + 1,)
        Strictly increasing interval ends.
    coef : array_like, shape (I, D + 1, P)
        Coefficients per interval in the local variable ``s`` ∈ [-1, 1]:
        of ``s^j`` (``basis="monomial"``) or of the Chebyshev polynomial
        ``T_j(s)`` (``basis="chebyshev"``).
    shape : tuple of int, optional
        Value shape (default ``(P,)``).
    basis : {"monomial", "chebyshev"}, optional

    Attributes
    ----------
    breaks : ndarray
    coef : ndarray
    shape : tuple of int
    basis : str
    t_span : (float, float)
    degree : int
        Polynomial degree D.
    nbytes : int
        Memory of the coefficients.

    Examples
    --------
    >>> import numpy as np
    >>> from ltvgeo.taylor.table import fit_taylor
    >>> tab, info = fit_taylor(lambda t, k: np.stack([np.cos(t), -np.sin(t),
    ...     -np.cos(t) / 2, np.sin(t) / 6], axis=1)[:, : k + 1, None],
    ...     (0.0, 3.0), p=3, rtol=1e-10)
    >>> bool(abs(tab(1.234)[0] - np.cos(1.234)) < 1e-10)
    True
    """

    def __init__(self, breaks: ArrayLike, coef: ArrayLike, *,
                 shape: Sequence[int] | None = None, basis: str = "monomial") -> None:
        self.breaks = real_array(breaks, "breaks", ndim=1)
        self.coef = np.ascontiguousarray(real_array(coef, "coef", ndim=3))
        if self.coef.shape[0] != self.breaks.size - 1 or np.any(np.diff(self.breaks)
                                                                  <= 0):
            raise ValueError("breaks must be increasing with one more entry than "
                             "coef has intervals")
        if basis not in ("monomial", "chebyshev"):
            raise ValueError(f"basis must be 'monomial' or 'chebyshev', got {basis!r}")
        self.basis = basis
        P = self.coef.shape[2]
        self.shape = (P,) if shape is None else tuple(int(s) for s in shape)
        if int(np.prod(self.shape)) != P:
            raise ValueError(f"shape {self.shape} does not hold {P} entries")
        self._mid = 0.5 * (self.breaks[1:] + self.breaks[:-1])
        self._inv = 2.0 / np.diff(self.breaks)
        self._blist = self.breaks.tolist()

    @property
    def t_span(self) -> tuple[float, float]:
        """Interval covered, ``(breaks[0], breaks[-1])``."""
        return float(self.breaks[0]), float(self.breaks[-1])

    @property
    def degree(self) -> int:
        """Polynomial degree per interval."""
        return self.coef.shape[1] - 1

    @property
    def nbytes(self) -> int:
        """Bytes of the stored coefficients and breaks."""
        return int(self.coef.nbytes + self.breaks.nbytes)

    def __repr__(self) -> str:
        t0, t1 = self.t_span
        return (f"PiecewisePolynomial({self.coef.shape[0]} intervals on [{t0:g}, "
                f"{t1:g}], degree {self.degree}, {self.basis}, shape {self.shape})")

    def _locate(self, t: NDArray) -> tuple[NDArray, NDArray]:
        i = np.searchsorted(self.breaks, t, side="right") - 1
        i = np.minimum(np.maximum(i, 0), self.coef.shape[0] - 1)
        return i, (t - self._mid[i]) * self._inv[i]

    def _coefficients(self, nu: int) -> NDArray:
        """Coefficients of the nu-th derivative in s (scaled later by (2/h)^nu)."""
        c = self.coef
        if nu == 0:
            return c
        if self.basis == "chebyshev":
            return np.polynomial.chebyshev.chebder(c, m=nu, axis=1) if \
                c.shape[1] > nu else np.zeros((c.shape[0], 1, c.shape[2]))
        j = np.arange(c.shape[1])
        fall = np.ones(c.shape[1])
        for q in range(nu):
            fall = fall * (j - q)
        d = (c * fall[None, :, None])[:, nu:]
        return d if d.shape[1] else np.zeros((c.shape[0], 1, c.shape[2]))

    def _basis(self, s: NDArray, n: int) -> NDArray:
        """Basis functions (s^j or T_j(s), j < n) at s: (M, n)."""
        if self.basis == "monomial":
            return np.power(s[:, None], np.arange(n))
        B = np.empty((s.size, n))
        B[:, 0] = 1.0
        if n == 1:
            return B
        B[:, 1] = s
        for j in range(2, n):  # T_j = 2 s T_(j-1) - T_(j-2), |T_j| <= 1 on [-1, 1]
            B[:, j] = 2.0 * s * B[:, j - 1] - B[:, j - 2]
        return B

    def _evaluate(self, c: NDArray, i: NDArray, s: NDArray) -> NDArray:
        n = c.shape[1]
        step = max(1, (1 << 18) // (n * c.shape[2]))  # bound the gather
        if i.size > step:
            return np.concatenate([self._evaluate(c, i[j: j + step], s[j: j + step])
                                   for j in range(0, i.size, step)])
        B = self._basis(s, n)
        rows = np.take(c.reshape(c.shape[0], -1), i, axis=0)  # contiguous rows
        return np.matmul(B[:, None, :], rows.reshape(i.size, n, -1))[:, 0]

    def _scalar(self, t: float) -> NDArray:
        """Values at one time: bisection in Python, one small product."""
        i = min(max(bisect.bisect_right(self._blist, t) - 1, 0), self.coef.shape[0] - 1)
        s = (t - self._mid[i]) * self._inv[i]
        return (self._basis(np.array([s]), self.coef.shape[1])[0] @ self.coef[i]
                ).reshape(self.shape)

    def _times(self, t: ArrayLike) -> tuple[NDArray, bool]:
        tt = np.asarray(t, dtype=float)
        if tt.ndim > 1 or not np.isfinite(tt).all():
            tt = real_array(t, "t", ndim=(0, 1))  # the error message
        return tt.reshape(-1), tt.ndim == 0

    def __call__(self, t: ArrayLike, nu: int = 0) -> NDArray:
        """Values (or the nu-th derivative) at times ``t``.

        Parameters
        ----------
        t : float or array_like, shape (M,)
            Times (outside the breaks the end polynomials are extrapolated).
        nu : int, optional
            Derivative order.

        Returns
        -------
        ndarray, shape (M, *shape) or shape
        """
        if nu:
            nu = integer(nu, "nu", lo=0)
        elif isinstance(t, (float, np.floating)) and np.isfinite(t):
            return self._scalar(float(t))
        tt, scalar = self._times(t)
        i, s = self._locate(tt)
        v = self._evaluate(self._coefficients(nu), i, s)
        if nu:
            v = v * (self._inv[i] ** nu)[:, None]
        v = v.reshape((tt.size,) + self.shape)
        return v[0] if scalar else v

    def taylor(self, t: ArrayLike, order: int) -> NDArray:
        """Taylor coefficients ``f^(k)(t)/k!``, ``k = 0..order``, at times ``t``.

        Parameters
        ----------
        t : float or array_like, shape (M,)
        order : int

        Returns
        -------
        ndarray, shape (M, order + 1, *shape) or (order + 1, *shape)
        """
        order = integer(order, "order", lo=0)
        if order == 0:
            v = self(t)
            return v[None] if np.ndim(t) == 0 else v[:, None]
        tt, scalar = self._times(t)
        i, s = self._locate(tt)
        scale = self._inv[i, None] ** np.arange(order + 1)
        if self.basis == "monomial":
            out = np.concatenate([_local_taylor(self.coef[i[j: j + 4096]],
                                                s[j: j + 4096, None], order)[:, 0]
                                  for j in range(0, tt.size, 4096)])
        else:
            out = np.empty((tt.size, order + 1, self.coef.shape[2]))
            for k in range(order + 1):
                out[:, k] = self._evaluate(self._coefficients(k), i, s) / factorial(k)
        out = out * scale[..., None]
        out = out.reshape((tt.size, order + 1) + self.shape)
        return out[0] if scalar else out

    def __ltvgeo_taylor__(self, t: NDArray, order: int) -> NDArray:
        """Taylor coefficients (derivative protocol of :mod:`ltvgeo.taylor`).

        Parameters
        ----------
        t : ndarray, shape (M,)
        order : int

        Returns
        -------
        ndarray, shape (M, order + 1, *shape)
        """
        return self.taylor(np.atleast_1d(t), order)


def _scales(samples: NDArray, groups: Sequence[slice] | None, rtol: float,
            span: float = 1.0) -> NDArray:
    """Per entry (and order) size over the samples, floored within groups.

    ``samples`` (N, [orders,] P) has the entry axis last; returns the max
    over axis 0. The floor is ``max(1e-6, 50 eps/rtol)`` times the largest
    of: the group's largest entry, the largest entry of all groups (a group
    that vanishes identically, e.g. u_d ≡ 0), and for derivative order k
    the group's largest value divided by ``span^k`` (a constant entry's
    derivative is round-off of its value): where the round-off of a
    computation shared with the group (~eps times its size) would exceed
    ``rtol`` relative.
    """
    size = np.abs(samples).max(axis=0)
    frac = max(1e-6, _FLOOR / rtol)
    orders = np.arange(size.shape[0]) if size.ndim > 1 else None
    every = size.max(axis=-1, keepdims=True)
    for g in groups or [slice(None)]:
        part = size[..., g]
        if not part.size:
            continue
        ref = np.maximum(part.max(axis=-1, keepdims=True), every)
        if orders is not None:
            ref = np.maximum(ref, part[:1].max(axis=-1, keepdims=True)
                             / span ** orders[:, None])
        size[..., g] = np.maximum(part, frac * ref)
    return np.where(size > 0, size, 1.0)


def _hermite(ca: NDArray, cb: NDArray, h: NDArray) -> NDArray:
    """Monomial coefficients in s of the two-point Hermite interpolants.

    ``ca``, ``cb`` (I, p + 1, P): Taylor coefficients in t at the ends.
    """
    p = ca.shape[1] - 1
    scale = (0.5 * h[:, None]) ** np.arange(p + 1)  # c_k (h/2)^k: coefficients in s
    d = np.concatenate([ca * scale[..., None], cb * scale[..., None]], axis=1)
    return np.einsum("jq,iqp->ijp", _hermite_inverse(p), d)


def _local_taylor(c: NDArray, s: NDArray, order: int) -> NDArray:
    """Taylor coefficients in s (orders 0..order) of monomial pieces.

    ``c`` (I, D + 1, P), ``s`` (I, Q) → (I, Q, order + 1, P): one matrix
    product with the weights ``C(j, k) s^(j-k)``.
    """
    d = c.shape[1] - 1
    B = np.power(s[..., None], np.arange(d + 1))
    W = np.zeros(s.shape + (order + 1, d + 1))
    for k in range(min(order, d) + 1):
        W[..., k, k:] = B[..., : d + 1 - k] * _binomials(d)[k, k:]
    out = W.reshape(c.shape[0], -1, d + 1) @ c
    return out.reshape(s.shape + (order + 1, c.shape[2]))


@cache
def _binomials(d: int) -> NDArray:
    return np.array([[comb(j, k) for j in range(d + 1)] for k in range(d + 1)],
                    dtype=float)


def fit_taylor(
    fun: Callable[[NDArray, int], NDArray],
    t_span: tuple[float, float],
    *,
    p: int = 5,
    order: int = 1,
    rtol: float = 1e-12,
    nodes: ArrayLike | None = None,
    groups: Sequence[slice] | None = None,
    max_nodes: int = 20000,
    drtol: float = 1e-10,
) -> tuple[PiecewisePolynomial, dict]:
    """Hermite table from exact Taylor coefficients, refined adaptively.

    Parameters
    ----------
    fun : callable
        ``fun(t, K)`` → Taylor coefficients ``(M, K + 1, P)`` at times t.
    t_span : (float, float)
    p : int, optional
        Taylor order used at each node (degree ``2p + 1``).
    order : int, optional
        Derivative orders ``0..order`` checked (``<= p``).
    rtol : float, optional
        Relative error bound checked at three points per interval.
    nodes : array_like, optional
        Initial nodes (default 9 equidistant); kept as breaks.
    groups : sequence of slice, optional
        Groups of entries for the scale floors (module documentation).
    max_nodes : int, optional
        Node budget.
    drtol : float, optional
        Derivatives (orders ``1..order``) are checked against
        ``max(rtol, drtol)``: their exact data come from Cauchy integrals
        with ~1e-13 relative errors, amplified by ~1/h in the interpolant.

    Returns
    -------
    table : PiecewisePolynomial
    info : dict
        ``"evaluations"`` (times at which ``fun`` was evaluated),
        ``"error"`` and ``"derivative_error"`` (largest relative errors
        checked, of the values and of the derivatives).

    Raises
    ------
    ValueError
        If the node budget is exhausted (the message names the interval).
    """
    t0, t1 = t_span
    x = np.linspace(t0, t1, 9) if nodes is None else np.unique(np.r_[t0, nodes, t1])
    data = np.asarray(fun(x, p), dtype=float)
    # pending intervals: ends (a, b), their data, and the data at s = -1/2, 0, 1/2
    a, b, da, db = x[:-1], x[1:], data[:-1], data[1:]
    q = a[:, None] + (b - a)[:, None] * np.array([0.25, 0.5, 0.75])
    qd = np.asarray(fun(q.ravel(), p), dtype=float).reshape(q.shape + data.shape[1:])
    evaluations = x.size + q.size
    keep_a, keep_d, worst = [], [], np.zeros(order + 1)
    seen = [data[:, : order + 1], qd.reshape((-1,) + data.shape[1:])[:, : order + 1]]
    while a.size:
        scale = _scales(np.concatenate(seen), groups, rtol, t1 - t0)
        h = b - a
        got = _local_taylor(_hermite(da, db, h), np.array([[-0.5, 0.0, 0.5]]) + 0 * h[
            :, None], order)
        got = got * ((2.0 / h[:, None]) ** np.arange(order + 1))[:, None, :, None]
        # orders >= 1 against max(rtol, drtol): their data carry the Cauchy
        # integrals' ~1e-13 errors, which the interpolant amplifies by ~1/h
        rel = (np.abs(got - qd[:, :, : order + 1]) / scale).max(axis=(1, 3))
        tol = np.r_[rtol, np.full(order, max(rtol, drtol))] / _SAFETY
        bad = (rel > tol).any(axis=1)
        worst = np.maximum(worst, rel[~bad].max(axis=0, initial=0.0))
        keep_a.append(a[~bad])
        keep_d.append(da[~bad])
        nodes_now = sum(k.size for k in keep_a) + 2 * int(bad.sum()) + 1
        if nodes_now > max_nodes:
            worst_i = (rel / tol).max(axis=1)
            i = int(np.argmax(worst_i))
            k = int(np.argmax(rel[i] / tol))
            what = "values" if k == 0 else f"derivatives of order {k}"
            raise ValueError(
                f"the table needs more than max_nodes={max_nodes} nodes for "
                f"rtol={rtol:g}: the {what} on [{a[i]:.6g}, {b[i]:.6g}] still have "
                f"a relative error of {rel[i, k]:.2g}; pass a larger rtol or "
                "max_nodes (is the function smooth there?)")
        a, b, da, db, q, qd = a[bad], b[bad], da[bad], db[bad], q[bad], qd[bad]
        m, dm = q[:, 1], qd[:, 1]
        # children [a, m] and [m, b]: the parent's quarter points are their
        # midpoints; their quarter points are new
        ca, cb = np.r_[a, m], np.r_[m, b]
        cda, cdb = np.concatenate([da, dm]), np.concatenate([dm, db])
        cq = ca[:, None] + (cb - ca)[:, None] * np.array([0.25, 0.5, 0.75])
        fresh = cq[:, [0, 2]].ravel()
        fd = np.asarray(fun(fresh, p), dtype=float).reshape(
            (ca.size, 2) + data.shape[1:]) if fresh.size else np.zeros(
            (0, 2) + data.shape[1:])
        evaluations += fresh.size
        mids = np.concatenate([qd[:, 0], qd[:, 2]])
        cqd = np.stack([fd[:, 0], mids, fd[:, 1]], axis=1)
        seen.append(fd.reshape((-1,) + data.shape[1:])[:, : order + 1])
        a, b, da, db, q, qd = ca, cb, cda, cdb, cq, cqd
    bx = np.concatenate(keep_a + [[t1]])
    bd = np.concatenate(keep_d + [data[-1:]])
    srt = np.argsort(bx)
    bx, bd = bx[srt], bd[srt]
    table = PiecewisePolynomial(bx, _hermite(bd[:-1], bd[1:], np.diff(bx)))
    return table, {"evaluations": evaluations, "error": float(worst[0]),
                   "derivative_error": float(worst[1:].max(initial=0.0))}


def fit_values(
    fun: Callable[[NDArray], NDArray],
    t_span: tuple[float, float],
    *,
    rtol: float = 1e-12,
    breaks: ArrayLike | None = None,
    groups: Sequence[slice] | None = None,
    degrees: Sequence[int] = (8, 16),
    max_intervals: int = 20000,
    what: str = "the function",
) -> tuple[PiecewisePolynomial, dict]:
    """Chebyshev table from values, refined adaptively.

    Parameters
    ----------
    fun : callable
        ``fun(t)`` → values ``(M, P)`` at times t.
    t_span : (float, float)
    rtol : float, optional
        Bound on the last two Chebyshev coefficients relative to each entry's
        scale (times 1/4).
    breaks : array_like, optional
        Initial breaks (e.g. where the function is not smooth: every one is
        kept); default 8 equal intervals.
    groups : sequence of slice, optional
        Groups of entries for the scale floors.
    degrees : sequence of int, optional
        Degrees tried on each interval before it is bisected (each a
        multiple of the previous, so the points nest).
    max_intervals : int, optional
        Interval budget.
    what : str, optional
        What ``fun`` is, for messages.

    Returns
    -------
    table : PiecewisePolynomial
        Chebyshev basis, degree ``max(degrees)``.
    info : dict
        ``"evaluations"``, ``"error"`` (largest accepted tail relative to
        the scale).

    Raises
    ------
    ValueError
        If the interval budget is exhausted, or intervals reach round-off
        width (a jump or a kink).
    """
    t0, t1 = t_span
    x = np.linspace(t0, t1, 9) if breaks is None else np.unique(np.r_[t0, breaks, t1])
    a, b = x[:-1], x[1:]
    dmax = max(degrees)
    keep_a, keep_c, seen = [], [], []
    evaluations, worst = 0, 0.0
    while a.size:
        vals, coef, ok = None, None, np.zeros(a.size, bool)
        out_c = np.zeros((a.size, dmax + 1, 0))
        for n in degrees:
            s = _chebyshev_points(n)
            if vals is None:
                todo = np.arange(a.size)
                new = 0.5 * (a + b)[:, None] + 0.5 * (b - a)[:, None] * s
                new[:, 0], new[:, -1] = b, a  # exact ends, shared by neighbours
                pts, back = np.unique(new.ravel(), return_inverse=True)
                vals = np.asarray(fun(pts), dtype=float)[back].reshape(
                    a.size, n + 1, -1)
                evaluations += pts.size
                out_c = np.zeros((a.size, dmax + 1, vals.shape[2]))
            else:  # nested grid: only the new (odd) points
                todo = np.flatnonzero(~ok)
                if not todo.size:
                    break
                odd = s[1::2]
                new = 0.5 * (a + b)[todo, None] + 0.5 * (b - a)[todo, None] * odd
                fresh = np.asarray(fun(new.ravel()), dtype=float).reshape(
                    todo.size, odd.size, -1)
                evaluations += new.size
                full = np.empty((todo.size, n + 1, fresh.shape[2]))
                full[:, 0::2], full[:, 1::2] = vals[todo], fresh
                vals = np.zeros((a.size, n + 1, fresh.shape[2]))
                vals[todo] = full
            # running max of |samples| (all _scales needs): O(1) per round
            seen = [np.abs(np.concatenate(seen + [vals[todo].reshape(
                -1, vals.shape[2])])).max(axis=0, keepdims=True)]
            scale = _scales(seen[0], groups, rtol)
            coef = _chebyshev_coefficients(vals[todo])
            tail = np.abs(coef[:, -2:]).max(axis=1) / scale
            good = (tail <= rtol / _SAFETY).all(axis=1)
            worst = max(worst, float(tail[good].max(initial=0.0)))
            out_c[todo[good], : n + 1] = coef[good]
            ok[todo[good]] = True
        keep_a.append(a[ok])
        keep_c.append(out_c[ok])
        if sum(k.size for k in keep_a) + 2 * int((~ok).sum()) > max_intervals:
            i = int(np.flatnonzero(~ok)[0])
            raise ValueError(
                f"the table needs more than max_intervals={max_intervals} intervals "
                f"for rtol={rtol:g} near [{a[i]:.6g}, {b[i]:.6g}]; pass a larger "
                "rtol or max_intervals (is the function smooth there?)")
        m = 0.5 * (a + b)[~ok]
        narrow = (b - a)[~ok] <= 64 * np.finfo(float).eps * max(
            1.0, abs(t0), abs(t1))
        if narrow.any():  # halving no longer helps: a jump or a kink
            i = int(np.flatnonzero(~ok)[np.argmax(narrow)])
            raise ValueError(
                f"{what} is not smooth near t = {a[i]:.15g}: intervals down "
                f"to round-off width there still miss rtol={rtol:g} (a jump or "
                "a kink? put a breakpoint there, or sample the model)")
        a, b = np.r_[a[~ok], m], np.r_[m, b[~ok]]
    ba = np.concatenate(keep_a)
    srt = np.argsort(ba)
    coef = np.concatenate(keep_c)[srt]
    table = PiecewisePolynomial(np.r_[ba[srt], t1], coef, basis="chebyshev")
    return table, {"evaluations": evaluations, "error": worst}
