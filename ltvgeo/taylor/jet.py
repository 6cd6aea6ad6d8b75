"""Truncated Taylor arithmetic: :class:`Jet` and the functions that act on it.

A :class:`Jet` holds the Taylor coefficients ``c_0 … c_K`` of an
array-valued function of one variable at many expansion points at once
(coefficient axis first). Sums, products, quotients, ``sqrt``, ``exp``,
``log``, ``sin``, ``cos``, powers, cross/dot/matrix products, stacking and
reshaping act on the series exactly, truncated at order K (Taylor-mode
automatic differentiation). The flat maps of the plants are written once on
Jets and give the reference state, input and as many of their derivatives as
wanted.

Numerical method: Cauchy products ``(ab)_k = Σ_j a_j b_{k-j}`` and the
standard recurrences for quotients and elementary functions (Griewank and
Walther, *Evaluating Derivatives*, 2nd ed., SIAM 2008, ch. 13), vectorized
over the value axes; ``O(K²)`` operations per product, no truncation error
beyond round-off.
"""

from __future__ import annotations

import functools
import math
import numbers
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from .._checks import integer

__all__ = [
    "Jet",
    "concatenate",
    "cos",
    "cross",
    "dot",
    "exp",
    "log",
    "matmul",
    "norm",
    "normalize",
    "reciprocal",
    "sin",
    "sqrt",
    "stack",
]


def _expand(c: np.ndarray, nd: int) -> np.ndarray:
    """Insert axes after the coefficient axis so that c has value ndim nd."""
    extra = nd - (c.ndim - 1)
    if extra <= 0:
        return c
    return c.reshape(c.shape[:1] + (1,) * extra + c.shape[1:])


def _coef_pair(a: Jet, b: Jet) -> tuple[np.ndarray, np.ndarray]:
    k = min(a.order, b.order)
    nd = max(a.ndim, b.ndim)
    return _expand(a.coeffs[: k + 1], nd), _expand(b.coeffs[: k + 1], nd)


def _cauchy_product(
    a: np.ndarray, b: np.ndarray, op: Callable = np.multiply
) -> np.ndarray:
    k = a.shape[0]
    first = op(a[0], b[0])
    out = np.empty((k,) + first.shape, dtype=first.dtype)
    out[0] = first
    for j in range(1, k):
        out[j] = op(a[: j + 1], b[j::-1]).sum(axis=0)
    return out


def _const(x: Any, name: str | None = None) -> np.ndarray:
    arr = np.asarray(x)
    if arr.dtype.kind not in "biufc":
        if name is not None:
            raise TypeError(f"{name} must be a number or a numeric array, got "
                            f"{type(x).__name__} {x!r:.40}")
        raise TypeError(f"cannot combine a Jet with {type(x).__name__}")
    return arr


def _require_nonzero(c0: np.ndarray, what: str) -> None:
    """ValueError where a value the series divides by is 0 (no Taylor series:
    infinite derivatives), rather than inf/NaN coefficients."""
    zero = np.asarray(c0) == 0
    if np.any(zero):
        idx = tuple(int(i) for i in np.argwhere(zero)[0]) if zero.ndim else ()
        where = f" at value index {idx}" if idx else ""
        raise ValueError(f"{what} is 0{where}: the result has no Taylor series "
                         f"there (infinite value or derivatives)")


def _add(a: Any, b: Any) -> Jet:
    if isinstance(a, Jet) and isinstance(b, Jet):
        ca, cb = _coef_pair(a, b)
        return Jet(ca + cb)
    if isinstance(b, Jet):
        a, b = b, a
    x = _const(b)
    nd = max(a.ndim, x.ndim)
    c = _expand(a.coeffs, nd)
    bshape = np.broadcast_shapes(c.shape[1:], x.shape)
    out = np.array(np.broadcast_to(c, c.shape[:1] + bshape), dtype=np.result_type(c, x))
    out[0] += x
    return Jet(out)


def _neg(a: Jet) -> Jet:
    return Jet(-a.coeffs)


def _sub(a: Any, b: Any) -> Jet:
    if isinstance(b, Jet):
        return _add(a, _neg(b))
    return _add(a, -_const(b))


