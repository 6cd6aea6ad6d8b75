"""Tests of ltvgeo.studies: Monte Carlo studies, sampling, regions of attraction.

The closed loop of most tests is the 3D pendulum spinning upright about its
axis (the paper's Section VI-A reference in closed form, u_d ≡ 0) with a
constant PD gain schedule: cheap to run (a second at dt = 0.01) and with
members that converge, do not converge and diverge.
"""

import numpy as np
import pytest

import ltvgeo as lg
from ltvgeo import Pendulum3D, Reference, so3_exp
from ltvgeo.studies.engines import check_engine

W_D = np.array([0.0, 0.0, 1.5])
EPS = np.finfo(float).eps


def _reference(T=1.0):
    def state(t):
        t = np.asarray(t, float)
        R = so3_exp(t[..., None] * W_D)
        return np.concatenate([R.reshape(t.shape + (9,)),
                               np.broadcast_to(W_D, t.shape + (3,))], axis=-1)

    return Reference(state, lambda t: np.zeros(np.shape(t) + (3,)), (0.0, T))


class ConstantGain:
    """A gain schedule K(t) = K0 (the law u = u_d - K s) with its reference."""

    def __init__(self, K0, reference):
        self.K0, self.reference = K0, reference

    def K(self, t):
        return np.broadcast_to(self.K0, np.shape(t) + self.K0.shape).copy()


@pytest.fixture(scope="module")
def loop():
    plant = Pendulum3D()
    ref = _reference(1.0)
    J = plant.params["J"]
    ctrl = ConstantGain(np.hstack([25.0 * J, 10.0 * J]), ref)
    X0 = lg.sample_states(plant, ref, 12, {"R": 2.5, "Omega": 3.0}, seed=7)
    return plant, ctrl, ref, X0


OPTS = dict(dt=0.01, progress=False)


def _equal(a, b):
    """Two studies' per-trial arrays are identical bit for bit."""
    assert np.array_equal(a.outcome, b.outcome)
    assert np.array_equal(a.diverged_at, b.diverged_at, equal_nan=True)
    assert np.array_equal(a.max_inputs, b.max_inputs, equal_nan=True)
    for d in ("initial_errors", "final_errors", "max_errors", "settling_times"):
        for k, v in getattr(a, d).items():
            assert np.array_equal(v, getattr(b, d)[k], equal_nan=True), (d, k)


# --------------------------------------------------------------------------
# the batch equals single runs, member by member
# --------------------------------------------------------------------------
def test_batch_equals_single_runs(loop):
    # Every member is computed by the same operations in the same order as
    # its single run (one formula on floats and on batch rows, fixed-order
    # sums); libm and numpy agree on this machine, so the runs agree to the
    # last bit. Asserted to 4 eps relative ("to round-off": another libm may
    # differ by an ulp).
    plant, ctrl, ref, X0 = loop
    res = lg.monte_carlo(plant, ctrl, X0, **OPTS)
    for k in (0, 5, 11):
        r = lg.simulate(plant, ctrl, X0[k], dt=0.01)
        assert res.outcome[k] == r.outcome()
        for key, v in r.final_errors().items():
            assert res.final_errors[key][k] == pytest.approx(v, rel=4 * EPS, abs=0)
            vmax = np.nanmax(r.metric_norm(key))
            assert res.max_errors[key][k] == pytest.approx(vmax, rel=4 * EPS, abs=0)
        st = r.settling_time("psi_R", lg.CONVERGED_TOL["psi_R"])
        assert res.settling_time[k] == st


def test_summary_matches_the_batch_response(loop):
    # The on-line reductions use TrackingResponse's definitions exactly.
    plant, ctrl, ref, X0 = loop
    res = lg.monte_carlo(plant, ctrl, X0, save_every=3, **OPTS)
    r = lg.simulate(plant, ctrl, X0, dt=0.01, save_every=3)
    assert np.array_equal(res.outcome, r.outcome())
    for key, v in r.final_errors().items():
        assert np.array_equal(res.final_errors[key], v, equal_nan=True)
        assert np.array_equal(res.max_errors[key], np.nanmax(r.metric_norm(key),
                                                            axis=-1))
    assert np.array_equal(res.settling_time,
                          r.settling_time("psi_R", lg.CONVERGED_TOL["psi_R"]))
    assert np.array_equal(res.converged, r.converged)


# --------------------------------------------------------------------------
# engines and chunks do not change a bit
# --------------------------------------------------------------------------
def _noisy_study(plant, ctrl, X0, **kw):
    return lg.monte_carlo(plant, ctrl, X0, measurement_noise=0.01, seed=3,
                          params=lambda rng: {"m": 0.2827 * rng.uniform(0.8, 1.2)},
                          **OPTS, **kw)


def test_chunk_sizes_give_identical_results(loop):
    plant, ctrl, ref, X0 = loop
    base = _noisy_study(plant, ctrl, X0[:6])
    for size in (1, 4):
        _equal(base, _noisy_study(plant, ctrl, X0[:6], chunk_size=size))


