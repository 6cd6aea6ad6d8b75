"""Control laws for the stepping loop, and the plant-side effects around them.

A law is evaluated at stage ``j`` of the times it was last prepared for
(:meth:`Law.prepare` evaluates what is known in advance, e.g. ``x_d``,
``u_d`` and ``K``, at all stage times of a step or of the whole grid, in one
vectorized call each). It takes the state as a row container (a list for
one state, an (n, B) array for a batch) and returns the input as an array
of shape (m,) or (m, B).

* :class:`GainLaw` — ``u = u_d(t) + K(t) s`` with ``s = error(x, x_d(t))``
  (a ``FiniteHorizonLQR`` or anything with a vectorized ``K(t)`` and a
  reference);
* :class:`CallableLaw` — any ``u(t, x)``, batched if it supports it;
* :class:`FeedforwardLaw` — open loop, ``u = u_d(t)``;
* :class:`Limited` and :class:`Noisy` — input limits and measurement noise
  around any law; :class:`Disturbance` — a matched disturbance added to
  the plant input (not to the recorded input).
"""

from __future__ import annotations

import warnings
from typing import Any, Protocol, runtime_checkable

import control
import numpy as np
from numpy.typing import NDArray

from ..spaces.base import is_single, stack_rows

__all__: list[str] = []  # (laws and protocols are used by ltvgeo.simulate.api)


@runtime_checkable
class ReferenceLike(Protocol):
    """What :func:`ltvgeo.simulate` needs of a reference (duck-typed).

    ``state(t)`` and ``input(t)`` for a scalar ``t`` (1-D arrays) or a 1-D
    array of N times (N × n, N × m), and the interval ``t_span``.
    """

    t_span: tuple[float, float]

    def state(self, t):
        """Reference state(s) at ``t``.

        Parameters
        ----------
        t : float or array_like, shape (N,)

        Returns
        -------
        ndarray, shape (n,) or (N, n)
        """

    def input(self, t):
        """Reference input(s) at ``t``.

        Parameters
        ----------
        t : float or array_like, shape (N,)

        Returns
        -------
        ndarray, shape (m,) or (N, m)
        """


@runtime_checkable
class GainSchedule(Protocol):
    """A gain-scheduled controller (e.g. ``FiniteHorizonLQR``): a vectorized
    ``K(t)`` returning (N, m, nerror) for N times, with its reference as
    ``.reference`` (or ``.ltv.reference``)."""

    def K(self, t):  # noqa: N802
        """Gains at the times ``t``.

        Parameters
        ----------
        t : array_like, shape (N,)

        Returns
        -------
        ndarray, shape (N, m, nerror)
        """

def _batch_size(y) -> int | None:
    """Members of a row container (None for a single state)."""
    return None if is_single(y) else len(y[0])


def gain_product(K: NDArray, s) -> NDArray:
    """``K s`` for a gain matrix and an error container.

    Each entry is summed over the columns of ``K`` in order, a product and
    an addition at a time, so a member's input is that of its single run
    whatever the batch (a BLAS product's rounding may depend on the batch
    size): in Python floats for one state (and a batch of one), by
    ``numpy.einsum`` over the rows of a larger batch, whose loop runs over
    the members innermost and accumulates the columns in order (for a
    single column einsum reorders its loop, hence the float path;
    tests/test_studies.py checks chunk sizes 1, odd and full).

    Returns an array of shape (m,) or (m, B).
    """
    single = is_single(s)
    if single or len(s[0]) == 1:
        v = s if single else [float(r[0]) for r in s]
        out = [0.0] * K.shape[0]
        for i, row in enumerate(K.tolist()):
            acc = row[0] * v[0]
            for k in range(1, len(row)):
                acc = acc + row[k] * v[k]
            out[i] = acc
        return np.array(out) if single else np.array(out)[:, None]
    return np.einsum("mk,kb->mb", K, stack_rows(s))


class Law:
    """Base class: a control law evaluated at prepared stage times."""

    #: whether the law uses the error ``s`` of the state (then the loop may
    #: pass the ``s`` it computed for the divergence test)
    uses_error = False
    #: the reference the law tracks (None if it has none)
    reference: Any = None

    def prepare(self, tau: NDArray) -> None:
        """Precompute what is known at the stage times ``tau``."""

    def __call__(self, j: int, t: float, y, s=None) -> NDArray:
        raise NotImplementedError

    @property
    def gain(self) -> GainLaw | None:
        """The gain law inside (through wrappers), if any."""
        return None


