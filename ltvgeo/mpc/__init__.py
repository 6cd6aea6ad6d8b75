"""Variation-based linear MPC and the discrete-time TV-LQR.

* :func:`variation_mpc` (:mod:`.api`): a condensed QP per sample on the
  variation model, with limits on the applied input and on the error;
* :func:`discrete_tvlqr`, :func:`zoh_discretize` (:mod:`.discrete`): the
  exact zero-order-hold model along the reference and its Riccati recursion;
* :func:`rotor_thrust_limits`, :func:`rotor_mixer` (:mod:`.rotors`): per-rotor
  thrust limits of a quadrotor as limits on (f, M).
"""

from .api import (  # noqa: F401
    MPCFallbackWarning,
    MPCPlan,
    MPCStepRecord,
    VariationMPC,
    create_variation_mpc_iosystem,
    variation_mpc,
)
from .discrete import (  # noqa: F401
    DiscreteTVLQR,
    discrete_tvlqr,
    held_feedforward,
    zoh_discretize,
)
from .limits import InputLimits  # noqa: F401
from .rotors import rotor_mixer, rotor_thrust_limits, rotor_thrusts  # noqa: F401

__all__ = ["variation_mpc", "VariationMPC", "MPCPlan", "MPCStepRecord",
           "MPCFallbackWarning", "create_variation_mpc_iosystem", "discrete_tvlqr",
           "DiscreteTVLQR", "zoh_discretize", "held_feedforward", "InputLimits",
           "rotor_mixer",
           "rotor_thrust_limits", "rotor_thrusts"]
