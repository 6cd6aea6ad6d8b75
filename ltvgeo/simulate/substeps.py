"""Sub-steps of a fixed-step grid where the closed loop is too fast for it.

A fixed step ``h`` integrates a closed-loop mode ``λ`` stably only while
``hλ`` lies in the method's stability region. A finite-horizon LQR's gains
can grow steeply near the end of the horizon (towards ``Qf``'s solution),
so that modes a step of ``dt`` follows over most of the run become too fast
for it in the last steps. Such a step is halved, and its halves, until
every piece of length ``h`` has ``h ρ ≤ bound`` at both its ends, with

* ``ρ(t) = max|λ(A(t) − B(t) K(t))|``: ``A``, ``B`` the plant's variation
  model at the gain's reference (:func:`ltvgeo.variation_matrices`, batched
  calls: at one grid point in 32 first, then at both ends of the steps
  whose estimate exceeds 0.8 of the bound) and ``K`` the
  gains, at the grid points from the law's data prepared at the grid's
  stage times (no extra evaluation of the reference); the eigenvalues are
  computed only where the smallest of three norms of ``A − BK`` (upper
  bounds of ``ρ``) exceeds the limit. Inside a step ``K`` is evaluated at
  the new points, ``A``, ``B`` are the nearest grid point's (they follow
  the reference, on the time scale of ``dt``; the gains' boundary layer is
  much shorter);
* ``bound = MARGIN × x`` with ``x`` the tableau's real stability interval
  (:attr:`~ltvgeo.simulate.solvers.Tableau.stability_interval`).

Halving puts the short pieces where ``ρ`` is large: on a boundary layer
whose ``ρ`` grows by orders of magnitude within one step it takes a few
pieces per octave instead of ``⌈dt ρ_max / bound⌉`` equal ones.

The sub-steps make the fast modes decay (stability), they do not resolve
them accurately; the output grid, the sample instants and the noise
process stay those of ``dt``. The model has the run's parameters
(``params`` of :func:`ltvgeo.simulate`); a study's per-member parameters
are compared with them at a few times, and the grid also covers the two
members whose closed loop is fastest.
"""

from __future__ import annotations

import warnings

import numpy as np
from numpy.typing import NDArray

from .loop import Schedule, Settings, breakpoints, fixed_grid

__all__: list[str] = []  # used by ltvgeo.simulate.api

#: Fraction of the real stability interval a sub-step may use. For the
#: classical RK4 (interval 2.785) the bound 2.507 also lies inside the
#: largest left half-disc in its stability region (radius 2.61, computed on
#: a polar grid), so complex modes with ``h|λ|`` below it are stable too.
MARGIN = 0.9


def step_bound(tableau) -> float:
    """Largest ``h ρ`` a (sub-)step of ``tableau`` may take."""
    return MARGIN * tableau.stability_interval


def _rho(M: NDArray) -> NDArray:
    """``max|λ|`` of each matrix of ``M`` (NaN where it is not finite)."""
    rho = np.full(len(M), np.nan)
    ok = np.isfinite(M).all(axis=(1, 2))
    if ok.any():
        rho[ok] = np.abs(np.linalg.eigvals(M[ok])).max(axis=-1)
    return rho


#: The model is evaluated first at one grid point in ``MODEL_EVERY`` (at
#: least :data:`MODEL_MIN`, at most :data:`MODEL_MAX` points spread over the
#: run): a plant written for one state at a time costs ~15 calls per
#: evaluation against 4 per RK4 step, so this keeps the plan below ~12 % of
#: the run; then at both ends of every step whose estimate exceeds
#: :data:`CLOSE` times the bound.
MODEL_EVERY, MODEL_MIN, MODEL_MAX = 32, 17, 257

#: Steps whose estimate ``h ρ`` exceeds this fraction of the bound get the
#: model at their own ends. An estimate 25 % low still keeps ``h ρ`` within
#: the bound, and one 39 % low within the stability interval (the bound is
#: 0.9 of it); ``ρ`` changes with the model on the reference's time scale,
#: and the nearest model sample is at most 16 steps away, so this spends
#: exact evaluations only near the bound (the quadrotor-load's interior
#: sits at 0.67 of it with dt = 2 ms).
CLOSE = 0.8


