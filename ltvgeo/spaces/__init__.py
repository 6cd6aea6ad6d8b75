"""Configuration spaces: ℝⁿ, S², SO(3) and S¹ components and their products.

A *component* is a configuration together with its velocity (design.md §3):

=========  =================  ==============  ================  =====================
component  state (flattened)  kinematics      variation ``s``   retraction
=========  =================  ==============  ================  =====================
ℝⁿ         x (n), v (n)       ẋ = v           δx, δv            x_d + δx, v_d + δv
S²         q (3), ω (3)       q̇ = ω × q       ξ, δω             exp(ξ̂) q_d, ω_d + δω
SO(3)      R (9), Ω (3)       Ṙ = R Ω̂         η, δΩ             R_d exp(η̂), Ω_d + δΩ
S¹         z (2), ω (1)       ż = ω J z       δφ, δω            Rot(δφ) z_d, ω_d + δω
=========  =================  ==============  ================  =====================

Each component lives in its own module and owns all of its maps
(:mod:`ltvgeo.spaces.base` describes the hooks); :class:`ProductSpace`
stacks them: states, variations and constraint rows are concatenated in
component order. Rotation matrices are flattened row-major. All methods
accept leading batch axes.
"""

from .base import ERROR_CONVENTIONS, Component
from .circle import S1
from .euclidean import Euclidean
from .product import ProductSpace
from .rotation import SO3
from .sphere import S2

__all__ = ["Component", "Euclidean", "S2", "SO3", "S1", "ProductSpace",
           "ERROR_CONVENTIONS"]
