"""Where the chunks of a study run: in this process, in local processes, on Dask.

A study is cut into *chunks*, contiguous ranges of trials; each chunk is one
vectorized batch (:meth:`ltvgeo.simulate.api.RunPlan.loop`) and returns the
per-member reductions of :class:`~ltvgeo.simulate.summary.SummaryRecorder`.
Every member's arithmetic depends only on its own trial (its initial state,
parameters, disturbance and noise stream), so the results are the same bit
for bit whatever the engine and the chunk size.

Engines:

``None``
    In this process, chunk after chunk, with a progress bar over the trials.
``"processes"``
    A pool of local processes (:class:`concurrent.futures.ProcessPoolExecutor`,
    one per core); the study's plan is sent once per process.
a ``dask.distributed.Client``
    The plan is scattered to the workers once, the chunks are mapped onto
    them and gathered in order (``pip install "ltvgeo[dask]"``).

Objects are serialized with cloudpickle when it is installed (it comes with
Dask), so controllers, references and disturbances may be closures; else
with pickle (module-level functions only).
"""

from __future__ import annotations

import os
import pickle
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["ENGINES"]  # (the rest: used by ltvgeo.studies.montecarlo)

#: Names of the engines besides ``None`` and a Dask client.
ENGINES = ("processes",)


@dataclass
class Chunk:
    """Trials ``start ... start + len(x0) - 1`` of a study."""

    start: int
    x0: np.ndarray
    seeds: list | None = None
    params: list | None = None
    disturbances: list | None = None
    controllers: list | None = None


@dataclass
class ChunkResult:
    """What a chunk returns: reductions and divergence per member."""

    start: int
    summary: Any
    diverged: np.ndarray
    diverged_time: np.ndarray
    diverged_cause: list


def _dumps(obj) -> bytes:
    try:
        import cloudpickle
    except ImportError:  # pragma: no cover - cloudpickle comes with dask
        return pickle.dumps(obj)
    return cloudpickle.dumps(obj)


def run_chunk(job, chunk: Chunk, on_step=None) -> ChunkResult:
    """Run one chunk of a study (``job`` holds the plan and the options).

    Parameters
    ----------
    job : Job
        :class:`ltvgeo.studies.montecarlo.Job`.
    chunk : Chunk
    on_step : callable, optional
        ``on_step(fraction)`` after every step (progress).

    Returns
    -------
    ChunkResult
    """
    from ..simulate.summary import SummaryRecorder

    B = len(chunk.x0)
    if chunk.controllers is not None:  # stateful controllers: one trial at a time
        parts = [job.single(k, chunk) for k in range(B)]
        return _concat(chunk.start, parts)
    loop = job.plan.loop(B, seeds=chunk.seeds, params=chunk.params,
                         disturbances=chunk.disturbances, batch=True,
                         recorder=lambda lp, n: SummaryRecorder(lp, n, job.tol))
    if on_step is not None:
        t0, span = job.plan.settings.t0, job.plan.settings.t1 - job.plan.settings.t0
        loop.on_step = lambda t: on_step((t - t0) / span)
    res = loop.run(chunk.x0)
    return ChunkResult(chunk.start, res.summary, res.diverged, res.diverged_time,
                       list(res.diverged_cause))


def _concat(start, parts: list[ChunkResult]) -> ChunkResult:
    from ..simulate.summary import Summary

    def cat(name):
        vals = [getattr(p.summary, name) for p in parts]
        if isinstance(vals[0], dict):
            return {k: np.concatenate([v[k] for v in vals]) for k in vals[0]}
        return np.concatenate(vals)

    fields = Summary.__dataclass_fields__
    return ChunkResult(start, Summary(**{f: cat(f) for f in fields}),
                       np.concatenate([p.diverged for p in parts]),
                       np.concatenate([p.diverged_time for p in parts]),
                       [c for p in parts for c in p.diverged_cause])


# ----------------------------------------------------------------------------
# local processes
# ----------------------------------------------------------------------------
_WORKER_JOB = None


def _init_worker(payload: bytes) -> None:
    global _WORKER_JOB
    _WORKER_JOB = pickle.loads(payload)


def _run_in_worker(payload: bytes) -> ChunkResult:
    return run_chunk(_WORKER_JOB, pickle.loads(payload))


class _Ticker:
    """Advances a bar by a chunk's members times the fraction of the horizon."""

    def __init__(self, bar, B: int):
        self.bar, self.B, self.done = bar, B, 0.0

    def __call__(self, frac: float) -> None:
        if self.bar is not None:
            self.bar.update(self.B * frac - self.done)
            self.done = self.B * frac


def _run_dask(job, chunk):
    return run_chunk(job, chunk)


def _is_dask_client(engine) -> bool:
    return type(engine).__name__ == "Client" and hasattr(engine, "scatter") \
        and hasattr(engine, "map")


def check_engine(engine):
    """Return ``engine`` if it is ``None``, ``"processes"`` or a Dask client."""
    if engine is None or _is_dask_client(engine):
        return engine
    if isinstance(engine, str):
        from .._checks import choice

        return choice(engine, "engine", ENGINES)
    raise TypeError(f"engine must be None, 'processes' or a dask.distributed.Client, "
                    f"got {type(engine).__name__}")


def workers(engine) -> int:
    """Number of parallel workers of an engine (1 in process)."""
    if engine is None:
        return 1
    if engine == "processes":
        return max(1, os.cpu_count() or 1)
    return max(1, len(engine.scheduler_info().get("workers", {})))


def run_chunks(job, chunks: list[Chunk], engine, bar=None) -> list[ChunkResult]:
    """Run the chunks on ``engine`` and return their results in order.

    Parameters
    ----------
    job : Job
    chunks : list of Chunk
    engine : None, "processes" or dask.distributed.Client
    bar : tqdm bar, optional
        Advanced by the number of trials done.
    """
    if engine is None:
        out = []
        for c in chunks:
            tick = _Ticker(bar, len(c.x0))
            out.append(run_chunk(job, c, tick))
            tick(1.0)
        return out
    if engine == "processes":
        payload = _dumps(job)
        n = min(workers(engine), len(chunks))
        with ProcessPoolExecutor(max_workers=n, initializer=_init_worker,
                                 initargs=(payload,)) as pool:
            futures = [pool.submit(_run_in_worker, _dumps(c)) for c in chunks]
            out = []
            for c, f in zip(chunks, futures):
                out.append(f.result())
                if bar is not None:
                    bar.update(len(c.x0))
        return out
    from distributed import as_completed

    job_f = engine.scatter(job, broadcast=True)
    futures = engine.map(_run_dask, [job_f] * len(chunks), chunks, pure=False)
    for f in as_completed(futures):
        if bar is not None:
            bar.update(len(chunks[futures.index(f)].x0))
    return engine.gather(futures)
