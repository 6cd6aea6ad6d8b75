"""
Using ltvgeo with python-control
================================

Every ltvgeo system is a python-control system: plants are
:class:`control.NonlinearIOSystem` subclasses (:class:`~ltvgeo.ManifoldSystem`),
so is the linear model (:class:`~ltvgeo.LTVSystem`), and the LQR gain table
turns into an I/O system too. This tutorial wires them together with
:func:`control.input_output_response`, :func:`control.interconnect` and
:func:`control.create_statefbk_iosystem`, on the spherical pendulum.
"""

import os

import control
import matplotlib.pyplot as plt
import numpy as np

import ltvgeo

FAST = os.environ.get("LTVGEO_FAST") == "1"  # shorter horizon for CI builds
T = 4.0 if FAST else 8.0

plant = ltvgeo.SphericalPendulum()


def tension(t):
    c = np.cos(np.pi / 6)
    return 5.0 * np.stack([c * np.cos(1.5 * t), c * np.sin(1.5 * t),
                           np.sin(np.pi / 6) + 0 * t], axis=-1)


ref = plant.reference(tension, (0.0, T))
ltv = ltvgeo.variation_linearize(plant, ref)
print(plant.state_labels, plant.input_labels)
print(ltv.state_labels, ltv.input_labels)

# %%
# The LTV model in ``input_output_response``
# ------------------------------------------
# The error model ``ṡ = A(t) s + B(t) δu`` is simulated like any other
# python-control system. Start it from a small variation ``ε s₀`` (with
# ``C s₀ = 0``) and compare with the nonlinear plant started from
# ``retract(x_d, ε s₀)`` and driven by the reference input: the two agree
# to O(ε²).

eps = 1e-3
x_d0 = ref.state(0.0)
C0 = plant.space.constraint(x_d0)
s0 = np.array([0.3, -0.5, 0.2, 1.0, 0.4, -0.6])
s0 -= np.linalg.pinv(C0) @ (C0 @ s0)
s0 *= eps / np.linalg.norm(s0)

timepts = np.linspace(0.0, 2.0, 201)
lin = control.input_output_response(ltv, timepts, 0.0, s0,
                                    solve_ivp_kwargs=dict(rtol=1e-10, atol=1e-14))
x0 = plant.space.retract(x_d0, s0)
nonlin = control.input_output_response(plant, timepts, ref.input(timepts).T, x0,
                                       solve_ivp_kwargs=dict(rtol=1e-10, atol=1e-14))
s_nl = plant.space.error(nonlin.states.T, ref.state(timepts))
print(f"max |s_linear|: {np.abs(lin.states).max():.2e}   "
      f"max |s_linear - s_nonlinear|: {np.abs(lin.states.T - s_nl).max():.2e}")

# %%
# Responses are indexed by signal name, as everywhere in python-control:

print(lin.states["xi[0]"][:3])

# %%
# The tracking controller as an I/O system: ``create_tvlqr_iosystem``
# --------------------------------------------------------------------
# :func:`~ltvgeo.create_tvlqr_iosystem` mirrors
# :func:`control.create_statefbk_iosystem`: it returns the controller
# ``u = u_d(t) - K(t) e(x, x_d(t))`` — with the *manifold* error ``e``, not
# ``x − x_d`` — and the closed loop, whose inputs are an additive input
# disturbance ``d``.

lqr = ltvgeo.finite_horizon_lqr(ltv, np.diag([50.0, 50, 50, 15, 15, 15]),
                                0.25 * np.eye(3), np.eye(6),
                                rtol=1e-6 if FAST else 1e-9)
ctrl, clsys = ltvgeo.create_tvlqr_iosystem(plant, lqr)
print("controller inputs:", ctrl.input_labels)
print("controller outputs:", ctrl.output_labels)
print("closed-loop inputs:", clsys.input_labels)
print("closed-loop outputs:", clsys.output_labels)

x0 = np.r_[-np.sqrt(0.5), 0.0, -np.sqrt(0.5), 0.0, 1.5, 0.0]
timepts = np.linspace(0.0, T, 401)
resp = control.input_output_response(clsys, timepts, 0.0, x0,
                                     solve_ivp_kwargs=dict(rtol=1e-8, atol=1e-10))
