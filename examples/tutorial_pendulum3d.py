"""
3D pendulum: recovering from the largest attitude error
=======================================================

The whole ltvgeo pipeline on the paper's first example (Section VI-A): a
rigid body on a frictionless pivot, configuration ``R ∈ SO(3)``, body
angular velocity ``Ω``, three body moments as inputs.

reference → :func:`~ltvgeo.variation_linearize` →
:func:`~ltvgeo.constrained_controllability` →
:func:`~ltvgeo.finite_horizon_lqr` → :func:`~ltvgeo.simulate`.
"""

import os

import matplotlib.pyplot as plt
import numpy as np

import ltvgeo

FAST = os.environ.get("LTVGEO_FAST") == "1"  # shorter horizon for CI builds

# %%
# The plant
# ---------
# :class:`~ltvgeo.Pendulum3D` has the paper's parameters by default:
# ``J = diag(0.1006, 0.1006, 0.0127)``, ``m = 0.2827``, centre of mass at
# ``ρ = 0.5 e₃`` above the pivot (e₃ points up), ``g = 9.81``.

plant = ltvgeo.Pendulum3D()
print(plant)
print(plant.space)

# %%
# A reference from the flat output
# --------------------------------
# The attitude ``R_d(t)`` is a flat output: ``Ω_d`` and the moment ``u_d``
# follow from its derivatives, which ltvgeo computes itself from the plain
# numpy function below. The paper's reference spins the *inverted* body
# about its vertical axis at ω₀ = 1.5 rad/s.

omega0 = 1.5
T = 8.0 if FAST else 15.0


def attitude(t):
    c, s = np.cos(omega0 * t), np.sin(omega0 * t)
    z, o = 0 * t, 1 + 0 * t  # constants written so that t may be an array
    return np.stack([np.stack([c, s, z], -1),
                     np.stack([-s, c, z], -1),
                     np.stack([z, z, o], -1)], -2)


ref = plant.reference(attitude, (0.0, T))
t = np.linspace(0.0, T, 201)
print("max residual of the dynamics:", ref.residual(plant, t).max())
print("max |u_d|:", np.abs(ref.input(t)).max())

# %%
# The residual is at round-off: the reference is dynamically feasible. The
# feedforward ``u_d`` vanishes — a spinning inverted body about its axis of
# symmetry is a (relative) equilibrium — so whatever brings the body back
# below is feedback (errata item 9).
#
# Linearize along the reference
# -----------------------------
# :func:`~ltvgeo.variation_linearize` gives the error model
# ``ṡ = A(t) s + B(t) δu`` in the variation ``s = (η, δΩ)`` with
# ``R = R_d exp(η̂)``. It is an :class:`~ltvgeo.LTVSystem`, a python-control
# system. :func:`~ltvgeo.verify_linearization` checks it against the
# nonlinear error dynamics: the mismatch must shrink like ε².

ltv = ltvgeo.variation_linearize(plant, ref)
print(ltv)
report = ltvgeo.verify_linearization(plant, ref, horizon=1.0)
print(report)

# %%
# Controllability
# ---------------
# The 3D pendulum has no constraint rows, so the constrained test reduces to
# the LTV rank test of the Silverman–Meadows matrix ``[M₀ M₁ …]``.

ctrb = ltvgeo.constrained_controllability(ltv, 0.0)
print(f"rank {ctrb.rank} of {ctrb.dim}, controllable: {ctrb.controllable}")

# %%
# Finite-horizon LQR
# ------------------
# The paper's weights: ``Q = diag(2, 2, 2, 5, 5, 5)``, ``R = 0.5 I``,
# ``Qf = 2.5 I``. The gain table ``K(t)`` is computed once, offline.

lqr = ltvgeo.finite_horizon_lqr(ltv, np.diag([2.0, 2, 2, 5, 5, 5]),
                                0.5 * np.eye(3), 2.5 * np.eye(6),
                                rtol=1e-6 if FAST else 1e-9)
print(lqr)

# %%
# Closed loop from Ψ_R = 2
# ------------------------
# The paper starts at ``R₀ = diag(1, −1, −1)`` — upside down relative to
# ``R_d(0) = I``, the largest possible attitude error — with
# ``Ω₀ = (−1.5, 0.8, 1.0)``. :func:`~ltvgeo.simulate` integrates on SO(3)
# (the state stays a rotation to round-off) and records the paper's error
# functions. The step must resolve the fastest closed-loop mode: the gains
# reach ``‖K‖ ≈ 400`` here, and a step of 0.02 s makes the explicit
# integrator unstable (``resp.diverged`` would say so, with the time and
# cause); 0.005 s is safe.

x0 = np.r_[np.diag([1.0, -1.0, -1.0]).ravel(), -1.5, 0.8, 1.0]
resp = ltvgeo.simulate(plant, lqr, x0, dt=0.005)
psi = resp.metrics["psi_R"]
print(f"Psi_R: {psi[0]:.3f} at t = 0, {psi[-1]:.2e} at t = {resp.time[-1]:g} s")
print("diverged:", resp.diverged)
R = resp.states[:9].T.reshape(-1, 3, 3)
print("max |RᵀR − I| along the run:",
      np.abs(np.swapaxes(R, 1, 2) @ R - np.eye(3)).max())

# %%
# The tracking errors (the paper's Fig. 3). ltvgeo's plotting functions draw
# into the figure they are given (without one they make a pyplot-free
# :class:`~matplotlib.figure.Figure`, safe on headless machines):

resp.plot(fig=plt.figure(figsize=(10, 4), layout="constrained"))
plt.show()
