"""
Bring your own system: a pendulum on a free-flying cart
=======================================================

Nothing in ltvgeo is specific to the paper's three robots. To use it on a
new mechanism, write down

1. its configuration space as a product of ℝⁿ, S² and SO(3) components
   (:class:`~ltvgeo.ProductSpace`), and
2. its accelerations ``v̇, ω̇, Ω̇`` as a numpy function of ``(t, x, u)``
   (:class:`~ltvgeo.ManifoldSystem`),

and ltvgeo linearizes it *automatically* along any reference — no
hand-derived Jacobians. This tutorial uses the plant defined in
``examples/byo_cart_pendulum.py`` (shown at the end): a cart of mass M at
``x ∈ ℝ³`` pushed by a force ``F``, with a bob of mass m on a rod of length
l, direction ``q ∈ S²``.
"""

import os

import matplotlib.pyplot as plt
import numpy as np
from byo_cart_pendulum import accelerations, plant, ref, space

import ltvgeo

FAST = os.environ.get("LTVGEO_FAST") == "1"  # shorter horizon for CI builds

print(space)
print(plant)

# %%
# The accelerations
# -----------------
# The one rule for automatic linearization: the accelerations must be an
# *analytic* numpy expression — sums, products, ``@``, ``np.cross``,
# division and ``np.sqrt`` of a sum of squares, but not ``abs`` or
# ``np.linalg.norm`` — because ltvgeo differentiates them exactly by
# evaluating them at complex arguments (the complex-step method). Here is
# the cart-pendulum's, in closed form by Sherman–Morrison:

import inspect  # noqa: E402

print(inspect.getsource(accelerations))

# %%
# The reference
# -------------
# ``byo_cart_pendulum.py`` builds the reference from the flat output (the
# bob position, circling and climbing) with
# :meth:`~ltvgeo.Reference.from_flat_outputs` and a small flat map written
# in ltvgeo's Taylor arithmetic. Any feasible reference works, e.g. one
# sampled from a simulation with :meth:`~ltvgeo.Reference.from_response`.

T = 5.0 if FAST else 10.0
t = np.linspace(0.0, T, 201)
print("relative residual of the dynamics:",
      ref.residual(plant, t, relative=True).max())

# %%
# Automatic linearization, checked
# --------------------------------
# ``variation_linearize`` picks ``method="auto"`` (complex step) since the
# plant has no analytic model. ``verify_linearization`` then simulates the
# nonlinear plant from perturbed states ``retract(x_d, ε s₀)`` and the
# linear model from ``ε s₀``: the mismatch must fall like ε².

ltv = ltvgeo.variation_linearize(plant, ref)
print(ltv)
report = ltvgeo.verify_linearization(plant, ref, horizon=1.0)
print(report)
assert report.ok  # the tutorial fails the docs build if this breaks

ctrb = ltvgeo.constrained_controllability(ltv, 1.0)
print(ctrb)

# %%
# Control it
# ----------
# The rest of the pipeline is the same as for the paper's systems.

lqr = ltvgeo.finite_horizon_lqr(ltv, np.eye(12), 0.1 * np.eye(3), np.eye(12),
                                rtol=1e-6 if FAST else 1e-9)
x_d0 = ref.state(0.0)
s0 = np.zeros(12)
s0[:3] = [0.3, -0.2, 0.1]       # cart displaced
s0[6:9] = [0.0, 0.4, 0.0]       # rod tilted by ~23°
C0 = space.constraint(x_d0)
s0 -= np.linalg.pinv(C0) @ (C0 @ s0)
x0 = space.retract(x_d0, s0)
resp = ltvgeo.simulate(plant, lqr, x0, (0.0, T), dt=0.005)
print(f"diverged: {resp.diverged}; final errors:", resp.final_errors())

resp.plot(fig=plt.figure(figsize=(10, 5), layout="constrained"))
plt.show()

# %%
# The plant file
# --------------
# ``examples/byo_cart_pendulum.py`` in full:
#
# .. literalinclude:: ../../examples/byo_cart_pendulum.py
#    :language: python
