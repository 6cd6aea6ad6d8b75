"""``simulate``: closed-loop simulation of a plant on its manifold.

The entry point checks its arguments, turns the controller into a law
(:mod:`.laws`), builds the integrator (:mod:`.integrator`) and runs the
stepping loop (:mod:`.loop`); the result is a
:class:`~ltvgeo.simulate.TrackingResponse` (:mod:`.response`).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

import control
import numpy as np
from numpy.typing import ArrayLike

from .. import _checks as ck
from ..plant import ManifoldSystem
from ..spaces.base import check_convention
from .integrator import ADAPTIVE, METHODS, ManifoldIntegrator, tableau_of
from .laws import (
    Disturbance,
    GainSchedule,
    Limited,
    Noisy,
    ReferenceLike,
    as_control_law,
    check_gain,
    check_reference,
    controller_span,
    noise_streams,
)
from .loop import Loop, Settings
from .response import TrackingResponse, build_response
from .substeps import plan_substeps

__all__ = ["simulate"]  # (RunPlan: used by ltvgeo.studies)


def simulate(
    plant: ManifoldSystem,
    controller: GainSchedule | control.NonlinearIOSystem
    | Callable[[float, Any], ArrayLike] | None,
    x0: ArrayLike,
    t_span: tuple[float, float] | ArrayLike | None = None,
    *,
    reference: ReferenceLike | None = None,
    dt: float | None = None,
    method: str = "rkmk4",
    substeps: bool = True,
    rtol: float = 1e-6,
    atol: float = 1e-9,
    t_eval: ArrayLike | None = None,
    max_step: float = np.inf,
    max_steps: int = 100_000,
    reference_dt: float | None = None,
    sample_time: float | None = None,
    convention: str = "consistent",
    max_error: float = 1e6,
    save_every: int = 1,
    params: dict | None = None,
    vectorized: bool | None = None,
    input_limits: tuple[ArrayLike, ArrayLike] | Callable[[Any], ArrayLike]
    | None = None,
    disturbance: Callable[[float, Any], ArrayLike] | None = None,
    measurement_noise: ArrayLike | None = None,
    seed: int | np.random.SeedSequence | np.random.Generator | None = None,
    progress: bool = False,
    x0_tol: float = 1e-9,
) -> TrackingResponse:
    """Simulate a plant in closed loop on its manifold.

    With a fixed step (``"rkmk4"``, ``"rk4"``) or adaptively with error
    control (``"rkmk853"``, ``"rkmk45"``); see :mod:`ltvgeo.simulate` for
    the methods.

    Parameters
    ----------
    plant : ManifoldSystem
        The plant (it may have other parameters than the controller was
        designed for: robustness studies simulate a perturbed plant).
    controller : FiniteHorizonLQR, NonlinearIOSystem, callable or None
        * a ``FiniteHorizonLQR`` (anything with a vectorized ``K(t)`` and a
          reference): ``u = u_d(t) + K(t) s`` with
          ``s = space.error(x, x_d(t), convention=convention)``; ``x_d``,
          ``u_d`` and ``K`` are evaluated at all stage times at once
          (adaptive methods: once per attempted step);
        * a static ``control.NonlinearIOSystem`` (no states) with the plant
          state as inputs and the plant input as outputs;
        * a callable ``u(t, x)``: called with ``x`` of shape (B, n) if it
          supports batches (probed once by comparing with member-by-member
          calls, or set ``vectorized``), else with ``x`` of shape (n,);
        * ``None``: open loop, ``u = u_d(t)`` (or 0 without a reference).
    x0 : array_like, shape (nstates,) or (B, nstates)
        Initial state(s); each must be on the manifold within ``x0_tol``
        (it is then projected exactly onto it). With shape (B, nstates), B
        initial conditions are simulated at once (vectorized).
    t_span : (float, float) or array_like, optional
        Time interval, or python-control's time vector: an array of more
        than two increasing times (``timepts`` of
        ``control.input_output_response``); the response is then sampled
        at exactly those times (fixed-step methods end a step at each of
        them, adaptive ones use their dense output). Default: the
        controller's horizon (``timepts`` or ``t_span`` of a
        ``FiniteHorizonLQR``), else the reference's ``t_span``. It must lie
        inside both.
    reference : Reference-like, optional
        Duck-typed: ``state(t)``, ``input(t)`` for scalar or 1-D array ``t``
        and ``t_span``. Default: the controller's reference. Needed for
        ``s``, the metrics and the ``max_error`` test. A gain-scheduled
        controller with a reference of its own keeps using that one for its
        feedback; ``reference`` then only sets what the response is measured
        against.
    dt : float, optional
        Fixed-step methods: the integrator step (default 1e-3; reduced so
        that the steps end at the sample instants of ``sample_time`` and at
        the times of a time vector). Adaptive methods: the initial step
        (default: chosen from the tolerances). Unlike python-control's
        ``dt`` (a sampling period), it is never a sampling period: use
        ``sample_time`` for a discrete-time controller. A ``dt`` longer
        than the horizon is refused.
    method : {"rkmk4", "rk4", "rkmk853", "rkmk45"}, optional
        Integrator; default ``"rkmk4"``.
    substeps : bool, optional
        Fixed-step methods with a gain-scheduled controller: split each step
        of ``dt`` whose closed loop is too fast for it into sub-steps
        (default True). A finite-horizon LQR's gains may rise steeply near
        the end of the horizon. Such a step is halved, and its halves,
        until each piece ``h`` has ``h ρ ≤ 0.9 x`` at its ends, ``ρ`` =
        ``max|λ(A − BK)|`` (the plant's variation model at the reference,
        with ``params``; the gains) and ``x`` the method's real stability
        interval (2.785 for RK4). A batch's per-member parameters (the
        studies') are not seen by this plan: it uses ``params``. This keeps
        the fast modes stable, it does not resolve them accurately. Not
        with ``sample_time`` (a held input makes each step an open-loop
        one).
        The output times, ``save_every`` (counted in steps of ``dt``), the
        sample instants and the measurement noise (drawn per step of
        ``dt``) are unchanged; ``stats`` reports the sub-steps taken. At
        most ``max_steps`` sub-steps are added (a warning says when more
        were needed). ``False``: steps of ``dt`` only, with a warning when
        ``dt`` is too long for the closed loop at ``t0``.
    rtol, atol : float, optional
        Adaptive methods: relative and absolute tolerance of the local
        error per step (defaults 1e-6, 1e-9), in the layout of ``s``.
    t_eval : array_like, optional
        Adaptive methods: increasing output times inside ``t_span``,
        computed by dense output (they do not limit the step).
    max_step : float, optional
        Adaptive methods: largest step (default unbounded).
    max_steps : int, optional
        Adaptive methods: largest number of step attempts (default 1e5);
        more count as divergence. Fixed-step methods: largest number of
        sub-steps added (``substeps``).
    reference_dt : float, optional
        Replace the reference (and the controller's) for the run by its
        spline copy ``reference.resample(space, dt=reference_dt)``; the
        response is still measured against the original reference.
    sample_time : float, optional
        The controller runs at this fixed rate with zero-order hold: it is
        evaluated at ``t0 + k*sample_time`` on the state at that time and
        its output is held until the next sample.
    convention : {"consistent", "paper", "geodesic"}, optional
        Error map of ``s`` and of gain-scheduled controllers.
    max_error : float, optional
        Divergence threshold on ‖s‖ (on the largest velocity magnitude when
        there is no reference). A non-finite state always counts as
        divergence.
    save_every : int, optional
        Keep every ``save_every``-th step (the last is always kept).
    params : dict, optional
        Overrides of the plant's parameters, checked like the plant's own
        (e.g. ``{"m": -1}`` is refused).
    vectorized : bool, optional
        Whether a callable controller accepts a batch (default: probe).
    input_limits : (array_like, array_like) or callable, optional
        Actuator limits: ``(lo, hi)`` (broadcast to the inputs; ``±inf`` for
        none) clip the controller's output, a callable ``P(u)`` (``u`` of
        shape (m,) or (B, m)) projects it. The response's inputs are the
        applied (limited) ones.
    disturbance : callable, optional
        ``d(t, x)``, an input-space vector added to the applied input at
        every evaluation of the plant (not recorded in the inputs).
    measurement_noise : float or array_like, optional
        Standard deviations (one, or one per entry of ``s``) of the
        measurement noise: the controller sees ``retract(x, n)`` with ``n``
        a Gaussian tangent vector, drawn at each sample instant
        (``sample_time``) or, without one, at each step of a fixed-step
        method, and held in between. Adaptive methods need ``sample_time``
        with noise (their steps depend on the tolerances, the noise
        process must not).
    seed : int, numpy.random.SeedSequence or numpy.random.Generator, optional
        Seed of the measurement noise (same seed, same run). In a batch
        every member has its own stream: member ``k`` of ``seed`` (an int
        or a ``SeedSequence``) draws from ``SeedSequence(seed,
        spawn_key=(k,))``, so a member's noise does not depend on the
        others; a sequence of ``B`` seeds gives each member its own.
    progress : bool, optional
        Show a tqdm progress bar.
    x0_tol : float, optional
        Tolerance of the manifold check of ``x0`` (> 0).

    Returns
    -------
    TrackingResponse
        If the run diverges (non-finite state, ‖s‖ > ``max_error``, an
        arithmetic error of the plant or controller at a non-finite state,
        or a collapsed adaptive step), it stops there: a single run is
        truncated at the last valid state; in a batch the diverged members'
        later samples are NaN and the others go on. ``diverged``,
        ``diverged_time``, ``diverged_cause`` report it (per member).

    Raises
    ------
    TypeError
        Wrong kinds of arguments (plant, controller, limits, ...).
    ValueError
        ``x0`` off the manifold or of the wrong shape, a plant, controller
        and reference that do not belong together, bad ``params``, bad
        numbers (``dt`` ≤ 0 or longer than the horizon, tolerances, ...),
        unknown ``method`` or ``convention``.

    Notes
    -----
    python-control's ``input_output_response(sys, timepts, U, X0)`` maps
    to ``simulate(plant, controller, X0, timepts)``: ``timepts`` are the
    output times, the step is ``dt`` (fixed-step methods) or chosen by
    ``rtol``/``atol`` (adaptive ones), and python-control's ``dt`` of a
    discrete-time system is ``sample_time`` here.

    Examples
    --------
    A free rigid body spinning about a principal axis, open loop:

    >>> from ltvgeo.simulate import simulate
    >>> space = ProductSpace([SO3("R")])
    >>> J = np.diag([1.0, 2.0, 3.0])
    >>> def acc(t, x, u, params):
    ...     W = x[..., 9:12]
    ...     return np.linalg.solve(J, (u - np.cross(W, W @ J))[..., None])[..., 0]
    >>> body = ManifoldSystem(space, acc, inputs=3, vectorized=True)
    >>> x0 = np.concatenate([np.eye(3).ravel(), [0.0, 0.0, 1.0]])
    >>> resp = simulate(body, None, x0, (0.0, 1.0), dt=0.01)
    >>> R1 = resp.states[:9, -1].reshape(3, 3)
    >>> bool(np.allclose(R1, so3_exp([0.0, 0.0, 1.0]), atol=1e-12))
    True

    The same adaptively, sampled at 11 times:

    >>> resp = simulate(body, None, x0, np.linspace(0.0, 1.0, 11),
    ...                 method="rkmk853")
    >>> resp.time.shape, resp.stats["nsteps"] < 10
    ((11,), True)
    """
    plan = RunPlan(plant, controller, t_span, reference=reference, dt=dt,
                   method=method, substeps=substeps, rtol=rtol, atol=atol,
                   t_eval=t_eval,
                   max_step=max_step, max_steps=max_steps,
                   reference_dt=reference_dt, sample_time=sample_time,
                   convention=convention, max_error=max_error,
                   save_every=save_every, params=params, vectorized=vectorized,
                   input_limits=input_limits, disturbance=disturbance,
                   measurement_noise=measurement_noise, progress=progress)
    X0, batch = initial_states(plant, x0, x0_tol)
    _check_seed(seed)
    return plan.response(plan.loop(len(X0), seeds=seed, batch=batch).run(X0),
                         batch=batch)


class RunPlan:
    """Everything a run needs except its initial states: checked once.

    :func:`simulate` builds one per call; robustness studies
    (:mod:`ltvgeo.studies`) build one per study and run it on many batches,
    each with its own per-member parameters, disturbances and noise seeds.

    Parameters are those of :func:`simulate` (``x0``, ``seed`` and
    ``x0_tol`` excepted), and ``member_params``: the per-member parameter
    overrides the plan will run with (a study's trials), which the fixed
    step's sub-step plan covers.
    """

    def __init__(self, plant, controller, t_span=None, *, reference=None, dt=None,
                 method="rkmk4", substeps=True, rtol=1e-6, atol=1e-9, t_eval=None,
                 max_step=np.inf, max_steps=100_000, reference_dt=None,
                 sample_time=None, convention="consistent", max_error=1e6,
                 save_every=1, params=None, vectorized=None, input_limits=None,
                 disturbance=None, measurement_noise=None, progress=False,
                 member_params=None):
        if not isinstance(plant, ManifoldSystem):
            raise TypeError(f"plant must be a ManifoldSystem, got "
                            f"{type(plant).__name__}")
        method = ck.choice(method, "method", METHODS)
        substeps = ck.boolean(substeps, "substeps")
        convention = check_convention(convention)
        if vectorized is not None:
            ck.boolean(vectorized, "vectorized")
        given = reference is not None
        law, reference = as_control_law(controller, plant, reference,
                                        convention=convention, vectorized=vectorized)
        t0, t1, timepts = _horizon(t_span, controller, reference)
        _check_parts(plant, controller, law, reference, t0, t1, given)
        self.settings = _settings(method, t0, t1, timepts, dict(
            dt=dt, rtol=rtol, atol=atol, t_eval=t_eval, max_step=max_step,
            max_steps=max_steps, sample_time=sample_time, save_every=save_every,
            max_error=max_error, progress=progress))
        self.reference_src = reference
        if reference_dt is not None:
            reference = _tabulate(reference, law, plant.space, reference_dt)
        self.plant, self.method, self.convention = plant, method, convention
        self.reference, self.params = reference, plant.check_params(params)
        self.law = _limited(law, plant, input_limits)
        self.sigma = _noise_sigma(plant, self.settings, method, measurement_noise)
        self.disturbance = None if disturbance is None else ck.function(
            disturbance, "disturbance", "d(t, x)")
        if method not in ADAPTIVE and substeps:
            self.settings.substeps = plan_substeps(
                plant, self.law, self.settings, tableau_of(method), self.params,
                self._members(member_params))
        elif method not in ADAPTIVE:
            _check_step(plant, law, self.settings, tableau_of(method), self.params)

    def loop(self, B: int, *, seeds=None, params=None, disturbances=None,
             batch: bool = True, recorder=None) -> Loop:
        """A stepping loop for ``B`` members.

        Parameters
        ----------
        B : int
            Number of members.
        seeds : optional
            Noise seed: for one member an int, ``SeedSequence`` or
            ``Generator``; for a batch one of those (int and
            ``SeedSequence`` spawn one child per member, a ``Generator``
            is split by ``spawn``) or a sequence of ``B``.
        params : sequence of dict, optional
            Per-member parameter overrides (checked), on top of the plan's.
        disturbances : sequence of callable, optional
            Per-member disturbances ``d(t, x)`` (replacing the plan's).
        batch : bool, optional
            Whether divergence causes name members.
        recorder : optional
            What to record (default: the samples of a response).
        """
        law = self.law
        if self.sigma is not None:
            law = Noisy(law, self.plant.space, self.sigma, noise_streams(seeds, B))
        dist = None
        if disturbances is not None:
            dist = Disturbance(list(disturbances), self.plant.ninputs)
        elif self.disturbance is not None:
            dist = Disturbance(self.disturbance, self.plant.ninputs)
        member = self._members(params)
        integ = ManifoldIntegrator(self.plant, self.method, params=self.params,
                                   member_params=member)
        return Loop(integ, law, self.settings, reference=self.reference,
                    convention=self.convention, disturbance=dist, batch=batch,
                    recorder=recorder)

    def _members(self, params) -> list[dict] | None:
        """Per-member overrides ``params`` (checked) merged with the plan's."""
        if params is None:
            return None
        return [{**self.params, **self.plant.check_params(p, f"params[{k}]")}
                for k, p in enumerate(params)]

    def freeze(self) -> bool:
        """Prepare a gain schedule's data on the step grid once, and drop the
        controller and reference objects it came from.

        For fixed-step runs of a gain schedule whose reference is the one
        measured against: the frozen plan is small to ship to other
        processes (a gain table of the quadrotor-load is ~100 MB, its data
        on a 10 s grid at 2 ms ~8 MB) and every batch reads the same
        arrays. Returns whether the plan was frozen.
        """
        gain = self.law.gain
        if (gain is None or self.method in ADAPTIVE
                or gain.reference is not self.reference):
            return False
        probe = Loop(ManifoldIntegrator(self.plant, self.method), self.law,
                     self.settings, reference=self.reference,
                     convention=self.convention)
        probe.schedule.start(probe.laws, self.settings.t0)
        gain.freeze()
        self.reference = self.reference_src = gain.reference
        return True

    def response(self, result, *, batch: bool) -> TrackingResponse:
        """The :class:`TrackingResponse` of a loop's result."""
        loop = result.loop
        grid_ref = (loop.reference_on_grid() if self.reference is self.reference_src
                    else None)
        return build_response(self.plant, result, reference=self.reference_src,
                              convention=self.convention, method=self.method,
                              dt=self.settings.dt,
                              sample_time=self.settings.sample_time, batch=batch,
                              grid_reference=grid_ref)


def _horizon(t_span, controller, reference):
    """(t0, t1, time vector or None) from ``t_span`` or the defaults."""
    if t_span is None:
        # the controller's horizon binds first (gains may end before the
        # reference does), then the reference's span
        span = controller_span(controller)
        if span is None and reference is not None:
            span = getattr(reference, "t_span", None)
        if span is None:
            raise ValueError("t_span is required when neither a reference nor the "
                             "controller defines a horizon")
        return (*ck.span(span, "t_span"), None)
    if isinstance(t_span, np.ndarray) and t_span.ndim == 1 and len(t_span) > 2:
        tp = ck.time_grid(t_span, "t_span")
        return float(tp[0]), float(tp[-1]), tp
    return (*ck.span(t_span, "t_span"), None)


def _check_span(span, t0, t1, what):
    if span is None:
        return
    r0, r1 = float(span[0]), float(span[1])
    tol = ck.SPAN_RTOL * max(1.0, abs(r0), abs(r1))
    if t0 < r0 - tol or t1 > r1 + tol:
        raise ValueError(
            f"t_span = ({t0:g}, {t1:g}) must lie inside {what} ({r0:g}, {r1:g})")


def _check_parts(plant, controller, law, reference, t0, t1, given):
    """Spans, and plant/controller/reference compatibility, up front."""
    if reference is not None:
        _check_span(getattr(reference, "t_span", None), t0, t1,
                    "the reference's t_span")
        check_reference(reference, plant, t0, "the reference" if given
                        else "the controller's reference")
    gain = law.gain
    if gain is not None:
        if gain.reference is not reference:
            _check_span(getattr(gain.reference, "t_span", None), t0, t1,
                        "the controller's reference's t_span")
            check_reference(gain.reference, plant, t0, "the controller's reference")
        check_gain(controller, gain, plant, t0)
    _check_span(controller_span(controller), t0, t1, "the controller's horizon")


def _settings(method, t0, t1, timepts, kw) -> Settings:
    adaptive = method in ADAPTIVE
    dt = ck.positive(kw["dt"], "dt", allow_none=True)
    if dt is not None and dt > (t1 - t0) * (1 + ck.SPAN_RTOL):
        raise ValueError(f"dt = {dt:g} is longer than the horizon t1 - t0 = "
                         f"{t1 - t0:g}; pass a smaller dt (the integrator step)")
    t_eval = kw["t_eval"]
    if t_eval is not None:
        if not adaptive:
            raise ValueError(
                f"t_eval is for the adaptive methods {ADAPTIVE}; method {method!r} "
                "saves on its step grid (use save_every, or a time vector t_span)")
        if timepts is not None:
            raise ValueError("pass either a time vector t_span or t_eval, not both")
        timepts = ck.time_grid(t_eval, "t_eval", t_span=(t0, t1), min_len=1)
    max_steps = ck.integer(kw["max_steps"], "max_steps", lo=1)
    s = Settings(
        t0=t0, t1=t1, dt=dt if (adaptive or dt is not None) else 1e-3,
        max_steps=max_steps,
        t_out=timepts, save_every=ck.integer(kw["save_every"], "save_every", lo=1),
        sample_time=ck.positive(kw["sample_time"], "sample_time", allow_none=True),
        max_error=ck.positive(kw["max_error"], "max_error", finite=False),
        progress=ck.boolean(kw["progress"], "progress"))
    if adaptive:
        s.rtol = ck.positive(kw["rtol"], "rtol")
        if s.rtol < 1e-14:
            raise ValueError(f"rtol must be >= 1e-14 (round-off), got {kw['rtol']!r}")
        s.atol = ck.positive(kw["atol"], "atol")
        s.max_step = ck.positive(kw["max_step"], "max_step", finite=False)
    elif s.sample_time is not None:  # steps that fit the sample period
        hold = max(1, int(np.ceil(s.sample_time / s.dt - 1e-9)))
        s.dt = s.sample_time / hold
    return s


def _check_step(plant, law, settings, tableau, params=None) -> None:
    """Warn when the fixed step ``dt`` exceeds the closed loop's time scale
    at ``t0``: ``dt max|λ(A - B K)|`` (the variation model there, the gain's
    K) beyond the tableau's real stability interval (2.785 for RK4), where
    the fastest closed-loop mode is integrated unstably."""
    gain = getattr(law, "gain", None)
    if gain is None or not callable(getattr(gain, "Kfun", None)):
        return
    from ..linearize import variation_matrices

    t0, limit = settings.t0, tableau.stability_interval
    K = np.asarray(gain.Kfun(np.array([t0])), dtype=float)[0]
    ref = gain.reference
    A, B, _ = variation_matrices(plant, ref.state(t0), ref.input(t0), t0,
                                 check=False, params=params)
    with np.errstate(all="ignore"):
        lam = float(np.abs(np.linalg.eigvals(A - B @ K)).max())
    if np.isfinite(lam) and settings.dt * lam > limit:
        warnings.warn(
            f"dt = {settings.dt:g} is long for the closed loop: its fastest mode "
            f"at t = {t0:g} has time scale 1/max|λ(A - BK)| = {1 / lam:.3g} s "
            f"(dt·|λ| = {settings.dt * lam:.3g} > {limit:.4g}, the stability "
            f"limit of the fixed-step method): the result may be unstable or "
            f"inaccurate. Pass dt <= {limit / lam:.3g}, an adaptive method or "
            "substeps=True", UserWarning, stacklevel=4)


def _check_seed(seed) -> None:
    """A seed is None, an int >= 0, a SeedSequence, a Generator, or a sequence
    of those (one per member)."""
    if seed is None or isinstance(seed, (np.random.SeedSequence,
                                         np.random.Generator)):
        return
    if isinstance(seed, (list, tuple, np.ndarray)) and np.ndim(seed) == 1:
        for k, v in enumerate(seed):
            if not isinstance(v, (np.random.SeedSequence, np.random.Generator)):
                ck.integer(v, f"seed[{k}]", lo=0)
        return
    ck.integer(seed, "seed", lo=0)


def _noise_sigma(plant, settings, method, noise):
    """Standard deviations of the measurement noise (one per entry of s)."""
    if noise is None:
        return None
    ne = plant.space.nerror
    sigma = ck.real_array(noise, "measurement_noise", ndim=(0, 1))
    sigma = np.broadcast_to(sigma, (ne,)).copy() if sigma.ndim == 0 or \
        sigma.shape == (ne,) else None
    if sigma is None or np.any(sigma < 0):
        raise ValueError(f"measurement_noise must be a standard deviation >= 0 "
                         f"or {ne} of them (one per entry of s), got {noise!r}")
    if method in ADAPTIVE and settings.sample_time is None:
        raise ValueError(
            f"measurement_noise with the adaptive method {method!r} needs "
            "sample_time (the noise is held over each sample period; the "
            "adaptive steps depend on rtol and must not shape the noise)")
    return sigma


def _limited(law, plant, limits):
    """The law with input limits around it."""
    if limits is None:
        return law
    if not callable(limits):
        try:
            lo, hi = limits
        except (TypeError, ValueError):
            raise TypeError("input_limits must be a pair (lo, hi) of arrays or a "
                            f"callable projecting u, got {limits!r}") from None
        m = plant.ninputs
        lo = ck.real_array(lo, "input_limits[0]", finite=False)
        hi = ck.real_array(hi, "input_limits[1]", finite=False)
        try:
            lo, hi = np.broadcast_to(lo, (m,)), np.broadcast_to(hi, (m,))
        except ValueError:
            raise ValueError(f"input_limits must be (lo, hi) broadcastable to the {m} "
                             f"inputs, got shapes {lo.shape} and {hi.shape}") from None
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
            raise ValueError(f"input_limits must satisfy lo <= hi for each of the "
                             f"{m} inputs, got lo = {lo}, hi = {hi}")
        limits = (lo, hi)
    return Limited(law, limits, plant.ninputs)


def initial_states(plant, x0, tol):
    """``x0`` checked and projected, as (B, n), and whether it was a batch."""
    n = plant.nstates
    x0 = ck.real_array(x0, "x0", finite=False)  # finiteness: validate, by label
    if x0.ndim not in (1, 2) or x0.shape[-1] != n:
        raise ValueError(f"x0 must have shape ({n},) or (B, {n}) (state of "
                         f"{plant.space}), got {x0.shape}")
    if x0.ndim == 2 and len(x0) == 0:
        raise ValueError("x0 must contain at least one initial state")
    x0 = plant.space.validate(x0, "x0", tol=ck.positive(tol, "x0_tol"))
    return np.atleast_2d(plant.space.project(x0, check=False)), x0.ndim == 2


def _tabulate(reference, law, space, reference_dt):
    """Spline copies (``resample``) of the reference and the law's reference.

    A reference shared by the law and the response is tabulated once, so
    that the law still tracks the response's reference.
    """
    ck.positive(reference_dt, "reference_dt")

    def tab(ref):
        if not callable(getattr(ref, "resample", None)):
            raise TypeError(
                f"reference_dt needs a reference with a resample(space, dt=...) "
                f"method (ltvgeo.Reference), got {type(ref).__name__}")
        return ref.resample(space, dt=float(reference_dt), warn_residual=None)

    own = getattr(law, "reference", None)
    table = None if reference is None else tab(reference)
    if own is not None:
        law.reference = table if own is reference else tab(own)
    return table
