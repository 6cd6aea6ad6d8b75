"""Bad input to the LQR entry points: each gets a clear TypeError or
ValueError naming the argument (issue 13), and the solver's budgets
(rtol range, max_nodes) and progress report."""

import types

import numpy as np
import pytest

from ltvgeo.lqr import (
    FiniteHorizonLQR,
    create_tvlqr_iosystem,
    finite_horizon_lqr,
)
from ltvgeo.ltv import ltvsys
from ltvgeo.testing import assert_gain_table_equal

from ._lqr_problems import exact_problem, random_problem


@pytest.fixture(scope="module")
def small():
    return random_problem(1)


@pytest.fixture(scope="module")
def table(small):
    sys, Q, R, Qf = small
    return finite_horizon_lqr(sys, Q, R, Qf, rtol=1e-6)


# ----------------------------------------------------------------------
# weights
# ----------------------------------------------------------------------
@pytest.mark.parametrize("which, value, err, match", [
    ("Q", np.array([[1.0, 0.5, 0], [0, 1, 0], [0, 0, 1]]), ValueError,
     "Q must be symmetric"),
    ("Q", -np.eye(3), ValueError, "Q must be symmetric positive semidefinite"),
    ("Qf", np.diag([1.0, -1.0, 1.0]), ValueError, "Qf must be symmetric positive"),
    ("R", np.diag([1.0, 0.0]), ValueError, "R must be symmetric positive definite"),
    ("R", np.eye(3), ValueError, r"R must have shape \(2, 2\)"),
    ("Q", np.eye(2), ValueError, r"Q must have shape \(3, 3\)"),
    ("Qf", np.full((3, 3), np.nan), ValueError, "Qf must be finite"),
    ("Q", "abc", TypeError, "Q must be a real array"),
    ("Q", np.eye(3) * (1 + 1j), TypeError, "Q must be real, got complex"),
    ("R", [[1.0, 0.0], [0.0, 1j]], TypeError, "R must be real"),
    ("Qf", None, TypeError, "Qf must be a real array"),
])
def test_bad_weights(small, which, value, err, match):
    sys, Q, R, Qf = small
    kw = {"Q": Q, "R": R, "Qf": Qf, which: value}
    with pytest.raises(err, match=match):
        finite_horizon_lqr(sys, kw["Q"], kw["R"], kw["Qf"])


def test_extreme_weight_scales(small):
    # weights scaled together do not change the gains (S scales with them)
    sys, Q, R, Qf = small
    ref = finite_horizon_lqr(sys, Q, R, Qf, rtol=1e-6)
    big = finite_horizon_lqr(sys, 1e300 * Q, 1e300 * R, 1e300 * Qf, rtol=1e-6)
    assert np.abs(big.K_table - ref.K(big.timepts)).max() <= 1e-9 * np.abs(
        ref.K_table).max()
    # a problem whose time scale is 1e-150 s cannot be solved on a grid: a
    # clear error, not "t must be finite"
    for kw in ({"Q": 1e300 * np.eye(3)}, {"R": 1e-300 * np.eye(2)}):
        args = {"Q": Q, "R": R, "Qf": Qf, **kw}
        with pytest.raises(RuntimeError, match=r"time scales overflow.*Hamiltonian"
                                               r".*Q/R"):
            finite_horizon_lqr(sys, args["Q"], args["R"], args["Qf"])
    with pytest.raises(ValueError, match="R⁻¹ overflows"):
        finite_horizon_lqr(sys, Q, 1e-320 * np.eye(2), Qf)


# ----------------------------------------------------------------------
# the model, the grid and the options
# ----------------------------------------------------------------------
@pytest.mark.parametrize("ltv", [None, "ltv", 3.0, np.eye(3),
                                 types.SimpleNamespace(A=1, B=2)])
def test_not_an_ltv_model(small, ltv):
    _, Q, R, Qf = small
    with pytest.raises(TypeError, match="ltv must be an LTVSystem"):
        finite_horizon_lqr(ltv, Q, R, Qf)


@pytest.mark.parametrize("timepts, err, match", [
    ([0.0, 1.0, 1.0, 2.0], ValueError, "strictly increasing"),
    ([0.0, 2.0, 1.0], ValueError, "strictly increasing"),
    ([0.0, np.nan, 2.0], ValueError, "timepts must be finite"),
    ([0.0, 1.0, 3.0], ValueError, "must lie in ltv.t_span"),
    ([1.0], ValueError, "at least 2"),
    ("abc", TypeError, "timepts must be a real array"),
])
def test_bad_timepts(small, timepts, err, match):
    sys, Q, R, Qf = small
    with pytest.raises(err, match=match):
        finite_horizon_lqr(sys, Q, R, Qf, timepts)


