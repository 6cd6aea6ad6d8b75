"""finite_horizon_lqr, FiniteHorizonLQR and its controllers: bad input refused
by name; budgets instead of hangs (issue 13)."""

import time

import numpy as np
import pytest

import ltvgeo
from ltvgeo import create_tvlqr_iosystem, finite_horizon_lqr
from ltvgeo.testing import assert_gain_table_equal

from .conftest import finite, refused


def _weights(p):
    return np.eye(p.n), np.eye(p.m), np.eye(p.n)


@pytest.mark.parametrize("which", ["Q", "R", "Qf"])
@pytest.mark.parametrize("kind, exc", [
    ("complex", TypeError), ("nan", ValueError), ("inf", ValueError),
    ("str", TypeError), ("none", TypeError), ("asym", ValueError),
    ("negative", ValueError), ("shape", ValueError), ("ragged", TypeError),
])
def test_bad_weight(p3d, which, kind, exc):
    n = p3d.m if which == "R" else p3d.n
    I = np.eye(n)  # noqa: E741
    A = I.copy()
    A[0, -1] = 0.5
    value = {"complex": I * (1 + 1j), "nan": I * np.nan, "inf": np.diag(
        [np.inf] + [1.0] * (n - 1)), "str": "abc", "none": None, "asym": A,
        "negative": -I, "shape": np.eye(n + 1), "ragged": [[1.0], [1.0, 2.0]]}[kind]
    Q, R, Qf = _weights(p3d)
    kw = {**dict(Q=Q, R=R, Qf=Qf), which: value}
    refused(exc, rf"\b{which}\b", finite_horizon_lqr, p3d.ltv, kw["Q"], kw["R"],
            kw["Qf"], progress=False)


def test_singular_R(p3d):
    Q, _, Qf = _weights(p3d)
    refused(ValueError, r"\bR\b", finite_horizon_lqr, p3d.ltv, Q, np.zeros((3, 3)), Qf)


@pytest.mark.parametrize("scale", [(1e300, 1.0), (1.0, 1e-300)],
                         ids=["Q=1e300", "R=1e-300"])
def test_extreme_weights_finish_or_refuse_clearly(p3d, scale):
    Q, R, Qf = _weights(p3d)
    try:
        lqr = finite_horizon_lqr(p3d.ltv, scale[0] * Q, scale[1] * R, Qf, rtol=1e-6,
                                 progress=False)
    except (ValueError, RuntimeError) as err:  # RuntimeError: documented budget
        assert "t must be finite" not in str(err)
        assert "inf intervals" not in str(err) and " 0 s " not in str(err), str(err)
        assert "Q" in str(err) and "R" in str(err), str(err)
    else:
        finite(lqr.K(0.5))


@pytest.mark.parametrize("ltv, exc", [(None, TypeError), ("ltv", TypeError),
                                      (3.0, TypeError)])
def test_not_a_model(p3d, ltv, exc):
    refused(exc, "ltv", finite_horizon_lqr, ltv, *_weights(p3d))


def test_plant_instead_of_model(p3d):
    refused(TypeError, "ltv", finite_horizon_lqr, p3d.plant, *_weights(p3d))


@pytest.mark.parametrize("kw, exc, arg", [
    (dict(rtol=1e-16), ValueError, "rtol"), (dict(rtol=1e-14), ValueError, "rtol"),
    (dict(rtol=0.0), ValueError, "rtol"), (dict(rtol=1.5), ValueError, "rtol"),
    (dict(rtol="a"), TypeError, "rtol"), (dict(rtol=np.nan), ValueError, "rtol"),
    (dict(atol=-1.0), ValueError, "atol"), (dict(atol="a"), TypeError, "atol"),
    (dict(coordinates=3), TypeError, "coordinates"),
    (dict(max_nodes=2.5), TypeError, "max_nodes"),
    (dict(max_nodes=0), ValueError, "max_nodes"),
    (dict(max_nodes=20), ValueError, "max_nodes"),
    (dict(method="bogus"), ValueError, "method"), (dict(method=3), TypeError, "method"),
    (dict(integrator="bogus"), ValueError, "integrator"),
    (dict(coordinates="half"), ValueError, "coordinates"),
    (dict(extrapolate="wrap"), ValueError, "extrapolate"),
    (dict(allow_indefinite="yes"), TypeError, "allow_indefinite"),
    (dict(progress="yes"), TypeError, "progress"),
    (dict(tabulate=1), TypeError, "tabulate"),
    (dict(timepts=[0.0, 0.5, 0.2, 1.0]), ValueError, "timepts"),
    (dict(timepts=[0.0, 2.0]), ValueError, "timepts"),
    (dict(timepts=[0.0, np.nan, 1.0]), ValueError, "timepts"),
    (dict(timepts="abc"), TypeError, "timepts"),
    (dict(bogus=1), TypeError, "bogus"),
])
def test_bad_options(p3d, kw, exc, arg):
    refused(exc, arg, finite_horizon_lqr, p3d.ltv, *_weights(p3d), **kw)


def test_rtol_bound_is_quick_and_says_why(p3d):
    t0 = time.perf_counter()
    err = refused(ValueError, "rtol", finite_horizon_lqr, p3d.ltv, *_weights(p3d),
                  rtol=1e-16)
    assert time.perf_counter() - t0 < 5.0  # refused up front, not after refining
    assert "round-off" in str(err) or "deliver" in str(err) or ">=" in str(err)


def _jump():
    """A model with a jump in A at t = 0.5037 (not smooth: no table, no
    error control converges there)."""
    return ltvgeo.ltvsys(
        lambda t: np.where(np.asarray(t)[..., None, None] > 0.5037, 3.0, -3.0),
        lambda t: np.ones(np.shape(t) + (1, 1)), t_span=(0.0, 1.0))


