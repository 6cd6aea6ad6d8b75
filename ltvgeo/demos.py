"""Former home of the paper's cases and the demo; now :mod:`ltvgeo.paper`.

A re-export kept while other modules still import ``ltvgeo.demos``.
"""

from .paper import *  # noqa: F401,F403
from .paper import __all__  # noqa: F401
