"""Plants on product manifolds as python-control nonlinear I/O systems."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import control
import numpy as np
from numpy.typing import ArrayLike, NDArray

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
        if not callable(accelerations):
            raise TypeError("accelerations must be callable "
                            "accelerations(t, x, u, params)")
        if isinstance(inputs, (int, np.integer)) and not isinstance(inputs, bool):
            if inputs < 0:
                raise ValueError(f"inputs must be >= 0, got {inputs}")
            inputs = [f"u[{i}]" for i in range(int(inputs))]
        elif isinstance(inputs, str) or not all(isinstance(i, str) for i in inputs):
            raise TypeError("inputs must be an int or a sequence of str names")
        if params is not None and not isinstance(params, dict):
            raise TypeError(f"params must be a dict, got {type(params).__name__}")
        self.space = space
        self._accelerations = accelerations
        self.vectorized = bool(vectorized)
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
    def _params(self, params):
        if params is None:
            return self.params
        merged = dict(self.params)
        merged.update(params)
        return merged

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
        """
        x = np.asarray(x)
        u = np.asarray(u)
        if x.shape[-1:] != (self.nstates,):
            raise ValueError(f"x must have shape (..., {self.nstates}), got {x.shape}")
        if u.shape[-1:] != (self.ninputs,) and not (self.ninputs == 0 and u.size == 0):
            raise ValueError(f"u must have shape (..., {self.ninputs}), got {u.shape}")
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
