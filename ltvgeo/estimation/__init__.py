"""State estimation on the manifold: the variation-based EKF.

* :mod:`~ltvgeo.estimation.filter` — :class:`VariationEKF` (prediction on
  the manifold, covariance from the variation model about the estimate,
  updates in the measurements' own spaces, the constraint update);
* :mod:`~ltvgeo.estimation.measurements` — sensor models and the shipped
  ones (positions, body vectors, gyroscopes, directions, full state);
* :mod:`~ltvgeo.estimation.feedback` — :func:`simulate_output_feedback`
  (plant, seeded sensors, filter and controller in one sampled-data loop)
  and :class:`EstimationResponse`;
* :mod:`~ltvgeo.estimation.iosys` — :func:`create_vekf_iosystem` and
  :func:`create_sensor_iosystem` (python-control);
* :mod:`~ltvgeo.estimation.consistency` — NEES and χ² bounds;
* :mod:`~ltvgeo.estimation.embedding` — :class:`EmbeddedEKF`, the EKF on
  the Euclidean embedding, for comparison.
"""

from .consistency import chi2_bounds, nees
from .embedding import EmbeddedEKF
from .feedback import EstimationResponse, replay, simulate_output_feedback
from .filter import FilterDivergence, Innovation, VariationEKF, project_covariance
from .iosys import create_sensor_iosystem, create_vekf_iosystem
from .measurements import (
    Measurement,
    StateValues,
    UnitVectorValues,
    VectorValues,
    body_vector,
    direction,
    full_state,
    gyroscope,
    point_position,
)

__all__ = ["VariationEKF", "FilterDivergence", "Innovation", "project_covariance",
           "Measurement", "VectorValues", "UnitVectorValues", "StateValues",
           "point_position", "body_vector", "gyroscope", "direction", "full_state",
           "simulate_output_feedback", "EstimationResponse", "replay", "nees",
           "chi2_bounds", "create_vekf_iosystem", "create_sensor_iosystem",
           "EmbeddedEKF"]
