"""ltvgeo: variation-based linearization of robots on SO(3), S² and ℝⁿ.

Reference trajectories, variation-based linear time-varying (LTV) error
models, controllability of constrained LTV systems, finite-horizon LQR and
closed-loop simulation on the manifold, all as python-control systems.
"""

__version__ = "0.1.0.dev0"
