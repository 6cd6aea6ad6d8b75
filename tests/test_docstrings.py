"""Docstring policy (like python-control's): public names are documented.

For every public name of ltvgeo -- the package namespace, ``ltvgeo.systems``
and the ``__all__`` of every public submodule (so modules merged later are
covered without editing this file) -- numpydoc's validator must find

* a docstring with a one-line summary (GL08, SS01),
* every signature parameter documented and no documented parameter missing
  from the signature (PR01, PR02) -- for dataclasses, fields documented
  under Attributes count,
* a Returns (or Yields) section when the function returns a value (RT01,
  YD01).

Public methods of ltvgeo's classes are held to the same rules. A second test
checks the other half of the policy: unknown keyword arguments raise
``TypeError`` instead of being swallowed.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil

import pytest

import ltvgeo

numpydoc_validate = pytest.importorskip(
    "numpydoc.validate",
    reason="numpydoc is needed for the docstring policy tests "
    "(install it with: python -m pip install '.[test]')",
)
from numpydoc.docscrape import get_doc_object  # noqa: E402

#: numpydoc error codes enforced (see ``numpydoc.validate.ERROR_MSGS``)
CHECKED = ("GL08", "SS01", "PR01", "PR02", "RT01", "YD01")

#: modules whose import needs an optional dependency, and that dependency
OPTIONAL = {"ltvgeo.testing.strategies": "hypothesis"}


def _public_modules():
    """``ltvgeo`` and its importable public submodules (no ``_private``)."""
    mods = [ltvgeo]
    for info in pkgutil.walk_packages(ltvgeo.__path__, prefix="ltvgeo."):
        parts = info.name.split(".")
        if any(p.startswith("_") for p in parts):  # _private, __main__
            continue
        if info.name in OPTIONAL:
            try:
                importlib.import_module(OPTIONAL[info.name])
            except ImportError:
                continue
        mods.append(importlib.import_module(info.name))
    return mods


def _exported(module):
    names = getattr(module, "__all__", None)
    if names is None:  # the package namespace: everything not private
        names = [n for n in dir(module) if not n.startswith("_")]
    for name in names:
        obj = getattr(module, name)
        if inspect.ismodule(obj) or not callable(obj):
            continue  # submodules are walked separately; constants have no signature
        yield f"{module.__name__}.{name}", obj


def _own_methods(cls):
    """Public methods that ltvgeo defines on ``cls`` (not inherited ones).

    An override without a docstring of its own inherits the documented
    base method's docstring (as ``inspect.getdoc`` and Sphinx do) and is not
    checked again.
    """
    for name, attr in vars(cls).items():
        if name.startswith("_"):
            continue
        if isinstance(attr, (staticmethod, classmethod)):
            attr = attr.__func__
        if not inspect.isfunction(attr):
            continue
        if attr.__doc__ is None and any(
            getattr(getattr(base, name, None), "__doc__", None)
            for base in cls.__mro__[1:]
        ):
            continue
        yield name, getattr(cls, name)


def _collect():
    seen = {}
    for module in _public_modules():
        for qualname, obj in _exported(module):
            if not getattr(obj, "__module__", "").startswith("ltvgeo"):
                continue  # re-exported third-party names are not ours to check
            if id(obj) in seen:
                continue
            seen[id(obj)] = (qualname, obj)
            if inspect.isclass(obj):
                for klass in obj.__mro__:
                    if not klass.__module__.startswith("ltvgeo"):
                        continue
                    for name, meth in _own_methods(klass):
                        key = id(vars(klass)[name])
                        if key not in seen:
                            seen[key] = (f"{qualname}.{name}", meth)
    return sorted(seen.values(), key=lambda item: item[0])


PUBLIC = _collect()

#: Known failures in modules owned by other work in progress, keyed by where
#: the object is defined (``module.qualname``), whatever name exports it.
#: (non-strict xfail; delete an entry when its docstring is fixed)
PENDING: dict[str, str] = {
}


def _defined_at(obj):
    return f"{getattr(obj, '__module__', '')}.{getattr(obj, '__qualname__', '')}"


def _param(name, obj):
    marks = ()
    where = _defined_at(obj)
    if where in PENDING:
        marks = pytest.mark.xfail(
            reason=f"docstring of {where} pending in {PENDING[where]}", strict=False)
    return pytest.param(obj, id=name, marks=marks)


class _Validator(numpydoc_validate.Validator):
    """numpydoc's validator, for objects whose source is unavailable.

    Functions made at run time (e.g. hypothesis ``@composite`` strategies)
    have no source to scan for ``return``; they are taken to return something,
    so that they need a Returns section.
    """

    def __init__(self, obj_name):
        super().__init__(get_doc_object(obj_name))

    @property
    def method_returns_something(self):
        try:
            inspect.getsource(self.obj)
        except (OSError, TypeError):
            return True
        return super().method_returns_something


def _names(section):
    """Documented names of a numpydoc section (``"Q, R, Qf : ndarray"`` → 3)."""
    return {n.strip().lstrip("*") for item in section for n in item.name.split(",")}


def _dataclass_missing(obj):
    """Constructor arguments of a dataclass documented in neither Parameters
    nor Attributes (a dataclass's fields *are* its attributes)."""
    doc = get_doc_object(obj)
    documented = _names(doc["Parameters"]) | _names(doc["Attributes"])
    params = [n.lstrip("*") for n in inspect.signature(obj).parameters]
    return sorted(set(params) - documented)


def _errors(obj):
    report = numpydoc_validate.validate(obj, validator_cls=_Validator)
    errors = [(code, msg) for code, msg in report["errors"] if code in CHECKED]
    if inspect.isclass(obj) and dataclasses.is_dataclass(obj):
        errors = [(c, m) for c, m in errors if c != "PR01"]
        missing = _dataclass_missing(obj)
        if missing:
            errors.append(("PR01", f"Parameters {missing} not documented "
                                   "(in Parameters or Attributes)"))
    return errors


@pytest.mark.parametrize("obj", [_param(n, o) for n, o in PUBLIC])
def test_docstring(obj):
    errors = _errors(obj)
    assert not errors, "\n".join(f"{code}: {msg}" for code, msg in errors)


def test_policy_covers_the_api():
    """The walk finds the contract's names (a silent empty list would pass)."""
    names = {n.rsplit(".", 1)[-1] for n, _ in PUBLIC}
    for name in ("hat", "ProductSpace", "ManifoldSystem", "LTVSystem", "ltvsys",
                 "variation_linearize", "verify_linearization", "Pendulum3D",
                 "SphericalPendulum", "QuadrotorLoad", "Reference",
                 "taylor_coefficients", "assert_on_manifold"):
        assert name in names


# ---------------------------------------------------------------------------
# Unknown keyword arguments raise TypeError (python-control policy): a typo in
# an option name must not be silently ignored.


def _pendulum_case():
    import numpy as np

    plant = ltvgeo.Pendulum3D()

    def attitude(t):
        return ltvgeo.so3_exp(np.stack([0 * t, 0 * t, 0.5 * t], axis=-1))

    ref = plant.reference(attitude, (0.0, 1.0))
    return plant, ref


def _keyword_calls():
    """(name, thunk taking the bogus keyword dict) for the main public API."""
    import numpy as np

    plant, ref = _pendulum_case()
    ltv = ltvgeo.variation_linearize(plant, ref)
    space = plant.space
    x = ref.state(0.0)
    calls = {
        "hat": lambda kw: ltvgeo.hat(np.ones(3), **kw),
        "so3_exp": lambda kw: ltvgeo.so3_exp(np.ones(3), **kw),
        "so3_log": lambda kw: ltvgeo.so3_log(np.eye(3), **kw),
        "Euclidean": lambda kw: ltvgeo.Euclidean("x", **kw),
        "S2": lambda kw: ltvgeo.S2("q", **kw),
        "SO3": lambda kw: ltvgeo.SO3("R", **kw),
        "ProductSpace": lambda kw: ltvgeo.ProductSpace([ltvgeo.SO3("R")], **kw),
        "ProductSpace.error": lambda kw: space.error(x, x, **kw),
        "ProductSpace.retract": lambda kw: space.retract(x, np.zeros(6), **kw),
        "ManifoldSystem": lambda kw: ltvgeo.ManifoldSystem(
            space, lambda t, x, u, p: u, inputs=3, **kw),
        "Pendulum3D": lambda kw: ltvgeo.Pendulum3D(**kw),
        "SphericalPendulum": lambda kw: ltvgeo.SphericalPendulum(**kw),
        "QuadrotorLoad": lambda kw: ltvgeo.QuadrotorLoad(**kw),
        "Pendulum3D.reference": lambda kw: plant.reference(
            lambda t: np.broadcast_to(np.eye(3), np.shape(t) + (3, 3)), (0, 1), **kw),
        "Reference": lambda kw: ltvgeo.Reference(ref.state, ref.input, (0, 1), **kw),
        "ltvsys": lambda kw: ltvgeo.ltvsys(np.eye(2), np.ones((2, 1)), **kw),
        "variation_linearize": lambda kw: ltvgeo.variation_linearize(plant, ref, **kw),
        "verify_linearization": lambda kw: ltvgeo.verify_linearization(
            plant, ref, **kw),
        "taylor_coefficients": lambda kw: ltvgeo.taylor_coefficients(
            np.sin, 0.0, 2, **kw),
    }
    # modules landing later: checked as soon as they are on main
    optional = {
        "ltv_ctrb": lambda kw: ltvgeo.ltv_ctrb(ltv, 0.5, **kw),
        "constrained_controllability": lambda kw: ltvgeo.constrained_controllability(
            ltv, 0.5, **kw),
        "finite_horizon_lqr": lambda kw: ltvgeo.finite_horizon_lqr(
            ltv, np.eye(6), np.eye(3), np.eye(6), **kw),
        "simulate": lambda kw: ltvgeo.simulate(
            plant, lambda t, x: ref.input(t), x, (0.0, 0.1), **kw),
        "ctrb_gramian": lambda kw: ltvgeo.ctrb_gramian(ltv, 0.0, 0.5, **kw),
        "waypoint_trajectory": lambda kw: ltvgeo.waypoint_trajectory(
            [0.0, 1.0, 2.0], [[0.0, 0, 0], [1, 0, 0], [1, 1, 0]], **kw),
    }
    for name, call in optional.items():
        if hasattr(ltvgeo, name):
            calls[name] = call
    if hasattr(ltvgeo, "finite_horizon_lqr"):
        lqr = ltvgeo.finite_horizon_lqr(ltv, np.eye(6), np.eye(3), np.eye(6),
                                        rtol=1e-4)
        calls["FiniteHorizonLQR.controller"] = lambda kw: lqr.controller(**kw)
        if hasattr(ltvgeo, "create_tvlqr_iosystem"):
            calls["create_tvlqr_iosystem"] = lambda kw: ltvgeo.create_tvlqr_iosystem(
                plant, lqr, **kw)
    return calls


_KEYWORD_NAMES = [
    "hat", "so3_exp", "so3_log", "Euclidean", "S2", "SO3", "ProductSpace",
    "ProductSpace.error", "ProductSpace.retract", "ManifoldSystem", "Pendulum3D",
    "SphericalPendulum", "QuadrotorLoad", "Pendulum3D.reference", "Reference",
    "ltvsys", "variation_linearize", "verify_linearization", "taylor_coefficients",
    "ltv_ctrb", "constrained_controllability", "finite_horizon_lqr", "simulate",
    "ctrb_gramian", "waypoint_trajectory", "FiniteHorizonLQR.controller",
    "create_tvlqr_iosystem",
]


@pytest.fixture(scope="module")
def keyword_calls():
    return _keyword_calls()


@pytest.mark.parametrize("name", _KEYWORD_NAMES)
def test_unknown_keyword_raises_type_error(name, keyword_calls):
    if name not in keyword_calls:
        pytest.skip(f"ltvgeo.{name} is not on this branch yet")
    call = keyword_calls[name]
    call({})  # the call itself is valid ...
    with pytest.raises(TypeError, match="no_such_option|unexpected keyword|unrecog"):
        call({"no_such_option": 1})  # ... and a misspelt option is refused


def test_policy_catches_bad_docstrings():
    """The checker fails on what it should fail on (and names the problem)."""

    def undocumented(x, y=1):
        """Do something.

        Parameters
        ----------
        x : float
            Documented.
        z : int
            Not in the signature.
        """
        return x

    codes = dict(_errors(undocumented))
    assert "'y'" in codes["PR01"] and "'z'" in codes["PR02"] and "RT01" in codes

    @dataclasses.dataclass
    class Fields:
        """Fields half documented.

        Attributes
        ----------
        a : float
            Documented as an attribute.
        """

        a: float
        b: float = 0.0

    assert dict(_errors(Fields)) == {
        "PR01": "Parameters ['b'] not documented (in Parameters or Attributes)"}