def _mul(a: Any, b: Any) -> Jet:
    if isinstance(a, Jet) and isinstance(b, Jet):
        return Jet(_cauchy_product(*_coef_pair(a, b)))
    if isinstance(b, Jet):
        a, b = b, a
    x = _const(b)
    return Jet(_expand(a.coeffs, x.ndim) * x)


def _div(a: Any, b: Any) -> Jet:
    if not isinstance(b, Jet):
        x = _const(b)
        _require_nonzero(x, "the divisor of a Jet")
        return Jet(_expand(a.coeffs, x.ndim) / x)
    if not isinstance(a, Jet):
        a = Jet.constant(a, b.order)
    ca, cb = _coef_pair(a, b)
    _require_nonzero(cb[0], "the value of a Jet divisor")
    shape = np.broadcast_shapes(ca.shape, cb.shape)
    q = np.empty(shape, dtype=np.result_type(ca, cb, float))
    inv0 = 1.0 / cb[0]
    q[0] = ca[0] * inv0
    for k in range(1, shape[0]):
        q[k] = (ca[k] - (cb[1 : k + 1] * q[k - 1 :: -1]).sum(axis=0)) * inv0
    return Jet(q)


class Jet:
    """Truncated Taylor series ``sum_k c[k] tau^k`` with array coefficients.

    The coefficient axis is FIRST: ``coeffs`` has shape ``(K + 1, *shape)``
    where ``shape`` is the value shape (batch and value axes, e.g. ``(M, 3)``
    for ``M`` times of a 3-vector).  All operations act on the value shape
    with numpy semantics and are exact truncated-series operations (Cauchy
    products, ``O(K^2)`` vectorized over the value axes); binary operations
    between Jets of different orders truncate to the lower order.  Constants
    (arrays, scalars) combine with Jets by broadcasting.

    numpy ufuncs ``add, subtract, multiply, divide, negative, positive,
    reciprocal, square, sqrt, exp, log, sin, cos, power`` (scalar exponent),
    ``matmul`` and the functions ``np.stack, np.concatenate, np.cross,
    np.transpose, np.swapaxes, np.sum`` dispatch to Jets, so numpy
    expressions such as ``np.cos(psi)`` work.  ``np.array([jet, ...])`` does
    not (it builds an object array): use :func:`stack`.

    Parameters
    ----------
    coeffs : array_like
        Coefficients, shape ``(K + 1, *shape)``.

    Examples
    --------
    >>> import numpy as np
    >>> from ltvgeo.taylor import Jet
    >>> t = Jet.variable(0.0, 4)
    >>> (1 / (1 - t)).coeffs
    array([1., 1., 1., 1., 1.])
    >>> np.round(np.sin(t).derivatives(), 12) + 0.0
    array([ 0.,  1.,  0., -1.,  0.])
    """

    __slots__ = ("_c",)

    def __init__(self, coeffs: Any) -> None:
        c = np.asarray(coeffs)
        if c.dtype.kind not in "biufc":
            raise TypeError(f"coeffs must be numeric Taylor coefficients, got "
                            f"dtype {c.dtype}")
        if c.ndim < 1 or c.shape[0] < 1:
            raise ValueError(
                f"coeffs must have shape (K + 1, *shape) with K >= 0, got {c.shape}"
            )
        if c.dtype.kind not in "biufc":
            raise TypeError(f"coeffs must be numeric, got dtype {c.dtype}")
        if c.dtype.kind in "biu":
            c = c.astype(float)
        self._c = c

    # ---- construction -----------------------------------------------------
    @classmethod
    def constant(cls, x: Any, order: int) -> Jet:
        """Make a constant Jet: value ``x``, higher coefficients 0.

        Parameters
        ----------
        x : array_like
            The value (its shape is the value shape).
        order : int
            Truncation order ``K``.

        Returns
        -------
        Jet
        """
        order = integer(order, "order", lo=0)
        x = _const(x, "x")
        c = np.zeros((order + 1,) + x.shape, dtype=np.result_type(x, float))
        c[0] = x
        return cls(c)

    @classmethod
    def variable(cls, t: Any, order: int) -> Jet:
        """Make the independent variable: value ``t``, first coefficient 1.

        Parameters
        ----------
        t : array_like
            Expansion point(s), e.g. a 1-D array of times (value shape
            ``t.shape``).
        order : int
            Truncation order ``K``.

        Returns
        -------
        Jet
            ``t + tau``; functions of it give their Taylor series in ``tau``.
        """
        j = cls.constant(t, order)
        if order >= 1:
            j._c[1] = 1.0
        return j

    @classmethod
    def from_taylor(cls, coeffs: Any, axis: int = 0) -> Jet:
        """Make a Jet from Taylor coefficients whose coefficient axis is ``axis``.

        Parameters
        ----------
        coeffs : array_like
            Taylor coefficients ``c_k``.
        axis : int, default 0
            Position of the coefficient axis in ``coeffs``; e.g. ``axis=1`` for
            ``taylor_coefficients(f, t, K)`` at an array of times (value shape
            ``(M, *shape)``).

        Returns
        -------
        Jet
        """
        c = np.asarray(coeffs)
        if c.ndim < 1:
            raise ValueError(f"coeffs must have a coefficient axis, got shape "
                             f"{c.shape}")
        axis = integer(axis, "axis", lo=-c.ndim, hi=c.ndim - 1)
        return cls(np.moveaxis(c, axis, 0))

    @classmethod
    def from_callable(cls, f: Callable | Any, t: Any, order: int, **kwargs: Any) -> Jet:
        """Make the Jet of a flat output at times ``t`` via :func:`taylor_coefficients`.

        Parameters
        ----------
        f : callable or protocol object
            The flat output.
        t : float or array_like
            Real time or 1-D array of ``M`` times.
        order : int
            Truncation order ``K``.
        **kwargs
            Passed to :func:`taylor_coefficients` (``shape``, ``radius``, ...).

        Returns
        -------
        Jet
            Value shape ``(M, *shape)`` (``shape`` for scalar ``t``).
        """
        from .cauchy import taylor_coefficients

        c = taylor_coefficients(f, t, order, **kwargs)
        return cls.from_taylor(c, axis=0 if np.ndim(t) == 0 else 1)

    # ---- properties -------------------------------------------------------
    @property
    def coeffs(self) -> np.ndarray:
        """Coefficient array ``(K + 1, *shape)`` (do not modify in place)."""
        return self._c

    @property
    def order(self) -> int:
        """Truncation order ``K``."""
        return self._c.shape[0] - 1

    @property
    def shape(self) -> tuple[int, ...]:
        """Value shape."""
        return self._c.shape[1:]

    @property
    def ndim(self) -> int:
        """Number of value axes."""
        return self._c.ndim - 1

    @property
    def dtype(self) -> np.dtype:
        """Coefficient dtype."""
        return self._c.dtype

    @property
    def value(self) -> np.ndarray:
        """The value ``c[0]``."""
        return self._c[0]

    def derivatives(self) -> np.ndarray:
        """Return the derivatives ``k! c[k]``.

        Returns
        -------
        numpy.ndarray
            Shape ``(K + 1, *shape)``.
        """
        fact = np.array([math.factorial(k) for k in range(self.order + 1)], dtype=float)
        return self._c * fact.reshape((-1,) + (1,) * self.ndim)

    def derivative(self) -> Jet:
        """Differentiate: ``d[k] = (k + 1) c[k + 1]``.

        Returns
        -------
        Jet
            The derivative series, of order ``K - 1``.

        Raises
        ------
        ValueError
            For a Jet of order 0.
        """
        if self.order == 0:
            raise ValueError("cannot differentiate a Jet of order 0")
        k = np.arange(1, self.order + 1, dtype=float).reshape((-1,) + (1,) * self.ndim)
        return Jet(self._c[1:] * k)

    def truncate(self, order: int) -> Jet:
        """Truncate the series to a lower order.

        Parameters
        ----------
        order : int
            New order, ``<= K``.

        Returns
        -------
        Jet
        """
        order = integer(order, "order", lo=0)
        if order > self.order:
            raise ValueError(f"order {order} exceeds the Jet's order {self.order}")
        return Jet(self._c[: order + 1])

    def __repr__(self) -> str:
        return f"Jet(order={self.order}, shape={self.shape})"

    def __len__(self) -> int:
        if self.ndim == 0:
            raise TypeError("len() of a scalar Jet")
        return self.shape[0]

    def __iter__(self) -> Any:
        for i in range(len(self)):
            yield self[i]

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        raise TypeError(
            "a Jet cannot be converted to a numpy array (np.array([jet, ...]) "
            "would build an object array): use ltvgeo.taylor.stack([...]) to "
            "combine Jets, or .coeffs / .value / .derivatives() for arrays"
        )

    # ---- indexing and shape ----------------------------------------------
    def __getitem__(self, key: Any) -> Jet:
        if not isinstance(key, tuple):
            key = (key,)
        return Jet(self._c[(slice(None),) + key])

    def _axis(self, axis: int, nd: int | None = None) -> int:
        nd = self.ndim if nd is None else nd
        if not -nd <= axis < nd:
            raise ValueError(f"axis {axis} out of range for value ndim {nd}")
        return axis % nd + 1

    def transpose(self, *axes: Any) -> Jet:
        """Permute value axes (reversed if none given), like ``ndarray.transpose``.

        Parameters
        ----------
        *axes : int or tuple of int, optional
            Permutation of the value axes.

        Returns
        -------
        Jet
        """
        if len(axes) == 1 and (axes[0] is None or isinstance(axes[0], (tuple, list))):
            axes = axes[0]
        if not axes:
            perm = tuple(range(self.ndim, 0, -1))
        else:
            perm = tuple(self._axis(a) for a in axes)
        return Jet(self._c.transpose((0,) + perm))

    @property
    def T(self) -> Jet:  # noqa: N802
        """Value axes reversed."""
        return self.transpose()

    @property
    def mT(self) -> Jet:  # noqa: N802
        """Last two value axes swapped (matrix transpose)."""
        return self.swapaxes(-1, -2)

    def swapaxes(self, axis1: int, axis2: int) -> Jet:
        """Swap two value axes.

        Parameters
        ----------
        axis1, axis2 : int
            Value axes (negative counts from the end).

        Returns
        -------
        Jet
        """
        return Jet(self._c.swapaxes(self._axis(axis1), self._axis(axis2)))

    def reshape(self, *shape: Any) -> Jet:
        """Reshape the value axes.

        Parameters
        ----------
        *shape : int or tuple of int
            New value shape (one entry may be -1).

        Returns
        -------
        Jet
        """
        if len(shape) == 1 and isinstance(shape[0], (tuple, list)):
            shape = tuple(shape[0])
        return Jet(self._c.reshape(self._c.shape[:1] + tuple(shape)))

    def sum(self, axis: int | tuple[int, ...] | None = None) -> Jet:
        """Sum over value axes.

        Parameters
        ----------
        axis : int or tuple of int, optional
            Value axes to sum over (all if None).

        Returns
        -------
        Jet
        """
        if axis is None:
            ax = tuple(range(1, self._c.ndim))
        elif isinstance(axis, tuple):
            ax = tuple(self._axis(a) for a in axis)
        else:
            ax = self._axis(axis)
        return Jet(self._c.sum(axis=ax))

    # ---- arithmetic --------------------------------------------------------
    def __neg__(self) -> Jet:
        return _neg(self)

    def __pos__(self) -> Jet:
        return self

    def __add__(self, other: Any) -> Jet:
        return _add(self, other)

    __radd__ = __add__

    def __sub__(self, other: Any) -> Jet:
        return _sub(self, other)

    def __rsub__(self, other: Any) -> Jet:
        return _add(_neg(self), other)

    def __mul__(self, other: Any) -> Jet:
        return _mul(self, other)

    __rmul__ = __mul__

    def __truediv__(self, other: Any) -> Jet:
        return _div(self, other)

    def __rtruediv__(self, other: Any) -> Jet:
        return _div(other, self)

    def __pow__(self, p: Any) -> Jet:
        return _power(self, p)

    def __rpow__(self, base: Any) -> Jet:
        return _power(base, self)

    def __matmul__(self, other: Any) -> Jet:
        return matmul(self, other)

    def __rmatmul__(self, other: Any) -> Jet:
        return matmul(other, self)

    # ---- numpy interoperability -------------------------------------------
    def __array_ufunc__(
        self, ufunc: Any, method: str, *inputs: Any, **kwargs: Any
    ) -> Any:
        if method != "__call__" or kwargs:
            return NotImplemented
        handler = _UFUNCS.get(ufunc)
        if handler is None:
            return NotImplemented
        return handler(*inputs)

    def __array_function__(self, func: Any, types: Any, args: Any, kwargs: Any) -> Any:
        handler = _FUNCTIONS.get(func)
        if handler is None:
            return NotImplemented
        return handler(*args, **kwargs)


