"""Linear time-varying systems ṡ = A(t) s + B(t) u with a state constraint.

:class:`LTVSystem` is a :class:`control.NonlinearIOSystem`, so
:func:`control.input_output_response` and :func:`control.interconnect`
accept it. Its matrices are evaluated vectorized over time:
``ltv.A(t)`` is (n, n) for a scalar ``t`` and (N, n, n) for N times.
The paper's constraint matrix is :meth:`LTVSystem.constraint`
(python-control's ``C`` stays the output matrix, here the identity).
"""

from __future__ import annotations

from collections.abc import Callable

import control
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import make_interp_spline

from ._timefn import TimeFunction, check_times

__all__ = ["LTVSystem", "ltvsys"]


def _labels(spec, n: int, prefix: str, argname: str) -> list[str]:
    if spec is None:
        return [f"{prefix}[{i}]" for i in range(n)]
    if isinstance(spec, str):
        if n == 1:
            return [spec]
        return [f"{spec}[{i}]" for i in range(n)]
    spec = list(spec)
    if len(spec) != n or not all(isinstance(s, str) for s in spec):
        raise ValueError(f"{argname} must be {n} names, got {spec!r}")
    return spec


class LTVSystem(control.NonlinearIOSystem):
    """Linear time-varying system ``ṡ = A(t) s + B(t) u`` with ``C(t) s = 0``.

    Build one with :func:`ltvsys` or :func:`ltvgeo.variation_linearize`.

    Parameters
    ----------
    A, B : callable
        ``A(t)`` and ``B(t)`` for a 1-D array of times, returning (N, n, n)
        and (N, n, m).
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
        otherwise :meth:`taylor` differentiates the callables.

    Attributes
    ----------
    t_span : tuple of float
    plant : ManifoldSystem or None
    reference : Reference or None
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
    ):
        n, m, k = int(nstates), int(ninputs), int(nconstraint)
        if taylor is not None and not callable(taylor):
            raise TypeError(f"taylor must be a callable or None, got {taylor!r}")
        self._taylor = taylor
        self._A = TimeFunction(A, (n, n), "A")
        self._B = TimeFunction(B, (n, m), "B")
        if constraint is None:
            k = 0

            def constraint(t):
                return np.zeros(np.shape(t) + (0, n))

        self._Ccon = TimeFunction(constraint, (k, n), "constraint")
        self.nconstraint = k
        if t_span is None:
            t_span = (-np.inf, np.inf)
        t0, t1 = (float(v) for v in t_span)
        if not t1 > t0:
            raise ValueError(f"t_span must satisfy t0 < t1, got {t_span}")
        self.t_span = (t0, t1)
        self.plant = plant
        self.reference = reference
        state_labels = _labels(states, n, "s", "states")
        super().__init__(
            self._update,
            None,
            states=state_labels,
            inputs=_labels(inputs, m, "u", "inputs"),
            outputs=state_labels,
            name=name,
        )

    # ------------------------------------------------------------------
    def _check_t(self, t):
        return check_times(t, self.t_span)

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
        return self._A(self._check_t(t))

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
        return self._B(self._check_t(t))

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
        return self._Ccon(self._check_t(t))

    def sample(self, timepts: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
        """``(A, B, C)`` sampled on a grid of times.

        Parameters
        ----------
        timepts : array_like, shape (N,)
            Times in ``t_span``.

        Returns
        -------
        A : ndarray, shape (N, n, n)
        B : ndarray, shape (N, n, m)
        C : ndarray, shape (N, k, n)
        """
        t = np.atleast_1d(np.asarray(timepts, dtype=float))
        return self.A(t), self.B(t), self.constraint(t)

    def taylor(self, t: ArrayLike, order: int) -> tuple[NDArray, NDArray, NDArray]:
        """Taylor coefficients of ``A``, ``B`` and the constraint at time ``t``.

        Coefficient ``j`` is the j-th time derivative divided by ``j!``. The
        source of the coefficients, in this order:

        * the ``taylor`` callable given to the constructor (linearizations
          from :func:`variation_linearize`: the reference's Taylor
          coefficients composed with the model, see there);
        * constant matrices: exact (zero above order 0);
        * sampled matrices (:func:`ltvsys` with ``timepts``): the exact
          derivatives of the cubic interpolating spline. They are the
          derivatives of the *interpolant*: order 3 is piecewise constant
          (jumps at the knots) and orders above 3 are zero, so rank tests
          that need more than second derivatives are meaningless on
          sampled systems;
        * callables: Cauchy integrals on complex circles around ``t``
          (:func:`ltvgeo.taylor.taylor_coefficients`, ~1e-14 relative up to
          order 6, ~1e-13 up to order 12); the callables must be analytic
          numpy expressions of ``t`` that accept complex arrays.

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Real time(s) in ``t_span``.
        order : int
            Highest order K >= 0.

        Returns
        -------
        Ac : ndarray, shape (K+1, n, n) or (N, K+1, n, n)
        Bc : ndarray, shape (K+1, n, m) or (N, K+1, n, m)
        Cc : ndarray, shape (K+1, k, n) or (N, K+1, k, n)

        Raises
        ------
        ValueError, TypeError
            If ``order`` is not a non-negative integer, or a callable cannot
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
        if isinstance(order, bool) or not isinstance(order, (int, np.integer)) \
                or order < 0:
            raise ValueError(f"order must be a non-negative integer, got {order!r}")
        K = int(order)
        tt = self._check_t(t)
        if tt.ndim > 1:
            raise ValueError(f"t must be a scalar or a 1-D array, got shape {tt.shape}")
        scalar = tt.ndim == 0
        tt = np.atleast_1d(tt)
        n, m, k = self.nstates, self.ninputs, self.nconstraint
        if self._taylor is not None:
            out = tuple(np.asarray(c) for c in self._taylor(tt, K))
            want = [(len(tt), K + 1, n, n), (len(tt), K + 1, n, m),
                    (len(tt), K + 1, k, n)]
            for c, w, nm in zip(out, want, ("A", "B", "constraint")):
                if c.shape != tuple(w):
                    raise ValueError(f"the taylor callable returned shape {c.shape} "
                                     f"for {nm}, expected {tuple(w)}")
        else:
            out = tuple(_matrix_taylor(f, tt, K)
                        for f in (self._A, self._B, self._Ccon))
        return tuple(c[0] for c in out) if scalar else out

    def _update(self, t, x, u, params):
        return self._A(np.asarray(float(t))) @ x + self._B(np.asarray(float(t))) @ u

    def at(self, t: float) -> control.StateSpace:
        """The system frozen at time ``t`` as a :class:`control.StateSpace`.

        Outputs are the states (C = I, D = 0); signal names are copied.

        Parameters
        ----------
        t : float
            Time in ``t_span``.

        Returns
        -------
        control.StateSpace
            ``StateSpace(A(t), B(t), I, 0)``.
        """
        t = float(t)
        n, m = self.nstates, self.ninputs
        return control.ss(
            self.A(t), self.B(t), np.eye(n), np.zeros((n, m)),
            states=self.state_labels, inputs=self.input_labels,
            outputs=self.output_labels, name=f"{self.name}@t={t:g}",
        )

    def linearize(self, x0=None, u0=None, t=0, params=None, **kwargs):
        """Exact linearization at time ``t``: ``StateSpace(A(t), B(t), I, 0)``.

        The system is linear, so ``x0`` and ``u0`` are ignored (accepted for
        python-control compatibility).

        Parameters
        ----------
        x0, u0 : array_like, optional
            Ignored.
        t : float, optional
            Time in ``t_span``.
        params : dict, optional
            Ignored (the system has no parameters).
        **kwargs
            Ignored (accepted for python-control compatibility).

        Returns
        -------
        control.StateSpace
            The same as :meth:`at`.
        """
        return self.at(t)

    def __str__(self) -> str:
        t0, t1 = self.t_span
        con = f", {self.nconstraint} constraint rows" if self.nconstraint else ""
        return (f"LTVSystem {self.name!r}: {self.nstates} states, "
                f"{self.ninputs} inputs{con}, t in [{t0:g}, {t1:g}]")