@pytest.mark.parametrize("kw, err, match", [
    (dict(method="euler"), ValueError, "method must be one of"),
    (dict(method=3), TypeError, "method must be one of"),
    (dict(extrapolate="linear"), ValueError, "extrapolate must be one of"),
    (dict(integrator="euler"), ValueError, "integrator must be one of"),
    (dict(rtol=0.0), ValueError, r"rtol must lie in \[1e-12, 0.01\]"),
    (dict(rtol=1e-16), ValueError, "double precision"),
    (dict(rtol=0.5), ValueError, "asymptotic"),
    (dict(rtol="tight"), TypeError, "rtol must be a real number"),
    (dict(rtol=np.nan), ValueError, "rtol must be a finite"),
    (dict(max_nodes=10), ValueError, "max_nodes must be an integer >= 33"),
    (dict(max_nodes=1e5), TypeError, "max_nodes must be an integer"),
    (dict(progress="yes"), TypeError, "progress must be True or False"),
    (dict(allow_indefinite=1), TypeError, "allow_indefinite must be True"),
    (dict(atol=-1.0, method="solve_ivp"), ValueError, "atol must lie in"),
    (dict(bogus=1), TypeError, "bogus"),
])
def test_bad_options(small, kw, err, match):
    sys, Q, R, Qf = small
    with pytest.raises(err, match=match):
        finite_horizon_lqr(sys, Q, R, Qf, **kw)


def test_numpy_scalars_accepted(small):
    sys, Q, R, Qf = small
    lqr = finite_horizon_lqr(sys, Q, R, Qf, rtol=np.float32(1e-6),
                             max_nodes=np.int64(50_000), progress=np.bool_(False))
    assert lqr.info["error_estimate"] <= 1e-6


def test_bad_horizon_and_model(small):
    sys, Q, R, Qf = small
    duck = types.SimpleNamespace(nstates=3, ninputs=2, t_span=(1.0, 1.0),
                                 A=sys.A, B=sys.B)
    with pytest.raises(ValueError, match="positive length"):
        finite_horizon_lqr(duck, Q, R, Qf)
    with pytest.raises(ValueError, match="unbounded"):
        finite_horizon_lqr(ltvsys(np.eye(3), np.ones((3, 2))), Q, R, Qf)
    wrong = types.SimpleNamespace(nstates=3, ninputs=2, t_span=(0.0, 1.0),
                                  A=lambda t: np.zeros((len(t), 2, 2)), B=sys.B)
    with pytest.raises(ValueError, match="ltv.A/ltv.B must return"):
        finite_horizon_lqr(wrong, Q, R, Qf)
    nan = types.SimpleNamespace(nstates=3, ninputs=2, t_span=(0.0, 1.0),
                                A=lambda t: np.where(np.asarray(t)[:, None, None]
                                                     > 0.5, np.nan, sys.A(t)),
                                B=sys.B)
    with pytest.raises(ValueError, match=r"not finite at t = 0\.5"):
        finite_horizon_lqr(nan, Q, R, Qf)


# ----------------------------------------------------------------------
# budgets and progress
# ----------------------------------------------------------------------
def test_node_budget_names_the_interval():
    # a model with a jump at t = 1.3: the error control refines there
    # (measured: 1777 nodes after 8 passes without a budget; the quintic
    # table's h⁶ law splits less per pass than the cubic's h⁴ did) until the
    # budget runs out
    sys, Q, R, Qf = random_problem(3)
    jump = types.SimpleNamespace(
        nstates=3, ninputs=2, t_span=(0.0, 2.0), B=sys.B,
        A=lambda t: sys.A(t) + 3.0 * np.sign(np.asarray(t) - 1.3)[:, None, None]
        * np.eye(3))
    with pytest.raises(RuntimeError, match=r"ran out of nodes.*max_nodes = 1000"
                                           r".*largest in \[1\.[23]") as info:
        finite_horizon_lqr(jump, Q, R, Qf, max_nodes=1000)
    lo, hi = (float(v) for v in str(info.value).split("largest in [")[1]
              .split("]")[0].split(","))
    assert lo <= 1.3 <= hi


