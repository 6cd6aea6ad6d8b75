"""The variation-based EKF: consistency, geometry over long runs, convergence,
the Euclidean comparison and the quadrotor-load closed loop (slow tier).

Measured values (this machine, the seeds below) are quoted next to each
assertion; the bounds are the statistical ones (χ² at 95 %) or stated.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import null_space

import ltvgeo as lg
from ltvgeo.estimation import (
    EmbeddedEKF,
    VariationEKF,
    body_vector,
    chi2_bounds,
    direction,
    gyroscope,
    nees,
    point_position,
    replay,
    simulate_output_feedback,
)
from ltvgeo.paper import paper_case

pytestmark = pytest.mark.slow

EPS = np.finfo(float).eps
MAG = [np.cos(1.0), 0.0, -np.sin(1.0)]  # a magnetic field direction (dip 57°)
RUNS = 50


def _perturbed(space, x, sigma, rng):
    """``retract(x, s)`` with ``s ~ N(0, diag σ²)`` projected on N(C(x))."""
    s = sigma * rng.standard_normal(space.nerror)
    C = space.constraint(x)
    if C.shape[0]:
        N = null_space(C)
        s = N @ (N.T @ s)
    return space.project(space.retract(x, s))


def _consistency(system, sensors, T, dt, sigma0, Qc, method):
    case = paper_case(system, horizon=T)
    plant = case.plant
    ref, lqr = case.design()
    x0 = ref.state(0.0)
    runs = []
    for seed in range(RUNS):
        rng = np.random.default_rng(1000 + seed)
        ekf = VariationEKF(plant, sensors(plant), Qc, x0=_perturbed(
            plant.space, x0, sigma0, rng), P0=sigma0, dt=dt, method=method)
        runs.append(simulate_output_feedback(plant, lqr, ekf, x0, dt=dt, seed=seed,
                                             process_noise=Qc))
    assert not any(r.diverged for r in runs)
    return runs


def _check_chi2(values, dof, what):
    """Per-time averages over the runs inside the 95 % bounds at ≥ 90 % of the
    times (95 % expected; 90 % leaves room for the correlation of successive
    averages), and the overall mean within 10 % of dof."""
    avg = np.mean(values, axis=0)
    lo, hi = chi2_bounds(dof, len(values))
    inside = np.mean((avg >= lo) & (avg <= hi))
    assert inside >= 0.90, f"{what}: {inside:.1%} inside [{lo:.2f}, {hi:.2f}]"
    assert abs(avg.mean() / dof - 1) <= 0.10, f"{what}: mean {avg.mean():.3f}"
    return inside, avg.mean()


def test_nees_and_nis_spherical_pendulum_position_sensor():
    # The V-EKF paper's case: the mass position at 100 Hz (σ = 2 cm), TV-LQR
    # on the estimate, process noise on the accelerations; RKMK4 prediction.
    # Measured: NEES mean 4.07 (dof 4), 96 % inside; NIS 2.99 (dof 3), 95 %.
    Qc = np.r_[0, 0, 0, 0.05, 0.05, 0.05]
    runs = _consistency(
        "spherical", lambda p: point_position(p, {"q": 1.0}, 0.02, rate=100.0,
                                              name="p"),
        3.0, 0.01, np.r_[0.1, 0.1, 0.1, 0.2, 0.2, 0.2], Qc, "rkmk4")
    _check_chi2([r.nees for r in runs], 4, "NEES")
    _check_chi2([r.nis("p")[1] for r in runs], 3, "NIS")


def test_nees_and_nis_pendulum3d_vector_and_gyro_sensors():
    # Gravity and magnetic directions and a gyroscope at 100 Hz, the loop at
    # 500 Hz (the continuous LQR held over 10 ms destabilizes the fast spin
    # axis, J₃₃ = 0.0127); taylor2 prediction.
    # Measured: NEES mean 6.04 (dof 6), 97 % inside; NIS 7.00 (dof 7), 95 %.
    def sensors(p):
        return {"gyro": gyroscope(p, "R", 0.01, rate=100.0),
                "g": body_vector(p, "R", [0, 0, 1], 0.02, rate=100.0),
                "mag": body_vector(p, "R", MAG, 0.03, rate=100.0)}

    Qc = np.r_[0, 0, 0, 0.05, 0.05, 0.05]
    runs = _consistency("pendulum3d", sensors, 2.0, 0.002, 0.05, Qc, "taylor2")
    _check_chi2([r.nees for r in runs], 6, "NEES")
    _check_chi2([r.nis()[1] for r in runs], 7, "NIS")


def _quad_sensors(quad):
    L = quad.params["L"]
    return {"gyro": gyroscope(quad, "R", noise=0.01, rate=200.0),
            "g": body_vector(quad, "R", [0, 0, 1], noise=0.02, rate=200.0),
            "mag": body_vector(quad, "R", MAG, noise=0.03, rate=200.0),
            "pos": point_position(quad, {"x_L": 1.0, "q": -L}, noise=0.02,
                                  rate=50.0),
            "cam": direction(quad, "q", noise=0.02, rate=50.0)}


def test_geometry_over_1e5_updates():
    # ‖q̂‖ = 1, ω̂ ⊥ q̂, R̂ᵀR̂ = I at round-off after 1e5 updates (5e4 cycles:
    # predict, then the IMU and the position and camera as two updates), the
    # covariance symmetric PSD with C(x̂) P = 0 (relative 1e-12) all along.
    # The truth is a periodic reference (the load circling at constant
    # yaw: one period of 2π s, repeated for 250 s) measured by all sensors.
    # Measured: |‖q̂‖ − 1| ≤ 2.2e-16, |R̂ᵀR̂ − I| ≤ 4.4e-16, |C P|/|P| ≤ 4e-17,
    # λ_min(P)/|P| ≥ −4e-17.
    quad = paper_case("quadload").plant
    ref = quad.reference(lambda t: np.array([np.cos(t), np.sin(t), 0 * t]), 0.0,
                         (0.0, 2 * np.pi))
    n = 1250
    dt = 2 * np.pi / n
    tt = dt * np.arange(n)
    X, U = ref.state(tt), ref.input(tt)
    ekf = VariationEKF(quad, _quad_sensors(quad), 0.01, x0=X[0], P0=0.05, dt=dt,
                       method="taylor2")
    sensors = ekf.sensors
    rng = np.random.default_rng(0)
    worst = dict(q=0.0, w=0.0, R=0.0, CP=0.0, sym=0.0, psd=0.0)
    for k in range(50_000):
        ekf.predict(U[k % n])
        x = X[(k + 1) % n]
        ekf.update({s: sensors[s].sample(x, rng) for s in ("gyro", "g", "mag")})
        ekf.update({s: sensors[s].sample(x, rng) for s in ("pos", "cam")})
        if k % 500 == 499:
            x, P = ekf.x, ekf.P
            R = x[12:21].reshape(3, 3)
            s = np.abs(P).max()
            worst["q"] = max(worst["q"], abs(np.linalg.norm(x[6:9]) - 1))
            worst["w"] = max(worst["w"], abs(x[6:9] @ x[9:12]))
            worst["R"] = max(worst["R"], np.abs(R.T @ R - np.eye(3)).max())
            worst["CP"] = max(worst["CP"], np.abs(quad.space.constraint(x) @ P).max()
                              / s)
            worst["sym"] = max(worst["sym"], np.abs(P - P.T).max())
            worst["psd"] = max(worst["psd"], -np.linalg.eigvalsh(P).min() / s)
    print(worst)
    assert worst["q"] <= 4 * EPS and worst["R"] <= 8 * EPS
    assert worst["w"] <= 1e-12 * max(1.0, np.abs(ekf.x[9:12]).max())
    assert worst["CP"] <= 1e-12 and worst["sym"] == 0.0 and worst["psd"] <= 1e-12
    # and the filter kept track (the estimation error stays at the sensors')
    e = quad.space.error(X[0], ekf.x, convention="geodesic")
    assert np.abs(e[12:15]).max() <= 0.1 and np.abs(e[:3]).max() <= 0.1


def _along_reference(filt, quad, ref, T, rng, dt=0.005):
    """Run a filter on measurements of the reference (the truth); the
    geodesic error of the attitude and the load direction per cycle."""
    n = int(round(T / dt))
    t = dt * np.arange(n + 1)
    X, U = ref.state(t), ref.input(t)
    sensors = filt.sensors
    err = []
    for k in range(n):
        filt.predict(U[k], dt)
        names = ["gyro", "g", "mag"] + (["pos", "cam"] if (k + 1) % 4 == 0 else [])
        filt.update({s: sensors[s].sample(X[k + 1], rng) for s in names})
        e = quad.space.error(X[k + 1], filt.x, convention="geodesic")
        err.append((np.linalg.norm(e[12:15]), np.linalg.norm(e[6:9])))
    return t[1:], np.array(err)


def _settle(t, e, tol):
    bad = np.flatnonzero(e > tol)
    return t[bad[-1] + 1] if len(bad) else t[0]


def test_convergence_from_30deg_attitude_and_45deg_load_direction_errors():
    # The quadrotor-load filter (IMU 200 Hz, position and camera 50 Hz)
    # started 30° off in attitude and 45° off in load direction, both about
    # random axes, with P0 covering them (σ = 0.5 and 0.8 rad). Measured:
    # below 3° after 0.025 s (attitude) and 0.060 s (load direction); the
    # steady state is about 1°.
    case = paper_case("quadload")
    quad = case.plant
    ref = case.reference.resample(quad, dt=0.01)
    rng = np.random.default_rng(2)
    x0 = ref.state(0.0)
    axis = rng.normal(size=(2, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    s0 = np.zeros(18)
    s0[12:15] = np.deg2rad(30) * axis[0]
    xi = np.cross(x0[6:9], axis[1])
    s0[6:9] = np.deg2rad(45) * xi / np.linalg.norm(xi)
    xh0 = quad.space.project(quad.space.retract(x0, s0))
    sig = np.r_[0.1 * np.ones(6), 0.8 * np.ones(3), 0.5 * np.ones(3),
                0.5 * np.ones(3), 0.2 * np.ones(3)]
    ekf = VariationEKF(quad, _quad_sensors(quad), 0.1, x0=xh0, P0=sig, dt=0.005,
                       method="taylor2")
    t, err = _along_reference(ekf, quad, ref, 2.0, rng)
    assert err[0, 0] > np.deg2rad(5) or err[0, 1] > np.deg2rad(5)  # started far
    # "converged": below 3° and staying there (the steady-state errors are
    # about 1°, the sensors' noise: 0.02-0.03 rad)
    t_att, t_dir = _settle(t, err[:, 0], np.deg2rad(3)), _settle(t, err[:, 1],
                                                                 np.deg2rad(3))
    print(f"converged below 3°: attitude after {t_att:.3f} s, load direction "
          f"after {t_dir:.3f} s")
    assert t_att <= 0.2 and t_dir <= 0.2, (t_att, t_dir)
    assert np.sqrt(np.mean(err[len(err) // 2:] ** 2)) <= np.deg2rad(1.5)


def test_against_the_euclidean_embedding():
    # Same plant, sensors, data and noise: the 3D pendulum with gravity,
    # magnetic and gyro sensors, initial attitude errors of σ = 0.5 rad per
    # axis (≈ 50° typical), 20 runs, the truth under the LQR (so the data do
    # not depend on the filter). The embedding EKF (R as 9 numbers, RK4 in
    # ℝ¹², y − ŷ, polar re-normalisation) against the variation-based one.
    # Measured (second half of 2 s): RMS attitude error 0.026 vs 0.23 rad,
    # NEES mean 35 vs 2.6e4 (dof 6), failures (final error > 0.1 rad or a
    # non-finite filter) 0 vs 1 of 10.
    case = paper_case("pendulum3d", horizon=2.0)
    p3 = case.plant
    ref, lqr = case.design()
    x0 = ref.state(0.0)
    Qc = np.r_[0, 0, 0, 0.05, 0.05, 0.05]
    sig0 = np.r_[0.5, 0.5, 0.5, 0.05, 0.05, 0.05]
    stats = {"vekf": [], "emb": []}
    for seed in range(20):
        rng = np.random.default_rng(100 + seed)
        xh0 = _perturbed(p3.space, x0, sig0, rng)
        sensors = {"gyro": gyroscope(p3, "R", 0.01, rate=100.0),
                   "g": body_vector(p3, "R", [0, 0, 1], 0.02, rate=100.0),
                   "mag": body_vector(p3, "R", MAG, 0.03, rate=100.0)}
        ekf = VariationEKF(p3, sensors, Qc, x0=xh0, P0=sig0, dt=0.002,
                           method="taylor2", max_nis=np.inf)
        resp = simulate_output_feedback(p3, lqr, ekf, x0, dt=0.002, seed=seed,
                                        process_noise=Qc, feedback="truth")
        emb = EmbeddedEKF(p3, ekf.sensors, Qc, x0=xh0, P0=ekf.P)
        Pt = [emb.tangent_covariance()]
        out = replay(emb, resp, callback=lambda t, e, Pt=Pt: Pt.append(
            e.tangent_covariance()))
        X = resp.states.T
        for key, Xh, n in (("vekf", resp.estimate.T, resp.nees),
                           ("emb", out["estimate"], None)):
            ok = len(Xh) == len(X)
            e = p3.space.error(X[:len(Xh)], Xh, convention="geodesic")
            if n is None and ok:
                n = nees(p3.space, X, Xh, np.array(Pt))
            half = len(X) // 2
            att = np.linalg.norm(e[:, :3], axis=1)
            stats[key].append(dict(
                failed=(not ok) or att[-1] > 0.1,
                rms=np.sqrt(np.mean(att[half:] ** 2)) if ok else np.nan,
                nees=np.mean(n[half:]) if ok else np.nan))
    v, m = stats["vekf"], stats["emb"]
    for key, st in stats.items():
        print(f"{key}: failed {sum(s['failed'] for s in st)}/20, RMS "
              f"{np.sqrt(np.nanmean([s['rms'] ** 2 for s in st])):.4f} rad, median "
              f"NEES {np.nanmedian([s['nees'] for s in st]):.3g}")
    assert sum(s["failed"] for s in v) == 0
    assert sum(s["failed"] for s in m) >= 1
    rms_v = np.sqrt(np.nanmean([s["rms"] ** 2 for s in v]))
    rms_m = np.sqrt(np.nanmean([s["rms"] ** 2 for s in m]))
    assert rms_v < 0.5 * rms_m
    assert np.nanmedian([s["nees"] for s in v]) <= 12  # dof 6: consistent
    assert np.nanmedian([s["nees"] for s in m]) > np.nanmedian(
        [s["nees"] for s in v])


def test_quadrotor_load_trial1_output_feedback():
    # The paper's trial 1 (5.3 m off, upside down) with TV-LQR on the
    # estimate; IMU (gyro, gravity and magnetic directions) at 200 Hz,
    # quadrotor position (σ = 2 cm) and camera load direction (σ = 0.02 rad)
    # at 50 Hz, 1 kHz loop, no process noise: the remaining error is the
    # sensors'. Measured: final ‖e_x‖ 1.7e-2 m (full state 8.0e-4 m), Ψ_q
    # 1.6e-4 (3e-9), Ψ_R 1.3e-4 (4e-9).
    case = paper_case("quadload")
    quad = case.plant
    ref, lqr = case.design()
    x0 = case.initial_states["trial1"]
    rng = np.random.default_rng(0)
    sig0 = 0.05 * np.ones(18)
    ekf = VariationEKF(quad, _quad_sensors(quad), 0.05, x0=_perturbed(
        quad.space, x0, sig0, rng), P0=sig0, dt=0.001, method="taylor2")
    resp = simulate_output_feedback(quad, lqr, ekf, x0, dt=0.001, seed=1,
                                    max_error=1e3)
    full = lg.simulate(quad, lqr, x0, dt=0.001)
    assert not resp.diverged
    fe, ff = resp.final_errors(), full.final_errors()
    print({k: f"{fe[k]:.2e} (full state {ff[k]:.2e})" for k in fe})
    assert fe["e_x"] <= 0.05 and fe["psi_R"] <= 1e-3 and fe["psi_q"] <= 1e-3
    assert ff["e_x"] <= fe["e_x"]