def _nearest(points: NDArray, t: NDArray) -> NDArray:
    """Index of the nearest of the sorted ``points`` to each of ``t``."""
    i = np.clip(np.searchsorted(points, t), 1, len(points) - 1)
    return np.where(t - points[i - 1] < points[i] - t, i - 1, i)


class ClosedLoopRates:
    """``ρ(t) = max|λ(A − BK)|``: ``A``, ``B`` the plant's variation model,
    ``K`` the gains.

    The model follows the reference, on time scales much longer than the
    gains' boundary layer. It is evaluated at a subset of the grid points
    first (:data:`MODEL_EVERY`), and each grid point's estimate is ``ρ``
    with the nearest one's model and its own gain; the ends of every step
    whose estimate exceeds :data:`CLOSE` times the bound then get the model
    at their own times. Between grid points ``A``, ``B`` are the nearest
    grid point's and ``K`` is the gain at the time itself.
    """

    def __init__(self, plant, gain, grid: NDArray, width: int, params=None):
        self.plant, self.grid, self.Kfun = plant, grid, gain.Kfun
        self.params = params
        self.xd, self.ud = gain.xd_array[::width], gain.ud[::width]
        self.K = gain.K[::width]
        N = len(grid)
        count = min(N, int(np.clip((N - 1) // MODEL_EVERY + 1, MODEL_MIN, MODEL_MAX)))
        sub = np.unique(np.linspace(0, N - 1, count).round().astype(int))
        A, B = self._model(sub)
        self.sub = sub
        near = _nearest(grid[sub], grid)
        self.A, self.B = A[near], B[near]
        self.exact = np.zeros(N, dtype=bool)
        self.exact[sub] = True

    def _model(self, idx: NDArray, params=None) -> tuple[NDArray, NDArray]:
        """A, B at the grid points ``idx`` (with ``params``, default the
        plan's)."""
        from ..linearize import variation_matrices

        A, B, _ = variation_matrices(
            self.plant, self.xd[idx], self.ud[idx], self.grid[idx], check=False,
            params=self.params if params is None else params)
        return A, B

    def _rates(self, idx: NDArray, screen: float) -> NDArray:
        """``ρ`` at the grid points ``idx``; where the smallest of ``‖A − BK‖``
        in the 1-, ∞- and Frobenius norms is ``≤ screen``, that norm (not
        smaller than ``ρ``) instead of the eigenvalues."""
        with np.errstate(all="ignore"):
            M = self.A[idx] - self.B[idx] @ self.K[idx]
            a = np.abs(M)  # ρ ≤ every induced norm and the Frobenius norm
            rho = np.fmin(np.sqrt(np.einsum("nij,nij->n", M, M)),
                          np.fmin(a.sum(axis=1).max(axis=1), a.sum(axis=2).max(axis=1)))
            need = ~(rho <= screen)
            rho[need] = _rho(M[need])
        return rho

    def on_grid(self, bound: float) -> NDArray:
        """``ρ`` at the grid points: with the nearest model sample first,
        then with the model at their own times at both ends of the steps
        ``h`` whose ``h ρ`` exceeds :data:`CLOSE` ``× bound``."""
        g = self.grid
        h = np.diff(g)
        screen = CLOSE * bound / float(np.max(h))
        rho = self._rates(np.arange(len(g)), screen)
        with np.errstate(invalid="ignore"):
            near = h * np.fmax(rho[:-1], rho[1:]) > CLOSE * bound
        ends = np.flatnonzero(near)
        pts = np.unique(np.r_[ends, ends + 1])
        pts = pts[~self.exact[pts]]
        if len(pts):
            self.A[pts], self.B[pts] = self._model(pts)
            self.exact[pts] = True
            rho[pts] = self._rates(pts, screen)
        return rho

    def at(self, t: NDArray) -> NDArray:
        """``ρ`` at times ``t`` between the grid points."""
        i = _nearest(self.grid, t)
        K = np.asarray(self.Kfun(t), dtype=float)
        with np.errstate(all="ignore"):
            return _rho(self.A[i] - self.B[i] @ K)


def graded_grid(grid: NDArray, rates, bound: float, budget: int) -> NDArray | None:
    """``grid`` with its steps halved, and their halves, until ``h ρ ≤ bound``
    at both ends of every piece (``rates``: a :class:`ClosedLoopRates` or
    :class:`WorstRates`); None if no step is split.

    At most ``budget`` points are added (with a warning when more were
    needed: the fastest pieces then stay unstable).
    """
    pts = grid
    rho = rates.on_grid(bound)
    added = 0
    while True:
        h = np.diff(pts)
        with np.errstate(invalid="ignore"):
            split = h * np.fmax(rho[:-1], rho[1:]) > bound
        nsplit = int(split.sum())
        if nsplit == 0:
            break
        if added + nsplit > budget:
            warnings.warn(
                f"the closed loop needs more than max_steps = {budget} sub-steps "
                f"of the fixed step to be integrated stably (near t = "
                f"{pts[np.argmax(split)]:.6g}); the fastest ones stay unstable. "
                "Pass a smaller dt, raise max_steps or use an adaptive method",
                UserWarning, stacklevel=5)
            break
        mid = pts[:-1][split] + 0.5 * h[split]
        at = np.flatnonzero(split) + 1
        pts, rho = np.insert(pts, at, mid), np.insert(rho, at, rates.at(mid))
        added += nsplit
    return None if added == 0 else pts


#: Grid points at which the members' models are compared with the plan's
#: (spread over the run), and how many of the members whose closed loop
#: is faster there get a plan of their own.
MEMBER_POINTS, MEMBER_WORST = 9, 2


class WorstRates:
    """``ρ`` of several parameter sets: the largest at each time."""

    def __init__(self, parts: list[ClosedLoopRates]):
        self.parts = parts

    def on_grid(self, bound: float) -> NDArray:
        return np.fmax.reduce([p.on_grid(bound) for p in self.parts])

    def at(self, t: NDArray) -> NDArray:
        return np.fmax.reduce([p.at(t) for p in self.parts])


def worst_members(rates: ClosedLoopRates, members: list[dict]) -> list[dict]:
    """The (at most :data:`MEMBER_WORST`) parameter sets of ``members`` whose
    closed loop is faster than the plan's by the largest factor, at
    :data:`MEMBER_POINTS` grid points spread over the run (one batched model
    evaluation per member; the factor of a parameter change varies slowly
    along the reference)."""
    sub = rates.sub
    idx = sub[np.unique(np.linspace(0, len(sub) - 1, min(len(sub), MEMBER_POINTS))
                        .round().astype(int))]
    base = rates._rates(idx, 0.0)
    factors = []
    for p in members:
        try:
            A, B = rates._model(idx, p)
        except (ValueError, ArithmeticError):  # not finite: its run reports it
            factors.append(0.0)
            continue
        with np.errstate(all="ignore"):
            rho = _rho(A - B @ rates.K[idx])
            factors.append(float(np.nanmax(rho / base, initial=0.0)))
    order = np.argsort(factors)[::-1][:MEMBER_WORST]
    return [members[k] for k in order if factors[k] > 1.0]


def plan_substeps(plant, law, settings: Settings, tableau, params=None,
                  members=None) -> NDArray | None:
    """The sub-stepped grid of a fixed-step run, or None (no step is split,
    or the law has no gain schedule to estimate the closed loop from).

    ``params``: the run's parameter overrides; ``members``: the parameter
    sets (overrides merged with ``params``) of the members that will run on
    the grid (a study's trials): the grid covers the plan's and the
    :func:`worst_members`' closed loops.

    The law's gain is prepared at the stage times of the grid first (the
    loop then finds them prepared when no step is split). With a zero-order
    hold (``sample_time``) no step is split: the input is constant over
    each step, whose dynamics are the open-loop plant's (the stability of
    the sampled loop is the controller's, not the integrator's).
    """
    gain = law.gain
    if gain is None or settings.sample_time is not None:
        return None  # a held input: every step integrates the open-loop plant
    grid = fixed_grid(settings.t0, breakpoints(settings, fixed=True)[0], settings.dt)
    schedule = Schedule(tableau, grid, extra=False)
    gain.prepare(schedule.tau)
    try:
        rates = ClosedLoopRates(plant, gain, grid, schedule.width, params)
        if members:
            worst = worst_members(rates, members)
            if worst:
                rates = WorstRates([rates] + [ClosedLoopRates(
                    plant, gain, grid, schedule.width, p) for p in worst])
        return graded_grid(grid, rates, step_bound(tableau), settings.max_steps)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError):
        return None  # the model is not finite there: the run reports it
