"""The one layout normaliser of user callables of time.

Users write functions of time in many ways: vectorized numpy expressions
that return ``(M, *shape)`` or ``(*shape, M)`` for ``M`` times, lists of
components some of which are constants, or plain scalar code that only
accepts one time. :class:`TimeFunction` wraps such a callable once and
evaluates it at real or complex times with one output layout,
``(M, *shape)``. It learns, on the first call with an array of times,
whether the callable is vectorized and remembers it, so that a scalar-only
callable is called in a loop without a failed vectorized attempt before
every call; it counts the calls and the time spent in the loop and warns
once (:class:`SlowCallableWarning`) when a scalar-only callable dominates
the cost, naming the function and the fix.

Numerical method: none (evaluation only). The layouts ``(M, *shape)`` and
``(*shape, M)`` coincide when ``M`` equals every entry of ``shape``; the
callable is then evaluated at one extra (repeated) time so that the time
axis can be identified, and the extra row is dropped.
"""

from __future__ import annotations

import numbers
import time
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from .jet import Jet

__all__ = ["SlowCallableWarning", "TimeFunction", "evaluate"]

#: A slow-callable warning needs this many points evaluated one by one ...
_WARN_POINTS = 1000
#: ... and this many seconds spent doing so.
_WARN_SECONDS = 0.5


class SlowCallableWarning(UserWarning):
    """A user callable of time is not vectorized and dominates the cost."""


def normalize_shape(shape: Any) -> tuple[int, ...] | None:
    """Return ``shape`` as a tuple of non-negative ints (``None`` passes).

    Parameters
    ----------
    shape : None, int or sequence of int
        An output shape.

    Returns
    -------
    tuple of int or None
    """
    if shape is None:
        return None
    if isinstance(shape, numbers.Integral):
        shape = (shape,)
    if isinstance(shape, str) or not all(
            isinstance(s, numbers.Integral) for s in np.atleast_1d(
                np.asarray(shape, dtype=object))):
        raise TypeError(f"shape must be None, an int or a tuple of ints, got "
                        f"{shape!r}")
    try:
        out = tuple(int(s) for s in shape)
    except TypeError as exc:
        raise TypeError(
            f"shape must be None, an int or a tuple of ints, got {shape!r}"
        ) from exc
    if any(s < 0 for s in out):
        raise ValueError(f"shape must have non-negative entries, got {out}")
    return out


def to_array(obj: Any) -> np.ndarray:
    """Convert a callable's output to an array, broadcasting list components.

    Parameters
    ----------
    obj : array_like or (nested) list of array_like
        What the callable returned.

    Returns
    -------
    numpy.ndarray
    """
    if isinstance(obj, (list, tuple)):
        if len(obj) == 0:
            return np.asarray(obj, dtype=float)
        parts = np.broadcast_arrays(*[to_array(o) for o in obj])
        return np.stack(parts)
    if isinstance(obj, Jet):
        raise TypeError("expected an array-valued callable, got a Jet")
    return np.asarray(obj)


def _match_layout(y: np.ndarray, m: int, shape: tuple[int, ...]) -> np.ndarray | None:
    if y.dtype == object:
        return None
    if y.shape == shape:  # constant output
        return np.broadcast_to(y, (m,) + shape).copy()
    if y.shape == (m,) + shape:
        return y
    if y.shape == shape + (m,):
        return np.moveaxis(y, -1, 0)
    return None


def _name_of(fun: Callable) -> str:
    name = getattr(fun, "__qualname__", None) or getattr(fun, "__name__", None)
    return name if name else type(fun).__name__


