"""The result of a closed-loop simulation: :class:`TrackingResponse`.

A :class:`control.TimeResponseData` carrying the sampled reference, the
error state ``s``, the paper's metrics (from the components:
:meth:`ltvgeo.ProductSpace.metrics`), the divergence report and the
package's three outcome words. :func:`build_response` assembles one from
the stepping loop's samples.
"""

from __future__ import annotations

import warnings
from collections import namedtuple

import control
import numpy as np
from numpy.typing import NDArray

from .. import _checks as ck

__all__ = ["TrackingResponse", "CONVERGED_TOL"]

#: Final-error thresholds of a "converged" run (:meth:`TrackingResponse.outcome`):
#: the paper's Ψ ≤ 1e-3 on S² and SO(3), 1 cm on Euclidean positions.
#: (the S¹ component's Ψ likewise).
CONVERGED_TOL = {"psi_R": 1e-3, "psi_q": 1e-3, "e_x": 1e-2, "psi_theta": 1e-3}

def thresholds(tol: dict[str, float] | None = None) -> dict[str, float]:
    """:data:`CONVERGED_TOL` with the overrides ``tol`` (checked)."""
    out = dict(CONVERGED_TOL)
    if tol is not None:
        if not isinstance(tol, dict):
            raise TypeError(f"tol must be a dict of thresholds, got {tol!r}")
        unknown = set(tol) - set(CONVERGED_TOL)
        if unknown:
            raise ValueError(f"tol has unknown metrics {sorted(unknown)}; "
                             f"expected keys among {sorted(CONVERGED_TOL)}")
        out.update({k: ck.positive(v, f"tol[{k!r}]") for k, v in tol.items()})
    return out


def headline_metrics(space) -> list[tuple[str, str]]:
    """``(key, generic name)`` of the metrics that decide "converged"."""
    return [(pub, key) for i, key, pub in space.metric_keys()
            if key == space.components[i].headline_metric and key in CONVERGED_TOL]


def outcome_words(space, diverged, finals, s0=None, s1=None, tol=None) -> NDArray:
    """The three outcome words (:meth:`TrackingResponse.outcome`), from the
    final headline metrics ``finals`` (keys of :func:`headline_metrics`) and
    the first and last ``‖s‖`` (None without a reference)."""
    th = thresholds(tol)
    ok = np.ones(np.shape(diverged), bool)
    with np.errstate(invalid="ignore"):
        for pub, key in headline_metrics(space):
            if pub in finals:
                ok &= np.asarray(finals[pub]) <= th[key]
        if s0 is not None:
            # (a floor of √eps: a run started on the reference may end at
            # round-off above its zero initial error)
            ok &= np.asarray(s1) <= np.maximum(s0, 1.5e-8)
    return np.where(np.asarray(diverged), "diverged",
                    np.where(ok, "converged", "not converged"))


#: What a response needs of its plant (also rebuilt from a response).
_PlantInfo = namedtuple("_PlantInfo", "space state_labels input_labels name params")


