"""
Estimating the state on the manifold
====================================

Every controller so far saw the exact state. Here it sees sensors. The
variation-based extended Kalman filter (Kotaru & Sreenath, "Variation Based
Extended Kalman Filter on S²", ECC 2019) estimates the state of any
:class:`~ltvgeo.ManifoldSystem` from the same variation model the LQR uses:

* the estimate ``x̂`` moves **on the manifold** (the project's integrator);
* its error ``s`` (``x = retract(x̂, s)``) has a covariance ``P`` in the
  error coordinates, propagated with the variation model ``A`` linearized
  about the *current estimate* (automatic, by complex step);
* a measurement is compared with its prediction **in its own space**: a
  difference for a position, a rotation vector on S² for a direction;
* the correction is retracted onto the manifold, and ``P`` (and the
  correction) are projected onto the constraint subspace ``N(C(x̂))``: on
  S² the covariance has no component along ``q``.

First the V-EKF paper's own case, a spherical pendulum seen by a position
sensor; then the comparison with the EKF a user would write on the
Euclidean embedding; then the quadrotor with its load flying the paper's
trial 1 on its estimate, with an IMU at 200 Hz and a camera at 50 Hz.
"""

import os
import time

import control
import matplotlib.pyplot as plt
import numpy as np
from scipy.linalg import null_space

import ltvgeo as lg
from ltvgeo.estimation import (
    EmbeddedEKF,
    VariationEKF,
    body_vector,
    chi2_bounds,
    create_sensor_iosystem,
    create_vekf_iosystem,
    direction,
    gyroscope,
    nees,
    point_position,
    replay,
    simulate_output_feedback,
)
from ltvgeo.paper import paper_case

FAST = os.environ.get("LTVGEO_FAST") == "1"  # fewer runs, shorter horizons


def perturbed(space, x, sigma, rng):
    """A state drawn around ``x``: ``retract(x, s)``, ``s ~ N(0, σ²)`` on N(C)."""
    s = sigma * rng.standard_normal(space.nerror)
    C = space.constraint(x)
    if C.shape[0]:
        N = null_space(C)
        s = N @ (N.T @ s)
    return space.project(space.retract(x, s))


# %%
# A spherical pendulum seen by a position sensor
# ----------------------------------------------
# The paper's Section VI-B pendulum tracks its reference with the TV-LQR;
# the controller now acts on the estimate. The sensor measures the position
# of the mass, ``p = l q`` (2 cm noise at 100 Hz), a vector in ℝ³: the
# filter must infer the direction *and* the angular velocity from it.

T1 = 2.0 if FAST else 5.0
case = paper_case("spherical", horizon=T1)
sp = case.plant
ref, lqr = case.design()
x0 = ref.state(0.0)

sensor = point_position(sp, {"q": sp.params["l"]}, noise=0.02, rate=100.0, name="p")
Qc = np.r_[0, 0, 0, 0.05, 0.05, 0.05]  # white acceleration noise (rad/s²/√Hz)
sig0 = np.r_[0.1, 0.1, 0.1, 0.2, 0.2, 0.2]  # initial σ (rad, rad/s)

rng = np.random.default_rng(0)
ekf = VariationEKF(sp, sensor, Qc, x0=perturbed(sp.space, x0, sig0, rng), P0=sig0,
                   dt=0.01)
print(ekf)
resp = simulate_output_feedback(sp, lqr, ekf, x0, dt=0.01, process_noise=Qc, seed=0)
print(resp)

# %%
# The estimate against the truth, with the filter's ±3σ band around the
# estimate. ``P`` is the covariance of ``s = (ξ, δω)``; the direction moves
# by ``δq = ξ × q̂``, so its entries have the covariance
# ``q̂^ P_ξξ q̂^ᵀ``, and ``δω`` shifts ``ω`` directly.

