"""The stepping loop of :func:`ltvgeo.simulate`: one loop for every method.

Pieces, each a small object:

* the step control — :class:`FixedSteps` (a grid through every breakpoint)
  or :class:`AdaptiveSteps` (PI control of the embedded error estimate,
  Hairer–Nørsett–Wanner's initial step);
* the :class:`Schedule` — where the law's precomputed data for each stage
  time live (the whole grid at once for fixed steps, each attempted step
  for adaptive ones);
* the :class:`Divergence` monitor — non-finite states, ``‖s‖ > max_error``,
  step-size collapse, with time and cause per member;
* the :class:`Recorder` — saved samples, dense output, inputs filled in
  after the run in one vectorized law evaluation;
* :class:`Loop` — the loop itself: attempt a step (the integrator's
  stages), accept or reject it, emit output, test for divergence, update a
  zero-order hold at sample instants.

Breakpoints (sample instants of a zero-order hold, and the output times of
a fixed-step run) are step ends, so a held input never changes inside a
step.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..geometry import _dot
from ..spaces.base import is_single, stack_rows, store_rows
from .integrator import ManifoldIntegrator, StageDiverged
from .laws import Law, Noisy

__all__: list[str] = []  # used by ltvgeo.simulate.api

_EPS16 = 16 * np.finfo(float).eps  # smallest relative adaptive step


@dataclass
class Settings:
    """Options of a run (checked by :func:`ltvgeo.simulate`)."""

    t0: float
    t1: float
    dt: float | None = None
    rtol: float = 1e-6
    atol: float = 1e-9
    max_step: float = np.inf
    max_steps: int = 100_000
    t_out: NDArray | None = None
    sample_time: float | None = None
    save_every: int = 1
    max_error: float = 1e6
    progress: bool = False
    #: the fixed grid with its sub-steps (:mod:`.substeps`), None for none
    substeps: NDArray | None = None

    @property
    def snap(self) -> float:
        """Times closer than this are the same time."""
        return 1e-12 * max(1.0, abs(self.t0), abs(self.t1))


@dataclass
class LoopResult:
    """What a run produced: samples, divergence per member, statistics."""

    t: NDArray
    X: NDArray
    U: NDArray
    diverged: NDArray
    diverged_time: NDArray
    diverged_cause: list
    last: tuple
    nsteps: int = 0
    stats: dict = field(default_factory=dict)
    loop: Loop | None = None
    summary: object = None


def breakpoints(s: Settings, *, fixed: bool) -> tuple[NDArray, NDArray]:
    """Step ends every run must hit, and which of them are sample instants."""
    samples = np.zeros(0)
    if s.sample_time is not None:
        k = np.arange(1, int(np.floor((s.t1 - s.t0) / s.sample_time + 1e-9)) + 1)
        samples = s.t0 + s.sample_time * k
        samples = samples[samples < s.t1 - s.snap]
    outs = s.t_out if (fixed and s.t_out is not None) else np.zeros(0)
    breaks = np.unique(np.r_[samples, outs[outs > s.t0 + s.snap], s.t1])
    breaks = breaks[np.r_[np.diff(breaks) > s.snap, True]]
    is_sample = np.zeros(len(breaks), bool)
    if len(samples):
        pos = np.searchsorted(breaks, samples - s.snap)
        is_sample[np.clip(pos, 0, len(breaks) - 1)] = True
    return breaks, is_sample


def fixed_grid(t0: float, breaks: NDArray, dt: float) -> NDArray:
    """Steps of ``dt`` from each breakpoint to the next, the last one shorter."""
    pts, a = [], t0
    for b in breaks:
        n = max(1, int(np.ceil((b - a) / dt - 1e-9)))
        pts.append(a + dt * np.arange(n))
        a = b
    return np.r_[np.concatenate(pts), breaks[-1]]


def refine(grid: NDArray, fine: NDArray | None) -> tuple[NDArray, NDArray | None]:
    """The integrator's grid: ``fine`` (``grid`` with points added inside its
    steps) or ``grid``; and for each of its steps whether it ends a step of
    ``grid`` (None when nothing is added)."""
    if fine is None:
        return grid, None
    return fine, np.isin(fine[1:], grid)


class FixedSteps:
    """The steps of a fixed grid; every step is accepted.

    ``ends`` (optional) marks the steps that end a step of the user's grid
    (the others are sub-steps: no output, no new noise); None: all do.
    """

    adaptive = False

    def __init__(self, grid: NDArray, ends: NDArray | None = None):
        self.grid, self.k, self.ends = grid, 0, ends

    @property
    def user_end(self) -> bool:
        """Whether the step just accepted ended a step of the user's grid."""
        return self.ends is None or bool(self.ends[self.k - 1])

    @property
    def next_is_user_end(self) -> bool:
        """Whether the step about to be taken ends a step of the user's grid."""
        return self.ends is None or bool(self.ends[self.k])

    def propose(self, t: float, tb: float) -> tuple[float, bool]:
        h = self.grid[self.k + 1] - self.grid[self.k]
        return h, self.grid[self.k + 1] == tb

    def accept(self, err: float, h: float) -> None:
        self.k += 1


