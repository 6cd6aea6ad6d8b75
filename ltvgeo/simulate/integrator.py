"""Runge–Kutta(–Munthe-Kaas) steps of a plant on its manifold.

:class:`ManifoldIntegrator` applies a tableau (:mod:`.solvers`) to a
:class:`~ltvgeo.ManifoldSystem` on its group action: stage ``i`` is
``θᵢ = h Σⱼ aᵢⱼ kⱼ``, ``kᵢ = dexp⁻¹_{θᵢ}(f(exp(θᵢ)·y₀))`` with ``f`` the vector
field as an algebra element (the components' velocities and the plant's
accelerations), the new point ``exp(h Σ bᵢ kᵢ)·y₀`` followed by the
components' round-off clean-up. With the closed-form dexp⁻¹ every tableau
keeps its classical order on the group; ``"rkmk4"`` truncates dexp⁻¹ after
the second commutator (enough for order 4). ``"rk4"`` is the classical
method in the embedding ℝⁿ followed by the exact projection.

States are handled as *row containers* (see :mod:`ltvgeo.spaces.base`): a
list of floats for one state, an array of shape (n, B) for a batch; the
per-stage Python work does not depend on B. :meth:`~ManifoldIntegrator.step`
and :meth:`~ManifoldIntegrator.propagate` are the array-level entry points
(for an estimator's prediction or a model-predictive controller);
:func:`ltvgeo.simulate` drives the same object in its stepping loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..spaces.base import is_single, stack_rows, store_rows
from .solvers import DOP853, DOPRI5, RK4, Tableau

__all__ = ["ManifoldIntegrator", "METHODS", "ADAPTIVE", "StageDiverged"]


@dataclass(frozen=True)
class _Method:
    tableau: Tableau
    lie: bool  # group action (RKMK) or the embedding with projection
    exact: bool  # closed-form dexp⁻¹


_METHODS = {
    "rkmk4": _Method(RK4, True, False),
    "rk4": _Method(RK4, False, False),
    "rkmk45": _Method(DOPRI5, True, True),
    "rkmk853": _Method(DOP853, True, True),
}
#: Names of the integration methods.
METHODS = tuple(_METHODS)
#: The adaptive (embedded, error-controlled) methods among them.
ADAPTIVE = tuple(k for k, v in _METHODS.items() if v.tableau.embedded)


def tableau_of(method: str) -> Tableau:
    """The tableau of the method ``method`` (one of :data:`METHODS`)."""
    return _METHODS[method].tableau


class StageDiverged(ArithmeticError):
    """The plant or controller failed at a non-finite stage state."""


def _sum_rows(a: NDArray) -> NDArray:
    """``Σₖ a[k]`` in order (per member for a (k, B) array)."""
    out = a[0]
    for r in a[1:]:
        out = out + r
    return out


def _finite(y) -> bool:
    return bool(np.isfinite(np.array(y) if is_single(y) else stack_rows(y)).all())


class _Lie:
    """The space's group action (Runge–Kutta–Munthe-Kaas): its row kernels."""

    def __init__(self, space, exact):
        rows = space.rows
        self.nalg = space.nerror
        self.act, self.algebra, self.scale = rows.act, rows.algebra, rows.scale
        self.finish = rows.renormalize
        self.dexpinv = rows.dexpinv if exact else partial(rows.dexpinv, exact=False)


class _Embedding:
    """Classical Runge–Kutta in the flattened coordinates, then projection."""

    def __init__(self, space):
        self.space, self.rows, self.nalg = space, space.rows, space.nstates

    def act(self, y, th):
        return [a + b for a, b in zip(y, th)]

    def algebra(self, y, acc):
        return self.rows.vector_field(y, acc)

    def dexpinv(self, th, a):
        return a

    def finish(self, y):
        single = is_single(y)
        Y = np.atleast_2d(np.array(y) if single else stack_rows(y).T)
        ok = np.isfinite(Y).all(axis=1)  # (the divergence test reports the rest)
        Y[ok] = self.space.project(Y[ok], check=False)
        return Y[0].tolist() if single else list(np.ascontiguousarray(Y.T))

    def scale(self, y):
        return [abs(v) for v in y]


class _MemberParams:
    """Accelerations of a batch whose members have their own parameters."""

    def __init__(self, plant, params: list[dict]):
        self.plant, self.params = plant, params
        self.batched = bool(getattr(plant, "member_params", False))
        self._prepare()

    def _prepare(self):
        if self.batched:  # (values checked member by member by the caller)
            keys = self.params[0].keys()
            stacked = {k: np.stack([np.asarray(p[k], dtype=float) for p in self.params])
                       for k in keys}
            plant = self.plant
            self.fn = lambda t, x, u: plant.acceleration(
                t if x.ndim == 1 else np.full(len(x), t), x, u, stacked)
        else:
            self.fns = [self.plant.acceleration_function(p) for p in self.params]

    def keep(self, rows) -> None:
        self.params = [self.params[r] for r in rows]
        self._prepare()

    def __call__(self, t, x, u):
        if self.batched:
            return self.fn(t, x, u)
        if x.ndim == 1:
            return self.fns[0](t, x, u)
        return np.stack([np.asarray(f(t, xi, ui)) for f, xi, ui in zip(self.fns, x, u)])