fig, axes = plt.subplots(2, 3, figsize=(11, 5.5), sharex=True)
labels = ["q_x", "q_y", "q_z", "ω_x (rad/s)", "ω_y (rad/s)", "ω_z (rad/s)"]
Hq = lg.hat(resp.estimate[:3].T)  # (N, 3, 3)
Pq = Hq @ resp.covariance[:, :3, :3] @ np.swapaxes(Hq, 1, 2)
sig = np.vstack([np.sqrt(np.diagonal(Pq, axis1=1, axis2=2)).T, resp.sigma[3:]])
for i, ax in enumerate(axes.flat):
    ax.plot(resp.time, resp.states[i], "k", lw=1, label="truth")
    ax.plot(resp.time, resp.estimate[i], "C0", lw=1, label="estimate")
    ax.fill_between(resp.time, resp.estimate[i] - 3 * sig[i],
                    resp.estimate[i] + 3 * sig[i], color="C0", alpha=0.2,
                    label="±3σ")
    ax.set_ylabel(labels[i])
for ax in axes[1]:
    ax.set_xlabel("time (s)")
axes[0, 0].legend(loc="lower left", fontsize=8)
fig.suptitle("Spherical pendulum: V-EKF from the mass position")
fig.tight_layout()

# %%
# Consistency: NEES and NIS over seeded runs
# ------------------------------------------
# A consistent filter's normalized estimation error squared
# ``NEES = eᵀP⁻¹e`` is χ² distributed with as many degrees of freedom as the
# error has — 4 here, the dimension of ``N(C)`` — and its normalized
# innovation squared ``NIS = νᵀS⁻¹ν`` with 3. Averaged over M runs they
# must stay in the two-sided 95 % χ² bounds. (These runs predict with
# ``method="taylor2"``, the second-order step from the linearization's own
# evaluation of the accelerations: the same estimates to ~1e-6 at 10 ms,
# at a third of the cost of RKMK4.)

M = 5 if FAST else 30
runs = []
for seed in range(M):
    r = np.random.default_rng(100 + seed)
    e = VariationEKF(sp, sensor, Qc, x0=perturbed(sp.space, x0, sig0, r), P0=sig0,
                     dt=0.01, method="taylor2")
    runs.append(simulate_output_feedback(sp, lqr, e, x0, dt=0.01, process_noise=Qc,
                                         seed=seed))
avg_nees = np.mean([r.nees for r in runs], axis=0)
tn, _, dof_nis = runs[0].nis("p")
avg_nis = np.mean([r.nis("p")[1] for r in runs], axis=0)

fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
for ax, t, v, dof, what in ((axes[0], resp.time, avg_nees, 4, "NEES"),
                            (axes[1], tn, avg_nis, dof_nis, "NIS")):
    lo, hi = chi2_bounds(dof, M)
    inside = np.mean((v >= lo) & (v <= hi))
    ax.plot(t, v, lw=1, label=f"mean over {M} runs ({inside:.0%} inside)")
    ax.axhline(dof, color="k", lw=0.8, label=f"dof = {dof}")
    ax.axhspan(lo, hi, color="C2", alpha=0.2, label="95 % χ² bounds")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(what)
    ax.legend(fontsize=8, loc="upper right")
    print(f"{what}: mean {v.mean():.2f} (dof {dof}), {inside:.0%} of the times "
          f"inside [{lo:.2f}, {hi:.2f}]")
fig.tight_layout()

# %%
# Against the Euclidean embedding
# -------------------------------
# The filter a user writes without ltvgeo treats ``q`` as three numbers:
# ``ẋ = f(x, u)`` linearized in ℝ⁶, RK4 in ℝ⁶, the innovation ``y − ŷ``, and
# ``q ← q/‖q‖``, ``ω ← ω − (ω·q)q`` after every update
# (:class:`~ltvgeo.estimation.EmbeddedEKF`). Close to the truth both are the
# same first-order filter. From a 45° initial error of the direction (about
# a random axis) the difference shows. Both filters see the same data: the
# truth runs under the LQR on the *true* state (``feedback="truth"``), so
# the measurements do not depend on the filter, and the embedded filter
# replays them (:func:`~ltvgeo.estimation.replay`).