class FeedforwardLaw(Law):
    """No controller: ``u = u_d(t)`` with a reference, else 0."""

    def __init__(self, m: int, reference):
        self.m, self.reference = m, reference

    def prepare(self, tau):
        if self.reference is None:
            self.ud = np.zeros((len(tau), self.m))
        else:
            self.ud = np.asarray(self.reference.input(tau), dtype=float).reshape(
                len(tau), self.m)

    def __call__(self, j, t, y, s=None):
        B = _batch_size(y)
        if B is None:
            return self.ud[j]
        return np.broadcast_to(self.ud[j][:, None], (self.m, B))


class GainLaw(Law):
    """``u = u_d(t) − K(t) s``, ``s = error(x, x_d(t))``; K, x_d, u_d precomputed.

    python-control's and Drake's sign: ``K = R⁻¹BᵀS`` for an LQR.
    """

    uses_error = True

    def __init__(self, K, reference, space, convention: str, m: int):
        self.Kfun, self.reference, self.space = K, reference, space
        self.convention, self.m, self.nerr = convention, m, space.nerror
        self._error = space.rows.error
        self.tau = None

    @property
    def gain(self):
        return self

    def freeze(self) -> None:
        """Keep only the data prepared at the current times (no controller or
        reference objects): a light law to ship to other processes, for
        runs on the same stage times (fixed steps)."""
        self.Kfun = _Prepared(self.tau)
        self.reference = _Prepared(self.tau)

    def prepare(self, tau):
        if self.tau is not None and np.array_equal(tau, self.tau):
            return  # (a plan run on many batches prepares its grid once)
        self.tau = np.array(tau, dtype=float)
        K = np.asarray(self.Kfun(tau), dtype=float)
        if K.shape != (len(tau), self.m, self.nerr):
            raise ValueError(
                f"controller.K(t) must return shape (N, {self.m}, {self.nerr}) for "
                f"N times, got {K.shape}")
        self.K = K
        self.ud = np.asarray(self.reference.input(tau), dtype=float).reshape(
            len(tau), self.m)
        xd = np.asarray(self.reference.state(tau), dtype=float)
        self.xd_array = xd.reshape(len(tau), xd.shape[-1])
        self.xd = self.xd_array.tolist()

    def xd_at(self, j: int, like=None):
        """``x_d`` at stage ``j`` as a container (floats, for every member)."""
        return self.xd[j]

    def __call__(self, j, t, y, s=None):
        if s is None:
            s = self._error(y, self.xd[j], None, self.convention)
        u = gain_product(self.K[j], s)
        return self.ud[j] - u if u.ndim == 1 else self.ud[j][:, None] - u


class _Prepared:
    """Stands for a frozen law's gain and reference: nothing to evaluate."""

    def __init__(self, tau):
        self.tau = tau

    def __call__(self, tau):
        raise ValueError("a frozen law is prepared for its own stage times only")

    state = input = __call__


class CallableLaw(Law):
    """Any callable ``u(t, x)``; batched if it supports it (probed), else looped."""

    def __init__(self, fn, m: int, vectorized: bool | None = None,
                 name: str = "controller"):
        self.fn, self.m, self.vectorized, self.name = fn, m, vectorized, name

    def _one(self, t, x):
        u = np.asarray(self.fn(t, x), dtype=float)
        if u.size != self.m:
            raise ValueError(
                f"{self.name}(t, x) must return {self.m} inputs, got shape {u.shape}")
        return u.reshape(self.m)

    def _loop(self, t, x):
        return np.stack([self._one(t, xi) for xi in x])

    def _batch(self, t, x):
        if self.vectorized is None:  # probe once: batched call == loop?
            ref = self._loop(t, x)
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    ub = np.asarray(self.fn(t, x), dtype=float)
                self.vectorized = bool(ub.shape == ref.shape and np.allclose(
                    ub, ref, rtol=1e-12, atol=1e-12, equal_nan=True))
            except Exception:  # noqa: BLE001 - any failure means "not batched"
                self.vectorized = False
            return ref
        if not self.vectorized:
            return self._loop(t, x)
        u = np.asarray(self.fn(t, x), dtype=float)
        if u.shape != (len(x), self.m):
            raise ValueError(f"batched {self.name}(t, x) must return shape "
                             f"({len(x)}, {self.m}), got {u.shape}")
        return u

    def __call__(self, j, t, y, s=None):
        if is_single(y):
            return self._one(t, np.array(y))
        return self._batch(t, stack_rows(y).T).T


