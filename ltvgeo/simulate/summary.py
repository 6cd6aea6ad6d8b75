"""On-line reductions of a run: what a robustness study keeps of each member.

A study of a thousand members over thousands of steps needs, per member,
the initial, final and largest magnitude of each of the paper's metrics,
the settling time of the headline metrics, ``‖s‖`` at the start and the end
(for the outcome) and the largest applied input, not every state (a
thousand quadrotor-load runs of 5000 steps are 1 GB of samples).
:class:`SummaryRecorder` takes the place of the loop's sample recorder and
updates these reductions at every saved sample, with the same definitions
as :class:`~ltvgeo.TrackingResponse` (``metric_norm``, ``settling_time``,
``final_errors``, ``outcome``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..geometry import _dot
from .response import headline_metrics, thresholds

__all__: list[str] = []  # used by ltvgeo.studies


@dataclass
class Summary:
    """Per-member reductions of a run (arrays of shape (B,) or (B, m)).

    ``initial``, ``final``, ``max``: metric key → magnitude (``final`` NaN
    for a member that diverged, as in a batch response); ``settling``:
    headline key → settling time (``inf`` if not settled); ``s0``, ``s1``:
    ``‖s‖`` at the first and last sample (``s1`` NaN if diverged);
    ``max_input``: largest ``|u|`` per input; ``t_end``: time of the last
    sample of each member.
    """

    initial: dict
    final: dict
    max: dict
    settling: dict
    s0: NDArray
    s1: NDArray
    max_input: NDArray
    t_end: NDArray


class SummaryRecorder:
    """Receives the loop's saved samples and keeps only their reductions.

    Parameters
    ----------
    loop : Loop
        The loop (its reference, error state and step index are read at
        each sample).
    B : int
        Number of members.
    tol : dict, optional
        Thresholds of the settling times (default
        :data:`~ltvgeo.simulate.CONVERGED_TOL`).
    """

    def __init__(self, loop, B: int, tol: dict | None = None):
        self.loop, self.B = loop, B
        space = loop.space
        self.rows = space.rows
        self.keys = [k for _, _, k in space.metric_keys()]
        th = thresholds(tol)
        self.heads = {pub: th[key] for pub, key in headline_metrics(space)}
        nan = np.full(B, np.nan)
        self.initial = {k: nan.copy() for k in self.keys}
        self.last = {k: nan.copy() for k in self.keys}
        self.max = {k: nan.copy() for k in self.keys}
        self.settle = {k: nan.copy() for k in self.heads}
        self.s0, self.s1 = nan.copy(), nan.copy()
        self.umax = np.full((B, loop.integ.plant.ninputs), np.nan)
        self.t_end = nan.copy()
        self.n = 0

    def save(self, t: float, y, u, active: NDArray) -> None:
        loop = self.loop
        if loop.reference is None:
            raise ValueError("a study needs a reference (the controller's, or "
                             "reference=) to measure its errors against")
        k = loop.control.k if not loop.adaptive else 1
        xd = loop._xd(k if self.n else 0, t, y)
        # all members alive: whole arrays (views) instead of fancy indexing
        sel = slice(None) if len(active) == self.B else active
        first = self.n == 0
        for key, v in self.rows.metric_norms(y, xd).items():
            self.last[key][sel] = v
            if first:
                self.initial[key][sel] = v
                self.max[key][sel] = v
            else:
                m = self.max[key]
                m[sel] = np.fmax(m[sel], v)
            if key in self.settle:
                st = self.settle[key]
                cur = st[sel]
                st[sel] = np.where(v < self.heads[key],
                                   np.where(cur == cur, cur, t), np.nan)
        ns = np.sqrt(_dot(loop.err, loop.err))
        if first:
            self.s0[sel] = ns
        self.s1[sel] = ns
        if u is not None:
            ua = np.abs(u).T
            self.umax[sel] = np.fmax(self.umax[sel], ua)
        self.t_end[sel] = t
        self.n += 1

    def fill(self, law) -> None:
        """(Dense-output inputs are not recorded by a summary.)"""

    def arrays(self):
        return (np.zeros(0), np.zeros((self.B, 0, self.loop.space.nstates)),
                np.zeros((self.B, 0, self.loop.integ.plant.ninputs)))

    @property
    def summary(self) -> Summary:
        """The reductions, with the diverged members' final values NaN."""
        div = self.loop.div.flag
        final = {k: np.where(div, np.nan, v) for k, v in self.last.items()}
        settle = {k: np.where(div | np.isnan(v), np.inf, v)
                  for k, v in self.settle.items()}
        return Summary(initial=self.initial, final=final, max=self.max,
                       settling=settle, s0=self.s0,
                       s1=np.where(div, np.nan, self.s1), max_input=self.umax,
                       t_end=self.t_end)
