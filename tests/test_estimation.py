"""The variation-based EKF: models, geometry, constraint update, bad input.

Fast checks (default tier). The statistical and long runs (NEES/NIS over
50 runs, 1e5 updates, convergence, the Euclidean comparison, the
quadrotor-load closed loop) are in ``test_estimation_slow.py``.
"""

from __future__ import annotations

import importlib.util
import json
import pathlib

import control
import numpy as np
import pytest
from scipy.linalg import expm, null_space

import ltvgeo as lg
from ltvgeo.estimation import (
    EmbeddedEKF,
    FilterDivergence,
    Measurement,
    VariationEKF,
    body_vector,
    chi2_bounds,
    create_sensor_iosystem,
    create_vekf_iosystem,
    direction,
    full_state,
    gyroscope,
    nees,
    point_position,
    replay,
    simulate_output_feedback,
)
from ltvgeo.estimation.filter import expm_series
from ltvgeo.paper import paper_case

EPS = np.finfo(float).eps


def _random_state(space, rng):
    """A random state on the manifold (unit q, ω ⊥ q, R in SO(3))."""
    x = space.project(rng.normal(size=space.nstates))
    return space.project(space.retract(x, rng.normal(size=space.nerror)))


def _quad_sensors(quad):
    L = quad.params["L"]
    return {
        "gyro": gyroscope(quad, "R", noise=0.01, rate=200.0),
        "g": body_vector(quad, "R", [0, 0, 1], noise=0.02, rate=200.0),
        "mag": body_vector(quad, "R", [np.cos(1.0), 0, -np.sin(1.0)], noise=0.03,
                           rate=200.0),
        "pos": point_position(quad, {"x_L": 1.0, "q": -L}, noise=0.02, rate=50.0),
        "cam": direction(quad, "q", noise=0.02, rate=50.0),
        "state": full_state(quad, noise=0.05),
    }


@pytest.fixture(scope="module")
def quad():
    return lg.QuadrotorLoad()


@pytest.fixture(scope="module")
def quad_ekf(quad):
    rng = np.random.default_rng(3)
    x0 = _random_state(quad.space, rng)
    return VariationEKF(quad, _quad_sensors(quad), 0.1, x0=x0, P0=0.1, dt=0.005)


# ---------------------------------------------------------------------------
# measurement models and their Jacobians


def test_measurement_jacobians_match_finite_differences_along_the_retraction(
        quad_ekf, quad):
    # H = dν/ds at s = 0 with ν the innovation of h(retract(x, s)) against
    # h(x): central differences of step 1e-6 have error ~1e-12 (truncation)
    # + 1e-10 (round-off/step), so 1e-8 relative is a few times that.
    space = quad.space
    x = quad_ekf.x
    D = quad_ekf._maps.directions(x)
    for name, m in quad_ekf.sensors.items():
        H = m.jacobian(x, D)
        yhat = m.predict(x)
        eps = 1e-6
        fd = np.stack([
            (m.space.innovation(m.predict(space.retract(x, eps * e)), yhat)
             - m.space.innovation(m.predict(space.retract(x, -eps * e)), yhat))
            / (2 * eps) for e in np.eye(space.nerror)], axis=-1)
        # (for the full-state sensor only the directions in N(C) are
        # tangent to the manifold: compare on them)
        N = null_space(space.constraint(x))
        assert np.abs((fd - H) @ N).max() <= 1e-8 * max(1.0, np.abs(H).max()), name


def test_unit_vector_innovation_is_the_rotation_vector(rng):
    # y = exp(n̂) ŷ with n ⊥ ŷ: ν = Bᵀ(ŷ × y) = Bᵀ n + O(|n|²); at |n| = 1e-4
    # the remainder is ≤ |n|² = 1e-8.
    vals = lg.estimation.UnitVectorValues()
    for _ in range(20):
        yh = rng.normal(size=3)
        yh /= np.linalg.norm(yh)
        n2 = 1e-4 * rng.normal(size=2)
        y = vals.perturb(yh, n2)
        assert abs(np.linalg.norm(y) - 1) <= 4 * EPS
        assert np.abs(vals.innovation(y, yh) - n2).max() <= 1e-8


