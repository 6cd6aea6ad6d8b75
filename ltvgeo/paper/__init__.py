"""The paper's cases, the demo and the reproduction (Wu & Sreenath, Section VI).

``cases``
    :func:`paper_case`: plant, flat-output reference, LQR weights and
    initial states of each of the three systems, with named parameter sets
    (:data:`PARAMETER_SETS`).
``demo``
    :func:`run_demo`: the whole pipeline on one case, reported stage by
    stage (``python -m ltvgeo demo SYSTEM``).
``reproduce``
    :func:`reproduce` and one function per figure: the paper's Figs 3–7,
    their table and PNGs (``python -m ltvgeo reproduce``).
"""

from .cases import (
    DEFAULT_PARAMS,
    PARAMETER_SETS,
    SYSTEMS,
    PaperCase,
    ParameterSet,
    paper_case,
)
from .demo import format_summary, run_demo
from .reproduce import (
    REPRO_MAPS,
    attraction_fraction,
    format_reproduction,
    reproduce,
    reproduce_fig3,
    reproduce_fig4,
    reproduce_fig7,
    reproduce_quadload,
)

__all__ = ["PaperCase", "ParameterSet", "paper_case", "SYSTEMS", "PARAMETER_SETS",
           "DEFAULT_PARAMS", "run_demo", "format_summary", "reproduce",
           "reproduce_fig3", "reproduce_fig4", "reproduce_quadload",
           "reproduce_fig7", "format_reproduction", "attraction_fraction",
           "REPRO_MAPS"]
