"""
Check the controllability of my reference
=========================================

Before designing a controller, check that the linear model along *your*
reference is controllable — for a model with S² components, in the
state-constrained sense of the paper's Definition 1: the constraint
subspace ``N(C(t))`` is invariant under the dynamics and the controllable
subspace covers it.
"""

import numpy as np

import ltvgeo
from ltvgeo.testing import assert_state_constrained_controllable

quad = ltvgeo.QuadrotorLoad()
ref = quad.reference(lambda t: np.stack([np.cos(t), np.sin(t), 0.5 * t], -1),
                     lambda t: 0.5 * t, (0.0, 4.0))
ltv = ltvgeo.variation_linearize(quad, ref)

# %%
# One time
# --------
# :func:`~ltvgeo.constrained_controllability` returns a printable result;
# its fields are ``.controllable``, ``.rank`` (of the controllable part on
# ``N(C)``), ``.dim`` (``dim N(C)``), ``.invariance_residual``, ``.N`` and
# ``.N_perp``.

res = ltvgeo.constrained_controllability(ltv, 1.0)
print(res)
print(res.controllable, res.rank, res.dim)

# %%
# Along the whole reference
# -------------------------
# A rank at one time proves controllability on any interval containing it,
# but a *robust* design wants it everywhere, with a margin. Scan a grid and
# look at the smallest singular value of the scaled test matrix:

times = np.linspace(0.0, 4.0, 9)
results = [ltvgeo.constrained_controllability(ltv, t) for t in times]
for t, r in zip(times, results):
    print(f"t = {t:4.1f}: controllable {r.controllable}, rank {r.rank}/{r.dim}, "
          f"smallest singular value {r.singular_values[r.dim - 1]:.2e}")

# %%
# In a test suite, the same check is one line; on failure it reports the
# time, the rank, the singular values and the invariance residuals:

assert_state_constrained_controllable(ltv, times)

# %%
# The Gramian over an interval
# ----------------------------
# :func:`~ltvgeo.ctrb_gramian` integrates ``W(t0, t1)``; restricted to
# ``N(C)`` its smallest eigenvalue measures how much input energy the
# hardest direction needs over that interval.

W = ltvgeo.ctrb_gramian(ltv, 0.0, 1.0, restrict=True)
print("eigenvalues of the Gramian on N(C):", np.linalg.eigvalsh(W)[:3], "...")

# %%
# What a failure looks like
# -------------------------
# A spherical pendulum pushed only *vertically* cannot be swung sideways
# while it hangs straight down (``B(t) = 0`` in the swing directions). Built
# as a user plant (see :doc:`../tutorial_byo_system`):

e3 = np.array([0.0, 0.0, 1.0])


def accelerations(t, x, u, params):
    q = x[:3]
    return -np.cross(q, (9.81 + u[0]) * e3)  # ω̇ ⊥ q: unit mass and length


pushed = ltvgeo.ManifoldSystem(ltvgeo.ProductSpace([ltvgeo.S2("q")]),
                               accelerations, inputs=["f_z"], name="pushed")
x_hang = np.r_[-e3, 0.0, 0.0, 0.0]
hanging = ltvgeo.Reference(lambda t: np.broadcast_to(x_hang, np.shape(t) + (6,)),
                           lambda t: np.zeros(np.shape(t) + (1,)), (0.0, 1.0))
res = ltvgeo.constrained_controllability(ltvgeo.variation_linearize(pushed, hanging),
                                         0.5)
print(res)
try:
    assert_state_constrained_controllable(
        ltvgeo.variation_linearize(pushed, hanging), [0.5])
except AssertionError as err:
    print("AssertionError:", str(err).splitlines()[0])
