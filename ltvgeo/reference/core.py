"""Reference trajectories ``(x_d(t), u_d(t))`` for tracking and linearization.

A :class:`Reference` is a state and an input as functions of time on a
span, with their time derivatives. Three kinds share one interface:

* plain callables of t (any plant): derivatives by Cauchy integrals
  (:mod:`ltvgeo.taylor.cauchy`), which need callables analytic in t;
* flat outputs with a flat map written on :class:`ltvgeo.taylor.Jet`
  (:meth:`Reference.from_flat_outputs`, the plants' ``reference``
  methods): exact Taylor arithmetic on the flat outputs' coefficients;
* piecewise polynomials: on-manifold splines through samples
  (:meth:`Reference.from_response`, :meth:`Reference.resample`) and the
  certified tables of :meth:`Reference.tabulate`, whose evaluation costs
  microseconds per time.

Numerical method: none of its own; see :mod:`ltvgeo.taylor` and
:mod:`ltvgeo.reference.fit`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import control
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import (
    boolean,
    function,
    integer,
    labels,
    real_array,
    span,
    text,
    times_in_span,
)
from ..taylor import Jet, TimeFunction, taylor_coefficients
from ..taylor.cauchy import check_order, estimate_radius
from ..taylor.evaluate import normalize_shape
from ..taylor.protocol import protocol, spline_smoothness

__all__ = ["Reference", "FlatSingularityError", "require_nonzero"]

_TABULATE_HINT = "tabulate the reference once (ref.tabulate()) and use the copy"


class FlatSingularityError(ValueError):
    """A flat map is singular at some time (zero tension, free fall, ...)."""


class Reference:
    """A reference trajectory: state ``x_d(t)`` and input ``u_d(t)`` on a span.

    Parameters
    ----------
    state : callable
        ``state(t)``: the reference state (flattened, as the plant's state).
        Vectorized callables (``t`` a 1-D array of N times, returning
        (N, n) or (n, N)) are evaluated in one call; others once per time
        (learned once; a :class:`~ltvgeo.taylor.SlowCallableWarning` says
        when that dominates the cost).
    input : callable
        ``input(t)``: the reference (feedforward) input.
    t_span : (float, float)
        Interval on which the reference is defined.
    taylor : callable, optional
        ``taylor(t, order) -> (xc, uc)`` returning Taylor coefficients of
        the state and input at the times ``t`` (1-D array), of shapes
        (N, order+1, n) and (N, order+1, m). Flat-output references supply
        this (exact Taylor arithmetic); without it the coefficients of the
        callables are computed by Cauchy integrals on complex circles
        (:mod:`ltvgeo.taylor`), which needs callables analytic in ``t``.
    name : str, optional
        Name shown in ``repr`` and used for :meth:`to_iosystem`.
    state_labels, input_labels : sequence of str, optional
        Names of the state and input entries (e.g. the plant's
        ``state_labels``); used by :meth:`to_iosystem`. Default ``x[i]``,
        ``u[i]``.
    breakpoints : array_like, optional
        Times where the reference is only piecewise smooth (spline knots,
        table nodes); tables of models built on it keep them as interval
        ends.
    smoothness : int, optional
        Highest derivative order of ``x_d``, ``u_d`` continuous across the
        breakpoints (None: smooth).

    Attributes
    ----------
    t_span : (float, float)
    nstates, ninputs : int
    state_labels, input_labels : list of str
    breakpoints : ndarray or None
    smoothness : int or None
    fit_residual : float or None
        For references built by :meth:`from_response` with a plant: the
        largest relative dynamics residual of the spline (checked between
        the samples); None otherwise.
    source : Reference or None
        For :meth:`tabulate` copies: the reference tabulated.
    table : PiecewisePolynomial or None
        For :meth:`tabulate` copies: the table of ``[x_d, u_d]``.

    Notes
    -----
    Available derivative orders (:meth:`taylor`, :meth:`derivatives`):

    * flat-output references: any order, exact Taylor arithmetic on the
      flat outputs' coefficients (analytic callables: Cauchy integrals;
      splines: exact, but orders ≥ the spline degree jump at its knots);
    * callables without a ``taylor`` hook: Cauchy integrals;
    * :meth:`from_response` / :meth:`resample`: exact derivatives of the
      on-manifold spline; orders < ``degree`` continuous;
    * :meth:`tabulate`: the table up to its certified order, the source
      reference above.

    Linearization needs order 1 (``ẋ_d`` for ``Ċ``); LTV controllability
    tests need a few more.

    Examples
    --------
    A rotation about e₃ at 1.5 rad/s for the 3D pendulum, with zero input:

    >>> def R_d(t):
    ...     c, s = np.cos(1.5 * t), np.sin(1.5 * t)
    ...     R = np.array([[c, -s, 0 * t], [s, c, 0 * t], [0 * t, 0 * t, 1 + 0 * t]])
    ...     return np.concatenate([R.reshape(9, -1), np.full((3, np.size(t)),
    ...                            [[0.0], [0.0], [1.5]])]).squeeze()
    >>> ref = Reference(R_d, lambda t: np.zeros(3), (0.0, 10.0))
    >>> ref.state(np.linspace(0, 1, 5)).shape
    (5, 12)
    """

    def __init__(
        self,
        state: Callable,
        input: Callable,
        t_span: tuple[float, float],
        *,
        taylor: Callable | None = None,
        name: str | None = None,
        state_labels: Sequence[str] | None = None,
        input_labels: Sequence[str] | None = None,
        breakpoints: ArrayLike | None = None,
        smoothness: int | None = None,
    ):
        function(state, "state", "state(t)")
        function(input, "input", "input(t)")
        function(taylor, "taylor", "taylor(t, order) -> (xc, uc)", allow_none=True)
        self.t_span = span(t_span)
        self.name = text(name, "name", allow_none=True)
        self._hook = taylor
        self._state = TimeFunction(state, name="state(t)", hint=_TABULATE_HINT)
        self._input = TimeFunction(input, name="input(t)", hint=_TABULATE_HINT)
        x0, u0 = self._probe(self.t_span[0])
        self.nstates, self.ninputs = x0.shape[0], u0.shape[0]
        self._state.shape, self._input.shape = (self.nstates,), (self.ninputs,)
        self.state_labels = labels(state_labels, "state_labels", self.nstates, "x",
                                   allow_prefix=False)
        self.input_labels = labels(input_labels, "input_labels", self.ninputs, "u",
                                   allow_prefix=False)
        self.breakpoints = None if breakpoints is None else np.unique(real_array(
            breakpoints, "breakpoints", ndim=1, what="times in t_span"))
        self.smoothness = integer(smoothness, "smoothness", allow_none=True)
        self.fit_residual: float | None = None
        self.source: Reference | None = None
        self.table = None

    def _probe(self, t0: float) -> tuple[NDArray, NDArray]:
        """Values at ``t0`` (hook) or zeros of the learned shapes (callables)."""
        if self._hook is not None:
            xc, uc = self._hook(np.array([t0]), 0)
            x0, u0 = np.asarray(xc)[0, 0], np.asarray(uc)[0, 0]
        else:
            x0 = np.zeros(self._state.learn_shape(t0))
            u0 = np.zeros(self._input.learn_shape(t0))
        if x0.ndim != 1 or u0.ndim != 1:
            raise ValueError(
                f"state(t) and input(t) must return 1-D arrays for scalar t, got "
                f"shapes {x0.shape} and {u0.shape}")
        return x0, u0

    # ------------------------------------------------------------------
    @classmethod
    def from_flat_outputs(
        cls,
        flat_map: Callable,
        outputs: list,
        orders: list[int],
        t_span: tuple[float, float],
        *,
        shapes: list | None = None,
        names: list[str] | None = None,
        name: str | None = None,
        chunk: int = 1024,
        state_labels: Sequence[str] | None = None,
        input_labels: Sequence[str] | None = None,
    ) -> Reference:
        """Reference from flat outputs and a flat map written on Jets.

        Each flat output ``outputs[i]`` (a plain analytic callable of t, or an
        object with known derivatives, see :mod:`ltvgeo.taylor`) is expanded
        into a truncated Taylor series (:class:`ltvgeo.taylor.Jet`) of order
        ``K + orders[i]`` at the requested times; ``flat_map(t, *jets)``
        returns the Jets of the state and the input, exact to order K. The
        time scale of each callable is measured once, here
        (:func:`ltvgeo.taylor.cauchy.estimate_radius`), so that later
        evaluations take one round of circles.

        Parameters
        ----------
        flat_map : callable
            ``flat_map(t, *jets) -> (x_jet, u_jet)``, value shapes (M, n) and
            (M, m) for M times ``t``.
        outputs : list
            The flat outputs.
        orders : list of int
            Derivative orders of each output that the state and input need.
        t_span : (float, float)
            Interval on which the reference is defined.
        shapes : list of tuple, optional
            Value shape of each flat output at one time (learned if omitted).
        names : list of str, optional
            Names of the flat outputs, for messages (default their
            ``__qualname__``).
        name : str, optional
            Name of the reference.
        chunk : int, optional
            Times evaluated per batch (bounds the memory of the complex
            circles).
        state_labels, input_labels : sequence of str, optional
            Names of the state and input entries.

        Returns
        -------
        Reference
        """
        if len(outputs) != len(orders):
            raise ValueError("outputs and orders must have the same length")
        t_span = span(t_span)
        shapes = [None] * len(outputs) if shapes is None else list(shapes)
        names = [None] * len(outputs) if names is None else list(names)
        outs, knots, smooth = [], [], None
        for y, k, sh, nm in zip(outputs, orders, shapes, names):
            k = integer(k, "orders[i]", lo=0)
            if protocol(y) is None and not callable(y):
                raise TypeError(
                    f"{nm or 'each flat output'} must be a callable of t or an "
                    f"object with known derivatives (e.g. a scipy spline), got "
                    f"{type(y).__name__} {y!r:.40}")
            if protocol(y) is not None and sh is not None:  # value shape, once
                got = np.shape(protocol(y)(np.array([t_span[0]]), 0))[2:]
                if got != normalize_shape(sh):
                    raise ValueError(f"{nm or 'a flat output'} must have values of "
                                     f"shape {normalize_shape(sh)}, got {got}")
            if protocol(y) is None and callable(y):
                y = TimeFunction(y, sh, name=nm, hint=_TABULATE_HINT)
                estimate_radius(y, t_span, k)
            pieces = spline_smoothness(y)
            if pieces is not None:  # a spline: C^(degree - 1 - k) through the map
                knots.append(pieces[0])
                smooth = min(pieces[1] - k, np.inf if smooth is None else smooth)
            outs.append(y)
        breaks = None
        if knots:
            breaks = np.unique(np.concatenate(knots))
            breaks = breaks[(breaks > t_span[0]) & (breaks < t_span[1])]

        def taylor(t, order):
            xs, us = [], []
            for i in range(0, len(t), chunk):
                tc = t[i: i + chunk]
                jets = [Jet.from_callable(y, tc, order + k, shape=sh)
                        for y, k, sh in zip(outs, orders, shapes)]
                xj, uj = flat_map(tc, *jets)
                xs.append(np.moveaxis(xj.truncate(order).coeffs, 0, 1))
                us.append(np.moveaxis(uj.truncate(order).coeffs, 0, 1))
            return np.concatenate(xs), np.concatenate(us)

        return cls(_unused, _unused, t_span, taylor=taylor, name=name,
                   state_labels=state_labels, input_labels=input_labels,
                   breakpoints=breaks,
                   smoothness=None if smooth is None else max(int(smooth), -1))

    @classmethod
    def from_response(cls, resp: Any, space: Any = None, **kwargs: Any) -> Reference:
        """Reference through sampled states and inputs, staying on the manifold.

        See :func:`ltvgeo.reference.fit.from_response` for the method and
        all keyword arguments (``plant``, ``degree``, ``velocities``,
        ``tol``, ``warn_residual``, ``name``).

        Parameters
        ----------
        resp : control.TimeResponseData or tuple (t, X, U)
            Samples.
        space : ProductSpace, optional
            Layout of the state.
        **kwargs
            As in :func:`ltvgeo.reference.fit.from_response`.

        Returns
        -------
        Reference

        Examples
        --------
        >>> import numpy as np
        >>> from ltvgeo import SphericalPendulum
        >>> sp = SphericalPendulum()
        >>> t = np.linspace(0.0, 1.0, 101)
        >>> q = np.stack([np.sin(t), 0 * t, -np.cos(t)], -1)
        >>> w = np.stack([0 * t, -1 + 0 * t, 0 * t], -1)    # q̇ = ω × q
        >>> U = np.stack([np.sin(t), 0 * t, 9.81 + 0 * t], -1)
        >>> ref = Reference.from_response((t, np.hstack([q, w]), U), plant=sp,
        ...                               warn_residual=None)
        >>> x = ref.state(0.505)
        >>> bool(abs(np.linalg.norm(x[:3]) - 1) < 1e-14)
        True
        """
        from .fit import from_response

        return from_response(resp, space, **kwargs)

    def resample(self, space: Any, *, dt: float = 0.01, degree: int = 7,
                 warn_residual: float | None = 1e-6) -> Reference:
        """A spline copy of this reference (samples every ``dt``).

        See :func:`ltvgeo.reference.fit.resample`. :meth:`tabulate` is the
        certified alternative.

        Parameters
        ----------
        space : ProductSpace or ManifoldSystem
            The state layout, or the plant (then the copy's
            :attr:`fit_residual` is computed).
        dt : float, optional
            Sample spacing.
        degree : int, optional
            Spline degree.
        warn_residual : float or None, optional
            As in :meth:`from_response`.

        Returns
        -------
        Reference
        """
        from .fit import resample

        return resample(self, space, dt=dt, degree=degree,
                        warn_residual=warn_residual)

    def tabulate(self, rtol: float = 1e-12, *, order: int = 1,
                 max_nodes: int = 20000) -> Reference:
        """A certified table of this reference, cheap to evaluate.

        Piecewise Hermite interpolation of degree 11 from the exact Taylor
        coefficients (orders 0–5) at adaptively chosen nodes
        (:func:`ltvgeo.taylor.table.fit_taylor`), refined until the
        relative error of ``x_d`` and ``u_d``, checked against the exact
        values at three points per interval, is below ``rtol/4``, and that
        of their derivatives up to ``order`` below ``max(rtol, 1e-10)/4``
        (derivative data from Cauchy integrals carry ~1e-13 errors, which
        interpolation on short intervals amplifies).
        The copy's :meth:`taylor` uses the table up to ``order`` and the
        source reference above it (exact coefficients for controllability
        tests). Spline references keep their knots as nodes.

        Parameters
        ----------
        rtol : float, optional
            Relative error bound per entry (relative to the entry's largest
            size over the span).
        order : int, optional
            Highest derivative order checked (default 1: ``ẋ_d``, what the
            linearization needs; at most 5).
        max_nodes : int, optional
            Node budget.

        Returns
        -------
        Reference
            With ``source`` (this reference) and ``table`` set.

        Examples
        --------
        >>> from ltvgeo import SphericalPendulum
        >>> T = lambda t: np.array([np.sin(t), np.cos(t), 10 + 0 * t])
        >>> ref = SphericalPendulum().reference(T, (0.0, 5.0))
        >>> tab = ref.tabulate()
        >>> t = np.linspace(0, 5, 7)
        >>> bool(np.abs(tab.state(t) - ref.state(t)).max() < 1e-11)
        True
        """
        from .fit import tabulate

        return tabulate(self, rtol=rtol, order=order, max_nodes=max_nodes)

    # ------------------------------------------------------------------
    def to_iosystem(
        self,
        name: str | None = None,
        *,
        xd_labels: str | Sequence[str] = "xd[{i}]",
        ud_labels: str | Sequence[str] = "ud[{i}]",
    ) -> control.NonlinearIOSystem:
        """The reference as a python-control signal generator.

        A :class:`control.NonlinearIOSystem` with no states and no inputs
        whose outputs are ``x_d(t)`` followed by ``u_d(t)``. The default
        output names ``xd[i]``, ``ud[i]`` are the input names of the
        controller made by :func:`control.create_statefbk_iosystem`, so
        :func:`control.interconnect` connects the two by name.

        Parameters
        ----------
        name : str, optional
            System name (default: the reference's name, if any).
        xd_labels, ud_labels : str or sequence of str, optional
            Output names: a format string with fields ``{i}`` (index) and
            ``{label}`` (the reference's ``state_labels``/``input_labels``,
            e.g. ``"{label}_d"`` gives ``R[0,0]_d``), or a list of names.
            These keywords mean the same as in
            :func:`control.create_statefbk_iosystem`; pass the same values
            to both when not using the defaults.

        Returns
        -------
        control.NonlinearIOSystem

        Notes
        -----
        The output function is called at every time the simulator asks for
        (one scalar-time evaluation each); a :meth:`tabulate` copy is the
        cheap choice for long simulations. Times outside ``t_span`` raise
        ``ValueError``, so simulate within the reference's span.

        Examples
        --------
        >>> import control
        >>> ref = Reference(lambda t: np.array([np.cos(t), -np.sin(t)]),
        ...                 lambda t: np.array([0 * t]), (0.0, 5.0))
        >>> gen = ref.to_iosystem("gen")
        >>> gen.output_labels
        ['xd[0]', 'xd[1]', 'ud[0]']
        >>> resp = control.input_output_response(gen, np.linspace(0, 1, 3))
        >>> resp.outputs.shape
        (3, 3)
        """
        outputs = (_format_labels(xd_labels, self.state_labels, "xd_labels")
                   + _format_labels(ud_labels, self.input_labels, "ud_labels"))
        if len(set(outputs)) != len(outputs):
            raise ValueError("xd_labels and ud_labels must give distinct names")

        def outfcn(t, x, u, params):
            return np.concatenate(self.sample(t))

        return control.nlsys(None, outfcn, inputs=0, outputs=outputs,
                             name=text(name, "name", allow_none=True)
                             if name is not None else self.name)

    # ------------------------------------------------------------------
    def _times(self, t) -> NDArray:
        t0, t1 = self.t_span
        if isinstance(t, (float, np.floating)) and t0 <= t <= t1:  # fast paths
            return np.asarray(t, dtype=float)
        if isinstance(t, np.ndarray) and t.dtype.kind == "f" and t.ndim == 1 and \
                t.size and t0 <= t.min() and t.max() <= t1:  # NaN fails here
            return t
        return times_in_span(t, self.t_span, "the reference's t_span", clip=True)

    def _values(self, tt: NDArray, which: int | None) -> Any:
        if self.table is not None and self.source is not None:  # a tabulate() copy
            v = self.table(tt)
            out = (v[..., :self.nstates], v[..., self.nstates:])
            return out if which is None else out[which]
        if self._hook is not None:
            xc, uc = self._hook(tt, 0)
            out = (np.asarray(xc)[:, 0], np.asarray(uc)[:, 0])
            return out if which is None else out[which]
        fns = (self._state, self._input)
        if which is None:
            return (_finite_values(fns[0](tt), "state(t)", tt),
                    _finite_values(fns[1](tt), "input(t)", tt))
        return _finite_values(fns[which](tt), ("state(t)", "input(t)")[which], tt)

    def _at(self, t: ArrayLike, which: int | None) -> Any:
        tt = self._times(t)
        if tt.ndim == 0 and self.table is not None and self.source is not None:
            return self._values(float(tt), which)  # one time of a table
        out = self._values(np.atleast_1d(tt), which)
        if tt.ndim == 0:
            return out[0] if which is not None else (out[0][0], out[1][0])
        return out

    def state(self, t: ArrayLike) -> NDArray:
        """Reference state ``x_d(t)``.

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Times within ``t_span``.

        Returns
        -------
        ndarray, shape (n,) for a scalar ``t``, (N, n) for N times

        Raises
        ------
        ValueError
            If a time lies outside ``t_span`` or is not finite.
        """
        return self._at(t, 0)

    def input(self, t: ArrayLike) -> NDArray:
        """Reference (feedforward) input ``u_d(t)``.

        Parameters
        ----------
        t : float or array_like, shape (N,)
            As for :meth:`state`.

        Returns
        -------
        ndarray, shape (m,) or (N, m)
            One row per time.
        """
        return self._at(t, 1)

    def sample(self, t: ArrayLike) -> tuple[NDArray, NDArray]:
        """State and input together, ``(x_d(t), u_d(t))``, from one evaluation.

        Flat-output references compute both from the same expansion, so this
        costs as much as one of :meth:`state`, :meth:`input`.

        Parameters
        ----------
        t : float or array_like, shape (N,)
            A time or times in ``t_span``.

        Returns
        -------
        x_d : ndarray, shape (n,) or (N, n)
        u_d : ndarray, shape (m,) or (N, m)
        """
        return self._at(t, None)

    def taylor(self, t: ArrayLike, order: int) -> tuple[NDArray, NDArray]:
        """Taylor coefficients of the state and input at ``t``.

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Real times in the span.
        order : int
            Highest order; coefficient k is the k-th derivative over k!.

        Returns
        -------
        xc : ndarray, shape (order+1, n) or (N, order+1, n)
        uc : ndarray, shape (order+1, m) or (N, order+1, m)
        """
        order = check_order(order)
        tt = self._times(t)
        scalar = tt.ndim == 0
        tt = np.atleast_1d(tt)
        if self._hook is not None:
            xc, uc = self._hook(tt, order)
        else:
            xc = taylor_coefficients(self._state, tt, order)
            uc = taylor_coefficients(self._input, tt, order)
        xc, uc = np.asarray(xc), np.asarray(uc)
        return (xc[0], uc[0]) if scalar else (xc, uc)

    def derivatives(self, t: ArrayLike, order: int) -> tuple[NDArray, NDArray]:
        """Time derivatives ``d^k x_d/dt^k`` and ``d^k u_d/dt^k``, k = 0..order.

        Parameters
        ----------
        t : float or array_like, shape (N,)
            As for :meth:`taylor`.
        order : int
            Highest derivative order (see the class Notes for what is
            available).

        Returns
        -------
        xd : ndarray, shape (order+1, n) or (N, order+1, n)
        ud : ndarray, shape (order+1, m) or (N, order+1, m)
            As :meth:`taylor`, coefficients times k!.
        """
        xc, uc = self.taylor(t, order)
        fact = np.cumprod(np.r_[1.0, np.arange(1, order + 1)])
        return xc * fact[:, None], uc * fact[:, None]

    def rate(self, t: ArrayLike) -> NDArray:
        """State derivative ``ẋ_d(t)`` taken from the reference itself.

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Where (in the span).

        Returns
        -------
        ndarray, shape (n,) or (N, n)
        """
        xd, _ = self.derivatives(t, 1)
        return xd[..., 1, :]

    def residual(self, plant, t: ArrayLike, *, relative: bool = False) -> NDArray:
        """Dynamics residual ``‖ẋ_d - f(t, x_d, u_d)‖`` of the reference.

        ``ẋ_d`` comes from the reference's own derivatives, ``f`` from the
        plant (kinematics and accelerations). A dynamically feasible
        reference has a residual at round-off level.

        Parameters
        ----------
        plant : ManifoldSystem
            The plant whose dynamics the reference should satisfy.
        t : float or array_like, shape (N,)
            Times within ``t_span``.
        relative : bool, optional
            Divide by ``max(1, ‖ẋ_d‖, ‖f‖)`` (the size of the terms).

        Returns
        -------
        float or ndarray, shape (N,)
        """
        check_plant(self, plant)
        relative = boolean(relative, "relative")
        tt = self._times(t)
        xc, uc = self.taylor(tt, 1)
        xdot = xc[..., 1, :]
        f = plant.vector_field(tt, xc[..., 0, :], uc[..., 0, :])
        res = np.linalg.norm(xdot - f, axis=-1)
        if relative:
            scale = np.maximum.reduce([np.ones_like(res),
                                       np.linalg.norm(xdot, axis=-1),
                                       np.linalg.norm(f, axis=-1)])
            res = res / scale
        return res

    def __repr__(self) -> str:
        t0, t1 = self.t_span
        nm = f" {self.name!r}" if self.name else ""
        tab = " (table)" if self.table is not None else ""
        return (f"<Reference{nm}{tab}: {self.nstates} states, {self.ninputs} inputs, "
                f"t in [{t0:g}, {t1:g}]>")


def _finite_values(v: NDArray, what: str, tt: NDArray) -> NDArray:
    """Values of a user callable, refused where they are NaN or infinite."""
    if not np.isfinite(v).all():
        i = int(np.argwhere(~np.isfinite(v))[0][0])
        raise ValueError(f"the reference's {what} must be finite, got "
                         f"{np.asarray(v)[i]} at t = {float(tt[i]):g}")
    return v


def _unused(t):  # the value callables of hook-based references
    raise AssertionError("not called: the values come from the taylor hook")


def check_plant(ref: Reference, plant: Any) -> None:
    """Raise if ``ref`` does not fit ``plant`` (sizes, and labels when named).

    Parameters
    ----------
    ref : Reference
    plant : ManifoldSystem

    Raises
    ------
    TypeError
        If ``plant`` is not a plant.
    ValueError
        If sizes or (non-default) state labels differ; the message names both.
    """
    n, m = getattr(plant, "nstates", None), getattr(plant, "ninputs", None)
    if n is None or not hasattr(plant, "vector_field"):
        raise TypeError(f"plant must be a ManifoldSystem, got {type(plant).__name__}")
    name = getattr(plant, "name", None)
    rname = f" {ref.name!r}" if ref.name else ""
    if (n, m) != (ref.nstates, ref.ninputs):
        raise ValueError(
            f"the reference{rname} has {ref.nstates} states and {ref.ninputs} inputs, "
            f"but plant {name!r} has {n} states and {m} inputs: they do not match")
    default = [f"x[{i}]" for i in range(ref.nstates)]
    if ref.state_labels != default and list(plant.state_labels) != ref.state_labels:
        raise ValueError(
            f"the reference{rname} was made for states {ref.state_labels[:4]}..., "
            f"but plant {name!r} has states {list(plant.state_labels)[:4]}...")


def require_nonzero(value: NDArray, t: NDArray, what: str, *, tol: float = 1e-9
                    ) -> None:
    """Raise :class:`FlatSingularityError` where ``value`` (per time) ≈ 0.

    Parameters
    ----------
    value : ndarray, shape (M,)
        A non-negative size per time (e.g. a norm) that must stay positive.
    t : ndarray, shape (M,)
        The times.
    what : str
        What vanishes, for the message (e.g. "cable tension ‖T_d‖").
    tol : float, optional
    """
    bad = ~(np.real(value) > tol)
    if np.any(bad):
        i = int(np.argmax(bad))
        raise FlatSingularityError(
            f"flat map singular at t = {float(t[i]):.6g}: {what} = "
            f"{float(np.real(value[i])):.3g} (must stay > {tol:g})"
        )


def _format_labels(spec, names: list[str], what: str) -> list[str]:
    if isinstance(spec, str):
        try:
            return [spec.format(i=i, label=lab) for i, lab in enumerate(names)]
        except (KeyError, IndexError) as exc:
            raise ValueError(
                f"{what} must be a format string with fields {{i}} and/or "
                f"{{label}}, got {spec!r}"
            ) from exc
    return labels(spec, what, len(names), "", allow_prefix=False)