q = resp.outputs[:3].T
psi = 1 - np.einsum("ni,ni->n", q, ref.state(timepts)[:, :3])
print(f"Psi_q from input_output_response: {psi[0]:.3f} -> {psi[-1]:.1e}")

# %%
# The same closed loop with :func:`ltvgeo.simulate`, which integrates on the
# sphere with a fixed step, agrees:

sim = ltvgeo.simulate(plant, lqr, x0, (0.0, T), dt=0.005)
print(f"Psi_q from ltvgeo.simulate:         {sim.metrics['psi_q'][0]:.3f} -> "
      f"{sim.metrics['psi_q'][-1]:.1e}")

# %%
# Connecting by name: ``interconnect``
# ------------------------------------
# The controller's inputs are named like the plant's states and its outputs
# like the plant's inputs, so :func:`control.interconnect` connects them by
# name. Here a wind gust enters as an extra force ``w`` on the mass: rename
# the controller's outputs to ``u_cmd`` and add ``w`` in a summing junction
# whose output ``f`` is the plant's input.

gust = control.summing_junction(inputs=["u_cmd", "w"], output="f", dimension=3,
                                name="gust")
ctrl2 = lqr.controller(name="tvlqr")
ctrl2.set_outputs([f"u_cmd[{i}]" for i in range(3)])
loop = control.interconnect(
    [plant, ctrl2, gust],
    inplist=[f"w[{i}]" for i in range(3)],
    outlist=plant.output_labels,
    name="gusty_loop",
)
w = np.zeros((3, timepts.size))
w[0, (timepts > 1.0) & (timepts < 1.5)] = 2.0  # a 2 N push for half a second
gusty = control.input_output_response(loop, timepts, w, x0,
                                      solve_ivp_kwargs=dict(rtol=1e-8, atol=1e-10))
q = gusty.outputs[:3].T
psi_gust = 1 - np.einsum("ni,ni->n", q, ref.state(timepts)[:, :3])
print(f"worst Psi_q after the gust: {psi_gust[timepts > 1].max():.2e}, "
      f"final: {psi_gust[-1]:.1e}")

fig, ax = plt.subplots(figsize=(7, 3.5), layout="constrained")
ax.semilogy(timepts, psi, label="nominal")
ax.semilogy(timepts, psi_gust, label="2 N gust, 1 s – 1.5 s")
ax.set(xlabel="t [s]", ylabel=r"$\Psi_q$", title="create_tvlqr_iosystem + interconnect")
ax.legend()

# %%
# ``create_statefbk_iosystem`` with a frozen model
# ------------------------------------------------
# For gain design with python-control's own tools, freeze the LTV model at a
# time: :meth:`~ltvgeo.LTVSystem.at` returns a :class:`control.StateSpace`
# with the same signal names. At the hanging equilibrium the model is
# time-invariant. Two of its six modes are the constraint directions
# (``C s``), which no input can move, so :func:`control.lqr` on the full
# model has no stabilizing solution; design on the four coordinates
# ``z = Nᵀ s`` of ``N(C)`` instead and map the gain back, ``K = K_z Nᵀ``.

from scipy.linalg import null_space  # noqa: E402

m = plant.params["m"]
hang = plant.reference(
    lambda t: np.stack([0 * t, 0 * t, m * 9.81 + 0 * t], axis=-1), (0.0, 5.0))
ltv0 = ltvgeo.variation_linearize(plant, hang)
sys0 = ltv0.at(0.0)
N = null_space(ltv0.constraint(0.0))
print("frozen model:", sys0.nstates, "states; N(C) basis", N.shape)
Kz, _, E = control.lqr(N.T @ sys0.A @ N, N.T @ sys0.B, np.eye(4), np.eye(3))
K = Kz @ N.T
print("closed-loop eigenvalues on N(C):", np.round(E, 3))

ctrl_lti, cl_lti = control.create_statefbk_iosystem(sys0, K)
print("python-control's closed loop inputs:", cl_lti.input_labels[:3], "...")
s0 = N @ np.array([0.1, -0.1, 0.05, 0.0])
reg = control.input_output_response(cl_lti, np.linspace(0, 5, 201), 0.0, s0)
print(f"|s| regulated from {np.linalg.norm(s0):.3f} to "
      f"{np.linalg.norm(reg.states[:, -1]):.1e} in 5 s")
plt.show()