class TimeFunction:
    """A user callable of time with a normalized output layout.

    Parameters
    ----------
    fun : callable
        ``fun(t)`` for a scalar or a 1-D array of times (real or complex).
        For ``M`` times it may return ``(M, *shape)``, ``(*shape, M)``, a
        constant of shape ``shape``, or a (nested) list of components some
        of which are constants. A callable that fails on arrays, or returns
        another layout, is called once per time.
    shape : int or tuple of int, optional
        Output shape at one time; learned from one scalar call if omitted.
    name : str, optional
        Name used in messages (default: the callable's ``__qualname__``).
    hint : str, optional
        The fix suggested when the callable turns out slow (appended to the
        :class:`SlowCallableWarning`).

    Attributes
    ----------
    fun : callable
    shape : tuple of int or None
        None until learned.
    name : str
    vectorized : bool or None
        Whether ``fun`` accepts arrays of times (None until the first call
        with an array).
    calls : int
        Number of calls of ``fun`` so far.
    loop_points, loop_seconds : int, float
        Times evaluated one by one, and the time spent doing so.
    symmetric : bool
        True once the Schwarz reflection ``f(conj z) = conj f(z)`` has been
        verified (done once per function by :mod:`ltvgeo.taylor.cauchy`).
    radius : float or None
        Time scale of the function: the first circle radius tried by
        :func:`ltvgeo.taylor.taylor_coefficients` (None: 1.0). Set it, or let
        :func:`ltvgeo.taylor.cauchy.estimate_radius` measure it.

    Examples
    --------
    >>> import numpy as np
    >>> from ltvgeo.taylor import TimeFunction
    >>> f = TimeFunction(lambda t: np.array([np.cos(t), np.sin(t), 0.5 * t]))
    >>> f(np.linspace(0.0, 1.0, 4)).shape, f.vectorized
    ((4, 3), True)
    >>> g = TimeFunction(lambda t: [float(np.cos(t)), 2.0])
    >>> g(np.array([0.0, 1.0])).shape, g.vectorized
    ((2, 2), False)
    """

    def __init__(self, fun: Callable, shape: int | Sequence[int] | None = None,
                 name: str | None = None, *, hint: str | None = None) -> None:
        if isinstance(fun, TimeFunction):
            fun = fun.fun
        if not callable(fun):
            raise TypeError(f"f must be callable, got {type(fun).__name__}")
        self.fun = fun
        self.shape = normalize_shape(shape)
        self.name = name if name is not None else _name_of(fun)
        self.hint = hint
        self.vectorized: bool | None = None
        self.calls = 0
        self.loop_points = 0
        self.loop_seconds = 0.0
        self.symmetric = False
        self.radius: float | None = None
        self._warned = False

    def __repr__(self) -> str:
        return (f"TimeFunction({self.name}, shape={self.shape}, "
                f"vectorized={self.vectorized})")

    def learn_shape(self, t0: Any) -> tuple[int, ...]:
        """Output shape from one call at a scalar time (stored).

        Parameters
        ----------
        t0 : float
            A time at which ``fun`` is defined.

        Returns
        -------
        tuple of int
        """
        if self.shape is None:
            try:
                self.calls += 1
                self.shape = to_array(self.fun(t0)).shape
            except Exception as exc:
                tr = float(np.real(t0))
                raise TypeError(
                    f"calling {self.name} at the scalar time t={tr:.17g}"
                    f" failed ({type(exc).__name__}: {exc}); make it accept scalars "
                    "or pass shape="
                ) from exc
        return self.shape

    def __call__(self, t: Any) -> np.ndarray:
        """Evaluate at a scalar or a 1-D array of times.

        Parameters
        ----------
        t : float, complex or array_like
            Scalar or 1-D array of ``M`` times.

        Returns
        -------
        numpy.ndarray
            ``shape`` for scalar ``t``, ``(M, *shape)`` for 1-D ``t``.
        """
        if self.shape is not None and (isinstance(t, (float, complex)) or (
                isinstance(t, (np.ndarray, np.generic)) and t.ndim == 0
                and t.dtype.kind in "fc")):
            try:  # scalar time, known shape: one plain call
                self.calls += 1
                y = to_array(self.fun(t))
            except Exception:
                y = None  # e.g. array-only callables: the general path below
            if y is not None and y.shape == self.shape:
                return y
        t_arr = np.asarray(t)
        if t_arr.dtype.kind not in "biufc":
            raise TypeError(f"t must be real or complex numbers, got dtype "
                            f"{t_arr.dtype}")
        if t_arr.ndim > 1:
            raise ValueError(f"t must be a scalar or a 1-D array, got shape "
                             f"{t_arr.shape}")
        tv = np.atleast_1d(t_arr)
        if tv.dtype.kind in "biu":
            tv = tv.astype(float)
        if self.shape is None:
            if tv.size == 0:
                raise ValueError("cannot learn the output shape from zero times; "
                                 "pass shape")
            self.learn_shape(tv[0])
        out = self._evaluate(tv)
        return out[0] if t_arr.ndim == 0 else out

    def _evaluate(self, tv: np.ndarray) -> np.ndarray:
        shape, m = self.shape, tv.size
        if m == 0:
            return np.empty((0,) + shape, dtype=np.result_type(tv.dtype, float))
        if self.vectorized is not False:
            out = self._vector(tv)
            if out is not None:
                return out
        return self._loop(tv)

    def _vector(self, tv: np.ndarray) -> np.ndarray | None:
        shape, m = self.shape, tv.size
        tcall = tv
        if shape and all(d == m for d in shape):
            tcall = np.append(tv, tv[-1])  # make the time axis identifiable
        try:
            self.calls += 1
            y = to_array(self.fun(tcall))
        except Exception:
            if self.vectorized:  # known to be vectorized: a genuine failure
                raise
            y = None
        res = None if y is None else _match_layout(y, tcall.size, shape)
        if res is None:
            if self.vectorized:
                raise ValueError(
                    f"{self.name} returned shape {getattr(y, 'shape', None)} for "
                    f"{tcall.size} times; expected ({tcall.size}, *{shape}) or "
                    f"(*{shape}, {tcall.size})")
            self.vectorized = False
            return None
        if tcall.size > 1:  # one time proves nothing (float(array([t])) works)
            self.vectorized = True
        return res[:m]

    def _loop(self, tv: np.ndarray) -> np.ndarray:
        rows = []
        start = time.perf_counter()
        for ti in tv:
            self.calls += 1
            yi = to_array(self.fun(ti))
            if yi.shape != self.shape:
                tr = float(np.real(ti))
                raise ValueError(f"{self.name} must return shape {self.shape}, got "
                                 f"shape {yi.shape} at t={tr:.17g}")
            rows.append(yi)
        self.loop_seconds += time.perf_counter() - start
        self.loop_points += tv.size
        self._maybe_warn()
        return np.stack(rows)

    def _maybe_warn(self) -> None:
        if self._warned or not (self.loop_points >= _WARN_POINTS
                                and self.loop_seconds >= _WARN_SECONDS):
            return
        self._warned = True
        per = 1e6 * self.loop_seconds / max(self.loop_points, 1)
        fix = f"; or {self.hint}" if self.hint else ""
        warnings.warn(
            f"{self.name} is not vectorized: it is called once per time point "
            f"({self.loop_points} calls so far, {per:.0f} µs per call, "
            f"{self.loop_seconds:.2f} s). Write it with numpy operations on "
            f"arrays of t (constants as c + 0 * t){fix}",
            SlowCallableWarning, stacklevel=4,
        )