def _power(a: Any, p: Any) -> Jet:
    if not isinstance(a, Jet) or isinstance(p, Jet):
        return exp(log(a) * p)
    if isinstance(p, numbers.Integral) and p >= 0:
        out = Jet.constant(np.ones(a.shape, dtype=a.dtype), a.order)
        base, e = a, int(p)
        while e:  # exact repeated squaring (works for a_0 = 0)
            if e & 1:
                out = out * base
            e >>= 1
            if e:
                base = base * base
        return out
    p = float(p) if not np.ndim(p) else np.asarray(p, dtype=float)
    c = a.coeffs
    b = np.empty(
        np.broadcast_shapes(c.shape, np.shape(p)), dtype=np.result_type(c, float)
    )
    if a.order:
        _require_nonzero(c[0], "the base of a Jet to a non-integer power")
    b[0] = c[0] ** p
    inv0 = 1.0 / c[0] if a.order else 0.0
    i = np.arange(1, a.order + 1, dtype=float).reshape((-1,) + (1,) * a.ndim)
    for k in range(1, a.order + 1):
        wts = (p + 1.0) * i[:k] - k
        b[k] = (wts * c[1 : k + 1] * b[k - 1 :: -1]).sum(axis=0) * inv0 / k
    return Jet(b)


def _weights(k: int, nd: int) -> np.ndarray:
    return np.arange(1, k + 1, dtype=float).reshape((-1,) + (1,) * nd)