def test_shipped_models_predict_what_they_say(quad):
    rng = np.random.default_rng(0)
    x = _random_state(quad.space, rng)
    xL, q, R, W = x[0:3], x[6:9], x[12:21].reshape(3, 3), x[21:24]
    L = quad.params["L"]
    s = _quad_sensors(quad)
    # one product and one sum per entry: a few eps of the values' scale
    tol = 4 * EPS * max(1.0, np.abs(xL).max() + L)
    assert np.allclose(s["pos"].predict(x), xL - L * q, rtol=0, atol=tol)
    assert np.allclose(s["g"].predict(x), R.T @ [0, 0, 1], rtol=0, atol=4 * EPS)
    assert np.allclose(s["gyro"].predict(x), W, rtol=0, atol=0)
    assert np.allclose(s["cam"].predict(x), q, rtol=0, atol=0)
    off = point_position(quad, {"x_L": 1.0, "R": [0.1, 0.0, 0.2]})
    assert np.allclose(off.predict(x), xL + R @ [0.1, 0.0, 0.2], rtol=0, atol=tol)


# ---------------------------------------------------------------------------
# linearization and prediction


@pytest.mark.parametrize("system", ["pendulum3d", "spherical", "quadload"])
def test_linearization_about_the_estimate_is_the_variation_model(system):
    # The filter's fast complex-step model equals variation_matrices (same
    # method: round-off) and the plant's analytic model (1e-12 relative:
    # different formulas, a few hundred eps of the largest entry).
    plant = paper_case(system).plant
    rng = np.random.default_rng(1)
    x0 = _random_state(plant.space, rng)
    ekf = VariationEKF(plant, lambda x: x[:3], 0.1, 0.1, x0=x0, P0=0.1)
    for _ in range(3):
        x = _random_state(plant.space, rng)
        u = rng.normal(size=plant.ninputs)
        A, acc = ekf.linearize(x, u, 0.0)
        A_auto = lg.variation_matrices(plant, x, u)[0]
        A_an = plant.variation_matrices(x, u)[0]
        scale = np.abs(A_auto).max()
        assert np.abs(A - A_auto).max() <= 8 * EPS * scale
        assert np.abs(A - A_an).max() <= 1e-12 * scale
        ref = plant.acceleration(0.0, x, u)  # same formula, other evaluation order
        assert np.abs(acc - ref).max() <= 8 * EPS * np.abs(ref).max()


def test_expm_series_equals_expm(rng):
    # truncation below EXPM_TOL = 1e-12 (relative), round-off ~10 eps
    for scale in (1e-3, 0.05, 0.3, 2.0):
        M = scale * rng.normal(size=(18, 18)) / 18
        assert np.abs(expm_series(M) - expm(M)).max() <= 2e-12


def test_taylor2_prediction_is_second_order(quad, quad_ekf):
    # one step of the Lie-Taylor predictor against RKMK4: local error O(h³)
    # (the ratio of the differences at h and h/2 is 8; ±30 % for the
    # next-order terms at these h)
    ref = paper_case("quadload").reference
    x, u = ref.state(1.0), ref.input(1.0)
    integ = lg.ManifoldIntegrator(quad, "rkmk4")
    diffs = []
    for h in (0.02, 0.01):
        A, acc = quad_ekf.linearize(x, u, 1.0)
        quad_ekf.method = "taylor2"
        xt = quad_ekf._step(1.0, x, u, h, A, acc)
        quad_ekf.method = "rkmk4"
        xr = quad_ekf._step(1.0, x, u, h, A, acc)
        assert np.abs(xr - integ.step(1.0, x, u, h)).max() <= 1e-14  # K[0] reused
        diffs.append(np.linalg.norm(quad.space.error(xt, xr, convention="geodesic")))
    assert 8 / 1.3 <= diffs[0] / diffs[1] <= 8 * 1.3
    assert diffs[1] <= 1e-5  # at 10 ms: far below the filter's σ


# ---------------------------------------------------------------------------
# geometry and the constraint update


def _check_covariance(space, x, P):
    C = space.constraint(x)
    scale = np.abs(P).max()
    assert np.abs(P - P.T).max() == 0.0  # symmetrized exactly
    assert np.linalg.eigvalsh(P).min() >= -1e-12 * scale
    assert np.abs(C @ P).max() <= 1e-12 * scale  # no component along C's rows