M2 = 4 if FAST else 30
sig45 = np.r_[np.deg2rad(45) * np.ones(3), 0.5 * np.ones(3)]
result = {"variation EKF": [], "embedded EKF": []}
t2 = time.perf_counter()
for seed in range(M2):
    r = np.random.default_rng(200 + seed)
    ax_ = np.cross(x0[:3], r.normal(size=3))
    s0 = np.r_[np.deg2rad(45) * ax_ / np.linalg.norm(ax_), 0.3 * r.normal(size=3)]
    xh0 = sp.space.project(sp.space.retract(x0, s0))
    v = VariationEKF(sp, sensor, Qc, x0=xh0, P0=sig45, dt=0.01, max_nis=np.inf,
                     method="taylor2")
    data = simulate_output_feedback(sp, lqr, v, x0, dt=0.01, process_noise=Qc,
                                    seed=seed, feedback="truth")
    emb = EmbeddedEKF(sp, v.sensors, Qc, x0=xh0, P0=v.P)
    Pt = [emb.tangent_covariance()]
    out = replay(emb, data, callback=lambda t, f, Pt=Pt: Pt.append(
        f.tangent_covariance()))
    X = data.states.T
    for key, Xh, n in (("variation EKF", data.estimate.T, data.nees),
                       ("embedded EKF", out["estimate"], None)):
        ok = len(Xh) == len(X) and np.isfinite(Xh).all()
        e = np.full(len(X), np.nan)
        if ok:
            err = sp.space.error(X, Xh, convention="geodesic")
            e = np.linalg.norm(err[:, :3], axis=1)
            n = nees(sp.space, X, Xh, np.array(Pt)) if n is None else n
        result[key].append((e, n if ok else np.full(len(X), np.nan)))
print(f"{M2} pairs of runs in {time.perf_counter() - t2:.1f} s")

fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
half = len(data.time) // 2
print(f"{'filter':<15} {'below 2° after':>15} {'RMS error (2nd half)':>21} "
      f"{'median NEES':>12} {'failed':>7}")
for c, (key, rs) in zip(("C0", "C3"), result.items()):
    E = np.array([e for e, _ in rs])
    Nn = np.array([n for _, n in rs])
    failed = int(np.sum(~np.isfinite(E[:, -1]) | (E[:, -1] > 0.1)))
    for e in E:
        axes[0].semilogy(data.time, np.maximum(e, 1e-5), c, lw=0.6, alpha=0.5)
    axes[0].plot([], [], c, label=key)
    axes[1].semilogy(data.time, np.nanmedian(Nn, axis=0), c, lw=1, label=key)
    bad = [np.flatnonzero(~(e < np.deg2rad(2))) for e in E]  # (NaN counts)
    settle = np.median([data.time[min(b[-1] + 1, len(e) - 1)] if len(b) else 0.0
                        for b, e in zip(bad, E)])
    print(f"{key:<15} {settle:13.2f} s {np.sqrt(np.nanmean(E[:, half:] ** 2)):18.4f}"
          f" rad {np.nanmedian(Nn[:, half:]):12.2f} {failed:4d}/{M2}")
axes[0].set_ylabel("direction error ∠(q, q̂) (rad)")
axes[1].axhline(4, color="k", lw=0.8, label="dof = 4")
axes[1].set_ylabel("NEES (median over runs)")
for ax in axes:
    ax.set_xlabel("time (s)")
    ax.legend(fontsize=8)
fig.suptitle("From a 45° initial direction error: same data, two filters")
fig.tight_layout()