class AdaptiveSteps:
    """PI step-size control (safety 0.9, factors 0.2 to 10, β = 0.04)."""

    adaptive = True
    SAFETY, MIN_FAC, MAX_FAC, BETA = 0.9, 0.2, 10.0, 0.04

    def __init__(self, s: Settings, error_order: int):
        self.s = s
        self.max_step = min(float(s.max_step), s.t1 - s.t0)
        self.k_exp = 1.0 / (error_order + 1)
        self.alpha = self.k_exp - 0.75 * self.BETA
        self.err_old, self.rejected, self.attempts = 1e-4, False, 0
        self.h = None
        self.nrejected = 0
        self.hmin_taken, self.hmax_taken = np.inf, 0.0

    def propose(self, t: float, tb: float) -> tuple[float, bool]:
        self.attempts += 1
        hit = t + self.h >= tb - self.s.snap
        if hit:  # the step ends at the breakpoint (and grows from there)
            self.h = tb - t
        return self.h, hit

    def failure(self, t: float, h: float) -> str | None:
        """Why the run cannot go on from ``t`` with step ``h`` (or None)."""
        hmin = _EPS16 * max(abs(t), 1.0)
        if h < hmin:
            return (f"adaptive step size {h:.3g} fell below the minimum {hmin:.3g} at "
                    f"t = {t:.6g} (stiffness, a singularity or a non-finite "
                    f"right-hand side; rtol = {self.s.rtol:g})")
        if self.attempts > self.s.max_steps:
            return (f"max_steps = {self.s.max_steps} step attempts exceeded at t = "
                    f"{t:.6g} (the loop is very stiff or rtol = {self.s.rtol:g} is "
                    "too tight; raise max_steps or use a fixed-step method)")
        return None

    def reject(self, err: float) -> None:
        self.rejected = True
        self.nrejected += 1
        fac = (self.MIN_FAC if not np.isfinite(err)
               else max(self.MIN_FAC, self.SAFETY * err ** -self.k_exp))
        self.h *= fac

    user_end = next_is_user_end = True  # (every step is the user's)

    def accept(self, err: float, h: float) -> None:
        self.hmin_taken = min(self.hmin_taken, h)
        self.hmax_taken = max(self.hmax_taken, h)
        if err == 0.0:
            fac = self.MAX_FAC
        else:
            fac = self.SAFETY * err ** -self.alpha * self.err_old ** self.BETA
            fac = min(self.MAX_FAC, max(self.MIN_FAC, fac))
        if self.rejected:
            fac = min(1.0, fac)
        self.err_old, self.rejected = max(err, 1e-4), False
        self.h = min(self.h * fac, self.max_step)


