"""Dynamically feasible references for tests, built by tight integration,
and the closed-form attitude of issue 6's tumbling 3D-pendulum reference.

``simulated_reference`` integrates the plant from ``x0`` under a smooth input
``u_fn`` with DOP853 (rtol 1e-13) and wraps the dense output: its residual is
~1e-10, far below the ε² ≥ 1e-8 mismatches the linearization tests resolve.
"""

import numpy as np
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from ltvgeo import Reference, so3_exp


def random_state(space, rng, speed=1.0):
    parts = []
    for c in space.components:
        if c.kind == "euclidean":
            parts.append(rng.normal(size=2 * c.dim))
        elif c.kind == "s2":
            q = rng.normal(size=3)
            q /= np.linalg.norm(q)
            parts.append(np.r_[q, speed * np.cross(q, rng.normal(size=3))])
        else:
            R = Rotation.random(random_state=rng.integers(1 << 31)).as_matrix()
            parts.append(np.r_[R.ravel(), speed * rng.normal(size=3)])
    return np.concatenate(parts)


def simulated_reference(plant, x0, u_fn, T=1.0):
    sol = solve_ivp(lambda t, x: plant.vector_field(t, x, u_fn(t)), (0, T), x0,
                    method="DOP853", rtol=1e-13, atol=1e-13, dense_output=True)
    assert sol.success

    def state(t):
        return np.moveaxis(np.asarray(sol.sol(t)), 0, -1)

    def inp(t):
        return np.array(u_fn(t), dtype=float)

    return Reference(state, inp, (0.0, T))


def rz_rx_tumbling(t):
    """R_z(1.5 t) R_x(0.6 sin 2t), issue 6's tumbling reference (analytic in
    t, so flat-output references can evaluate it on complex circles)."""
    t = np.asarray(t)
    return so3_exp(1.5 * t[..., None] * [0, 0, 1.0]) @ \
        so3_exp(0.6 * np.sin(2 * t)[..., None] * [1.0, 0, 0])