def test_constraint_update_keeps_estimate_and_covariance_on_the_manifold(
        quad, quad_ekf):
    ekf = quad_ekf
    ref = paper_case("quadload").reference
    rng = np.random.default_rng(5)
    ekf.reset(ref.state(0.0), 0.05 * np.eye(18), 0.0)
    for k in range(20):
        t = 0.005 * (k + 1)
        ekf.predict(ref.input(t), 0.005)
        _check_covariance(quad.space, ekf.x, ekf.P)
        xt = ref.state(t)
        y = {n: ekf.sensors[n].sample(xt, rng) for n in ("gyro", "g", "mag")}
        if k % 4 == 3:
            y.update(pos=ekf.sensors["pos"].sample(xt, rng),
                     cam=ekf.sensors["cam"].sample(xt, rng))
        C_before = quad.space.constraint(ekf.x)
        inn = ekf.update(y)
        ds = inn.correction
        assert np.abs(C_before @ ds).max() <= 1e-13 * max(1e-300, np.abs(ds).max())
        x = ekf.x
        assert abs(np.linalg.norm(x[6:9]) - 1) <= 4 * EPS
        assert abs(x[6:9] @ x[9:12]) <= 8 * EPS * np.linalg.norm(x[9:12])
        R = x[12:21].reshape(3, 3)
        assert np.abs(R.T @ R - np.eye(3)).max() <= 8 * EPS
        _check_covariance(quad.space, x, ekf.P)
    assert inn.sensors == ("gyro", "g", "mag", "pos", "cam")
    assert inn.dof == 3 + 2 + 2 + 3 + 2


def test_full_state_sensor_pulls_the_estimate_to_the_measurement(quad):
    # a precise full-state measurement (σ = 1e-6) against P = 0.1² I: the
    # estimate lands on the measurement up to what the consistent error map
    # (q̂ × q, the skew part of R̂ᵀR: first order) misses, O(|e|³)
    rng = np.random.default_rng(7)
    x0, xt = _random_state(quad.space, rng), _random_state(quad.space, rng)
    xt = quad.space.interpolate(x0, xt, 0.02)  # a small error
    e0 = np.abs(quad.space.error(xt, x0, convention="geodesic")).max()
    ekf = VariationEKF(quad, full_state(quad, noise=1e-6), 0.1, x0=x0, P0=0.1)
    ekf.update(xt)
    err = quad.space.error(xt, ekf.x, convention="geodesic")
    assert np.abs(err).max() <= e0**3


def test_missing_samples_and_single_sensor_updates(quad, quad_ekf):
    ekf = quad_ekf
    ekf.reset(ekf.x, 0.01 * np.eye(18), 0.0)
    x = ekf.x
    inn = ekf.update({"gyro": ekf.sensors["gyro"].predict(x), "cam": None})
    assert inn.sensors == ("gyro",)
    inn = ekf.update(ekf.sensors["cam"].predict(ekf.x), sensor="cam")
    # a perfect measurement: the innovation is round-off of a unit vector
    # (a few eps) and the NIS that round-off seen through the smallest
    # eigenvalue of S
    assert inn.dof == 2 and np.abs(inn.nu).max() <= 4 * EPS
    assert inn.nis <= inn.dof * (4 * EPS) ** 2 / np.linalg.eigvalsh(inn.S).min()


def test_nees_and_chi2_bounds():
    space = lg.SphericalPendulum().space
    xh = np.r_[0.0, 0.0, -1.0, 0.0, 0.0, 0.0]
    # a geodesic error of 0.1 rad about x and δω = (0.2, 0, 0) (⊥ q and q̂)
    # with P = 0.01 I on N(C) (rank 4): NEES = (0.1² + 0.2²)/0.01 = 5
    x = space.retract(xh, np.r_[0.1, 0.0, 0.0, 0.2, 0.0, 0.0])
    P = 0.01 * null_space(space.constraint(xh)) @ null_space(space.constraint(xh)).T
    assert nees(space, x, xh, P) == pytest.approx(5.0, rel=1e-12)
    lo, hi = chi2_bounds(4, 50)
    assert lo < 4 < hi and hi - lo < 2