class Schedule:
    """Index of each stage's law data, and when to prepare it.

    Fixed steps: the law is prepared once at the stage times of the whole
    grid (nodes ``u`` = the distinct ``c`` and 1; step ``k`` starts at index
    ``k (len(u) − 1)``, its end is the next step's start). Adaptive steps:
    prepared per attempt at ``t + h (c₁ ... c_{s−1}, 1, c_extra ...)``.
    """

    def __init__(self, tableau, grid: NDArray | None, extra: bool):
        self.tab, self.grid = tableau, grid
        c = tableau.c
        if grid is not None:
            u = np.unique(np.r_[c, 1.0])
            self.width = len(u) - 1
            self.pos = np.searchsorted(u, c)
            hs = np.diff(grid)
            self.tau = np.r_[(grid[:-1, None] + u[None, :-1] * hs[:, None]).ravel(),
                             grid[-1]]
        else:
            self.width = 0
            fr = [c[1:], [1.0]]
            if extra and tableau.dense is not None:
                fr.append(tableau.dense.c_extra)
            self.fracs = np.concatenate(fr)
            self.pos = np.r_[0, np.arange(tableau.nstages - 1)]
        self.offset = 0

    def start(self, laws, t: float) -> None:
        """Prepare the data at the first time (index 0)."""
        if self.grid is not None:
            for law in laws:
                law.prepare(self.tau)
        else:
            self.point(laws, t)

    def point(self, laws, t: float) -> None:
        if self.grid is None:
            for law in laws:
                law.prepare(np.array([t]))
            self.offset = 0

    def attempt(self, laws, k: int, t: float, h: float) -> None:
        if self.grid is not None:
            self.offset = k * self.width
            return
        for law in laws:
            law.prepare(t + h * self.fracs)

    def stage(self, i: int) -> int:
        return self.offset + int(self.pos[i])

    def stages(self) -> list[int]:
        """Indices of the stages 0 ... s − 1 of the current step."""
        return (self.offset + self.pos).tolist()

    @property
    def end(self) -> int:
        return self.offset + (self.width if self.grid is not None
                              else self.tab.nstages - 1)

    def extra(self, e: int) -> int:
        return self.tab.nstages + e


