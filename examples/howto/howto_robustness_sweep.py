"""
Run a robustness sweep
======================

How does a controller designed for the nominal model cope with a wrong
one? The paper's Section VI-D changes the load mass of the quadrotor by
+50 % and −10 %. Design once on the nominal plant, then simulate
*perturbed* plants — several initial conditions at once, as one
vectorized batch — and compare the errors.
"""

import os

import matplotlib.pyplot as plt
import numpy as np

import ltvgeo
from ltvgeo.plotting import plot_overlay

FAST = os.environ.get("LTVGEO_FAST") == "1"  # shorter horizon for CI builds
T = 4.0 if FAST else 10.0

nominal = ltvgeo.QuadrotorLoad()
ref = nominal.reference(lambda t: np.stack([np.cos(t), np.sin(t), 0.5 * t], -1),
                        lambda t: 0.5 * t, (0.0, T))
ltv = ltvgeo.variation_linearize(nominal, ref)
Q = np.diag(np.r_[0.5 * np.ones(6), np.ones(3), 0.75 * np.ones(9)])
lqr = ltvgeo.finite_horizon_lqr(ltv, Q, 0.2 * np.eye(4), 0.01 * np.eye(18),
                                rtol=1e-6 if FAST else 1e-9)

# %%
# A batch of initial conditions
# -----------------------------
# ``simulate`` accepts ``x0`` of shape (B, nstates) and integrates all B
# runs together. Here: three random variations of the reference's initial
# state, each projected onto ``N(C)`` so that it is a valid variation.

rng = np.random.default_rng(0)
x_d0 = ref.state(0.0)
C0 = nominal.space.constraint(x_d0)
P = np.eye(18) - np.linalg.pinv(C0) @ C0
s0 = 0.1 * rng.standard_normal((3, 18)) @ P.T
x0 = nominal.space.retract(x_d0, s0)

# %%
# The sweep
# ---------
# A perturbed plant is just another instance (any parameter can change).

responses, labels = [], []
for factor in (1.0, 1.5, 0.9):
    plant = ltvgeo.QuadrotorLoad(mL=factor * nominal.params["mL"])
    resp = ltvgeo.simulate(plant, lqr, x0, dt=0.002)
    e_x = np.linalg.norm(resp.metrics["e_x"], axis=0)  # (B, N)
    late = resp.time >= T / 2
    print(f"m_L x {factor}: diverged {np.any(resp.diverged)}, worst |e_x| over "
          f"the second half {np.nanmax(e_x[:, late]):.3f} m, "
          f"{np.nanmax(e_x[:, -1]):.3f} m at t = {T:g} s")
    responses.append(resp)
    labels.append(f"m_L × {factor}")

# %%
# Bounded errors in all cases (the paper's Fig. 7). The nominal plant
# converges; with the wrong load mass the feedforward ``u_d`` is wrong, and a
# steady offset remains (with the full 10 s horizon: about 0.43 m for +50 %
# and 0.09 m for −10 %) — an LQR without integral action trades it against
# the input weight.

fig = plt.figure(figsize=(10, 6), layout="constrained")
plot_overlay(responses, ["e_x", "psi_q", "psi_R"], labels=labels, logy=True, fig=fig)
plt.show()
