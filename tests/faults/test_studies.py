"""monte_carlo, sample_states, region_of_attraction: bad input refused by
name before any trial runs."""

import numpy as np
import pytest

from ltvgeo import monte_carlo, region_of_attraction, sample_states

from .conftest import finite, refused


@pytest.fixture(scope="module")
def X0(p3d):
    return np.stack([p3d.x0, p3d.x0])


def mc(p, X0, **kw):
    kw.setdefault("progress", False)
    kw.setdefault("dt", 0.01)
    return monte_carlo(p.plant, p.lqr, X0, **kw)


@pytest.mark.parametrize("kw, exc, arg", [
    (dict(params=[{"m": -1.0}, {"m": 1.0}]), ValueError, r"\bm\b"),
    (dict(params=[{"m": 1.0}]), ValueError, "params"),
    (dict(params="abc"), TypeError, "params"),
    (dict(params=[{"m": "a"}, {"m": 1.0}]), TypeError, r"\bm\b"),
    (dict(engine="bogus"), ValueError, "engine"),
    (dict(engine=3), TypeError, "engine"),
    (dict(chunk_size=0), ValueError, "chunk_size"),
    (dict(chunk_size=2.5), TypeError, "chunk_size"),
    (dict(seed=-1), ValueError, "seed"),
    (dict(seed="a"), TypeError, "seed"),
    (dict(tol={"psi_R": -1.0}), ValueError, "psi_R|tol"),
    (dict(tol={"bogus": 1.0}), ValueError, "bogus"),
    (dict(tol="a"), TypeError, "tol"),
    (dict(progress="yes"), TypeError, "progress"),
    (dict(save_every=0), ValueError, "save_every"),
    (dict(disturbance="abc"), TypeError, "disturbance"),
    (dict(measurement_noise=-1.0), ValueError, "measurement_noise"),
    (dict(dt=-1.0), ValueError, r"\bdt\b"),
    (dict(method="bogus"), ValueError, "method"),
    (dict(bogus=1), TypeError, "bogus"),
])
def test_monte_carlo_options(p3d, X0, kw, exc, arg):
    refused(exc, arg, mc, p3d, X0, **kw)


@pytest.mark.parametrize("states, exc", [
    ("abc", TypeError), (np.ones((2, 5)), ValueError), (np.zeros((0, 12)), ValueError),
    (np.full((2, 12), np.nan), ValueError), (np.ones((2, 12)), ValueError),
])
def test_monte_carlo_initial_states(p3d, states, exc):
    refused(exc, "initial_states|x0", mc, p3d, states)


def test_monte_carlo_plant_mismatch(p3d, sph, X0):
    refused(ValueError, "controller|lqr|plant", monte_carlo, p3d.plant, sph.lqr, X0,
            progress=False, dt=0.01)


@pytest.mark.parametrize("kw, exc, arg", [
    (dict(n=0), ValueError, r"\bn\b"), (dict(n=2.5), TypeError, r"\bn\b"),
    (dict(n="3"), TypeError, r"\bn\b"),
    (dict(scale={"R": -1.0}), ValueError, r"\bR\b|scale"),
    (dict(scale={"bogus": 1.0}), ValueError, "bogus"),
    (dict(scale="a"), TypeError, "scale"),
    (dict(scale={"R": "a"}), TypeError, r"\bR\b|scale"),
    (dict(scale={"R": np.nan}), ValueError, r"\bR\b|scale"),
    (dict(seed=-1), ValueError, "seed"),
    (dict(around=np.ones(12)), ValueError, "around"),
    (dict(around="abc"), TypeError, "around"),
])
def test_sample_states(p3d, kw, exc, arg):
    args = dict(around=p3d.ref.state(0.0), n=3, scale={"R": 0.5})
    args.update(kw)
    refused(exc, arg, sample_states, p3d.plant, args["around"], args["n"],
            args["scale"], **({"seed": kw["seed"]} if "seed" in kw else {}))


def test_sample_states_source(p3d):
    refused(TypeError, "source|space|plant", sample_states, "abc",
            p3d.ref.state(0.0), 3, {"R": 0.5})


def test_sample_states_numpy_scalars_accepted(p3d):
    X = sample_states(p3d.plant, p3d.ref.state(0.0), np.int64(3),
                      {"R": np.float32(0.5)}, seed=np.int64(1))
    finite(X)
    assert X.shape == (3, 12)


@pytest.mark.parametrize("kw, exc, arg", [
    (dict(radius=-1.0), ValueError, "radius"), (dict(radius="a"), TypeError, "radius"),
    (dict(resolution=0.0), ValueError, "resolution"),
    (dict(resolution=5.0), ValueError, "resolution"),
    (dict(points=0), ValueError, "points"), (dict(points=2.5), TypeError, "points"),
    (dict(max_rounds=0), ValueError, "max_rounds"),
    (dict(levels=[0.5, -0.2]), ValueError, "levels"),
    (dict(progress="yes"), TypeError, "progress"),
])
def test_region_of_attraction_options(p3d, kw, exc, arg):
    refused(exc, arg, region_of_attraction, p3d.plant, p3d.lqr, np.eye(6)[:1],
            dt=0.01, **kw)


@pytest.mark.parametrize("directions, exc", [
    ("abc", TypeError), (np.ones((1, 4)), ValueError), (np.zeros((1, 6)), ValueError),
    (np.full((1, 6), np.nan), ValueError), (np.zeros((0, 6)), ValueError),
])
def test_region_of_attraction_directions(p3d, directions, exc):
    refused(exc, "directions", region_of_attraction, p3d.plant, p3d.lqr, directions,
            dt=0.01)
