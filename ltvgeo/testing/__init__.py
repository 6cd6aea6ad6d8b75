"""Assertions for testing controllers built with ltvgeo (like ``numpy.testing``).

Each assertion raises :class:`AssertionError` with a readable report of the
numbers behind the verdict; arguments that cannot be tested (not a space,
a response or a gain table, an unknown metric, a negative tolerance) raise
``TypeError`` or ``ValueError`` as everywhere in ltvgeo. Hypothesis
strategies for rotations, unit vectors, SPD matrices, states and smooth
flat outputs live in :mod:`ltvgeo.testing.strategies` (imported on first
use; hypothesis is an optional dependency, installed with the ``test``
extra).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .. import _checks

__all__ = [
    "assert_on_manifold",
    "assert_linearization_valid",
    "assert_state_constrained_controllable",
    "assert_tracks",
    "assert_gain_table_equal",
]


def assert_on_manifold(x: ArrayLike, space, atol: float = 1e-9) -> None:
    """Assert that state(s) ``x`` lie on ``space`` within ``atol``.

    Checks every component's invariants (:meth:`Component.residuals
    <ltvgeo.spaces.Component.residuals>`: ``‖RᵀR - I‖_max`` and
    ``|det R - 1|`` on SO(3), ``|‖q‖ - 1|`` and ``|ω · q|`` on S², the unit
    norm on S¹) over any leading batch axes.

    Parameters
    ----------
    x : array_like, shape (..., space.nstates)
    space : ProductSpace
    atol : float, optional

    Raises
    ------
    AssertionError
        Listing each violated invariant with its worst value and index.
    TypeError
        ``space`` is not a ProductSpace, ``x`` not numeric.
    ValueError
        A negative ``atol``.

    Examples
    --------
    >>> from ltvgeo import ProductSpace, S2
    >>> from ltvgeo.testing import assert_on_manifold
    >>> assert_on_manifold([0.0, 0.0, 1.0, 0.5, 0.0, 0.0], ProductSpace([S2("q")]))
    """
    from ..spaces import ProductSpace

    if not isinstance(space, ProductSpace):
        raise TypeError(f"space must be a ProductSpace, got {_checks._show(space)}")
    atol = _checks.nonnegative(atol, "atol")
    x = _checks.real_array(x, "x", finite=False)
    if x.shape[-1:] != (space.nstates,):
        raise AssertionError(
            f"x has shape {x.shape}, expected (..., {space.nstates}) for {space}"
        )
    xf = x.reshape(-1, space.nstates)
    problems = []
    if not np.isfinite(xf).all():
        i = np.argwhere(~np.isfinite(xf))[0]
        problems.append(f"non-finite entry {space.state_labels[i[1]]!r} at sample "
                        f"{i[0]}")
    for i, c in enumerate(space.components):
        for what, dev in c.residuals(xf[:, space.slices(i)["x"]]).items():
            k = int(np.argmax(np.where(np.isnan(dev), np.inf, dev)))
            if not dev[k] <= atol:
                problems.append(f"{c.name}: {what} = {dev[k]:.3e} > {atol:.1e} at "
                                f"sample {k}")
    if problems:
        raise AssertionError("state not on the manifold " + str(space) + ":\n  "
                             + "\n  ".join(problems))


def assert_linearization_valid(plant, ref, **kwargs) -> None:
    """Assert that the variation-based models of ``plant`` along ``ref`` are valid.

    Runs :func:`ltvgeo.verify_linearization` (keyword arguments are passed
    on): the analytic model (if any) must equal the automatic one, and the
    linear-vs-nonlinear mismatch must shrink like ε² (slope 2 ± 0.1).

    Parameters
    ----------
    plant : ManifoldSystem
    ref : Reference
    **kwargs
        Passed to :func:`ltvgeo.verify_linearization` (e.g. ``ltv=`` to
        check a model of your own, ``horizon=``, ``eps=``).

    Raises
    ------
    AssertionError
        With the printed verification report (mismatch table and slopes).
    """
    from ..linearize import verify_linearization

    report = verify_linearization(plant, ref, **kwargs)
    if not report.ok:
        raise AssertionError(f"linearization of {plant.name!r} is not valid:\n"
                             f"{report}")


def assert_state_constrained_controllable(ltv, times: ArrayLike, **kwargs) -> None:
    """Assert state-constrained controllability of ``ltv`` at each of ``times``.

    Uses :func:`ltvgeo.constrained_controllability`: the constraint subspace
    must be invariant and covered by the controllable subspace.

    Parameters
    ----------
    ltv : LTVSystem
    times : array_like
        Times at which to test.
    **kwargs
        Passed to :func:`ltvgeo.constrained_controllability`.

    Raises
    ------
    AssertionError
        At the first failing time, with rank, dimension, singular values,
        tolerance and invariance residuals.
    """
    from ..controllability import constrained_controllability

    for t in np.atleast_1d(_checks.real_array(times, "times", ndim=(0, 1))):
        res = constrained_controllability(ltv, float(t), **kwargs)
        if not res.controllable:
            raise AssertionError(f"not state-constrained controllable at t = {t:g}:\n"
                                 f"{res}")


def _metric_series(response, metric: str) -> np.ndarray:
    metrics = getattr(response, "metrics", None)
    if not isinstance(metrics, dict) or not hasattr(response, "time"):
        raise TypeError(f"response must be a TrackingResponse (with time and "
                        f"metrics), got {_checks._show(response)}")
    if not isinstance(metric, str):
        raise TypeError(f"metric must be a str (a key of response.metrics), got "
                        f"{_checks._show(metric)}")
    if metric not in metrics:  # the response does not have it: a failed test
        raise AssertionError(f"metric {metric!r} not in response.metrics; have "
                             f"{sorted(metrics)}")
    v = np.asarray(metrics[metric], dtype=float)
    t = np.asarray(response.time, dtype=float)
    if v.ndim == 2:  # vector error: Euclidean norm over components
        v = np.linalg.norm(v, axis=0 if v.shape[0] != len(t) else 1)
    return v


def assert_tracks(response, metric: str, below: float, after: float | None = None
                  ) -> None:
    """Assert that a tracking metric stays below ``below`` after time ``after``.

    Parameters
    ----------
    response : TrackingResponse
        Result of :func:`ltvgeo.simulate`.
    metric : str
        Key of ``response.metrics`` (e.g. ``"psi_R"``, ``"e_x"``); vector
        metrics are measured by their Euclidean norm.
    below : float
        Threshold.
    after : float, optional
        Only times ``t >= after`` count (default: the final time only).

    Raises
    ------
    AssertionError
        With the worst time and value, the time after which the metric
        stays below the threshold (if any), and the divergence report; or
        the response has no such metric.
    TypeError
        ``response`` is not a TrackingResponse, or a number is not real.
    ValueError
        A negative ``below``, or ``after`` beyond the end of the response.
    """
    v = _metric_series(response, metric)
    t = np.asarray(response.time, dtype=float)
    below = _checks.nonnegative(below, "below")
    after = _checks.real(after, "after", allow_none=True)
    if after is not None and after > t[-1]:
        raise ValueError(f"after = {after:g} must not exceed the end of the "
                         f"response, t = {t[-1]:g}")
    if getattr(response, "diverged", False):
        raise AssertionError(
            f"simulation diverged at t = {getattr(response, 'diverged_time', None)}: "
            f"{getattr(response, 'diverged_cause', '')}"
        )
    sel = t >= (t[-1] if after is None else after)
    if not np.any(sel):
        raise AssertionError(f"no samples at t >= {after} (response ends at {t[-1]:g})")
    worst = int(np.argmax(np.where(sel, v, -np.inf)))
    if v[worst] > below or not np.isfinite(v[sel]).all():
        bad = np.nonzero(v > below)[0]
        settle = t[bad[-1] + 1] if len(bad) and bad[-1] + 1 < len(t) else None
        when = f"; it stays below from t = {settle:g} on" if settle is not None \
            else "; it never settles below it"
        raise AssertionError(
            f"{metric} = {v[worst]:.3e} at t = {t[worst]:g} exceeds {below:.3e} "
            f"(after t = {t[sel][0]:g}){when}"
        )


def assert_gain_table_equal(a, b, *, rtol: float = 0.0, atol: float = 0.0) -> None:
    """Assert that two LQR gain tables are equal (bit-exact by default).

    Compares the time grids, ``K`` and ``S`` on the grid, and the signal
    labels.

    Parameters
    ----------
    a, b : FiniteHorizonLQR
    rtol, atol : float, optional
        Tolerances (0: exact equality).

    Raises
    ------
    AssertionError
        Naming the first differing item and the largest difference with
        its time.
    TypeError
        An argument is not a gain table (needs ``timepts``, ``K(t)`` and
        ``S(t)``), or a tolerance is not a real number.
    """
    for name, tab in (("a", a), ("b", b)):
        if not (hasattr(tab, "timepts") and callable(getattr(tab, "K", None))
                and callable(getattr(tab, "S", None))):
            raise TypeError(f"{name} must be a gain table (a FiniteHorizonLQR, "
                            f"with timepts, K(t) and S(t)), got "
                            f"{_checks._show(tab)}")
    rtol = _checks.nonnegative(rtol, "rtol")
    atol = _checks.nonnegative(atol, "atol")
    ta, tb = np.asarray(a.timepts), np.asarray(b.timepts)
    if ta.shape != tb.shape:
        raise AssertionError(f"time grids differ in length: {ta.shape} vs {tb.shape}")
    if not np.allclose(ta, tb, rtol=rtol, atol=atol):
        dt = np.abs(ta - tb).max()
        raise AssertionError(f"time grids differ: max |dt| = {dt:.3e}")
    for name in ("K", "S"):
        A, B = np.asarray(getattr(a, name)(ta)), np.asarray(getattr(b, name)(tb))
        if A.shape != B.shape:
            raise AssertionError(
                f"{name} tables differ in shape: {A.shape} vs {B.shape}"
            )
        diff = np.abs(A - B)
        lim = atol + rtol * np.abs(B)
        if np.any(diff > lim):
            k = np.unravel_index(np.argmax(diff - lim), diff.shape)
            raise AssertionError(
                f"{name} tables differ: max |Δ{name}| = {diff.max():.3e} at t = "
                f"{ta[k[0]]:g}, entry {k[1:]} (rtol={rtol:g}, atol={atol:g})"
            )
    for attr in ("state_labels", "input_labels"):
        la, lb = getattr(a, attr, None), getattr(b, attr, None)
        if la is not None and lb is not None and list(la) != list(lb):
            raise AssertionError(f"{attr} differ: {la} vs {lb}")


def __getattr__(name):
    if name == "strategies":
        import importlib

        return importlib.import_module(".strategies", __name__)
    raise AttributeError(name)
