"""Robustness studies: Monte Carlo runs, random initial states, regions of attraction.

:func:`monte_carlo` runs a closed loop from many initial states (each trial
with its own plant parameters, disturbance and measurement-noise stream)
as vectorized batches, keeping per trial what a study needs (outcome,
final and largest errors, settling time, divergence), on an engine: this
process, local processes, or a Dask cluster (:mod:`.engines`; the results
do not depend on the engine or the chunking). :func:`sample_states` draws
initial states uniformly on geodesic balls about a reference state, and
:func:`region_of_attraction` finds the largest converging initial error
along given directions by batched bisection.

Modules: :mod:`.montecarlo`, :mod:`.sampling`, :mod:`.attraction`,
:mod:`.engines`.
"""

from .attraction import RegionOfAttraction, region_of_attraction
from .montecarlo import MonteCarloResult, StudySummary, monte_carlo, per_trial
from .sampling import sample_states

__all__ = ["monte_carlo", "MonteCarloResult", "StudySummary", "per_trial",
           "sample_states", "region_of_attraction", "RegionOfAttraction"]