class ManifoldIntegrator:
    """One-step integration of a :class:`~ltvgeo.ManifoldSystem` on its manifold.

    Parameters
    ----------
    plant : ManifoldSystem
    method : {"rkmk4", "rk4", "rkmk45", "rkmk853"}, optional
        ``"rkmk4"``: Runge–Kutta–Munthe-Kaas with the classical RK4 tableau
        and dexp⁻¹ truncated after the second commutator (order 4);
        ``"rk4"``: RK4 in the embedding, then the exact projection;
        ``"rkmk45"``, ``"rkmk853"``: the Dormand–Prince pairs 5(4) and
        8(5,3) with the closed-form dexp⁻¹ (orders 5 and 8, embedded error
        estimates, dense output).
    params : dict, optional
        Overrides of the plant's parameters (checked).
    member_params : sequence of dict, optional
        Parameters of each member of a batch (merged with the plant's,
        checked by the caller). A plant whose class sets
        ``member_params = True`` (the paper's plants) takes them in one
        call, as arrays with a leading batch axis; any other plant is
        evaluated member by member. :meth:`keep` follows the members that
        remain in a batch.

    Attributes
    ----------
    plant, space, method, tableau

    Examples
    --------
    A free rigid body turning at constant rate about a principal axis:

    >>> from ltvgeo import ManifoldSystem, ProductSpace, SO3, so3_exp
    >>> def acc(t, x, u, p):
    ...     return u - np.cross(x[..., 9:], x[..., 9:])
    >>> body = ManifoldSystem(ProductSpace([SO3("R")]), acc, inputs=3,
    ...                       vectorized=True)
    >>> integ = ManifoldIntegrator(body, "rkmk4")
    >>> x0 = np.r_[np.eye(3).ravel(), 0.0, 0.0, 2.0]
    >>> x1 = integ.propagate(0.0, 0.5, x0, np.zeros(3), dt=0.05)
    >>> bool(np.allclose(x1[:9].reshape(3, 3), so3_exp([0, 0, 1.0])))
    True
    """

    def __init__(self, plant, method: str = "rkmk4", *,
                 params: dict[str, Any] | None = None,
                 member_params: list[dict[str, Any]] | None = None):
        from .._checks import choice
        from ..plant import ManifoldSystem

        if not isinstance(plant, ManifoldSystem):
            raise TypeError(f"plant must be a ManifoldSystem, got "
                            f"{type(plant).__name__}")
        spec = _METHODS[choice(method, "method", METHODS)]
        self.plant, self.space, self.method = plant, plant.space, method
        self.tableau = spec.tableau
        self.acceleration = plant.acceleration_function(params)
        self._members = None
        if member_params is not None:
            self._members = _MemberParams(plant, list(member_params))
            self.acceleration = self._members
        self.group = (_Lie(plant.space, spec.exact) if spec.lie
                      else _Embedding(plant.space))
        tab = self.tableau
        self._c = tab.c.tolist()
        # stages whose θ is one earlier stage's derivative times h a_ij
        self._single = [None] + [int(tab.nonzero(i)[0]) if len(tab.nonzero(i)) == 1
                                 else None for i in range(1, tab.nstages)]

    def keep(self, rows) -> None:
        """Keep the per-member parameters of the batch members ``rows``.

        Parameters
        ----------
        rows : array_like of int
            Indices of the members that remain.
        """
        if self._members is not None:
            self._members.keep(rows)

    # containers ----------------------------------------------------------
    @staticmethod
    def rows(x: NDArray):
        """Row container of states (see :mod:`ltvgeo.spaces.base`).

        Parameters
        ----------
        x : ndarray, shape (n,) or (B, n)

        Returns
        -------
        list
            A list of floats for one state, a list of n arrays of shape (B,)
            for a batch.
        """
        return x.tolist() if x.ndim == 1 else list(np.ascontiguousarray(x.T))

    @staticmethod
    def array(y) -> NDArray:
        """States of a row container as an array (inverse of :meth:`rows`).

        Parameters
        ----------
        y : list or ndarray
            Row container.

        Returns
        -------
        ndarray, shape (n,) or (B, n)
        """
        return np.array(y) if is_single(y) else stack_rows(y).T

    # the stages ----------------------------------------------------------
    def derivative(self, t: float, y, u: NDArray):
        """The vector field at ``y`` as an algebra element.

        Parameters
        ----------
        t : float
        y : list or ndarray
            Row container of the state(s).
        u : ndarray, shape (m,) or (m, B)
            Plant input(s).

        Returns
        -------
        list or ndarray
            Row container of the algebra element (layout of ``s`` for the
            Lie-group methods, of ``x`` for ``"rk4"``).
        """
        if u.ndim == 1:
            return self.group.algebra(
                y, np.asarray(self.acceleration(t, np.array(y), u)).tolist())
        acc = np.asarray(self.acceleration(t, stack_rows(y).T, u.T))
        return self.group.algebra(y, list(acc.T))

    @staticmethod
    def combine(h: float, weights: NDArray, K: NDArray):
        """``h Σⱼ wⱼ K[j]``, a linear combination of stage derivatives.

        Parameters
        ----------
        h : float
            Step size.
        weights : ndarray, shape (k,)
        K : ndarray, shape (>= k, nalg) or (>= k, nalg, B)
            Stage derivatives.

        Returns
        -------
        list
            Row container of the algebra element.

        Notes
        -----
        Summed term by term in stage order (zero weights skipped), whole
        arrays at a time: each entry of each member is the same sum as in
        its single run, whatever the batch.
        """
        th = None
        for j, w in enumerate(weights.tolist()):
            if w != 0.0:
                term = (h * w) * K[j]
                th = term if th is None else th + term
        if th is None:
            th = 0.0 * K[0]
        return th.tolist() if th.ndim == 1 else list(th)

    def attempt(self, t: float, h: float, y0, K: NDArray, inputs):
        """Stages of one step of size ``h`` from ``(t, y0)``.

        Parameters
        ----------
        t, h : float
            Start and size of the step.
        y0 : list or ndarray
            Row container of the state(s) at ``t``.
        K : ndarray
            Stage derivatives: ``K[0]`` holds the derivative at ``y0``,
            stages 1 ... s − 1 are written into it.
        inputs : callable
            ``inputs(i, tᵢ, yᵢ)``: the plant input at stage ``i``.

        Returns
        -------
        y1 : list or ndarray
            The new point, cleaned up (row container).
        theta : list or ndarray
            Its algebra increment ``h Σ bᵢ kᵢ``.

        Raises
        ------
        StageDiverged
            If the plant or the controller raises an arithmetic, linear
            algebra or value error at a non-finite stage state.
        """
        tab, g, A, c = self.tableau, self.group, self.tableau.A, self._c
        act, dexpinv, derivative = g.act, g.dexpinv, self.derivative
        y = y0
        try:
            for i in range(1, tab.nstages):
                j = self._single[i]
                if j is None:
                    th = self.combine(h, A[i, :i], K)
                else:
                    th = (h * A[i, j]) * K[j]
                    th = th.tolist() if th.ndim == 1 else list(th)
                y = act(y0, th)
                ti = t + c[i] * h
                store_rows(K[i], dexpinv(th, derivative(ti, y, inputs(i, ti, y))))
        except (ArithmeticError, np.linalg.LinAlgError, ValueError) as exc:
            if _finite(y):
                raise
            raise StageDiverged(f"{type(exc).__name__} in the plant or controller "
                                f"at a non-finite stage state: {exc}") from exc
        th = self.combine(h, tab.b, K)
        return g.finish(g.act(y0, th)), th

    def error_norm(self, K: NDArray, h: float, y0, y1, atol: float,
                   rtol: float) -> float | NDArray:
        """Scaled RMS norm of the embedded error estimate, per member.

        ``h Σ eᵢ kᵢ / (atol + rtol · max(scale(y₀), scale(y₁)))`` per entry of
        the algebra; DOP853 combines its 5th- and 3rd-order estimates as in
        Hairer's code. Sums run in a fixed order, so a member's norm is that
        of its single run.

        Parameters
        ----------
        K : ndarray
            The ``s + 1`` derivatives of the step (the last at ``y1``).
        h : float or ndarray, shape (B,)
            Step size (per member).
        y0, y1 : list
            Row containers at the start and end of the step.
        atol, rtol : float

        Returns
        -------
        float or ndarray, shape (B,)
            ≤ 1 for an acceptable step; ``inf`` where not finite.
        """
        tab, g = self.tableau, self.group
        single = K.ndim == 2
        rows = (lambda y: np.array(y, dtype=float)) if single else stack_rows
        sc = atol + rtol * np.maximum(rows(g.scale(y0)), rows(g.scale(y1)))
        n = tab.nstages + 1
        with np.errstate(all="ignore"):
            e = np.asarray(self.combine(1.0, tab.E[:n], K), dtype=float) / sc
            n5 = _sum_rows(e * e)
            if tab.E3 is None:  # RMS norm over the entries
                en = np.abs(h) * np.sqrt(n5 / self.group.nalg)
            else:
                e3 = np.asarray(self.combine(1.0, tab.E3[:n], K), dtype=float) / sc
                n3 = _sum_rows(e3 * e3)
                den = n5 + 0.01 * n3
                en = np.where(den > 0, np.abs(h) * n5 / np.sqrt(
                    np.where(den > 0, den, 1.0) * self.group.nalg), 0.0)
        en = np.where(np.isfinite(en), en, np.inf)
        return float(en) if single else en

    def dense(self, t: float, h: float, y0, K: NDArray, th1, sigma: NDArray,
              inputs) -> list:
        """States at fractions ``sigma`` of an accepted step (dense output).

        The continuous extension of the tableau applied to the algebra
        coordinates θ(σ) (θ(0) = 0, θ(1) = ``th1``), mapped by
        ``exp(θ(σ))·y₀``.

        Parameters
        ----------
        t, h : float
            Start and size of the step.
        y0 : list or ndarray
            Row container at ``t``.
        K : ndarray
            The ``s + 1`` derivatives of the step (the last at the new
            point) and room for the extra stages.
        th1 : list or ndarray
            The step's algebra increment.
        sigma : ndarray
            Fractions of the step in (0, 1).
        inputs : callable
            ``inputs(j, t_j, y_j)``: the plant input at extra stage ``j``.

        Returns
        -------
        list
            One row container per fraction.
        """
        tab, g = self.tableau, self.group
        dn = tab.dense
        ns = tab.nstages
        for e, (a, ce) in enumerate(zip(dn.a_extra, dn.c_extra)):
            j = ns + 1 + e
            th = self.combine(h, a[:j], K)
            y = g.act(y0, th)
            te = t + ce * h
            store_rows(K[j], g.dexpinv(th, self.derivative(te, y, inputs(e, te, y))))
        nk = ns + 1 + len(dn.c_extra)
        d = np.asarray(th1, dtype=float)
        r = [d, h * K[0] - d, 2.0 * d - h * (K[ns] + K[0])]
        r += list(h * (dn.D @ K[:nk].reshape(nk, -1)).reshape((-1,) + d.shape))
        x = np.reshape(sigma, (-1,) + (1,) * d.ndim)
        theta = np.zeros((len(sigma),) + d.shape)
        for k in range(len(r) + 1, 1, -1):  # r_k is multiplied by σ for even k
            theta += r[k - 2]
            theta *= x if k % 2 == 0 else 1.0 - x
        single = is_single(y0)
        return [g.finish(g.act(y0, th.tolist() if single else list(th)))
                for th in theta]

    # array-level entry points ----------------------------------------------
    def step(self, t: float, x: ArrayLike, u: ArrayLike, h: float) -> NDArray:
        """One step of size ``h`` with the input held constant.

        Parameters
        ----------
        t : float
        x : array_like, shape (n,) or (B, n)
            State(s) on the manifold.
        u : array_like, shape (m,) or (B, m)
            Input(s), held over the step.
        h : float
            Step size.

        Returns
        -------
        ndarray, same shape as ``x``
        """
        x = np.asarray(x, dtype=float)
        y = self.rows(x)
        U = self._inputs(u, x)
        K = np.empty((self.tableau.nstages + 1, self.group.nalg) + x.shape[:-1])
        store_rows(K[0], self.derivative(t, y, U))
        y1, _ = self.attempt(t, float(h), y, K, lambda i, ti, yi: U)
        return np.ascontiguousarray(self.array(y1))

    def propagate(self, t0: float, t1: float, x: ArrayLike, u: ArrayLike, *,
                  dt: float | None = None) -> NDArray:
        """Integrate from ``t0`` to ``t1`` with the input held constant.

        Fixed steps of at most ``dt`` (default: one step); for a closed loop,
        error control, dense output or divergence reports use
        :func:`ltvgeo.simulate`.

        Parameters
        ----------
        t0, t1 : float
        x : array_like, shape (n,) or (B, n)
        u : array_like, shape (m,) or (B, m)
        dt : float, optional
            Largest step.

        Returns
        -------
        ndarray, same shape as ``x``
        """
        from .._checks import positive

        span = float(t1) - float(t0)
        n = 1 if dt is None else max(1, int(np.ceil(span / positive(dt, "dt") - 1e-9)))
        h = span / n
        for k in range(n):
            x = self.step(t0 + k * h, x, u, h)
        return x

    def _inputs(self, u, x):
        m = self.plant.ninputs
        u = np.asarray(u, dtype=float)
        if x.ndim == 1:
            return u.reshape(m)
        return np.ascontiguousarray(np.broadcast_to(u, x.shape[:-1] + (m,)).T)
