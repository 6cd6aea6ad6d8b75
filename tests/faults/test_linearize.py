"""Linearization, LTV systems and controllability: bad input refused by name."""

import numpy as np
import pytest

import ltvgeo
from ltvgeo import (
    S2,
    SO3,
    ManifoldSystem,
    ProductSpace,
    constrained_controllability,
    ctrb_gramian,
    ltv_ctrb,
    ltvsys,
    reduced_ltv,
    s2_nullspace_basis,
    variation_linearize,
    variation_matrices,
    verify_linearization,
)

from .conftest import finite, refused


@pytest.mark.parametrize("plant, ref, exc, arg", [
    ("space", "ref", TypeError, "plant"),
    ("plant", "x", TypeError, "ref"),
    ("plant", None, TypeError, "ref"),
    (None, "ref", TypeError, "plant"),
    ("plant", 3.0, TypeError, "ref"),
])
def test_variation_linearize_arguments(p3d, plant, ref, exc, arg):
    plant = {"space": p3d.plant.space, "plant": p3d.plant}.get(plant, plant)
    ref = p3d.ref if ref == "ref" else ref
    refused(exc, arg, variation_linearize, plant, ref)


def test_variation_linearize_method(p3d):
    refused(ValueError, "method", variation_linearize, p3d.plant, p3d.ref, "bogus")
    refused(TypeError, "method", variation_linearize, p3d.plant, p3d.ref, 3)
    refused(TypeError, "check", variation_linearize, p3d.plant, p3d.ref, check="no")


def test_reference_of_another_plant(p3d, sph):
    err = refused(ValueError, "ref|reference", variation_linearize, sph.plant, p3d.ref)
    assert "12" in str(err) and "6" in str(err)


def _nan_plant():
    space = ProductSpace([SO3("R")])

    def acc(t, x, u, params):
        return np.full(3, np.nan) * x[0] + u

    return ManifoldSystem(space, acc, 3)


def test_nan_accelerations_named_as_nan(p3d):
    plant = _nan_plant()
    ref = ltvgeo.Reference(lambda t: p3d.ref.state(t), lambda t: np.zeros(
        np.shape(t) + (3,)), (0.0, 1.0))
    err = refused(ValueError, "NaN|nan|finite", variation_linearize, plant, ref)
    assert "analytic" not in str(err), str(err)
    assert "accelerations" in str(err)


@pytest.mark.parametrize("args, exc, arg", [
    (("xd", np.zeros(2)), ValueError, "u_d"),
    (("xd", "abc"), TypeError, "u_d"),
    ((np.ones(12), "ud"), ValueError, "x_d"),
    ((np.full(12, np.nan), "ud"), ValueError, "x_d"),
    (("abc", "ud"), TypeError, "x_d"),
    (("xd", "ud", np.nan), ValueError, r"\bt\b"),
])
def test_variation_matrices(p3d, args, exc, arg):
    xd, ud = p3d.ref.state(0.0), p3d.ref.input(0.0)
    named = {"xd": xd, "ud": ud}
    args = tuple(named[a] if isinstance(a, str) and a in named else a for a in args)
    refused(exc, arg, variation_matrices, p3d.plant, *args)


@pytest.mark.parametrize("kw, exc, arg", [
    (dict(s0=np.ones(4)), ValueError, "s0"),
    (dict(s0="abc"), TypeError, "s0"),
    (dict(s0=np.full(6, np.nan)), ValueError, "s0"),
    (dict(s0=np.zeros(6)), ValueError, "s0"),
    (dict(du=np.ones(5)), ValueError, "du"),
    (dict(eps=(1e-3,)), ValueError, "eps"),
    (dict(eps=(-1e-3, 1e-2)), ValueError, "eps"),
    (dict(eps="abc"), TypeError, "eps"),
    (dict(horizon=-1.0), ValueError, "horizon"),
    (dict(horizon=100.0), ValueError, "horizon"),
    (dict(times=[5.0]), ValueError, "times"),
    (dict(seed=2.5), TypeError, "seed"),
    (dict(slope_tol=-0.1), ValueError, "slope_tol"),
    (dict(match_tol="a"), TypeError, "match_tol"),
    (dict(rtol=0.0), ValueError, "rtol"),
    (dict(ltv="x"), TypeError, "ltv"),
    (dict(bogus=1), TypeError, "bogus"),
])
def test_verify_linearization_arguments(sph, kw, exc, arg):
    refused(exc, arg, verify_linearization, sph.plant, sph.ref, **kw)


def test_s0_along_the_constraint_normal_is_refused(sph):
    # an s0 in the row space of C has no component on N(C): no direction left
    C = sph.ltv.constraint(0.0)
    refused(ValueError, "s0", verify_linearization, sph.plant, sph.ref,
            s0=C[0] + C[1], horizon=0.2)


# ----------------------------------------------------------------------
# LTV systems
# ----------------------------------------------------------------------
A2 = np.array([[0.0, 1.0], [0.0, 0.0]])
B2 = np.array([[0.0], [1.0]])


