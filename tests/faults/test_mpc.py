"""variation_mpc, discrete TV-LQR and rotor limits: bad input refused by
name before any QP is built."""

import numpy as np
import pytest

pytest.importorskip("osqp")

from ltvgeo import (  # noqa: E402
    discrete_tvlqr,
    rotor_thrust_limits,
    variation_mpc,
    zoh_discretize,
)
from ltvgeo.mpc import rotor_thrusts  # noqa: E402

from .conftest import finite, refused  # noqa: E402


def mpc(p, **kw):
    args = dict(Q=np.eye(p.n), R=np.eye(p.m), horizon=5, dt=0.05)
    args.update(kw)
    return variation_mpc(p.plant, p.ref, args.pop("Q"), args.pop("R"),
                         args.pop("horizon"), args.pop("dt"), **args)


@pytest.mark.parametrize("kw, exc, arg", [
    (dict(horizon=0), ValueError, "horizon"), (dict(horizon=2.5), TypeError, "horizon"),
    (dict(horizon="5"), TypeError, "horizon"), (dict(horizon=10**7), ValueError,
                                                 "horizon"),
    (dict(dt=-0.05), ValueError, r"\bdt\b"), (dict(dt=0.0), ValueError, r"\bdt\b"),
    (dict(dt="a"), TypeError, r"\bdt\b"), (dict(dt=5.0), ValueError, r"\bdt\b"),
    (dict(Q=-np.eye(6)), ValueError, r"\bQ\b"), (dict(Q=np.eye(6) * 1j), TypeError,
                                                 r"\bQ\b"),
    (dict(R=np.zeros((3, 3))), ValueError, r"\bR\b"),
    (dict(R="a"), TypeError, r"\bR\b"),
    (dict(Qf=np.eye(5)), ValueError, "Qf"),
    (dict(input_bounds=(2.0, -2.0)), ValueError, "input_bounds"),
    (dict(input_bounds="abc"), TypeError, "input_bounds"),
    (dict(input_bounds=(np.ones(2), np.ones(2))), ValueError, "input_bounds"),
    (dict(state_bounds="abc"), TypeError, "state_bounds"),
    (dict(terminal="bogus"), ValueError, "terminal"),
    (dict(solver="bogus"), ValueError, "solver"),
    (dict(convention="bogus"), ValueError, "convention"),
    (dict(solver_options="a"), TypeError, "solver_options"),
    (dict(warm_start="yes"), TypeError, "warm_start"),
    (dict(ltv="x"), TypeError, "ltv"),
    (dict(bogus=1), TypeError, "bogus"),
])
def test_variation_mpc_arguments(p3d, kw, exc, arg):
    refused(exc, arg, mpc, p3d, **kw)


def test_variation_mpc_plant_and_reference(p3d, sph):
    refused(TypeError, "plant", variation_mpc, "x", p3d.ref, np.eye(6), np.eye(3), 5,
            0.05)
    refused(TypeError, "ref", variation_mpc, p3d.plant, "x", np.eye(6), np.eye(3), 5,
            0.05)
    refused(ValueError, "ref|reference", variation_mpc, p3d.plant, sph.ref, np.eye(6),
            np.eye(3), 5, 0.05)


@pytest.fixture(scope="module")
def controller(p3d):
    return mpc(p3d)


@pytest.mark.parametrize("t, x, exc, arg", [
    (0.0, np.ones(5), ValueError, r"\bx\b"), (0.0, "abc", TypeError, r"\bx\b"),
    (0.0, np.full(12, np.nan), ValueError, r"\bx\b"),
    (0.0, np.r_[2 * np.eye(3).ravel(), np.zeros(3)], ValueError, r"\bx\b"),
    (np.nan, "x0", ValueError, r"\bt\b"), ("a", "x0", TypeError, r"\bt\b"),
    (5.0, "x0", ValueError, r"\bt\b"),
])
def test_mpc_call(p3d, controller, t, x, exc, arg):
    x = p3d.x0 if isinstance(x, str) and x == "x0" else x
    refused(exc, arg, controller, t, x)


def test_mpc_call_on_the_reference_is_finite(p3d, controller):
    finite(controller(0.0, p3d.ref.state(0.0)))


@pytest.mark.parametrize("kw, exc, arg", [
    (dict(dt=-0.1), ValueError, r"\bdt\b"), (dict(dt="a"), TypeError, r"\bdt\b"),
    (dict(coordinates="half"), ValueError, "coordinates"),
    (dict(convention="bogus"), ValueError, "convention"),
    (dict(Q=np.eye(5)), ValueError, r"\bQ\b"),
    (dict(bogus=1), TypeError, "bogus"),
])
def test_discrete_tvlqr(p3d, kw, exc, arg):
    args = dict(Q=np.eye(6), R=np.eye(3), Qf=np.eye(6), dt=0.05)
    args.update(kw)
    refused(exc, arg, discrete_tvlqr, p3d.ltv, args.pop("Q"), args.pop("R"),
            args.pop("Qf"), args.pop("dt"), **args)


@pytest.mark.parametrize("timepts, exc", [
    ([0.0, 0.5, 0.2], ValueError), ("abc", TypeError), ([0.0, 5.0], ValueError),
    ([0.0, np.nan], ValueError), ([0.5], ValueError),
])
def test_zoh_discretize(p3d, timepts, exc):
    refused(exc, "timepts", zoh_discretize, p3d.ltv, timepts)


@pytest.mark.parametrize("kw, exc, arg", [
    (dict(f_max=-1.0), ValueError, "f_max"), (dict(f_max="a"), TypeError, "f_max"),
    (dict(f_max=1.0, f_min=2.0), ValueError, "f_min|f_max"),
    (dict(f_max=np.ones(3)), ValueError, "f_max"),
    (dict(f_max=1.0, arm_length=0.0), ValueError, "arm_length"),
    (dict(f_max=1.0, torque_coefficient=-1.0), ValueError, "torque_coefficient"),
    (dict(f_max=np.nan), ValueError, "f_max"),
])
def test_rotor_thrust_limits(kw, exc, arg):
    refused(exc, arg, rotor_thrust_limits, **kw)


@pytest.mark.parametrize("u, exc", [(np.ones(3), ValueError), ("abc", TypeError),
                                    (np.full(4, np.nan), ValueError)])
def test_rotor_thrusts(u, exc):
    refused(exc, r"\bu\b", rotor_thrusts, u)