_UNARY_DOC = """{summary}

    Parameters
    ----------
    a : Jet or array_like
        Argument; a Jet gives the exact truncated series, an array the
        plain numpy result.

    Returns
    -------
    Jet or numpy.ndarray
        Same type and value shape as ``a``.
    """


def _unary(summary: str, on_array: Callable) -> Callable:
    """Make ``series(a: Jet) -> Jet`` a function of Jets or arrays."""
    def wrap(series: Callable) -> Callable:
        @functools.wraps(series)
        def f(a: Any) -> Any:
            return series(a) if isinstance(a, Jet) else on_array(a)

        f.__doc__ = _UNARY_DOC.format(summary=summary)
        return f

    return wrap


def _empty(a: Jet) -> tuple[np.ndarray, np.ndarray]:
    """The coefficients of ``a`` and an empty array for a result of its shape."""
    c = a.coeffs
    return c, np.empty(c.shape, dtype=np.result_type(c, float))


@_unary("Square root of a Jet (exact recurrence) or an array (``np.sqrt``).",
        np.sqrt)
def sqrt(a: Jet) -> Jet:
    c, s = _empty(a)
    if a.order:
        _require_nonzero(c[0], "the value under the square root of a Jet")
    s[0] = np.sqrt(c[0])
    inv = 0.5 / s[0] if a.order else 0.0
    for k in range(1, a.order + 1):
        acc = c[k] - (s[1:k] * s[k - 1 : 0 : -1]).sum(axis=0) if k > 1 else c[k]
        s[k] = acc * inv
    return Jet(s)


