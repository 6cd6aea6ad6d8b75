"""Regions of attraction by batched bisection along directions of the error.

Along each direction ``d`` (a variation at the reference's initial state
``x_d(t₀)``, in the geodesic coordinates of
:meth:`ltvgeo.ProductSpace.error`), the initial state at scale ``α`` is
``project(retract(x_d(t₀), α d))``; :func:`region_of_attraction` looks for
the largest ``α`` whose run converges (:meth:`ltvgeo.TrackingResponse.outcome`).

**Method.** Round 1 evaluates every direction at ``points`` scales (or the
given ``levels``) in one :func:`~ltvgeo.studies.monte_carlo` batch; a
direction's bracket becomes ``[α_lo, α_hi]``, ``α_hi`` its smallest failing
scale and ``α_lo`` the largest scale below it (0 if the smallest fails).
Each further round puts ``points`` equally spaced interior scales in every
open bracket (``points = 1`` is plain bisection), all directions in one
batch, and narrows the brackets the same way, until ``α_hi − α_lo ≤
resolution``. A direction with no failure up to ``radius`` reports
``radius`` with ``α_hi = inf``.

**Tolerance.** The reported ``radius`` is a scale that converged and lies
within ``resolution`` below a scale that did not; where the basin is not
star-shaped along a direction (isolated converging scales beyond a failure)
the first boundary from the reference outward *among the evaluated scales*
is the one bracketed, and a converging island between two evaluated scales
may be missed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _checks as ck
from .montecarlo import MonteCarloResult, monte_carlo

__all__ = ["region_of_attraction", "RegionOfAttraction"]


@dataclass
class RegionOfAttraction:
    """Result of :func:`region_of_attraction`.

    Attributes
    ----------
    directions : ndarray, shape (k, nerror)
    radius : ndarray, shape (k,)
        Largest converging scale found along each direction (0 if the
        smallest evaluated scale failed).
    upper : ndarray, shape (k,)
        Smallest failing scale above it (``inf`` if none up to the largest
        scale tried).
    resolution : float
    levels : list of ndarray
        Scales evaluated, per direction (ascending).
    outcomes : list of ndarray of str
        Their outcomes.
    studies : list of MonteCarloResult
        One per round.
    center : ndarray
        ``x_d(t₀)``.
    """

    directions: NDArray
    radius: NDArray
    upper: NDArray
    resolution: float
    center: NDArray
    levels: list = field(default_factory=list)
    outcomes: list = field(default_factory=list)
    studies: list = field(default_factory=list)

    @property
    def rounds(self) -> int:
        """Number of batched rounds run."""
        return len(self.studies)

    def __str__(self) -> str:
        lines = [f"region of attraction along {len(self.radius)} direction(s), "
                 f"resolution {self.resolution:g}, {self.rounds} round(s)"]
        for i, (r, u) in enumerate(zip(self.radius, self.upper)):
            lines.append(f"  direction {i}: converges up to {r:.4g}"
                         + (f", fails at {u:.4g}" if np.isfinite(u) else
                            " (no failure found)"))
        return "\n".join(lines)


def region_of_attraction(plant, controller, directions: ArrayLike,
                         t_span: tuple[float, float] | None = None, *,
                         reference=None, radius: float = 1.0,
                         resolution: float = 0.02, points: int = 8,
                         levels: ArrayLike | None = None, max_rounds: int = 20,
                         seed: int | None = None, progress: bool = False,
                         **options) -> RegionOfAttraction:
    """Largest initial error that still converges, along each direction.

    Parameters
    ----------
    plant : ManifoldSystem
    controller : FiniteHorizonLQR, callable, ...
        As for :func:`~ltvgeo.studies.monte_carlo`.
    directions : array_like, shape (k, nerror) or (nerror,)
        Variations at ``x_d(t₀)`` (geodesic coordinates: for a state
        ``x0``, ``plant.space.error(x0, x_d0, convention="geodesic")``
        reaches ``x0`` at scale 1).
    t_span : (float, float), optional
    reference : Reference-like, optional
        Default: the controller's; its state at ``t₀`` is the centre.
    radius : float, optional
        Largest scale tried (default 1).
    resolution : float, optional
        Bracket width at which a direction is done (module docstring;
        default 0.02, in units of the scale).
    points : int, optional
        Scales per direction and round (default 8).
    levels : array_like, optional
        The first round's scales (default ``radius · (1 ... points) /
        points``).
    max_rounds : int, optional
        At most this many rounds.
    seed : int, optional
        Noise entropy of the studies (round ``r`` uses a seed derived from
        it and ``r``).
    progress : bool, optional
        Progress bars of the rounds.
    **options
        Passed on to :func:`~ltvgeo.studies.monte_carlo` (``dt``,
        ``method``, ``convention``, ``engine``, ``tol``, ``params``, ...).

    Returns
    -------
    RegionOfAttraction

    Examples
    --------
    A damped pendulum about its lower equilibrium converges from every
    angle short of the upper equilibrium (π rad):

    >>> from ltvgeo import ProductSpace, ManifoldSystem, Reference
    >>> from ltvgeo.spaces import S1
    >>> def acc(t, x, u, p):  # z = (cos φ, sin φ) from the hanging direction
    ...     return -10.0 * x[..., 1:2] - 1.0 * x[..., 2:3]
    >>> pend = ManifoldSystem(ProductSpace([S1("z")]), acc, inputs=1,
    ...                       vectorized=True)
    >>> down = Reference(lambda t: np.array([1.0, 0.0, 0.0]),
    ...                  lambda t: np.zeros(1), (0.0, 20.0))
    >>> roa = region_of_attraction(pend, None, [1.0, 0.0], reference=down,
    ...                            radius=3.0, resolution=0.05, dt=0.02)
    >>> bool(roa.radius[0] > 2.9), bool(np.isinf(roa.upper[0]))
    (True, True)
    """
    D = ck.real_array(directions, "directions", ndim=(1, 2))
    D = np.atleast_2d(D)
    if D.shape[1] != plant.space.nerror:
        raise ValueError(f"directions must have shape (k, {plant.space.nerror}) "
                         f"(variations of {plant.space}), got {D.shape}")
    if not len(D) or not np.all(np.abs(D).max(axis=1) > 0):
        raise ValueError(f"directions must hold nonzero rows (directions of the "
                         f"error), got {'none' if not len(D) else 'a zero row'}")
    radius = ck.positive(radius, "radius")
    resolution = ck.positive(resolution, "resolution", finite=False)
    if resolution >= radius:
        raise ValueError(f"resolution must be smaller than radius = {radius:g}, got "
                         f"{resolution:g}")
    points = ck.integer(points, "points", lo=1)
    max_rounds = ck.integer(max_rounds, "max_rounds", lo=1)
    ref = reference
    if ref is None:
        from ..simulate.laws import lqr_parts

        parts = lqr_parts(controller)
        ref = None if parts is None else parts[1]
    if ref is None:
        raise ValueError("region_of_attraction needs a reference (the controller's, "
                         "or reference=) for its centre x_d(t0)")
    t0 = float(ref.t_span[0]) if t_span is None else ck.span(t_span)[0]
    center = np.asarray(ref.state(t0), dtype=float)
    first = (radius * np.arange(1, points + 1) / points if levels is None
             else np.sort(ck.real_array(levels, "levels", ndim=1)))
    if np.any(first <= 0):
        raise ValueError("levels must be > 0")
    k = len(D)
    lo, hi = np.zeros(k), np.full(k, np.inf)
    out = RegionOfAttraction(D, lo, hi, resolution, center,
                             [np.zeros(0)] * k, [np.zeros(0, str)] * k)
    entropy = np.random.SeedSequence(seed).entropy if seed is None else \
        ck.integer(seed, "seed", lo=0)
    todo = {i: first for i in range(k)}
    for r in range(max_rounds):
        if not todo:
            break
        idx = [(i, a) for i, al in todo.items() for a in al]
        S = np.array([a * D[i] for i, a in idx])
        X0 = plant.space.project(plant.space.retract(center, S, check=False),
                                 check=False)
        rseed = int(np.random.SeedSequence(entropy, spawn_key=(r,))
                    .generate_state(1)[0])
        res: MonteCarloResult = monte_carlo(plant, controller, X0, t_span,
                                            reference=reference, seed=rseed,
                                            progress=progress, **options)
        out.studies.append(res)
        pos = 0
        for i, al in list(todo.items()):
            words = res.outcome[pos : pos + len(al)]
            pos += len(al)
            lv = np.r_[out.levels[i], al]
            order = np.argsort(lv, kind="stable")
            out.levels[i], out.outcomes[i] = lv[order], np.r_[out.outcomes[i],
                                                              words][order]
            fail = np.flatnonzero(words != "converged")
            if len(fail):
                f = fail[0]
                hi[i] = al[f]
                if f > 0:
                    lo[i] = al[f - 1]
            else:
                lo[i] = max(lo[i], al[-1])
            if np.isfinite(hi[i]) and hi[i] - lo[i] > resolution:
                todo[i] = lo[i] + (hi[i] - lo[i]) * np.arange(1, points + 1) / (
                    points + 1)
            else:
                del todo[i]
    return out