class Divergence:
    """Divergence per member: non-finite state, ‖s‖ > max_error, collapse."""

    def __init__(self, B: int, space, t1: float, max_error: float, batch: bool):
        n = space.nstates
        self.space, self.batch, self.max_error = space, batch, float(max_error)
        self.flag = np.zeros(B, bool)
        self.time = np.full(B, np.nan)
        self.cause = [""] * B
        self.last_t = np.full(B, t1)
        self.last_x = np.full((B, n), np.nan)
        self.last_u = [None] * B
        self.vel = space.velocity_indices

    def _record(self, b, t, cause, last):
        self.flag[b], self.time[b] = True, t
        self.cause[b] = f"member {b}: {cause}" if self.batch else cause
        if last is not None:
            self.last_t[b], self.last_x[b], self.last_u[b] = last

    def fail(self, t: float, cause: str, active, Y: NDArray, U: NDArray,
             t_last: float) -> None:
        """Every active member stops at ``t`` (the last valid state at ``t_last``)."""
        for r, b in enumerate(active):
            self._record(int(b), t, cause, (t_last, Y[r], U[r]))

    def check(self, t: float, y, s, active, prev) -> NDArray | None:
        """Rows of ``y`` (members ``active``) that diverged at ``t``, or None.

        ``s`` is the error of ``y`` (None without a reference); ``prev`` the
        last (t, Y (B, n), U (B, m)) of the active members.
        """
        n2 = None
        if s is not None:  # every state entry enters s: a NaN makes ‖s‖² NaN
            n2 = _dot(s, s)  # (summed in order: a member's test is its own)
            if type(n2) is float:
                ok = n2 <= self.max_error ** 2 and n2 - n2 == 0.0
            else:
                ok = np.all(n2 <= self.max_error ** 2) and np.isfinite(n2).all()
            if ok:
                return None
        Y = np.atleast_2d(ManifoldIntegrator.array(y))
        if s is None and np.isfinite(Y).all() and np.all(
                np.abs(Y[:, self.vel]) <= self.max_error):
            return None
        S = None if s is None else np.atleast_2d(ManifoldIntegrator.array(s))
        u = prev[2]
        prev = (prev[0], np.atleast_2d(ManifoldIntegrator.array(prev[1])),
                np.atleast_2d(u if u.ndim == 1 else u.T))
        return self._classify(t, Y, S, None if n2 is None else
                              np.sqrt(np.atleast_1d(n2)), active, prev)

    def _classify(self, t, Y, S, ns, active, prev):
        bad = ~np.isfinite(Y).all(axis=1)
        if S is not None:
            big = ~(ns <= self.max_error)
        else:
            big = ~(np.abs(Y[:, self.vel]).max(axis=1) <= self.max_error)
        big &= ~bad
        xl, sl = self.space.state_labels, self.space.error_labels
        rows = np.flatnonzero(bad | big)
        for r in rows:
            if bad[r]:
                col = int(np.flatnonzero(~np.isfinite(Y[r]))[0])
                cause = (f"state became non-finite at t = {t:.6g}: {xl[col]!r} = "
                         f"{Y[r, col]}; last finite state at t = {prev[0]:.6g}")
                last = (prev[0], prev[1][r], prev[2][r])
            elif S is not None:
                col = int(np.argmax(np.abs(S[r])))
                cause = (f"error norm ||s|| = {np.linalg.norm(S[r]):.4g} exceeded "
                         f"max_error = {self.max_error:g} at t = {t:.6g} (largest "
                         f"entry {sl[col]!r} = {S[r, col]:.4g})")
                last = (t, Y[r], prev[2][r])  # u at t not computed: hold the last
            else:
                col = int(self.vel[np.argmax(np.abs(Y[r, self.vel]))])
                cause = (f"velocity {xl[col]!r} = {Y[r, col]:.4g} exceeded "
                         f"max_error = {self.max_error:g} at t = {t:.6g}")
                last = (t, Y[r], prev[2][r])
            self._record(int(active[r]), t, cause, last)
        return rows


class Recorder:
    """Saved samples; inputs of dense outputs are filled in after the run."""

    def __init__(self, B: int, n: int, m: int):
        self.B, self.n, self.m = B, n, m
        self.t, self.x, self.u, self.pending = [], [], [], []

    def save(self, t: float, y, u: NDArray | None, active: NDArray) -> None:
        X = np.atleast_2d(ManifoldIntegrator.array(y))
        if u is None:  # computed by fill()
            self.pending.append((len(self.t), t, y, active))
            U = np.full((len(X), self.m), np.nan)
        else:
            U = np.atleast_2d(u if u.ndim == 1 else u.T)
        if len(active) != self.B:
            Xf = np.full((self.B, self.n), np.nan)
            Uf = np.full((self.B, self.m), np.nan)
            Xf[active], Uf[active] = X, U
            X, U = Xf, Uf
        self.t.append(t)
        self.x.append(np.array(X))
        self.u.append(np.array(U))

    def fill(self, law: Law) -> None:
        """Inputs at the dense-output samples: the law at their states, with
        its data prepared at all their times in one call."""
        if not self.pending:
            return
        law.prepare(np.array([p[1] for p in self.pending]))
        for j, (i, t, y, active) in enumerate(self.pending):
            u = law(j, t, y)
            self.u[i][active] = np.atleast_2d(u if u.ndim == 1 else u.T)

    def arrays(self) -> tuple[NDArray, NDArray, NDArray]:
        if not self.t:
            return (np.zeros(0), np.zeros((self.B, 0, self.n)),
                    np.zeros((self.B, 0, self.m)))
        return (np.asarray(self.t, dtype=float), np.stack(self.x, axis=1),
                np.stack(self.u, axis=1))