def test_progress_bar_on_long_solves(monkeypatch, capsys):
    import ltvgeo.lqr.api as api

    sys, Q, R, Qf, _ = exact_problem(0)
    monkeypatch.setattr(api, "PROGRESS_DELAY", 0.0)  # "long" = any solve here
    finite_horizon_lqr(sys, Q, R, Qf, rtol=1e-6)
    err = capsys.readouterr().err
    assert "finite_horizon_lqr" in err and "interval" in err
    finite_horizon_lqr(sys, Q, R, Qf, rtol=1e-6, progress=False)
    assert capsys.readouterr().err == ""
    monkeypatch.setattr(api, "PROGRESS_DELAY", 2.0)  # the default: short solves
    finite_horizon_lqr(sys, Q, R, Qf, rtol=1e-6)     # print nothing
    assert capsys.readouterr().err == ""


# ----------------------------------------------------------------------
# the table and the controller
# ----------------------------------------------------------------------
@pytest.mark.parametrize("t, err, match", [
    ("a", TypeError, "t must be a real array"),
    (1 + 1j, TypeError, "t must be real"),
    (np.nan, ValueError, "t must be finite"),
    (np.ones((2, 2)), ValueError, "t must have 0 or 1"),
    (None, TypeError, "t must be a real array"),
])
def test_bad_times(table, t, err, match):
    for f in (table.K, table.S):
        with pytest.raises(err, match=match):
            f(t)
    with pytest.raises(ValueError, match="s must have shape"):
        table.cost_to_go(0.5, np.ones(4))


def test_bad_table_construction(table):
    tb = table
    args = [tb.timepts, tb.S_table, tb.dS_table, tb.K_table, tb.dK_table, tb.Q,
            tb.R, tb.Qf]
    bad = list(args)
    bad[3] = tb.K_table + 1j
    with pytest.raises(TypeError, match="K must be real"):
        FiniteHorizonLQR(*bad)
    bad = list(args)
    bad[1] = tb.S_table[:-1]
    with pytest.raises(ValueError, match="S must have shape"):
        FiniteHorizonLQR(*bad)
    with pytest.raises(ValueError, match="coordinates must be one of"):
        FiniteHorizonLQR(*args, coordinates="z")
    with pytest.raises(ValueError, match="state_labels must be 3 strings"):
        FiniteHorizonLQR(*args, state_labels=["a"])


def test_controller_and_iosystem_check_the_plant(table):
    from ltvgeo import SphericalPendulum, variation_linearize
    from ltvgeo.systems import Pendulum3D

    sp = SphericalPendulum()
    c = np.cos(np.pi / 6)
    ref = sp.reference(lambda t: 5 * np.stack([c * np.cos(t), c * np.sin(t),
                                               0.5 + 0 * t], -1), (0.0, 1.0))
    ltv = variation_linearize(sp, ref, method="analytic")
    lqr = finite_horizon_lqr(ltv, np.eye(6), np.eye(3), np.eye(6), rtol=1e-6)
    p3 = Pendulum3D()  # 6 error states and 3 inputs too, but other names
    with pytest.raises(ValueError, match=r"plant 'pendulum3d' has the error "
                                         r"states \['eta\[0\]'.*gain table has 6 "
                                         r"states \['xi\[0\]'"):
        create_tvlqr_iosystem(p3, lqr)
    with pytest.raises(ValueError, match="plant 'pendulum3d'"):
        lqr.controller(p3, ref)
    # a table of another size: both sides named
    with pytest.raises(ValueError, match=r"has 6 error states and 3 inputs.*"
                                         r"gain table has 3 states"):
        create_tvlqr_iosystem(sp, table)
    with pytest.raises(TypeError, match="lqr must be a FiniteHorizonLQR"):
        create_tvlqr_iosystem(sp, "gains.npz")
    with pytest.raises(TypeError, match="plant must be a ManifoldSystem"):
        create_tvlqr_iosystem("plant", lqr)
    with pytest.raises(TypeError, match="reference must have state"):
        lqr.controller(sp, reference="x")


def test_assert_gain_table_equal_type_errors(table):
    with pytest.raises(TypeError, match="b must be a gain table"):
        assert_gain_table_equal(table, "x")
    with pytest.raises(TypeError, match="a must be a gain table"):
        assert_gain_table_equal(None, table)
    with pytest.raises(TypeError, match="rtol must be a real number"):
        assert_gain_table_equal(table, table, rtol="1")
    assert_gain_table_equal(table, table)
