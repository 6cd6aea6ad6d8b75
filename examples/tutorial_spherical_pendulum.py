"""
Spherical pendulum: a constrained LTV model on S²
=================================================

The paper's second example (Section VI-B): a point mass on a massless cable
of length ``l`` hanging from a fixed pivot, pushed by a force ``f``. The
cable direction ``q`` lives on the sphere S², so the variation
``s = (ξ, δω)`` has six coordinates for four degrees of freedom, and the
linear model carries the state constraint ``C(t) s = 0``.
"""

import os

import matplotlib.pyplot as plt
import numpy as np

import ltvgeo
from ltvgeo.plotting import plot_sphere

FAST = os.environ.get("LTVGEO_FAST") == "1"  # shorter horizon for CI builds

plant = ltvgeo.SphericalPendulum()  # m = 1, l = 1, g = 9.81
print(plant)

# %%
# Reference from the cable tension
# --------------------------------
# The flat output is the force ``T_d`` the cable exerts on the mass (it
# points from the mass to the pivot): ``q_d = −T_d/‖T_d‖`` and the input
# follows from ``q̈_d``. The paper's tension swings the mass around a cone
# 60° below the horizontal pivot plane... (its ``sin(π/6)`` vertical part
# makes ``q_d`` point down and outwards).

T = 6.0 if FAST else 10.0


def tension(t):
    c = np.cos(np.pi / 6)
    return 5.0 * np.stack([c * np.cos(1.5 * t), c * np.sin(1.5 * t),
                           np.sin(np.pi / 6) + 0 * t], axis=-1)


ref = plant.reference(tension, (0.0, T))
t = np.linspace(0.0, T, 201)
x_d = ref.state(t)
print("residual:", ref.residual(plant, t).max())
print("|q_d| - 1:", np.abs(np.linalg.norm(x_d[:, :3], axis=1) - 1).max())
print("max |ω_d · q_d|:", np.abs(np.einsum("ni,ni->n", x_d[:, :3], x_d[:, 3:])).max())

# %%
# The constrained model
# ---------------------
# ``C(t)`` has two rows (paper eq. (3)): ``q_dᵀ ξ = 0`` and
# ``q_dᵀ δω − ω_dᵀ q̂_d ξ = 0``. The input never leaves the constraint
# subspace (``C B = 0``) and neither does the free motion
# (``(C A + Ċ) N = 0``): the subspace ``N(C)`` is invariant.

ltv = ltvgeo.variation_linearize(plant, ref)
C, B = ltv.constraint(t), ltv.B(t)
print(ltv)
print("C(t) shape:", C.shape[1:], "  max |C B|:", np.abs(C @ B).max())

ctrb = ltvgeo.constrained_controllability(ltv, 0.0)
print(ctrb)

# %%
# The model agrees with the nonlinear dynamics to second order:

print(ltvgeo.verify_linearization(plant, ref, horizon=1.0))

# %%
# LQR and a large initial error
# -----------------------------
# The paper's weights ``Q = diag(50, 50, 50, 15, 15, 15)``, ``R = 0.25 I``,
# ``Qf = I`` and its initial state ``q₀ = (−√2/2, 0, −√2/2)``,
# ``ω₀ = (0, 1.5, 0)``: 15° from ``q_d(0) = (−cos 30°, 0, −sin 30°)``, with
# a large angular-velocity error (``ω_d(0) ≈ (−0.65, 0, 1.13)``).

lqr = ltvgeo.finite_horizon_lqr(ltv, np.diag([50.0, 50, 50, 15, 15, 15]),
                                0.25 * np.eye(3), np.eye(6),
                                rtol=1e-6 if FAST else 1e-9)
x0 = np.r_[-np.sqrt(0.5), 0.0, -np.sqrt(0.5), 0.0, 1.5, 0.0]
resp = ltvgeo.simulate(plant, lqr, x0, dt=0.005)
psi = resp.metrics["psi_q"]
print(f"Psi_q: {psi[0]:.3f} at t = 0, {psi[-1]:.2e} at t = {resp.time[-1]:g} s")
print("velocity error |e_omega| at t = 0:",
      np.linalg.norm(resp.metrics["e_omega"][:, 0]))
q = resp.states[:3].T
print("max | |q| - 1 | along the run:", np.abs(np.linalg.norm(q, axis=1) - 1).max())

# %%
# Tracking errors and the path on the sphere (the paper's Fig. 4):

# sphinx_gallery_multi_image = "single"
resp.plot(fig=plt.figure(figsize=(10, 4), layout="constrained"))
plot_sphere(resp, fig=plt.figure(figsize=(5, 5), layout="constrained"))
plt.show()