class Disturbance(CallableLaw):
    """A matched disturbance ``d(t, x)`` in input space, added to the plant input.

    ``fn`` is one callable for every member, or a list of one callable per
    member (each called on its member's state).
    """

    def __init__(self, fn, m: int):
        self.members = list(fn) if isinstance(fn, (list, tuple)) else None
        super().__init__(fn if self.members is None else None, m, None,
                         name="disturbance")

    def keep(self, rows) -> None:
        """Keep the disturbances of the surviving batch members ``rows``."""
        if self.members is not None:
            self.members = [self.members[r] for r in rows]

    def __call__(self, j, t, y, s=None):
        if self.members is None:
            return super().__call__(j, t, y, s)
        if is_single(y):
            self.fn = self.members[0]
            return self._one(t, np.array(y))
        X = stack_rows(y).T
        U = np.empty((len(X), self.m))
        for b, (fn, x) in enumerate(zip(self.members, X)):
            self.fn = fn
            U[b] = self._one(t, x)
        return U.T


class Limited(Law):
    """Input limits around a law: ``clip(u, lo, hi)`` or a projection ``P(u)``.

    ``limits`` is a pair of arrays (broadcast to the m inputs; ``±inf`` for
    none) or a callable taking ``u`` of shape (m,) or (B, m) and returning
    the applied input of the same shape.
    """

    def __init__(self, inner: Law, limits, m: int):
        self.inner, self.m = inner, m
        self.reference = inner.reference
        if callable(limits):
            self.project, self.lo = limits, None
        else:
            self.project = None
            self.lo, self.hi = (np.broadcast_to(np.asarray(v, float), (m,)).copy()
                                for v in limits)

    uses_error = property(lambda self: self.inner.uses_error)
    gain = property(lambda self: self.inner.gain)

    def prepare(self, tau):
        self.inner.prepare(tau)

    def __call__(self, j, t, y, s=None):
        u = self.inner(j, t, y, s)
        if self.project is None:
            if u.ndim == 1:
                return np.minimum(np.maximum(u, self.lo), self.hi)
            return np.minimum(np.maximum(u, self.lo[:, None]), self.hi[:, None])
        if u.ndim == 1:
            return np.asarray(self.project(u), dtype=float).reshape(self.m)
        return np.asarray(self.project(u.T), dtype=float).reshape(u.T.shape).T


def noise_streams(seeds, B: int) -> list[np.random.Generator]:
    """One noise generator per member (see ``seed`` of :func:`ltvgeo.simulate`).

    A single int or ``SeedSequence`` gives member ``k`` the child
    ``SeedSequence(entropy, spawn_key=(k,))`` (for ``B = 1`` the seed
    itself, as ``numpy.random.default_rng(seed)``); a ``Generator`` is split
    by ``spawn``; a sequence gives one seed per member.
    """
    from .._checks import integer

    def one(seed, name):
        if seed is None or isinstance(seed, (np.random.Generator,
                                             np.random.SeedSequence)):
            return seed
        return integer(seed, name, lo=0)

    if isinstance(seeds, (list, tuple)):
        if len(seeds) != B:
            raise ValueError(f"seed must be one seed or a sequence of {B} (one per "
                             f"member), got {len(seeds)}")
        return [np.random.default_rng(one(s, f"seed[{k}]"))
                for k, s in enumerate(seeds)]
    seed = one(seeds, "seed")
    if B == 1:
        return [np.random.default_rng(seed)]
    if isinstance(seed, np.random.Generator):
        return seed.spawn(B)
    ss = (seed if isinstance(seed, np.random.SeedSequence)
          else np.random.SeedSequence(seed))
    key = tuple(ss.spawn_key)
    return [np.random.default_rng(np.random.SeedSequence(
        ss.entropy, spawn_key=key + (k,), pool_size=ss.pool_size)) for k in range(B)]