class TrackingResponse(control.TimeResponseData):
    """Closed-loop response on the manifold with its tracking errors.

    A :class:`control.TimeResponseData` whose outputs and states are the
    plant state and whose inputs are the applied inputs, labelled with the
    plant's signal names. For a batch of ``B`` initial conditions it is a
    multi-trace response (arrays indexed by signal, trace, time). Built by
    :func:`simulate`.

    Parameters
    ----------
    time : ndarray, shape (N,)
    states : ndarray, shape (nstates, N) or (nstates, B, N)
    inputs : ndarray, shape (ninputs, N) or (ninputs, B, N)
    plant : ManifoldSystem
        Source of the labels, the space, the name and the parameters.
    reference : Reference-like, optional
    reference_states, reference_inputs : ndarray, optional
        x_d, u_d sampled on ``time``, shapes (nstates, N), (ninputs, N).
    s : ndarray, optional
    metrics : dict, optional
    diverged, diverged_time, diverged_cause : optional
    convention, method, dt, sample_time, nsteps : optional
        Settings of the run.
    batch : bool, optional
        Whether the data are multi-trace.
    title : str, optional
    stats : dict, optional
        Integrator statistics (adaptive methods).

    Attributes
    ----------
    reference : control.TimeResponseData or None
        The reference sampled on :attr:`time` (``.states`` = x_d, ``.inputs``
        = u_d); its attribute ``source`` is the reference object.
    s : ndarray, shape (nerror, N) or (nerror, B, N), or None
        Error state ``space.error(x, x_d, convention=...)``.
    error_labels : list of str
        Names of the rows of ``s``.
    metrics : dict of str to ndarray
        The paper's errors: ``e_R``, ``e_Omega`` (eq. (2): ``Ω − RᵀR_dΩ_d``),
        ``psi_R`` for SO(3) components; ``e_q``, ``e_omega`` (eq. (4):
        ``ω + q̂²ω_d``), ``psi_q`` for S²; ``e_x``, ``e_v`` for ℝⁿ. Vectors
        have shape (3, N) (or (3, B, N)), Ψ shape (N,) (or (B, N)). If the
        space has several components of one kind, the keys get the
        component name appended, e.g. ``e_q_q1``, ``psi_q_q2``.
    diverged : bool or ndarray of bool, shape (B,)
        Whether the run (each member) stopped early.
    diverged_time : float or ndarray
        Time at which divergence was detected (NaN if it was not).
    diverged_cause : str or list of str
        Readable cause ('' if the run did not diverge).
    space : ProductSpace
    convention : str
        Error map used for ``s`` and by gain-scheduled controllers.
    method, dt, sample_time : str, float, float or None
        Integrator settings actually used (``dt``: the mean step of an
        adaptive method).
    stats : dict
        Adaptive methods: ``nsteps`` (accepted), ``nrejected``, ``nfev``
        (plant evaluations), ``min_step``, ``max_step``. Fixed-step methods
        that took sub-steps (``substeps`` of :func:`ltvgeo.simulate`):
        ``nsteps`` (steps of ``dt``), ``nsubsteps`` (integrator steps added
        by splitting them) and ``substeps_from`` (the start of the first
        split step); empty otherwise.
    """

    def __init__(self, time, states, inputs, *, plant, reference=None,
                 reference_states=None, reference_inputs=None, s=None,
                 metrics=None, diverged=False, diverged_time=np.nan,
                 diverged_cause="", convention="consistent", method="rkmk4",
                 dt=None, sample_time=None, nsteps=None, batch=False, title=None,
                 stats=None):
        self._plant = _PlantInfo(plant.space, list(plant.state_labels),
                                 list(plant.input_labels), plant.name,
                                 dict(plant.params or {}))
        super().__init__(
            time, states, states=states, inputs=inputs,
            output_labels=plant.state_labels, state_labels=plant.state_labels,
            input_labels=plant.input_labels, issiso=False, multi_trace=batch,
            trace_labels=[f"x0[{b}]" for b in range(np.shape(states)[1])]
            if batch else None,
            trace_types=[None] * np.shape(states)[1] if batch else None,
            sysname=plant.name, params=dict(plant.params or {}), title=title,
            success=not np.any(diverged),
            message=None if not np.any(diverged) else "; ".join(
                c for c in np.atleast_1d(diverged_cause) if c),
        )
        self.space = plant.space
        self.batch = bool(batch)
        self.error_labels = plant.space.error_labels
        self.s = s
        self.metrics = metrics if metrics is not None else {}
        self.diverged = diverged
        self.diverged_time = diverged_time
        self.diverged_cause = diverged_cause
        self.convention = convention
        self.method = method
        self.dt = dt
        self.sample_time = sample_time
        self.nsteps = nsteps
        self.stats = dict(stats) if stats is not None else {}
        if reference_states is not None:
            self.reference = control.TimeResponseData(
                time, reference_states, states=reference_states,
                inputs=reference_inputs, output_labels=plant.state_labels,
                state_labels=plant.state_labels, input_labels=plant.input_labels,
                issiso=False, sysname="reference")
            self.reference.source = reference
        else:
            self.reference = None

    # -----------------------------------------------------------------------
    @property
    def x_d(self) -> NDArray | None:
        """Reference states on :attr:`time`, shape (nstates, N)."""
        return None if self.reference is None else self.reference.x

    @property
    def u_d(self) -> NDArray | None:
        """Reference inputs on :attr:`time`, shape (ninputs, N)."""
        return None if self.reference is None else self.reference.u

    def metric_component(self, metric: str) -> str:
        """Name of the space component a metric belongs to.

        Parameters
        ----------
        metric : str
            A key of :attr:`metrics`.

        Returns
        -------
        str
            The component's configuration name (e.g. ``"q"``, ``"R"``).
        """
        for i, _key, pub in self.space.metric_keys():
            if pub == metric:
                return self.space.components[i].name
        raise KeyError(f"unknown metric {metric!r}; have {sorted(self.metrics)}")

    def metric_norm(self, metric: str) -> NDArray:
        """Magnitude of a metric over time: the Euclidean norm of a vector
        metric (or of ``"s"``), the value of a Ψ.

        Parameters
        ----------
        metric : str
            A key of :attr:`metrics`, or ``"s"`` for the whole error state.

        Returns
        -------
        ndarray, shape (N,) or (B, N)
        """
        if metric == "s":
            if self.s is None:
                raise ValueError("this response has no reference, hence no s")
            val = self.s
        elif metric in self.metrics:
            val = self.metrics[metric]
        else:
            raise KeyError(f"unknown metric {metric!r}; have "
                           f"{sorted(self.metrics) + ['s']}")
        if metric.startswith("psi"):
            return np.abs(val)
        with np.errstate(invalid="ignore"):
            return np.sqrt(np.sum(val * val, axis=0))

    def settling_time(self, metric: str, below: float) -> float | NDArray:
        """Time after which a metric's magnitude stays below a threshold.

        Parameters
        ----------
        metric : str
            A key of :attr:`metrics` (vector metrics use their Euclidean
            norm), or ``"s"`` for the error state.
        below : float
            Threshold.

        Returns
        -------
        float or ndarray, shape (B,)
            The first sample time from which on all samples are below
            ``below``; ``inf`` if the last sample is not (never settled
            within the simulated horizon, or the run diverged).
        """
        v = self.metric_norm(metric)
        with np.errstate(invalid="ignore"):
            ok = v < below  # NaN (after divergence) counts as not below
        # index of the first sample of the final all-True run
        rev = np.flip(ok, axis=-1)
        nbad_tail = np.argmin(rev, axis=-1)  # number of trailing True samples
        all_ok = rev.all(axis=-1)
        ntrue = np.where(all_ok, ok.shape[-1], nbad_tail)
        idx = ok.shape[-1] - ntrue
        t = np.where(ntrue > 0, self.t[np.minimum(idx, len(self.t) - 1)], np.inf)
        return float(t) if np.ndim(t) == 0 else t

    def final_errors(self) -> dict[str, float | NDArray]:
        """Magnitude of every metric at the last sample (per member).

        Returns
        -------
        dict of str to float or ndarray
            Metric name → final magnitude (Euclidean norm for vector
            metrics): a float for a single run, an array of shape (B,) for a
            batch.
        """
        out = {}
        for k in self.metrics:
            v = self.metric_norm(k)[..., -1]
            out[k] = float(v) if np.ndim(v) == 0 else v
        return out

    def member(self, b: int) -> TrackingResponse:
        """The single-run response of member ``b`` of a batch.

        Parameters
        ----------
        b : int
            Member index (negative indices count from the end).

        Returns
        -------
        TrackingResponse
            With the member's states, inputs, error state, metrics and
            divergence report, on the batch's time samples (NaN after the
            member's divergence, as in the batch).

        Raises
        ------
        ValueError
            If the response is not a batch or ``b`` is out of range.
        """
        from .._checks import integer

        if not self.batch:
            raise ValueError("member() needs a batch response (x0 of shape (B, n))")
        B = self.ntraces
        b = integer(b, "b", lo=-B, hi=B - 1) % B
        st, u = np.asarray(self.states)[:, b], np.asarray(self.inputs)[:, b]
        ref = self.reference
        return TrackingResponse(
            self.time, st, u, plant=self._plant,
            reference=None if ref is None else ref.source,
            reference_states=None if ref is None else ref.x,
            reference_inputs=None if ref is None else ref.u,
            s=None if self.s is None else self.s[:, b],
            metrics={k: np.asarray(v)[..., b, :] for k, v in self.metrics.items()},
            diverged=bool(self.diverged[b]),
            diverged_time=float(self.diverged_time[b]),
            diverged_cause=self.diverged_cause[b], convention=self.convention,
            method=self.method, dt=self.dt, sample_time=self.sample_time,
            nsteps=self.nsteps, batch=False, stats=self.stats)

    def outcome(self, tol: dict[str, float] | None = None) -> str | NDArray:
        """The run's outcome in the package's three words.

        ``"diverged"``
            The run stopped early: the state became non-finite, the error
            norm exceeded ``max_error``, or the adaptive step collapsed
            (:attr:`diverged_cause` says which, and when).
        ``"converged"``
            It ran to the end, every headline metric (Ψ of each S² and SO(3)
            component, ``‖e_x‖`` of each Euclidean one) ends below its
            threshold in :data:`CONVERGED_TOL` (or ``tol``), and the error
            state ends no larger than it began (``‖s(T)‖ ≤ ‖s(0)‖``).
        ``"not converged"``
            Anything else: bounded, but not (yet) at the reference.

        Parameters
        ----------
        tol : dict of str to float, optional
            Thresholds overriding :data:`CONVERGED_TOL`, keyed by the generic
            metric name (``"psi_R"``, ``"psi_q"``, ``"e_x"``).

        Returns
        -------
        str, or ndarray of str of shape (B,) for a batch
        """
        if not self.metrics:
            finals, s0, s1 = {}, None, None
        else:
            with np.errstate(invalid="ignore"):
                finals = {pub: self.metric_norm(pub)[..., -1]
                          for pub, _ in headline_metrics(self.space)}
            s0 = s1 = None
            if self.s is not None:
                ns = self.metric_norm("s")
                s0, s1 = ns[..., 0], ns[..., -1]
        words = outcome_words(self.space, self.diverged, finals, s0, s1, tol)
        return str(words) if words.ndim == 0 else words

    @property
    def converged(self) -> bool | NDArray:
        """Whether :meth:`outcome` is ``"converged"`` (per member)."""
        out = np.asarray(self.outcome()) == "converged"
        return bool(out) if out.ndim == 0 else out

    def plot(self, kind: str = "errors", **kwargs):
        """Plot the response, as python-control's ``TimeResponseData.plot``.

        The figure is made with pyplot (``plt.show()``, ``plt.savefig()``
        work), ``ax=`` draws into given axes, and the result is a
        :class:`control.ControlPlot`; see :func:`ltvgeo.plotting.plot_response`.

        Parameters
        ----------
        kind : {"errors", "states"}, optional
            ``"errors"``: the paper's error components and Ψ versus time
            (:func:`ltvgeo.plotting.plot_errors`); ``"states"``:
            python-control's time-response plot of states and inputs.
        **kwargs
            Passed on to the plotting function.

        Returns
        -------
        control.ControlPlot
        """
        from ..plotting import plot_response

        return plot_response(self, kind, **kwargs)

    def __str__(self) -> str:
        t0, t1 = (self.t[0], self.t[-1]) if len(self.t) else (np.nan, np.nan)
        B = f", {self.ntraces} members" if self.batch else ""
        lines = [
            f"TrackingResponse of {self.sysname!r} on {self.space}{B}",
            f"  t in [{t0:g}, {t1:g}], {len(self.t)} samples, method={self.method}, "
            f"dt={self.dt:g}" + (f", sample_time={self.sample_time:g}"
                                 if self.sample_time else "")
            + f", error map: {self.convention}",
        ]
        if self.batch:
            words = self.outcome()
            lines.append("  outcome: " + ", ".join(
                f"{int(np.sum(words == w))} {w}"
                for w in ("converged", "not converged", "diverged")))
        elif self.diverged:
            lines.append(f"  outcome: diverged at t = {self.diverged_time:g}: "
                         f"{self.diverged_cause}")
        else:
            lines.append(f"  outcome: {self.outcome()}")
        if self.metrics:
            lines.append(f"  {'metric':<12} {'initial':>11} {'final':>11} "
                         f"{'max':>11}")
            for k in self.metrics:
                v = self.metric_norm(k)
                with np.errstate(invalid="ignore"), warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    if self.batch:  # worst member
                        v = np.nanmax(v, axis=0)
                    vmax = np.nanmax(v) if np.isfinite(v).any() else np.nan
                lines.append(f"  {k:<12} {v[0]:11.4g} {v[-1]:11.4g} {vmax:11.4g}")
        return "\n".join(lines)

    __repr__ = object.__repr__