def test_processes_give_identical_results(loop):
    plant, ctrl, ref, X0 = loop
    _equal(_noisy_study(plant, ctrl, X0[:6]),
           _noisy_study(plant, ctrl, X0[:6], engine="processes", chunk_size=3))


@pytest.mark.slow
def test_dask_local_cluster_gives_identical_results(loop):
    # (slow: a LocalCluster of two worker processes starts in ~10 s here)
    distributed = pytest.importorskip("distributed")
    plant, ctrl, ref, X0 = loop
    base = _noisy_study(plant, ctrl, X0)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        _equal(base, _noisy_study(plant, ctrl, X0, engine=client, chunk_size=5))


# --------------------------------------------------------------------------
# per-trial parameters, noise seeds, disturbances, stateful controllers
# --------------------------------------------------------------------------
def test_per_trial_params_equal_runs_with_those_params(loop):
    # The plant takes a batch's parameters in one vectorized call; each
    # member equals a single run with its own parameters (4 eps).
    plant, ctrl, ref, X0 = loop
    params = [{"m": m} for m in np.linspace(0.2, 0.4, 4)]
    res = lg.monte_carlo(plant, ctrl, X0[:4], params=params, **OPTS)
    for k in (0, 3):
        r = lg.simulate(plant, ctrl, X0[k], dt=0.01, params=params[k])
        assert res.final_errors["psi_R"][k] == pytest.approx(
            r.final_errors()["psi_R"], rel=4 * EPS, abs=0)
    # and they matter: the same states with the nominal mass end elsewhere
    nominal = lg.monte_carlo(plant, ctrl, X0[:4], **OPTS)
    assert not np.allclose(nominal.final_errors["e_Omega"][3],
                           res.final_errors["e_Omega"][3], rtol=1e-6)


def test_noise_seed_reproduces_a_trial(loop):
    plant, ctrl, ref, X0 = loop
    res = lg.monte_carlo(plant, ctrl, X0[:3], measurement_noise=0.02, seed=11, **OPTS)
    r = lg.simulate(plant, ctrl, X0[2], dt=0.01, measurement_noise=0.02,
                    seed=res.noise_seed(2))
    assert res.final_errors["e_R"][2] == pytest.approx(r.final_errors()["e_R"],
                                                       rel=4 * EPS, abs=0)
    other = lg.monte_carlo(plant, ctrl, X0[:3], measurement_noise=0.02, seed=12,
                           **OPTS)
    assert other.final_errors["e_R"][2] != res.final_errors["e_R"][2]


def test_per_trial_disturbances_and_input_limits(loop):
    plant, ctrl, ref, X0 = loop
    d = [lambda t, x, c=c: np.array([0.0, 0.0, c]) for c in (0.0, 0.01, 0.02)]
    res = lg.monte_carlo(plant, ctrl, X0[:3], disturbance=d,
                         input_limits=(-0.05, 0.05), **OPTS)
    assert np.all(res.max_inputs <= 0.05)  # the applied input is limited
    r = lg.simulate(plant, ctrl, X0[2], dt=0.01, disturbance=d[2],
                    input_limits=(-0.05, 0.05))
    assert res.final_errors["e_Omega"][2] == pytest.approx(
        r.final_errors()["e_Omega"], rel=4 * EPS, abs=0)


def test_per_trial_controller_factory(loop):
    # A stateful controller (it counts its calls) gets a fresh copy per trial.
    plant, ctrl, ref, X0 = loop
    K0 = ctrl.K0
    made = []

    class Counting:
        def __init__(self):
            self.calls = 0
            made.append(self)

        def __call__(self, t, x):
            self.calls += 1
            s = plant.space.error(x, ref.state(t))
            return -K0 @ s

    res = lg.monte_carlo(plant, lg.per_trial(lambda k: Counting()), X0[:3],
                         reference=ref, **OPTS)
    plain = lg.monte_carlo(plant, ctrl, X0[:3], **OPTS)
    a, b = res.final_errors["psi_R"], plain.final_errors["psi_R"]
    # a BLAS product against ordered sums in the gain law, carried over the run
    assert np.allclose(a, b, rtol=1e-9, atol=4 * EPS * np.abs(b).max())
    calls = [c.calls for c in made[-3:]]
    assert len(set(calls)) == 1 and calls[0] > 0  # no state shared between trials


# --------------------------------------------------------------------------
# the result object
# --------------------------------------------------------------------------
def test_result_summary_pandas_and_plot(loop, tmp_path):
    plant, ctrl, ref, X0 = loop
    res = lg.monte_carlo(plant, ctrl, X0, **OPTS)
    s = res.summary()
    k = int(res.converged.sum())
    assert s.counts["converged"] == k and sum(s.counts.values()) == 12
    lo, hi = s.interval
    assert lo <= k / 12 <= hi and 0 <= lo and hi <= 1
    # Wilson interval for 5/12 at 95 % (z = 1.959964): 0.1933 ... 0.6805
    from ltvgeo.studies.montecarlo import wilson_interval
    assert wilson_interval(5, 12) == pytest.approx((0.19325, 0.68049), abs=1e-4)
    assert "success rate" in str(res)
    pd = pytest.importorskip("pandas")
    df = res.to_pandas()
    assert isinstance(df, pd.DataFrame) and len(df) == 12
    assert {"outcome", "final psi_R", "max |u[0]|"} <= set(df.columns)
    import matplotlib
    matplotlib.use("Agg")
    cp = res.plot()
    cp.figure.savefig(tmp_path / "study.png")
    assert (tmp_path / "study.png").stat().st_size > 0


