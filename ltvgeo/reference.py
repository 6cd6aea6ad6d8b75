"""Reference trajectories ``(x_d(t), u_d(t))`` for tracking and linearization."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._timefn import TimeFunction

__all__ = ["Reference", "FlatSingularityError"]


class FlatSingularityError(ValueError):
    """A flat map is singular at some time (zero tension, free fall, ...)."""

# Times may exceed the span by this relative amount (round-off in grids).
_SPAN_RTOL = 1e-12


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
        shapes : list of tuple, optional
            Value shape of each flat output at one time (learned if omitted).
        name : str, optional
        chunk : int, optional
            Times evaluated per batch (bounds the memory of the complex
            circles).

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

        def state(t):
            x = taylor(t, 0)[0][:, 0]
            return x[0] if np.ndim(t) == 0 else x

        def inp(t):
            u = taylor(t, 0)[1][:, 0]
            return u[0] if np.ndim(t) == 0 else u

        return cls(state, inp, t_span, taylor=taylor, name=name)

    # ------------------------------------------------------------------
    def _times(self, t) -> NDArray:
        t = np.asarray(t, dtype=float)
        if t.ndim > 1:
            raise ValueError(f"t must be a scalar or a 1-D array, got shape {t.shape}")
        if not np.all(np.isfinite(t)):
            raise ValueError("t must be finite")
        t0, t1 = self.t_span
        tol = _SPAN_RTOL * max(1.0, abs(t0), abs(t1))
        if np.any(t < t0 - tol) or np.any(t > t1 + tol):
            raise ValueError(
                f"t must lie in the reference's t_span [{t0:g}, {t1:g}], got "
                f"[{np.min(t):g}, {np.max(t):g}]"
            )
        return np.clip(t, t0, t1)

    def state(self, t: ArrayLike) -> NDArray:
        """Reference state: (n,) for a scalar ``t``, (N, n) for N times."""
        return self._state(self._times(t))

    def input(self, t: ArrayLike) -> NDArray:
        """Reference input: (m,) for a scalar ``t``, (N, m) for N times."""
        return self._input(self._times(t))

    def taylor(self, t: ArrayLike, order: int) -> tuple[NDArray, NDArray]:
        """Taylor coefficients of the state and input at ``t``.

        Parameters
        ----------
        t : float or array_like, shape (N,)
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

        Same shapes as :meth:`taylor` (coefficients times k!).
        """
        xc, uc = self.taylor(t, order)
        fact = np.cumprod(np.r_[1.0, np.arange(1, order + 1)])
        return xc * fact[:, None], uc * fact[:, None]

    def rate(self, t: ArrayLike) -> NDArray:
        """State derivative ``ẋ_d(t)`` taken from the reference itself."""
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
        t : float or array_like, shape (N,)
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