# %%
# Both filters recover here, and close to the truth they agree (the same
# first-order filter). On the way the embedded one is slower and badly
# overconfident — NEES in the hundreds while the variation-based filter's
# stays within a decade of its 4 degrees of freedom: its covariance lives
# in ℝ⁶ and knows nothing of the sphere (the update moves ``q`` off it, the
# re-normalisation moves it back, ``P`` is left describing directions the
# state cannot take), and far from the truth the linearization in ℝ⁶ and
# ``y − ŷ`` are wrong where it matters. From larger errors it fails: in the
# test suite (3D pendulum, attitude errors of σ = 0.5 rad per axis, the
# same data for both) the embedded filter loses some of 20 runs that the
# variation-based one all recovers, with a several times larger error
# (``tests/test_estimation_slow.py``).
#
# The quadrotor and its load on their estimate
# --------------------------------------------
# The paper's trial 1 (Section VI-C): the quadrotor starts 5.3 m from the
# reference, upside down. Its sensors:
#
# * an IMU at 200 Hz: gyroscope (0.01 rad/s), and the gravity and magnetic
#   field directions in the body frame (0.02 and 0.03 rad; an idealised
#   tilt sensor — an accelerometer on a flying quadrotor measures the
#   thrust, not gravity);
# * at 50 Hz, the quadrotor position (motion capture, 2 cm) and the load
#   direction ``q`` from a downward camera (0.02 rad).
#
# The loop runs at 1 kHz: the estimate is predicted every millisecond with
# the held input, the IMU is folded in every fifth step and the position
# and camera every twentieth. The filter starts 0.05 off in every
# coordinate.

T3 = 2.5 if FAST else 10.0
qcase = paper_case("quadload", horizon=T3)
quad = qcase.plant
qref, qlqr = qcase.design()
xq0 = qcase.initial_states["trial1"]
L = quad.params["L"]
sensors = {
    "gyro": gyroscope(quad, "R", noise=0.01, rate=200.0),
    "g": body_vector(quad, "R", [0, 0, 1], noise=0.02, rate=200.0),
    "mag": body_vector(quad, "R", [np.cos(1.0), 0, -np.sin(1.0)], noise=0.03,
                       rate=200.0),
    "pos": point_position(quad, {"x_L": 1.0, "q": -L}, noise=0.02, rate=50.0),
    "cam": direction(quad, "q", noise=0.02, rate=50.0),
}
qsig = 0.05 * np.ones(18)
qekf = VariationEKF(quad, sensors, 0.05, x0=perturbed(quad.space, xq0, qsig, rng),
                    P0=qsig, dt=0.001, method="taylor2")
t3 = time.perf_counter()
qresp = simulate_output_feedback(quad, qlqr, qekf, xq0, dt=0.001, seed=1,
                                 max_error=1e3)
print(f"output feedback: {time.perf_counter() - t3:.1f} s")
qfull = lg.simulate(quad, qlqr, xq0, dt=0.001)
print(qresp)
for key in ("e_x", "psi_q", "psi_R"):
    print(f"final {key:<6} estimate-based {qresp.final_errors()[key]:9.2e}   "
          f"full state {qfull.final_errors()[key]:9.2e}")

# %%
# The tracking errors of the two loops, and the filter's own error with its
# 3σ bound (the attitude and load direction angles, the position):

fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
for key, name, c in (("e_x", "‖e_x‖ load position (m)", "C0"),
                     ("psi_q", "Ψ_q load direction", "C1"),
                     ("psi_R", "Ψ_R attitude", "C2")):
    axes[0].semilogy(qfull.time, np.maximum(qfull.metric_norm(key), 1e-12), c,
                     lw=1, ls="--")
    axes[0].semilogy(qresp.time, np.maximum(qresp.metric_norm(key), 1e-12), c,
                     lw=1, label=name)
