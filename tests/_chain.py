"""A multi-body chain written only as accelerations: a free-flying cart on ℝ³
with two spherical links in series, ℝ³ × S² × S² (issue 18).

Cart of mass M at x driven by a force F; point masses m1 at p1 = x + l1 q1
and m2 at p2 = p1 + l2 q2 on massless rigid links; gravity -g e3. With
a = ẍ, b_i = q̈_i and the link tensions λ_i (λ1 pulls the cart towards p1),
Newton's law and the link constraints |q_i| = 1 (q_i·q̈_i = -|q̇_i|²) are

    M a                          - λ1 q1         = F - M g e3
    m1 (a + l1 b1)               + λ1 q1 - λ2 q2 = -m1 g e3
    m2 (a + l1 b1 + l2 b2)               + λ2 q2 = -m2 g e3
    q1·b1 = -|q̇1|²,   q2·b2 = -|q̇2|²

an 11 × 11 linear system, so the accelerations are *rational* in the state
(their nearest complex singularity is where the system is singular), and
ω̇_i = q_i × b_i (for ω_i ⊥ q_i). ``tests/test_chain.py`` checks them by
conservation of E - F·x for a constant force.
"""

import numpy as np
from scipy.integrate import solve_ivp

from ltvgeo import S2, Euclidean, ManifoldSystem, ProductSpace, Reference

M, M1, M2, L1, L2, G = 1.0, 0.5, 0.3, 0.7, 0.5, 9.81
E3 = np.array([0.0, 0.0, 1.0])
SPACE = ProductSpace([Euclidean("x"), S2("q1"), S2("q2")])
INPUTS = ["F[0]", "F[1]", "F[2]"]


def _system(q1, w1, q2, w2, F):
    """The 11 x 11 matrix and right-hand side, batched over leading axes."""
    lead = q1.shape[:-1]
    dt = np.result_type(q1, w1, q2, w2, F, float)
    A = np.zeros(lead + (11, 11), dtype=dt)
    eye = np.eye(3)
    A[..., 0:3, 0:3] = M * eye
    A[..., 0:3, 9] = -q1
    A[..., 3:6, 0:3] = M1 * eye
    A[..., 3:6, 3:6] = M1 * L1 * eye
    A[..., 3:6, 9] = q1
    A[..., 3:6, 10] = -q2
    A[..., 6:9, 0:3] = M2 * eye
    A[..., 6:9, 3:6] = M2 * L1 * eye
    A[..., 6:9, 6:9] = M2 * L2 * eye
    A[..., 6:9, 10] = q2
    A[..., 9, 3:6] = q1
    A[..., 10, 6:9] = q2
    qd1, qd2 = np.cross(w1, q1), np.cross(w2, q2)
    rhs = np.zeros(lead + (11,), dtype=dt)
    rhs[..., 0:3] = F - M * G * E3
    rhs[..., 3:6] = -M1 * G * E3
    rhs[..., 6:9] = -M2 * G * E3
    rhs[..., 9] = -np.sum(qd1 * qd1, axis=-1)
    rhs[..., 10] = -np.sum(qd2 * qd2, axis=-1)
    return A, rhs


def accelerations(t, x, u, params):
    """Vectorized: x (..., 18), u (..., 3) -> (v̇, ω̇1, ω̇2) (..., 9)."""
    q1, w1, q2, w2 = x[..., 6:9], x[..., 9:12], x[..., 12:15], x[..., 15:18]
    A, rhs = _system(q1, w1, q2, w2, u)
    y = np.linalg.solve(A, rhs[..., None])[..., 0]
    a, b1, b2 = y[..., 0:3], y[..., 3:6], y[..., 6:9]
    return np.concatenate([a, np.cross(q1, b1), np.cross(q2, b2)], axis=-1)


def accelerations_scalar(t, x, u, params):
    """The same written as a user might: one point at a time (x of shape (18,))."""
    if np.ndim(x) != 1:
        raise ValueError("scalar-only accelerations")
    q1, w1, q2, w2 = x[6:9], x[9:12], x[12:15], x[15:18]
    A, rhs = _system(q1, w1, q2, w2, np.asarray(u))
    y = np.linalg.solve(A, rhs)
    return np.concatenate([y[0:3], np.cross(q1, y[3:6]), np.cross(q2, y[6:9])])


def plant(vectorized=True):
    acc = accelerations if vectorized else accelerations_scalar
    return ManifoldSystem(SPACE, acc, inputs=INPUTS, vectorized=vectorized,
                          name="chain" if vectorized else "chain_scalar")


def force(t):
    t = np.asarray(t, dtype=float)
    hover = (M + M1 + M2) * G
    return np.stack([0.5 * np.sin(1.3 * t), 0.4 * np.cos(0.7 * t),
                     hover + 0.3 * np.sin(2.0 * t)], axis=-1)


def initial_state():
    q1 = np.array([0.3, 0.1, -1.0])
    q1 /= np.linalg.norm(q1)
    q2 = np.array([-0.2, 0.25, -1.0])
    q2 /= np.linalg.norm(q2)
    w1 = np.cross(q1, [0.2, 0.5, 0.0])
    w2 = np.cross(q2, [-0.4, 0.1, 0.3])
    return np.concatenate([[0, 0, 0], [0.3, 0.0, 0.1], q1, w1, q2, w2])


def nominal_run(T=4.0, dt=0.01, p=None):
    """Samples (t, X, U) of a tight DOP853 run under :func:`force`."""
    p = plant() if p is None else p
    sol = solve_ivp(lambda t, x: p.vector_field(t, x, force(t)), (0.0, T),
                    initial_state(), method="DOP853", rtol=1e-12, atol=1e-12,
                    dense_output=True)
    assert sol.success
    ts = np.linspace(0.0, T, round(T / dt) + 1)
    return ts, sol.sol(ts).T, force(ts)


def reference(T=4.0, dt=0.01, p=None):
    """``Reference.from_response`` on the sampled nominal run."""
    p = plant() if p is None else p
    return Reference.from_response(nominal_run(T, dt, p), plant=p)
