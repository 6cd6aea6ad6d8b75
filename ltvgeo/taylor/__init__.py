"""Derivatives of user functions of time, and truncated Taylor arithmetic.

The flat maps need derivatives of the flat outputs up to order 6
(quadrotor with load), LTV controllability tests need Taylor coefficients
of A(t) and B(t) up to order ~n, and the tabulated references and models
need Taylor coefficients at their nodes. This package provides them:

* :mod:`~ltvgeo.taylor.evaluate` — :class:`TimeFunction`, the one layout
  normaliser of user callables of time (vectorized or not);
* :mod:`~ltvgeo.taylor.protocol` — objects with known derivatives
  (polynomials, scipy splines, constants, ``__ltvgeo_taylor__``);
* :mod:`~ltvgeo.taylor.cauchy` — :func:`taylor_coefficients` of analytic
  callables by Cauchy integrals on circles whose radius adapts to the
  function;
* :mod:`~ltvgeo.taylor.jet` — :class:`Jet`, exact truncated Taylor series
  arithmetic for writing flat maps;
* :mod:`~ltvgeo.taylor.table` — piecewise polynomial tables (Hermite from
  Taylor coefficients at nodes, or Chebyshev from values), the fast
  evaluators behind :meth:`Reference.tabulate` and
  :meth:`LTVSystem.tabulate`.

Measured accuracy and cost: see the docs page "References and flat
outputs" and ``benchmarks/taylor_accuracy.py``.
"""

from .cauchy import FlatOutput, TaylorError, derivatives, taylor_coefficients
from .evaluate import SlowCallableWarning, TimeFunction, evaluate
from .jet import (
    Jet,
    concatenate,
    cos,
    cross,
    dot,
    exp,
    log,
    matmul,
    norm,
    normalize,
    reciprocal,
    sin,
    sqrt,
    stack,
)
from .protocol import TAYLOR_PROTOCOL

__all__ = [
    "FlatOutput", "Jet", "SlowCallableWarning", "TAYLOR_PROTOCOL", "TaylorError",
    "TimeFunction", "concatenate", "cos", "cross", "derivatives", "dot", "evaluate",
    "exp", "log", "matmul", "norm", "normalize", "reciprocal", "sin", "sqrt", "stack",
    "taylor_coefficients",
]
