"""Output feedback: plant, noisy sensors, the filter and the controller together.

:func:`simulate_output_feedback` runs a sampled-data loop with period
``dt``: at ``t_k`` the controller computes ``u_k`` from the *estimate*
(or, with ``feedback="truth"``, from the true state), held over
``[t_k, t_{k+1}]``; the true plant moves on its manifold
(:class:`~ltvgeo.ManifoldIntegrator`, ``substeps`` steps per period,
optionally kicked by process noise ``x ← retract(x, w)``); the filter
predicts over the period with the same ``u_k``; at ``t_{k+1}`` every
sensor whose sample is due (its period is a multiple of ``dt``) measures
the true state with its own seeded noise and the filter takes them in one
stacked update. The noise streams are spawned from one seed per source
(process noise, each sensor by name), so a run is reproducible and two
filters given the same seed and ``feedback="truth"`` (or no controller)
see exactly the same data.

:class:`EstimationResponse` is a :class:`~ltvgeo.TrackingResponse` of the
truth with the estimate, its covariance, the estimation error, NEES and
NIS and the measurements recorded next to it. :func:`replay` runs another
filter through the data of a response.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _checks
from ..simulate import ManifoldIntegrator, TrackingResponse
from .consistency import nees as _nees
from .filter import FilterDivergence, VariationEKF, _intensity, projector

__all__ = ["simulate_output_feedback", "EstimationResponse", "replay"]

_RATE_RTOL = 1e-9  # a period is a multiple of dt within this relative tolerance


class EstimationResponse(TrackingResponse):
    """A closed-loop response with the filter's estimate next to the truth.

    The :class:`~ltvgeo.TrackingResponse` part (``states``, ``inputs``,
    ``s``, ``metrics``, ``reference``, ``diverged``...) is the *true*
    plant; built by :func:`simulate_output_feedback`.

    Parameters
    ----------
    time, states, inputs, plant
        As for :class:`~ltvgeo.TrackingResponse` (the true states).
    estimate : ndarray, shape (nstates, N)
        The estimate at each sample (after the updates at that time).
    covariance : ndarray, shape (N, nerror, nerror)
        Its error covariance.
    measurements : dict
        Sensor name → ``(times, values)`` with values of shape (N_j, size).
    innovations : list of Innovation
        Every update, in order.
    **kwargs
        Passed to :class:`~ltvgeo.TrackingResponse`.

    Attributes
    ----------
    estimate, covariance, measurements, innovations
        As above.
    estimation_error : ndarray, shape (nerror, N)
        ``error(x, x̂, convention="geodesic")``: the truth relative to the
        estimate, in the plant's error coordinates.
    nees : ndarray, shape (N,)
        Normalized estimation error squared (``nees_dof`` degrees of freedom).
    nees_dof : int
        ``nerror − nconstraint``.
    """

    def __init__(self, time, states, inputs, *, plant, estimate, covariance,
                 measurements, innovations, **kwargs):
        super().__init__(time, states, inputs, plant=plant, **kwargs)
        self.estimate = estimate
        self.covariance = covariance
        self.measurements = measurements
        self.innovations = innovations
        space = plant.space
        X, Xh = np.asarray(states).T, np.asarray(estimate).T
        with np.errstate(invalid="ignore"):
            self.estimation_error = space.error(X, Xh, convention="geodesic",
                                                check=False).T
        self.nees = _nees(space, X, Xh, covariance) if len(time) else np.zeros(0)
        self.nees_dof = space.nerror - space.nconstraint

    @property
    def sigma(self) -> NDArray:
        """Standard deviations ``√diag P`` over time, shape (nerror, N)."""
        return np.sqrt(np.maximum(np.diagonal(self.covariance, axis1=1, axis2=2),
                                  0.0)).T

    def nis(self, sensors: str | tuple | None = None) -> tuple[NDArray, NDArray, int]:
        """Times, NIS values and degrees of freedom of the updates.

        Parameters
        ----------
        sensors : str or tuple of str, optional
            Keep only the updates that stacked exactly these sensors (a
            name, or a tuple of names in the filter's order); default the
            most frequent combination.

        Returns
        -------
        t : ndarray
        nis : ndarray
        dof : int
        """
        if not self.innovations:
            return np.zeros(0), np.zeros(0), 0
        if isinstance(sensors, str):
            sensors = (sensors,)
        if sensors is None:
            combos = [i.sensors for i in self.innovations]
            sensors = max(set(combos), key=combos.count)
        keep = [i for i in self.innovations if i.sensors == tuple(sensors)]
        if not keep:
            raise ValueError(f"no update stacked exactly {tuple(sensors)}; have "
                             f"{sorted({i.sensors for i in self.innovations})}")
        return (np.array([i.t for i in keep]), np.array([i.nis for i in keep]),
                keep[0].dof)

    def estimate_errors(self) -> dict[str, NDArray]:
        """The paper's metrics of the truth against the estimate over time.

        Returns
        -------
        dict of str to ndarray
            E.g. ``psi_R`` (attitude error function of R relative to R̂),
            ``e_q``, ``e_x`` (position error) ..., as
            :meth:`ProductSpace.metrics` (shapes (k, N) and (N,)).
        """
        X, Xh = np.asarray(self.states).T, np.asarray(self.estimate).T
        return {k: (v.T if v.ndim == 2 else v)
                for k, v in self.space.metrics(X, Xh, check=False).items()}


# ----------------------------------------------------------------------------
def _law(controller, plant, reference, grid):
    """``u(k, x)``: the control law on the loop's grid (gains precomputed)."""
    import control

    from ..lqr import FiniteHorizonLQR

    m = plant.ninputs
    lqr = getattr(controller, "lqr", None) if isinstance(
        controller, control.InputOutputSystem) else controller
    if isinstance(lqr, FiniteHorizonLQR) or (
            callable(getattr(lqr, "K", None)) and not callable(lqr)):
        ref = getattr(lqr, "reference", None) or reference
        if ref is None:
            raise ValueError("controller has gains K(t) but no reference: pass "
                             "reference=")
        t1 = lqr.t_span[1] if hasattr(lqr, "t_span") else np.inf
        tk = np.minimum(grid, t1)
        Kt = np.asarray(lqr.K(tk), dtype=float)
        if Kt.shape != (len(grid), m, plant.space.nerror):
            raise ValueError(f"controller.K(t) must return shape (N, {m}, "
                             f"{plant.space.nerror}), got {Kt.shape}")
        ud = np.asarray(ref.input(tk), dtype=float).reshape(len(grid), m)
        xd = np.asarray(ref.state(tk), dtype=float).reshape(len(grid), -1)
        err, xdl = plant.space.rows.error, xd.tolist()

        def gain(k, x):
            return ud[k] - Kt[k] @ np.array(err(x.tolist(), xdl[k]))

        return gain, ref
    if controller is None:
        if reference is None:
            return (lambda k, x: np.zeros(m)), None
        ud = np.asarray(reference.input(grid), dtype=float).reshape(len(grid), m)
        return (lambda k, x: ud[k]), reference
    if isinstance(controller, control.NonlinearIOSystem):
        fn = lambda t, x: controller.output(t, np.zeros(0), x)  # noqa: E731
    elif callable(controller):
        fn = controller
    else:
        raise TypeError("controller must be None, a FiniteHorizonLQR (or its "
                        "controller() system), a static NonlinearIOSystem or a "
                        f"callable u(t, x); got {_checks._show(controller)}")

    def call(k, x):
        u = np.asarray(fn(grid[k], x), dtype=float)
        if u.shape != (m,):
            raise ValueError(f"controller(t, x) must return shape ({m},), got "
                             f"{u.shape}")
        return u

    return call, reference


def _every(period: float | None, dt: float, what: str) -> int:
    if period is None:
        return 1
    k = int(round(period / dt))
    if k < 1 or abs(k * dt - period) > _RATE_RTOL * max(period, dt) * 1e3:
        raise ValueError(
            f"{what} has period {period:g} s, which is not a multiple of the loop "
            f"period dt = {dt:g} s; choose dt = {period:g}/k (e.g. "
            f"{period / max(1, round(period / dt)):g}) or another rate")
    return k


class _Noise:
    """Seeded noise streams: process noise and one per sensor (by name)."""

    def __init__(self, seed, names):
        if isinstance(seed, np.random.SeedSequence):
            ss = seed
        else:
            ss = np.random.SeedSequence(_checks.integer(seed, "seed", lo=0,
                                                        allow_none=True))
        children = ss.spawn(1 + len(names))
        self.process = np.random.default_rng(children[0])
        self.sensor = {n: np.random.default_rng(c)
                       for n, c in zip(sorted(names), children[1:])}


def simulate_output_feedback(
    plant, controller, estimator: VariationEKF, x0: ArrayLike,
    t_span: tuple[float, float] | None = None, *, reference=None, dt: float = 1e-3,
    substeps: int = 1, feedback: str = "estimate",
    process_noise: ArrayLike | None = None, seed: int | None = None,
    method: str = "rkmk4", max_error: float = 1e6, save_every: int = 1,
) -> EstimationResponse:
    """Simulate plant, sensors, filter and controller in a sampled-data loop.

    Parameters
    ----------
    plant : ManifoldSystem
        The true plant (it may differ from the filter's model).
    controller : FiniteHorizonLQR, its ``controller()`` system, callable or None
        ``u = u_d(t) − K(t) error(x̂, x_d(t))`` for a gain table (the
        python-control sign), ``u = controller(t, x̂)`` for a callable,
        ``u_d(t)`` (or zero without a reference) for None.
    estimator : VariationEKF
        The filter with its sensors (a sensor without a rate is sampled
        every ``dt``); its time must be ``t_span[0]``. It is not changed
        (the run uses a copy).
    x0 : array_like, shape (nstates,)
        True initial state (the filter starts from its own estimate).
    t_span : (float, float), optional
        Default: the controller's horizon, else the reference's.
    reference : Reference-like, optional
        What the tracking errors are measured against (default the
        controller's reference).
    dt : float, optional
        Loop period: control, prediction and output sample (default 1 ms).
        Every sensor period must be a multiple of it.
    substeps : int, optional
        Integration steps of the true plant per period.
    feedback : {"estimate", "truth"}, optional
        What the controller sees. With ``"truth"`` the data do not depend
        on the filter (for comparing filters on the same data).
    process_noise : float or array_like, optional
        Intensity of white process noise kicking the truth after every
        period (same forms as the filter's ``process_noise``).
    seed : int, optional
        Seed of the process and sensor noise.
    method : str, optional
        Integrator of the truth.
    max_error : float, optional
        Divergence threshold on the tracking error ‖s‖.
    save_every : int, optional
        Keep every ``save_every``-th period (the last is always kept).

    Returns
    -------
    EstimationResponse
        A filter divergence (:class:`FilterDivergence`) or a diverging truth
        stops the run: ``diverged``, ``diverged_time`` and
        ``diverged_cause`` report it.

    Raises
    ------
    TypeError, ValueError
        Bad arguments; a sensor period that is not a multiple of ``dt``; a
        filter for another plant or starting at another time.
    """
    from ..plant import ManifoldSystem

    if not isinstance(plant, ManifoldSystem):
        raise TypeError(f"plant must be a ManifoldSystem, got {_checks._show(plant)}")
    if not isinstance(estimator, VariationEKF):
        raise TypeError(f"estimator must be a VariationEKF, got "
                        f"{_checks._show(estimator)}")
    space = plant.space
    if estimator.space.state_labels != space.state_labels:
        raise ValueError(f"estimator is for {estimator.space}, plant {plant.name!r} "
                         f"is on {space}")
    feedback = _checks.choice(feedback, "feedback", ("estimate", "truth"))
    dt = _checks.positive(dt, "dt")
    substeps = _checks.integer(substeps, "substeps", lo=1)
    save_every = _checks.integer(save_every, "save_every", lo=1)
    max_error = _checks.positive(max_error, "max_error", finite=False)
    t0, t1 = _span(t_span, controller, reference)
    if abs(estimator.t - t0) > 1e-9 * max(1.0, abs(t0)):
        raise ValueError(f"estimator time {estimator.t:g} must be t_span[0] = {t0:g} "
                         "(build it with t0=, or reset())")
    nsteps = max(1, int(round((t1 - t0) / dt)))
    if abs(nsteps * dt - (t1 - t0)) > 1e-9 * max(1.0, t1 - t0):
        raise ValueError(f"the horizon {t1 - t0:g} s must be a multiple of dt = {dt:g}")
    grid = t0 + dt * np.arange(nsteps + 1)
    law, law_ref = _law(controller, plant, reference, grid)
    reference = reference if reference is not None else law_ref
    every = {k: _every(m.period, dt, f"sensor {k!r}")
             for k, m in estimator.sensors.items()}
    x = space.project(space.validate(_checks.real_array(
        x0, "x0", shape=(space.nstates,)), "x0"))
    Qw = None if process_noise is None else _intensity(process_noise,
                                                       "process_noise", space)
    noise = _Noise(seed, list(estimator.sensors))
    run = _Run(plant, ManifoldIntegrator(plant, method), copy.copy(estimator),
               law, every, noise, Qw, feedback == "estimate")
    run.go(x, grid, substeps, reference, max_error, save_every)
    return run.response(reference, dt)


def _span(t_span, controller, reference):
    if t_span is not None:
        return _checks.span(t_span, "t_span")
    for obj in (getattr(controller, "lqr", controller), reference):
        span = getattr(obj, "t_span", None)
        if span is not None:
            return _checks.span(span, "t_span")
    raise ValueError("t_span is required without a controller horizon or reference")


class _Run:
    """The loop's state and records."""

    def __init__(self, plant, integ, ekf, law, every, noise, Qw, use_estimate):
        self.plant, self.integ, self.ekf, self.law = plant, integ, ekf, law
        self.every, self.noise, self.Qw = every, noise, Qw
        if Qw is not None:  # a factor L Lᵀ = Q (Q is only semidefinite)
            lam, V = np.linalg.eigh(Qw)
            self.Lw = V * np.sqrt(np.maximum(lam, 0.0))
        self.use_estimate = use_estimate
        self.T, self.X, self.U, self.Xh, self.P = [], [], [], [], []
        self.meas = {k: ([], []) for k in every}
        self.innovations = []
        self.diverged, self.cause, self.t_div = False, "", np.nan

    def _kick(self, x, h):
        """Process noise over a period: ``retract(x, w)``, ``w = √h Π L z``
        (``L Lᵀ = Q``, ``Π`` onto N(C(x)): covariance ``h Π Q Π``)."""
        w = np.sqrt(h) * (self.Lw @ self.noise.process.standard_normal(len(self.Lw)))
        C = self.ekf._constraint(x)
        if C.shape[0]:
            w = projector(C) @ w
        rows = self.plant.space.rows
        return np.array(rows.renormalize(rows.retract(x.tolist(), w.tolist())))

    def _save(self, t, x, u):
        self.T.append(t)
        self.X.append(x)
        self.U.append(u)
        self.Xh.append(self.ekf._x)
        self.P.append(self.ekf.P)  # (settled: on N(C(x̂)) also between updates)

    def go(self, x, grid, substeps, reference, max_error, save_every):
        ekf = self.ekf
        dt = grid[1] - grid[0]
        h = dt / substeps
        n = len(grid) - 1
        xd = None if reference is None else np.asarray(
            reference.state(grid), dtype=float).reshape(len(grid), -1)
        u = self.law(0, ekf._x if self.use_estimate else x)
        self._save(grid[0], x, u)
        for k in range(n):
            t = grid[k]
            for j in range(substeps):
                x = self.integ.step(t + j * h, x, u, h)
            if self.Qw is not None:
                x = self._kick(x, dt)
            try:
                ekf.predict(u, dt)
                ekf.t = grid[k + 1]  # (no drift of the filter clock)
                due = {name: self.ekf.sensors[name].sample(x, self.noise.sensor[name])
                       for name, e in self.every.items() if (k + 1) % e == 0}
                if due:
                    for name, y in due.items():
                        self.meas[name][0].append(grid[k + 1])
                        self.meas[name][1].append(y)
                    self.innovations.append(ekf.update(due))
            except FilterDivergence as exc:
                self._stop(grid[k + 1], x, u, f"filter: {exc}")
                return
            bad = self._truth_diverged(x, None if xd is None else xd[k + 1], max_error)
            if bad:
                self._stop(grid[k + 1], x, u, bad)
                return
            if k + 1 < n:
                try:
                    u = self.law(k + 1, ekf._x if self.use_estimate else x)
                except (ArithmeticError, np.linalg.LinAlgError) as exc:
                    self._stop(grid[k + 1], x, u, f"controller: {exc}")
                    return
            if (k + 1) % save_every == 0 or k + 1 == n:
                self._save(grid[k + 1], x, u)

    def _truth_diverged(self, x, xd, max_error) -> str:
        if not np.isfinite(x).all():
            return "the true state became non-finite"
        if xd is not None:
            s = self.plant.space.rows.error(x.tolist(), xd.tolist())
            ns = float(np.sqrt(sum(v * v for v in s)))
            if not ns <= max_error:
                return f"tracking error ‖s‖ = {ns:.3g} > max_error = {max_error:g}"
        return ""

    def _stop(self, t, x, u, cause):
        self.diverged, self.cause, self.t_div = True, cause, t
        if np.isfinite(x).all() and np.isfinite(self.ekf._x).all():
            self._save(t, x, u)

    def response(self, reference, dt) -> EstimationResponse:
        plant, space = self.plant, self.plant.space
        t = np.array(self.T)
        X, U, Xh = np.array(self.X), np.array(self.U), np.array(self.Xh)
        kw = {}
        if reference is not None:
            xr = np.asarray(reference.state(t), dtype=float).reshape(len(t), -1)
            ur = np.asarray(reference.input(t), dtype=float).reshape(len(t), -1)
            kw = dict(reference=reference, reference_states=xr.T,
                      reference_inputs=ur.T, s=space.error(X, xr, check=False).T,
                      metrics={k: (v.T if v.ndim == 2 else v)
                               for k, v in space.metrics(X, xr, check=False).items()})
        meas = {k: (np.array(v[0]), np.array(v[1]).reshape(len(v[0]), -1))
                for k, v in self.meas.items()}
        return EstimationResponse(
            t, X.T, U.T, plant=plant, estimate=Xh.T, covariance=np.array(self.P),
            measurements=meas, innovations=self.innovations,
            diverged=self.diverged, diverged_time=self.t_div,
            diverged_cause=self.cause, method=self.integ.method, dt=dt,
            sample_time=dt, **kw)


def replay(estimator, response: EstimationResponse, *,
           callback: Callable[[float, Any], None] | None = None) -> dict[str, NDArray]:
    """Run a filter through the inputs and measurements of a response.

    The filter predicts over each sample interval with the recorded input
    and takes the recorded measurements of that instant in one update,
    as :func:`simulate_output_feedback` does. The response must have been
    saved at every period (``save_every=1``).

    Parameters
    ----------
    estimator : VariationEKF or compatible
        Anything with ``predict(u, dt)``, ``update(dict)`` and ``x``, ``P``
        (e.g. another filter); it is advanced in place.
    response : EstimationResponse
    callback : callable, optional
        ``callback(t, estimator)`` after each sample.

    Returns
    -------
    dict
        ``"time"`` (N,), ``"estimate"`` (N, n) and ``"covariance"`` (N, ...):
        the estimator's ``x`` and ``P`` after each sample; stops early at a
        :class:`FilterDivergence` (``"diverged"``: the time, else NaN).
    """
    t = np.asarray(response.time)
    U = np.asarray(response.inputs).T
    index = {}
    for name, (tm, vals) in response.measurements.items():
        for tk, y in zip(tm, vals):
            index.setdefault(round(float(tk), 9), {})[name] = y
    out_x, out_P, div = [estimator.x], [estimator.P], np.nan
    for k in range(len(t) - 1):
        try:
            estimator.predict(U[k], t[k + 1] - t[k])
            due = index.get(round(float(t[k + 1]), 9))
            if due:
                estimator.update(due)
        except (FilterDivergence, np.linalg.LinAlgError, FloatingPointError):
            div = float(t[k + 1])
            break
        out_x.append(estimator.x)
        out_P.append(estimator.P)
        if callback is not None:
            callback(float(t[k + 1]), estimator)
    n = len(out_x)
    return {"time": t[:n], "estimate": np.array(out_x), "covariance": np.array(out_P),
            "diverged": div}
