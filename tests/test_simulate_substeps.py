"""Sub-steps of fixed-step runs where the closed loop is too fast for ``dt``.

The case is benchmarks/bench_sim.py's: the 3D pendulum spinning about its
inverted axis (R_d = R_z(1.5 t)), finite-horizon LQR with Q = I, R = 0.1 I,
Qf = I on T = 2 s. Its closed loop has max|λ(A − BK)| ≈ 249 1/s over the
horizon (dt·ρ = 2.49 at dt = 0.01, just inside RK4's 0.9 × 2.785) and
≈ 6.2e4 1/s at T, where the gains rise towards Qf's solution.
"""

import warnings

import numpy as np
import pytest

from ltvgeo import Pendulum3D, finite_horizon_lqr, variation_linearize
from ltvgeo.simulate import simulate
from ltvgeo.simulate.laws import Noisy
from ltvgeo.simulate.solvers import RK4

T = 2.0


def R_d(t):
    c, s, z = np.cos(1.5 * t), np.sin(1.5 * t), 0 * t
    return np.array([[c, -s, z], [s, c, z], [z, z, 1 + z]])


@pytest.fixture(scope="module")
def case():
    plant = Pendulum3D()
    ref = plant.reference(R_d, (0.0, T))
    lqr = finite_horizon_lqr(variation_linearize(plant, ref), np.eye(6),
                             0.1 * np.eye(3), np.eye(6))
    rng = np.random.default_rng(0)  # bench_sim's initial state
    x0 = plant.space.retract(ref.state(0.0), rng.normal(size=6) * 0.3)
    tight = simulate(plant, lqr, x0, np.linspace(0.0, T, 201), method="rkmk853",
                     rtol=1e-10, atol=1e-12)
    return plant, lqr, x0, tight


def _err(r, tight):
    return np.abs(r.states - tight.states).max(axis=0)


def test_rk4_stability_interval():
    # Hairer & Wanner, Solving ODEs II, Sec. IV.2: RK4's real stability
    # interval ends at 2.7853; |R| crosses 1 there (checked on either side
    # by 1e-6 relative: R is smooth, the crossing is transversal)
    x = RK4.stability_interval
    assert abs(x - 2.7853) < 1e-4

    def R(z):
        return 1 + z + z ** 2 / 2 + z ** 3 / 6 + z ** 4 / 24

    assert abs(R(-x * (1 - 1e-6))) < 1 < abs(R(-x * (1 + 1e-6)))
    assert np.all(np.abs(R(-np.linspace(0.0, x * (1 - 1e-6), 1001))) <= 1.0)


def test_boundary_layer_is_stable_with_substeps(case):
    plant, lqr, x0, tight = case
    off = simulate(plant, lqr, x0, dt=0.01, substeps=False)
    on = simulate(plant, lqr, x0, dt=0.01)
    e_off, e_on = _err(off, tight), _err(on, tight)
    before = (on.time >= 1.0) & (on.time < T)
    # measured: 3.1 at T without sub-steps (the last step unstable), 1.5e-6
    # with them; the fixed step's own error on [1, T) is 4.9e-5
    assert e_off[-1] > 1.0
    assert e_on[-1] <= e_on[before].max() <= 1e-4
    # the output grid and the count of steps of dt are the user's
    np.testing.assert_array_equal(on.time, off.time)
    assert on.nsteps == off.nsteps == 200 and on.dt == off.dt == 0.01
    st = on.stats
    assert st["nsteps"] == 200 and 0 < st["nsubsteps"] <= 20  # measured 9
    assert T - 0.05 <= st["substeps_from"] < T  # measured 1.98
    # before the first split step the runs are the same arithmetic
    k = int(np.searchsorted(on.time, st["substeps_from"])) + 1
    np.testing.assert_array_equal(on.states[:, :k], off.states[:, :k])
    np.testing.assert_array_equal(on.inputs[:, :k], off.inputs[:, :k])


def test_save_every_counts_steps_of_dt(case):
    plant, lqr, x0, _ = case
    on = simulate(plant, lqr, x0, dt=0.01, save_every=7)
    off = simulate(plant, lqr, x0, dt=0.01, save_every=7, substeps=False)
    assert on.stats["nsubsteps"] > 0
    np.testing.assert_array_equal(on.time, off.time)
    assert len(on.time) == 200 // 7 + 2 and on.time[-1] == T  # 0, 7 dt, ..., T
    tv = np.linspace(0.0, T, 9)  # a time vector: steps end at its times
    on = simulate(plant, lqr, x0, tv, dt=0.01)
    assert on.stats["nsubsteps"] > 0
    np.testing.assert_array_equal(on.time, tv)


