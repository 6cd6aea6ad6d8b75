"""
Limits: variation-based MPC
===========================

Real rotors push only, and only so hard. A finite-horizon LQR clipped after
the fact does not know that; a model-predictive controller on the same
variation model does. :func:`ltvgeo.variation_mpc` solves, at every sample
``t_k = k dt``, a small QP on the exact zero-order-hold discretization of
the LTV error model along the reference, with limits on the *applied*
input ``u = ū + δu`` (here: each of the four rotor thrusts in
``[0, 1.3 × hover]``) and the S² constraint ``C s = 0`` kept exactly. With
no limit active, its first move *is* the discrete-time TV-LQR
(:func:`ltvgeo.discrete_tvlqr`) on the same model.

This page runs the paper's quadrotor-load (Section VI-C) with thrust-limited
rotors: the equivalence check, the paper's trial 1 at half and full size,
a success rate over random initial errors, and the time per control step.
"""

import os
import time
import warnings

import matplotlib.pyplot as plt
import numpy as np

import ltvgeo as lg
from ltvgeo.mpc import MPCFallbackWarning, rotor_thrust_limits, rotor_thrusts
from ltvgeo.paper import paper_case

FAST = os.environ.get("LTVGEO_FAST") == "1"  # shorter horizon for CI builds

T = 4.0 if FAST else 10.0
case = paper_case("quadload", params="printed", horizon=T)
quad, ref = case.plant, case.reference
ltv = lg.variation_linearize(quad, ref)

hover = (quad.params["mQ"] + quad.params["mL"]) * quad.params["g"] / 4
limits = rotor_thrust_limits(1.3 * hover)  # 0 ≤ f_i ≤ 1.3 hover, per rotor
print(f"hover thrust per rotor {hover:.3f} N, limit {1.3 * hover:.3f} N")
f_ref = rotor_thrusts(ref.input(np.linspace(0, T, 201)))
print(f"reference rotor thrusts in [{f_ref.min():.3f}, {f_ref.max():.3f}] N")

# %%
# The controller
# --------------
# 20 samples of 0.02 s (a 0.4 s look-ahead at 50 Hz), the paper's weights.
# The rotor limits act on ``(f, M)`` through the rotor map of
# :mod:`ltvgeo.mpc.rotors` (arm length 0.17 m, drag-torque coefficient
# 0.016 m: assumptions, the paper gives none). Construction tabulates the
# discretized model and the QP matrices of every sample once.

dt, N = 0.02, 20
t0 = time.perf_counter()
mpc = lg.variation_mpc(quad, ref, case.Q, case.R, N, dt, Qf=case.Qf,
                       input_bounds=limits, ltv=ltv)
print(mpc)
print(f"set-up {time.perf_counter() - t0:.2f} s:",
      {k: round(v, 3) for k, v in mpc.setup_time.items()})

# %%
# Equivalence with the discrete TV-LQR
# ------------------------------------
# Near the reference no limit is active, and the first move equals the
# discrete TV-LQR's ``ū_k − K_k s`` (the MPC's terminal weight is that LQR's
# cost-to-go, so Bellman's principle makes them one law). The predictions
# satisfy ``C s = 0`` to round-off: the QP is posed on a basis of N(C).

tight = lg.variation_mpc(quad, ref, case.Q, case.R, N, dt, Qf=case.Qf, ltv=ltv,
                         solver_options=dict(eps_abs=1e-10, eps_rel=1e-10,
                                             max_iter=100000))
rng = np.random.default_rng(1)
space = quad.space
for k in (0, 60, len(tight.timepts) - 5):
    tk = tight.timepts[k]
    x = space.project(space.retract(ref.state(tk), 0.1 * rng.normal(size=18)))
    plan = tight.solve(tk, x)
    C = ltv.constraint(np.minimum(plan.t, T))
    print(f"t = {tk:5.2f}: |u_MPC − u_dLQR| = "
          f"{np.abs(plan.u_applied - tight.dlqr(tk, x)).max():.1e}, "
          f"max |C s| on the predictions = "
          f"{np.abs(np.einsum('nij,nj->ni', C, plan.s)).max():.1e}")

# %%
# Trial 1 with thrust-limited rotors
# ----------------------------------
# The paper's trial 1 starts 5.2 m from the reference, upside down
# (``R₀ = diag(1, −1, −1)``). We run it at half its size (the state halfway
# along the geodesics from the reference to it) and in full, against the
# discrete TV-LQR clipped onto the limits — the same model at the same
# 50 Hz rate — and (full build only) the continuous TV-LQR clipped, applied
# at every integrator stage, an idealised controller no 50 Hz loop can be.
# ``simulate`` runs a sampled controller with ``sample_time``: it is called
# at the sample instants only and its output held (zero-order hold).

dlqr = mpc.dlqr


def clipped_dlqr(t, x):
    return limits.clip(dlqr(t, x))


# "recovered": ran to the end with Ψ_R, Ψ_q ≤ 1e-2 and ‖e_x‖ ≤ 0.5 m, and the
# error smaller than at the start (the runs that recover end near 1e-4 m at
# T = 10 s, the others hundreds of metres away: the verdict does not hinge
# on the thresholds, and it holds for the short CI horizon too)
RECOVERED = {"psi_R": 1e-2, "psi_q": 1e-2, "e_x": 0.5}


def recovered(resp):
    out = np.atleast_1d(resp.outcome(RECOVERED))
    return out == "converged"


