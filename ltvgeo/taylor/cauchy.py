"""Taylor coefficients of analytic functions from Cauchy integrals.

Objects with known derivatives (:mod:`ltvgeo.taylor.protocol`) are
differentiated exactly. Any other callable must be an *analytic* numpy
expression of ``t``, real for real ``t`` (polynomials, ``exp``, ``sin``,
``sqrt`` away from its branch cut, rational functions, compositions,
``np.array([...])`` of such components); it is differentiated by the Cauchy
integral on complex circles around each real time. The same engine,
:func:`cauchy_series`, differentiates compositions such as the linearized
model along a reference (:mod:`ltvgeo.linearize`).

Numerical method
----------------
For a time ``t`` and a radius ``r``, with ``z_j = t + r exp(2πij/N)``, the
discrete Cauchy integral ``a = fft(f(z))/N`` gives ``a_k = c_k r^k`` plus
the aliased ``c_{k+N} r^{k+N}`` (Lyness and Moler 1967, Fornberg 1981). A
real-analytic ``f`` satisfies ``f(conj z) = conj f(z)`` (Schwarz
reflection), so only the upper half circle is evaluated and ``a`` is one
real inverse FFT; the reflection is verified once per function, on the
full circle of its first time. The rounding of ``t + r cos θ`` is computed
exactly by a two-sum and removed to first order with the spectral
derivative, so accuracy does not degrade with ``|t|``.

Per entry of the output and per circle two numbers decide:

* the *tail* ``max |a_j|`` over the last ``N/8`` indices, which carries the
  aliasing and, when a singularity lies inside the circle, the negative
  powers. The circle *resolves* the entry if the tail is below ``1e-8``
  times the entry's own size on the circle, or below ``1e-11`` times the
  size of its group (for compositions: the matrix it belongs to, whose
  entries share one computation and its round-off; for a plain callable
  every entry is its own group);
* the round-off ``eps (4 max|f| + Σ k |a_k|)``.

The error estimate of ``c_k`` from a circle is ``(alias + round-off)/r^k``
with ``alias`` the tail extrapolated by its own decay; each coefficient
takes the circle that minimizes it. The radius adapts to the function: the
first circles are centred on a guess (``radius``: the time scale, default
1, or the one measured by :func:`estimate_radius`; compositions pass their
own first circles); where some entry is not resolved the radius shrinks by
4 per round (at most 8 times, down to ``radius/65536``); where an order
misses ``1e-12`` estimated relative accuracy (for compositions: relative to
the largest coefficient of that order in the entry's matrix) on the
smallest (largest) circle that resolves its entry, one more circle beyond
it is tried (halfway, in log scale, to the nearest one tried on that side,
else 4 times farther), only for those times. ``c_0`` is the value at the
real time itself. Points per circle: 16 up to order 2, 32 up to 6, 64 up
to 14, then ``4 (order + 2)`` rounded up to a power of two.

References: J. N. Lyness and C. B. Moler, SIAM J. Numer. Anal. 4 (1967);
B. Fornberg, ACM TOMS 7 (1981).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from .._checks import boolean, integer, real_array
from .evaluate import TimeFunction, evaluate, normalize_shape
from .jet import Jet
from .protocol import TAYLOR_PROTOCOL, protocol

__all__ = ["MAX_ORDER", "TaylorError", "cauchy_series", "default_npoints",
           "derivatives", "estimate_radius", "taylor_coefficients", "FlatOutput"]

_EPS = np.finfo(float).eps
_TAIL_TOL = 1e-8  # tail / own size below which a circle resolves an entry
_GROUP_TOL = 1e-11  # tail / group size accepted as the computation's round-off
_TARGET_RTOL = 1e-12  # adapt while an order misses this on an end circle
_SYMMETRY_TOL = 1e-8  # |f(conj z) - conj f(z)| / max|f| allowed
_SHRINK = 4.0  # radius factor per round where an entry is not resolved
_MAX_SHRINK = 8  # rounds of shrinking: radii down to radius / 4**8
_MAX_TARGET = 4  # rounds of accuracy-driven growing/shrinking
_MAX_VALUES = 1 << 21  # complex values per call of the function (~32 MB)

#: Highest Taylor order computed: coefficient k carries the round-off of the
#: values amplified by about 2^k (the circle stays within half the distance to
#: the nearest singularity), so beyond ~40 no digit is left in double precision.
MAX_ORDER = 40


class TaylorError(ValueError):
    """Taylor coefficients could not be computed (not analytic, singular, NaN).

    Parameters
    ----------
    detail : str
        What failed, where.
    hint : str, optional
        What the user can do.
    t : float, optional
        The time.
    entry : int, optional
        Flat index of the failing entry.
    radii : (float, float), optional
        Smallest and largest radius tried.

    Attributes
    ----------
    detail, hint, t, entry, radii
        As given.
    """

    def __init__(self, detail: str, hint: str = "", *, t: float | None = None,
                 entry: int | None = None, radii: tuple | None = None) -> None:
        super().__init__(detail + (f"; {hint}" if hint else ""))
        self.detail, self.hint = detail, hint
        self.t, self.entry, self.radii = t, entry, radii


def analyticity_hint() -> str:
    """What a differentiable callable must look like (for messages).

    Returns
    -------
    str
    """
    return (
        "the function must be an analytic (complex-differentiable) numpy "
        "expression of t that accepts complex arrays (no abs, np.linalg.norm, "
        "np.real, comparisons, if/else on values, arctan2 or tables); "
        "otherwise supply the derivatives: FlatOutput(f, derivs=[df, ...]), a "
        "numpy.polynomial series or scipy spline, or an object with a "
        f"{TAYLOR_PROTOCOL}(t, order) method"
    )


def default_npoints(order: int) -> int:
    """Points per circle for coefficients up to ``order`` (one extra order).

    Parameters
    ----------
    order : int

    Returns
    -------
    int
    """
    k = order + 2
    if k <= 4:
        return 16
    if k <= 8:
        return 32
    if k <= 16:
        return 64
    return 1 << int(math.ceil(math.log2(4 * k)))


def _circle(n: int) -> np.ndarray:
    """Roots of unity with exact conjugate symmetry w[n-j] = conj(w[j])."""
    half = np.exp(2j * np.pi * np.arange(n // 2 + 1) / n)
    half[0], half[-1] = 1.0, -1.0
    return np.concatenate([half, np.conj(half[1:-1][::-1])])


def _two_sum_points(t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``s = fl(t + x)`` and the exact rounding error ``e = t + x - s``."""
    s = t + x
    bb = s - t
    return s, (t - (s - bb)) + (x - bb)


