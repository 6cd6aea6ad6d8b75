"""Plants on product manifolds as python-control nonlinear I/O systems.

A :class:`ManifoldSystem` is the components' kinematics plus the user's
accelerations; integrators get a fast callable for the accelerations from
:meth:`ManifoldSystem.acceleration_function` (parameters merged and checked
once) and the maps from the plant's :class:`~ltvgeo.ProductSpace`.
"""

from __future__ import annotations

import numbers
from collections.abc import Callable, Mapping, Sequence
from typing import Any, ClassVar

import control
import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _checks as ck
from .spaces import ProductSpace

__all__ = ["ManifoldSystem"]


class ManifoldSystem(control.NonlinearIOSystem):
    """Second-order mechanical system on a product of ℝⁿ, S² and SO(3).

    The state is the flattened product state (see :class:`ProductSpace`);
    its update function is the components' kinematics (ẋ = v, q̇ = ω × q,
    Ṙ = RΩ̂) followed by the stacked velocity derivatives returned by
    ``accelerations(t, x, u, params)`` (v̇, ω̇, Ω̇ in component order, the
    paper's Section III). The outputs are the full state.

    Parameters
    ----------
    space : ProductSpace
        Configuration space.
    accelerations : callable
        ``accelerations(t, x, u, params) -> array (nvel,)``. For automatic
        linearization it must be an analytic numpy expression of ``x`` and
        ``u`` (sums, products, dot, cross, matrix products, division, sqrt of
        ``x @ x`` — not ``abs`` or ``np.linalg.norm``), so that it can be
        evaluated at complex arguments.
    inputs : int or sequence of str
        Number of inputs or their names.
    params : dict, optional
        Default parameters passed to ``accelerations``.
    name : str, optional
        System name.
    vectorized : bool, optional
        Set if ``accelerations`` accepts a leading batch axis (``t`` of shape
        (...), ``x`` (..., nstates), ``u`` (..., ninputs), returning
        (..., nvel)); batched evaluations then take one call.
    **kwargs
        Passed to :class:`control.NonlinearIOSystem` (e.g. ``dt``).

    Examples
    --------
    A free rigid body on SO(3) with a body moment input:

    >>> space = ProductSpace([SO3("R")])
    >>> J = np.diag([1.0, 2.0, 3.0])
    >>> def acc(t, x, u, params):
    ...     W = x[9:12]
    ...     return np.linalg.solve(J, u - np.cross(W, J @ W))
    >>> body = ManifoldSystem(space, acc, inputs=["M[0]", "M[1]", "M[2]"])
    >>> body.nstates, body.ninputs
    (12, 3)
    """

    #: Validators of the known parameters, ``name -> validator(value, label)``
    #: returning the checked value; subclasses with physical parameters set
    #: it (the paper's plants use their constructor checks), so that
    #: :meth:`check_params` refuses unknown names and bad values.
    param_validators: ClassVar[dict[str, Callable[[Any, str], Any]]] = {}

    def __init__(
        self,
        space: ProductSpace,
        accelerations: Callable[..., ArrayLike],
        inputs: int | Sequence[str],
        params: dict[str, Any] | None = None,
        name: str | None = None,
        *,
        vectorized: bool = False,
        **kwargs,
    ):
        if not isinstance(space, ProductSpace):
            raise TypeError(
                f"space must be a ProductSpace, got {type(space).__name__}"
            )
        ck.function(accelerations, "accelerations", "accelerations(t, x, u, params)")
        inputs = _input_names(inputs)
        if params is not None and not isinstance(params, dict):
            raise TypeError(f"params must be a dict, got {type(params).__name__}")
        ck.text(name, "name", allow_none=True)
        self.space = space
        self._accelerations = accelerations
        self.vectorized = ck.boolean(vectorized, "vectorized")
        super().__init__(
            self._update,
            None,
            params=params,
            inputs=list(inputs),
            states=space.state_labels,
            outputs=space.state_labels,
            name=name,
            **kwargs,
        )

    # ------------------------------------------------------------------
    def check_params(self, params: Mapping[str, Any] | None,
                     name: str = "params") -> dict[str, Any]:
        """Check parameter overrides and return them as a dict.

        ``params`` must be a mapping with string keys. Plants that declare
        :attr:`param_validators` (the paper's systems) also refuse unknown
        names and check every value as their constructor does (e.g. a
        negative or non-numeric mass).

        Parameters
        ----------
        params : mapping or None
            Overrides of the plant's parameters.
        name : str, optional
            Argument name used in messages (``""``: name the parameters
            alone, as constructors do).

        Returns
        -------
        dict
            The checked (converted) overrides; empty for ``None``.

        Raises
        ------
        TypeError
            Not a mapping, a non-string key, or a value of the wrong kind.
        ValueError
            An unknown parameter or a value out of range.

        Examples
        --------
        >>> from ltvgeo import SphericalPendulum
        >>> SphericalPendulum().check_params({"m": 2})
        {'m': 2.0}
        """
        if params is None:
            return {}
        if not isinstance(params, Mapping):
            raise TypeError(f"{name} must be a dict of parameter values, got "
                            f"{type(params).__name__}")
        out = {}
        known = self.param_validators
        for key, value in params.items():
            if not isinstance(key, str):
                raise TypeError(f"{name} keys must be str, got {key!r}")
            if known and key not in known:
                raise ValueError(f"{name} has unknown parameter {key!r} for "
                                 f"{type(self).__name__}; known: {sorted(known)}")
            label = f"{name}[{key!r}]" if name else key
            out[key] = known[key](value, label) if known else value
        return out

    def resolve_params(self, params: Mapping[str, Any] | None = None
                       ) -> dict[str, Any]:
        """The plant's parameters with checked overrides merged in.

        Parameters
        ----------
        params : mapping, optional
            Overrides (see :meth:`check_params`).

        Returns
        -------
        dict
        """
        merged = dict(self.params or {})
        merged.update(self.check_params(params))
        return merged

    def _params(self, params):
        if params is None:
            return self.params
        merged = dict(self.params)  # unchecked: batches pass per-member arrays
        merged.update(params)
        return merged

    def acceleration_function(self, params: Mapping[str, Any] | None = None
                              ) -> Callable[[float, NDArray, NDArray], NDArray]:
        """A fast callable ``acc(t, x, u)`` of the accelerations, for integrators.

        The parameters are checked and merged once; the callable takes one
        state (``x`` of shape (nstates,), ``u`` (ninputs,), returning
        (nvel,)) or a batch (``x`` (B, nstates), ``u`` (B, ninputs),
        returning (B, nvel); one call if the plant is ``vectorized``, else a
        loop over the members), without the shape checks of
        :meth:`acceleration`.

        Parameters
        ----------
        params : mapping, optional
            Overrides of the plant's parameters.

        Returns
        -------
        callable
        """
        merged = self.resolve_params(params)
        if type(self).acceleration is not ManifoldSystem.acceleration:
            def overridden(t, x, u):  # a subclass's own acceleration method
                tt = t if np.ndim(x) == 1 else np.full(len(x), t)
                return np.asarray(self.acceleration(tt, x, u, merged))

            return overridden
        fn = self._accelerations
        unchecked = [True]  # the shape of the first result is checked once

        def first(a, x):
            unchecked.clear()
            self._check_shape(np.asarray(a), x.shape[:-1], "accelerations")
            return a

        if self.vectorized:
            def vectorized(t, x, u):
                a = fn(t if x.ndim == 1 else np.full(len(x), t), x, u, merged)
                return first(a, x) if unchecked else a

            return vectorized

        def pointwise(t, x, u):
            if x.ndim == 1:
                a = fn(t, x, u, merged)
                return first(a, x) if unchecked else a
            return np.stack([np.asarray(fn(t, xi, ui, merged)) for xi, ui in zip(x, u)])

        return pointwise

    def _check_shape(self, a: NDArray, lead: tuple, what: str) -> None:
        want = lead + (self.space.nvel,)
        if a.shape != want:
            raise ValueError(
                f"{what} of {self.name!r} must return shape {want} (velocity "
                f"derivatives of {self.space}), got {a.shape}")

    def _update(self, t, x, u, params):
        acc = self._call_acc(t, np.asarray(x), np.atleast_1d(u), params)
        return self.space.vector_field(x, acc)

    def _call_acc(self, t, x, u, params):
        a = np.asarray(self._accelerations(t, x, u, params))
        nvel = self.space.nvel
        if a.shape != (nvel,):
            raise ValueError(
                f"accelerations of {self.name!r} must return shape ({nvel},) "
                f"(velocity derivatives of {self.space}), got {a.shape}"
            )
        return a

    def acceleration(
        self, t: ArrayLike, x: ArrayLike, u: ArrayLike, params: dict | None = None
    ) -> NDArray:
        """Evaluate the accelerations, with optional leading batch axes.

        Parameters
        ----------
        t : float or array_like, shape (...)
        x : array_like, shape (..., nstates)
        u : array_like, shape (..., ninputs)
        params : dict, optional
            Parameters overriding the system's defaults.

        Returns
        -------
        ndarray, shape (..., nvel)
            Real or complex (complex arguments are passed through, which is
            how the automatic linearization differentiates).

        Raises
        ------
        TypeError
            Non-numeric ``t``, ``x`` or ``u``.
        ValueError
            Wrong shapes, or NaN or infinite entries.
        """
        x = ck.real_array(x, "x", shape=(..., self.nstates), allow_complex=True,
                          what=f"state of {self.space}")
        u = np.asarray(u)
        if not (self.ninputs == 0 and u.size == 0):
            u = ck.real_array(u, "u", shape=(..., self.ninputs), allow_complex=True,
                              what=f"inputs {', '.join(self.input_labels)}")
        ck.real_array(t, "t", allow_complex=True)
        params = self._params(params)
        lead = np.broadcast_shapes(x.shape[:-1], u.shape[:-1], np.shape(t))
        if not lead:
            return self._call_acc(t, x, u, params)
        x = np.broadcast_to(x, lead + x.shape[-1:])
        u = np.broadcast_to(u, lead + u.shape[-1:])
        t = np.broadcast_to(np.asarray(t), lead)
        if self.vectorized:
            a = np.asarray(self._accelerations(t, x, u, params))
            if a.shape != lead + (self.space.nvel,):
                raise ValueError(
                    f"vectorized accelerations of {self.name!r} must return shape "
                    f"{lead + (self.space.nvel,)}, got {a.shape}"
                )
            return a
        xf = x.reshape(-1, x.shape[-1])
        uf = u.reshape(-1, u.shape[-1])
        tf = t.reshape(-1)
        out = [self._call_acc(tf[i], xf[i], uf[i], params) for i in range(len(tf))]
        return np.array(out).reshape(lead + (self.space.nvel,))

    def vector_field(
        self, t: ArrayLike, x: ArrayLike, u: ArrayLike, params: dict | None = None
    ) -> NDArray:
        """State derivative ``ẋ = f(t, x, u)``, with optional batch axes.

        Parameters
        ----------
        t : float or array_like, shape (...)
        x : array_like, shape (..., nstates)
        u : array_like, shape (..., ninputs)
        params : dict, optional

        Returns
        -------
        ndarray, shape (..., nstates)
        """
        return self.space.vector_field(x, self.acceleration(t, x, u, params))

    def __str__(self) -> str:
        return (f"{type(self).__name__} {self.name!r} on {self.space}: "
                f"{self.nstates} states, {self.ninputs} inputs")


