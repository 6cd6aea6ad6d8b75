"""ltvgeo: variation-based linearization of robots on SO(3), S² and ℝⁿ.

Reference trajectories, variation-based linear time-varying (LTV) error
models, controllability of constrained LTV systems, finite-horizon LQR and
closed-loop simulation on the manifold, all as python-control systems.
"""

__version__ = "0.1.0.dev0"

from .controllability import (  # noqa: F401
    ConstrainedCtrbResult,
    CtrbResult,
    constrained_controllability,
    ctrb_gramian,
    ltv_ctrb,
    reduced_ltv,
    s2_nullspace_basis,
)
from .estimation import (  # noqa: F401
    EstimationResponse,
    FilterDivergence,
    VariationEKF,
    create_vekf_iosystem,
    simulate_output_feedback,
)
from .geometry import (  # noqa: F401
    check_rotation,
    check_unit,
    hat,
    is_rotation,
    is_unit,
    psi_s2,
    psi_so3,
    s2_error,
    s2_transport,
    so3_error,
    so3_exp,
    so3_log,
    so3_transport,
    vee,
)
from .linearize import (  # noqa: F401
    LinearizationReport,
    variation_linearize,
    variation_matrices,
    verify_linearization,
)
from .lqr import (  # noqa: F401
    FiniteHorizonLQR,
    GainFileError,
    create_tvlqr_iosystem,
    finite_horizon_lqr,
)
from .ltv import LTVSystem, ltvsys  # noqa: F401
from .mpc import (  # noqa: F401
    DiscreteTVLQR,
    VariationMPC,
    create_variation_mpc_iosystem,
    discrete_tvlqr,
    rotor_thrust_limits,
    variation_mpc,
    zoh_discretize,
)
from .plant import ManifoldSystem  # noqa: F401
from .reference import (  # noqa: F401
    FlatSingularityError,
    Reference,
    waypoint_trajectory,
    yaw_trajectory,
)
from .simulate import (  # noqa: F401
    CONVERGED_TOL,
    INTEGRATORS,
    ManifoldIntegrator,
    TrackingResponse,
    simulate,
)
from .spaces import S1, S2, SO3, Component, Euclidean, ProductSpace  # noqa: F401
from .studies import (  # noqa: F401
    MonteCarloResult,
    RegionOfAttraction,
    StudySummary,
    monte_carlo,
    per_trial,
    region_of_attraction,
    sample_states,
)
from .systems import Pendulum3D, QuadrotorLoad, SphericalPendulum  # noqa: F401
from .taylor import FlatOutput, Jet, derivatives, taylor_coefficients  # noqa: F401
