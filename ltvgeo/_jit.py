"""Compiled kernels: numba's ``njit`` for the few loops that numpy cannot batch.

Where a computation is a chain of many small-matrix operations on *one*
state (a filter cycle on an 18-dimensional error state, for instance), each
numpy call costs 1–3 µs of dispatch, far more than its arithmetic; a kernel
compiled by numba runs the same chain without the dispatch. Kernels are
written in the subset of numpy that numba compiles (``@``, slicing, explicit
loops; no ``np.linalg``, which multiplies the compile time), so that each is
also a correct, plain Python function: :func:`njit` returns it uncompiled
when numba is missing or ``NUMBA_DISABLE_JIT=1`` is set, and the tests check
every compiled kernel against its Python original (``kernel.py_func``).

Compiled code is cached on disk (``cache=True``, next to the module's
``__pycache__``): the first use of a kernel on a machine compiles it (a few
seconds), later processes load it in well under a second.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

__all__: list[str] = []

F = TypeVar("F", bound=Callable[..., Any])

try:  # numba is a dependency; the fallback keeps ltvgeo usable without it
    import numba as _numba
except ImportError:  # pragma: no cover - exercised only where numba is missing
    _numba = None

#: True when kernels are compiled (numba importable and not disabled)
ENABLED = _numba is not None and not _numba.config.DISABLE_JIT


def njit(fn: F) -> F:
    """Compile ``fn`` with ``numba.njit(cache=True, nogil=True)`` (lazily, at
    its first call); return ``fn`` itself without numba.

    The compiled function keeps the original as ``py_func``; without numba
    ``py_func`` is set to ``fn`` so that tests can compare both ways.
    """
    if not ENABLED:
        fn.py_func = fn  # type: ignore[attr-defined]
        return fn
    return _numba.njit(cache=True, nogil=True)(fn)
