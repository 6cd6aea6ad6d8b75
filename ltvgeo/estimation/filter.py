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
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _checks
from .measurements import Measurement

__all__ = ["VariationEKF", "FilterDivergence", "Innovation", "project_covariance"]

#: probability of the χ² tail beyond the default divergence bound on the NIS
DIVERGENCE_PROBABILITY = 1e-12
_PSD_TOL = 1e-10  # relative eigenvalue tolerance of the PSD checks


class FilterDivergence(RuntimeError):
    """The filter diverged: an implausible innovation or a non-finite state.

    Attributes
    ----------
    t : float
        Filter time.
    sensor : str or None
        Sensor(s) of the offending update (None for a prediction).
    nis : float
        Normalized innovation squared of the update (NaN for a prediction).
    bound : float
        The bound it exceeded.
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
    """

    t: float
    sensors: tuple
    nu: NDArray
    S: NDArray

    @property
    def nis(self) -> float:
        """Normalized innovation squared ``νᵀ S⁻¹ ν``."""
        return float(self.nu @ np.linalg.solve(self.S, self.nu))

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
        Constraint rows (``k = 0``: ``P`` symmetrized only).

    Returns
    -------
    ndarray, shape (n, n)

    Examples
    --------
    >>> P = project_covariance(np.eye(3), np.array([[0.0, 0.0, 1.0]]))
    >>> np.diag(P)
    array([1., 1., 0.])
    """
    if C.shape[0]:
        Pi = projector(C)
        P = Pi @ P @ Pi
    return 0.5 * (P + P.T)


def projector(C: NDArray) -> NDArray:
    """Orthogonal projector ``I − Cᵀ(CCᵀ)⁻¹C`` onto N(C) (C of full row rank)."""
    return np.eye(C.shape[1]) - C.T @ np.linalg.solve(C @ C.T, C)


def expm_series(M: NDArray) -> NDArray:
    """``exp(M)`` by its Taylor series, for ``‖M‖₁ ≤ 1/2`` (else scipy's expm).

    The terms are summed until one is below ``eps ‖sum‖`` (at most 30 for
    ``‖M‖₁ ≤ 1/2``): the truncation error is then below round-off.
    """
    norm = float(np.abs(M).sum(axis=0).max())
    if norm > 0.5:
        from scipy.linalg import expm

        return expm(M)
    out = np.eye(len(M)) + M
    term = M
    for k in range(2, 31):
        term = term @ M / k
        out += term
        if float(np.abs(term).max()) <= 1e-17:
            break
    return out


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


class Directions:
    """Tangent vectors ``T(x) e_k`` of every error coordinate, fast.

    The push-forward ``tangent(x, s)`` of the components is affine in ``x``
    for fixed ``s`` (``s``, ``ξ × q``, ``R ξ̂``): the map is tabulated once
    as ``T(x) e_k = M_k x + c_k`` and checked against ``space.tangent`` at
    a random state; if it is not affine, ``space.tangent`` is called.

    Parameters
    ----------
    space : ProductSpace
    """

    def __init__(self, space):
        self.space = space
        n, ne = space.nstates, space.nerror
        E = np.eye(ne)
        c = space.tangent(np.zeros(n), E)  # (ne, n)
        cols = space.tangent(np.eye(n)[:, None, :], E[None])  # (n, ne, n)
        self.M = np.moveaxis(cols - c, 0, -1).reshape(ne * n, n)  # [k, i] x [j]
        self.c = c.reshape(-1)
        x = np.random.default_rng(0).normal(size=n)
        self.affine = bool(np.allclose(self(x), space.tangent(x, E), rtol=1e-13,
                                       atol=1e-13))

    def __call__(self, x: NDArray) -> NDArray:
        """Directions at ``x``: shape (nerror, nstates)."""
        ne, n = self.space.nerror, self.space.nstates
        if getattr(self, "affine", True):
            return (self.M @ x + self.c).reshape(ne, n)
        return self.space.tangent(x, np.eye(ne))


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
        Integrator of the prediction (:class:`~ltvgeo.ManifoldIntegrator`
        methods; default ``"rkmk4"``).
    max_step : float, optional
        Largest integration (and linearization) step inside one
        :meth:`predict` (default 0.01 s).
    linearization : {"automatic", "analytic"}, optional
        Covariance model: the complex-step variation model of the plant's
        accelerations (any plant), or the plant's own analytic
        ``variation_matrices`` (the paper's plants; equal to round-off).
        Default: analytic when the plant has one, else automatic.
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
    plant, space, dt, last_innovation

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
                 linearization: str | None = None,
                 max_nis: float | Mapping | None = None):
        from ..plant import ManifoldSystem
        from ..simulate import ManifoldIntegrator

        if not isinstance(plant, ManifoldSystem):
            raise TypeError(f"plant must be a ManifoldSystem, got "
                            f"{_checks._show(plant)}")
        self.plant, self.space = plant, plant.space
        space = self.space
        self.integrator = ManifoldIntegrator(plant, method)
        self._acc = self.integrator.acceleration
        self.dt = _checks.positive(dt, "dt", allow_none=True)
        self.max_step = _checks.positive(max_step, "max_step")
        self.t = _checks.real(t0, "t0")
        x0 = space.validate(_checks.real_array(x0, "x0", shape=(space.nstates,),
                                               what=f"a state of {space}"), "x0")
        self._x = space.project(x0)
        self._Q = _intensity(process_noise, "process_noise", space)
        self._directions = Directions(space)
        self.sensors = self._bind_sensors(measurement, measurement_noise)
        self._max_nis = self._bounds(max_nis)
        self._model = self._linearization(linearization)
        P0 = _checks.real_array(P0, "P0", ndim=(0, 1, 2))
        P0 = _psd(np.diag(np.broadcast_to(P0, (space.nerror,)) ** 2)
                  if P0.ndim < 2 else P0, "P0", space.nerror)
        self._C = space.constraint(self._x)
        self._P = project_covariance(P0, self._C)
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
        D = self._directions(self._x)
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

    def _linearization(self, kind):
        from ..linearize import variation_matrices

        plant = self.plant
        has = callable(getattr(plant, "variation_matrices", None))
        if kind is None:
            kind = "analytic" if has else "automatic"
        self.linearization = _checks.choice(kind, "linearization",
                                            ("automatic", "analytic"))
        if kind == "analytic":
            if not has:
                raise ValueError(f"plant {plant.name!r} has no analytic model "
                                 "(variation_matrices); use linearization='automatic'")
            return lambda t, x, u: plant.variation_matrices(x, u)[0]
        # the analyticity of the accelerations is checked once, here
        variation_matrices(plant, self._x, np.zeros(plant.ninputs), self.t)
        return lambda t, x, u: variation_matrices(plant, x, u, t, check=False)[0]

    # state ----------------------------------------------------------------------
    @property
    def x(self) -> NDArray:
        """The estimate on the manifold (copy)."""
        return self._x.copy()

    @property
    def P(self) -> NDArray:  # noqa: N802
        """The error covariance in error coordinates (copy)."""
        return self._P.copy()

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
        self._x = space.project(x)
        self._C = space.constraint(self._x)
        self._P = project_covariance(_psd(P, "P", space.nerror), self._C)
        if t is not None:
            self.t = _checks.real(t, "t")

    # prediction ---------------------------------------------------------------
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
        dt = _checks.positive(dt, "dt")
        u = _checks.real_array(u, "u", shape=(self.plant.ninputs,))
        n = max(1, int(np.ceil(dt / self.max_step - 1e-9)))
        h = dt / n
        x, P, t = self._x, self._P, self.t
        Pi = projector(self._C) if self._C.shape[0] else None
        for k in range(n):
            A = np.asarray(self._model(t, x, u), dtype=float)
            Phi = expm_series(h * A)
            Q = self._Q if Pi is None else Pi @ self._Q @ Pi
            AQ = A @ Q
            P = Phi @ P @ Phi.T + h * Q + (0.5 * h * h) * (AQ + AQ.T)
            x = self.integrator.step(t, x, u, h)
            t = self.t + (k + 1) * h
            C = self.space.constraint(x)
            if C.shape[0]:
                Pi = projector(C)
                P = Pi @ P @ Pi
            P = 0.5 * (P + P.T)
        if not (np.isfinite(x).all() and np.isfinite(P).all()):
            raise FilterDivergence(
                f"the prediction from t = {self.t:g} over dt = {dt:g} became "
                "non-finite", t=t)
        self._x, self._P, self._C, self.t = x, P, C, t

    # update -------------------------------------------------------------------
    def update(self, y: ArrayLike | Mapping, sensor: str | None = None) -> Innovation:
        """Correct the estimate with a measurement.

        Parameters
        ----------
        y : array_like or dict
            The measurement of ``sensor``; or, with ``sensor=None`` and
            several sensors, a dict ``{name: y}`` of the sensors sampled at
            this instant (one stacked update; a sensor left out is a missing
            sample).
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
            The NIS exceeds ``max_nis`` or the result is not finite; the
            estimate is left unchanged.
        """
        items = self._items(y, sensor)
        if not items:
            raise ValueError("update needs at least one measurement")
        x, P = self._x, self._P
        D = self._directions(x)
        nus, Hs, Rs = [], [], []
        for m, ym in items:
            yhat = m.predict(x)
            nus.append(np.asarray(m.space.innovation(ym, yhat), dtype=float))
            Hs.append(m.jacobian(x, D, yhat))
            Rs.append(m.covariance(yhat))
        nu = np.concatenate(nus)
        H = np.concatenate(Hs)
        R = _block_diag(Rs)
        PHt = P @ H.T
        S = H @ PHt + R
        S = 0.5 * (S + S.T)
        inn = Innovation(self.t, tuple(m.name for m, _ in items), nu, S)
        self._check_nis(inn, items)
        K = np.linalg.solve(S, PHt.T).T
        ds = K @ nu
        if self._C.shape[0]:
            ds = projector(self._C) @ ds
        rows = self.space.rows
        xn = np.array(rows.renormalize(rows.retract(x.tolist(), ds.tolist())))
        IKH = np.eye(len(P)) - K @ H
        Pn = IKH @ P @ IKH.T + K @ R @ K.T
        Cn = self.space.constraint(xn)
        Pn = project_covariance(Pn, Cn)
        if not (np.isfinite(xn).all() and np.isfinite(Pn).all()):
            raise FilterDivergence(f"the update at t = {self.t:g} ({inn.sensors}) "
                                   "became non-finite", t=self.t,
                                   sensor=",".join(inn.sensors))
        self._x, self._P, self._C = xn, Pn, Cn
        self.last_innovation = inn
        return inn

    def _items(self, y, sensor):
        if sensor is None and isinstance(y, Mapping):
            return [(self._sensor(k), self._sensor(k).check_value(v, f"y[{k!r}]"))
                    for k, v in y.items() if v is not None]
        if sensor is None:
            if len(self.sensors) > 1:
                raise ValueError(f"update needs sensor= (one of {sorted(self.sensors)})"
                                 " or a dict of measurements")
            sensor = next(iter(self.sensors))
        m = self._sensor(sensor)
        return [(m, m.check_value(y, "y"))]

    def _sensor(self, name) -> Measurement:
        if not isinstance(name, str):
            raise TypeError(f"sensor must be a sensor name (str), got "
                            f"{_checks._show(name)}")
        try:
            return self.sensors[name]
        except KeyError:
            raise ValueError(f"unknown sensor {name!r}; have "
                             f"{sorted(self.sensors)}") from None

    def _check_nis(self, inn: Innovation, items) -> None:
        from scipy.stats import chi2

        given = [self._max_nis[m.name] for m, _ in items]
        if all(b is None for b in given):  # one tail probability for the stack
            bound = float(chi2.isf(DIVERGENCE_PROBABILITY, inn.dof))
        else:
            bound = sum(b if b is not None else float(chi2.isf(
                DIVERGENCE_PROBABILITY, m.space.dim(m.predict(self._x))))
                for b, (m, _) in zip(given, items))
        nis = inn.nis
        if not nis <= bound:
            raise FilterDivergence(
                f"filter diverged at t = {self.t:g}: the innovation of "
                f"{', '.join(inn.sensors)} has NIS = {nis:.4g} > {bound:.4g} "
                f"(χ² with {inn.dof} degrees of freedom; a consistent filter "
                f"exceeds the default bound with probability "
                f"{DIVERGENCE_PROBABILITY:g})",
                t=self.t, sensor=",".join(inn.sensors), nis=nis, bound=bound)

    def __repr__(self) -> str:
        return (f"VariationEKF({self.plant.name!r} on {self.space}, sensors "
                f"{list(self.sensors)}, t={self.t:g})")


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
    from scipy.linalg import block_diag

    return block_diag(*blocks)
