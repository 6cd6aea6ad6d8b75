"""Reference trajectories ``(x_d(t), u_d(t))`` for tracking and linearization."""

from __future__ import annotations

import re
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import control
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._timefn import TimeFunction, check_times
from .spaces import ProductSpace

__all__ = ["Reference", "FlatSingularityError"]


class FlatSingularityError(ValueError):
    """A flat map is singular at some time (zero tension, free fall, ...)."""



class Reference:
    """A reference trajectory: state ``x_d(t)`` and input ``u_d(t)`` on a span.

    Parameters
    ----------
    state : callable
        ``state(t)``: the reference state (flattened, as the plant's state).
        Vectorized callables (``t`` a 1-D array of N times, returning
        (N, n) or (n, N)) are evaluated in one call; others once per time.
    input : callable
        ``input(t)``: the reference (feedforward) input.
    t_span : (float, float)
        Interval on which the reference is defined.
    taylor : callable, optional
        ``taylor(t, order) -> (xc, uc)`` returning Taylor coefficients of
        the state and input at the times ``t`` (1-D array), of shapes
        (N, order+1, n) and (N, order+1, m). Flat-output references supply
        this (exact Taylor arithmetic); without it the coefficients of the
        callables are computed by Cauchy integrals on a complex circle
        (:mod:`ltvgeo.taylor`), which needs callables analytic in ``t``.
    name : str, optional
        Name shown in ``repr`` and used for :meth:`to_iosystem`.
    state_labels, input_labels : sequence of str, optional
        Names of the state and input entries (e.g. the plant's
        ``state_labels``); used by :meth:`to_iosystem`. Default ``x[i]``,
        ``u[i]``.

    Attributes
    ----------
    fit_residual : float or None
        For references built by :meth:`from_response` with a plant: the
        largest relative dynamics residual of the spline (checked between
        the samples); None otherwise.

    Notes
    -----
    Available derivative orders (:meth:`taylor`, :meth:`derivatives`):

    * flat-output references (:meth:`from_flat_outputs` and the plants'
      ``reference`` methods): any order, exact Taylor arithmetic on the
      flat outputs' coefficients (analytic callables: Cauchy integrals,
      whose measured accuracy per order is tabulated in
      :mod:`ltvgeo.taylor`; splines: exact, but orders ≥ the spline degree
      are discontinuous at its knots);
    * callables without a ``taylor`` hook: Cauchy integrals, as above;
    * :meth:`from_response` / :meth:`resample`: exact derivatives of the
      on-manifold spline; orders < ``degree`` continuous.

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
    ):
        if not callable(state):
            raise TypeError("state must be a callable of t")
        if not callable(input):
            raise TypeError("input must be a callable of t")
        try:
            t0, t1 = (float(v) for v in t_span)
        except (TypeError, ValueError):
            raise TypeError(
                f"t_span must be a pair of floats, got {t_span!r}"
            ) from None
        if not (np.isfinite(t0) and np.isfinite(t1) and t1 > t0):
            raise ValueError(f"t_span must be finite with t0 < t1, got {t_span!r}")
        self.t_span = (t0, t1)
        self.name = name
        x0 = np.asarray(state(t0))
        u0 = np.asarray(input(t0))
        if x0.ndim != 1 or u0.ndim != 1:
            raise ValueError(
                f"state(t) and input(t) must return 1-D arrays for scalar t, got "
                f"shapes {x0.shape} and {u0.shape}"
            )
        self.nstates, self.ninputs = x0.shape[0], u0.shape[0]
        self._state = TimeFunction(state, (self.nstates,), "state")
        self._input = TimeFunction(input, (self.ninputs,), "input")
        self._taylor = taylor
        self.state_labels = _labels(state_labels, self.nstates, "x", "state_labels")
        self.input_labels = _labels(input_labels, self.ninputs, "u", "input_labels")
        self.fit_residual: float | None = None

    @classmethod
    def from_flat_outputs(
        cls,
        flat_map: Callable,
        outputs: list,
        orders: list[int],
        t_span: tuple[float, float],
        *,
        shapes: list | None = None,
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
        returns the Jets of the state and the input, exact to order K.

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
        from .taylor import Jet

        if len(outputs) != len(orders):
            raise ValueError("outputs and orders must have the same length")
        shapes = [None] * len(outputs) if shapes is None else list(shapes)

        last: dict = {}

        def taylor(t, order):
            t = np.atleast_1d(np.asarray(t, dtype=float))
            # state(t) and input(t) at the same times share one expansion
            key = (t.tobytes(), order)
            if key in last:
                return last[key]
            xs, us = [], []
            for i in range(0, len(t), chunk):
                tc = t[i : i + chunk]
                jets = [Jet.from_callable(y, tc, order + k, shape=sh)
                        for y, k, sh in zip(outputs, orders, shapes)]
                xj, uj = flat_map(tc, *jets)
                xs.append(np.moveaxis(xj.truncate(order).coeffs, 0, 1))
                us.append(np.moveaxis(uj.truncate(order).coeffs, 0, 1))
            last.clear()
            last[key] = (np.concatenate(xs), np.concatenate(us))
            return last[key]

        state, inp = _value_functions(taylor)
        return cls(state, inp, t_span, taylor=taylor, name=name,
                   state_labels=state_labels, input_labels=input_labels)

    @classmethod
    def from_response(
        cls,
        resp: Any,
        space: ProductSpace | None = None,
        *,
        plant: Any = None,
        degree: int = 7,
        velocities: str = "data",
        tol: float = 1e-6,
        warn_residual: float | None = 1e-6,
        name: str | None = None,
    ) -> Reference:
        """Reference through sampled states and inputs, staying on the manifold.

        Each component of the state is interpolated by a spline of degree
        ``degree`` (:func:`scipy.interpolate.make_interp_spline`, not-a-knot
        ends) in a way that keeps the interpolant on its manifold for all t:

        * ℝⁿ: position and velocity entries are splined directly.
        * S²: ``q`` is splined in ℝ³ and re-projected, ``q = p/‖p‖``.
        * SO(3): the attitude is converted to unit quaternions made
          sign-continuous, the quaternion ``p`` is splined in ℝ⁴ and mapped
          back by the rational map ``R(p) = R(p/‖p‖)`` (exactly orthogonal for
          every ``p ≠ 0``). This interpolates on the group (through the
          double cover S³), with no chart singularity (unlike rotation
          vectors at angle π) and no entry-wise interpolation of ``R``.
        * inputs: splined entry-wise (they must be smooth in time).

        Velocities (``velocities="data"``, the default) are the splined
        sampled velocities, projected on the tangent space (``ω ← ω - (ω·q)q``
        for S²); they keep the data's accuracy at every order, and the
        kinematics ``q̇ = ω × q``, ``Ṙ = RΩ̂`` hold to interpolation error.
        ``velocities="kinematic"`` instead takes them from the configuration
        interpolant (``v = ẋ``, ``ω = q × q̇``, ``Ω = (RᵀṘ)^∨``): kinematics
        exact, one order of accuracy less, and the sampled velocities unused.

        Taylor coefficients (:meth:`taylor`) are exact: spline derivatives
        composed with the maps above in truncated Taylor arithmetic
        (:class:`ltvgeo.taylor.Jet`). Orders ``< degree`` are continuous
        (the spline is C^(degree-1)); order ``degree`` is piecewise constant
        and jumps at the knots, higher orders are 0 (one order less of each
        with ``velocities="kinematic"``).

        Parameters
        ----------
        resp : control.TimeResponseData or tuple (t, X, U)
            A single-trace response with states (``resp.time``,
            ``resp.x``, ``resp.u``), or arrays: times ``t`` (N,), strictly
            increasing; states ``X`` (N, n) or (n, N); inputs ``U`` (N, m),
            (m, N) or (N,) for one input.
        space : ProductSpace, optional
            Layout of the state. Defaults to ``plant.space``; without either,
            it is inferred from the state labels of a ``TimeResponseData``
            when they follow ltvgeo's naming (``R[0,0]`` … ``R[2,2]``
            followed by a 3-vector velocity is SO(3); ``name[0..d-1]``
            followed by a velocity of the same length is S² if ``d = 3`` and
            the samples are unit vectors with orthogonal velocity, else ℝᵈ).
        plant : ManifoldSystem, optional
            If given, its space and labels are used and the fit's dynamics
            residual is computed (:attr:`fit_residual`).
        degree : int, optional
            Spline degree (default 7; at least 3, ≥ 5 recommended so that
            the residual check and the derivatives used by linearization and
            controllability tests are smooth).
        velocities : {"data", "kinematic"}, optional
            Where the velocities come from (see above).
        tol : float, optional
            Tolerance of the manifold check of the samples (they are then
            projected on the manifold before fitting).
        warn_residual : float or None, optional
            Warn (``UserWarning``) if the relative fit residual exceeds this.
        name : str, optional
            Name of the reference.

        Returns
        -------
        Reference
            With ``fit_residual`` set when ``plant`` is given.

        Raises
        ------
        TypeError
            If neither ``space`` nor ``plant`` is given, or ``resp`` is not
            understood.
        ValueError
            On bad shapes, times that are not strictly increasing, too few
            samples for the degree, samples off the manifold, or attitude
            samples more than 90° apart.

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
        if plant is not None and space is None:
            space = getattr(plant, "space", None)
        if space is None:
            space = _space_from_response(resp, tol)
        if space is None:
            raise TypeError(
                "from_response needs space= (a ProductSpace) or plant= (a "
                "ManifoldSystem) to know the state layout (it can only be "
                "inferred from a TimeResponseData with ltvgeo's state labels)"
            )
        if not isinstance(space, ProductSpace):
            raise TypeError(f"space must be a ProductSpace, got {type(space).__name__}")
        if velocities not in ("data", "kinematic"):
            raise ValueError(
                f"velocities must be 'data' or 'kinematic', got {velocities!r}"
            )
        if isinstance(degree, bool) or not isinstance(degree, (int, np.integer)) \
                or degree < 3:
            raise ValueError(f"degree must be an integer >= 3, got {degree!r}")
        ninputs = getattr(plant, "ninputs", None)
        t, X, U, xlab, ulab = _response_arrays(resp, space.nstates, ninputs)
        if plant is not None:
            if getattr(plant, "nstates", space.nstates) != space.nstates:
                raise ValueError(
                    f"plant has {plant.nstates} states but space has {space.nstates}"
                )
            xlab = xlab or list(plant.state_labels)
            ulab = ulab or list(plant.input_labels)
        xlab = xlab or space.state_labels
        if len(t) < degree + 1:
            raise ValueError(
                f"a degree-{degree} spline needs at least {degree + 1} samples, got "
                f"{len(t)}"
            )
        try:
            X = space.project(space.validate(X, "resp states", tol=tol))
        except ValueError as exc:
            raise ValueError(
                f"{exc}; the samples are projected on the manifold before "
                "fitting: pass a larger tol= to accept them (or simulate with "
                "tighter tolerances)"
            ) from None
        fit = _SplineFit(t, X, U, space, int(degree), velocities)
        state, inp = _value_functions(fit.taylor)
        ref = cls(state, inp, (t[0], t[-1]), taylor=fit.taylor, name=name,
                  state_labels=xlab, input_labels=ulab)
        if plant is not None:
            tm = 0.5 * (t[1:] + t[:-1])  # between samples: the largest errors
            tm = tm[:: max(1, len(tm) // 2000)]
            ref.fit_residual = float(ref.residual(plant, tm, relative=True).max())
            if warn_residual is not None and ref.fit_residual > warn_residual:
                warnings.warn(
                    f"the spline through the samples has a relative dynamics "
                    f"residual of {ref.fit_residual:.3g} (> {warn_residual:g}); "
                    "sample more densely, raise the degree, or check that the "
                    "data satisfy the plant's dynamics",
                    UserWarning, stacklevel=2,
                )
        return ref

    def resample(
        self,
        space: Any,
        *,
        dt: float = 0.01,
        degree: int = 7,
        warn_residual: float | None = 1e-6,
    ) -> Reference:
        """A spline copy of this reference, much cheaper to evaluate.

        Samples ``x_d``, ``u_d`` every ``dt`` over ``t_span`` and passes them
        to :meth:`from_response` (on-manifold splines). Flat-output
        references evaluate their flat outputs on complex circles for every
        time; the copy costs a spline evaluation instead (measured ~50×
        faster per 1000 times, see ``benchmarks/bench_reference.py``) at an
        interpolation error of ~1e-10 for ``dt = 0.01``, degree 7 on the
        paper's references.

        Parameters
        ----------
        space : ProductSpace or ManifoldSystem
            The state layout, or the plant (then the copy's
            :attr:`fit_residual` is computed).
        dt : float, optional
            Sample spacing (default 0.01; the last sample is at ``t_span[1]``).
        degree : int, optional
            Spline degree (default 7).
        warn_residual : float or None, optional
            As in :meth:`from_response`.

        Returns
        -------
        Reference
        """
        t0, t1 = self.t_span
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive float, got {dt!r}")
        n = max(int(np.ceil((t1 - t0) / dt - 1e-9)), degree)
        t = np.linspace(t0, t1, n + 1)
        data = (t, self.state(t), self.input(t))
        kw = dict(degree=degree, warn_residual=warn_residual, name=self.name)
        if isinstance(space, ProductSpace):
            ref = Reference.from_response(data, space, **kw)
        else:
            ref = Reference.from_response(data, plant=space, **kw)
        ref.state_labels, ref.input_labels = self.state_labels, self.input_labels
        return ref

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
        (one scalar-time evaluation each: ~1–4 ms for a flat-output
        reference, ~0.1 ms after :meth:`resample`, which is the better
        choice for long simulations); times outside ``t_span`` raise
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
            return np.concatenate([self.state(t), self.input(t)])

        return control.nlsys(None, outfcn, inputs=0, outputs=outputs,
                             name=name if name is not None else self.name)

    # ------------------------------------------------------------------
    def _times(self, t) -> NDArray:
        t = np.asarray(t, dtype=float)
        if t.ndim > 1:
            raise ValueError(f"t must be a scalar or a 1-D array, got shape {t.shape}")
        return check_times(t, self.t_span, "the reference's t_span", clip=True)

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
        return self._state(self._times(t))

    def input(self, t: ArrayLike) -> NDArray:
        """Reference (feedforward) input ``u_d(t)``.

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Times within ``t_span``.

        Returns
        -------
        ndarray, shape (m,) for a scalar ``t``, (N, m) for N times
        """
        return self._input(self._times(t))

    def taylor(self, t: ArrayLike, order: int) -> tuple[NDArray, NDArray]:
        """Taylor coefficients of the state and input at ``t``.

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Times within ``t_span``.
        order : int
            Highest order; coefficient k is the k-th derivative over k!.

        Returns
        -------
        xc : ndarray, shape (order+1, n) or (N, order+1, n)
        uc : ndarray, shape (order+1, m) or (N, order+1, m)
        """
        if isinstance(order, bool) or not isinstance(order, (int, np.integer)) \
                or order < 0:
            raise ValueError(f"order must be a non-negative integer, got {order!r}")
        tt = self._times(t)
        scalar = tt.ndim == 0
        tt = np.atleast_1d(tt)
        if self._taylor is not None:
            xc, uc = self._taylor(tt, int(order))
        else:
            from .taylor import taylor_coefficients

            xc = taylor_coefficients(self._state.fun, tt, int(order),
                                     shape=(self.nstates,))
            uc = taylor_coefficients(self._input.fun, tt, int(order),
                                     shape=(self.ninputs,))
        xc, uc = np.asarray(xc), np.asarray(uc)
        return (xc[0], uc[0]) if scalar else (xc, uc)

    def derivatives(self, t: ArrayLike, order: int) -> tuple[NDArray, NDArray]:
        """Time derivatives ``d^k x_d/dt^k`` and ``d^k u_d/dt^k``, k = 0..order.

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Times within ``t_span``.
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
            Times within ``t_span``.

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
        if getattr(plant, "nstates", None) != self.nstates or \
                getattr(plant, "ninputs", None) != self.ninputs:
            raise ValueError(
                f"plant must have {self.nstates} states and {self.ninputs} inputs "
                f"to match the reference, got {getattr(plant, 'nstates', None)} and "
                f"{getattr(plant, 'ninputs', None)}"
            )
        tt = self._times(t)
        xdot = self.rate(tt)
        f = plant.vector_field(tt, self.state(tt), self.input(tt))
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
        return (f"<Reference{nm}: {self.nstates} states, {self.ninputs} inputs, "
                f"t in [{t0:g}, {t1:g}]>")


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


# ----------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------


def _labels(labels, n: int, prefix: str, what: str) -> list[str]:
    if labels is None:
        return [f"{prefix}[{i}]" for i in range(n)]
    if isinstance(labels, str) or not all(isinstance(lab, str) for lab in labels):
        raise TypeError(f"{what} must be a sequence of str")
    labels = list(labels)
    if len(labels) != n:
        raise ValueError(f"{what} must have {n} names, got {len(labels)}")
    return labels


def _format_labels(spec, labels: list[str], what: str) -> list[str]:
    if isinstance(spec, str):
        try:
            return [spec.format(i=i, label=lab) for i, lab in enumerate(labels)]
        except (KeyError, IndexError) as exc:
            raise ValueError(
                f"{what} must be a format string with fields {{i}} and/or "
                f"{{label}}, got {spec!r}"
            ) from exc
    return _labels(spec, len(labels), "", what)


def _value_functions(taylor: Callable) -> tuple[Callable, Callable]:
    """``state(t)``, ``input(t)`` from a ``taylor(t, order)`` hook (order 0)."""

    def state(t):
        x = taylor(np.atleast_1d(np.asarray(t, dtype=float)), 0)[0][:, 0]
        return x[0] if np.ndim(t) == 0 else x

    def inp(t):
        u = taylor(np.atleast_1d(np.asarray(t, dtype=float)), 0)[1][:, 0]
        return u[0] if np.ndim(t) == 0 else u

    return state, inp


def _orient(a: NDArray, N: int, n: int | None, what: str) -> NDArray:
    """Return a sampled signal as (N, n), accepting (N, n), (n, N), (N,)."""
    a = np.asarray(a, dtype=float)
    if a.ndim == 1 and a.shape[0] == N and n in (None, 1):
        return a[:, None]
    if a.ndim == 2:
        if a.shape[0] == N and (n is None or a.shape[1] == n):
            return a
        if a.shape[1] == N and (n is None or a.shape[0] == n):
            return a.T
    want = f"({N}, {n if n is not None else 'm'})"
    raise ValueError(f"{what} must have shape {want} (or transposed), got {a.shape}")


def _response_arrays(resp, nstates: int, ninputs: int | None):
    xlab = ulab = None
    if isinstance(resp, (tuple, list)):
        if len(resp) != 3:
            raise TypeError("resp must be a TimeResponseData or a tuple (t, X, U)")
        t, X, U = resp
    elif hasattr(resp, "time") and hasattr(resp, "x") and hasattr(resp, "u"):
        t, X, U = resp.time, resp.x, resp.u
        if X is None or np.size(X) == 0:
            raise ValueError("resp has no states (simulate with return_x=True)")
        if np.ndim(X) != 2:
            raise ValueError(
                f"resp must be a single trace, got states of shape {np.shape(X)}"
            )
        xlab = list(getattr(resp, "state_labels", None) or []) or None
        ulab = list(getattr(resp, "input_labels", None) or []) or None
    else:
        raise TypeError(
            "resp must be a control.TimeResponseData or a tuple (t, X, U), got "
            f"{type(resp).__name__}"
        )
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or not np.all(np.isfinite(t)):
        raise ValueError("the sample times must be a finite 1-D array")
    if np.any(np.diff(t) <= 0):
        raise ValueError("the sample times must be strictly increasing")
    N = len(t)
    X = _orient(X, N, nstates, "the sampled states")
    if U is None:
        U = np.zeros((N, 0))
    U = _orient(U, N, ninputs, "the sampled inputs")
    if not np.all(np.isfinite(X)) or not np.all(np.isfinite(U)):
        raise ValueError("the sampled states and inputs must be finite")
    if xlab is not None and len(xlab) != X.shape[1]:
        xlab = None
    if ulab is not None and len(ulab) != U.shape[1]:
        ulab = None
    return t, X, U, xlab, ulab


_VEC = re.compile(r"^(.+)\[(\d+)\]$")
_MAT = re.compile(r"^(.+)\[(\d+),(\d+)\]$")


def _vector_name(labels: list[str], d: int) -> str | None:
    m = _VEC.match(labels[0]) if len(labels) == d and d > 0 else None
    if m is None or labels != [f"{m.group(1)}[{k}]" for k in range(d)]:
        return None
    return m.group(1)


def _space_from_response(resp, tol: float) -> ProductSpace | None:
    """Infer the layout from the state labels of a TimeResponseData, or None."""
    from .geometry import is_unit
    from .spaces import S2, SO3, Euclidean

    labels = list(getattr(resp, "state_labels", None) or [])
    X = getattr(resp, "x", None)
    if not labels or X is None or np.ndim(X) != 2 or np.shape(X)[0] != len(labels):
        return None
    X = np.asarray(X, dtype=float).T
    comps, i, n = [], 0, len(labels)
    while i < n:
        m = _MAT.match(labels[i])
        if m is not None:
            name = m.group(1)
            vel = _vector_name(labels[i + 9 : i + 12], 3)
            if vel is None or labels[i : i + 9] != [
                    f"{name}[{a},{b}]" for a in range(3) for b in range(3)]:
                return None
            comps.append(SO3(name, velocity=vel))
            i += 12
            continue
        m = _VEC.match(labels[i])
        if m is None:
            return None
        name, d = m.group(1), 0
        while i + d < n and labels[i + d] == f"{name}[{d}]":
            d += 1
        vel = _vector_name(labels[i + d : i + 2 * d], d)
        if vel is None:
            return None
        q, w = X[:, i : i + 3], X[:, i + 3 : i + 6]
        if d == 3 and np.all(is_unit(q, tol=tol)) and \
                np.abs(np.sum(q * w, axis=-1)).max() <= tol * max(1, np.abs(w).max()):
            comps.append(S2(name, velocity=vel))
        else:
            comps.append(Euclidean(name, dim=d, velocity=vel))
        i += 2 * d
    try:
        return ProductSpace(comps)
    except (TypeError, ValueError):
        return None


def _quaternions(R: NDArray) -> NDArray:
    """Sign-continuous unit quaternions (x, y, z, w) of rotations (N, 3, 3)."""
    from scipy.spatial.transform import Rotation

    p = Rotation.from_matrix(R).as_quat()
    d = np.sum(p[1:] * p[:-1], axis=-1)
    p *= np.cumprod(np.r_[1.0, np.where(d < 0, -1.0, 1.0)])[:, None]
    # |p_k · p_k-1| = cos(θ/2) for a rotation θ between neighbouring samples
    bad = np.abs(d) < np.cos(np.pi / 4)
    if np.any(bad):
        k = int(np.argmax(bad))
        raise ValueError(
            f"attitude samples {k} and {k + 1} are "
            f"{np.degrees(2 * np.arccos(min(1.0, abs(d[k])))):.0f}° apart (more "
            "than 90°): sample the attitude more densely"
        )
    return p


def _quaternion_matrix(p):
    """Flattened rotation ``R(p/‖p‖)`` of quaternions (x, y, z, w), rational in p.

    Works on arrays and on Jets (value shape (M, 4) -> (M, 9)).
    """
    x, y, z, w = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    xx, yy, zz, ww = x * x, y * y, z * z, w * w
    xy, xz, yz, wx, wy, wz = x * y, x * z, y * z, w * x, w * y, w * z
    n2 = xx + yy + zz + ww
    from .taylor import stack

    R = stack([ww + xx - yy - zz, 2 * (xy - wz), 2 * (xz + wy),
               2 * (xy + wz), ww - xx + yy - zz, 2 * (yz - wx),
               2 * (xz - wy), 2 * (yz + wx), ww - xx - yy + zz], axis=-1)
    return R / n2[..., None]


def _identity(a):
    return a


def _vee_skew(S):
    """``vee`` of the skew part of a (Jet of) 3x3 matrices."""
    from .taylor import stack

    return stack([S[..., 2, 1] - S[..., 1, 2], S[..., 0, 2] - S[..., 2, 0],
                  S[..., 1, 0] - S[..., 0, 1]], axis=-1) * 0.5


class _SplineFit:
    """Splines through sampled states/inputs and their on-manifold Taylor maps."""

    def __init__(self, t, X, U, space, degree, velocities):
        from scipy.interpolate import make_interp_spline

        self.degree = degree
        self.kinematic = velocities == "kinematic"
        cols, self.layout = [], []
        j = o = 0
        for c in space.components:
            xc = X[:, o : o + c.nstates]
            conf, vel = xc[:, : c.nconf], xc[:, c.nconf :]
            if c.kind == "so3":
                conf = _quaternions(conf.reshape(-1, 3, 3))
            elif c.kind not in ("euclidean", "s2"):
                raise TypeError(
                    f"from_response does not know how to interpolate component "
                    f"{c.name!r} of kind {c.kind!r}"
                )
            nc, nv = conf.shape[1], vel.shape[1]
            self.layout.append((c.kind, slice(j, j + nc), slice(j + nc, j + nc + nv)))
            cols += [conf, vel]
            j += nc + nv
            o += c.nstates
        self.ucols = slice(j, j + U.shape[1])
        self.spline = make_interp_spline(t, np.concatenate(cols + [U], axis=1),
                                         k=degree, axis=0)
        self._last: dict = {}

    def _jet(self, t, order):
        from .taylor import Jet

        c = np.zeros((order + 1, len(t), self.spline.c.shape[1]))
        fact = 1.0
        for k in range(min(order, self.degree) + 1):
            fact *= max(k, 1)
            c[k] = self.spline(t, nu=k) / fact
        return Jet(c)

    def taylor(self, t, order):
        key = (t.tobytes(), order)
        if key in self._last:
            return self._last[key]
        from .taylor import concatenate, cross

        K = order + 1 if self.kinematic else order
        if K == 0:
            # values only: plain arrays (the same maps, no Jet overhead)
            J = self.spline(t)
            trunc = _identity
        else:
            J = self._jet(t, K)
            trunc = lambda a: a.truncate(order)  # noqa: E731
        parts = []
        for kind, cc, vc in self.layout:
            p = J[:, cc]
            if kind == "euclidean":
                v = p.derivative() if self.kinematic else J[:, vc]
                parts += [p, v]
            elif kind == "s2":
                q = p / np.sqrt((p * p).sum(axis=-1))[..., None]
                if self.kinematic:
                    w = cross(q, q.derivative())  # ω = q × q̇ (ω ⊥ q exactly)
                else:
                    w = J[:, vc]
                    w = w - (w * q).sum(axis=-1)[..., None] * q  # onto q-perp
                parts += [q, w]
            else:
                R = _quaternion_matrix(p)
                if self.kinematic:
                    R3 = R.reshape(len(t), 3, 3)
                    W = _vee_skew(R3.swapaxes(-1, -2) @ R3.derivative())
                else:
                    W = J[:, vc]
                parts += [R, W]
        x = concatenate([trunc(pt) for pt in parts], axis=-1)
        u = trunc(J[:, self.ucols])
        if K == 0:
            out = (x[:, None], u[:, None])
        else:
            out = (np.moveaxis(x.coeffs, 0, 1), np.moveaxis(u.coeffs, 0, 1))
        self._last.clear()
        self._last[key] = out
        return out


def body_angular_velocity(R):
    """Body angular velocity ``Ω = (RᵀṘ)^∨`` of a rotation-matrix Jet.

    Takes the skew part of ``RᵀṘ`` (exactly skew for an exact rotation), so
    round-off in ``R`` does not leak into ``Ω``.

    Parameters
    ----------
    R : Jet
        Value shape (..., 3, 3); order K.

    Returns
    -------
    Jet
        Value shape (..., 3); order K - 1.
    """
    S = R.swapaxes(-1, -2) @ R.derivative()
    return np.stack([S[..., 2, 1] - S[..., 1, 2], S[..., 0, 2] - S[..., 2, 0],
                     S[..., 1, 0] - S[..., 0, 1]], axis=-1) * 0.5
