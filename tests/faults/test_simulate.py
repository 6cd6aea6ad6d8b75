"""simulate and its options: bad input refused by name before computing;
faults during a run reported, not raised obscurely (issue 13)."""

import warnings

import numpy as np
import pytest

import ltvgeo
from ltvgeo import SO3, ManifoldSystem, ProductSpace, simulate

from .conftest import refused


def run(p, **kw):
    kw.setdefault("dt", 0.01)
    return simulate(p.plant, p.lqr, p.x0, **kw)


@pytest.mark.parametrize("params, exc, arg", [
    ({"m": -1.0}, ValueError, r"\bm\b"),
    ({"m": "abc"}, TypeError, r"\bm\b"),
    ({"m": np.nan}, ValueError, r"\bm\b"),
    ({"J": -np.eye(3)}, ValueError, r"\bJ\b"),
    ({"bogus": 1.0}, ValueError, "bogus"),
    ([1, 2], TypeError, "params"),
    ("m=1", TypeError, "params"),
])
def test_bad_params(p3d, params, exc, arg):
    refused(exc, arg, run, p3d, params=params)


def test_numpy_scalar_params_accepted(p3d):
    r = run(p3d, params={"m": np.float32(0.3)})
    assert np.isfinite(r.states).all()


@pytest.mark.parametrize("kw, exc, arg", [
    (dict(dt=-0.01), ValueError, r"\bdt\b"), (dict(dt=0.0), ValueError, r"\bdt\b"),
    (dict(dt="a"), TypeError, r"\bdt\b"), (dict(dt=np.nan), ValueError, r"\bdt\b"),
    (dict(dt=100.0), ValueError, r"\bdt\b"),
    (dict(method="bogus"), ValueError, "method"), (dict(method=3), TypeError, "method"),
    (dict(rtol=1e-20, method="rkmk853"), ValueError, "rtol"),
    (dict(rtol=-1.0, method="rkmk853"), ValueError, "rtol"),
    (dict(atol=-1.0, method="rkmk853"), ValueError, "atol"),
    (dict(max_steps=0), ValueError, "max_steps"),
    (dict(max_steps=2.5), TypeError, "max_steps"),
    (dict(max_error=-1.0), ValueError, "max_error"),
    (dict(save_every=0), ValueError, "save_every"),
    (dict(convention="bogus"), ValueError, "convention"),
    (dict(x0_tol=-1.0), ValueError, "x0_tol"),
    (dict(x0_tol="a"), TypeError, "x0_tol"),
    (dict(progress="yes"), TypeError, "progress"),
    (dict(vectorized="yes"), TypeError, "vectorized"),
    (dict(seed=-1), ValueError, "seed"), (dict(seed="a"), TypeError, "seed"),
    (dict(input_limits=(np.ones(3), -np.ones(3))), ValueError, "input_limits"),
    (dict(input_limits=(np.ones(2), np.ones(2))), ValueError, "input_limits"),
    (dict(input_limits="abc"), TypeError, "input_limits"),
    (dict(disturbance="abc"), TypeError, "disturbance"),
    (dict(measurement_noise=-0.1), ValueError, "measurement_noise"),
    (dict(measurement_noise=np.ones(5)), ValueError, "measurement_noise"),
    (dict(sample_time=-0.1), ValueError, "sample_time"),
    (dict(reference_dt=-0.1), ValueError, "reference_dt"),
    (dict(t_eval=[0.5, 0.2], method="rkmk853"), ValueError, "t_eval"),
    (dict(t_span=(1.0, 0.0)), ValueError, "t_span"),
    (dict(t_span=(0.0, 5.0)), ValueError, "t_span"),
    (dict(t_span="ab"), TypeError, "t_span"),
    (dict(bogus=1), TypeError, "bogus"),
])
def test_bad_options(p3d, kw, exc, arg):
    refused(exc, arg, run, p3d, **kw)