@_unary("Compute ``1 / a`` for a Jet (exact recurrence) or an array.",
        lambda a: 1.0 / np.asarray(a))
def reciprocal(a: Jet) -> Jet:
    return _div(1.0, a)


@_unary("Exponential of a Jet or an array.", np.exp)
def exp(a: Jet) -> Jet:
    c, e = _empty(a)
    e[0] = np.exp(c[0])
    i = _weights(a.order, a.ndim)
    for k in range(1, a.order + 1):
        e[k] = (i[:k] * c[1 : k + 1] * e[k - 1 :: -1]).sum(axis=0) / k
    return Jet(e)


@_unary("Natural logarithm of a Jet or an array.", np.log)
def log(a: Jet) -> Jet:
    c, out = _empty(a)
    _require_nonzero(c[0], "the value under the logarithm of a Jet")
    out[0] = np.log(c[0])
    inv0 = 1.0 / c[0]
    for k in range(1, a.order + 1):
        acc = c[k]
        if k > 1:
            wts = (k - _weights(k - 1, a.ndim)) / k  # (k - i)/k, i = 1..k-1
            acc = acc - (wts * c[1:k] * out[k - 1 : 0 : -1]).sum(axis=0)
        out[k] = acc * inv0
    return Jet(out)


def _sincos(a: Jet) -> tuple[Jet, Jet]:
    c, s = _empty(a)
    co = np.empty_like(s)
    s[0] = np.sin(c[0])
    co[0] = np.cos(c[0])
    i = _weights(a.order, a.ndim)
    for k in range(1, a.order + 1):
        ia = i[:k] * c[1 : k + 1]
        s[k] = (ia * co[k - 1 :: -1]).sum(axis=0) / k
        co[k] = -(ia * s[k - 1 :: -1]).sum(axis=0) / k
    return Jet(s), Jet(co)