def _matrix_taylor(tf: TimeFunction, tt: NDArray, K: int) -> NDArray:
    """Taylor coefficients (N, K+1, *shape) of a wrapped matrix function."""
    N, shape = len(tt), tf.shape
    out = np.zeros((N, K + 1) + shape)
    fun = tf.fun
    if 0 in shape:
        return out
    const = getattr(fun, "constant", None)
    if const is not None:
        out[:, 0] = const
        return out
    spline = getattr(fun, "spline", None)
    if spline is not None:
        fact = 1.0
        for j in range(min(K, spline.k) + 1):
            fact *= max(j, 1)
            out[:, j] = spline(tt, nu=j) / fact
        return out
    from .taylor import taylor_coefficients

    try:
        return np.asarray(taylor_coefficients(fun, tt, K, shape=shape))
    except (TypeError, ValueError) as exc:
        raise type(exc)(
            f"cannot compute Taylor coefficients of {tf.name}(t): {exc} "
            f"({tf.name} must be an analytic numpy expression of t that accepts "
            f"complex times; otherwise pass taylor= to LTVSystem, or sample it "
            f"with ltvsys(..., timepts=...))"
        ) from exc


def _as_matrix_function(M, timepts, name, shape_hint=None):
    """Return (callable, shape) from a callable, a constant or sampled array."""
    if callable(M):
        return M, None
    M = np.asarray(M, dtype=float)
    if not np.isfinite(M).all():
        raise ValueError(f"{name} must be finite")
    if timepts is None:
        if M.ndim != 2:
            raise ValueError(
                f"{name} must be a matrix (or callable, or samples with timepts), "
                f"got shape {M.shape}"
            )

        def const(t, M=M):
            return np.broadcast_to(M, np.shape(t) + M.shape)

        const.constant = M
        return const, M.shape
    if M.ndim != 3 or M.shape[0] != len(timepts):
        raise ValueError(
            f"sampled {name} must have shape (len(timepts), rows, cols) = "
            f"({len(timepts)}, ...), got {M.shape}"
        )
    k = min(3, len(timepts) - 1)
    spline = make_interp_spline(timepts, M, k=k, axis=0)

    def interp(t, spline=spline):
        return spline(t)

    interp.spline = spline
    return interp, M.shape[1:]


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
    if timepts is not None:
        timepts = np.asarray(timepts, dtype=float)
        if timepts.ndim != 1 or len(timepts) < 2:
            raise ValueError("timepts must be a 1-D array of at least 2 times")
        if not np.all(np.diff(timepts) > 0):
            raise ValueError("timepts must be strictly increasing")
        if t_span is None:
            t_span = (timepts[0], timepts[-1])
    Af, Ashape = _as_matrix_function(A, timepts, "A")
    Bf, Bshape = _as_matrix_function(B, timepts, "B")
    Cf, Cshape = (None, None) if constraint is None else \
        _as_matrix_function(constraint, timepts, "constraint")
    t_probe = t_span[0] if t_span is not None and np.isfinite(t_span[0]) else 0.0

    def probe(f, shape, name):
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

    Ashape = probe(Af, Ashape, "A")
    Bshape = probe(Bf, Bshape, "B")
    n = Ashape[0]
    if Ashape != (n, n):
        raise ValueError(f"A must be square, got shape {Ashape}")
    if Bshape[0] != n:
        raise ValueError(f"B must have {n} rows to match A, got shape {Bshape}")
    k = 0
    if Cf is not None:
        Cshape = probe(Cf, Cshape, "constraint")
        if Cshape[1] != n:
            raise ValueError(
                f"constraint must have {n} columns to match A, got shape {Cshape}"
            )
        k = Cshape[0]
    return LTVSystem(
        Af, Bf, Cf, t_span, nstates=n, ninputs=Bshape[1], nconstraint=k,
        states=states, inputs=inputs, name=name,
    )