def test_no_substeps_where_dt_is_short_enough(case):
    plant, lqr, x0, _ = case
    # before the boundary layer (t1 = 1.5) dt = 0.01 is stable throughout
    on = simulate(plant, lqr, x0, (0.0, 1.5), dt=0.01)
    off = simulate(plant, lqr, x0, (0.0, 1.5), dt=0.01, substeps=False)
    assert on.stats == {} == off.stats
    np.testing.assert_array_equal(on.states, off.states)
    np.testing.assert_array_equal(on.inputs, off.inputs)


def test_off_warns_at_t0_and_on_splits_from_t0(case):
    plant, lqr, x0, tight = case
    # dt = 0.02: dt·ρ(t0) = 4.98 > 2.785 (RK4's real stability interval)
    with pytest.warns(UserWarning, match="dt = 0.02 is long for the closed loop"):
        off = simulate(plant, lqr, x0, dt=0.02, substeps=False)
    assert off.stats == {}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        on = simulate(plant, lqr, x0, dt=0.02)
    assert on.stats["substeps_from"] == 0.0 and on.stats["nsubsteps"] >= 100
    # every step of 0.02 is halved: the states at the 0.02 grid are those of
    # the fixed step of 0.01 (same pieces, same stage times) up to round-off
    # of the stage times (measured 0; bound 1e-12 at O(1) states)
    r01 = simulate(plant, lqr, x0, dt=0.01)
    assert np.abs(on.states - r01.states[:, ::2]).max() <= 1e-12


def test_batch_with_substeps(case):
    plant, lqr, x0, tight = case
    rng = np.random.default_rng(1)
    ref = lqr.reference
    X0 = np.stack([x0] + [plant.space.retract(ref.state(0.0),
                                              rng.normal(size=6) * 0.3)
                          for _ in range(2)])
    rb = simulate(plant, lqr, X0, dt=0.01)
    assert rb.stats["nsubsteps"] > 0
    r0 = simulate(plant, lqr, x0, dt=0.01)
    # member 0 is its single run: same grid, states to round-off (the batch
    # reorders no sums but the single run uses Python floats: 1e-12)
    np.testing.assert_array_equal(rb.time, r0.time)
    assert np.abs(rb.states[:, 0] - r0.states).max() <= 1e-12
    assert np.isfinite(rb.states).all() and not rb.diverged.any()


def test_sample_time_takes_no_substeps(case):
    plant, lqr, x0, _ = case
    # with a zero-order hold the input is constant over each step: the steps
    # integrate the open-loop plant, whatever the gain; no step is split and
    # the run is the same with and without sub-steps (the continuous loop at
    # this dt splits its last step: 7 sub-steps from 1.995)
    assert simulate(plant, lqr, x0, dt=0.005).stats["nsubsteps"] > 0
    kw = dict(dt=0.005, sample_time=0.005)  # (hρ = 1.25: a stable sampled loop)
    on = simulate(plant, lqr, x0, **kw)
    off = simulate(plant, lqr, x0, substeps=False, **kw)
    assert on.stats == {}
    np.testing.assert_array_equal(on.states, off.states)
    # and it agrees with an adaptive run of the same sampled loop, at T too
    # (measured 5.9e-10 over the run, 1.0e-11 at T; bound 1e-8)
    ad = simulate(plant, lqr, x0, on.time, method="rkmk853", rtol=1e-10,
                  atol=1e-12, sample_time=0.005)
    assert np.abs(on.states - ad.states).max() <= 1e-8


def test_noise_is_drawn_per_step_of_dt(case, monkeypatch):
    plant, lqr, x0, _ = case
    draws = []
    orig = Noisy.draw
    monkeypatch.setattr(Noisy, "draw", lambda self, like: (draws.append(1),
                                                           orig(self, like))[1])
    kw = dict(dt=0.01, measurement_noise=1e-4, seed=3)
    on = simulate(plant, lqr, x0, **kw)
    n_on, draws[:] = len(draws), []
    off = simulate(plant, lqr, x0, substeps=False, **kw)
    assert on.stats["nsubsteps"] > 0
    assert n_on == len(draws) == 201  # at t0 and at the end of each step of dt
    k = int(np.searchsorted(on.time, on.stats["substeps_from"])) + 1
    np.testing.assert_array_equal(on.states[:, :k], off.states[:, :k])


def test_budget_warns(case):
    plant, lqr, x0, _ = case
    with pytest.warns(UserWarning, match="more than max_steps = 3 sub-steps"):
        r = simulate(plant, lqr, x0, dt=0.01, max_steps=3)
    assert r.stats["nsubsteps"] <= 3