@_unary("Sine of a Jet or an array.", np.sin)
def sin(a: Jet) -> Jet:
    return _sincos(a)[0]


@_unary("Cosine of a Jet or an array.", np.cos)
def cos(a: Jet) -> Jet:
    return _sincos(a)[1]


def dot(a: Any, b: Any) -> Any:
    """Inner product over the last (value) axis, with broadcasting.

    Parameters
    ----------
    a, b : Jet or array_like
        Operands; their value shapes broadcast.  For arrays this is
        ``(a * b).sum(-1)`` (not ``np.dot``).

    Returns
    -------
    Jet or numpy.ndarray
        The broadcast value shape without its last axis.
    """
    if not isinstance(a, Jet) and not isinstance(b, Jet):
        return (np.asarray(a) * np.asarray(b)).sum(axis=-1)
    return _mul(a, b).sum(axis=-1)


def norm(a: Any) -> Any:
    """Euclidean norm over the last axis, ``sqrt(dot(a, a))`` (exact for Jets).

    Parameters
    ----------
    a : Jet or array_like
        Vectors along the last axis (must not vanish for Jets of order > 0).

    Returns
    -------
    Jet or numpy.ndarray
        Value shape of ``a`` without its last axis.
    """
    return sqrt(dot(a, a))


def normalize(a: Any) -> Any:
    """Normalize vectors, ``a / norm(a)`` over the last axis (exact for Jets).

    Parameters
    ----------
    a : Jet or array_like
        Non-zero vectors along the last axis.

    Returns
    -------
    Jet or numpy.ndarray
        Unit vectors, same shape as ``a``.
    """
    n = norm(a)
    if isinstance(n, Jet):
        return a * reciprocal(n)[..., None]
    return np.asarray(a) / n[..., None]


def cross(a: Any, b: Any) -> Any:
    """Cross product over the last axis (length 3) of Jets and/or arrays.

    Parameters
    ----------
    a, b : Jet or array_like
        3-vectors along the last axis; the other axes broadcast.

    Returns
    -------
    Jet or numpy.ndarray
        ``a x b`` (a Jet if either operand is one).
    """
    if not isinstance(a, Jet) and not isinstance(b, Jet):
        return np.cross(a, b)
    if isinstance(a, Jet) and isinstance(b, Jet):
        return Jet(_cauchy_product(*_coef_pair(a, b), op=lambda x, y: np.cross(x, y)))
    if isinstance(a, Jet):
        x = _const(b)
        return Jet(np.cross(_expand(a.coeffs, x.ndim), x))
    x = _const(a)
    return Jet(np.cross(x, _expand(b.coeffs, x.ndim)))


def matmul(a: Any, b: Any) -> Any:
    """Matrix product over the last two value axes (numpy ``matmul`` rules).

    Parameters
    ----------
    a, b : Jet or array_like
        Either side may be a Jet or a constant array; a 1-D value shape is a
        vector as in ``np.matmul``.  For a batch of vectors use
        ``v[..., None]``.  Leading (batch) axes broadcast.

    Returns
    -------
    Jet or numpy.ndarray
        ``a @ b`` (a Jet if either operand is one).
    """
    ja, jb = isinstance(a, Jet), isinstance(b, Jet)
    if not ja and not jb:
        return np.matmul(a, b)
    xa = a.coeffs if ja else _const(a)
    xb = b.coeffs if jb else _const(b)
    nda = a.ndim if ja else xa.ndim
    ndb = b.ndim if jb else xb.ndim
    if nda == 0 or ndb == 0:
        raise ValueError("matmul: operands must have at least one value axis")
    a_vec, b_vec = nda == 1, ndb == 1
    if a_vec:
        xa = xa[..., None, :]
        nda = 2
    if b_vec:
        xb = xb[..., None]
        ndb = 2
    nd = max(nda, ndb)
    if ja:
        xa = _expand(xa, nd)
    if jb:
        xb = _expand(xb, nd)
    if ja and jb:
        k = min(a.order, b.order)
        h = _cauchy_product(xa[: k + 1], xb[: k + 1], op=np.matmul)
    else:
        h = np.matmul(xa, xb)
    if a_vec and b_vec:
        h = h[..., 0, 0]
    elif a_vec:
        h = h[..., 0, :]
    elif b_vec:
        h = h[..., 0]
    return Jet(h)


