"""Former home of the paper's cases and the demo; now :mod:`ltvgeo.paper`.

A re-export kept for code written against ``ltvgeo.demos``; import from
:mod:`ltvgeo.paper`.
"""

from .paper import *  # noqa: F401,F403
from .paper import __all__  # noqa: F401
