"""Monte Carlo studies of a closed loop: :func:`monte_carlo` and its result.

Each trial is a closed-loop run (:func:`ltvgeo.simulate`'s plan, checked
once) from its own initial state, with its own plant parameters,
disturbance and measurement-noise stream. Trials run in chunks, each one
vectorized batch, on an engine (:mod:`ltvgeo.studies.engines`); a run keeps
only the reductions a study needs (:mod:`ltvgeo.simulate.summary`), with
the definitions of :class:`~ltvgeo.TrackingResponse`: the three outcome
words of :meth:`~ltvgeo.TrackingResponse.outcome`, final and largest metric
magnitudes, settling times.

Reproducibility: trial ``k``'s noise stream is
``SeedSequence(entropy, spawn_key=(k, 0))`` and a parameter sampler draws
trial ``k``'s parameters from ``SeedSequence(entropy, spawn_key=(k, 1))``,
with ``entropy`` the study's ``seed`` (drawn from the operating system if
omitted and stored in :attr:`MonteCarloResult.entropy`). A trial's results
depend on nothing else: the same seed gives the same study bit for bit
whatever the engine and the chunk size, and ``simulate(plant, controller,
result.initial_states[k], params=result.params[k],
seed=result.noise_seed(k))`` repeats trial ``k``. (Bit for bit unless the
study's fixed steps take sub-steps: the study runs on one grid, which
covers the closed loops of its fastest trials, while a single run's grid
covers its own; the two then agree to the fixed step's accuracy.)
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _checks as ck
from ..simulate.api import RunPlan
from ..simulate.api import initial_states as checked_states
from ..simulate.response import headline_metrics, outcome_words, thresholds
from .engines import Chunk, check_engine, run_chunks, workers

__all__ = ["monte_carlo", "MonteCarloResult", "StudySummary", "per_trial"]

#: simulate() options a study passes on
_OPTIONS = ("dt", "method", "rtol", "atol", "max_step", "max_steps", "reference_dt",
            "sample_time", "convention", "max_error", "vectorized", "input_limits",
            "x0_tol")
#: largest default chunk (members of one vectorized batch)
MAX_CHUNK = 1000


class per_trial:  # noqa: N801 - a marker, used like a function
    """Mark a controller factory: every trial gets a fresh controller.

    For stateful controllers (a model-predictive controller with a warm
    start, an observer-based law) that neither serve a whole batch nor may
    carry state from one trial to the next: ``factory(k)`` builds trial
    ``k``'s controller, and the trials run one at a time (each a batch of
    one; chunks still spread over the engine's workers).

    Parameters
    ----------
    factory : callable
        ``factory(k) -> controller`` for trial index ``k``.

    Examples
    --------
    >>> make = per_trial(lambda k: (lambda t, x: np.zeros(3)))
    >>> make.factory(0)(0.0, None)
    array([0., 0., 0.])
    """

    def __init__(self, factory: Callable[[int], Any]):
        self.factory = ck.function(factory, "factory", "factory(k)")


@dataclass
class Job:
    """What every chunk of a study shares: the run plan and the thresholds."""

    plan: RunPlan | None
    tol: dict | None
    factory: Any = None
    plan_args: tuple = ()
    plan_kwargs: dict | None = None

    def single(self, k: int, chunk: Chunk):
        """Trial ``chunk.start + k`` alone, with its own controller."""
        from .engines import Chunk as C
        from .engines import run_chunk

        ctrl = chunk.controllers[k]
        plan = RunPlan(self.plan_args[0], ctrl, *self.plan_args[1:],
                       member_params=None if chunk.params is None
                       else chunk.params[k : k + 1], **self.plan_kwargs)
        one = C(chunk.start + k, chunk.x0[k : k + 1],
                None if chunk.seeds is None else chunk.seeds[k : k + 1],
                None if chunk.params is None else chunk.params[k : k + 1],
                None if chunk.disturbances is None else chunk.disturbances[k : k + 1])
        return run_chunk(Job(plan, self.tol), one)


def monte_carlo(
    plant,
    controller,
    initial_states: ArrayLike,
    t_span: tuple[float, float] | None = None,
    *,
    reference=None,
    params: Sequence[dict] | Callable[[np.random.Generator], dict] | None = None,
    disturbance: Callable | Sequence[Callable] | None = None,
    measurement_noise: ArrayLike | None = None,
    seed: int | None = None,
    engine=None,
    chunk_size: int | None = None,
    progress: bool = True,
    tol: dict[str, float] | None = None,
    save_every: int = 1,
    **options,
) -> MonteCarloResult:
    """Run a closed loop from many initial states (and parameters) at once.

    Parameters
    ----------
    plant : ManifoldSystem
    controller : FiniteHorizonLQR, NonlinearIOSystem, callable, None or per_trial
        As for :func:`ltvgeo.simulate`. A stateful controller that cannot
        serve a whole batch (the MPC of :func:`ltvgeo.variation_mpc`) is
        passed as ``per_trial(factory)``: a fresh controller per trial,
        trials one at a time.
    initial_states : array_like, shape (n, nstates)
        One initial state per trial (on the manifold; see
        :func:`sample_states`).
    t_span : (float, float), optional
        Horizon (default: the controller's, else the reference's).
    reference : Reference-like, optional
        What the errors are measured against (default: the controller's).
    params : sequence of dict or callable, optional
        Plant parameter overrides per trial: ``n`` dicts, or a sampler
        ``params(rng) -> dict`` called once per trial with that trial's
        generator (e.g. ``lambda rng: {"mL": 0.087 * rng.uniform(0.8,
        1.2)}``). Checked like the plant's own. The paper's plants take a
        batch's parameters in one vectorized call; other plants are then
        evaluated member by member. With a fixed-step method the sub-step
        plan (``substeps`` of :func:`ltvgeo.simulate`) covers the two
        trials whose closed loop is fastest, compared at 9 times (one
        model evaluation per trial).
    disturbance : callable or sequence of callable, optional
        ``d(t, x)`` added to the plant input (see :func:`ltvgeo.simulate`),
        one for all trials or one per trial (evaluated member by member).
    measurement_noise : float or array_like, optional
        Standard deviations of the noise the controller sees (see
        :func:`ltvgeo.simulate`); each trial has its own stream.
    seed : int, optional
        Entropy of the noise streams and of a parameter sampler (module
        docstring); default: fresh entropy, stored in the result.
    engine : None, "processes" or dask.distributed.Client, optional
        Where the chunks run (:mod:`ltvgeo.studies.engines`).
    chunk_size : int, optional
        Trials per vectorized batch. Default: all trials in process (at
        most 1000 per batch), else about two chunks per worker.
    progress : bool, optional
        Show a tqdm bar over the trials (default True).
    tol : dict, optional
        Thresholds of "converged" and of the settling times, overriding
        :data:`~ltvgeo.simulate.CONVERGED_TOL`.
    save_every : int, optional
        Reduce every ``save_every``-th step (the first and last always):
        the resolution of the settling times and of the largest errors.
    **options
        Options of :func:`ltvgeo.simulate`: ``dt``, ``method``, ``rtol``,
        ``atol``, ``max_step``, ``max_steps``, ``reference_dt``,
        ``sample_time``, ``convention``, ``max_error``, ``vectorized``,
        ``input_limits``, ``x0_tol``. With an adaptive ``method`` the
        members of a chunk share one step sequence (the largest error
        decides), so results then depend on the chunking: pass
        ``chunk_size=1`` for per-trial step control.

    Returns
    -------
    MonteCarloResult

    Raises
    ------
    TypeError
        Unknown options, or arguments of the wrong kind.
    ValueError
        Initial states off the manifold, bad parameters, and what
        :func:`ltvgeo.simulate` refuses.

    Examples
    --------
    A damped rigid body on SO(3) from random attitudes:

    >>> from ltvgeo import ProductSpace, SO3, ManifoldSystem, Reference
    >>> body = ManifoldSystem(ProductSpace([SO3("R")]),
    ...                       lambda t, x, u, p: u, inputs=3, vectorized=True)
    >>> rest = Reference(lambda t: np.r_[np.eye(3).ravel(), np.zeros(3)],
    ...                  lambda t: np.zeros(3), (0.0, 5.0))
    >>> X0 = sample_states(body.space, rest.state(0.0), 20, {"R": 2.0}, seed=1)
    >>> def pd(t, x):
    ...     R = x[..., :9].reshape(x.shape[:-1] + (3, 3))
    ...     e = 0.5 * np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2]
    ...                         - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    ...     return -4.0 * e - 3.0 * x[..., 9:]
    >>> res = monte_carlo(body, pd, X0, reference=rest, dt=0.01, progress=False)
    >>> int(res.converged.sum()), res.n_trials
    (20, 20)
    """
    ck.no_unknown({k: v for k, v in options.items() if k not in _OPTIONS},
                  "monte_carlo")
    engine = check_engine(engine)
    initial_states = ck.real_array(initial_states, "initial_states", finite=False)
    if np.ndim(initial_states) != 2:
        raise ValueError(f"initial_states must have shape (n, {plant.nstates}), got "
                         f"{np.shape(initial_states)}")
    X0, _ = checked_states(plant, initial_states, options.pop("x0_tol", 1e-9))
    n = len(X0)
    entropy = np.random.SeedSequence(seed).entropy if seed is None else \
        ck.integer(seed, "seed", lo=0)
    trial_params = _trial_params(params, n, entropy)
    dists = None
    if disturbance is not None and not callable(disturbance):
        dists = _one_per_trial(disturbance, "disturbance", n, "callable",
                               "a callable d(t, x) or one per trial")
        for k, d in enumerate(dists):
            ck.function(d, f"disturbance[{k}]", "d(t, x)")
    kw = dict(reference=reference, measurement_noise=measurement_noise,
              disturbance=disturbance if callable(disturbance) else None,
              save_every=ck.integer(save_every, "save_every", lo=1), **options)
    factory = controller.factory if isinstance(controller, per_trial) else None
    seeds = [np.random.SeedSequence(entropy, spawn_key=(k, 0)) for k in range(n)] \
        if measurement_noise is not None else None
    if factory is None:
        plan = RunPlan(plant, controller, t_span, member_params=trial_params, **kw)
        if engine is not None:
            plan.freeze()
        job = Job(plan, tol)
    else:
        plan = RunPlan(plant, factory(0), t_span, **kw)  # checks, the horizon
        job = Job(plan, tol, factory, (plant, t_span), kw)
    thresholds(tol)  # (checked before any run)
    size = _chunk_size(chunk_size, n, engine)
    chunks = [Chunk(a, X0[a : a + size],
                    None if seeds is None else seeds[a : a + size],
                    None if trial_params is None else trial_params[a : a + size],
                    None if dists is None else dists[a : a + size],
                    None if factory is None else [factory(k) for k in
                                                  range(a, min(n, a + size))])
              for a in range(0, n, size)]
    bar = _bar(ck.boolean(progress, "progress"), n)
    try:
        results = run_chunks(job, chunks, engine, bar)
    finally:
        if bar is not None:
            bar.close()
    return MonteCarloResult._from_chunks(
        results, plant=plant, plan=plan, initial_states=X0, params=trial_params,
        entropy=entropy, tol=tol, noise=measurement_noise is not None)


def _one_per_trial(value, name: str, n: int, each: str, expected: str) -> list:
    """``value`` as a list of ``n`` entries, one per trial (checked)."""
    if isinstance(value, (str, bytes)) or not np.iterable(value):
        raise TypeError(f"{name} must be {expected}, got {ck._show(value)}")
    out = list(value)
    if len(out) != n:
        raise ValueError(f"{name} must have one {each} per trial ({n}), got "
                         f"{len(out)}")
    return out


def _trial_params(params, n, entropy):
    if params is None:
        return None
    if callable(params):
        out = [params(np.random.default_rng(np.random.SeedSequence(
            entropy, spawn_key=(k, 1)))) for k in range(n)]
    elif isinstance(params, dict):
        raise TypeError("params must be a sequence of dicts (one per trial) or a "
                        "sampler params(rng) -> dict; for one set for all trials "
                        "build the plant with it")
    else:
        out = _one_per_trial(params, "params", n, "dict", "a sequence of dicts "
                             "(one per trial) or a sampler params(rng) -> dict")
    for k, p in enumerate(out):
        if not isinstance(p, dict):
            raise TypeError(f"params[{k}] must be a dict, got {type(p).__name__}")
    return out


def _chunk_size(size, n, engine) -> int:
    if size is not None:
        return ck.integer(size, "chunk_size", lo=1)
    if engine is None:
        return min(n, MAX_CHUNK)
    return max(1, min(MAX_CHUNK, math.ceil(n / (2 * workers(engine)))))


def _bar(on: bool, n: int):
    if not on:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=n, desc="monte_carlo", unit="trial", leave=False,
                bar_format="{l_bar}{bar}| {n:.0f}/{total} trials [{elapsed}<"
                           "{remaining}]")


def wilson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k / n``.

    Parameters
    ----------
    k, n : int
        Successes and trials.
    confidence : float, optional
        Two-sided level (default 0.95).

    Returns
    -------
    (float, float)
    """
    from scipy.stats import norm

    if n == 0:
        return (0.0, 1.0)
    z = float(norm.ppf(0.5 + confidence / 2))
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    # (at k = 0 and k = n the bound is exactly 0 and 1; round-off aside)
    return (0.0 if k == 0 else max(0.0, mid - half),
            1.0 if k == n else min(1.0, mid + half))


