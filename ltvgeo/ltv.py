"""Linear time-varying systems ṡ = A(t) s + B(t) u with a state constraint.

:class:`LTVSystem` is a :class:`control.NonlinearIOSystem`, so
:func:`control.input_output_response` and :func:`control.interconnect`
accept it. Its matrices are evaluated vectorized over time: ``ltv.A(t)`` is
(n, n) for a scalar ``t`` and (N, n, n) for N times; :meth:`LTVSystem.sample`
gives A, B and the constraint from one evaluation of the model. The paper's
constraint matrix is :meth:`LTVSystem.constraint` (python-control's ``C``
stays the output matrix, here the identity).

Numerical method: the matrices' Taylor coefficients (for controllability
tests) come from the builder (:func:`ltvgeo.variation_linearize`), exactly
from constants and sampled splines, or from Cauchy integrals of analytic
callables (:mod:`ltvgeo.taylor`). :meth:`LTVSystem.tabulate` replaces the
matrices by an adaptive piecewise Chebyshev table of checked relative
accuracy (:func:`ltvgeo.taylor.table.fit_values`), whose evaluation costs
microseconds per time.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import control
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._checks import (
    boolean,
    function,
    integer,
    labels,
    real,
    real_array,
    text,
    time_grid,
    times_in_span,
)
from .taylor import TimeFunction, taylor_coefficients
from .taylor.cauchy import TaylorError, check_order
from .taylor.table import fit_values

__all__ = ["LTVSystem", "ltvsys"]


class _Constant:
    """A constant matrix as a function of time with known derivatives."""

    def __init__(self, M: NDArray) -> None:
        self.M = M

    def __call__(self, t: ArrayLike) -> NDArray:
        if np.ndim(t) == 0:
            return self.M
        return np.broadcast_to(self.M, np.shape(t) + self.M.shape)

    def __ltvgeo_taylor__(self, t: NDArray, order: int) -> NDArray:
        out = np.zeros((np.size(t), order + 1) + self.M.shape)
        out[:, 0] = self.M
        return out


class LTVSystem(control.NonlinearIOSystem):
    """Linear time-varying system ``ṡ = A(t) s + B(t) u`` with ``C(t) s = 0``.

    Build one with :func:`ltvsys` or :func:`ltvgeo.variation_linearize`.

    Parameters
    ----------
    A, B : callable
        ``A(t)`` and ``B(t)`` for a 1-D array of times, returning (N, n, n)
        and (N, n, m) (other layouts, and scalar-only callables, are
        normalized by :class:`ltvgeo.taylor.TimeFunction`).
    constraint : callable, optional
        ``constraint(t)`` returning (N, k, n); ``None`` for no constraint.
    t_span : (float, float), optional
        Interval on which the model is defined (default: the whole line).
    nstates, ninputs : int
        Dimensions n of ``s`` and m of ``u`` (keyword-only).
    nconstraint : int, optional
        Number k of constraint rows (default 0).
    states, inputs : int, str or list of str, optional
        Signal names (default ``s[i]``, ``u[i]``).
    name : str, optional
    plant, reference : optional
        The plant and reference a linearization was taken along (``None`` for
        a generic LTV system).
    taylor : callable, optional
        ``taylor(t, order) -> (Ac, Bc, Cc)``: Taylor coefficients of A, B and
        the constraint at a 1-D array of N real times, shapes
        (N, order+1, n, n), (N, order+1, n, m), (N, order+1, k, n). Builders
        that know the derivatives supply it (:func:`variation_linearize`);
        otherwise :meth:`taylor` differentiates the callables. It is called
        with ``radius=`` when :meth:`taylor` is.
    sampler : callable, optional
        ``sampler(t) -> (A, B, C)`` at a 1-D array of times from one
        evaluation (builders whose three matrices share one computation);
        then ``A``, ``B``, ``constraint`` are not called.
    breakpoints : array_like, optional
        Times where the matrices are only piecewise smooth (kept as interval
        ends by :meth:`tabulate`).

    Attributes
    ----------
    t_span : tuple of float
    nconstraint : int
    plant : ManifoldSystem or None
    reference : Reference or None
    breakpoints : ndarray or None
    source : LTVSystem or None
        For :meth:`tabulate` copies: the model tabulated.
    table : PiecewisePolynomial or None
        For :meth:`tabulate` copies: the table of the flattened matrices.
    """

    def __init__(
        self,
        A: Callable,
        B: Callable,
        constraint: Callable | None = None,
        t_span: tuple[float, float] | None = None,
        *,
        nstates: int,
        ninputs: int,
        nconstraint: int = 0,
        states=None,
        inputs=None,
        name: str | None = None,
        plant=None,
        reference=None,
        taylor: Callable | None = None,
        sampler: Callable | None = None,
        breakpoints: ArrayLike | None = None,
    ):
        n = integer(nstates, "nstates", lo=0)
        m = integer(ninputs, "ninputs", lo=0)
        k = integer(nconstraint, "nconstraint", lo=0) if constraint is not None else 0
        self._taylor = function(taylor, "taylor", "taylor(t, order)", allow_none=True)
        self._sampler = function(sampler, "sampler", "sampler(t) -> (A, B, C)",
                                 allow_none=True)
        self._A = TimeFunction(function(A, "A", "A(t)"), (n, n), "A(t)")
        self._B = TimeFunction(function(B, "B", "B(t)"), (n, m), "B(t)")
        self._C = TimeFunction(_Constant(np.zeros((0, n))) if constraint is None
                               else function(constraint, "constraint"), (k, n),
                               "constraint(t)")
        self.nconstraint = k
        self.t_span = _span(t_span)
        self.plant, self.reference = plant, reference
        self.breakpoints = None if breakpoints is None else np.unique(real_array(
            breakpoints, "breakpoints", ndim=1, what="times in t_span"))
        self.source: LTVSystem | None = None
        self.table = None
        state_labels = labels(states, "states", n, "s")
        text(name, "name", allow_none=True)
        super().__init__(self._update, None, states=state_labels,
                         inputs=labels(inputs, "inputs", m, "u"),
                         outputs=state_labels, name=name)

    # ------------------------------------------------------------------
    def _times(self, t: Any, name: str = "t") -> NDArray:
        t0, t1 = self.t_span
        if isinstance(t, (float, np.floating)) and t0 <= t <= t1:  # fast paths
            return np.asarray(t, dtype=float)
        if isinstance(t, np.ndarray) and t.dtype.kind == "f" and t.ndim == 1 and \
                t.size and t0 <= t.min() and t.max() <= t1:
            return t
        return times_in_span(t, self.t_span, name=name, clip=True)

    def _matrix(self, t: ArrayLike, which: int, name: str = "t") -> NDArray:
        tt = self._times(t, name)
        if self._sampler is not None:
            out = np.asarray(self._sampler(np.atleast_1d(tt))[which])
            return out[0] if tt.ndim == 0 else out
        return _finite_matrix((self._A, self._B, self._C)[which], tt)

    def A(self, t: ArrayLike) -> NDArray:
        """State matrix ``A(t)``.

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Time(s) in ``t_span``.

        Returns
        -------
        ndarray, shape (n, n) or (N, n, n)
            ``A`` at each time.
        """
        return self._matrix(t, 0)

    def B(self, t: ArrayLike) -> NDArray:
        """Input matrix ``B(t)``.

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Time(s) in ``t_span``.

        Returns
        -------
        ndarray, shape (n, m) or (N, n, m)
            ``B`` at each time.
        """
        return self._matrix(t, 1)

    def constraint(self, t: ArrayLike) -> NDArray:
        """Constraint matrix of ``C(t) s = 0`` (the paper's C).

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Time(s) in ``t_span``.

        Returns
        -------
        ndarray, shape (k, n) or (N, k, n)
            The constraint rows; k may be 0.
        """
        return self._matrix(t, 2)

    def sample(self, timepts: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
        """``(A, B, C)`` at times, from one evaluation of the model when it can.

        Parameters
        ----------
        timepts : float or array_like, shape (N,)
            Times in ``t_span`` (a grid, or one time).

        Returns
        -------
        A, B, C : ndarray
            Shapes (N, n, n), (N, n, m) and (N, k, n); without the leading
            axis for a scalar time.
        """
        tt = self._times(timepts, "timepts")
        if self._sampler is not None:
            out = tuple(np.asarray(c) for c in self._sampler(np.atleast_1d(tt)))
            return tuple(c[0] for c in out) if tt.ndim == 0 else out
        return tuple(_finite_matrix(f, tt) for f in (self._A, self._B, self._C))

    def taylor(self, t: ArrayLike, order: int, *, radius: float | None = None
               ) -> tuple[NDArray, NDArray, NDArray]:
        """Taylor coefficients of ``A``, ``B`` and the constraint at time ``t``.

        Coefficient ``j`` is the j-th time derivative divided by ``j!``. The
        source of the coefficients, in this order:

        * the ``taylor`` callable given to the constructor (linearizations
          from :func:`variation_linearize`: the reference's Taylor
          coefficients composed with the model; :meth:`tabulate` copies:
          their source's);
        * constant matrices: exact (zero above order 0);
        * sampled matrices (:func:`ltvsys` with ``timepts``): the exact
          derivatives of the cubic interpolating spline. They are the
          derivatives of the *interpolant*: order 3 is piecewise constant
          (jumps at the knots) and orders above 3 are zero, so rank tests
          that need more than second derivatives are meaningless on
          sampled systems;
        * callables: Cauchy integrals on complex circles around ``t``
          (:func:`ltvgeo.taylor.taylor_coefficients`); the callables must be
          analytic numpy expressions of ``t`` that accept complex arrays.

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Real time(s) in ``t_span``.
        order : int
            Highest order K, ``0 <= K <= 40``.
        radius : float, optional
            First circle radius of the Cauchy integrals (a time scale of the
            model; default: guessed, then adapted). Pass a smaller one when
            a message says the coefficients do not decay.

        Returns
        -------
        Ac : ndarray, shape (K+1, n, n) or (N, K+1, n, n)
        Bc : ndarray, shape (K+1, n, m) or (N, K+1, n, m)
        Cc : ndarray, shape (K+1, k, n) or (N, K+1, k, n)

        Raises
        ------
        ValueError, TypeError
            If ``order`` is not an integer in [0, 40], or a callable cannot
            be differentiated (not analytic / fails for complex ``t``).

        Examples
        --------
        >>> sys = ltvsys(lambda t: np.array([[0.0, t], [-t, 0.0]]),
        ...              np.array([[0.0], [1.0]]))
        >>> Ac, Bc, Cc = sys.taylor(0.5, 2)
        >>> np.round(Ac[1], 12)
        array([[ 0.,  1.],
               [-1.,  0.]])
        >>> Bc.shape, Cc.shape
        ((3, 2, 1), (3, 0, 2))
        """
        K = check_order(order)
        if radius is not None:
            radius = real(radius, "radius", lo=0.0, lo_open=True)
        tt = self._times(t)
        scalar = tt.ndim == 0
        tt = np.atleast_1d(tt)
        n, m, k = self.nstates, self.ninputs, self.nconstraint
        if self._taylor is not None:
            kw = {} if radius is None else {"radius": radius}
            out = tuple(np.asarray(c) for c in self._taylor(tt, K, **kw))
            want = [(len(tt), K + 1, n, n), (len(tt), K + 1, n, m),
                    (len(tt), K + 1, k, n)]
            for c, w, nm in zip(out, want, ("A", "B", "constraint")):
                if c.shape != tuple(w):
                    raise ValueError(f"the taylor callable returned shape {c.shape} "
                                     f"for {nm}, expected {tuple(w)}")
        else:
            out = tuple(_matrix_taylor(f, tt, K, radius)
                        for f in (self._A, self._B, self._C))
        return tuple(c[0] for c in out) if scalar else out

    def tabulate(self, rtol: float = 1e-12, *, max_intervals: int = 20000
                 ) -> LTVSystem:
        """A copy whose matrices come from a checked piecewise Chebyshev table.

        ``A``, ``B`` and the constraint are sampled at the Chebyshev points
        of each interval of an adaptive grid (:meth:`sample`: one model
        evaluation per point; the grid keeps the model's ``breakpoints``,
        e.g. the knots of a spline reference) and interpolated, degree 8 or
        16 per interval, until the last Chebyshev coefficients of every entry
        are below ``rtol/4`` of the entry's scale (floored within each matrix,
        see :mod:`ltvgeo.taylor.table`). :meth:`taylor` of the copy is its
        source's (exact coefficients for controllability tests).

        Parameters
        ----------
        rtol : float, optional
            Relative accuracy of the table (default 1e-12).
        max_intervals : int, optional
            Interval budget.

        Returns
        -------
        LTVSystem
            With ``source`` (this system) and ``table`` set; ``table_info``
            holds the number of model evaluations.

        Raises
        ------
        ValueError
            For an unbounded ``t_span`` or an exhausted budget.

        Examples
        --------
        >>> sys = ltvsys(lambda t: np.array([[0.0, 1.0], [-np.cos(t), 0.0]]),
        ...              np.array([[0.0], [1.0]]), t_span=(0, 5))
        >>> tab = sys.tabulate()
        >>> bool(abs(tab.A(1.3)[1, 0] + np.cos(1.3)) < 1e-12)
        True
        """
        rtol = real(rtol, "rtol", lo=1e-15, hi=1.0, hi_open=True)
        max_intervals = integer(max_intervals, "max_intervals", lo=1)
        src = self.source if self.source is not None else self
        t0, t1 = src.t_span
        if not (np.isfinite(t0) and np.isfinite(t1)):
            raise ValueError("tabulate needs a finite t_span")
        n, m, k = src.nstates, src.ninputs, src.nconstraint
        cut = np.cumsum([n * n, n * m])

        def values(t):
            return np.concatenate([c.reshape(len(t), -1) for c in src.sample(t)], -1)

        breaks = src.breakpoints
        if breaks is not None and breaks.size > 65:
            # many knots (a spline reference): start from every j-th one; the
            # pieces are smooth enough across knots (C^(degree-1)) for the
            # adaptive check, which refines where they are not
            breaks = breaks[:: int(np.ceil((breaks.size - 1) / 64))]
        table, info = fit_values(values, (t0, t1), rtol=rtol, breaks=breaks,
                                 groups=[slice(0, cut[0]), slice(cut[0], cut[1]),
                                         slice(cut[1], None)],
                                 max_intervals=max_intervals,
                                 what="the model A(t), B(t), constraint(t)")

        def sampler(t):
            v = table(t)
            N = len(v)
            return (v[:, :cut[0]].reshape(N, n, n),
                    v[:, cut[0]:cut[1]].reshape(N, n, m),
                    v[:, cut[1]:].reshape(N, k, n))

        out = LTVSystem(_unused, _unused, _unused if k else None, src.t_span,
                        nstates=n, ninputs=m, nconstraint=k,
                        states=src.state_labels, inputs=src.input_labels,
                        name=src.name, plant=src.plant, reference=src.reference,
                        taylor=src.taylor, sampler=sampler, breakpoints=table.breaks)
        out.source, out.table = src, table
        out.table_info = dict(info, rtol=rtol)
        for attr in ("method",):
            if hasattr(src, attr):
                setattr(out, attr, getattr(src, attr))
        return out

    def _update(self, t, x, u, params):
        t = float(t)
        if self._sampler is not None:
            A, B, _ = self.sample(t)
        else:
            A, B = self._matrix(t, 0), self._matrix(t, 1)
        return A @ x + B @ u

    def at(self, t: float) -> control.StateSpace:
        """The system frozen at time ``t`` as a :class:`control.StateSpace`.

        Outputs are the states (C = I, D = 0); signal names are copied; the
        name is ``"<name>@t=<t>"`` (``"."`` written ``"p"``: python-control
        forbids dots in names).

        Parameters
        ----------
        t : float
            Time in ``t_span``.

        Returns
        -------
        control.StateSpace
            ``StateSpace(A(t), B(t), I, 0)``.
        """
        t = float(self._times(real(t, "t"), "t"))
        n, m = self.nstates, self.ninputs
        A, B, _ = self.sample(t)
        return control.ss(
            A, B, np.eye(n), np.zeros((n, m)),
            states=self.state_labels, inputs=self.input_labels,
            outputs=self.output_labels,
            name=f"{self.name}@t={t:g}".replace(".", "p"),  # no '.' in names
        )

    def linearize(self, x0=None, u0=None, t=0, params=None, eps=1e-6,
                  copy_names=False, **kwargs):
        """Exact linearization at time ``t``: ``StateSpace(A(t), B(t), I, 0)``.

        The system is linear, so the result does not depend on ``x0``,
        ``u0`` or ``eps`` (accepted, and checked, for python-control
        compatibility).

        Parameters
        ----------
        x0, u0 : array_like, optional
            Operating point (length n and m, or None).
        t : float, optional
            Time in ``t_span``.
        params : dict, optional
            Must be empty (the system has no parameters).
        eps : float, optional
            Ignored (no finite differences are taken).
        copy_names : bool, optional
            Keep the signal names (they are kept in any case) and the name
            with python-control's ``$linearized`` suffix.
        **kwargs
            Passed to :func:`control.ss` (``name``, ``states``, ...), which
            refuses unknown ones.

        Returns
        -------
        control.StateSpace
            The same as :meth:`at` (with ``kwargs`` applied).

        Raises
        ------
        TypeError, ValueError
            For an operating point of the wrong size, parameters, or unknown
            keywords.
        """
        if x0 is not None:
            real_array(x0, "x0", shape=(self.nstates,))
        if u0 is not None:
            real_array(np.atleast_1d(u0), "u0", shape=(self.ninputs,))
        if params:
            raise ValueError(f"params must be empty: {type(self).__name__} has no "
                             f"parameters, got {sorted(params)}")
        real(eps, "eps", lo=0.0, lo_open=True)
        ss = self.at(t)
        if boolean(copy_names, "copy_names"):
            kwargs.setdefault("name", f"{self.name}$linearized")
        return control.ss(ss, **kwargs) if kwargs else ss

    def __str__(self) -> str:
        kind = "LTVSystem (table)" if self.table is not None else "LTVSystem"
        con = f", {self.nconstraint} constraint rows" if self.nconstraint else ""
        return (f"{kind} {self.name!r}: {self.nstates} states, {self.ninputs} "
                f"inputs{con}, t in [{self.t_span[0]:g}, {self.t_span[1]:g}]")


def _finite_matrix(f: TimeFunction, tt: NDArray) -> NDArray:
    """``f(tt)``, refused (naming the callable and the time) if not finite."""
    M = f(tt)
    if not np.isfinite(M).all():
        i = tuple(int(k) for k in np.argwhere(~np.isfinite(M))[0])
        when = f"t = {float(tt[i[0]] if tt.ndim else tt):g}"
        raise ValueError(f"{f.name} must be finite, got {M[i]} at {when} "
                         f"(entry {i[1:] if tt.ndim else i})")
    return M


def _unused(t):  # matrix callables of sampler-based systems
    raise AssertionError("not called: the matrices come from the sampler")


def _span(t_span) -> tuple[float, float]:
    if t_span is None:
        return (-np.inf, np.inf)
    try:
        t0, t1 = t_span
    except (TypeError, ValueError):
        raise TypeError(f"t_span must be a pair (t0, t1), got {t_span!r}") from None
    t0 = real(t0, "t_span[0]", finite=False)
    t1 = real(t1, "t_span[1]", finite=False)
    if not t1 > t0:
        raise ValueError(f"t_span must satisfy t0 < t1, got {t_span}")
    return (t0, t1)


def _matrix_taylor(tf: TimeFunction, tt: NDArray, K: int, radius) -> NDArray:
    """Taylor coefficients (N, K+1, *shape) of a wrapped matrix function."""
    if 0 in tf.shape:
        return np.zeros((len(tt), K + 1) + tf.shape)
    hint = (f"{tf.name} must be an analytic numpy expression of t that accepts "
            "complex times, or pass radius= a time scale below the smallest radius "
            "tried if a singularity is close; otherwise pass taylor= to LTVSystem "
            "or sample it with ltvsys(..., timepts=...)")
    try:
        return np.asarray(taylor_coefficients(tf, tt, K, radius=radius))
    except TaylorError as exc:
        raise TaylorError(f"cannot compute Taylor coefficients of {tf.name}: "
                          f"{exc.detail}", hint, t=exc.t, entry=exc.entry,
                          radii=exc.radii) from exc
    except (TypeError, ValueError) as exc:
        raise type(exc)(f"cannot compute Taylor coefficients of {tf.name}: {exc}; "
                        f"{hint}") from exc


def _as_matrix_function(M, timepts, name):
    """Return (callable, shape) from a callable, a constant or sampled array."""
    if callable(M):
        return M, None
    M = real_array(M, name)
    if timepts is None:
        if M.ndim != 2:
            raise ValueError(f"{name} must be a matrix (or callable, or samples with "
                             f"timepts), got shape {M.shape}")
        return _Constant(M), M.shape
    if M.ndim != 3 or M.shape[0] != len(timepts):
        raise ValueError(f"sampled {name} must have shape (len(timepts), rows, cols) = "
                         f"({len(timepts)}, ...), got {M.shape}")
    from scipy.interpolate import make_interp_spline

    # a BSpline follows the derivative protocol (exact spline derivatives)
    return make_interp_spline(timepts, M, k=min(3, len(timepts) - 1), axis=0), \
        M.shape[1:]


def _probe(f, shape, name, t_probe):
    if shape is not None:
        return shape
    val = np.asarray(f(np.asarray(t_probe)))
    if val.ndim != 2:
        val = np.asarray(f(np.array([t_probe])))
        if val.ndim == 3 and val.shape[0] == 1:
            val = val[0]
    if val.ndim != 2:
        raise ValueError(f"{name}(t) must return a matrix, got shape {val.shape}")
    return val.shape


def ltvsys(
    A, B, constraint=None, timepts: ArrayLike | None = None, *,
    t_span: tuple[float, float] | None = None, states=None, inputs=None,
    name: str | None = None,
) -> LTVSystem:
    """Create an :class:`LTVSystem` from callables, constants or samples.

    Parameters
    ----------
    A, B : callable or array_like
        ``A(t)``, ``B(t)`` (vectorized over a 1-D array of times or not —
        non-vectorized callables are called once per time point), constant
        matrices, or arrays sampled on ``timepts`` of shape (N, n, n) and
        (N, n, m), interpolated by cubic splines
        (:func:`scipy.interpolate.make_interp_spline`).
    constraint : callable or array_like, optional
        ``C(t)`` of the state constraint ``C(t) s = 0``, in the same forms.
    timepts : array_like, optional
        Strictly increasing sample times for sampled matrices; it also sets
        ``t_span`` to ``(timepts[0], timepts[-1])``.
    t_span : (float, float), optional
        Interval of definition (default: from ``timepts``, else unbounded).
    states, inputs : str or list of str, optional
        Signal names.
    name : str, optional

    Returns
    -------
    LTVSystem

    Examples
    --------
    A rotating double integrator:

    >>> import numpy as np
    >>> sys = ltvsys(lambda t: np.array([[0.0, 1.0], [-np.sin(t), 0.0]]),
    ...              np.array([[0.0], [1.0]]), t_span=(0, 10))
    >>> sys.A(np.pi / 2)
    array([[ 0.,  1.],
           [-1.,  0.]])
    >>> sys.A([0.0, 1.0]).shape
    (2, 2, 2)
    """
    breakpoints = None
    if timepts is not None:
        timepts = time_grid(timepts, "timepts")
        if t_span is None:
            t_span = (timepts[0], timepts[-1])
        breakpoints = timepts
    Af, Ashape = _as_matrix_function(A, timepts, "A")
    Bf, Bshape = _as_matrix_function(B, timepts, "B")
    Cf, Cshape = (None, None) if constraint is None else \
        _as_matrix_function(constraint, timepts, "constraint")
    span_ = _span(t_span)
    t_probe = span_[0] if np.isfinite(span_[0]) else 0.0
    Ashape = _probe(Af, Ashape, "A", t_probe)
    Bshape = _probe(Bf, Bshape, "B", t_probe)
    n = Ashape[0]
    if Ashape != (n, n):
        raise ValueError(f"A must be square, got shape {Ashape}")
    if Bshape[0] != n:
        raise ValueError(f"B must have {n} rows to match A, got shape {Bshape}")
    k = 0
    if Cf is not None:
        Cshape = _probe(Cf, Cshape, "constraint", t_probe)
        if Cshape[1] != n:
            raise ValueError(f"constraint must have {n} columns to match A, got shape "
                             f"{Cshape}")
        k = Cshape[0]
    return LTVSystem(Af, Bf, Cf, span_, nstates=n, ninputs=Bshape[1], nconstraint=k,
                     states=states, inputs=inputs, name=name, breakpoints=breakpoints)