def evaluate(
    f: Callable, t: Any, shape: int | Sequence[int] | None = None
) -> np.ndarray:
    """Evaluate a user callable at many times with a normalized layout.

    Parameters
    ----------
    f : callable or TimeFunction
        ``f(t)`` for a scalar or 1-D array ``t`` (real or complex); layouts
        as in :class:`TimeFunction`. A :class:`TimeFunction` keeps what it
        learned (vectorized or not) between calls; a plain callable is
        wrapped afresh.
    t : float, complex or array_like
        Scalar or 1-D array of ``M`` times.
    shape : int or tuple of int, optional
        Output shape at one time.  If omitted it is learned from one scalar
        call ``f(t[0])``.

    Returns
    -------
    numpy.ndarray
        ``(M, *shape)`` for 1-D ``t``, ``shape`` for scalar ``t``.

    Raises
    ------
    TypeError
        If ``f`` is not callable or ``t`` is not numeric.
    ValueError
        If ``t`` is not 0-D or 1-D, or the output shape is not ``shape``.

    Examples
    --------
    >>> import numpy as np
    >>> from ltvgeo.taylor import evaluate
    >>> f = lambda t: np.array([np.cos(t), np.sin(t), 0.5 * t])
    >>> evaluate(f, np.linspace(0.0, 1.0, 5)).shape
    (5, 3)
    >>> evaluate(lambda t: np.eye(3), [0.0, 1.0]).shape
    (2, 3, 3)
    """
    shape = normalize_shape(shape)
    if isinstance(f, TimeFunction):
        if shape is not None and f.shape is not None and f.shape != shape:
            raise ValueError(f"{f.name} has shape {f.shape}, not {shape}")
        if f.shape is None:
            f.shape = shape
        return f(t)
    return TimeFunction(f, shape)(t)