def build_response(plant, result, *, reference=None, convention="consistent",
                   method="rkmk4", dt=None, sample_time=None, batch=False,
                   grid_reference=None) -> TrackingResponse:
    """A :class:`TrackingResponse` from the stepping loop's samples.

    A diverged single run is truncated at its last valid state (appended if
    it is not a sample); a batch keeps the NaN padding of diverged members.
    The reference is evaluated at the output times in one vectorized call
    (or read from ``grid_reference``, a ``(times, x_d)`` pair already
    evaluated on a grid containing them, with ``u_d`` or None). ``dt`` is
    the fixed step; adaptive runs report their mean step.
    """
    t, X, U = result.t, result.X, result.U
    last_t, last_x, last_u = result.last
    div = result.diverged
    if not batch:
        if div[0]:
            t, X, U = _truncate(t, X[0], U[0], last_t[0], last_x[0], last_u[0])
        states, inputs = X[0].T, U[0].T
    else:
        if div.all() and len(t):  # nothing ran to the end: cut the time axis
            alive = np.isfinite(X).all(axis=2).any(axis=0)
            cut = int(np.flatnonzero(alive)[-1]) + 1 if alive.any() else 1
            t, X, U = t[:cut], X[:, :cut], U[:, :cut]
        states, inputs = np.moveaxis(X, 2, 0), np.moveaxis(U, 2, 0)
    xr = ur = s = metrics = None
    if reference is not None:
        n, m = plant.nstates, plant.ninputs
        ug = None
        if grid_reference is not None and len(t):
            tg, xg, ug = grid_reference
            idx = np.clip(np.searchsorted(tg, t - 1e-12 * max(1.0, abs(t[-1]))),
                          0, len(tg) - 1)
            xr = xg[idx]
            ug = None if ug is None else ug[idx]
        else:
            xr = np.asarray(reference.state(t), dtype=float).reshape(len(t), n)
        ur = ug if ug is not None else np.asarray(
            reference.input(t), dtype=float).reshape(len(t), m)
        xs = np.moveaxis(states, 0, -1)  # (..., N, n)
        space = plant.space
        with np.errstate(invalid="ignore"):
            s = np.moveaxis(space.error(xs, xr, convention=convention,
                                         check=False), -1, 0)
            metrics = {k: (np.moveaxis(v, -1, 0) if v.ndim == xs.ndim else v)
                       for k, v in space.metrics(xs, xr, check=False).items()}
        xr, ur = xr.T, ur.T
    stats = result.stats
    nsteps = result.nsteps
    if "nrejected" in stats:  # adaptive: the mean step
        dt = (t[-1] - t[0]) / max(1, nsteps) if len(t) else np.nan
    if batch:
        dv, dvt, dvc = div.copy(), result.diverged_time, result.diverged_cause
    else:
        dv, dvt, dvc = (bool(div[0]), float(result.diverged_time[0]),
                        result.diverged_cause[0])
    return TrackingResponse(
        t, states, inputs, plant=plant, reference=reference, reference_states=xr,
        reference_inputs=ur, s=s, metrics=metrics, diverged=dv, diverged_time=dvt,
        diverged_cause=dvc, convention=convention, method=method, dt=float(dt),
        sample_time=sample_time, nsteps=nsteps, batch=batch, stats=stats)


def _truncate(t, X, U, t_last, x_last, u_last):
    """A diverged single run up to its last valid state (no NaN left)."""
    keep = (t <= t_last + 1e-12 * max(1.0, abs(t_last))) & np.isfinite(X).all(axis=1)
    t, X, U = t[keep], X[keep], U[keep]
    if not len(t) or t[-1] < t_last:
        u = u_last if u_last is not None and np.isfinite(u_last).all() else (
            U[-1] if len(U) else np.zeros(U.shape[-1]))
        t, X, U = np.r_[t, t_last], np.vstack([X, x_last]), np.vstack([U, u])
    U = np.where(np.isfinite(U), U, 0.0)  # u at the detection time not computed
    return t, X[None], U[None]