@dataclass
class StudySummary:
    """Success rate with its confidence interval, outcome counts and quantiles.

    Attributes
    ----------
    n_trials : int
    counts : dict of str to int
        Trials per outcome word.
    success_rate : float
        Fraction of converged trials.
    interval : (float, float)
        Wilson score interval of the success rate at ``confidence``.
    confidence : float
    quantiles : dict of str to dict of float to float
        Quantiles (``levels``) of the final errors of the converged and
        not-converged trials (diverged ones have none), and of the settling
        time of the converged trials.
    levels : tuple of float
    """

    n_trials: int
    counts: dict
    success_rate: float
    interval: tuple
    confidence: float
    quantiles: dict
    levels: tuple

    def __str__(self) -> str:
        lo, hi = self.interval
        lines = [f"{self.n_trials} trials: " + ", ".join(
                     f"{v} {k}" for k, v in self.counts.items()),
                 f"success rate {self.success_rate:.3f} "
                 f"({100 * self.confidence:g} % interval {lo:.3f} ... {hi:.3f})",
                 "quantiles " + " ".join(f"{q:>10g}" for q in self.levels)]
        for k, qs in self.quantiles.items():
            lines.append(f"  {k:<14}" + " ".join(f"{v:10.3g}" for v in qs.values()))
        return "\n".join(lines)


