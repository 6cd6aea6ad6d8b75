"""Measurement models: ``y = h(x) ⊕ v`` in the measurement's own space.

A :class:`Measurement` is a sensor: a function ``h(x)`` of the plant state,
the space its values live in, its noise and (optionally) its rate. The
space fixes the *innovation*, the difference of a measurement ``y`` and a
prediction ``ŷ`` in tangent coordinates at ``ŷ``:

* :class:`VectorValues` (ℝᵈ): ``ν = y − ŷ``;
* :class:`UnitVectorValues` (S², a direction): ``ν = Bᵀ (ŷ × y)`` with
  ``B`` an orthonormal basis of the tangent plane at ``ŷ`` (2 numbers; for
  ``y = exp(n̂) ŷ`` with ``n ⊥ ŷ`` it is ``Bᵀ n`` to first order, the noise
  itself);
* :class:`StateValues` (the plant's manifold, a full-state sensor):
  ``ν = Nᵀ error(y, ŷ)`` with ``N`` an orthonormal basis of the constraint
  subspace N(C(ŷ)) (``ne − nconstraint`` numbers).

Each innovation map is complex-analytic in ``y`` (differences, cross
products, the consistent error map), so the Jacobian ``H = ∂ν/∂s`` of any
analytic ``h`` comes from one complex-step evaluation along the tangent
directions ``T(x̂) e_k`` of the error coordinates (Squire & Trapp 1998),
exact to round-off; it is cross-checked once against central differences
(:meth:`Measurement.check_analytic`).

The shipped models other than :func:`full_state` are linear in the state,
``h(x) = x[cols] @ table`` (one table per model, the only definition of its
``h``); the filter's update evaluates ``ν`` and ``H`` of such a model in one
compiled kernel (numba, ``ltvgeo._jit``) from the same complex-step rows, the
imaginary parts being the tangent directions themselves.

The shipped models (factories): :func:`point_position` (a point on the
body or load), :func:`body_vector` (a known inertial direction seen in the
body frame: gravity or accelerometer direction, magnetometer),
:func:`gyroscope` (a component's velocity, e.g. body rates),
:func:`direction` (a unit-vector configuration, e.g. the load direction q
from a camera) and :func:`full_state`.

Noise arguments: a scalar or a 1-D array are *standard deviations* (one, or
one per entry of the noise coordinates), a 2-D array is a *covariance*
matrix (symmetric positive definite). The noise coordinates are the
entries of ``y`` for vectors, the rotation angle (radians, isotropic) for
unit vectors and the plant's error coordinates for full-state sensors.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _checks, _jit
from .._jit import njit
from ..geometry import so3_exp

__all__ = ["Measurement", "VectorValues", "UnitVectorValues", "StateValues",
           "point_position", "body_vector", "gyroscope", "direction", "full_state"]

_H_CS = 1e-30  # complex-step size (error O(h²) relative, no cancellation)
_UNIT_TOL = 1e-9  # |‖y‖ − 1| admitted for unit-vector values


def noise_covariance(noise: Any, name: str, dim: int) -> NDArray:
    """Covariance from standard deviations (scalar, 1-D) or a covariance (2-D).

    Raises ``ValueError`` unless the result is symmetric positive definite.
    """
    arr = _checks.real_array(noise, name, ndim=(0, 1, 2))
    if arr.ndim == 0:
        if not arr > 0:
            raise ValueError(f"{name} must be a standard deviation > 0, got {arr:g}")
        return float(arr) ** 2 * np.eye(dim)
    if arr.ndim == 1:
        if arr.shape != (dim,):
            raise ValueError(f"{name} must be one standard deviation or {dim} of "
                             f"them, got shape {arr.shape}")
        if not np.all(arr > 0):
            raise ValueError(f"{name} must hold standard deviations > 0, got {arr}")
        return np.diag(arr**2)
    return _checks.weight(arr, name, dim, definite=True)


@njit
def _basis_entries(y0: float, y1: float, y2: float) -> tuple[float, ...]:
    """The entries ``a``, ``b`` (6 floats) of :func:`_unit_basis` at ``y``."""
    m0, m1, m2 = abs(y0), abs(y1), abs(y2)
    # a = y × e_k/‖·‖, e_k the first axis least aligned with y (components by
    # hand: plain floats, also inside the compiled kernels)
    if m0 <= m1 and m0 <= m2:
        a0, a1, a2 = 0.0, y2, -y1
    elif m1 <= m2:
        a0, a1, a2 = -y2, 0.0, y0
    else:
        a0, a1, a2 = y1, -y0, 0.0
    na = (a0 * a0 + a1 * a1 + a2 * a2) ** -0.5
    a0, a1, a2 = a0 * na, a1 * na, a2 * na
    return (a0, a1, a2, y1 * a2 - y2 * a1, y2 * a0 - y0 * a2, y0 * a1 - y1 * a0)


@njit
def _innovation_entries(y0: float, y1: float, y2: float) -> tuple[float, ...]:
    """The entries of :func:`_innovation_map` (row-major, 6 floats)."""
    _, _, _, b0, b1, b2 = _basis_entries(y0, y1, y2)
    return (-b0, y2 * b1 - y1 * b2, -b1, y0 * b2 - y2 * b0, -b2, y1 * b0 - y0 * b1)


def _unit_basis(y: NDArray) -> NDArray:
    """Orthonormal basis (3, 2) of the plane orthogonal to a unit vector ``y``.

    ``a = y × e_k/‖·‖`` with ``e_k`` the axis least aligned with ``y`` (so
    ``‖y × e_k‖ ≥ √(2/3)``), ``b = y × a``.
    """
    a0, a1, a2, b0, b1, b2 = _basis_entries(*y.tolist())
    return np.array([[a0, b0], [a1, b1], [a2, b2]])


def _innovation_map(y: NDArray) -> NDArray:
    """``G = ŷ^ᵀ B`` (3, 2) at a unit vector ``ŷ``: ``Bᵀ(ŷ × v) = v G``.

    The columns are ``−ŷ × a = −b`` and ``−ŷ × b`` (``B = [a b]`` of
    :func:`_unit_basis`), so the innovation of a stack of values is one
    product.
    """
    return np.array(_innovation_entries(*y.tolist())).reshape(3, 2)


class _LinearMap:
    """``h(x) = x[..., cols] @ table``: a shipped model linear in the state.

    The one definition of the models :func:`point_position`,
    :func:`body_vector`, :func:`gyroscope` and :func:`direction`; the
    filter's update evaluates it, and its Jacobian, in one compiled kernel
    (:func:`_linear_rows`).

    Parameters
    ----------
    cols : sequence of int
        The state entries read, shape (k,).
    table : array_like, shape (k, d)
    """

    def __init__(self, cols, table):
        self.cols = np.asarray(cols, dtype=np.int64)
        self.table = np.ascontiguousarray(table, dtype=float)
        c = self.cols
        # a slice where the entries are contiguous (no copy in numpy)
        self._index = slice(int(c[0]), int(c[-1]) + 1) \
            if np.array_equal(c, np.arange(c[0], c[0] + len(c))) else c

    def __call__(self, x):
        return x[..., self._index] @ self.table


@njit
def _linear_rows(X, cols, table):
    """``Y[0] = Re X[0, cols] @ table`` and ``Y[j] = Im X[j, cols] @ table``.

    For ``h(x) = x[cols] @ table`` and rows ``X[j] = x + i h T(x) e_j``,
    ``Y[0] = h(x)`` and ``Y[j]/h = ∂h/∂s_j``: the complex step, exact for a
    linear ``h`` and without the complex arithmetic.
    """
    n, k, d = X.shape[0], cols.shape[0], table.shape[1]
    Y = np.zeros((n, d))
    for i in range(k):
        c = cols[i]
        for r in range(d):
            a = table[i, r]
            Y[0, r] += X[0, c].real * a
            for j in range(1, n):
                Y[j, r] += X[j, c].imag * a
    return Y


@njit
def _vector_linearization(X, y, cols, table, h, nu, H):
    """Fill ``ν = y − ŷ`` and ``H = ∂ν/∂s`` (vector values; ``nu``, ``H``
    of shapes (d,), (d, len(X) − 1))."""
    Y = _linear_rows(X, cols, table)
    for r in range(y.shape[0]):
        nu[r] = y[r] - Y[0, r]
        for j in range(H.shape[1]):
            H[r, j] = Y[j + 1, r] / h


@njit
def _unit_linearization(X, y, cols, table, h, nu, H):
    """Fill ``ν = y G`` and ``H = (∂ŷ/∂s G)ᵀ`` with ``G`` the innovation map
    at ``ŷ`` (unit-vector values; ``nu``, ``H`` of shapes (2,), (2, len(X) − 1))."""
    Y = _linear_rows(X, cols, table)
    g = _innovation_entries(Y[0, 0], Y[0, 1], Y[0, 2])
    for i in range(2):
        g0, g1, g2 = g[i], g[2 + i], g[4 + i]
        nu[i] = y[0] * g0 + y[1] * g1 + y[2] * g2
        for j in range(H.shape[1]):
            H[i, j] = (Y[j + 1, 0] * g0 + Y[j + 1, 1] * g1 + Y[j + 1, 2] * g2) / h


class VectorValues:
    """Measurement values in ℝᵈ; innovation ``y − ŷ``.

    Parameters
    ----------
    size : int
        Number of entries ``d``.
    """

    def __init__(self, size: int):
        self.size = _checks.integer(size, "size", lo=1)

    def dim(self, yhat: NDArray) -> int:
        """Number of innovation coordinates at ``yhat`` (``d``).

        Parameters
        ----------
        yhat : ndarray, shape (d,)

        Returns
        -------
        int
        """
        return self.size

    def innovation(self, y: NDArray, yhat: NDArray) -> NDArray:
        """``y − ŷ`` (analytic in ``y``; ``y`` may carry leading axes).

        Parameters
        ----------
        y : ndarray, shape (..., d)
        yhat : ndarray, shape (d,)

        Returns
        -------
        ndarray, shape (..., d)
        """
        return y - yhat

    def covariance(self, noise: NDArray, yhat: NDArray) -> NDArray:
        """The noise covariance in innovation coordinates (here: itself).

        Parameters
        ----------
        noise : ndarray, shape (d, d)
            Covariance in noise coordinates.
        yhat : ndarray, shape (d,)

        Returns
        -------
        ndarray, shape (d, d)
        """
        return noise

    def noise_dim(self) -> int:
        """Number of noise coordinates (``d``).

        Returns
        -------
        int
        """
        return self.size

    def perturb(self, y: NDArray, n: NDArray) -> NDArray:
        """The measurement ``y`` corrupted by noise ``n`` (noise coordinates).

        Parameters
        ----------
        y, n : ndarray, shape (d,)

        Returns
        -------
        ndarray, shape (d,)
        """
        return y + n

    def check(self, y: NDArray, name: str) -> None:
        """Raise ``ValueError`` if ``y`` is not a valid value.

        Parameters
        ----------
        y : ndarray, shape (d,)
        name : str
            Used in the message.
        """

    def __repr__(self) -> str:
        return f"VectorValues({self.size})"


class UnitVectorValues(VectorValues):
    """Measurement values on S² (directions); innovation ``Bᵀ(ŷ × y)``.

    The noise is isotropic: a rotation of the true direction by an angle
    of standard deviation σ (radians) about a random axis ⊥ ``y``.
    """

    def __init__(self):
        self.size = 3

    def dim(self, yhat):
        return 2

    def innovation(self, y, yhat):
        # Bᵀ(ŷ × y): ŷ × exp(n̂) ŷ = n + O(|n|²) for n ⊥ ŷ, the rotation vector
        return y @ _innovation_map(yhat)

    def covariance(self, noise, yhat):
        return noise

    def noise_dim(self):
        return 2

    def perturb(self, y, n):
        return so3_exp(_unit_basis(y) @ n) @ y

    def check(self, y, name):
        y0, y1, y2 = y.tolist()  # (plain floats: a fraction of y @ y's cost)
        dev = abs(math.sqrt(y0 * y0 + y1 * y1 + y2 * y2) - 1.0)
        if not dev <= _UNIT_TOL:
            raise ValueError(f"{name} must be a unit vector (a direction on S2), got "
                             f"|‖y‖ − 1| = {dev:.3g}")

    def __repr__(self) -> str:
        return "UnitVectorValues()"


class StateValues(VectorValues):
    """Measurement values on the plant's manifold (a full-state sensor).

    Innovation ``Nᵀ space.error(y, ŷ)`` (the consistent error map) with
    ``N`` an orthonormal basis of N(C(ŷ)): as many coordinates as the
    manifold has dimensions (``ne − nconstraint``).

    Parameters
    ----------
    space : ProductSpace
        The plant's space.
    """

    def __init__(self, space):
        self.space = space
        self.size = space.nstates
        self._kept = (b"", None)  # the last (yhat's bytes, basis)

    def _basis(self, yhat):
        # kept for the last yhat: an update asks for it twice (innovation and
        # covariance), each an SVD
        key = yhat.tobytes()
        kept = self._kept
        if kept[0] == key:
            return kept[1]
        from scipy.linalg import null_space

        C = self.space.constraint(yhat, check=False)
        N = null_space(C) if C.shape[0] else np.eye(self.space.nerror)
        self._kept = (key, N)
        return N

    def dim(self, yhat):
        return self.space.nerror - self.space.nconstraint

    def innovation(self, y, yhat):
        return self.space.error(y, yhat, check=False) @ self._basis(yhat)

    def covariance(self, noise, yhat):
        N = self._basis(yhat)
        return N.T @ noise @ N

    def noise_dim(self):
        return self.space.nerror

    def perturb(self, y, n):
        N = self._basis(y)
        return self.space.project(self.space.retract(y, N @ (N.T @ n), check=False),
                                  check=False)

    def check(self, y, name):
        self.space.validate(y, name, tol=1e-8)

    def __repr__(self) -> str:
        return f"StateValues({self.space})"


_SPACES = {"vector": None, "unit": UnitVectorValues}
# the compiled linearization of a _LinearMap model by value space (its
# innovation and covariance those of the class itself); with the kernels
# uncompiled, the complex step through numpy is the faster path
_KERNELS = {VectorValues: _vector_linearization,
            UnitVectorValues: _unit_linearization} if _jit.ENABLED else {}


class Measurement:
    """A sensor ``y = h(x) ⊕ v``: its function, value space, noise and rate.

    Parameters
    ----------
    h : callable
        ``h(x) -> y`` of the plant state (shape (nstates,)), returning a 1-D
        array. For the automatic Jacobian it must be an analytic numpy
        expression of ``x`` (sums, products, dot, cross, division, ``sqrt``
        of ``x @ x`` -- not ``abs`` or ``np.linalg.norm``), so that it can
        be evaluated at complex arguments.
    space : {"vector", "unit"} or value space, optional
        Where ``y`` lives: ``"vector"`` (ℝᵈ, default), ``"unit"`` (a unit
        vector, innovation on S²), or a value-space object such as
        :class:`StateValues`.
    noise : float or array_like, optional
        Standard deviation(s) (scalar or 1-D) or covariance (2-D) of the
        noise, in the noise coordinates of ``space`` (see the module
        docstring). May instead be given to the filter.
    rate : float, optional
        Sampling rate in Hz (used by simulations and the discrete-time I/O
        system; the filter itself takes measurements whenever given).
    name : str, optional
        Sensor name (default ``"y"``).
    vectorized : bool, optional
        Set if ``h`` accepts a batch ``x`` of shape (B, nstates) and returns
        (B, d); the Jacobian then takes one call instead of ``nerror``.
    labels : sequence of str, optional
        Names of the entries of ``y`` (default ``name[i]``).

    Attributes
    ----------
    h, space, noise, rate, name, vectorized, size, labels

    Examples
    --------
    The mass of a unit spherical pendulum seen by a position sensor:

    >>> from ltvgeo.estimation import Measurement
    >>> from ltvgeo import SphericalPendulum
    >>> sensor = Measurement(lambda x: x[..., :3], noise=0.01, rate=100.0,
    ...                      name="p", vectorized=True)
    >>> sensor.bind(SphericalPendulum()).labels
    ['p[0]', 'p[1]', 'p[2]']
    """

    def __init__(self, h: Callable[[NDArray], ArrayLike], *, space: Any = "vector",
                 noise: ArrayLike | None = None, rate: float | None = None,
                 name: str = "y", vectorized: bool = False,
                 labels: list[str] | None = None):
        self.h = _checks.function(h, "h", "h(x) -> y")
        if isinstance(space, str):
            _checks.choice(space, "space", tuple(_SPACES))
            self._space_spec = space
            self.space = UnitVectorValues() if space == "unit" else None
        elif isinstance(space, VectorValues):
            self._space_spec, self.space = "custom", space
        else:
            raise TypeError(f"space must be 'vector', 'unit' or a value space "
                            f"(VectorValues, UnitVectorValues, StateValues), got "
                            f"{_checks._show(space)}")
        _checks.text(name, "name", nonempty=True)
        self.name = name
        self.noise = None if noise is None else _checks.real_array(noise, "noise",
                                                                   ndim=(0, 1, 2))
        if self.noise is not None:  # (sizes are checked when bound to a plant)
            if self.noise.ndim < 2 and not np.all(self.noise > 0):
                raise ValueError(f"noise must hold standard deviations > 0, got "
                                 f"{_checks._show(noise)}")
            if self.noise.ndim == 2:
                _checks.weight(self.noise, "noise", len(self.noise), definite=True)
        self.rate = _checks.positive(rate, "rate", allow_none=True)
        self.vectorized = _checks.boolean(vectorized, "vectorized")
        self._labels = None if labels is None else [str(s) for s in labels]
        self.size = None if self.space is None else self.space.size
        self._R = None

    @property
    def period(self) -> float | None:
        """Sampling period ``1/rate`` in seconds (None without a rate)."""
        return None if self.rate is None else 1.0 / self.rate

    @property
    def labels(self) -> list[str]:
        """Names of the entries of ``y``."""
        if self.size is None:
            raise ValueError(f"sensor {self.name!r} is not bound to a plant yet "
                             "(its size is unknown)")
        if self._labels is not None:
            return list(self._labels)
        return [f"{self.name}[{i}]" for i in range(self.size)]

    def __repr__(self) -> str:
        rate = "" if self.rate is None else f", rate={self.rate:g} Hz"
        return f"Measurement({self.name!r}, {self.space!r}{rate})"

    # binding to a plant -----------------------------------------------------
    def bind(self, plant, x: ArrayLike | None = None, noise: ArrayLike | None = None
             ) -> Measurement:
        """Check the model against a plant and fix its sizes and noise.

        ``h`` is evaluated at ``x`` (default: a state of the plant's
        manifold) and its shape checked; a noise given here replaces the
        model's own.

        Parameters
        ----------
        plant : ManifoldSystem
        x : array_like, optional
            A valid state, shape (nstates,).
        noise : float or array_like, optional
            Noise overriding the model's.

        Returns
        -------
        Measurement
            ``self`` (bound).

        Raises
        ------
        ValueError
            ``h`` returns the wrong shape or values outside its space, the
            labels do not match, or the noise is not positive definite.
        """
        space = plant.space
        x = _default_state(space) if x is None else np.asarray(x, dtype=float)
        y = self._evaluate(x)
        if self.space is None:
            self.space = VectorValues(y.shape[0])
        if y.shape != (self.space.size,):
            raise ValueError(
                f"measurement {self.name!r}: h(x) must return shape "
                f"({self.space.size},) for {self.space!r}, got {y.shape}")
        self.space.check(y, f"measurement {self.name!r}: h(x)")
        self.size = self.space.size
        if self._labels is not None and len(self._labels) != self.size:
            raise ValueError(f"labels of {self.name!r} must be {self.size} names, got "
                             f"{len(self._labels)}")
        if noise is not None:
            self.noise = _checks.real_array(noise, f"noise of {self.name!r}",
                                            ndim=(0, 1, 2))
        if self.noise is None:
            raise ValueError(f"sensor {self.name!r} has no noise: give noise= to the "
                             "model or measurement_noise= to the filter")
        if isinstance(self.space, UnitVectorValues) and self.noise.ndim:
            raise ValueError(f"noise of unit-vector sensor {self.name!r} must be one "
                             f"angle standard deviation (isotropic), got shape "
                             f"{self.noise.shape}")
        self._R = noise_covariance(self.noise, f"noise of {self.name!r}",
                                   self.space.noise_dim())
        self._nstates = space.nstates
        return self

    def _evaluate(self, x: NDArray) -> NDArray:
        try:
            y = np.asarray(self.h(x))
        except Exception as exc:
            raise type(exc)(f"measurement {self.name!r}: h(x) failed on a state of "
                            f"shape {np.shape(x)}: {exc}") from exc
        if y.ndim != 1:
            raise ValueError(f"measurement {self.name!r}: h(x) must return a 1-D "
                             f"array, got shape {y.shape}")
        if y.dtype.kind not in "biufc":
            raise TypeError(f"measurement {self.name!r}: h(x) must return numbers, "
                            f"got dtype {y.dtype}")
        return y

    # evaluation ---------------------------------------------------------------
    def predict(self, x: NDArray) -> NDArray:
        """The predicted measurement ``h(x)`` (real).

        Parameters
        ----------
        x : ndarray, shape (nstates,)

        Returns
        -------
        ndarray, shape (size,)
        """
        return np.asarray(self.h(x), dtype=float)

    def check_value(self, y: ArrayLike, name: str = "y") -> NDArray:
        """``y`` as a float array, checked: shape, finite, in the value space.

        Parameters
        ----------
        y : array_like, shape (size,)
        name : str, optional

        Returns
        -------
        ndarray

        Raises
        ------
        TypeError, ValueError
        """
        label = f"{name} (sensor {self.name!r})"
        y = _checks.real_array(y, label, shape=(self.size,), what=repr(self.space))
        self.space.check(y, label)
        return y

    def covariance(self, yhat: NDArray) -> NDArray:
        """Noise covariance in innovation coordinates at ``yhat``.

        Parameters
        ----------
        yhat : ndarray, shape (size,)

        Returns
        -------
        ndarray, shape (dim, dim)
        """
        return self.space.covariance(self._R, yhat)

    def linearize(self, X: NDArray, y: NDArray, h: float = _H_CS
                  ) -> tuple[NDArray, NDArray, NDArray]:
        """Innovation, its Jacobian and the noise covariance, by complex step.

        Parameters
        ----------
        X : ndarray, shape (nerror + 1, nstates), complex
            The state ``x`` (row 0, real) and ``x + i h T(x) e_k`` (rows 1...).
        y : ndarray, shape (size,)
            The measurement.
        h : float, optional
            The complex-step size of ``X``.

        Returns
        -------
        nu : ndarray, shape (dim,)
            Innovation of ``y`` against ``ŷ = h(x)``.
        H : ndarray, shape (dim, nerror)
            ``∂ν/∂s`` (exact to round-off for analytic ``h``).
        R : ndarray, shape (dim, dim)
            Noise covariance in innovation coordinates.
        """
        space = self.space
        if self.compiled_dim is not None:  # a shipped linear model: one call
            nu = np.empty(self.compiled_dim)
            H = np.empty((self.compiled_dim, len(X) - 1))
            return nu, H, self.linearize_into(X, y, h, nu, H)
        if self.vectorized:
            Y = np.asarray(self.h(X))
        else:
            Y = np.stack([np.asarray(self.h(xk)) for xk in X])
        yhat = Y[0].real
        V = space.innovation(np.concatenate([y[None], Y[1:]]), yhat)
        return V[0].real, V[1:].imag.T / h, space.covariance(self._R, yhat)

    @property
    def compiled_dim(self) -> int | None:
        """Size of the innovation of a shipped linear model, whose
        :meth:`linearize_into` runs one compiled kernel; None otherwise."""
        if type(self.h) is not _LinearMap or type(self.space) not in _KERNELS:
            return None
        return self.space.dim(None)

    def linearize_into(self, X: NDArray, y: NDArray, h: float, nu: NDArray,
                       H: NDArray) -> NDArray:
        """:meth:`linearize` of a shipped linear model into ``nu`` and ``H``
        (views of a stacked update's arrays; see :attr:`compiled_dim`).

        Parameters
        ----------
        X : ndarray, shape (nerror + 1, nstates), complex
            The state and its complex-step points, as for :meth:`linearize`.
        y : ndarray, shape (size,)
            The measurement.
        h : float
            The complex-step size of ``X``.
        nu : ndarray, shape (compiled_dim,)
            Filled with the innovation.
        H : ndarray, shape (compiled_dim, nerror)
            Filled with its Jacobian.

        Returns
        -------
        R : ndarray, shape (dim, dim)
            Noise covariance in innovation coordinates.
        """
        if not y.flags.c_contiguous:  # (one compiled layout)
            y = np.ascontiguousarray(y)
        _KERNELS[type(self.space)](X, y, self.h.cols, self.h.table, h, nu, H)
        return self._R

    def jacobian(self, x: NDArray, directions: NDArray) -> NDArray:
        """``H = ∂ν/∂s`` at ``x`` by one complex step along ``directions``.

        Parameters
        ----------
        x : ndarray, shape (nstates,)
        directions : ndarray, shape (nerror, nstates)
            Tangent vectors ``T(x) e_k`` of the error coordinates.

        Returns
        -------
        ndarray, shape (dim, nerror)
        """
        X = np.concatenate([x[None], x + (1j * _H_CS) * directions])
        return self.linearize(X, self.predict(x))[1]

    def check_analytic(self, x: NDArray, directions: NDArray) -> None:
        """Raise ``ValueError`` if the complex-step Jacobian disagrees with
        central differences at ``x`` (``h`` or the innovation not analytic).

        Parameters
        ----------
        x : ndarray, shape (nstates,)
        directions : ndarray, shape (nerror, nstates)
        """
        yhat = self.predict(x)
        H = self.jacobian(x, directions)
        eps = 1e-6 * max(1.0, float(np.abs(x).max()))
        fd = np.stack([
            (self.space.innovation(self.predict(x + eps * d), yhat)
             - self.space.innovation(self.predict(x - eps * d), yhat)) / (2 * eps)
            for d in directions], axis=-1)
        err = float(np.abs(fd - H).max())
        if not err <= 1e-5 * max(1.0, float(np.abs(fd).max())):
            raise ValueError(
                f"measurement {self.name!r}: h(x) is not complex-analytic (its "
                f"complex-step Jacobian differs from central differences by "
                f"{err:.3g}); write it with analytic operations (np.sqrt(x @ x), "
                "not np.linalg.norm or abs)")

    def sample(self, x: NDArray, rng: np.random.Generator) -> NDArray:
        """A noisy measurement of the state ``x``.

        Parameters
        ----------
        x : ndarray, shape (nstates,)
            The true state.
        rng : numpy.random.Generator

        Returns
        -------
        ndarray, shape (size,)
        """
        if self._R is None:
            raise ValueError(f"sensor {self.name!r} is not bound to a plant: use the "
                             "filter's copy (ekf.sensors[name]) or bind(plant) first")
        L = np.linalg.cholesky(self._R)
        return self.space.perturb(self.predict(x), L @ rng.standard_normal(len(L)))


def _default_state(space) -> NDArray:
    """A valid state: the identity/north pole/origin of every component."""
    x = np.zeros(space.nstates)
    for i, c in enumerate(space.components):
        sl = space.slices(i)["x"]
        x[sl] = c.project(np.r_[np.eye(3).ravel()[: c.nconf] if c.nconf in (3, 9)
                                else np.ones(c.nconf), np.zeros(c.nvel)])
    return x


# ----------------------------------------------------------------------------
# shipped models
# ----------------------------------------------------------------------------
def _conf_slice(plant, name: str, nconf: tuple[int, ...], what: str) -> slice:
    space = getattr(plant, "space", None)
    if space is None:
        raise TypeError(f"plant must be a ManifoldSystem, got {_checks._show(plant)}")
    try:
        i, comp = space.component(name)
    except KeyError as exc:
        raise ValueError(f"{what}: {exc.args[0]}") from None
    if comp.nconf not in nconf:
        raise ValueError(f"{what}: component {name!r} ({comp.symbol}) has a "
                         f"configuration of {comp.nconf} entries, expected "
                         f"{' or '.join(map(str, nconf))}")
    start = space.slices(i)["x"].start
    return slice(start, start + comp.nconf)


def point_position(plant, terms: Mapping[str, Any], noise: ArrayLike | None = None,
                   *, rate: float | None = None, name: str = "position"
                   ) -> Measurement:
    """Position of a point on the body or load: ``y = Σ terms`` in ℝ³.

    Each term is a component's configuration: a 3-entry configuration
    (a position ``x``, a direction ``q``) times a scalar, or a rotation
    ``R`` times a body-fixed offset vector.

    Parameters
    ----------
    plant : ManifoldSystem
    terms : dict of str to float or array_like
        Component name → scalar coefficient (3-entry configurations) or
        body offset (3-vector, rotations).
    noise : float or array_like, optional
        Standard deviation(s) (m) or covariance (3 × 3).
    rate : float, optional
        Sampling rate (Hz).
    name : str, optional

    Returns
    -------
    Measurement

    Examples
    --------
    The mass of a spherical pendulum of length ``l`` (pivot at the origin),
    and the quadrotor of the quadrotor-load (``x_Q = x_L − L q``):

    >>> from ltvgeo.estimation import point_position
    >>> from ltvgeo import SphericalPendulum, QuadrotorLoad
    >>> mass = point_position(SphericalPendulum(), {"q": 1.0}, noise=0.01)
    >>> quad = QuadrotorLoad()
    >>> gps = point_position(quad, {"x_L": 1.0, "q": -quad.params["L"]},
    ...                      noise=0.05, rate=50.0)
    """
    if not isinstance(terms, Mapping) or not terms:
        raise TypeError(f"terms must be a non-empty dict of component name to "
                        f"coefficient, got {_checks._show(terms)}")
    cols, rows = [], []  # y = Σ x[cols] @ rows
    for key, coef in terms.items():
        c = _checks.real_array(coef, f"terms[{key!r}]", ndim=(0, 1))
        if c.ndim == 0:  # scale · conf
            sl = _conf_slice(plant, key, (3,), "point_position")
            rows.append(float(c) * np.eye(3))
        elif c.shape == (3,):  # R r, R row-major: R_ij r_j at (3i + j, i)
            sl = _conf_slice(plant, key, (9,), "point_position")
            rows.append(np.kron(np.eye(3), c[:, None]))
        else:
            raise ValueError(f"terms[{key!r}] must be a scalar or a 3-vector body "
                             f"offset, got shape {c.shape}")
        cols.extend(range(sl.start, sl.stop))
    h = _LinearMap(cols, np.concatenate(rows))
    return Measurement(h, noise=noise, rate=rate, name=name, vectorized=True)


def body_vector(plant, attitude: str, vector: ArrayLike, noise: float | None = None,
                *, rate: float | None = None, name: str | None = None) -> Measurement:
    """A known inertial direction seen in the body frame: ``y = Rᵀ v/‖v‖``.

    Gravity (``v = e₃``, an accelerometer's direction at rest) or the
    magnetic field (a magnetometer), as a unit vector: the innovation lives
    on S².

    Parameters
    ----------
    plant : ManifoldSystem
    attitude : str
        Name of the rotation component (``"R"``).
    vector : array_like, shape (3,)
        The inertial vector (normalised here).
    noise : float, optional
        Angle standard deviation (rad).
    rate : float, optional
        Sampling rate (Hz).
    name : str, optional
        Default ``"b_" + attitude``.

    Returns
    -------
    Measurement

    Examples
    --------
    >>> from ltvgeo.estimation import body_vector
    >>> from ltvgeo import Pendulum3D
    >>> acc = body_vector(Pendulum3D(), "R", [0, 0, 1], noise=0.02, name="g")
    >>> np.round(acc.predict(np.r_[np.eye(3).ravel(), 0, 0, 0]), 12) + 0.0
    array([0., 0., 1.])
    """
    sl = _conf_slice(plant, attitude, (9,), "body_vector")
    v = _checks.real_array(vector, "vector", shape=(3,))
    nv = float(np.sqrt(v @ v))
    if nv == 0:
        raise ValueError("vector must be nonzero")
    v = v / nv
    # Rᵀv = (R row-major) @ table: R_ij v_i at (3i + j, j)
    h = _LinearMap(range(sl.start, sl.stop), np.kron(v[:, None], np.eye(3)))
    return Measurement(h, space="unit", noise=noise, rate=rate,
                       name=name or f"b_{attitude}", vectorized=True)


def gyroscope(plant, attitude: str = "R", noise: ArrayLike | None = None, *,
              rate: float | None = None, name: str = "gyro") -> Measurement:
    """A component's velocity with noise, e.g. a gyroscope's body rates ``Ω``.

    Parameters
    ----------
    plant : ManifoldSystem
    attitude : str, optional
        Name of the component whose velocity is measured (default ``"R"``:
        the body angular velocity of an SO(3) component).
    noise : float or array_like, optional
        Standard deviation(s) (rad/s) or covariance.
    rate : float, optional
        Sampling rate (Hz).
    name : str, optional

    Returns
    -------
    Measurement

    Examples
    --------
    >>> from ltvgeo.estimation import gyroscope
    >>> from ltvgeo import Pendulum3D
    >>> gyro = gyroscope(Pendulum3D(), noise=0.01, rate=200.0)
    >>> gyro.predict(np.r_[np.eye(3).ravel(), 0.1, 0.2, 0.3])
    array([0.1, 0.2, 0.3])
    """
    space = getattr(plant, "space", None)
    if space is None:
        raise TypeError(f"plant must be a ManifoldSystem, got {_checks._show(plant)}")
    try:
        i, _ = space.component(attitude)
    except KeyError as exc:
        raise ValueError(f"gyroscope: {exc.args[0]}") from None
    sl = space.slices(i)["vel"]
    h = _LinearMap(range(sl.start, sl.stop), np.eye(sl.stop - sl.start))
    return Measurement(h, noise=noise, rate=rate, name=name, vectorized=True)


def direction(plant, component: str = "q", noise: float | None = None, *,
              rate: float | None = None, name: str | None = None) -> Measurement:
    """A unit-vector configuration with noise on S², e.g. the load direction
    ``q`` seen by a camera.

    Parameters
    ----------
    plant : ManifoldSystem
    component : str, optional
        Name of the S² component (default ``"q"``).
    noise : float, optional
        Angle standard deviation (rad).
    rate : float, optional
        Sampling rate (Hz).
    name : str, optional
        Default the component name.

    Returns
    -------
    Measurement

    Examples
    --------
    >>> from ltvgeo.estimation import direction
    >>> from ltvgeo import QuadrotorLoad
    >>> cam = direction(QuadrotorLoad(), "q", noise=0.02, rate=50.0)
    >>> cam.period
    0.02
    """
    sl = _conf_slice(plant, component, (3,), "direction")
    h = _LinearMap(range(sl.start, sl.stop), np.eye(3))
    return Measurement(h, space="unit", noise=noise, rate=rate,
                       name=name or component, vectorized=True)


def full_state(plant, noise: ArrayLike | None = None, *, rate: float | None = None,
               name: str = "state") -> Measurement:
    """The whole state with noise on the manifold (``y = x ⊕ v``).

    Parameters
    ----------
    plant : ManifoldSystem
    noise : float or array_like, optional
        Standard deviation(s) per error coordinate (``nerror`` of them) or
        a covariance in error coordinates.
    rate : float, optional
        Sampling rate (Hz).
    name : str, optional

    Returns
    -------
    Measurement

    Examples
    --------
    >>> from ltvgeo.estimation import full_state
    >>> from ltvgeo import SphericalPendulum
    >>> sp = SphericalPendulum()
    >>> m = full_state(sp, noise=0.01).bind(sp)
    >>> m.space.dim(m.predict(np.r_[0, 0, -1.0, 0, 0, 0]))
    4
    """
    space = getattr(plant, "space", None)
    if space is None:
        raise TypeError(f"plant must be a ManifoldSystem, got {_checks._show(plant)}")

    def h(x):
        return x

    return Measurement(h, space=StateValues(space), noise=noise, rate=rate, name=name,
                       vectorized=True, labels=list(space.state_labels))