@pytest.mark.parametrize("x0, exc, arg", [
    ("abc", TypeError, "x0"), (None, TypeError, "x0"),
    (np.ones(5), ValueError, "x0"), (np.full(12, np.nan), ValueError, "x0"),
    (np.r_[2 * np.eye(3).ravel(), np.zeros(3)], ValueError, "x0"),
    (np.r_[np.diag([1.0, 1, -1]).ravel(), np.zeros(3)], ValueError, "x0"),
    (np.zeros((0, 12)), ValueError, "x0"),
    (np.ones(12) * 1j, TypeError, "x0"),
])
def test_bad_initial_state(p3d, x0, exc, arg):
    refused(exc, arg, simulate, p3d.plant, p3d.lqr, x0, dt=0.01)


@pytest.mark.parametrize("plant, controller, exc, arg", [
    ("x", "lqr", TypeError, "plant"),
    (None, "lqr", TypeError, "plant"),
    ("plant", "x", TypeError, "controller"),
    ("plant", 3.0, TypeError, "controller"),
])
def test_bad_plant_or_controller(p3d, plant, controller, exc, arg):
    plant = p3d.plant if plant == "plant" else plant
    controller = p3d.lqr if controller == "lqr" else controller
    refused(exc, arg, simulate, plant, controller, p3d.x0, dt=0.01)


def test_plant_and_lqr_of_another_plant(p3d, sph):
    # a Pendulum3D with a spherical-pendulum LQR: both sides named
    err = refused(ValueError, "controller|lqr|plant", simulate, p3d.plant, sph.lqr,
                  p3d.x0, dt=0.01)
    assert "6" in str(err) and "12" in str(err)


def test_reference_of_another_plant(p3d, quad):
    # a 24-state reference for a 12-state plant, named with both sizes
    err = refused(ValueError, "reference", simulate, p3d.plant, p3d.lqr, p3d.x0,
                  reference=quad.ref, dt=0.01)
    assert "24" in str(err) and "12" in str(err)


def test_callable_controller_of_the_wrong_size(p3d):
    refused(ValueError, "controller", simulate, p3d.plant,
            lambda t, x: np.zeros(2), p3d.x0, t_span=(0.0, 0.2), dt=0.01)


def test_callable_controller_returning_nan_is_a_divergence(p3d):
    r = simulate(p3d.plant, lambda t, x: np.full(3, np.nan), p3d.x0,
                 t_span=(0.0, 0.2), dt=0.01)
    assert r.diverged and r.diverged_cause


def test_dt_beyond_the_closed_loop_time_scale_warns(p3d):
    # without sub-steps; with them (the default) the steps are split instead
    with pytest.warns(UserWarning, match="dt"):
        run(p3d, dt=0.5, substeps=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = run(p3d, dt=0.5)
    assert r.stats["substeps_from"] == r.time[0] and r.stats["nsubsteps"] > 0


def test_short_dt_does_not_warn(p3d):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        run(p3d, dt=0.01)


def _overflowing_plant():
    space = ProductSpace([SO3("R")])

    def acc(t, x, u, params):
        return np.full(3, 1e200) * (1 + t) ** 400

    return ManifoldSystem(space, acc, 3)


@pytest.mark.parametrize("method", ["rk4", "rkmk4", "rkmk853"])
def test_overflowing_accelerations_are_reported(method):
    plant = _overflowing_plant()
    x0 = np.r_[np.eye(3).ravel(), np.zeros(3)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        r = simulate(plant, lambda t, x: np.zeros(3), x0, t_span=(0.0, 1.0),
                     dt=0.01, method=method)
    assert r.diverged, method
    assert np.isfinite(r.diverged_time) and r.diverged_cause


def test_bounded_non_converging_run_says_so(p3d):
    # 1.5 rad off on a 1 s horizon: bounded (Ψ_R 0.93 -> 0.20), not converged
    x0 = p3d.plant.space.retract(p3d.ref.state(0.0), np.r_[1.5, 0, 0, 0, 0, 0])
    r = simulate(p3d.plant, p3d.lqr, x0, dt=0.01)
    assert not r.diverged and r.outcome() == "not converged"
    assert "outcome: not converged" in str(r)
    assert r.metrics["psi_R"][-1] > ltvgeo.CONVERGED_TOL["psi_R"]


def test_six_state_plant_with_a_twelve_state_reference(p3d, sph):
    err = refused(ValueError, "reference", simulate, sph.plant, sph.lqr, sph.x0,
                  reference=p3d.ref, dt=0.01)
    assert "12" in str(err) and "6" in str(err)
