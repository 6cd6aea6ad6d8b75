"""Plants: parameters and constructor arguments refused by name."""

import numpy as np
import pytest

import ltvgeo
from ltvgeo import (
    S2,
    ManifoldSystem,
    Pendulum3D,
    ProductSpace,
    QuadrotorLoad,
    SphericalPendulum,
)

from .conftest import refused

BAD_SCALAR = [  # (value, exception) for a positive physical constant
    (-1.0, ValueError), (0.0, ValueError), (np.nan, ValueError), (np.inf, ValueError),
    ("abc", TypeError), (None, TypeError), (1j, TypeError), ([1.0], TypeError),
]
SCALARS = [(Pendulum3D, "m"), (Pendulum3D, "g"), (SphericalPendulum, "m"),
           (SphericalPendulum, "l"), (SphericalPendulum, "g"), (QuadrotorLoad, "mQ"),
           (QuadrotorLoad, "mL"), (QuadrotorLoad, "L"), (QuadrotorLoad, "g")]


@pytest.mark.parametrize("cls, name", SCALARS,
                         ids=[f"{c.__name__}-{n}" for c, n in SCALARS])
@pytest.mark.parametrize("value, exc", BAD_SCALAR,
                         ids=["neg", "zero", "nan", "inf", "str", "none", "complex",
                              "list"])
def test_bad_physical_constant(cls, name, value, exc):
    if name == "g" and value == 0.0:
        assert cls(g=0.0).params["g"] == 0.0  # no gravity is a valid plant
        return
    refused(exc, rf"\b{name}\b", cls, **{name: value})


@pytest.mark.parametrize("cls, name", SCALARS,
                         ids=[f"{c.__name__}-{n}" for c, n in SCALARS])
def test_numpy_scalars_accepted(cls, name):
    plant = cls(**{name: np.float32(2.0)})
    assert isinstance(plant, ManifoldSystem)


@pytest.mark.parametrize("cls", [Pendulum3D, QuadrotorLoad])
@pytest.mark.parametrize("J, exc", [
    (np.diag([1.0, -1.0, 1.0]), ValueError), (np.ones((3, 3)), ValueError),
    ([[1, 2, 0], [0, 1, 0], [0, 0, 1]], ValueError), (np.full(3, np.nan), ValueError),
    ("abc", TypeError), (np.ones(2), ValueError), (np.eye(3) * 1j, TypeError),
], ids=["indefinite", "singular", "asymmetric", "nan", "str", "short", "complex"])
def test_bad_inertia(cls, J, exc):
    refused(exc, r"\bJ\b", cls, J=J)


@pytest.mark.parametrize("rho, exc", [(np.ones(2), ValueError), ("a", TypeError),
                                      ([np.nan, 0, 0], ValueError)])
def test_bad_rho(rho, exc):
    refused(exc, "rho", Pendulum3D, rho=rho)


@pytest.mark.parametrize("cls", [Pendulum3D, SphericalPendulum, QuadrotorLoad])
def test_bad_name_and_keyword(cls):
    refused(TypeError, "name", cls, name=3)
    refused(TypeError, "bogus", cls, bogus=1)


def _acc(t, x, u, params):
    return np.zeros(3)


SPACE = ProductSpace([S2("q")])


@pytest.mark.parametrize("kw, exc, arg", [
    (dict(inputs=2.5), TypeError, "inputs"),
    (dict(inputs=-1), ValueError, "inputs"),
    (dict(inputs=[1, 2]), TypeError, "inputs"),
    (dict(inputs=None), TypeError, "inputs"),
    (dict(accelerations="f"), TypeError, "accelerations"),
    (dict(space="q"), TypeError, "space"),
    (dict(params=[1, 2]), TypeError, "params"),
    (dict(name=3), TypeError, "name"),
    (dict(vectorized="yes"), TypeError, "vectorized"),
    (dict(bogus=1), TypeError, "bogus"),
])
def test_manifold_system_arguments(kw, exc, arg):
    args = dict(space=SPACE, accelerations=_acc, inputs=3)
    args.update(kw)
    refused(exc, arg, ManifoldSystem, **args)


def test_manifold_system_numpy_integer_inputs():
    assert ManifoldSystem(SPACE, _acc, np.int64(3)).ninputs == 3


@pytest.mark.parametrize("value, exc", [(-1.0, ValueError), ("abc", TypeError),
                                        (np.nan, ValueError), (1j, TypeError)])
def test_check_params(p3d, value, exc):
    # the validator simulate, monte_carlo and acceleration_function use
    refused(exc, r"\bm\b", p3d.plant.check_params, {"m": value})


def test_check_params_unknown_key_and_kind(p3d):
    refused(ValueError, "bogus", p3d.plant.check_params, {"bogus": 1.0})
    refused(TypeError, "params", p3d.plant.check_params, [("m", 1.0)])
    refused(ValueError, r"\bm\b", p3d.plant.acceleration_function, {"m": -1.0})


@pytest.mark.parametrize("x, u, exc, arg", [
    (np.ones(5), np.zeros(3), ValueError, r"\bx\b"),
    ("abc", np.zeros(3), TypeError, r"\bx\b"),
    (None, np.zeros(3), TypeError, r"\bx\b"),
    ("x0", np.zeros(2), ValueError, r"\bu\b"),
    ("x0", "abc", TypeError, r"\bu\b"),
    ("x0", np.array([np.nan, 0, 0]), ValueError, r"\bu\b"),
])
def test_vector_field_arguments(p3d, x, u, exc, arg):
    x = p3d.x0 if isinstance(x, str) and x == "x0" else x
    refused(exc, arg, p3d.plant.vector_field, 0.0, x, u)


def test_user_accelerations_of_wrong_shape():
    bad = ManifoldSystem(SPACE, lambda t, x, u, p: np.zeros(2), 3)
    x = np.r_[0, 0, 1.0, 0, 0, 0]
    refused(ValueError, "accelerations", bad.vector_field, 0.0, x, np.zeros(3))
    assert ltvgeo.ManifoldSystem is ManifoldSystem