axes[0].plot([], [], "k--", label="full state")
axes[0].plot([], [], "k", label="estimate (sensors)")
axes[0].set_ylabel("tracking error (m; Ψ dimensionless)")
axes[0].legend(fontsize=8, ncol=1)
ee = qresp.estimation_error
sg = qresp.sigma
for sl, name, c in ((slice(0, 3), "load position (m)", "C0"),
                    (slice(6, 9), "load direction ξ (rad)", "C1"),
                    (slice(12, 15), "attitude η (rad)", "C2")):
    axes[1].semilogy(qresp.time, np.linalg.norm(ee[sl], axis=0), c, lw=0.8,
                     label=name)
    axes[1].semilogy(qresp.time, 3 * np.linalg.norm(sg[sl], axis=0), c, lw=0.8,
                     ls=":")
axes[1].plot([], [], "k:", label="3σ (filter)")
axes[1].set_ylabel("estimation error")
axes[1].legend(fontsize=8)
for ax in axes:
    ax.set_xlabel("time (s)")
fig.suptitle("Quadrotor-load, trial 1: TV-LQR on the V-EKF estimate")
fig.tight_layout()

# %%
# The same filter in python-control
# ---------------------------------
# :func:`~ltvgeo.estimation.create_vekf_iosystem` is the counterpart of
# ``control.create_estimator_iosystem``: inputs the measurements and the
# plant input by name, outputs ``xhat[i]``. With the sensors as a static
# system (:func:`~ltvgeo.estimation.create_sensor_iosystem`) and the TV-LQR
# of :func:`~ltvgeo.create_tvlqr_iosystem`, the output-feedback loop is one
# ``control.interconnect`` (continuous time: the Kalman–Bucy form of the
# filter, here on noise-free signals).

est = create_vekf_iosystem(ekf, name="est")
sens = create_sensor_iosystem(ekf)
ctrl, _ = lg.create_tvlqr_iosystem(sp, lqr)
p, c = sp.name, ctrl.name
loop = control.interconnect(
    [sp, sens, est, ctrl],
    connections=[[f"sensors.{s}", f"{p}.{s}"] for s in sp.state_labels]
    + [[f"est.{y}", f"sensors.{y}"] for y in sens.output_labels]
    + [[f"est.{u}", f"{c}.{u}"] for u in sp.input_labels]
    + [[f"{c}.{x}", f"est.xhat[{i}]"] for i, x in enumerate(sp.state_labels)]
    + [[f"{p}.{u}", f"{c}.{u}"] for u in sp.input_labels],
    inplist=[], outlist=[f"{p}.{x}" for x in sp.state_labels]
    + [f"est.xhat[{i}]" for i in range(6)], name="output_feedback")
tio = np.linspace(0.0, 1.0, 51)
io = control.input_output_response(loop, tio, 0, np.r_[x0, est.x0],
                                   solve_ivp_kwargs=dict(rtol=1e-6))
e_io = sp.space.error(io.outputs[:6].T, io.outputs[6:].T, convention="geodesic")
print(f"{loop.name}: {loop.nstates} states; estimation error "
      f"{np.linalg.norm(e_io[0]):.3f} -> {np.linalg.norm(e_io[-1]):.3f} in 1 s")

# %%
# Speed: ``benchmarks/bench_ekf.py`` times one predict + update cycle of the
# quadrotor-load filter (24 states, 18 error coordinates) and the costs it
# is made of on the machine it runs on. On the 2-core development machine
# (CPU time, best of 5 runs of 400 cycles) a cycle with the IMU costs about
# 185 µs with ``method="taylor2"`` and the automatic model (200 µs when the
# position and camera samples arrive too), 290 µs with RKMK4, 375 µs / 480 µs
# with the analytic model: about 93 products of two 18 × 18 matrices measured
# in the same run. A 1 kHz loop fits. The filter's linear algebra, the
# plant's accelerations and the shipped sensors run as compiled kernels
# (numba); the first filter on a machine compiles them, once (about 9 s).

plt.show()