def test_bad_arguments(loop):
    plant, ctrl, ref, X0 = loop
    with pytest.raises(TypeError, match="unexpected keyword|unknown"):
        lg.monte_carlo(plant, ctrl, X0, bogus=1, **OPTS)
    with pytest.raises(TypeError, match="params"):
        lg.monte_carlo(plant, ctrl, X0, params={"m": 1.0}, **OPTS)
    with pytest.raises(ValueError, match="one dict per trial"):
        lg.monte_carlo(plant, ctrl, X0, params=[{}], **OPTS)
    with pytest.raises(ValueError, match="m"):
        lg.monte_carlo(plant, ctrl, X0[:1], params=[{"m": -1.0}], **OPTS)
    with pytest.raises(ValueError, match="shape"):
        lg.monte_carlo(plant, ctrl, X0[0], **OPTS)
    with pytest.raises(ValueError, match="engine"):
        check_engine("threads")
    with pytest.raises(TypeError, match="engine"):
        check_engine(3)


# --------------------------------------------------------------------------
# sampling
# --------------------------------------------------------------------------
def test_sample_states_on_the_manifold_and_uniform():
    space = lg.ProductSpace([lg.Euclidean("x_L", velocity="v_L"), lg.S2("q"),
                             lg.SO3("R")])
    xd = np.r_[np.zeros(6), 0.0, 0.0, -1.0, 0.3, 0.1, 0.0, np.eye(3).ravel(),
               0.0, 0.0, 1.0]
    n = 20000
    X = lg.sample_states(space, xd, n, {"x_L": 2.0, "q": 0.6, "omega": 0.5,
                                        "R": np.pi, "Omega": 1.0}, seed=0)
    space.validate(X, tol=1e-12)
    assert np.all(np.linalg.norm(X[:, :3], axis=1) <= 2.0)
    assert np.all(X[:, 3:6] == 0.0)  # no radius: the centre's value
    # uniform in the 3-ball: |x|³/r³ uniform, mean 1/2 (σ/√n = 0.002)
    assert np.mean((np.linalg.norm(X[:, :3], axis=1) / 2) ** 3) == pytest.approx(
        0.5, abs=0.01)
    # cap: cos ∠ uniform in [cos 0.6, 1]
    c = X[:, 6:9] @ xd[6:9]
    assert c.min() >= np.cos(0.6) - 1e-12
    assert np.mean(c) == pytest.approx((1 + np.cos(0.6)) / 2, abs=0.002)
    # Haar on SO(3): the mean rotation angle is π/2 + 2/π (σ/√n = 0.005)
    R = X[:, 12:21].reshape(-1, 3, 3)
    ang = np.arccos(np.clip((np.trace(R, axis1=1, axis2=2) - 1) / 2, -1, 1))
    assert np.mean(ang) == pytest.approx(np.pi / 2 + 2 / np.pi, abs=0.025)
    # ω tangent, within 0.5 of the (projected) reference velocity
    w = X[:, 9:12]
    q = X[:, 6:9]
    wd = xd[9:12] - np.sum(xd[9:12] * q, axis=1, keepdims=True) * q
    assert np.all(np.linalg.norm(w - wd, axis=1) <= 0.5 + 1e-12)
    with pytest.raises(ValueError, match="unknown names"):
        lg.sample_states(space, xd, 2, {"Q": 1.0})
    with pytest.raises(TypeError, match="ProductSpace"):
        lg.sample_states("space", xd, 2, {})


# --------------------------------------------------------------------------
# regions of attraction
# --------------------------------------------------------------------------
def test_region_of_attraction_finds_a_known_boundary():
    # ẍ = -x + x³ - ẋ: from rest, x0 < 1 stays in the well and converges,
    # x0 > 1 escapes over the saddle at x = 1 (x0 = 1 stays there): the
    # boundary along (δx, δv) = (1, 0) is exactly 1.
    space = lg.ProductSpace([lg.Euclidean("x", dim=1)])
    plant = lg.ManifoldSystem(space, lambda t, x, u, p: -x[..., :1] + x[..., :1] ** 3
                              - x[..., 1:2], inputs=1, vectorized=True)
    rest = Reference(lambda t: np.zeros(2), lambda t: np.zeros(1), (0.0, 20.0))
    roa = lg.region_of_attraction(plant, None, [1.0, 0.0], reference=rest,
                                  radius=1.5, resolution=0.02, points=4, dt=0.05,
                                  max_error=10.0)
    assert roa.radius[0] <= 1.0 <= roa.upper[0]
    assert roa.upper[0] - roa.radius[0] <= 0.02
    assert roa.rounds >= 2
    assert "direction 0" in str(roa)
