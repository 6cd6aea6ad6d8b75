"""The variation-based extended Kalman filter on ℝⁿ × (S²)ᵏ × SO(3)ˡ.

After Kotaru & Sreenath, "Variation Based Extended Kalman Filter on S²"
(ECC 2019), for any :class:`~ltvgeo.ManifoldSystem`. The estimate ``x̂``
is a state on the plant's manifold; the error ``s`` of the truth relative
to it, ``x = retract(x̂, s)``, has covariance ``P`` in the plant's error
coordinates (δx, δv; ξ, δω; η, δΩ).

**Prediction.** ``x̂`` moves on the manifold with the project's
integrator (:class:`~ltvgeo.ManifoldIntegrator`, RKMK4 by default) under
the held input. ``P`` moves with the variation model ``ṡ = A s`` of the
plant linearized about the *current estimate* and input: the automatic
complex-step model (:func:`~ltvgeo.variation_matrices`, any plant) or the
plant's analytic one. Over a step ``h``: ``Φ = exp(hA)`` (Taylor series
to round-off), ``P ← Φ P Φᵀ + Q_d`` with ``Q_d = hQ + h²/2 (AQ + QAᵀ)``
(Van Loan's series to second order) for the continuous process-noise
intensity ``Q``.

**Update.** The innovation ``ν`` is taken in the measurement's own space
(:mod:`~ltvgeo.estimation.measurements`: a difference, a rotation vector on
S², the manifold error), its Jacobian ``H`` by complex step; ``S = H P Hᵀ
+ R``, ``K = P Hᵀ S⁻¹``, the correction ``δs = Π K ν`` is retracted onto
the manifold (``x̂ ← retract(x̂, δs)``, then the components' round-off
clean-up) and ``P ← (I − KH) P (I − KH)ᵀ + K R Kᵀ`` (Joseph's form:
symmetric positive semidefinite by construction). Several sensors at one
instant are one stacked update.

**Constraint update.** On S² the variation satisfies ``C(x̂) s = 0``
(paper eq. (3)). After every prediction and update, ``P ← Π P Π`` with
``Π = I − Cᵀ(CCᵀ)⁻¹C`` the orthogonal projector onto N(C(x̂)), and the
correction and the process noise are projected the same way: the
covariance has no component along the constraint normals (round-off).

**Divergence.** An update whose normalized innovation squared ``νᵀS⁻¹ν``
exceeds ``max_nis`` (default: the χ² quantile of probability 1e-12 for its
degrees of freedom, beyond any plausible Gaussian draw), or a non-finite
estimate or covariance, raises :class:`FilterDivergence` with the time,
sensor and value; the filter is left as it was before the update.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _checks
from . import _kernels
from ._cache import SpaceMaps
from .measurements import Measurement

__all__ = ["VariationEKF", "FilterDivergence", "Innovation", "project_covariance"]

_H_CS = 1e-30  # complex-step size
_COMPLEX = np.dtype(complex)

#: probability of the χ² tail beyond the default divergence bound on the NIS
DIVERGENCE_PROBABILITY = 1e-12
_PSD_TOL = 1e-10  # relative eigenvalue tolerance of the PSD checks
_NO_ROWS = np.zeros((0, 0))  # "no projector" for the kernels


class FilterDivergence(RuntimeError):
    """The filter diverged: an implausible innovation or a non-finite state.

    Parameters
    ----------
    message : str
    t : float, optional
        Filter time.
    sensor : str, optional
        Sensor(s) of the offending update (None for a prediction; several
        joined by commas).
    nis : float, optional
        Normalized innovation squared of the update (NaN for a prediction).
    bound : float, optional
        The bound it exceeded.

    Attributes
    ----------
    t, sensor, nis, bound
        As above.
    """

    def __init__(self, message: str, *, t: float = np.nan, sensor: str | None = None,
                 nis: float = np.nan, bound: float = np.nan):
        super().__init__(message)
        self.t, self.sensor, self.nis, self.bound = t, sensor, nis, bound


@dataclass(frozen=True)
class Innovation:
    """What one update saw: the innovation, its covariance and its NIS.

    Attributes
    ----------
    t : float
        Time of the update.
    sensors : tuple of str
        The sensors stacked in it.
    nu : ndarray, shape (d,)
        Innovation in the measurements' tangent coordinates.
    S : ndarray, shape (d, d)
        Its predicted covariance ``H P Hᵀ + R``.
    nis : float
        ``νᵀ S⁻¹ ν`` (χ² with ``d`` degrees of freedom for a consistent filter).
    correction : ndarray, shape (nerror,)
        The correction ``δs = Π K ν`` retracted onto the manifold.
    """

    t: float
    sensors: tuple
    nu: NDArray
    S: NDArray
    nis: float
    correction: NDArray

    @property
    def dof(self) -> int:
        """Degrees of freedom of the NIS (the innovation's size)."""
        return len(self.nu)


def project_covariance(P: NDArray, C: NDArray) -> NDArray:
    """``Π P Π`` with ``Π`` the orthogonal projector onto N(C), symmetrized.

    Parameters
    ----------
    P : ndarray, shape (n, n)
    C : ndarray, shape (k, n)
        Constraint rows, linearly independent (``k = 0``: ``P`` is only
        symmetrized).

    Returns
    -------
    ndarray, shape (n, n)

    Examples
    --------
    >>> from ltvgeo.estimation import project_covariance
    >>> P = project_covariance(np.eye(3), np.array([[0.0, 0.0, 1.0]]))
    >>> np.diag(P)
    array([1., 1., 0.])
    """
    return _projected(P, C)[1]


def _projected(P: NDArray, C: NDArray) -> tuple[NDArray | None, NDArray]:
    """``(Π, Π P Π symmetrized)``; ``Π`` is None without constraint rows."""
    Pi, out, info = _kernels.project(np.ascontiguousarray(P, dtype=float),
                                     np.ascontiguousarray(C, dtype=float))
    if info:
        raise _dependent_rows(info)
    return (Pi if C.shape[0] else None), out


def _dependent_rows(info: int) -> np.linalg.LinAlgError:
    return np.linalg.LinAlgError(f"constraint rows are linearly dependent "
                                 f"(CCᵀ not positive definite, info {info})")


def projector(C: NDArray) -> NDArray:
    """Orthogonal projector ``I − Cᵀ(CCᵀ)⁻¹C`` onto N(C) (rows independent)."""
    Pi, info = _kernels.projector(np.ascontiguousarray(C, dtype=float))
    if info:
        raise _dependent_rows(info)
    return Pi


#: truncation tolerance of :func:`expm_series` (relative to ‖exp(M)‖ ≈ 1)
EXPM_TOL = 1e-12


def expm_series(M: NDArray) -> NDArray:
    """``exp(M)`` by its Taylor series for ``‖M‖₁ ≤ 1/2``
    (:func:`~ltvgeo.estimation._kernels.expm_taylor`, truncated at
    ``EXPM_TOL`` relative to ``‖exp(M)‖ ≈ 1``); larger ``M`` go to
    :func:`scipy.linalg.expm` (scaling and squaring)."""
    E, ok = _kernels.expm_taylor(np.ascontiguousarray(M, dtype=float), EXPM_TOL)
    if ok:
        return E
    from scipy.linalg import expm

    return expm(M)


def _psd(M: ArrayLike, name: str, n: int, *, definite: bool = False) -> NDArray:
    """A symmetric positive (semi)definite ``n × n`` matrix (checked)."""
    return _checks.weight(M, name, n, definite=definite)


def _intensity(value: Any, name: str, space) -> NDArray:
    """Process-noise intensity in error coordinates.

    Standard deviations (scalar, or one per error or per velocity entry)
    or a matrix (``nerror`` or ``nvel`` square; ``nvel``: on the velocity
    rows, i.e. acceleration noise).
    """
    ne, nv = space.nerror, space.nvel
    arr = _checks.real_array(value, name, ndim=(0, 1, 2))
    vel = space.error_velocity_indices
    if arr.ndim == 0:
        if arr < 0:
            raise ValueError(f"{name} must be a standard deviation >= 0, got {arr:g}")
        return float(arr) ** 2 * np.eye(ne)
    if arr.ndim == 1:
        if np.any(arr < 0):
            raise ValueError(f"{name} must hold standard deviations >= 0, got {arr}")
        if arr.shape == (ne,):
            return np.diag(arr**2)
        if arr.shape == (nv,):
            Q = np.zeros((ne, ne))
            Q[vel, vel] = arr**2
            return Q
        raise ValueError(f"{name} must hold {ne} (error) or {nv} (velocity) standard "
                         f"deviations, got shape {arr.shape}")
    if arr.shape == (nv, nv) and nv != ne:
        Q = np.zeros((ne, ne))
        Q[np.ix_(vel, vel)] = _psd(arr, name, nv)
        return Q
    return _psd(arr, name, ne)


class VariationEKF:
    """Extended Kalman filter on the plant's manifold from its variation model.

    Parameters
    ----------
    plant : ManifoldSystem
        The plant (any product of ℝⁿ, S², SO(3), S¹ components).
    measurement : Measurement, callable or dict
        A sensor model (:mod:`~ltvgeo.estimation.measurements`), a callable
        ``h(x)`` (a vector sensor named ``"y"``), or a dict of named sensors
        (the keys become their names).
    process_noise : float or array_like
        Intensity ``Q`` of the continuous white process noise in error
        coordinates: standard deviations (a scalar, ``nerror`` of them, or
        ``nvel`` of them for acceleration noise on the velocity rows) or an
        intensity matrix (``nerror`` or ``nvel`` square, symmetric PSD).
    measurement_noise : float, array_like or dict, optional
        Noise of the sensor(s), overriding the models' (a dict by sensor
        name for several): standard deviations (scalar, 1-D) or a
        covariance (2-D, symmetric positive definite), see
        :mod:`~ltvgeo.estimation.measurements`.
    x0 : array_like, shape (nstates,)
        Initial estimate, on the manifold (projected exactly onto it).
    P0 : array_like, shape (nerror, nerror)
        Initial covariance in error coordinates (symmetric PSD; projected
        onto N(C(x0))); a scalar or 1-D array are standard deviations.
    dt : float, optional
        Default step of :meth:`predict`.
    t0 : float, optional
        Initial time (default 0).
    method : str, optional
        Prediction of the estimate: a :class:`~ltvgeo.ManifoldIntegrator`
        method (default ``"rkmk4"``; its first stage reuses the
        linearization's evaluation of the accelerations), or
        ``"taylor2"``: the second-order Lie–Taylor step ``θ = hF + h²/2 JF``
        on the components' group action from that evaluation alone (one
        evaluation of the accelerations per step; local error O(h³);
        time-invariant accelerations only).
    max_step : float, optional
        Largest integration (and linearization) step inside one
        :meth:`predict` (default 0.01 s).
    linearization : {"automatic", "analytic"}, optional
        Covariance model: the complex-step variation model of the plant's
        accelerations (default; any plant), or the plant's own analytic
        ``variation_matrices`` (the paper's plants; equal to round-off).
    max_nis : float or dict, optional
        Divergence bound on the normalized innovation squared of an update
        (per sensor name in a dict); default the χ² quantile of probability
        1e-12 for its size. ``np.inf`` disables the test.

    Attributes
    ----------
    x : ndarray, shape (nstates,)
        The estimate (a copy; on the manifold).
    P : ndarray, shape (nerror, nerror)
        Its error covariance (a copy; symmetric PSD, ``C(x̂) P = 0``).
    t : float
        Filter time.
    sensors : dict of str to Measurement
    plant, space, dt, method, linearization, last_innovation

    Examples
    --------
    A spherical pendulum whose mass position is measured:

    >>> from ltvgeo import SphericalPendulum
    >>> from ltvgeo.estimation import point_position
    >>> sp = SphericalPendulum()
    >>> x0 = np.r_[0.0, 0.0, -1.0, 0.0, 0.0, 0.0]
    >>> ekf = VariationEKF(sp, point_position(sp, {"q": 1.0}), 0.01, 0.02,
    ...                    x0=x0, P0=0.1 * np.eye(6), dt=0.01)
    >>> ekf.predict(np.zeros(3))
    >>> inn = ekf.update(np.array([0.0, 0.05, -1.0]))
    >>> float(np.linalg.norm(ekf.x[:3]))
    1.0
    >>> bool(np.abs(sp.space.constraint(ekf.x) @ ekf.P).max() < 1e-12)
    True
    """

    def __init__(self, plant, measurement, process_noise: ArrayLike,
                 measurement_noise: ArrayLike | Mapping | None = None, *,
                 x0: ArrayLike, P0: ArrayLike, dt: float | None = None,
                 t0: float = 0.0, method: str = "rkmk4", max_step: float = 0.01,
                 linearization: str = "automatic",
                 max_nis: float | Mapping | None = None):
        from ..plant import ManifoldSystem
        from ..simulate import INTEGRATORS, ManifoldIntegrator

        if not isinstance(plant, ManifoldSystem):
            raise TypeError(f"plant must be a ManifoldSystem, got "
                            f"{_checks._show(plant)}")
        self.plant, self.space = plant, plant.space
        space = self.space
        self.method = _checks.choice(method, "method", INTEGRATORS + ("taylor2",))
        self.integrator = ManifoldIntegrator(
            plant, "rkmk4" if method == "taylor2" else method)
        self._acc = self.integrator.acceleration
        self.dt = _checks.positive(dt, "dt", allow_none=True)
        self.max_step = _checks.positive(max_step, "max_step")
        self.t = _checks.real(t0, "t0")
        x0 = space.validate(_checks.real_array(x0, "x0", shape=(space.nstates,),
                                               what=f"a state of {space}"), "x0")
        self._x = space.project(x0, check=False)
        self._Q = _intensity(process_noise, "process_noise", space)
        self._maps = SpaceMaps(space)
        self._ne, self._ushape = space.nerror, (plant.ninputs,)
        self._at: tuple | None = None  # (x, maps at x) of the last estimate
        self._inputs = np.empty((0, plant.ninputs))  # the batch of u (complex step)
        self._stacks: dict[tuple, tuple] = {}  # stacked R by sensors
        self._vel = space.error_velocity_indices
        self._conf = np.setdiff1d(np.arange(space.nerror), self._vel)
        self.sensors = self._bind_sensors(measurement, measurement_noise)
        self._max_nis = self._bounds(max_nis)
        self._chi2: dict[int, float] = {}  # χ² quantiles by degrees of freedom
        self._nis_bounds: dict[tuple, float] = {}  # by (sensors, dof)
        self.linearization = _checks.choice(linearization, "linearization",
                                            ("automatic", "analytic"))
        self._check_model()
        P0 = _checks.real_array(P0, "P0", ndim=(0, 1, 2))
        P0 = _psd(np.diag(np.broadcast_to(P0, (space.nerror,)) ** 2)
                  if P0.ndim < 2 else P0, "P0", space.nerror)
        self._P, self._C, self._Pi = P0, None, None
        self._settle()
        self.last_innovation: Innovation | None = None

    # set-up -------------------------------------------------------------------
    def _bind_sensors(self, measurement, noise) -> dict[str, Measurement]:
        if isinstance(measurement, Mapping):
            sensors = {}
            for key, m in measurement.items():
                if not isinstance(key, str):
                    raise TypeError(f"measurement keys must be sensor names (str), "
                                    f"got {key!r}")
                m = copy.copy(_as_measurement(m, f"measurement[{key!r}]"))
                m.name = key
                sensors[key] = m
            if not sensors:
                raise ValueError("measurement must hold at least one sensor")
        else:
            m = copy.copy(_as_measurement(measurement, "measurement"))
            sensors = {m.name: m}
        if noise is not None and not isinstance(noise, Mapping):
            if len(sensors) > 1:
                raise TypeError("measurement_noise must be a dict by sensor name "
                                f"for several sensors {sorted(sensors)}")
            noise = {next(iter(sensors)): noise}
        noise = dict(noise or {})
        unknown = set(noise) - set(sensors)
        if unknown:
            raise ValueError(f"measurement_noise names unknown sensors "
                             f"{sorted(unknown)}; have {sorted(sensors)}")
        D = self._maps.directions(self._x)
        for key, m in sensors.items():
            m.bind(self.plant, self._x, noise.get(key))
            m.check_analytic(self._x, D)
        return sensors

    def _bounds(self, max_nis) -> dict[str, float | None]:
        """Per-sensor NIS bounds (None: the default χ² quantile)."""
        if isinstance(max_nis, Mapping):
            unknown = set(max_nis) - set(self.sensors)
            if unknown:
                raise ValueError(f"max_nis names unknown sensors {sorted(unknown)}; "
                                 f"have {sorted(self.sensors)}")
            given = dict(max_nis)
        else:
            given = dict.fromkeys(self.sensors, max_nis)
        return {k: _checks.positive(given.get(k), f"max_nis[{k!r}]", finite=False,
                                    allow_none=True) for k in self.sensors}

    def _check_model(self) -> None:
        from ..linearize import variation_matrices

        plant = self.plant
        if self.linearization == "analytic":
            if not callable(getattr(plant, "variation_matrices", None)):
                raise ValueError(f"plant {plant.name!r} has no analytic model "
                                 "(variation_matrices); use linearization='automatic'")
        else:  # the accelerations' analyticity, checked once here
            variation_matrices(plant, self._x, np.zeros(plant.ninputs), self.t)

    # state ----------------------------------------------------------------------
    @property
    def x(self) -> NDArray:
        """The estimate on the manifold (copy)."""
        return self._x.copy()

    @property
    def P(self) -> NDArray:  # noqa: N802
        """The error covariance in error coordinates (copy)."""
        self._settle()
        return self._P.copy()

    def _settle(self) -> None:
        """Project ``P`` onto N(C(x̂)) if a prediction left it pending (and
        keep ``C(x̂)`` and its projector ``Π``)."""
        if self._C is None:
            self._C = self._maps_at(self._x)[2]
            self._Pi, self._P = _projected(self._P, self._C)

    def _maps_at(self, x: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """Directions, kinematic rows and constraint rows at ``x`` (one of the
        filter's own estimates: kept for the next step at the same array)."""
        at = self._at
        if at is None or at[0] is not x:
            at = self._at = (x, *self._maps.at(x))
        return at[1:]

    def _constraint(self, x: NDArray) -> NDArray:
        c = self._maps.constraint
        return np.zeros((0, self.space.nerror)) if c is None else c(x)

    def reset(self, x: ArrayLike, P: ArrayLike, t: float | None = None) -> None:
        """Set the estimate and covariance (checked, projected).

        Parameters
        ----------
        x : array_like, shape (nstates,)
            On the manifold.
        P : array_like, shape (nerror, nerror)
            Symmetric PSD.
        t : float, optional
            New filter time.
        """
        space = self.space
        x = space.validate(_checks.real_array(x, "x", shape=(space.nstates,)), "x")
        self._x = space.project(x, check=False)
        self._P, self._C = _psd(P, "P", space.nerror), None
        self._settle()
        if t is not None:
            self.t = _checks.real(t, "t")

    # prediction ---------------------------------------------------------------
    def linearize(self, x: ArrayLike, u: ArrayLike, t: float | None = None
                  ) -> tuple[NDArray, NDArray]:
        """The variation model's ``A`` about ``(x, u)`` and the accelerations there.

        Automatic: one complex-step evaluation of the accelerations along
        the tangent directions of every error coordinate gives both
        (``Re`` is the value, ``Im/h`` the directional derivatives).

        Parameters
        ----------
        x : array_like, shape (nstates,)
        u : array_like, shape (ninputs,)
        t : float, optional
            Time (default the filter's).

        Returns
        -------
        A : ndarray, shape (nerror, nerror)
        acc : ndarray, shape (nvel,)
        """
        x = np.asarray(x, dtype=float)
        u = np.asarray(u, dtype=float)
        A, acc, _ = self._linearize(x, u, self.t if t is None else t, own=False)
        return A, acc

    def _linearize(self, x, u, t, own=True):
        """:meth:`linearize` and the velocity rows of ``A`` (``own``: ``x`` is
        the filter's estimate, whose space maps are kept)."""
        if self.linearization == "analytic":
            A = np.asarray(self.plant.variation_matrices(x, u)[0], dtype=float)
            return A, np.asarray(self._acc(t, x, u), dtype=float), A[self._vel]
        D, A, _ = self._maps_at(x) if own else self._maps.at(x)
        X = _kernels.complex_points(x, D, _H_CS, 0)
        U = self._inputs
        if U.shape != (len(X), len(u)):
            U = self._inputs = np.empty((len(X), len(u)))
        U[:] = u
        acc = np.asarray(self._acc(t, X, U))
        if acc.dtype != _COMPLEX:  # (a user's plant: one compiled layout)
            acc = np.ascontiguousarray(acc, dtype=_COMPLEX)
        A, Av, a0 = _kernels.assemble_model(A, acc, self._vel, _H_CS)
        return A, a0, Av

    def predict(self, u: ArrayLike, dt: float | None = None) -> None:
        """Propagate the estimate and covariance over ``dt`` with ``u`` held.

        Parameters
        ----------
        u : array_like, shape (ninputs,)
            The plant input applied over the interval.
        dt : float, optional
            Length of the interval (default the filter's ``dt``); split into
            steps of at most ``max_step``, each linearized at its start.

        Raises
        ------
        ValueError
            No ``dt`` given and none set, or a bad ``u``.
        FilterDivergence
            The estimate or covariance became non-finite.
        """
        if dt is None:
            if self.dt is None:
                raise ValueError("predict needs dt (the filter has no default dt)")
            dt = self.dt
        if not (type(dt) is float and 0.0 < dt < math.inf):
            dt = _checks.positive(dt, "dt")
        u = _checks.real_array(u, "u", shape=self._ushape)
        n = max(1, math.ceil(dt / self.max_step - 1e-9))
        h = dt / n
        x, P, Q, t0 = self._x, self._P, self._Q, self.t
        for k in range(n):
            if k:  # long predictions: back onto N(C) between the steps
                P = project_covariance(P, self._constraint(x))
            t = t0 + k * h
            A, acc, Av = self._linearize(x, u, t)
            Pn, ok = _kernels.predict_covariance(A, P, Q, h, EXPM_TOL)
            if not ok:  # a long step: scaling and squaring
                Pn = _kernels.propagate_covariance(expm_series(h * A), A, P, Q, h)
            P = Pn
            x = self._step(t, x, u, h, A, acc, Av)
        if not (_finite(x) and _kernels.all_finite(P)):
            raise FilterDivergence(
                f"the prediction from t = {t0:g} over dt = {dt:g} became "
                "non-finite", t=t0 + dt)
        self._x, self._P, self._C, self.t = x, P, None, t0 + dt

    def _step(self, t, x, u, h, A, acc, Av=None) -> NDArray:
        """The estimate after a step ``h`` (the accelerations at ``x`` and the
        variation model there known; ``Av`` its velocity rows if at hand)."""
        rows = self.space.rows
        y0 = x.tolist()
        if self.method == "taylor2":
            # θ(h) = h F + h²/2 J F: F = (velocities, acc) at x; J F has the
            # accelerations in the configuration rows and (∂acc/∂s) F in the
            # velocity rows (the dexp⁻¹ term vanishes: ad_F F = 0)
            F = np.array(rows.algebra(y0, acc.tolist()))
            th = _kernels.taylor2_increment(
                F, acc, A[self._vel] if Av is None else Av, self._conf, self._vel, h)
            return np.array(rows.renormalize(rows.act(y0, th.tolist())))
        integ = self.integrator
        K = np.empty((integ.tableau.nstages + 1, integ.group.nalg))
        K[0] = integ.group.algebra(y0, acc.tolist())
        y1, _ = integ.attempt(t, h, y0, K, lambda i, ti, yi: u)
        return np.array(y1)

    # update -------------------------------------------------------------------
    def update(self, y: ArrayLike | Mapping, sensor: str | None = None) -> Innovation:
        """Correct the estimate with a measurement.

        Parameters
        ----------
        y : array_like or dict
            The measurement of ``sensor``; or, with ``sensor=None`` and
            several sensors, a dict ``{name: y}`` of the sensors sampled at
            this instant (one stacked update; a sensor left out, or given
            as None, is a missing sample).
        sensor : str, optional
            Name of the sensor (default: the only one).

        Returns
        -------
        Innovation
            Innovation, its covariance and NIS (also ``last_innovation``).

        Raises
        ------
        TypeError, ValueError
            Unknown sensor, a measurement of the wrong shape, non-finite, or
            not in its space (e.g. not a unit vector).
        FilterDivergence
            The NIS exceeds ``max_nis``, ``S`` is not positive definite or
            the result is not finite; the estimate is left unchanged.
        """
        items = self._items(y, sensor)
        if not items:
            raise ValueError("update needs at least one measurement")
        x, P = self._x, self._P
        if self._C is None:  # after a prediction: P onto N(C(x̂)) (Π kept for δs)
            self._settle()
            P = self._P
        Pi = self._Pi
        X = _kernels.complex_points(x, self._maps_at(x)[0], _H_CS, 1)
        names = tuple(m.name for m, _ in items)
        nu, H, R = self._stack(names, items, X)
        ds, S, nis, Pn, info = _kernels.kalman_update(
            P, np.ascontiguousarray(H, dtype=float), R,
            np.ascontiguousarray(nu, dtype=float), _NO_ROWS if Pi is None else Pi)
        if info:
            raise FilterDivergence(
                f"filter diverged at t = {self.t:g}: the innovation covariance of "
                f"{', '.join(names)} is not positive definite", t=self.t,
                sensor=",".join(names))
        inn = Innovation(self.t, names, nu, S, float(nis), ds)
        self._check_nis(inn, items)
        rows = self.space.rows
        xn = np.array(rows.renormalize(rows.retract(x.tolist(), ds.tolist())))
        Cn = self._maps_at(xn)[2]
        Pin, Pn = _projected(Pn, Cn)
        if not (_finite(xn) and _kernels.all_finite(Pn)):
            raise FilterDivergence(f"the update at t = {self.t:g} ({names}) became "
                                   "non-finite", t=self.t, sensor=",".join(names))
        self._x, self._P, self._C, self._Pi = xn, Pn, Cn, Pin
        self.last_innovation = inn
        return inn

    def _stack(self, names, items, X):
        """The stacked innovation, Jacobian and noise covariance of an update
        (the block-diagonal ``R`` kept while the sensors' own are unchanged;
        shipped linear models write into the stack's rows directly)."""
        dims = [m.compiled_dim for m, _ in items]
        if len(items) > 1 and None not in dims:
            k = sum(dims)
            nu, H = np.empty(k), np.empty((k, len(X) - 1))
            Rs, a = [], 0
            for (m, ym), d in zip(items, dims):
                Rs.append(m.linearize_into(X, ym, _H_CS, nu[a:a + d], H[a:a + d]))
                a += d
        else:
            parts = [m.linearize(X, ym, _H_CS) for m, ym in items]
            if len(parts) == 1:
                return parts[0]
            nu = np.concatenate([p[0] for p in parts])
            H = np.concatenate([p[1] for p in parts])
            Rs = [p[2] for p in parts]
        kept = self._stacks.get(names)
        if kept is None or any(a is not b for a, b in zip(kept[0], Rs)):
            kept = self._stacks[names] = (Rs, _block_diag(Rs))
        return nu, H, kept[1]

    def _items(self, y, sensor):
        if sensor is None and isinstance(y, Mapping):
            items = []
            for k, v in y.items():
                if v is not None:
                    m = self._sensor(k)
                    items.append((m, m.check_value(v, f"y[{k!r}]")))
            return items
        if sensor is None:
            if len(self.sensors) > 1:
                raise ValueError(f"update needs sensor= (one of {sorted(self.sensors)})"
                                 " or a dict of measurements")
            sensor = next(iter(self.sensors))
        m = self._sensor(sensor)
        return [(m, m.check_value(y, "y"))]

    def _sensor(self, name) -> Measurement:
        m = self.sensors.get(name) if type(name) is str else None
        if m is not None:
            return m
        if not isinstance(name, str):
            raise TypeError(f"sensor must be a sensor name (str), got "
                            f"{_checks._show(name)}")
        try:
            return self.sensors[name]
        except KeyError:
            raise ValueError(f"unknown sensor {name!r}; have "
                             f"{sorted(self.sensors)}") from None

    def _default_bound(self, dof: int) -> float:
        if dof not in self._chi2:
            from scipy.stats import chi2

            self._chi2[dof] = float(chi2.isf(DIVERGENCE_PROBABILITY, dof))
        return self._chi2[dof]

    def _nis_bound(self, inn: Innovation, items) -> float:
        key = (inn.sensors, inn.dof)
        bound = self._nis_bounds.get(key)
        if bound is None:
            given = [self._max_nis[m.name] for m, _ in items]
            if all(b is None for b in given):  # one tail probability for the stack
                bound = self._default_bound(inn.dof)
            else:
                bound = sum(b if b is not None else self._default_bound(
                    m.space.dim(None)) for b, (m, _) in zip(given, items))
            self._nis_bounds[key] = bound
        return bound

    def _check_nis(self, inn: Innovation, items) -> None:
        bound = self._nis_bound(inn, items)
        if not inn.nis <= bound:
            raise FilterDivergence(
                f"filter diverged at t = {self.t:g}: the innovation of "
                f"{', '.join(inn.sensors)} has NIS = {inn.nis:.4g} > {bound:.4g} "
                f"(χ² with {inn.dof} degrees of freedom; a consistent filter "
                f"exceeds the default bound with probability "
                f"{DIVERGENCE_PROBABILITY:g})",
                t=self.t, sensor=",".join(inn.sensors), nis=inn.nis, bound=bound)

    def __repr__(self) -> str:
        return (f"VariationEKF({self.plant.name!r} on {self.space}, sensors "
                f"{list(self.sensors)}, t={self.t:g})")


def _finite(x: NDArray) -> bool:
    """True when every entry of a small vector is finite (the float-sum test
    of :mod:`ltvgeo._checks`; a sum that overflows gets the full test)."""
    return _checks._all_finite(x) or bool(np.isfinite(x).all())


def _as_measurement(m, name) -> Measurement:
    if isinstance(m, Measurement):
        return m
    if callable(m):
        return Measurement(m)
    raise TypeError(f"{name} must be a Measurement, a callable h(x) or a dict of "
                    f"them, got {_checks._show(m)}")


def _block_diag(blocks) -> NDArray:
    if len(blocks) == 1:
        return blocks[0]
    n = sum(len(b) for b in blocks)
    out = np.zeros((n, n))
    i = 0
    for b in blocks:
        k = len(b)
        out[i:i + k, i:i + k] = b
        i += k
    return out