def test_node_budget_names_the_interval():
    err = refused(RuntimeError, "max_nodes", finite_horizon_lqr, _jump(), 1.0, 1.0,
                  1.0, rtol=1e-10, max_nodes=300, progress=False, tabulate=False)
    lo, hi = (float(v) for v in str(err).split("[")[1].split("]")[0].split(","))
    assert lo <= 0.5037 <= hi  # the interval where it ran out holds the jump


def test_first_grid_beyond_the_budget():
    refused(RuntimeError, "max_nodes", finite_horizon_lqr, _jump(), 1.0, 1.0, 1.0,
            rtol=1e-10, max_nodes=100, progress=False, tabulate=False)


def test_non_smooth_model_is_named_not_a_hang():
    t0 = time.perf_counter()
    err = refused(ValueError, "not smooth", finite_horizon_lqr, _jump(), 1.0, 1.0,
                  1.0, rtol=1e-10, progress=False)
    assert "0.5036" in str(err) or "0.5037" in str(err)
    assert time.perf_counter() - t0 < 5.0  # was an endless refinement


@pytest.mark.parametrize("kw", [dict(rtol=np.float32(1e-6)),
                                dict(rtol=np.float64(1e-6)),
                                dict(max_nodes=np.int64(100000)),
                                dict(rtol=np.array(1e-6))])
def test_numpy_scalars_accepted(p3d, kw):
    lqr = finite_horizon_lqr(p3d.ltv, *_weights(p3d), progress=False,
                             **{"rtol": 1e-6, **kw})
    finite(lqr.K(0.5))


# ----------------------------------------------------------------------
# the table
# ----------------------------------------------------------------------
@pytest.mark.parametrize("method", ["K", "S"])
@pytest.mark.parametrize("t, exc", [("a", TypeError), (np.nan, ValueError),
                                    (5.0, ValueError), (-1.0, ValueError),
                                    (None, TypeError), (1j, TypeError)])
def test_table_times(p3d, method, t, exc):
    refused(exc, r"\bt\b", getattr(p3d.lqr, method), t)


@pytest.mark.parametrize("s, exc", [(np.ones(4), ValueError), ("a", TypeError),
                                    (np.full(6, np.nan), ValueError)])
def test_cost_to_go_state(p3d, s, exc):
    refused(exc, r"\bs\b", p3d.lqr.cost_to_go, 0.5, s)


@pytest.mark.parametrize("kw, exc, arg", [
    (dict(reference="x"), TypeError, "reference"),
    (dict(reference=3.0), TypeError, "reference"),
    (dict(plant="x"), TypeError, "plant"),
    (dict(name=3), TypeError, "name"),
])
def test_controller_arguments(p3d, kw, exc, arg):
    refused(exc, arg, p3d.lqr.controller, **kw)


def test_controller_of_another_plant(p3d, sph):
    # a 3D-pendulum plant with a spherical-pendulum LQR: both sides named
    err = refused(ValueError, "plant|state", sph.lqr.controller, p3d.plant)
    assert "pendulum3d" in str(err) or "R[" in str(err) or "12" in str(err)


def test_controller_reference_of_another_plant(p3d, quad):
    refused(ValueError, "reference", p3d.lqr.controller, p3d.plant, quad.ref)


@pytest.mark.parametrize("which", ["plant", "lqr", "reference"])
def test_create_tvlqr_iosystem_arguments(p3d, which):
    args = dict(plant=p3d.plant, lqr=p3d.lqr, reference=None)
    args[which] = "x"
    refused(TypeError, which, create_tvlqr_iosystem, args["plant"], args["lqr"],
            args["reference"])


def test_create_tvlqr_iosystem_mismatch(p3d, sph):
    refused(ValueError, "plant|state", create_tvlqr_iosystem, p3d.plant, sph.lqr)
    refused(ValueError, "reference", create_tvlqr_iosystem, p3d.plant, p3d.lqr,
            sph.ref)


@pytest.mark.parametrize("kw, exc, arg", [
    (dict(rate=-1.0), ValueError, "rate"), (dict(rate="a"), TypeError, "rate"),
    (dict(rate=1e12), ValueError, "rate"), (dict(rate=np.nan), ValueError, "rate"),
    (dict(rate=100.0, format="xml"), ValueError, "format"),
    (dict(rate=100.0, interpolation="spline"), ValueError, "interpolation"),
    (dict(rate=100.0, ctype="int"), ValueError, "ctype"),
    (dict(rate=100.0, prefix="1bad name"), ValueError, "prefix"),
])
def test_export(p3d, tmp_path, kw, exc, arg):
    refused(exc, arg, p3d.lqr.export, str(tmp_path / "k.h"), **kw)


@pytest.mark.parametrize("b, kw, exc, arg", [
    ("x", {}, TypeError, r"\bb\b|FiniteHorizonLQR"),
    (None, {}, TypeError, r"\bb\b|FiniteHorizonLQR"),
    ("same", dict(rtol=-1.0), ValueError, "rtol"),
    ("same", dict(atol="a"), TypeError, "atol"),
])
def test_assert_gain_table_equal_arguments(p3d, b, kw, exc, arg):
    b = p3d.lqr if isinstance(b, str) and b == "same" else b
    refused(exc, arg, assert_gain_table_equal, p3d.lqr, b, **kw)


def test_assert_gain_table_equal_first_argument(p3d):
    refused(TypeError, r"\ba\b|FiniteHorizonLQR", assert_gain_table_equal, "x", p3d.lqr)
    assert isinstance(p3d.lqr, ltvgeo.FiniteHorizonLQR)