class Noisy(Law):
    """Measurement noise: the law sees ``x ⊕ n = retract(x, n)``.

    ``n`` is a Gaussian tangent vector (layout of ``s``, standard deviations
    ``sigma``), drawn by :meth:`draw` at the start of each control interval
    and held over it. Each member draws from its own generator, in blocks
    of :attr:`BLOCK` draws (a generator's stream does not depend on how it
    is cut into calls, so a member's noise is that of its single run).
    """

    BLOCK = 64

    def __init__(self, inner: Law, space, sigma: NDArray, rngs):
        self.inner, self.space, self.sigma, self.rngs = inner, space, sigma, list(rngs)
        self.reference = inner.reference
        self.n = None
        self._buf, self._pos = None, self.BLOCK

    gain = property(lambda self: self.inner.gain)

    def draw(self, like) -> None:
        """Draw the noise of the next interval for states shaped like ``like``."""
        if self._pos == self.BLOCK:
            ne = len(self.sigma)
            self._buf = np.stack([g.standard_normal((self.BLOCK, ne))
                                  for g in self.rngs], axis=-1)  # (BLOCK, ne, B)
            self._pos = 0
        draw = self._buf[self._pos]
        self._pos += 1
        if is_single(like):
            self.n = (self.sigma * draw[:, 0]).tolist()
        else:
            self.n = list(self.sigma[:, None] * draw)

    def keep(self, rows) -> None:
        """Keep the noise of the surviving batch members ``rows``."""
        self.rngs = [self.rngs[r] for r in rows]
        if self._buf is not None:
            self._buf = self._buf[..., rows]
        if self.n is not None and not is_single(self.n):
            self.n = [r[rows] for r in self.n]

    def prepare(self, tau):
        self.inner.prepare(tau)

    def __call__(self, j, t, y, s=None):
        ym = self.space.rows.retract(y, self.n)
        return self.inner(j, t, ym, None)


# ----------------------------------------------------------------------------
# building a law from what the user passed
# ----------------------------------------------------------------------------
def lqr_parts(controller):
    """(K, reference) of a FiniteHorizonLQR-like object, else None.

    Duck-typed: an object with a callable ``K(t)`` (vectorized, (N, m, n))
    and a reference as ``.reference`` or ``.ltv.reference`` (None if it has
    none). The IOSystem of ``FiniteHorizonLQR.controller()`` takes the same
    path when it carries the LQR as an attribute ``lqr``.
    """
    lqr = controller
    if isinstance(controller, control.InputOutputSystem):
        lqr = getattr(controller, "lqr", None)
        if lqr is None:
            return None
    K = getattr(lqr, "K", None)
    if not callable(K):
        return None
    ref = getattr(lqr, "reference", None)
    if ref is None:
        ref = getattr(getattr(lqr, "ltv", None), "reference", None)
    return K, ref


def controller_span(controller) -> tuple[float, float] | None:
    """Horizon of a controller if it has one (timepts or t_span), else None."""
    for obj in (controller, getattr(controller, "lqr", None),
                getattr(controller, "ltv", None)):
        if obj is None:
            continue
        tp = getattr(obj, "timepts", None)
        if tp is not None and np.ndim(tp) == 1 and len(tp) >= 2:
            return float(tp[0]), float(tp[-1])
        ts = getattr(obj, "t_span", None)
        if ts is not None and np.all(np.isfinite(ts)):
            return float(ts[0]), float(ts[1])
    return None


def _iosystem_law(sys, plant):
    if sys.nstates != 0:
        raise ValueError(
            f"controller IOSystem {sys.name!r} must have no states (a static "
            f"state feedback), got {sys.nstates}")
    if sys.ninputs != plant.nstates or sys.noutputs != plant.ninputs:
        raise ValueError(
            f"controller IOSystem {sys.name!r} must map the {plant.nstates} plant "
            f"states to the {plant.ninputs} plant inputs, got {sys.ninputs} inputs "
            f"and {sys.noutputs} outputs")
    empty = np.zeros(0)

    def fn(t, x):
        return sys.output(t, empty, x)

    return CallableLaw(fn, plant.ninputs, vectorized=False, name="controller.output")


