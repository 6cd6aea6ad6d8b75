"""
Quadrotor with a suspended load: your own waypoints
===================================================

Track a load trajectory *you* choose. A quadrotor (``R ∈ SO(3)``, thrust
``f`` and moment ``M``) carries a load on a cable of length ``L``
(direction ``q ∈ S²``); the state is 24 numbers, the variation 18, with two
constraint rows from the cable (paper Sections IV-C and VI-C).

The recipe: timed waypoints for the load → a smooth spline
(:func:`ltvgeo.waypoint_trajectory`) → a reference from the flat outputs
(load position and yaw) → linearize, check, LQR, simulate.
"""

import os

import matplotlib.pyplot as plt
import numpy as np

import ltvgeo
from ltvgeo.plotting import plot_path_3d

FAST = os.environ.get("LTVGEO_FAST") == "1"  # shorter horizon for CI builds

# m_Q = 0.5, m_L = 0.087, L = 1, J = diag(2.32e-3, 2.32e-3, 4e-3)
quad = ltvgeo.QuadrotorLoad()
print(quad)
print(quad.space)

# %%
# Waypoints and a smooth load path
# --------------------------------
# Say the load must visit four points in 8 seconds, starting and ending at
# rest. :func:`~ltvgeo.waypoint_trajectory` passes an interpolating spline
# through them. The flat map needs the load position up to its 6th
# derivative (degree 9, the default, keeps the moment ``M(t)`` smooth), and
# the controllability rank test below differentiates the linear model a few
# more times, so we take degree 13: its derivatives are continuous up to
# order 12. Yaw is held at 0 (a number means a constant yaw).

times = [0.0, 2.5, 5.0, 8.0]
waypoints = [[0.0, 0.0, 1.0],
             [1.5, 0.5, 1.5],
             [2.0, 2.0, 1.2],
             [0.5, 2.5, 1.0]]
load_path = ltvgeo.waypoint_trajectory(times, waypoints, degree=13)
ref = quad.reference(load_path, 0.0, (times[0], times[-1]))

t = np.linspace(times[0], times[-1], 401)
x_d, u_d = ref.state(t), ref.input(t)
print("reference residual:", ref.residual(quad, t).max())
print(f"thrust f_d in [{u_d[:, 0].min():.2f}, {u_d[:, 0].max():.2f}] N "
      f"(hover: {(quad.params['mQ'] + quad.params['mL']) * 9.81:.2f} N)")
print("load passes the waypoints:",
      np.abs(ref.state(np.array(times))[:, :3] - waypoints).max() < 1e-9)

# %%
# A path that asks the load to fall faster than gravity would make the
# cable slack (``ẍ_L + g e₃ = 0``); the flat map then raises
# :class:`ltvgeo.FlatSingularityError` naming the time instead of
# returning a bad reference.
#
# Linear model and its checks
# ---------------------------

ltv = ltvgeo.variation_linearize(quad, ref)
print(ltv)
ctrb = ltvgeo.constrained_controllability(ltv, times[1])
print(f"controllable on N(C) at t = {times[1]}: {ctrb.controllable} "
      f"(rank {ctrb.rank} of {ctrb.dim})")
print(ltvgeo.verify_linearization(quad, ref, horizon=0.5))

# %%
# LQR with the paper's weights
# ----------------------------
# ``Q = diag(0.5 I₆, I₃, 0.75 I₉)``, ``R = 0.2 I₄``, ``Qf = 0.01 I₁₈``
# (blocks in the order of ``s``: δx_L, δv_L | ξ, δω (first half) | …, as
# listed in ``ltv.state_labels``).

Q = np.diag(np.r_[0.5 * np.ones(6), np.ones(3), 0.75 * np.ones(9)])
lqr = ltvgeo.finite_horizon_lqr(ltv, Q, 0.2 * np.eye(4), 0.01 * np.eye(18),
                                rtol=1e-6 if FAST else 1e-9)
print(lqr)

# %%
# Start away from the reference
# -----------------------------
# Displace the load by 0.4 m, tilt the cable and the quadrotor by 20°:
# :meth:`~ltvgeo.ProductSpace.retract` builds a valid state from a
# variation. ``N(C)`` has to be respected, so project ``s`` onto it first.

x_d0 = ref.state(times[0])
C0 = quad.space.constraint(x_d0)
s0 = np.zeros(18)
s0[0:3] = [0.4, -0.3, 0.2]                     # δx_L
s0[6:9] = np.deg2rad(20) * np.array([1, 0, 0])  # ξ: cable tilt
s0[12:15] = np.deg2rad(20) * np.array([0, 1, 0])  # η: attitude error
s0 -= np.linalg.pinv(C0) @ (C0 @ s0)            # enforce C s = 0
x0 = quad.space.retract(x_d0, s0)

resp = ltvgeo.simulate(quad, lqr, x0, dt=0.002)
e_x = np.linalg.norm(resp.metrics["e_x"], axis=0)
print(f"load position error: {e_x[0]:.3f} m at t = 0, {e_x[-1]:.1e} m at "
      f"t = {resp.time[-1]:g} s; diverged: {resp.diverged}")

# %%
# The load path against the waypoint spline, and the tracking errors:

# sphinx_gallery_multi_image = "single"
fig = plt.figure(figsize=(6, 5), layout="constrained")
plot_path_3d([resp], fig=fig)
ax = fig.axes[0]
ax.scatter(*np.asarray(waypoints).T, color="k", marker="s", label="waypoints")
ax.legend()
resp.plot(fig=plt.figure(figsize=(10, 7), layout="constrained"))
plt.show()
