"""References: trajectories ``(x_d(t), u_d(t))`` to track and to linearize along.

* :mod:`~ltvgeo.reference.core` — :class:`Reference` (callables, flat
  outputs, tables), :class:`FlatSingularityError`;
* :mod:`~ltvgeo.reference.fit` — on-manifold splines through samples
  (:meth:`Reference.from_response`, :meth:`Reference.resample`) and
  certified tables (:meth:`Reference.tabulate`);
* :mod:`~ltvgeo.reference.trajectories` — smooth flat outputs through
  waypoints (minimum snap / crackle splines).
"""

from .core import FlatSingularityError, Reference, require_nonzero
from .trajectories import waypoint_trajectory, yaw_trajectory

__all__ = ["FlatSingularityError", "Reference", "require_nonzero",
           "waypoint_trajectory", "yaw_trajectory"]