def _baseline():
    path = pathlib.Path(__file__).parent / "data" / "record_ekf_baseline.py"
    spec = importlib.util.spec_from_file_location("record_ekf_baseline", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod, json.loads(path.with_name("ekf_baseline.json").read_text())


@pytest.mark.parametrize("method", ["taylor2", "rkmk4"])
@pytest.mark.parametrize("linearization", ["automatic", "analytic"])
def test_estimates_agree_with_the_recorded_filter(quad, method, linearization):
    # tests/data/ekf_baseline.json holds a short seeded run of the
    # quadrotor-load filter (24 cycles: IMU, position and camera updates, one
    # two-step prediction) recorded by the filter before its speed work; the
    # faster code does the same arithmetic in another order. Round-off of
    # ~1e-16 per operation grows over the 24 predictions and updates (their
    # gains amplify it by the state's scale, ~10): 64 eps times the scale of
    # each quantity per cycle is the budget (observed: at most 5 eps).
    mod, data = _baseline()
    got = mod.run_quad(quad, method, linearization)
    want = data[f"quadload_{method}_{linearization}"]
    for key in ("x", "nis", "P"):
        a, b = np.asarray(got[key]), np.asarray(want[key])
        scale = np.abs(b).max()
        assert np.abs(a - b).max() <= 64 * EPS * len(want["nis"]) * scale, key


def test_full_state_estimates_agree_with_the_recorded_filter():
    # the spherical pendulum with a full-state sensor (innovation on the
    # manifold's null space), 12 cycles; tolerance as above
    mod, data = _baseline()
    got, want = mod.run_spherical(), data["spherical_full_state"]
    for key in ("x", "nis", "P"):
        a, b = np.asarray(got[key]), np.asarray(want[key])
        scale = np.abs(b).max()
        assert np.abs(a - b).max() <= 64 * EPS * len(want["nis"]) * scale, key


# ---------------------------------------------------------------------------
# the output-feedback loop and the python-control systems


@pytest.fixture(scope="module")
def spherical():
    case = paper_case("spherical", horizon=1.0)
    ref, lqr = case.design()
    return case.plant, ref, lqr


def _spherical_filter(sp, ref, seed=0, **kw):
    rng = np.random.default_rng(seed)
    x0 = ref.state(0.0)
    N = null_space(sp.space.constraint(x0))
    xh0 = sp.space.project(sp.space.retract(x0, N @ (0.05 * rng.normal(size=4))))
    kw = dict(dict(x0=xh0, P0=0.05, dt=0.01), **kw)
    return VariationEKF(sp, point_position(sp, {"q": 1.0}, 0.02, rate=100.0,
                                           name="p"), np.r_[0, 0, 0, .1, .1, .1], **kw)


def test_output_feedback_records_estimate_and_replays(spherical):
    sp, ref, lqr = spherical
    ekf = _spherical_filter(sp, ref)
    resp = simulate_output_feedback(sp, lqr, ekf, ref.state(0.0), dt=0.01, seed=4,
                                    process_noise=np.r_[0, 0, 0, .1, .1, .1])
    assert isinstance(resp, lg.TrackingResponse) and not resp.diverged
    assert ekf.t == 0.0  # the filter passed in is not changed
    n = len(resp.time)
    assert resp.estimate.shape == (6, n) and resp.covariance.shape == (n, 6, 6)
    assert resp.measurements["p"][1].shape == (100, 3)
    # the run is reproducible, and replaying the data gives the same estimates
    again = simulate_output_feedback(sp, lqr, ekf, ref.state(0.0), dt=0.01, seed=4,
                                     process_noise=np.r_[0, 0, 0, .1, .1, .1])
    assert np.array_equal(again.estimate, resp.estimate)
    out = replay(_spherical_filter(sp, ref), resp)
    assert np.abs(out["estimate"] - resp.estimate.T).max() <= 1e-12
    t, nis, dof = resp.nis("p")
    assert dof == 3 and len(nis) == 100 and np.isfinite(nis).all()
    # the estimate converges: the final error is a few σ of the final P
    assert resp.nees[-1] <= 30.0
    assert np.linalg.norm(resp.estimation_error[:3, -1]) <= 0.02


def test_vekf_iosystem_closes_the_loop_in_interconnect(spherical):
    # plant → sensors → estimator → TV-LQR → plant, all python-control
    # systems connected by name; the estimate converges onto the truth
    sp, ref, lqr = spherical
    ekf = _spherical_filter(sp, ref)
    est = create_vekf_iosystem(ekf, name="est")
    sens = create_sensor_iosystem(ekf)
    ctrl, _ = lg.create_tvlqr_iosystem(sp, lqr)
    p, c = sp.name, ctrl.name
    conn = ([[f"sensors.{s}", f"{p}.{s}"] for s in sp.state_labels]
            + [[f"est.{y}", f"sensors.{y}"] for y in sens.output_labels]
            + [[f"est.{u}", f"{c}.{u}"] for u in sp.input_labels]
            + [[f"{c}.{x}", f"est.xhat[{i}]"] for i, x in enumerate(sp.state_labels)]
            + [[f"{p}.{u}", f"{c}.{u}"] for u in sp.input_labels])
    cl = control.interconnect(
        [sp, sens, est, ctrl], connections=conn, inplist=[],
        outlist=[f"{p}.{x}" for x in sp.state_labels] + est.output_labels[:0]
        + [f"est.xhat[{i}]" for i in range(6)])
    T = np.linspace(0.0, 1.0, 51)
    resp = control.input_output_response(cl, T, 0, np.r_[ref.state(0.0), est.x0],
                                         solve_ivp_kwargs=dict(rtol=1e-6))
    e = sp.space.error(resp.outputs[:6].T, resp.outputs[6:].T, convention="geodesic")
    err = np.linalg.norm(e, axis=1)
    assert err[-1] <= 0.3 * err[0]  # (measured: 0.034 -> 0.006 in 1 s)
    assert np.abs(np.linalg.norm(resp.outputs[6:9], axis=0) - 1).max() <= 4 * EPS


def test_discrete_vekf_iosystem_matches_the_filter(spherical):
    # the discrete-time system is predict/update per step: its response is
    # the filter's own estimates (predictions x̂[k|k-1]) to round-off
    sp, ref, lqr = spherical
    ekf = _spherical_filter(sp, ref)
    est = create_vekf_iosystem(ekf, dt=0.01)
    T = np.arange(0, 21) * 0.01
    rng = np.random.default_rng(2)
    Y = np.array([ekf.sensors["p"].sample(x, rng) for x in ref.state(T)])
    U = ref.input(T)
    resp = control.input_output_response(est, T, np.hstack([Y, U]).T, est.x0)
    f = _spherical_filter(sp, ref)
    for k in range(len(T) - 1):
        assert np.abs(resp.outputs[:, k] - f.x).max() <= 1e-12
        f.update(Y[k])
        f.predict(U[k], 0.01)


def test_embedded_ekf_runs_on_the_same_data(spherical):
    sp, ref, lqr = spherical
    ekf = _spherical_filter(sp, ref)
    resp = simulate_output_feedback(sp, lqr, ekf, ref.state(0.0), dt=0.01, seed=1,
                                    feedback="truth")
    emb = EmbeddedEKF(sp, ekf.sensors, np.r_[0, 0, 0, .1, .1, .1], x0=ekf.x,
                      P0=ekf.P)
    out = replay(emb, resp)
    assert np.isnan(out["diverged"]) and out["estimate"].shape == (101, 6)
    assert np.abs(np.linalg.norm(out["estimate"][:, :3], axis=1) - 1).max() <= 4 * EPS
    assert np.linalg.norm(out["estimate"][-1, :3] - resp.states[:3, -1]) <= 0.05


# ---------------------------------------------------------------------------
# bad input


def test_bad_measurement_functions(quad):
    x0 = _random_state(quad.space, np.random.default_rng(0))
    with pytest.raises(ValueError, match="1-D array"):
        VariationEKF(quad, lambda x: np.ones((2, 2)), 0.1, 0.1, x0=x0, P0=0.1)
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        VariationEKF(quad, Measurement(lambda x: x[:2], space="unit", noise=0.1),
                     0.1, x0=x0, P0=0.1)
    with pytest.raises(ValueError, match="unit vector"):
        VariationEKF(quad, Measurement(lambda x: 2 * x[6:9], space="unit",
                                       noise=0.1), 0.1, x0=x0, P0=0.1)
    with pytest.raises(ValueError, match="not complex-analytic"):
        VariationEKF(quad, lambda x: np.r_[np.linalg.norm(x[:3])], 0.1, 0.1, x0=x0,
                     P0=0.1)
    with pytest.raises(ValueError, match="no noise"):
        VariationEKF(quad, lambda x: x[:3], 0.1, x0=x0, P0=0.1)
    with pytest.raises(TypeError, match="Measurement"):
        VariationEKF(quad, "position", 0.1, 0.1, x0=x0, P0=0.1)
    with pytest.raises(ValueError, match="component"):
        direction(quad, "p")


def test_bad_measurements(quad_ekf):
    ekf = quad_ekf
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        ekf.update(np.zeros(2), sensor="gyro")
    with pytest.raises(ValueError, match="finite"):
        ekf.update(np.r_[0.0, np.nan, 0.0], sensor="gyro")
    with pytest.raises(ValueError, match="unit vector"):
        ekf.update(np.r_[0.0, 0.0, 2.0], sensor="cam")
    with pytest.raises(ValueError, match="unknown sensor"):
        ekf.update(np.zeros(3), sensor="lidar")
    with pytest.raises(ValueError, match="sensor="):
        ekf.update(np.zeros(3))
    with pytest.raises(TypeError, match="unexpected keyword"):
        ekf.update(np.zeros(3), sensr="gyro")


@pytest.mark.parametrize("kw, match", [
    (dict(P0=-np.eye(18)), "P0 must be symmetric positive semidefinite"),
    (dict(P0=np.triu(np.ones((18, 18)))), "P0 must be symmetric"),
    (dict(process_noise=-np.eye(18)), "process_noise must be symmetric positive"),
    (dict(process_noise=np.ones(5)), "process_noise must hold"),
    (dict(measurement_noise=np.diag([1.0, -1.0, 1.0])),
     "noise of 'y' must be symmetric positive definite"),
    (dict(measurement_noise=np.zeros(3)), "standard deviations > 0"),
    (dict(x0=np.ones(24)), "x0"),
])
def test_bad_noise_and_initial_values(quad, kw, match):
    x0 = _random_state(quad.space, np.random.default_rng(0))
    args = dict(x0=x0, P0=0.1, process_noise=0.1, measurement_noise=0.1)
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        VariationEKF(quad, lambda x: x[:3], args.pop("process_noise"),
                     args.pop("measurement_noise"), **args)


def test_mismatched_sensor_rates_are_refused(spherical):
    sp, ref, lqr = spherical
    ekf = _spherical_filter(sp, ref)
    with pytest.raises(ValueError, match="not a multiple of the loop period"):
        simulate_output_feedback(sp, lqr, ekf, ref.state(0.0), dt=0.004)
    with pytest.raises(ValueError, match="not a multiple"):
        create_vekf_iosystem(ekf, dt=0.003)
    with pytest.raises(ValueError, match="estimator time"):
        simulate_output_feedback(sp, lqr, _spherical_filter(sp, ref, t0=0.5),
                                 ref.state(0.0), dt=0.01)


def test_a_diverging_filter_is_reported(spherical):
    sp, ref, lqr = spherical
    ekf = _spherical_filter(sp, ref)
    ekf.predict(ref.input(0.0))
    x, P = ekf.x, ekf.P
    # a measurement 1 m off with σ = 2 cm and P ~ 5 cm: NIS ~ 400 ≫ 58.6
    with pytest.raises(FilterDivergence, match="NIS") as info:
        ekf.update(ekf.sensors["p"].predict(ekf.x) + np.r_[1.0, 0.0, 0.0])
    assert info.value.sensor == "p" and info.value.nis > info.value.bound
    # the filter is unchanged by the refused update
    assert ekf.last_innovation is None
    assert np.array_equal(ekf.x, x) and np.array_equal(ekf.P, P)
    # in the loop: a filter whose model is wrong (a pendulum 3x longer) is
    # stopped and reported, not silently continued
    wrong = lg.SphericalPendulum(l=3.0)
    bad = VariationEKF(wrong, point_position(wrong, {"q": 1.0}, 0.002, rate=100.0),
                       1e-4, x0=ref.state(0.0), P0=1e-4, dt=0.01)
    resp = simulate_output_feedback(sp, lqr, bad, ref.state(0.0), dt=0.01, seed=0)
    assert resp.diverged and resp.diverged_cause.startswith("filter:")
    assert "NIS" in resp.diverged_cause and resp.diverged_time < 1.0


def test_linearize_of_a_reused_state_array_is_not_stale(quad_ekf, quad):
    # the filter keeps the space maps of its own estimate; linearize(x) of a
    # caller's array must not be served maps of an earlier content of it
    rng = np.random.default_rng(5)
    x = _random_state(quad.space, rng)
    u = rng.normal(size=4)
    quad_ekf.linearize(x, u)
    x[:] = _random_state(quad.space, rng)
    A, _ = quad_ekf.linearize(x, u)
    fresh = VariationEKF(quad, point_position(quad, {"x_L": 1.0}, 0.1), 0.1,
                         x0=x, P0=0.1)
    assert np.array_equal(A, fresh.linearize(x, u)[0])