def _input_names(inputs: Any) -> list[str]:
    """``inputs`` of :class:`ManifoldSystem`: a count or a sequence of names."""
    expected = "an int (the number of inputs) or a sequence of str names"
    if isinstance(inputs, (bool, np.bool_)) or (
            isinstance(inputs, numbers.Number) and not isinstance(
                inputs, numbers.Integral)):
        raise TypeError(f"inputs must be {expected}, got {ck._show(inputs)}")
    if isinstance(inputs, (numbers.Integral, np.integer)):
        n = ck.integer(inputs, "inputs", lo=0)
        return [f"u[{i}]" for i in range(n)]
    if isinstance(inputs, str) or inputs is None:
        raise TypeError(f"inputs must be {expected}, got {ck._show(inputs)}")
    try:
        names = list(inputs)
    except TypeError:
        raise TypeError(f"inputs must be {expected}, got {ck._show(inputs)}"
                        ) from None
    bad = [i for i in names if not isinstance(i, str)]
    if bad:
        raise TypeError(f"inputs must be {expected}, got the non-str name "
                        f"{ck._show(bad[0])}")
    if len(set(names)) != len(names):
        dup = next(i for i in names if names.count(i) > 1)
        raise ValueError(f"inputs must be distinct names, got {dup!r} twice")
    return names