@pytest.mark.parametrize("args, kw, exc, arg", [
    (("abc", B2), {}, TypeError, r"\bA\b"),
    ((A2, "abc"), {}, TypeError, r"\bB\b"),
    ((np.ones((2, 3)), B2), {}, ValueError, r"\bA\b"),
    ((A2, np.ones((3, 1))), {}, ValueError, r"\bB\b"),
    ((A2 * np.nan, B2), {}, ValueError, r"\bA\b"),
    ((A2 * 1j, B2), {}, TypeError, r"\bA\b"),
    ((A2, B2), dict(t_span=(1.0, 0.0)), ValueError, "t_span"),
    ((A2, B2, np.ones((1, 3))), {}, ValueError, "constraint"),
    ((np.stack([A2] * 3), np.stack([B2] * 3)), dict(timepts=[0.0, 2.0, 1.0]),
     ValueError, "timepts"),
    ((np.stack([A2] * 3), np.stack([B2] * 3)), dict(timepts=[0.0, 1.0]),
     ValueError, "timepts|A"),
    ((A2, B2), dict(states=3), TypeError, "states"),
    ((A2, B2), dict(inputs=["a", "b"]), ValueError, "inputs"),
    ((A2, B2), dict(name=3), TypeError, "name"),
])
def test_ltvsys(args, kw, exc, arg):
    refused(exc, arg, ltvsys, *args, **kw)


def test_ltv_callable_returning_nan_named_with_the_time():
    sys = ltvsys(lambda t: np.full((2, 2), np.nan), B2, t_span=(0.0, 1.0))
    err = refused(ValueError, r"\bA\b", sys.A, 0.5)
    assert "0.5" in str(err)


@pytest.mark.parametrize("method", ["A", "B", "constraint", "at"])
@pytest.mark.parametrize("t, exc", [(5.0, ValueError), (np.nan, ValueError),
                                    ("a", TypeError)])
def test_ltv_evaluation_times(p3d, method, t, exc):
    refused(exc, r"\bt\b", getattr(p3d.ltv, method), t)


@pytest.mark.parametrize("t", [np.float32(0.5), np.array(0.5), np.int64(0)])
def test_ltv_numpy_times_accepted(p3d, t):
    finite(p3d.ltv.A(t))


# ----------------------------------------------------------------------
# controllability
# ----------------------------------------------------------------------
@pytest.mark.parametrize("fn", [ltv_ctrb, constrained_controllability])
@pytest.mark.parametrize("kw, exc, arg", [
    (dict(t=5.0), ValueError, r"\bt\b"),
    (dict(t="a"), TypeError, r"\bt\b"),
    (dict(t=np.nan), ValueError, r"\bt\b"),
    (dict(order=1000), ValueError, "order"),
    (dict(order=-1), ValueError, "order"),
    (dict(order=2.5), TypeError, "order"),
    (dict(sign=0), ValueError, "sign"),
    (dict(rtol=-1.0), ValueError, "rtol"),
    (dict(timescale=0.0), ValueError, "timescale"),
    (dict(radius=-1.0), ValueError, "radius"),
    (dict(stop="no"), TypeError, "stop"),
    (dict(bogus=1), TypeError, "bogus"),
])
def test_ctrb_arguments(sph, fn, kw, exc, arg):
    kw = dict(kw)
    t = kw.pop("t", 0.5)
    err = refused(exc, arg, fn, sph.ltv, t, **kw)
    assert "radius=" not in str(err) or arg == "radius"


def test_ctrb_ltv_type():
    refused(TypeError, "ltv", ltv_ctrb, "ltv", 0.0)
    refused(TypeError, "ltv", constrained_controllability, None, 0.0)


@pytest.mark.parametrize("t0, t1, exc, arg", [
    (1.0, 0.0, ValueError, "t1"), (0.0, 5.0, ValueError, "t1"),
    ("a", 1.0, TypeError, "t0"), (0.0, np.nan, ValueError, "t1"),
])
def test_ctrb_gramian(sph, t0, t1, exc, arg):
    refused(exc, arg, ctrb_gramian, sph.ltv, t0, t1)


@pytest.mark.parametrize("q_d, omega_d, exc, arg", [
    ([0, 0, 2.0], [1.0, 0, 0], ValueError, "q_d"),
    ([0, 0, 1.0], [0, 0, 1.0], ValueError, "omega_d"),
    ("abc", [1.0, 0, 0], TypeError, "q_d"),
    ([0, 0, 1.0], [np.nan, 0, 0], ValueError, "omega_d"),
])
def test_s2_nullspace_basis(q_d, omega_d, exc, arg):
    refused(exc, arg, s2_nullspace_basis, q_d, omega_d)


@pytest.mark.parametrize("kw, exc, arg", [
    (dict(N0=np.ones((6, 2))), ValueError, "N0"), (dict(rtol=-1.0), ValueError, "rtol"),
    (dict(name=3), TypeError, "name"),
])
def test_reduced_ltv(sph, kw, exc, arg):
    refused(exc, arg, reduced_ltv, sph.ltv, **kw)


def test_reduced_ltv_type():
    refused(TypeError, "ltv", reduced_ltv, "ltv")
    assert S2 and SO3