def test_substeps_must_be_bool(case):
    plant, lqr, x0, _ = case
    with pytest.raises(TypeError, match="substeps"):
        simulate(plant, lqr, x0, dt=0.01, substeps="yes")


def test_plan_samples_the_model_sparsely(case, monkeypatch):
    # the model is evaluated at one grid point in 32 and at the ends of the
    # steps near the bound only (a plant written for one state at a time
    # costs ~15 calls per evaluation); the grid is the one planned with the
    # model at every grid point
    from ltvgeo.simulate import substeps as ss

    plant, lqr, x0, _ = case
    counts = []
    model = ss.ClosedLoopRates._model

    def counted(self, idx):
        counts.append(len(idx))
        return model(self, idx)

    monkeypatch.setattr(ss.ClosedLoopRates, "_model", counted)
    sparse = simulate(plant, lqr, x0, dt=0.005)
    n_sparse, counts[:] = sum(counts), []
    monkeypatch.setattr(ss, "MODEL_EVERY", 1)
    monkeypatch.setattr(ss, "MODEL_MAX", 10**6)
    dense = simulate(plant, lqr, x0, dt=0.005)
    assert sum(counts) == 401  # every grid point
    assert n_sparse <= 401 // 10  # measured 18: 17 spread, 1 at the last step
    assert sparse.stats == dense.stats and sparse.stats["nsubsteps"] > 0
    np.testing.assert_array_equal(sparse.states, dense.states)


def test_plan_uses_the_runs_parameters(case):
    # a plant with a quarter of the inertia under the nominal design's gains:
    # B = J⁻¹ and the closed loop's rate grow about fourfold (ρ ≈ 1000 1/s,
    # dt ρ ≈ 5), so the steps the nominal plant takes whole must be split
    plant, lqr, x0, _ = case
    small = {"J": plant.params["J"] / 4}
    span, kw = (0.0, 1.5), dict(dt=0.005)
    assert simulate(plant, lqr, x0, span, **kw).stats == {}  # nominal: none
    on = simulate(plant, lqr, x0, span, params=small, **kw)
    assert on.stats["nsubsteps"] >= 300 and on.stats["substeps_from"] == 0.0
    # without them the run diverges within a few steps (measured at 0.025 s)
    with pytest.warns(UserWarning, match="is long for the closed loop"):
        off = simulate(plant, lqr, x0, span, params=small, substeps=False, **kw)
    assert off.diverged
    # with them it is stable; the fast modes' transient is not resolved
    # (error 0.12 at the first sample, as the docs say), and once it has
    # decayed the run is as accurate as the slow dynamics allow: against an
    # adaptive run of the same plant, after t = 0.1 s (100/ρ), measured
    # 2.5e-8; bound 1e-6 on O(1) states
    ad = simulate(plant, lqr, x0, on.time, method="rkmk853", rtol=1e-10,
                  atol=1e-12, params=small)
    late = on.time >= 0.1
    assert np.abs(on.states - ad.states)[:, late].max() <= 1e-6


def test_a_studys_grid_covers_its_fastest_trials(case, monkeypatch):
    # a study runs its trials in batches on one grid: the plan covers the
    # trials whose closed loop is fastest (here the smallest inertia: at
    # dt = 0.01 the nominal loop is just inside the bound, the 0.6 J trial
    # needs every step split)
    from ltvgeo import monte_carlo
    from ltvgeo.simulate import substeps as ss

    plant, lqr, x0, _ = case
    params = [{"J": plant.params["J"] * s} for s in (0.6, 1.0, 1.4)]
    X0 = np.stack([x0] * 3)
    mc = monte_carlo(plant, lqr, X0, params=params, dt=0.01, progress=False)
    assert list(mc.outcome) == ["converged"] * 3
    singles = [simulate(plant, lqr, x0, dt=0.01, params=p).final_errors()
               for p in params]
    # the fastest trial's single run has the study's grid: equal (4 eps);
    # the others' single runs have grids of their own (9 and 8 sub-steps
    # instead of 208): they agree to the fixed step's accuracy (measured
    # 2.8e-5 relative at most; bound 1e-4)
    eps = np.finfo(float).eps
    for key, v in singles[0].items():
        assert mc.final_errors[key][0] == pytest.approx(v, rel=4 * eps, abs=0)
    for k in (1, 2):
        for key, v in singles[k].items():
            assert mc.final_errors[key][k] == pytest.approx(v, rel=1e-4, abs=0)
    # with the plan's own parameters alone the fastest trial diverges
    monkeypatch.setattr(ss, "MEMBER_WORST", 0)
    nominal = monte_carlo(plant, lqr, X0, params=params, dt=0.01, progress=False)
    assert nominal.outcome[0] == "diverged"