class _Progress:
    """A tqdm bar in per mille of the horizon (if tqdm is installed)."""

    def __init__(self, on: bool, t0: float, t1: float):
        self.bar, self.pos, self.t0, self.span = None, 0, t0, t1 - t0
        if on:
            try:
                from tqdm.auto import tqdm

                self.bar = tqdm(total=1000, desc="simulate", unit="‰", leave=False)
            except ImportError:  # pragma: no cover - tqdm is a dependency
                self.bar = None

    def update(self, t: float) -> None:
        if self.bar is not None:
            p = int(1000 * (t - self.t0) / self.span)
            if p > self.pos:
                self.bar.update(p - self.pos)
                self.pos = p

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _rms_max(a) -> float:
    """Largest member RMS over the entries of a row container."""
    a = np.asarray(a, dtype=float)
    return float(np.sqrt(np.mean(a * a, axis=0)).max())


class Loop:
    """One stepping loop for fixed and adaptive methods.

    Parameters
    ----------
    integ : ManifoldIntegrator
    law : Law
        The controller (with its limits and measurement noise).
    settings : Settings
    reference : Reference-like, optional
        What ``s`` and the ``max_error`` test are measured against.
    convention : str
        Error map of ``s``.
    disturbance : Disturbance, optional
        Added to the plant input at every evaluation.
    batch : bool
        Whether the caller passed a batch (divergence causes name members).
    recorder : callable, optional
        ``recorder(loop, B)`` returns the object that receives the saved
        samples (``save``, ``fill``, ``arrays``); default :class:`Recorder`.
    """

    def __init__(self, integ: ManifoldIntegrator, law: Law, settings: Settings, *,
                 reference=None, convention="consistent", disturbance=None,
                 batch=False, recorder=None):
        self.integ, self.law, self.s = integ, law, settings
        self.tab, self.space = integ.tableau, integ.space
        self.reference, self.convention = reference, convention
        self.disturbance, self.batch = disturbance, batch
        self.make_recorder = recorder
        #: called with the time after every step instead of the progress bar
        self.on_step = None
        self.noisy = law if isinstance(law, Noisy) else None
        gain = law.gain
        self.shared = gain is not None and gain.reference is reference
        self.reuse = self.shared and self.noisy is None and law.uses_error
        self.adaptive = self.tab.embedded
        self.breaks, self.is_sample = breakpoints(settings, fixed=not self.adaptive)
        grid = ends = None
        if not self.adaptive:
            grid, ends = refine(fixed_grid(settings.t0, self.breaks, settings.dt),
                                settings.substeps)
        self.control = (AdaptiveSteps(settings, self.tab.error_order) if self.adaptive
                        else FixedSteps(grid, ends))
        #: indices of the user's grid points in ``grid`` (None: all of them)
        self.user_points = None if ends is None else np.flatnonzero(np.r_[True, ends])
        self.schedule = Schedule(self.tab, grid, extra=settings.t_out is not None)
        self.laws = [law] + ([disturbance] if disturbance is not None else [])
        self.xd_grid = None
        if reference is not None and not self.shared and grid is not None:
            xd = np.asarray(reference.state(grid), dtype=float)
            self.xd_grid = xd.reshape(len(grid), -1)
        self.hold = settings.sample_time is not None
        self.nfev = self.nacc = self.nuser = 0
        self.u_hold = None

    def reference_on_grid(self) -> tuple | None:
        """``(grid, x_d, u_d or None)`` of a fixed-step run, as evaluated for
        the run (no second evaluation of a costly reference), else None."""
        grid = self.schedule.grid
        if grid is None or self.reference is None:
            return None
        pts = slice(None) if self.user_points is None else self.user_points
        if self.shared:
            g, w = self.law.gain, max(self.schedule.width, 1)
            return grid[pts], g.xd_array[::w][pts], g.ud[::w][pts]
        return grid[pts], np.asarray(self.xd_grid)[pts], None

    # small helpers ---------------------------------------------------------
    def _xd(self, k: int, t: float, like):
        """``x_d`` at the end of step ``k`` (time ``t``), shaped like ``like``."""
        if self.reference is None:
            return None
        if self.shared:
            return self.law.gain.xd_at(self.schedule.end if k else 0, like)
        if self.xd_grid is not None:
            xd = self.xd_grid[k]
        else:
            xd = np.asarray(self.reference.state(t), dtype=float).reshape(-1)
        return xd.tolist()  # (one reference for all members: floats)

    def _error(self, y, xd):
        if xd is None:
            return None
        return self.space.rows.error(y, xd, None, self.convention)

    def _plant_u(self, j: int, t: float, y, u):
        return u if self.disturbance is None else u + self.disturbance(j, t, y)

    def _u(self, j: int, t: float, y, s=None):
        if self.hold:
            return self.u_hold
        return self.law(j, t, y, s if self.reuse else None)

    def _stage_input(self, i: int, t: float, y):
        j = self._j[i]
        u = self.u_hold if self.hold else self.law(j, t, y)
        return u if self.disturbance is None else u + self.disturbance(j, t, y)

    def _extra_input(self, e: int, t: float, y):
        j = self.schedule.extra(e)
        return self._plant_u(j, t, y, self._u(j, t, y))

    def _derivative(self, j: int, t: float, y, u):
        self.nfev += 1
        return self.integ.derivative(t, y, self._plant_u(j, t, y, u))

    def _keep(self, rows, *items):
        """Drop the diverged ``rows`` from the active members and ``items``."""
        if rows is None or not len(rows):
            return items
        keep = np.setdiff1d(np.arange(len(self.active)), rows)
        self.active = self.active[keep]

        def cols(a):
            if a is None:
                return a
            if isinstance(a, list):
                return a if is_single(a) else [r[keep] if np.ndim(r) else r
                                              for r in a]
            return a if a.ndim == 1 else a[..., keep]

        self.u_hold = cols(self.u_hold)
        if self.noisy is not None:
            self.noisy.keep(keep)
        if self.disturbance is not None:
            self.disturbance.keep(keep)
        self.integ.keep(keep)
        return tuple(cols(a) for a in items)

    def _fail(self, t: float, cause: str) -> None:
        Y = np.atleast_2d(ManifoldIntegrator.array(self.y))
        U = np.atleast_2d(self.u if self.u.ndim == 1 else self.u.T)
        self.div.fail(t, cause, self.active, Y, U, self.t)
        self.active = self.active[:0]

    # the run ---------------------------------------------------------------
    def run(self, x0: NDArray) -> LoopResult:
        """Integrate the members ``x0`` (shape (B, n)) over the horizon."""
        s, B = self.s, len(x0)
        self.active = np.arange(B)
        self.div = Divergence(B, self.space, s.t1, s.max_error, self.batch)
        self.rec = (Recorder(B, self.space.nstates, self.integ.plant.ninputs)
                    if self.make_recorder is None else self.make_recorder(self, B))
        bar = _Progress(s.progress and self.on_step is None, s.t0, s.t1)
        tick = bar.update if self.on_step is None else self.on_step
        try:
            with np.errstate(all="ignore"):
                # one member of a batch is a batch of one: the same arithmetic
                # as in any other batch (a single run uses Python floats)
                if self._start(self.integ.rows(x0 if self.batch else x0[0])):
                    while self._advance():
                        tick(self.t)
        finally:
            bar.close()
        with np.errstate(all="ignore"):
            self.rec.fill(self.law)
        t, X, U = self.rec.arrays()
        stats = {}
        c = self.control
        if self.adaptive:
            stats = dict(nsteps=self.nacc, nrejected=c.nrejected, nfev=self.nfev,
                         min_step=c.hmin_taken, max_step=c.hmax_taken)
        elif c.ends is not None:  # sub-steps (of the steps taken)
            stats = dict(nsteps=self.nuser, nsubsteps=self.nacc - self.nuser,
                         substeps_from=float(c.grid[np.argmax(~c.ends)]))
        d = self.div
        return LoopResult(t, X, U, d.flag, d.time, d.cause,
                          (d.last_t, d.last_x, d.last_u), self.nuser, stats, self,
                          getattr(self.rec, "summary", None))

    def _start(self, y) -> bool:
        s = self.s
        t = self.t = s.t0
        self.schedule.start(self.laws, t)
        if self.noisy is not None:
            self.noisy.draw(y)
        sv = self._error(y, self._xd(0, t, y))
        m = self.integ.plant.ninputs
        nan_u = np.full(m if is_single(y) else (m,) + np.shape(y[0]), np.nan)
        gone = self.div.check(t, y, sv, self.active, (t, y, nan_u))
        y, sv = self._keep(gone, y, sv)
        if not len(self.active):
            return False
        self.u_hold = None
        u = self.law(0, t, y, sv if self.reuse else None)
        self.u_hold = u if self.hold else None
        self.y, self.u, self.err = y, u, sv
        self.ie = 0
        if s.t_out is None or abs(s.t_out[0] - t) <= s.snap:
            self.rec.save(t, y, u, self.active)
            self.ie = 1
        self.f = self._derivative(0, t, y, u)
        self.ib = 0
        if self.adaptive:
            self.control.h = self._first_step()
        return True

    def _first_step(self) -> float:
        """Hairer–Nørsett–Wanner's initial step (II.4), or the given ``dt``."""
        s, g, c = self.s, self.integ.group, self.control
        if s.dt is not None:
            return min(float(s.dt), c.max_step)
        y, f = self.y, self.f
        rows = np.array if is_single(y) else stack_rows
        scale = rows(g.scale(y))
        sc0 = s.atol + s.rtol * scale
        d0 = _rms_max(scale / sc0)
        f = rows(f)
        d1 = _rms_max(f / sc0)
        h = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
        h = min(h, c.max_step)
        t1 = s.t0 + h
        self.schedule.point(self.laws, t1)
        y1 = g.act(y, self.integ.combine(h, np.ones(1), f[None]))
        f1 = rows(self._derivative(0, t1, y1, self._u(0, t1, y1)))
        if not np.isfinite(f1).all():
            return h
        d2 = _rms_max((f1 - f) / sc0) / h
        dm = max(d1, d2)
        h1 = (max(1e-6, h * 1e-3) if dm <= 1e-15
              else (0.01 / dm) ** (1.0 / (self.tab.order + 1)))
        return min(100 * h, h1, c.max_step)

    def _advance(self) -> bool:
        """One accepted step (with its rejected attempts); False at the end."""
        c = self.control
        t, y, ib = self.t, self.y, self.ib
        tb = self.breaks[ib]
        sample = bool(self.is_sample[ib])
        while True:
            h, hit = c.propose(t, tb)
            why = c.failure(t, h) if self.adaptive else None
            if why is not None:
                self._fail(t, why)
                return False
            tn = tb if hit else t + h
            try:
                end = self._attempt(t, h, tn, y, hit and sample)
            except StageDiverged as exc:
                if not self.adaptive:
                    self._fail(t + h, f"{exc} during the step from t = {t:.6g}; "
                                      f"last finite state at t = {t:.6g}")
                    return False
                c.reject(np.inf)  # a non-finite stage: the step was too large
                continue
            if end is None:  # every member diverged at the step end (fixed steps)
                return False
            if not self.adaptive or end[-1] <= 1.0:
                break
            c.reject(end[-1])
        yn, th, K, sn, un, fn, err = end
        self.nacc += 1
        self.nuser += c.next_is_user_end
        if self.adaptive and self.s.t_out is not None:
            self._dense(t, h, K, th, tn)
        c.accept(err, h)
        if self.adaptive:  # fixed steps tested the new point in _attempt
            gone = self.div.check(tn, yn, sn, self.active, (t, y, self.u))
            yn, sn, un, fn = self._keep(gone, yn, sn, un, fn)
            if not len(self.active):
                return False
        if hit and sample:  # sample instant: new measurement noise, new held input
            if self.noisy is not None:
                self.noisy.draw(yn)
            self.u_hold = None
            self.u_hold = un = self.law(self.schedule.end, tn, yn,
                                        sn if self.reuse else None)
            fn = self._derivative(self.schedule.end, tn, yn, un)
        self.t, self.y, self.u, self.f, self.err = tn, yn, un, fn, sn
        last = hit and ib == len(self.breaks) - 1
        if c.user_end:  # (sub-steps are not output samples)
            self._output(tn, last)
        self.ib += bool(hit)
        return not last

    def _attempt(self, t, h, tn, y, sample_end):
        """Stages and step-end values ``(y₁, θ, K, s₁, u₁, f₁, err)``, or None
        if every member diverged (fixed steps test the new point first)."""
        tab, fixed = self.tab, not self.adaptive
        k = self.control.k if fixed else 0
        self.schedule.attempt(self.laws, k, t, h)
        self._j = self.schedule.stages()
        nx = len(tab.dense.c_extra) if (tab.dense is not None
                                        and self.s.t_out is not None) else 0
        K = np.empty((tab.nstages + 1 + nx, self.integ.group.nalg)
                     + (() if is_single(y) else np.shape(y[0])))
        store_rows(K[0], self.f)
        yn, th = self.integ.attempt(t, h, y, K, self._stage_input)
        self.nfev += tab.nstages - 1
        sn = self._error(yn, self._xd(k + 1, tn, yn))
        if fixed:  # divergence first, then the inputs of the survivors
            gone = self.div.check(tn, yn, sn, self.active, (t, y, self.u))
            yn, sn = self._keep(gone, yn, sn)
            if not len(self.active):
                return None
            if self.noisy is not None and not self.hold \
                    and self.control.next_is_user_end:  # noise per step of dt
                self.noisy.draw(yn)
            if sample_end:  # the new held input is computed by the caller
                return yn, th, K, sn, None, None, 0.0
        j = self.schedule.end
        try:
            un = self._u(j, tn, yn, sn)
            fn = self._derivative(j, tn, yn, un)
        except (ArithmeticError, np.linalg.LinAlgError, ValueError) as exc:
            if np.isfinite(ManifoldIntegrator.array(yn)).all():
                raise
            raise StageDiverged(f"{type(exc).__name__} in the plant or controller "
                                f"at a non-finite state: {exc}") from exc
        err = 0.0
        if self.adaptive:
            store_rows(K[tab.nstages], self.integ.group.dexpinv(th, fn))
            err = float(np.max(self.integ.error_norm(K, h, y, yn, self.s.atol,
                                                     self.s.rtol)))
        return yn, th, K, sn, un, fn, err

    def _dense(self, t, h, K, th, tn) -> None:
        """Dense output at the output times strictly inside the step."""
        s = self.s
        hi = int(np.searchsorted(s.t_out, tn - s.snap))
        if hi <= self.ie:
            return
        touts = s.t_out[self.ie:hi]
        ys = self.integ.dense(t, h, self.y, K, th, (touts - t) / h, self._extra_input)
        self.nfev += len(self.tab.dense.c_extra)
        for to, yo in zip(touts, ys):
            self.rec.save(to, yo, self.u_hold, self.active)
        self.ie = hi

    def _output(self, t: float, last: bool) -> None:
        s = self.s
        if s.t_out is None:
            if self.nuser % s.save_every == 0 or last:
                self.rec.save(t, self.y, self.u, self.active)
        elif self.ie < len(s.t_out) and abs(s.t_out[self.ie] - t) <= s.snap:
            self.rec.save(t, self.y, self.u, self.active)
            self.ie += 1
