"""The one set of argument validators of ltvgeo.

Every public entry point checks its arguments with these functions, so that
a bad value gets the same kind of error everywhere (numpy's and scipy's
habit):

* ``TypeError`` when the *kind* of value is wrong (a string where a number
  is expected, a complex array, a bool where an integer is expected);
* ``ValueError`` when the kind is right but the value is not (out of range,
  wrong shape, not finite, not symmetric positive semidefinite).

Each message names the argument and says what was expected and what was
given. numpy scalars (``np.float32(1e-6)``, ``np.int64(3)``) and 0-d arrays
are accepted wherever a Python number is.

Times: a time may exceed a span by ``SPAN_RTOL · max(1, |t0|, |t1|)``
(round-off in grids built by the caller); that is the only span tolerance
in the package.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "SPAN_RTOL",
    "real",
    "positive",
    "nonnegative",
    "fraction",
    "integer",
    "choice",
    "boolean",
    "function",
    "real_array",
    "span",
    "times_in_span",
    "time_grid",
    "weight",
    "labels",
    "text",
    "no_unknown",
]

#: Relative tolerance by which a time may exceed a span (round-off of grids).
SPAN_RTOL = 1e-9


def _show(value: Any) -> str:
    """Short repr for messages (arrays abbreviated)."""
    if isinstance(value, np.ndarray) and value.size > 6:
        return f"array of shape {value.shape}"
    r = repr(value)
    return r if len(r) <= 80 else r[:77] + "..."


def _is_real_number(value: Any) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return False
    if isinstance(value, numbers.Real):
        return True
    return (isinstance(value, np.ndarray) and value.ndim == 0
            and value.dtype.kind in "iuf")


def real(value: Any, name: str, *, lo: float | None = None, hi: float | None = None,
         lo_open: bool = False, hi_open: bool = False, finite: bool = True,
         allow_none: bool = False) -> float | None:
    """Return ``value`` as a float, checking its type and range.

    Parameters
    ----------
    value : Any
        The argument.
    name : str
        Its name, for messages.
    lo, hi : float, optional
        Bounds of the admitted interval.
    lo_open, hi_open : bool, optional
        Whether the bounds are excluded.
    finite : bool, optional
        Refuse NaN and ±inf (default).
    allow_none : bool, optional
        Let ``None`` through unchanged.

    Returns
    -------
    float or None

    Raises
    ------
    TypeError
        Not a real number (str, complex, bool, sequence, ...).
    ValueError
        Not finite, or outside the interval.
    """
    if value is None and allow_none:
        return None
    if not _is_real_number(value):
        raise TypeError(f"{name} must be a real number, got {_show(value)}")
    v = float(value)
    if np.isnan(v) or (finite and not np.isfinite(v)):
        raise ValueError(f"{name} must be a finite real number, got {_show(value)}")
    bad_lo = lo is not None and (v <= lo if lo_open else v < lo)
    bad_hi = hi is not None and (v >= hi if hi_open else v > hi)
    if bad_lo or bad_hi:
        left = "-inf" if lo is None else f"{lo:g}"
        right = "inf" if hi is None else f"{hi:g}"
        br = ("(" if lo_open or lo is None else "[") + left + ", " + right + (
            ")" if hi_open or hi is None else "]")
        raise ValueError(f"{name} must lie in {br}, got {_show(value)}")
    return v


def positive(value: Any, name: str, *, allow_none: bool = False,
             finite: bool = True) -> float | None:
    """A real number > 0 (see :func:`real`)."""
    return real(value, name, lo=0.0, lo_open=True, allow_none=allow_none,
                finite=finite)


def nonnegative(value: Any, name: str, *, allow_none: bool = False) -> float | None:
    """A finite real number ≥ 0 (see :func:`real`)."""
    return real(value, name, lo=0.0, allow_none=allow_none)


def fraction(value: Any, name: str) -> float:
    """A real number in the open interval (0, 1), e.g. a relative tolerance."""
    return real(value, name, lo=0.0, hi=1.0, lo_open=True, hi_open=True)


def integer(value: Any, name: str, *, lo: int | None = None, hi: int | None = None,
            allow_none: bool = False) -> int | None:
    """Return ``value`` as an int (numpy integers and integral 0-d arrays too).

    Raises
    ------
    TypeError
        Not an integer (floats, bools and strings are refused).
    ValueError
        Outside ``[lo, hi]``.
    """
    if value is None and allow_none:
        return None
    integral = isinstance(value, numbers.Integral) and not isinstance(
        value, (bool, np.bool_))
    ok = integral or (isinstance(value, np.ndarray) and value.ndim == 0
                      and value.dtype.kind in "iu")
    if not ok:
        raise TypeError(f"{name} must be an integer, got {_show(value)}")
    v = int(value)
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        rng = (f">= {lo}" if hi is None else f"<= {hi}" if lo is None
               else f"in [{lo}, {hi}]")
        raise ValueError(f"{name} must be an integer {rng}, got {v}")
    return v


def choice(value: Any, name: str, options: Iterable[str]) -> str:
    """Return ``value`` if it is exactly one of ``options`` (no substrings)."""
    options = tuple(options)
    if not isinstance(value, str):
        raise TypeError(f"{name} must be one of {options}, got {_show(value)}")
    if value not in options:
        raise ValueError(f"{name} must be one of {options}, got {value!r}")
    return value


def boolean(value: Any, name: str) -> bool:
    """Return ``value`` as a bool; only ``True``/``False`` (and numpy bools)."""
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be True or False, got {_show(value)}")
    return bool(value)


def function(value: Any, name: str, signature: str = "", *,
             allow_none: bool = False) -> Any:
    """Return ``value`` if it is callable (``signature`` shown in the message)."""
    if value is None and allow_none:
        return None
    if not callable(value):
        sig = f" {signature}" if signature else ""
        raise TypeError(f"{name} must be a callable{sig}, got {_show(value)}")
    return value


_FLOAT = np.dtype(float)


def _all_finite(arr: NDArray) -> bool:
    """True if every entry of the float array ``arr`` is finite.

    Small vectors by their sum as Python floats (a non-finite entry makes
    the IEEE sum inf or nan; a sum of finite entries can overflow: a false
    "no", after which :func:`real_array`'s full check accepts), ~10× cheaper
    than ``np.isfinite(arr).all()`` at 3 entries.
    """
    if arr.ndim == 1 and arr.shape[0] <= 32:
        return math.isfinite(sum(arr.tolist()))
    return bool(np.isfinite(arr).all())


def real_array(value: Any, name: str, *, shape: tuple | None = None,
               ndim: int | Iterable[int] | None = None, finite: bool = True,
               what: str = "", allow_complex: bool = False) -> NDArray:
    """Return ``value`` as a float array, checking type, shape and finiteness.

    Parameters
    ----------
    value : array_like
    name : str
    shape : tuple, optional
        Required shape; ``None`` entries match any length, a leading
        ``...`` any number of leading axes.
    ndim : int or iterable of int, optional
        Admitted numbers of dimensions.
    finite : bool, optional
        Refuse NaN and ±inf (the message names the first bad entry).
    what : str, optional
        What the array is, e.g. ``"the state of R^3 x S2[q]"``, for messages.
    allow_complex : bool, optional
        Let complex arrays through (as complex; analytic maps evaluated at
        complex points), still checking shape and finiteness.

    Raises
    ------
    TypeError
        Not numeric, or complex (unless ``allow_complex``).
    ValueError
        Wrong shape or non-finite entries.
    """
    if (type(value) is np.ndarray and value.dtype == _FLOAT and ndim is None
            and value.shape == shape
            and (not finite or _all_finite(value))):  # the hot path
        return value
    if isinstance(value, (str, bytes)) or value is None:
        raise TypeError(f"{name} must be a real array, got {_show(value)}")
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:  # ragged nested sequences
        raise TypeError(f"{name} must be a real array: {exc}") from None
    complex_ = np.iscomplexobj(arr)
    if complex_ and not allow_complex:
        raise TypeError(f"{name} must be real, got complex entries")
    numeric = (np.issubdtype(arr.dtype, np.number) or arr.dtype == np.bool_) \
        and not np.issubdtype(arr.dtype, np.timedelta64)
    if not numeric:
        raise TypeError(f"{name} must be a real numeric array, got dtype {arr.dtype}")
    if not complex_:
        arr = arr.astype(float, copy=False)
    desc = f" ({what})" if what else ""
    if ndim is not None:
        dims = (ndim,) if isinstance(ndim, int) else tuple(ndim)
        if arr.ndim not in dims:
            raise ValueError(f"{name} must have {' or '.join(map(str, dims))} "
                             f"dimension(s){desc}, got shape {arr.shape}")
    if shape is not None:
        shape = tuple(shape)
        lead = bool(shape) and shape[0] is Ellipsis
        tail = shape[1:] if lead else shape
        got = arr.shape[arr.ndim - len(tail):] if lead else arr.shape
        fits = (arr.ndim >= len(tail) if lead else arr.ndim == len(tail)) and all(
            w is None or w == g for w, g in zip(tail, got))
        if not fits:
            want = "(" + ", ".join("..." if s is Ellipsis else "N" if s is None
                                   else str(s) for s in shape) + (
                ",)" if len(shape) == 1 else ")")
            raise ValueError(f"{name} must have shape {want}{desc}, got {arr.shape}")
    if finite and not np.isfinite(arr).all():
        idx = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        where = f" at index {idx}" if idx else ""
        raise ValueError(f"{name} must be finite, got {arr[idx]}{where}")
    return arr


def span(value: Any, name: str = "t_span") -> tuple[float, float]:
    """Return ``(t0, t1)`` with finite ``t0 < t1`` (a horizon > 0)."""
    if isinstance(value, (str, bytes)) or not isinstance(value, (Iterable, np.ndarray)):
        raise TypeError(f"{name} must be a pair (t0, t1), got {_show(value)}")
    items = list(np.asarray(value, dtype=object).ravel()) if isinstance(
        value, np.ndarray) else list(value)
    if len(items) != 2:
        raise ValueError(f"{name} must be a pair (t0, t1), got {_show(value)}")
    t0 = real(items[0], f"{name}[0]")
    t1 = real(items[1], f"{name}[1]")
    if not t1 > t0:
        raise ValueError(f"{name} = ({t0:g}, {t1:g}) must have t1 > t0 "
                         f"(a positive horizon)")
    return t0, t1


def span_tol(t0: float, t1: float) -> float:
    """Absolute tolerance by which a time may exceed ``[t0, t1]``."""
    if not (np.isfinite(t0) and np.isfinite(t1)):
        return 0.0
    return SPAN_RTOL * max(1.0, abs(t0), abs(t1))


def times_in_span(t: Any, t_span: tuple[float, float], what: str = "t_span", *,
                  name: str = "t", clip: bool = False) -> NDArray:
    """Return ``t`` as a float array of finite times inside ``t_span``.

    Times within :data:`SPAN_RTOL` of the span are admitted (and clipped
    onto it with ``clip=True``). ``t_span`` may be unbounded (``±inf``).
    """
    arr = real_array(t, name, ndim=(0, 1))
    t0, t1 = t_span
    tol = span_tol(t0, t1)
    if arr.size and (arr.min() < t0 - tol or arr.max() > t1 + tol):
        raise ValueError(f"{name} must lie in {what} = [{t0:g}, {t1:g}], got "
                         f"[{arr.min():g}, {arr.max():g}]")
    return np.clip(arr, t0, t1) if clip else arr


def time_grid(value: Any, name: str = "timepts", *,
              t_span: tuple[float, float] | None = None, what: str = "t_span",
              min_len: int = 2) -> NDArray:
    """A 1-D, finite, strictly increasing array of times (inside ``t_span``)."""
    tp = real_array(value, name, ndim=1)
    if len(tp) < min_len:
        raise ValueError(f"{name} must hold at least {min_len} times, got {len(tp)}")
    if np.any(np.diff(tp) <= 0):
        k = int(np.flatnonzero(np.diff(tp) <= 0)[0])
        raise ValueError(f"{name} must be strictly increasing, got {name}[{k}] = "
                         f"{tp[k]:g} >= {name}[{k + 1}] = {tp[k + 1]:g}")
    if t_span is not None:
        times_in_span(tp, t_span, what, name=name)
        tp = np.clip(tp, *t_span)
    return tp


def weight(value: Any, name: str, n: int, *, definite: bool = False,
           allow_indefinite: bool = False, rtol: float = 1e-10,
           hint: str = "") -> NDArray:
    """A symmetric positive (semi)definite ``n × n`` weight matrix.

    A scalar means ``value · I``, a vector of length ``n`` a diagonal.

    Parameters
    ----------
    value : array_like
    name : str
    n : int
        Size.
    definite : bool, optional
        Require positive definiteness (e.g. ``R`` of an LQR).
    allow_indefinite : bool, optional
        Skip the semidefiniteness check.
    rtol : float, optional
        Relative tolerance of the symmetry test.
    hint : str, optional
        Appended to the message of an indefinite matrix (the caller's way
        out, e.g. its ``allow_indefinite=`` option; default none).

    Raises
    ------
    TypeError
        Not a real array (complex weights are refused, not truncated).
    ValueError
        Wrong size, non-finite, not symmetric, not P(S)D.
    """
    M = real_array(value, name, ndim=(0, 1, 2))
    if M.ndim == 0:
        M = float(M) * np.eye(n)
    elif M.ndim == 1:
        if len(M) != n:
            raise ValueError(f"{name} must be a scalar, a length-{n} diagonal or an "
                             f"({n}, {n}) matrix, got shape {M.shape}")
        M = np.diag(M)
    if M.shape != (n, n):
        raise ValueError(f"{name} must have shape ({n}, {n}), got {M.shape}")
    scale = np.abs(M).max()
    if scale == 0.0:
        if definite:
            raise ValueError(f"{name} must be positive definite, got zeros")
        return M.copy()
    asym = np.abs(M - M.T).max()
    if asym > rtol * scale:
        raise ValueError(f"{name} must be symmetric, got max|{name} - {name}ᵀ| = "
                         f"{asym:.3g} (scale {scale:.3g})")
    M = 0.5 * (M + M.T)
    if definite or not allow_indefinite:
        lam = np.linalg.eigvalsh(M / scale) * scale  # scaled: no overflow at 1e300
        if definite and lam.min() <= 1e-14 * scale:
            raise ValueError(f"{name} must be symmetric positive definite "
                             f"(smallest eigenvalue {lam.min():.3g})")
        if lam.min() < -1e-12 * scale:
            raise ValueError(f"{name} must be symmetric positive semidefinite "
                             f"(smallest eigenvalue {lam.min():.3g})"
                             f"{'' if definite else hint}")
    return M


def labels(value: Any, name: str, n: int, prefix: str, *,
           allow_prefix: bool = True) -> list[str]:
    """Signal names: None → ``prefix[i]``; a str → that prefix (python-control's
    habit; the name itself when ``n == 1``); else ``n`` strings.

    Raises
    ------
    TypeError
        Not None, a str (when ``allow_prefix``) or a sequence of str.
    ValueError
        Not ``n`` names.
    """
    if value is None:
        return [f"{prefix}[{i}]" for i in range(n)]
    if isinstance(value, str):
        if not allow_prefix:
            raise TypeError(f"{name} must be a sequence of {n} str, got {value!r}")
        return [value] if n == 1 else [f"{value}[{i}]" for i in range(n)]
    try:
        out = list(value)
    except TypeError:
        out = None
    if out is None or not all(isinstance(s, str) for s in out):
        raise TypeError(f"{name} must be a sequence of str, got {_show(value)}")
    if len(out) != n:
        raise ValueError(f"{name} must have {n} names, got {len(out)}")
    return out


def text(value: Any, name: str, *, allow_none: bool = False,
         nonempty: bool = False) -> str | None:
    """Return ``value`` if it is a str (names of systems, signals, files);
    ``nonempty``: the empty string is a ``ValueError``."""
    if value is None and allow_none:
        return None
    if not isinstance(value, str):
        raise TypeError(f"{name} must be a{' non-empty' if nonempty else ''} str, "
                        f"got {_show(value)}")
    if nonempty and not value:
        raise ValueError(f"{name} must be a non-empty str, got ''")
    return value


def no_unknown(kwargs: Mapping[str, Any], where: str) -> None:
    """Raise ``TypeError`` for keyword arguments that ``where`` does not take."""
    if kwargs:
        names = ", ".join(repr(k) for k in kwargs)
        raise TypeError(f"{where} got unexpected keyword argument(s) {names}")