def _as_jets(seq: Sequence[Any]) -> list[Jet]:
    seq = list(seq)
    orders = [s.order for s in seq if isinstance(s, Jet)]
    if not orders:
        raise TypeError("expected at least one Jet")
    k = min(orders)
    jets = [s.truncate(k) if isinstance(s, Jet) else Jet.constant(s, k) for s in seq]
    shape = np.broadcast_shapes(*(j.shape for j in jets))
    return [
        Jet(np.broadcast_to(_expand(j.coeffs, len(shape)), (k + 1,) + shape))
        for j in jets
    ]


def stack(arrays: Sequence[Any], axis: int = 0) -> Any:
    """Stack Jets (and constants, broadcast to a common shape) on a new value axis.

    Parameters
    ----------
    arrays : sequence of Jet or array_like
        Items to stack; constants and Jets of different value shapes are
        broadcast, Jets of different orders truncated to the lowest.
    axis : int, default 0
        Position of the new axis among the value axes.

    Returns
    -------
    Jet or numpy.ndarray
        A Jet if any item is one, else ``np.stack`` of the broadcast arrays.

    Examples
    --------
    >>> import numpy as np
    >>> from ltvgeo.taylor import Jet, stack
    >>> t = Jet.variable(np.zeros(4), 3)
    >>> stack([np.cos(t), np.sin(t), 0.5 * t], axis=-1).shape
    (4, 3)
    """
    arrays = list(arrays)
    if not any(isinstance(a, Jet) for a in arrays):
        return np.stack(np.broadcast_arrays(*arrays), axis=axis)
    jets = _as_jets(arrays)
    nd = jets[0].ndim + 1
    ax = jets[0]._axis(axis, nd)
    return Jet(np.stack([j.coeffs for j in jets], axis=ax))


def concatenate(arrays: Sequence[Any], axis: int = 0) -> Any:
    """Concatenate Jets (and constants) along an existing value axis.

    Parameters
    ----------
    arrays : sequence of Jet or array_like
        Items with equal value shapes except along ``axis``.
    axis : int, default 0
        Value axis to join along.

    Returns
    -------
    Jet or numpy.ndarray
        A Jet if any item is one, else ``np.concatenate(arrays, axis)``.
    """
    arrays = list(arrays)
    if not any(isinstance(a, Jet) for a in arrays):
        return np.concatenate(arrays, axis=axis)
    seq = []
    k = min(a.order for a in arrays if isinstance(a, Jet))
    for a in arrays:
        seq.append(a.truncate(k) if isinstance(a, Jet) else Jet.constant(a, k))
    nd = seq[0].ndim
    ax = seq[0]._axis(axis, nd)
    return Jet(np.concatenate([j.coeffs for j in seq], axis=ax))


def _np_transpose(a: Jet, axes: Any = None) -> Jet:
    return a.transpose(axes)


def _np_sum(a: Jet, axis: Any = None) -> Jet:
    return a.sum(axis)


_UFUNCS: dict[Any, Callable] = {
    np.add: _add,
    np.subtract: _sub,
    np.multiply: _mul,
    np.true_divide: _div,
    np.negative: _neg,
    np.positive: lambda a: a,
    np.reciprocal: reciprocal,
    np.square: lambda a: _mul(a, a),
    np.sqrt: sqrt,
    np.exp: exp,
    np.log: log,
    np.sin: sin,
    np.cos: cos,
    np.power: _power,
    np.matmul: matmul,
}

_FUNCTIONS: dict[Any, Callable] = {
    np.stack: stack,
    np.concatenate: concatenate,
    np.cross: cross,
    np.transpose: _np_transpose,
    np.swapaxes: lambda a, axis1, axis2: a.swapaxes(axis1, axis2),
    np.sum: _np_sum,
}