class MonteCarloResult:
    """The per-trial results of :func:`monte_carlo`.

    Built by :func:`monte_carlo` (keyword arguments only).

    Parameters
    ----------
    plant : ManifoldSystem
        The plant (its name, space and input labels are kept).
    t_span : (float, float)
    initial_states : ndarray
    params : list of dict or None
    entropy : int
    tol : dict or None
    outcome : ndarray of str
    diverged_at : ndarray
    diverged_cause : list of str
    initial_errors, final_errors, max_errors : dict
    settling_times : dict
    max_inputs : ndarray
    noise : bool, optional
        Whether the study had measurement noise.

    Attributes
    ----------
    n_trials : int
    initial_states : ndarray, shape (n, nstates)
    params : list of dict or None
        The parameter overrides of each trial.
    entropy : int
        The study's seed (see the module docstring).
    outcome : ndarray of str, shape (n,)
        ``"converged"``, ``"not converged"`` or ``"diverged"``
        (:meth:`ltvgeo.TrackingResponse.outcome`).
    converged, diverged : ndarray of bool, shape (n,)
    diverged_at : ndarray, shape (n,)
        Time of divergence (NaN if none).
    diverged_cause : list of str
        Why each diverged trial stopped ('' for the others).
    initial_errors, final_errors, max_errors : dict of str to ndarray
        Magnitudes of the paper's metrics (keys as in
        :attr:`ltvgeo.TrackingResponse.metrics`; norms of vector errors)
        at the start, at the end (NaN for a diverged trial), and the
        largest over the run (up to divergence).
    settling_time : ndarray, shape (n,)
        Time from which every headline metric stays below its threshold
        (``inf`` if not by the end).
    settling_times : dict of str to ndarray
        The same per headline metric.
    max_inputs : ndarray, shape (n, ninputs)
        Largest applied ``|u|`` per input.
    headline : list of str
        The metrics that decide "converged".
    t_span : (float, float)
    tol : dict
        Thresholds used.
    """

    def __init__(self, *, plant, t_span, initial_states, params, entropy, tol,
                 outcome, diverged_at, diverged_cause, initial_errors, final_errors,
                 max_errors, settling_times, max_inputs, noise=False):
        self.plant_name = plant.name
        self.space = plant.space
        self.input_labels = list(plant.input_labels)
        self.t_span = t_span
        self.initial_states = initial_states
        self.params = params
        self.entropy = entropy
        self.tol = thresholds(tol)
        self.outcome = outcome
        self.diverged_at = diverged_at
        self.diverged_cause = diverged_cause
        self.initial_errors = initial_errors
        self.final_errors = final_errors
        self.max_errors = max_errors
        self.settling_times = settling_times
        self.max_inputs = max_inputs
        self.headline = [k for k, _ in headline_metrics(plant.space)]
        self._noise = noise

    @classmethod
    def _from_chunks(cls, results, *, plant, plan, initial_states, params, entropy,
                     tol, noise):
        results = sorted(results, key=lambda r: r.start)

        def cat(name):
            vals = [getattr(r.summary, name) for r in results]
            if isinstance(vals[0], dict):
                return {k: np.concatenate([v[k] for v in vals]) for k in vals[0]}
            return np.concatenate(vals)

        div = np.concatenate([r.diverged for r in results])
        final = cat("final")
        words = outcome_words(plant.space, div, final, cat("s0"), cat("s1"), tol)
        cause = [c for r in results for c in r.diverged_cause]
        cause = [c.split(": ", 1)[1] if c.startswith("member ") else c for c in cause]
        st = plan.settings
        return cls(plant=plant, t_span=(st.t0, st.t1), initial_states=initial_states,
                   params=params, entropy=entropy, tol=tol, outcome=words,
                   diverged_at=np.concatenate([r.diverged_time for r in results]),
                   diverged_cause=cause, initial_errors=cat("initial"),
                   final_errors=final, max_errors=cat("max"),
                   settling_times=cat("settling"), max_inputs=cat("max_input"),
                   noise=noise)

    # ---------------------------------------------------------------------
    @property
    def n_trials(self) -> int:
        """Number of trials."""
        return len(self.outcome)

    @property
    def converged(self) -> NDArray:
        """Whether each trial converged."""
        return self.outcome == "converged"

    @property
    def diverged(self) -> NDArray:
        """Whether each trial diverged."""
        return self.outcome == "diverged"

    @property
    def settling_time(self) -> NDArray:
        """Time from which every headline metric stays below its threshold."""
        if not self.settling_times:
            return np.full(self.n_trials, np.inf)
        return np.max(np.stack(list(self.settling_times.values())), axis=0)

    def noise_seed(self, k: int) -> np.random.SeedSequence:
        """The noise seed of trial ``k`` (pass it as ``simulate(..., seed=)``).

        Parameters
        ----------
        k : int

        Returns
        -------
        numpy.random.SeedSequence
        """
        k = ck.integer(k, "k", lo=0, hi=self.n_trials - 1)
        return np.random.SeedSequence(self.entropy, spawn_key=(k, 0))

    def summary(self, confidence: float = 0.95,
                levels: Sequence[float] = (0.05, 0.5, 0.95)) -> StudySummary:
        """Success rate with a confidence interval, counts and quantiles.

        Parameters
        ----------
        confidence : float, optional
            Level of the Wilson score interval (default 0.95).
        levels : sequence of float, optional
            Quantile levels (default 5 %, 50 %, 95 %).

        Returns
        -------
        StudySummary
        """
        confidence = ck.real(confidence, "confidence", lo=0.0, hi=1.0, lo_open=True,
                             hi_open=True)
        levels = tuple(float(ck.fraction(q, "levels")) for q in levels)
        counts = {w: int(np.sum(self.outcome == w))
                  for w in ("converged", "not converged", "diverged")}
        k, n = counts["converged"], self.n_trials
        finite = ~self.diverged
        quant = {}
        for key in self.final_errors:
            v = self.final_errors[key][finite]
            quant[f"final {key}"] = _quantiles(v, levels)
        quant["settling time"] = _quantiles(self.settling_time[self.converged], levels)
        return StudySummary(n, counts, k / n if n else 0.0,
                            wilson_interval(k, n, confidence), confidence, quant,
                            levels)

    def to_pandas(self):
        """One row per trial: outcome, times, errors, parameters.

        Returns
        -------
        pandas.DataFrame
            Columns ``outcome``, ``converged``, ``diverged_at``,
            ``settling_time``, ``initial <metric>``, ``final <metric>``,
            ``max <metric>``, ``max |<input>|`` and one per parameter.

        Raises
        ------
        ImportError
            If pandas is not installed (``pip install "ltvgeo[pandas]"``).
        """
        try:
            import pandas as pd
        except ImportError:
            raise ImportError('to_pandas() needs pandas: pip install '
                              '"ltvgeo[pandas]"') from None
        cols = {"outcome": self.outcome, "converged": self.converged,
                "diverged_at": self.diverged_at, "settling_time": self.settling_time}
        for name, d in (("initial", self.initial_errors), ("final", self.final_errors),
                        ("max", self.max_errors)):
            cols.update({f"{name} {k}": v for k, v in d.items()})
        cols.update({f"max |{lab}|": self.max_inputs[:, i]
                     for i, lab in enumerate(self.input_labels)})
        if self.params:
            keys = sorted({k for p in self.params for k in p})
            for key in keys:
                vals = [p.get(key, np.nan) for p in self.params]
                if all(np.ndim(v) == 0 for v in vals):
                    cols[key] = np.asarray(vals, dtype=float)
                else:
                    cols[key] = vals
        return pd.DataFrame(cols, index=pd.RangeIndex(self.n_trials, name="trial"))

    def plot(self, x: str | None = None, y: str | None = None, **kwargs):
        """Success map over the initial errors, and histograms of the final errors.

        See :func:`ltvgeo.plotting.plot_study`.

        Parameters
        ----------
        x, y : str, optional
            Metrics of the initial errors on the map's axes (default: the
            first two headline metrics, or the first one against the
            trial index).
        **kwargs
            Passed on to :func:`ltvgeo.plotting.plot_study`.

        Returns
        -------
        control.ControlPlot
        """
        from ..plotting import plot_study

        return plot_study(self, x=x, y=y, **kwargs)

    def __str__(self) -> str:
        return (f"MonteCarloResult of {self.plant_name!r} on {self.space}, "
                f"t in [{self.t_span[0]:g}, {self.t_span[1]:g}]\n"
                + str(self.summary()))

    __repr__ = object.__repr__


def _quantiles(v, levels) -> dict:
    v = np.asarray(v, dtype=float)
    v = v[np.isfinite(v)]
    if not len(v):
        return {q: np.nan for q in levels}
    return dict(zip(levels, np.quantile(v, levels).tolist()))