def run(ctrl, x0, **kw):
    kw = dict(sample_time=dt, dt=0.005) | kw
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MPCFallbackWarning)
        return lg.simulate(quad, ctrl, x0, reference=ref, max_error=1e3, **kw)


controllers = {"MPC": mpc, "clipped discrete TV-LQR": clipped_dlqr}
if not FAST:
    # the continuous TV-LQR on the same weights (u = u_d - K s)
    lqr = lg.finite_horizon_lqr(ltv, case.Q, case.R, case.Qf)
    fast_ref = ref.resample(quad, dt=0.01)  # spline copy: cheap per call

    def clipped_lqr(t, x):
        s = space.error(x, fast_ref.state(t))
        return limits.clip(fast_ref.input(t) - lqr.K(t) @ s)

    controllers["clipped continuous TV-LQR"] = clipped_lqr

x_trial = case.initial_states["trial1"]
xd0 = ref.state(0.0)
runs = {}
for alpha in (0.5, 1.0):
    x0 = space.interpolate(xd0, x_trial, alpha)
    for name, ctrl in controllers.items():
        if name == "MPC":
            mpc.reset()
        kw = {"sample_time": None, "dt": 0.002} if "continuous" in name else {}
        r = run(ctrl, x0, **kw)
        runs[alpha, name] = r
        demanded = rotor_thrusts(r.inputs.T)
        verdict = "recovered" if recovered(r)[0] else "lost"
        print(f"α = {alpha}: {name:<26} {verdict:>9}: final ‖e_x‖ = "
              f"{r.metric_norm('e_x')[-1]:.2e} m, Ψ_R = "
              f"{r.metric_norm('psi_R')[-1]:.1e}; rotor thrusts in "
              f"[{demanded.min():.3f}, {demanded.max():.3f}] N, max violation "
              f"{limits.violation(r.inputs.T).max():.1e} N")

# %%
# The rotor thrusts against their limits, and the errors (α = 0.5). The MPC
# rides the upper limit for about a second (one rotor briefly at zero),
# then leaves it and converges; the clipped LQR keeps the rotors at the
# upper limit most of the time — its demand, computed as if there were no
# limit, is never met — and the load drifts away.

fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
for col, name in enumerate(["MPC", "clipped discrete TV-LQR"]):
    r = runs[0.5, name]
    f = rotor_thrusts(r.inputs.T)
    ax = axes[0, col]
    for i in range(4):
        ax.step(r.time, f[:, i], where="post", lw=1, label=f"$f_{i + 1}$")
    ax.axhline(1.3 * hover, color="k", ls="--", lw=1, label="limits")
    ax.axhline(0.0, color="k", ls="--", lw=1)
    ax.set_title(name)
    ax.set_ylabel("rotor thrust [N]")
    ax = axes[1, col]
    ax.semilogy(r.time, r.metric_norm("e_x"), label="‖e_x‖ [m]")
    ax.semilogy(r.time, r.metric_norm("psi_q"), label="Ψ_q")
    ax.semilogy(r.time, r.metric_norm("psi_R"), label="Ψ_R")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("tracking error")
axes[0, 0].legend(ncol=5, fontsize=8, loc="lower right")
axes[1, 0].legend(fontsize=8)
for ax in axes[1]:
    ax.set_xlim(0, T)
fig.tight_layout()

# %%
# Random initial errors
# ---------------------
# A success rate: the load 3.75 m off in a random direction, the cable
# 0.6 rad and the attitude 1.8 rad (103°) off about random axes, at rest
# relative to the reference. (With 2.5 m, 0.4 rad and 1.2 rad every
# controller recovers every trial.)

trials = 4 if FAST else 20
X0 = []
q0 = xd0[6:9]
for _ in range(trials):
    s = np.zeros(18)
    d = rng.normal(size=(3, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    xi = d[1] - (d[1] @ q0) * q0
    s[0:3], s[6:9], s[12:15] = 3.75 * d[0], 0.6 * xi / np.linalg.norm(xi), 1.8 * d[2]
    X0.append(space.project(space.retract(xd0, s)))
X0 = np.array(X0)

success = {"MPC": 0}
for x0 in X0:
    mpc.reset()
    success["MPC"] += int(recovered(run(mpc, x0))[0])
# the (clipped) discrete TV-LQR law is batched: one simulate call for all
success["clipped discrete TV-LQR"] = int(
    recovered(run(clipped_dlqr, X0, vectorized=True)).sum())
success["discrete TV-LQR, no limits"] = int(
    recovered(run(dlqr, X0, vectorized=True)).sum())
for name, n_ok in success.items():
    print(f"{name:<28}: {n_ok}/{trials} recovered")

# %%
# Time per control step
# ---------------------
# From the controller's records (``mpc.history()``) of the last run: the
# error map and the step's QP data, the solver's value update (a numeric
# refactorization: the QP is set up once) and its iterations. The benchmark
# ``benchmarks/bench_mpc.py`` measures this with a wall and CPU clock and
# against PIQP and the sparse formulation.

h = mpc.history()
total = h["build_time"] + h["update_time"] + h["solve_time"]
print(f"{len(total)} steps: median {1e3 * np.median(total):.2f} ms "
      f"(data {1e3 * np.median(h['build_time']):.2f}, update "
      f"{1e3 * np.median(h['update_time']):.2f}, iterations "
      f"{1e3 * np.median(h['solve_time']):.2f}), 99th percentile "
      f"{1e3 * np.percentile(total, 99):.2f} ms; statuses "
      f"{sorted(set(h['status']))}, fallbacks {int(np.sum(h['fallback'] != ''))}")
