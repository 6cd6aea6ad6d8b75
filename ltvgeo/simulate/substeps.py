"""Sub-steps of a fixed-step grid where the closed loop is too fast for it.

A fixed step ``h`` integrates a closed-loop mode ``λ`` stably only while
``hλ`` lies in the method's stability region. A finite-horizon LQR's gains
can grow steeply near the end of the horizon (towards ``Qf``'s solution),
so that modes a step of ``dt`` follows over most of the run become too fast
for it in the last steps. Such a step is halved, and its halves, until
every piece of length ``h`` has ``h ρ ≤ bound`` at both its ends, with

* ``ρ(t) = max|λ(A(t) − B(t) K(t))|``: ``A``, ``B`` the plant's variation
  model at the gain's reference (:func:`ltvgeo.variation_matrices`, one
  batched call on the grid points) and ``K`` the gains, at the grid points
  from the law's data prepared at the grid's stage times (no extra
  evaluation of the reference); the eigenvalues are computed only where
  the smallest of three norms of ``A − BK`` (upper bounds of ``ρ``)
  exceeds the limit. Inside a step ``K`` is evaluated at the new points,
  ``A``, ``B`` are the nearest grid point's (they follow the reference, on
  the time scale of ``dt``; the gains' boundary layer is much shorter);
* ``bound = MARGIN × x`` with ``x`` the tableau's real stability interval
  (:attr:`~ltvgeo.simulate.solvers.Tableau.stability_interval`).

Halving puts the short pieces where ``ρ`` is large: on a boundary layer
whose ``ρ`` grows by orders of magnitude within one step it takes a few
pieces per octave instead of ``⌈dt ρ_max / bound⌉`` equal ones.

The sub-steps make the fast modes decay (stability), they do not resolve
them accurately; the output grid, the sample instants and the noise
process stay those of ``dt``.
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


class ClosedLoopRates:
    """``ρ(t) = max|λ(A − BK)|``: ``A``, ``B`` the plant's variation model at
    the grid points, ``K`` the gains.

    Between grid points ``A`` and ``B`` are those of the nearest grid point
    (they follow the reference, on the time scale of the step) and ``K``
    is the gain at the time itself (its boundary layer is much shorter).
    """

    def __init__(self, plant, gain, grid: NDArray, width: int):
        from ..linearize import variation_matrices

        self.grid, self.Kfun = grid, gain.Kfun
        self.A, self.B, _ = variation_matrices(
            plant, gain.xd_array[::width], gain.ud[::width], grid, check=False)
        self.K = gain.K[::width]

    def on_grid(self, screen: float) -> NDArray:
        """``ρ`` at the grid points; where the smallest of ``‖A − BK‖`` in
        the 1-, ∞- and Frobenius norms is ``≤ screen``, that norm (not
        smaller than ``ρ``) instead of the eigenvalues."""
        with np.errstate(all="ignore"):
            M = self.A - self.B @ self.K
            a = np.abs(M)  # ρ ≤ every induced norm and the Frobenius norm
            rho = np.fmin(np.sqrt(np.einsum("nij,nij->n", M, M)),
                          np.fmin(a.sum(axis=1).max(axis=1), a.sum(axis=2).max(axis=1)))
            need = ~(rho <= screen)
            rho[need] = _rho(M[need])
        return rho

    def at(self, t: NDArray) -> NDArray:
        """``ρ`` at times ``t`` between the grid points."""
        g = self.grid
        i = np.clip(np.searchsorted(g, t), 1, len(g) - 1)
        i = np.where(t - g[i - 1] < g[i] - t, i - 1, i)
        K = np.asarray(self.Kfun(t), dtype=float)
        with np.errstate(all="ignore"):
            return _rho(self.A[i] - self.B[i] @ K)


def graded_grid(grid: NDArray, rates: ClosedLoopRates, bound: float,
                budget: int) -> NDArray | None:
    """``grid`` with its steps halved, and their halves, until ``h ρ ≤ bound``
    at both ends of every piece; None if no step is split.

    At most ``budget`` points are added (with a warning when more were
    needed: the fastest pieces then stay unstable).
    """
    pts = grid
    rho = rates.on_grid(screen=bound / float(np.max(np.diff(grid))))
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


def plan_substeps(plant, law, settings: Settings, tableau) -> NDArray | None:
    """The sub-stepped grid of a fixed-step run, or None (no step is split,
    or the law has no gain schedule to estimate the closed loop from).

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
        rates = ClosedLoopRates(plant, gain, grid, schedule.width)
        return graded_grid(grid, rates, step_bound(tableau), settings.max_steps)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError):
        return None  # the model is not finite there: the run reports it
