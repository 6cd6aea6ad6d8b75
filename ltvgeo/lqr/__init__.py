"""Finite-horizon time-varying LQR on an LTV error model.

* :mod:`~ltvgeo.lqr.api` — :func:`finite_horizon_lqr` and
  :func:`create_tvlqr_iosystem`;
* :mod:`~ltvgeo.lqr.table` — :class:`FiniteHorizonLQR`, the gain table
  (interpolation, the controller, save/load/export);
* :mod:`~ltvgeo.lqr.files` — the gain-file formats and
  :class:`GainFileError`;
* :mod:`~ltvgeo.lqr.riccati` — the Riccati solvers (modified-Magnus
  interval maps, grids, error control);
* :mod:`~ltvgeo.lqr.reduced` — reduced coordinates of constrained models.

Gains follow python-control's and Drake's sign: ``K = R⁻¹ Bᵀ S`` and
``u = u_d - K s``.
"""

from .api import create_tvlqr_iosystem, finite_horizon_lqr
from .files import GainExport, GainFileError
from .table import FiniteHorizonLQR

__all__ = ["finite_horizon_lqr", "FiniteHorizonLQR", "create_tvlqr_iosystem",
           "GainFileError", "GainExport"]