def as_control_law(controller, plant, reference, *, convention="consistent",
                   vectorized=None) -> tuple[Law, Any]:
    """Turn ``controller`` into a :class:`Law` and the reference it tracks.

    Returns
    -------
    law : Law
    reference : Reference-like or None
        ``reference`` if given, else the controller's own.
    """
    m = plant.ninputs
    if controller is None:
        return FeedforwardLaw(m, reference), reference
    parts = lqr_parts(controller)
    if parts is not None:
        K, ref = parts
        ref = reference if ref is None else ref
        if ref is None:
            raise ValueError(
                "controller has a gain K(t) but no reference (expected .reference "
                "or .ltv.reference, or pass reference=) to compute the error from")
        law = GainLaw(K, ref, plant.space, convention, m)
        return law, (reference if reference is not None else ref)
    if isinstance(controller, control.NonlinearIOSystem):
        return _iosystem_law(controller, plant), reference
    if isinstance(controller, control.InputOutputSystem):
        raise TypeError(f"controller must be a static NonlinearIOSystem, got "
                        f"{type(controller).__name__}")
    if callable(controller):
        return CallableLaw(controller, m, vectorized=vectorized), reference
    raise TypeError(
        "controller must be None, a callable u(t, x), a NonlinearIOSystem with no "
        f"states, or a FiniteHorizonLQR; got {type(controller).__name__}")


def _generic(labels, prefix) -> bool:
    return list(labels) == [f"{prefix}[{i}]" for i in range(len(labels))]


def _names(labels) -> str:
    labels = list(labels)
    return ", ".join(labels[:4]) + (", ..." if len(labels) > 4 else "")


def check_reference(reference, plant, t0: float, what: str) -> None:
    """Raise ``ValueError`` if a reference does not fit the plant's state/input.

    Sizes are compared at ``t0``; labels when the reference has its own
    (not the generic ``x[i]``).
    """
    name = f"plant {plant.name!r}"
    n, m = getattr(reference, "nstates", None), getattr(reference, "ninputs", None)
    if isinstance(n, int) and isinstance(m, int):  # sizes known without a call
        xd, ud = np.empty(n), np.empty(m)
    else:
        xd = np.asarray(reference.state(t0))
        ud = np.asarray(reference.input(t0))
    if xd.shape != (plant.nstates,):
        raise ValueError(
            f"{what} has states of shape {xd.shape} but {name} has {plant.nstates} "
            f"states ({_names(plant.state_labels)}); they do not belong together")
    if ud.shape != (plant.ninputs,):
        raise ValueError(
            f"{what} has inputs of shape {ud.shape} but {name} has {plant.ninputs} "
            f"inputs ({_names(plant.input_labels)})")
    labels = getattr(reference, "state_labels", None)
    if labels is not None and not _generic(labels, "x") \
            and list(labels) != list(plant.state_labels):
        raise ValueError(f"{what} has states ({_names(labels)}) but {name} has "
                         f"({_names(plant.state_labels)})")


def check_gain(controller, law: GainLaw, plant, t0: float) -> None:
    """Raise ``ValueError`` if a gain schedule does not fit the plant."""
    lqr = getattr(controller, "lqr", controller)
    table = getattr(lqr, "K_table", None)
    if isinstance(table, np.ndarray) and table.ndim == 3:  # a FiniteHorizonLQR
        K = table[:1]
    else:
        K = np.asarray(law.Kfun(np.array([t0])))
    want = (1, plant.ninputs, plant.space.nerror)
    if K.shape != want:
        raise ValueError(
            f"controller.K(t) must return shape (N, {want[1]}, {want[2]}) (inputs x "
            f"error states of plant {plant.name!r}), got {K.shape}")
    labels = getattr(lqr, "state_labels", None)
    err = plant.space.error_labels
    if labels is not None and not _generic(labels, "s") and list(labels) != err:
        raise ValueError(
            f"controller's gains are for error states ({_names(labels)}) but plant "
            f"{plant.name!r} has error states ({_names(err)}); the controller was "
            "designed for another system")