class _Rows:
    """Spectra of one round of circles (one row per (time, radius))."""

    def __init__(self, a, finite, fmax, tail, noise, r, rho):
        self.a, self.finite, self.fmax = a, finite, fmax
        self.tail, self.noise, self.r, self.rho = tail, noise, r, rho


def _spectra(vals: np.ndarray, e: np.ndarray | None, r: np.ndarray, wh: np.ndarray,
             n: int) -> _Rows:
    """FFT statistics of values (R, P, h+1) on the upper half circles.

    Real values on a whole circle (not constant) cannot come from an
    analytic function: for user callables (``e`` given) that is a
    TypeError; for compositions a numerical breakdown at this radius (e.g. a
    difference quotient absorbed by huge values), and the entry counts as
    not finite there.
    """
    h = n // 2
    finite = np.isfinite(vals).all(axis=-1)
    real_on_circle = ~np.any(vals.imag[..., 1:h], axis=-1) & finite
    if real_on_circle.any():
        dev = np.abs(vals - vals[..., :1]).max(axis=-1)
        broken = real_on_circle & (dev > 0)
        if np.any(broken) and e is not None:
            raise TypeError(
                "the function returns real values for complex times, so it is "
                "not analytic (it probably uses abs, norm or .real); "
                + analyticity_hint())
        finite &= ~broken
    if not finite.all():
        vals = np.where(finite[..., None], vals, 0.0)
    # a_k = (1/N) sum_j f_j w_j^-k for conjugate-symmetric f_j: a real
    # inverse FFT of the conjugated half (numpy's irfft includes the 1/N)
    a = np.fft.irfft(np.conj(vals), n=n, axis=-1)
    if e is not None and np.any(e):
        # f(exact point) = f(computed point) + f'(point) e, with the spectral
        # derivative f'(z_j) = sum_k k a_k w_j^(k-1) / r
        # Σ_k k a_k w_j^k at j = 0..h: the conjugated rfft of the real k a_k
        fp = np.conj(np.fft.rfft(a * np.arange(n), axis=-1))
        fp /= r[:, None, None] * wh
        fp *= e[:, None, :]
        a += np.fft.irfft(np.conj(fp), n=n, axis=-1)
    absa = np.abs(a)
    fmax = np.abs(vals).max(axis=-1)
    noise = _EPS * (4.0 * fmax + absa[..., :h] @ np.arange(h, dtype=float))
    w = max(4, n // 8)
    tail = absa[..., n - w:].max(axis=-1)
    prev = absa[..., n - 2 * w: n - w].max(axis=-1)
    # decay per index over the last two windows: the aliased c_(k+N) r^(k+N)
    # is ~ tail * rho^(k+1) (rho ~ 1 on a plateau: then just the tail)
    with np.errstate(divide="ignore", invalid="ignore"):
        rho = np.where(prev > 0, np.minimum(tail / prev, 1.0), 1.0) ** (1.0 / w)
    return _Rows(a, finite, fmax, tail, noise, r, rho)


class _Best:
    """Best coefficient per (time, entry, order) over the circles so far."""

    def __init__(self, m: int, p: int, k: int, r0: np.ndarray):
        self.coef = np.zeros((m, p, k + 1))
        self.err = np.full((m, p, k + 1), np.inf)
        self.lo_ok = np.full((m, p), np.inf)  # smallest / largest radius that
        self.hi_ok = np.zeros((m, p))  # resolves the entry
        self.rad = np.zeros((m, p, k + 1))
        self.ok = np.zeros((m, p), dtype=bool)
        self.finite = np.zeros((m, p), dtype=bool)
        self.lo = r0.copy()
        self.hi = r0.copy()
        self.tried: list[np.ndarray] = []  # per slot: radius per time or NaN

    def merge(self, idx: np.ndarray, rows: _Rows, groups, k: int) -> None:
        gsize = rows.fmax if groups is None else np.zeros_like(rows.fmax)
        for g in groups or ():
            if rows.fmax[:, g].size:
                gsize[:, g] = rows.fmax[:, g].max(axis=1, keepdims=True)
        ok = rows.finite & (rows.tail <= _TAIL_TOL * rows.fmax + _GROUP_TOL * gsize)
        # entries of a group share its round-off: eps times the group's size
        noise = np.maximum(rows.noise, 4.0 * _EPS * gsize)
        rk = rows.r[:, None, None] ** np.arange(k + 1)
        alias = rows.tail[..., None] * rows.rho[..., None] ** np.arange(1, k + 2)
        err = np.where(ok[..., None], alias + noise[..., None], np.inf) / rk
        coef = rows.a[..., : k + 1] / rk
        # rows of one round are grouped by time; merge rank by rank so that
        # the fancy-indexed updates never see a repeated time
        start = np.r_[0, np.flatnonzero(np.diff(idx)) + 1]
        rank = np.arange(idx.size) - np.repeat(start, np.diff(np.r_[start, idx.size]))
        for j in range(int(rank.max()) + 1 if idx.size else 0):
            sel = np.flatnonzero(rank == j)
            ti = idx[sel]
            better = err[sel] < self.err[ti]
            self.coef[ti] = np.where(better, coef[sel], self.coef[ti])
            self.err[ti] = np.where(better, err[sel], self.err[ti])
            rs = rows.r[sel, None]
            self.lo_ok[ti] = np.where(ok[sel], np.minimum(self.lo_ok[ti], rs),
                                      self.lo_ok[ti])
            self.hi_ok[ti] = np.where(ok[sel], np.maximum(self.hi_ok[ti], rs),
                                      self.hi_ok[ti])
            self.rad[ti] = np.where(better, rows.r[sel, None, None], self.rad[ti])
            self.ok[ti] |= ok[sel]
            self.finite[ti] |= rows.finite[sel]
            self.lo[ti] = np.minimum(self.lo[ti], rows.r[sel])
            self.hi[ti] = np.maximum(self.hi[ti], rows.r[sel])
            slot = np.full(self.lo.shape, np.nan)
            slot[ti] = rows.r[sel]
            self.tried.append(slot)

    def misses(self, groups) -> tuple[np.ndarray, np.ndarray]:
        """Radii to try next where an order misses the target accuracy.

        Returns (times, radii): where an order misses the target on the
        largest (smallest) circle that resolves its entry, one circle beyond
        it, halfway (in log scale) to the nearest circle already tried on
        that side, or a factor 4 beyond the last one.
        """
        c, err = self.coef, self.err
        ac = np.where(np.abs(c) > 2.0 * err, np.abs(c), 0.0)
        scl = ac.copy()
        scl[..., 1:-1] = np.maximum(ac[..., 1:-1], np.sqrt(ac[..., :-2] * ac[..., 2:]))
        if groups is not None:  # compositions: accuracy relative to the matrix
            gk = np.zeros_like(scl)
            for g in groups:
                if scl[:, g].size:
                    gk[:, g] = scl[:, g].max(axis=1, keepdims=True)
            scl = np.maximum(scl, gk)
        miss = (scl > 2.0 * err) & (err > _TARGET_RTOL * scl)
        miss[..., 0] = miss[..., -1] = False
        tried = np.array(self.tried).T  # (M, rounds*circles), NaN = not tried
        out_t, out_r = [], []
        at_hi = miss & (self.rad >= self.hi_ok[..., None])
        at_lo = miss & (self.rad <= self.lo_ok[..., None])
        for want, up in ((at_hi, True), (at_lo, False)):
            i = np.flatnonzero(want.any(axis=(1, 2)))
            if not i.size:
                continue
            if up:  # grow from the largest radius wanting it
                b = np.where(want[i], self.rad[i], -np.inf).max(axis=(1, 2))
                side = np.where(tried[i] > b[:, None] * (1 + 1e-12), tried[i], np.inf)
                near = side.min(axis=1)
            else:  # shrink from the smallest
                b = np.where(want[i], self.rad[i], np.inf).min(axis=(1, 2))
                side = np.where(tried[i] < b[:, None] * (1 - 1e-12), tried[i], -np.inf)
                near = side.max(axis=1)
            fin = np.isfinite(near)
            r = np.where(fin, np.sqrt(b * np.where(fin, near, 1.0)),
                         b * (4.0 if up else 0.25))
            keep = ~fin | (np.abs(np.log(np.where(fin, near, 1.0) / b)) > np.log(1.5))
            out_t.append(i[keep])
            out_r.append(r[keep])
        if not out_t:
            return np.zeros(0, int), np.zeros(0)
        return np.concatenate(out_t), np.concatenate(out_r)


def cauchy_series(
    g: Callable[[np.ndarray, np.ndarray], np.ndarray],
    t: np.ndarray,
    center: np.ndarray,
    order: int,
    radius: np.ndarray,
    *,
    npoints: int | None = None,
    adapt: bool = True,
    absolute: bool = True,
    groups: Sequence[slice] | None = None,
    chunk: int | None = None,
    describe: Callable[[int], str] | None = None,
    symmetry: Callable[[np.ndarray], np.ndarray] | None = None,
    ladder: Sequence[float] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Taylor coefficients of a function on circles around real times.

    Parameters
    ----------
    g : callable
        ``g(idx, z)``: complex values ``(R, J, P)`` at the points ``z``
        (R, J) around the times ``t[idx]`` — absolute times if ``absolute``,
        offsets ``z - t`` otherwise.
    t : ndarray, shape (M,)
        Real times.
    center : ndarray, shape (M, P)
        The (real) values at ``t``: coefficient 0.
    order : int
        Highest order K.
    radius : ndarray, shape (M,) or (M, L)
        First guess of the radius per time, or the L first circles per time
        (NaN for none).
    npoints : int, optional
        Points per circle (default :func:`default_npoints`).
    adapt : bool, optional
        Adapt the radius (module documentation); otherwise one circle.
    absolute : bool, optional
        Whether ``g`` takes absolute times (then their rounding is removed).
    groups : sequence of slice, optional
        Entries sharing one computation (its round-off floor); default each
        entry alone.
    chunk : int, optional
        Circles per call of ``g`` (memory bound).
    describe : callable, optional
        ``describe(p)`` names entry ``p`` in messages.
    symmetry : callable, optional
        ``symmetry(z)`` returns (J, P) values at absolute points ``z`` (J,):
        the Schwarz reflection is checked on the first time's full circle.
    ladder : sequence of float, optional
        Radii of the first round relative to ``radius`` (default ``[1]`` up
        to order 2, ``[1/2, 1, 2]`` above).

    Returns
    -------
    coef, err, rad : ndarray, shape (M, K + 1, P)
        Coefficients, error estimates and the radius each coefficient used.
    resolved : ndarray, shape (M, P)
        The largest radius that resolved each entry.

    Raises
    ------
    TaylorError
        If some entry is not finite or not resolved on any circle tried.
    """
    n = default_npoints(order) if npoints is None else int(npoints)
    k = order + 1  # one extra order: every order has two neighbours
    m, p = center.shape
    w = _circle(n)
    wh = w[: n // 2 + 1]
    radius = np.asarray(radius, dtype=float)
    if radius.ndim == 2:  # first circles given per time (M, L)
        first = radius
    else:
        if ladder is None:
            ladder = [1.0] if (k <= 4 or not adapt) else [0.5, 1.0, 2.0]
        first = radius[:, None] * np.array(ladder)
    best = _Best(m, p, k, np.nanmin(first, axis=1))
    use = np.isfinite(first)  # NaN: no circle there
    idx = np.nonzero(use)[0]
    rr = first[use]
    chunk = chunk or max(1, _MAX_VALUES // max(1, p * (n // 2 + 1)))
    shrunk = np.zeros(m, dtype=int)
    target_rounds = 0
    while idx.size:
        for i in range(0, idx.size, chunk):
            sl = slice(i, i + chunk)
            best.merge(idx[sl], _round(g, t, idx[sl], rr[sl], wh, n, absolute), groups,
                       k)
        if symmetry is not None:
            _check_symmetry(symmetry, t[0], best, w, n, groups)
            symmetry = None
        if not adapt:
            break
        lost = ~best.ok.all(axis=1) & (shrunk < _MAX_SHRINK)
        mt, mr = best.misses(groups) if target_rounds < _MAX_TARGET else (
            np.zeros(0, int), np.zeros(0))
        keep = ~lost[mt]
        target_rounds += bool(keep.any())
        shrunk += lost
        idx = np.concatenate([np.flatnonzero(lost), mt[keep]])
        rr = np.concatenate([best.lo[lost] / _SHRINK, mr[keep]])
        order_ = np.argsort(idx, kind="stable")
        idx, rr = idx[order_], rr[order_]
    _raise_unresolved(best, t, describe)
    coef = np.moveaxis(best.coef[..., : order + 1], -1, 1).copy()
    err = np.moveaxis(best.err[..., : order + 1], -1, 1).copy()
    rad = np.moveaxis(best.rad[..., : order + 1], -1, 1).copy()
    coef[:, 0] = center
    slope = np.abs(coef[:, 1]) if order else 0.0
    err[:, 0] = _EPS * (np.abs(center) + np.abs(t)[:, None] * slope)
    rad[:, 0] = 0.0
    return coef, err, rad, best.hi_ok


def _round(g, t, idx, r, wh, n, absolute) -> _Rows:
    """Evaluate ``g`` on the upper half circles of radii ``r`` around ``t[idx]``."""
    x = r[:, None] * wh.real
    y = r[:, None] * wh.imag
    if absolute:
        s, e = _two_sum_points(t[idx, None], x)
        z = s + 1j * y
    else:
        z, e = x + 1j * y, None  # offsets: exact, no rounding to remove
    with np.errstate(all="ignore"):
        vals = np.asarray(g(idx, z))
    vals = np.ascontiguousarray(np.moveaxis(vals, 1, -1), dtype=complex)
    return _spectra(vals, e, r, wh, n)


def _check_symmetry(symmetry, t0, best, w, n, groups) -> None:
    """Schwarz reflection on the full circle of the first time."""
    h = n // 2
    r = best.lo[0]
    with np.errstate(all="ignore"):
        up = np.asarray(symmetry(t0 + r * w[: h + 1]))
        low = np.asarray(symmetry(t0 + r * w[h + 1:]))
    mirror = np.conj(up[h - 1: 0: -1])  # j = N-1 .. h+1  <->  1 .. h-1
    fmax = np.abs(up).max(axis=0)
    with np.errstate(invalid="ignore"):
        asym = np.abs(low - mirror).max(axis=0, initial=0.0)
    bad = best.ok[0] & ~(asym <= _SYMMETRY_TOL * fmax + 64 * _EPS * fmax)
    if np.any(bad):
        raise TaylorError(
            f"the function violates f(conj z) = conj f(z) near t={t0:.17g} "
            f"(radius {r:.3g}), so it is not a real-analytic function of t",
            analyticity_hint(), t=float(t0), entry=int(np.argmax(bad)))


def _raise_unresolved(best: _Best, t: np.ndarray, describe) -> None:
    if best.ok.all():
        return
    i, pe = (int(v) for v in np.argwhere(~best.ok)[0])
    what = describe(pe) if describe else f"entry {pe}"
    lo, hi = best.lo[i], best.hi[i]
    rng = f"radius {lo:.3g}" if lo == hi else f"radii {hi:.3g} down to {lo:.3g}"
    if not best.finite[i, pe]:
        detail = (f"{what} is not finite on any circle around t={t[i]:.17g} "
                  f"({rng}): a singularity lies closer than {lo:.3g}")
    else:
        detail = (f"the Taylor coefficients of {what} do not decay on any circle "
                  f"around t={t[i]:.17g} ({rng}): it is not analytic there, or "
                  f"has a singularity closer than {lo:.3g}")
    raise TaylorError(detail, t=float(t[i]), entry=pe, radii=(lo, hi))


def _check_center(name: str, t: np.ndarray, center: np.ndarray) -> None:
    """The values at the real times must be finite and real."""
    bad_t = ~np.isfinite(center).all(axis=1)
    if np.any(bad_t):
        i = int(np.argmax(bad_t))
        e = int(np.argmax(~np.isfinite(center[i])))
        raise TaylorError(f"{name} is not finite at t={t[i]:.17g} (entry {e} = "
                          f"{center[i, e]})", t=float(t[i]), entry=e)
    scale = np.abs(center).max(axis=1, initial=0.0)
    imag = np.abs(center.imag).max(axis=1, initial=0.0)
    imag_bad = (imag > 1e-10 * scale) | ((scale == 0) & (imag > 0))
    if np.any(imag_bad):
        raise TaylorError(f"{name} is complex at the real time "
                          f"t={t[imag_bad][0]:.17g}; it must be real for real t")


def _complex_values(tf: TimeFunction, z: np.ndarray) -> np.ndarray:
    """``tf`` at complex points, flattened to (len(z), P)."""
    try:
        with np.errstate(all="ignore"):
            vals = tf(z)
    except ValueError as exc:
        if "must return shape" in str(exc):
            raise
        raise TypeError(f"evaluating {tf.name} at complex times failed ({exc}); "
                        + analyticity_hint()) from exc
    except Exception as exc:
        raise TypeError(f"evaluating {tf.name} at complex times failed "
                        f"({type(exc).__name__}: {exc}); "
                        + analyticity_hint()) from exc
    if vals.dtype.kind not in "biufc":
        raise TypeError(f"{tf.name} returned dtype {vals.dtype} for complex times; "
                        + analyticity_hint())
    return vals.reshape(z.size, -1)


def callable_series(tf: TimeFunction, t: np.ndarray, order: int, radius: np.ndarray,
                    *, npoints: int | None = None, adapt: bool = True
                    ) -> tuple[np.ndarray, ...]:
    """Cauchy coefficients ``(M, K + 1, P)`` of a wrapped user callable.

    Parameters
    ----------
    tf : TimeFunction
        The callable (its shape known).
    t : ndarray, shape (M,)
        Real times.
    order : int
    radius : ndarray, shape (M,)
        First guess of the radius per time.
    npoints : int, optional
    adapt : bool, optional

    Returns
    -------
    coef, err, rad : ndarray, shape (M, K + 1, P)
    resolved : ndarray, shape (M, P)
    """
    with np.errstate(all="ignore"):
        center = np.asarray(tf(t)).reshape(t.size, -1)
    _check_center(tf.name, t, center)

    def g(idx, z):
        return _complex_values(tf, z.ravel()).reshape(z.shape + (-1,))

    def sym(z):
        return _complex_values(tf, z)

    def describe(pe):
        if not tf.shape:
            return tf.name
        return f"entry {[int(i) for i in np.unravel_index(pe, tf.shape)]} of {tf.name}"

    try:
        out = cauchy_series(g, t, center.real, order, radius, npoints=npoints,
                            adapt=adapt, describe=describe,
                            symmetry=None if tf.symmetric else sym)
    except TypeError as exc:  # the callable is not analytic: name it
        raise TypeError(f"{tf.name}: {exc}") from None
    tf.symmetric = True
    return out


def estimate_radius(tf: TimeFunction, t_span: tuple[float, float], order: int,
                    *, probes: int = 5) -> float:
    """Measure a function's time scale and store it as ``tf.radius``.

    The coefficients up to ``order`` are computed at ``probes`` times
    spread over ``t_span`` (adapting from ``tf.radius`` or 1); the radius
    stored is the largest that resolved every entry at every probe, rounded
    to a power of two: a first circle that needs no shrinking.

    Parameters
    ----------
    tf : TimeFunction
    t_span : (float, float)
    order : int
        The order typically asked for.
    probes : int, optional

    Returns
    -------
    float
        The radius stored.
    """
    t0, t1 = t_span
    t = t0 + (t1 - t0) * (np.arange(probes) + 0.5) / probes
    _, info = taylor_coefficients(tf, t, max(order, 1), full_output=True)
    r = float(np.min(info["resolved"]))
    tf.radius = float(2.0 ** np.floor(np.log2(r)))
    return tf.radius


def check_order(order: Any) -> int:
    """The one check of a Taylor order (``0 <= order <= MAX_ORDER``)."""
    order = integer(order, "order", lo=0)
    if order > MAX_ORDER:
        raise ValueError(
            f"order={order} is above {MAX_ORDER}, the highest order whose Taylor "
            "coefficients double precision resolves (coefficient k carries the "
            "round-off of the values amplified by about 2^k)")
    return order


def _check_times(t: Any) -> tuple[np.ndarray, bool]:
    t_arr = np.asarray(t)
    if t_arr.dtype.kind not in "biuf":
        raise TypeError(f"t must be real times, got dtype {t_arr.dtype}")
    tv = real_array(t_arr, "t", ndim=(0, 1))
    return np.atleast_1d(tv), t_arr.ndim == 0


def _protocol_coefficients(proto, tv, order, shape):
    m = tv.size
    coef = np.asarray(proto(tv, order), dtype=float)
    want = (m, order + 1) + (shape if shape is not None else coef.shape[2:])
    if coef.shape != want:
        raise ValueError(f"f must have values of shape {want[2:]}, got "
                         f"{coef.shape[2:]} (its {TAYLOR_PROTOCOL} result has shape "
                         f"{coef.shape}, expected {want})")
    return coef, np.zeros_like(coef), np.full(coef.shape, np.nan)


def taylor_coefficients(
    f: Callable | Any,
    t: Any,
    order: int,
    *,
    shape: int | Sequence[int] | None = None,
    radius: float | Any = None,
    npoints: int | None = None,
    adapt: bool = True,
    full_output: bool = False,
) -> np.ndarray | tuple[np.ndarray, dict[str, Any]]:
    """Taylor coefficients ``c_k = f^(k)(t) / k!`` of a function of time.

    Objects following the derivative protocol
    (:mod:`ltvgeo.taylor.protocol`) are differentiated exactly; any other
    callable must be analytic and is differentiated with Cauchy integrals on
    complex circles whose radius adapts to the function (see
    :mod:`ltvgeo.taylor.cauchy`).

    Parameters
    ----------
    f : callable, TimeFunction, protocol object or constant
        ``f(t)`` returning an array of shape ``shape`` per time (layouts as in
        :func:`evaluate`), an object with known derivatives, or a real
        constant (number or array).
    t : float or array_like
        Real time or 1-D array of ``M`` real times.
    order : int
        Highest order ``K >= 0``.
    shape : int or tuple of int, optional
        Output shape of ``f`` at one time; learned from ``f(t[0])`` if omitted.
    radius : float or array_like, optional
        Time scale of ``f`` (per time if an array): the first radius tried.
        Default: the :class:`TimeFunction`'s ``radius`` if set, else 1.0.
        With ``adapt=False`` the single radius used.
    npoints : int, optional
        Points per circle ``N`` (even, >= ``2 (K + 1) + 8``); default for
        ``K <= 2`` (16), 32 for ``K <= 6``, 64 for ``K <= 14``, more above.
    adapt : bool, default True
        Adapt the radius to the function (see the module documentation).
    full_output : bool, default False
        Also return a dictionary with ``"error"`` (estimated absolute error,
        same shape as the coefficients), ``"radius"`` (radius used per
        coefficient; 0 for ``c_0``, NaN for protocol objects),
        ``"method"`` (``"cauchy"`` or ``"protocol"``) and, for Cauchy,
        ``"resolved"`` (per time and entry, the largest radius tried whose
        circle resolved the entry).

    Returns
    -------
    coeffs : numpy.ndarray
        ``(M, K + 1, *shape)`` for 1-D ``t``; ``(K + 1, *shape)`` for scalar
        ``t``.  Real.
    info : dict
        Only if ``full_output``.

    Raises
    ------
    TypeError
        If ``f`` fails on complex input or is visibly not analytic, or for
        arguments of the wrong type.
    ValueError
        If ``f`` is not finite or not real at some time, has the wrong output
        shape, its coefficients do not converge on any circle
        (:class:`TaylorError`), or for invalid arguments.

    Examples
    --------
    >>> import numpy as np
    >>> from ltvgeo.taylor import taylor_coefficients
    >>> c = taylor_coefficients(np.exp, 0.0, 4)
    >>> np.allclose(c, [1, 1, 1 / 2, 1 / 6, 1 / 24], rtol=1e-14)
    True
    >>> f = lambda t: np.array([np.cos(t), np.sin(t), 0.5 * t])
    >>> taylor_coefficients(f, np.linspace(0, 1, 5), 6).shape
    (5, 7, 3)
    """
    order = check_order(order)
    tv, scalar = _check_times(t)
    shape = normalize_shape(shape)
    adapt = boolean(adapt, "adapt")
    full_output = boolean(full_output, "full_output")
    proto = protocol(f.fun if isinstance(f, TimeFunction) else f)
    if proto is not None:
        coef, err, rad = _protocol_coefficients(proto, tv, order, shape)
        method = "protocol"
    else:
        if not callable(f):
            raise TypeError(f"f must be callable or follow the derivative protocol, "
                            f"got {type(f).__name__}")
        tf = f if isinstance(f, TimeFunction) else TimeFunction(f, shape)
        if tf.shape is None:
            if tv.size == 0:
                raise ValueError("cannot learn the output shape from zero times")
            tf.learn_shape(tv[0])
        r0 = (tf.radius or 1.0) if radius is None else radius
        r0 = np.broadcast_to(np.asarray(r0, dtype=float), tv.shape).copy()
        if not (np.isfinite(r0).all() and (r0 > 0).all()):
            raise ValueError(f"radius must be positive and finite, got {radius!r}")
        n = default_npoints(order) if npoints is None else integer(npoints, "npoints")
        if n % 2 or n < 2 * (order + 1) + 8:
            raise ValueError(f"npoints must be even and >= 2*(order+1)+8 = "
                             f"{2 * order + 10}, got {n}")
        full = (tv.size, order + 1) + tf.shape
        if tv.size:
            *cer, resolved = callable_series(tf, tv, order, r0, npoints=n, adapt=adapt)
            coef, err, rad = (a.reshape(full) for a in cer)
        else:
            coef = err = rad = np.zeros(full)
            resolved = np.zeros((0, int(np.prod(tf.shape))))
        method = "cauchy"
    if scalar:
        coef, err, rad = coef[0], err[0], rad[0]
    if full_output:
        info = {"error": err, "radius": rad, "method": method}
        if method == "cauchy":
            info["resolved"] = resolved[0] if scalar else resolved
        return coef, info
    return coef


def derivatives(
    f: Callable | Any,
    t: Any,
    order: int,
    **kwargs: Any,
) -> np.ndarray | tuple[np.ndarray, dict[str, Any]]:
    """Time derivatives ``f^(k)(t)``, ``k = 0..order``, of a function of time.

    Same as :func:`taylor_coefficients` (same keyword arguments) but scaled by
    ``k!``.  With ``full_output=True`` the error estimate is scaled too.

    Parameters
    ----------
    f : callable or protocol object
        The function.
    t : float or array_like
        Real time or 1-D array of times.
    order : int
        Highest derivative order.
    **kwargs
        ``shape``, ``radius``, ``npoints``, ``adapt``, ``full_output`` as in
        :func:`taylor_coefficients`.

    Returns
    -------
    numpy.ndarray or tuple
        ``(M, order + 1, *shape)`` (``(order + 1, *shape)`` for scalar ``t``),
        and the info dictionary if ``full_output``.

    Examples
    --------
    >>> import numpy as np
    >>> from ltvgeo.taylor import derivatives
    >>> d = derivatives(np.sin, 0.0, 3)
    >>> np.allclose(d, [0, 1, 0, -1], atol=1e-14)
    True
    """
    res = taylor_coefficients(f, t, order, **kwargs)
    coef = res[0] if isinstance(res, tuple) else res
    axis = 0 if np.ndim(t) == 0 else 1
    fact = np.array([math.factorial(k) for k in range(order + 1)], dtype=float)
    fact = fact.reshape((-1,) + (1,) * (coef.ndim - axis - 1))
    out = coef * fact
    if isinstance(res, tuple):
        info = dict(res[1])
        info["error"] = info["error"] * fact
        return out, info
    return out
class FlatOutput:
    """A flat output with optional explicit derivatives.

    Implements the derivative protocol ``__ltvgeo_taylor__``: orders up to
    ``len(derivs)`` come from the given callables, higher orders from the
    Cauchy-FFT method applied to the highest given derivative (or to ``f``).
    With ``jet=True``, ``f`` is evaluated on a :class:`Jet` of time and all
    orders are exact.

    Parameters
    ----------
    f : callable
        ``f(t)``, layouts as in :func:`evaluate`.
    derivs : sequence of callable, optional
        ``[df, d2f, ...]``: the first, second, ... derivative of ``f``.
    shape : int or tuple of int, optional
        Output shape at one time (learned from ``f`` if omitted).
    jet : bool, default False
        ``f`` accepts a :class:`Jet` of time (value shape ``(M,)``) and returns
        a Jet of value shape ``(M, *shape)``, e.g. written with
        ``np.cos`` and :func:`stack` (``axis=-1``).
    **taylor_kw
        Keyword arguments (``radius``, ``npoints``) for the Cauchy fallback.

    Examples
    --------
    >>> import numpy as np
    >>> from ltvgeo.taylor import FlatOutput, derivatives
    >>> x = FlatOutput(np.sin, derivs=[np.cos])
    >>> d = derivatives(x, 0.0, 3)  # f, f' exact; f'', f''' via the FFT of cos
    >>> np.allclose(d, [0, 1, 0, -1], atol=1e-13)
    True
    """

    def __init__(
        self,
        f: Callable,
        derivs: Sequence[Callable] | None = None,
        *,
        shape: int | Sequence[int] | None = None,
        jet: bool = False,
        **taylor_kw: Any,
    ) -> None:
        if not callable(f):
            raise TypeError(f"f must be callable, got {type(f).__name__}")
        if derivs is not None and (callable(derivs) or isinstance(derivs, str)
                                   or not hasattr(derivs, "__iter__")):
            raise TypeError(f"derivs must be a sequence of callables [df, d2f, ...]"
                            f", got {type(derivs).__name__}")
        derivs = tuple(derivs or ())
        for i, d in enumerate(derivs):
            if not callable(d):
                raise TypeError(f"derivs[{i}] must be callable, got {type(d).__name__}")
        unknown = set(taylor_kw) - {"radius", "npoints", "adapt"}
        if unknown:
            raise TypeError(f"unexpected keyword arguments {sorted(unknown)}")
        self.f = f
        self.derivs = derivs
        self.shape = normalize_shape(shape)
        self.jet = boolean(jet, "jet")
        self.taylor_kw = dict(taylor_kw)
        self._f = TimeFunction(f, self.shape)

    def __call__(self, t: Any) -> Any:
        """Evaluate ``f(t)``.

        Parameters
        ----------
        t : float or array_like
            Time(s).

        Returns
        -------
        Any
            Whatever ``f`` returns.
        """
        return self.f(t)

    def __repr__(self) -> str:
        return f"FlatOutput({self.f!r}, derivs={len(self.derivs)}, jet={self.jet})"

    def __ltvgeo_taylor__(self, t: np.ndarray, order: int) -> np.ndarray:
        """Return the Taylor coefficients at times ``t`` (derivative protocol).

        Parameters
        ----------
        t : array_like
            1-D array of ``M`` real times.
        order : int
            Highest order.

        Returns
        -------
        numpy.ndarray
            ``(M, order + 1, *shape)``.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if self.jet:
            out = self.f(Jet.variable(t, order))
            if not isinstance(out, Jet):
                raise TypeError("with jet=True, f must return a Jet")
            if out.shape[:1] != t.shape:
                raise ValueError(
                    f"f returned a Jet of value shape {out.shape}; expected "
                    f"({t.size}, *shape)"
                )
            return np.moveaxis(out.coeffs, 0, 1)
        if self._f.shape is None:
            self._f.learn_shape(t[0])
        shape = self._f.shape
        nd = min(order, len(self.derivs))
        cols = [self._f(t)]
        for k in range(1, nd + 1):
            cols.append(evaluate(self.derivs[k - 1], t, shape) / math.factorial(k))
        out = np.stack(cols, axis=1).astype(float)
        if order > nd:
            g = self.derivs[nd - 1] if nd else self._f
            b = taylor_coefficients(g, t, order - nd, shape=shape, **self.taylor_kw)
            j = np.arange(1, order - nd + 1)
            scale = np.array(
                [math.factorial(i) / math.factorial(nd + i) for i in j]
            ).reshape((1, -1) + (1,) * len(shape))
            out = np.concatenate([out, b[:, 1:] * scale], axis=1)
        return out


