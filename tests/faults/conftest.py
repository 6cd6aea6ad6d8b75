"""Shared pieces of the fault suite (issue 13).

:func:`refused` is the one assertion of the suite: the call raises the
expected exception type, the message names the argument, and the error is
raised by ltvgeo itself (the innermost frame of the traceback is in the
package), so that a message of numpy, scipy or the standard library
("could not broadcast", "math domain error", "not enough values to
unpack") counts as a failure of the case, and a message that suggests
``pass name=`` names an option the function takes. Python's own "unexpected keyword
argument" TypeError, raised at the call, and python-control's "unrecognized
keywords" name the keyword and are accepted.

The fixtures build one small problem per plant once per session (horizons
of 1 s, a few hundred Riccati nodes): the whole suite stays fast.
"""

from __future__ import annotations

import inspect
import os
import re
import types

import numpy as np
import pytest

import ltvgeo

PACKAGE = os.path.dirname(os.path.abspath(ltvgeo.__file__))


def raised_in_package(excinfo) -> bool:
    """Whether the innermost traceback frame lies in ltvgeo's sources."""
    tb = excinfo.tb
    while tb.tb_next is not None:
        tb = tb.tb_next
    return os.path.abspath(tb.tb_frame.f_code.co_filename).startswith(PACKAGE)


def accepts(fn, keyword: str) -> bool:
    """Whether the callable or code object ``fn`` takes ``keyword``."""
    code = fn if isinstance(fn, types.CodeType) else None
    if code is None:
        try:
            params = inspect.signature(fn).parameters
        except (TypeError, ValueError):  # no signature to read
            return True
        return keyword in params or any(p.kind is p.VAR_KEYWORD
                                        for p in params.values())
    names = code.co_varnames[:code.co_argcount + code.co_kwonlyargcount]
    return keyword in names or bool(code.co_flags & inspect.CO_VARKEYWORDS)


def entry_point(excinfo) -> types.CodeType | None:
    """Code of the outermost traceback frame in ltvgeo: the function called."""
    tb = excinfo.tb
    while tb is not None:
        code = tb.tb_frame.f_code
        if os.path.abspath(code.co_filename).startswith(PACKAGE):
            return code
        tb = tb.tb_next
    return None


def refused(exc, arg, fn, *args, **kwargs):
    """Assert ``fn(*args, **kwargs)`` raises ``exc`` naming ``arg``.

    ``arg`` is a regular expression searched in the message (usually the
    argument's name). Returns the exception for further checks.
    """
    with pytest.raises(BaseException) as info:
        out = fn(*args, **kwargs)
        if isinstance(out, np.ndarray) and out.dtype.kind in "fc":
            bad = "NaN" if np.isnan(out).any() else "a value"
            pytest.fail(f"returned {bad} instead of raising {exc.__name__}")
        pytest.fail(f"returned {type(out).__name__} instead of raising "
                    f"{exc.__name__}")
    err = info.value
    assert isinstance(err, exc), (
        f"raised {type(err).__name__}: {err} (expected {exc.__name__})")
    msg = str(err)
    assert re.search(arg, msg), f"message does not name {arg!r}: {msg}"
    builtin_kw = isinstance(err, TypeError) and re.search(
        "unexpected keyword|unrecognized keyword", msg)  # Python's, python-control's
    assert builtin_kw or raised_in_package(info), (
        f"raised outside ltvgeo (numpy/scipy/stdlib message): "
        f"{type(err).__name__}: {msg}")
    for where, kw in re.findall(r"(?:\bin (\w+), )?\bpass (\w+)=", msg):
        # "in simulate, pass ...": that function; else the ltvgeo function called
        target = getattr(ltvgeo, where) if where else entry_point(info) or fn
        assert accepts(target, kw), (
            f"the message suggests {kw}=, which "
            f"{getattr(target, 'co_qualname', getattr(target, '__name__', target))} "
            f"does not take: {msg}")
    return err


def finite(out):
    """Assert every float array in ``out`` (array, tuple) is finite."""
    items = out if isinstance(out, (tuple, list)) else (out,)
    for a in items:
        a = np.asarray(a)
        if a.dtype.kind in "fc":
            assert np.isfinite(a).all(), "non-finite values returned"
    return out


# ----------------------------------------------------------------------
# one small problem per plant, built once
# ----------------------------------------------------------------------
def _spin(t):
    t = np.asarray(t)
    return ltvgeo.so3_exp(np.stack([0 * t, 0 * t, 1.5 * t], axis=-1))


def _tension(t):
    t = np.asarray(t)
    return np.stack([0.5 * np.sin(t), 0 * t, 9.81 + 0 * t], axis=-1)


def _circle(t):
    t = np.asarray(t)
    return np.stack([np.cos(t), np.sin(t), 0 * t], axis=-1)


def _problem(plant, ref):
    ltv = ltvgeo.variation_linearize(plant, ref)
    n, m = ltv.nstates, ltv.ninputs
    lqr = ltvgeo.finite_horizon_lqr(ltv, np.eye(n), np.eye(m), np.eye(n),
                                    rtol=1e-6, progress=False)
    x0 = plant.space.retract(ref.state(0.0), 0.05 * np.ones(plant.space.nerror))
    return types.SimpleNamespace(plant=plant, ref=ref, ltv=ltv, lqr=lqr, x0=x0,
                                 n=n, m=m)


@pytest.fixture(scope="session")
def p3d():
    plant = ltvgeo.Pendulum3D()
    return _problem(plant, plant.reference(_spin, (0.0, 1.0)))


@pytest.fixture(scope="session")
def sph():
    plant = ltvgeo.SphericalPendulum()
    return _problem(plant, plant.reference(_tension, (0.0, 1.0)))


@pytest.fixture(scope="session")
def quad():
    plant = ltvgeo.QuadrotorLoad()
    return _problem(plant, plant.reference(_circle, 0.0, (0.0, 1.0)))


@pytest.fixture(scope="session")
def rotation():
    return ltvgeo.so3_exp(np.array([0.3, -0.2, 0.5]))


def match(text: str) -> str:
    """``text`` as a literal regular expression."""
    return re.escape(text)
