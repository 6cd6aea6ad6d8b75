"""Products of components: states, variations and constraints stacked.

:class:`ProductSpace` composes its components and nothing else: every map
is the components' maps on their slices, in component order. Its
:attr:`~ProductSpace.rows` are the same maps on row containers (see
:mod:`ltvgeo.spaces.base`), the interface the integrators use.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _checks as ck
from .base import STATE_TOL, BatchMaps, Component, apply_rows, broadcast_lead

__all__ = ["ProductSpace"]


def _container(out, k: int, like=None):
    """``out``, or a new container (list) of ``k`` entries."""
    return [0.0] * k if out is None else out


class RowKernels:
    """The maps of a :class:`ProductSpace` on row containers.

    A row container ``x`` holds one entry per state (or variation) entry:
    a list of Python floats for one state, or a list of arrays for a batch
    (``x[k]`` is entry ``k`` of every member). Each method writes into
    ``out`` (a list of the output size) and returns it. Integrators
    (:mod:`ltvgeo.simulate`) call these at every stage; the batch-first
    methods of :class:`ProductSpace` call them too.

    Parameters
    ----------
    space : ProductSpace

    Notes
    -----
    ``out`` may be omitted: a list of the right size is then allocated.
    """

    def __init__(self, space: ProductSpace):
        self.space = space
        self._parts = []
        x = s = v = 0
        for c in space.components:
            self._parts.append((c, x, s, v))
            x, s, v = x + c.nstates, s + c.nerror, v + c.nvel
        self._n, self._ne = x, s

    def act(self, x, theta, out=None):
        """``exp(θ)·x`` (θ in the layout of ``s``). Returns ``out``."""
        out = _container(out, self._n, x)
        for c, i, j, _ in self._parts:
            c._act(x, theta, out, i, j)
        return out

    def retract(self, x_d, s, out=None):
        """``retract(x_d, s)``. Returns ``out``."""
        out = _container(out, self._n, x_d)
        for c, i, j, _ in self._parts:
            c._retract(x_d, s, out, i, j)
        return out

    def error(self, x, x_d, out=None, convention="consistent"):
        """Error coordinates of ``x`` relative to ``x_d``. Returns ``out``."""
        out = _container(out, self._ne, x)
        for c, i, j, _ in self._parts:
            c._error(x, x_d, out, i, j, convention)
        return out

    def dexpinv(self, theta, a, out=None, exact=True):
        """``dexp⁻¹_θ(a)`` (closed form, or truncated). Returns ``out``."""
        out = _container(out, self._ne, a)
        for c, _, j, _ in self._parts:
            c._dexpinv(theta, a, out, j, exact)
        return out

    def algebra(self, x, acc, out=None):
        """The vector field as an algebra element. Returns ``out``."""
        out = _container(out, self._ne, x)
        for c, i, j, k in self._parts:
            c._algebra(x, acc, out, i, k, j)
        return out

    def renormalize(self, x, out=None):
        """Round-off clean-up (unit q, ω ⊥ q, Newton–Schulz R). Returns ``out``."""
        out = _container(out, self._n, x)
        for c, i, _, _ in self._parts:
            c._renormalize(x, out, i)
        return out

    def scale(self, x, out=None):
        """Entry magnitudes in the layout of ``s``. Returns ``out``."""
        out = _container(out, self._ne, x)
        for c, i, j, _ in self._parts:
            c._scale(x, out, i, j)
        return out

    def metric_norms(self, x, x_d) -> dict:
        """Magnitudes of the paper's metrics (keys of
        :meth:`ProductSpace.metric_keys`): the Euclidean norm of each vector
        error of the printed maps, ``|Ψ|`` of each Ψ; floats or batch rows."""
        from ..geometry import _sqrt

        e = _container(None, self._ne, x)
        out = {}
        keys = iter(self.space.metric_keys())
        for c, i, j, _ in self._parts:
            c._error(x, x_d, e, i, j, "paper")
            for a in (j, j + c.nvel):
                sq = e[a] * e[a]
                for k in range(a + 1, a + c.nvel):
                    sq = sq + e[k] * e[k]
                out[next(keys)[2]] = _sqrt(sq)
            if len(c.metric_names) > 2:
                out[next(keys)[2]] = abs(c._psi(x, x_d, i))
        return out

    def vector_field(self, x, acc, out=None):
        """State derivative ``ẋ`` in the flattened layout. Returns ``out``."""
        out = _container(out, self._n, x)
        for c, i, _, k in self._parts:
            c._kinematics(x, out, i, i)
            for m in range(c.nvel):
                out[i + c.nconf + m] = acc[k + m]
        return out


@dataclass(frozen=True)
class ProductSpace(BatchMaps):
    """Product of components; states, variations and constraints are stacked.

    Parameters
    ----------
    components : sequence of Component
        The factors, in state order.

    Examples
    --------
    >>> space = ProductSpace([Euclidean("x_L", velocity="v_L"), S2("q"), SO3("R")])
    >>> space.nstates, space.nerror, space.nconstraint
    (24, 18, 2)
    >>> str(space)
    'R^3[x_L] x S2[q] x SO(3)[R]'
    """

    components: tuple[Component, ...]
    _offsets: list = field(init=False, repr=False, compare=False)
    rows: RowKernels = field(init=False, repr=False, compare=False)

    def __init__(self, components):
        if isinstance(components, Component):
            components = [components]
        if isinstance(components, (str, bytes)) or not isinstance(components,
                                                                  Iterable):
            raise TypeError(f"components must be a sequence of Component, got "
                            f"{ck._show(components)}")
        components = tuple(components)
        if not components:
            raise ValueError("components must contain at least one Component")
        for c in components:
            if not isinstance(c, Component):
                raise TypeError(
                    f"components must be Component instances, got {type(c).__name__}"
                )
        object.__setattr__(self, "components", components)
        labels = self.state_labels + self.error_labels
        dup = sorted({lab for lab in labels if labels.count(lab) > 1})
        if dup:
            hint = [f"{c.name!r} (velocity {c.velocity_name!r} is also the name of "
                    f"its configuration error)" for c in components
                    if c.velocity_name == c._error_names()[0]]
            hint = ("; give those components another velocity name, e.g. "
                    f"velocity='v': {', '.join(hint)}") if hint else ""
            raise ValueError(
                f"component names must be unique, repeated labels: {dup}{hint}")
        object.__setattr__(self, "_offsets", self._compute_offsets())
        object.__setattr__(self, "rows", RowKernels(self))

    def _compute_offsets(self):
        x = s = v = k = 0
        out = []
        for c in self.components:
            out.append(dict(x=slice(x, x + c.nstates), s=slice(s, s + c.nerror),
                            vel=slice(x + c.nconf, x + c.nstates),
                            svel=slice(s + c.nvel, s + c.nerror),
                            acc=slice(v, v + c.nvel),
                            con=slice(k, k + c.nconstraint)))
            x, s, v, k = x + c.nstates, s + c.nerror, v + c.nvel, k + c.nconstraint
        return out

    # sizes and labels -------------------------------------------------------
    @property
    def nstates(self) -> int:
        """Length of the flattened state ``x``."""
        return sum(c.nstates for c in self.components)

    @property
    def nerror(self) -> int:
        """Length of the variation ``s``."""
        return sum(c.nerror for c in self.components)

    @property
    def nvel(self) -> int:
        """Number of velocity entries (length of the accelerations vector)."""
        return sum(c.nvel for c in self.components)

    @property
    def nconstraint(self) -> int:
        """Number of constraint rows of ``C``."""
        return sum(c.nconstraint for c in self.components)

    @property
    def state_labels(self) -> list[str]:
        """Names of the flattened state entries."""
        return [lab for c in self.components for lab in c.state_labels]

    @property
    def error_labels(self) -> list[str]:
        """Names of the variation entries."""
        return [lab for c in self.components for lab in c.error_labels]

    @property
    def velocity_indices(self) -> NDArray:
        """Indices in ``x`` of the velocity entries (component order)."""
        return np.concatenate([np.arange(o["vel"].start, o["vel"].stop)
                               for o in self._offsets])

    @property
    def error_velocity_indices(self) -> NDArray:
        """Indices in ``s`` of the velocity variations (δv, δω, δΩ)."""
        return np.concatenate([np.arange(o["svel"].start, o["svel"].stop)
                               for o in self._offsets])

    def slices(self, i: int) -> dict:
        """Slices of component ``i`` in the stacked arrays.

        Parameters
        ----------
        i : int
            Component index.

        Returns
        -------
        dict
            Slices in ``x`` ('x'), ``s`` ('s'), the velocity part of ``x``
            ('vel'), of ``s`` ('svel'), the accelerations ('acc') and the
            constraint rows ('con').
        """
        return dict(self._offsets[i])

    def component(self, name: str) -> tuple[int, Component]:
        """Index and component with the given configuration name.

        Parameters
        ----------
        name : str
            Configuration name, e.g. ``"q"``.

        Returns
        -------
        index : int
        component : Component

        Raises
        ------
        KeyError
            If no component has that name.
        """
        for i, c in enumerate(self.components):
            if c.name == name:
                return i, c
        raise KeyError(f"no component named {name!r}; have "
                       f"{[c.name for c in self.components]}")

    def __len__(self) -> int:
        return len(self.components)

    def __str__(self) -> str:
        return " x ".join(f"{c.symbol}[{c.name}]" for c in self.components)

    # shape checks -----------------------------------------------------------
    def _check(self, a: ArrayLike, name: str, size: int, what: str) -> NDArray:
        a = np.asarray(a)
        if a.dtype == object or not np.issubdtype(a.dtype, np.number):
            raise TypeError(f"{name} must be a numeric array, got dtype {a.dtype}")
        if a.ndim < 1 or a.shape[-1] != size:
            raise ValueError(f"{name} must have shape (..., {size}) ({what} of "
                             f"{self!s}), got {a.shape}")
        return a

    def _x(self, x: ArrayLike, name: str) -> NDArray:
        return self._check(x, name, self.nstates, "state")

    def _s(self, s: ArrayLike, name: str = "s") -> NDArray:
        return self._check(s, name, self.nerror, "variation")

    # maps on batch-first arrays (act, retract, error, dexpinv, algebra,
    # renormalize, scale: BatchMaps, from the row kernels) -------------------
    def _rk_act(self, x, th, out):
        self.rows.act(x, th, out)

    def _rk_retract(self, x, s, out):
        self.rows.retract(x, s, out)

    def _rk_error(self, x, xd, out, convention):
        self.rows.error(x, xd, out, convention)

    def _rk_dexpinv(self, th, a, out, exact):
        self.rows.dexpinv(th, a, out, exact)

    def _rk_algebra(self, x, acc, out):
        self.rows.algebra(x, acc, out)

    def _rk_renormalize(self, x, out):
        self.rows.renormalize(x, out)

    def _rk_scale(self, x, out):
        self.rows.scale(x, out)

    def interpolate(self, x_d: ArrayLike, x: ArrayLike, alpha: ArrayLike) -> NDArray:
        """States a fraction ``alpha`` of the way from ``x_d`` to ``x``.

        ``retract(x_d, α · error(x, x_d, convention="geodesic"))``: along
        geodesics on S² and SO(3), linearly in positions and velocities;
        ``α = 0`` gives ``x_d``, ``α = 1`` gives ``x`` (up to round-off).

        Parameters
        ----------
        x_d, x : array_like, shape (..., nstates)
        alpha : float or array_like, shape (A,)
            Fractions; an array adds a leading axis.

        Returns
        -------
        ndarray, shape (..., nstates) or (A, ..., nstates)
        """
        x_d, x = self._x(x_d, "x_d"), self._x(x, "x")
        alpha = np.asarray(alpha, dtype=float)
        if alpha.ndim > 1:
            raise ValueError(f"alpha must be a scalar or 1-D array, got shape "
                             f"{alpha.shape}")
        s = self.error(x, x_d, convention="geodesic")
        a = alpha.reshape(alpha.shape + (1,) * s.ndim)
        return self.project(self.retract(x_d, a * s))

    def sample(self, x_d: ArrayLike, scale: dict[str, float], n: int,
               rng: np.random.Generator) -> NDArray:
        """Uniform random states on geodesic balls about ``x_d``, per component.

        Parameters
        ----------
        x_d : array_like, shape (nstates,)
            Centre.
        scale : dict of str to float
            Radius per configuration name (geodesic: metres, the rotation
            angle on SO(3), the angle between directions on S², in radians)
            and per velocity name (the velocity's units); a name left out
            keeps the centre's value.
        n : int
            Number of samples.
        rng : numpy.random.Generator

        Returns
        -------
        ndarray, shape (n, nstates)
            States on the manifold (see :meth:`Component.sample`).
        """
        x_d = self.validate(self._x(x_d, "x_d"), "x_d")
        if x_d.ndim != 1:
            raise ValueError(f"x_d must be one state of shape ({self.nstates},), "
                             f"got {x_d.shape}")
        names = {c.name for c in self.components} | {
            c.velocity_name for c in self.components}
        unknown = sorted(set(scale) - names)
        if unknown:
            raise ValueError(f"scale has unknown names {unknown}; expected "
                             f"configuration or velocity names among {sorted(names)}")
        return np.concatenate([c.sample(x_d[o["x"]], scale.get(c.name, 0.0),
                                        scale.get(c.velocity_name, 0.0), rng, n)
                               for c, o in zip(self.components, self._offsets)],
                              axis=1)

    def _check_state(self, x: NDArray, name: str) -> None:
        for c, o in zip(self.components, self._offsets):
            c.validate(x[..., o["x"]], name, tol=STATE_TOL)

    def tangent(self, x_d: ArrayLike, s: ArrayLike, *, check: bool = True) -> NDArray:
        """Push-forward ``d/dε retract(x_d, ε s)`` at ε = 0 (linear in ``s``).

        Parameters
        ----------
        x_d, s : array_like
            As for :meth:`retract` (``x_d`` may be complex: the map is
            analytic; its real part is checked).
        check : bool, optional
            Refuse states off the manifold, non-finite or complex entries
            (default; see :meth:`retract`); ``False`` skips the checks.

        Returns
        -------
        ndarray, shape (..., nstates)
        """
        x_d = self._state(x_d, "x_d", check, allow_complex=True)
        s = self._variation(s, "s", check)
        x_d, s = broadcast_lead(x_d, s)
        return np.concatenate([c.tangent(x_d[..., o["x"]], s[..., o["s"]])
                               for c, o in zip(self.components, self._offsets)], -1)

    def kinematics(self, x: ArrayLike) -> list[NDArray]:
        """Configuration derivatives (ẋ = v, q̇ = ω × q, Ṙ = RΩ̂) per component.

        Parameters
        ----------
        x : array_like, shape (..., nstates)
            State.

        Returns
        -------
        list of ndarray
            One array of shape (..., nconf) per component.
        """
        x = self._x(x, "x")
        return [c.kinematics(x[..., o["x"]])
                for c, o in zip(self.components, self._offsets)]

    def vector_field(self, x: ArrayLike, accelerations: ArrayLike) -> NDArray:
        """State derivative from the kinematics and the stacked accelerations.

        Parameters
        ----------
        x, accelerations : array_like
            As for :meth:`algebra`.

        Returns
        -------
        ndarray, shape (..., nstates)
            ``ẋ`` in the flattened layout (the plant's update function).
        """
        x = self._x(x, "x")
        return apply_rows(self.rows.vector_field, (x, accelerations), self.nstates)

    def linear_kinematics(self, x_d: ArrayLike) -> NDArray:
        """The kinematic rows of ``A``: shape (..., nerror, nerror).

        Rows of configuration variations hold the closed-form linearized
        kinematics; rows of velocity variations are zero (the dynamics part
        comes from the accelerations).

        Parameters
        ----------
        x_d : array_like, shape (..., nstates)
            Reference state.

        Returns
        -------
        ndarray, shape (..., nerror, nerror)
            The kinematic part of ``A(x_d)``.
        """
        x_d = self._x(x_d, "x_d")
        A = np.zeros(x_d.shape[:-1] + (self.nerror, self.nerror),
                     dtype=np.result_type(x_d.dtype, float))
        for c, o in zip(self.components, self._offsets):
            r0 = o["s"].start
            A[..., r0 : r0 + c.nvel, o["s"]] = c.linear_kinematics(x_d[..., o["x"]])
        return A

    def constraint(self, x_d: ArrayLike, *, check: bool = True) -> NDArray:
        """Constraint matrix ``C(x_d)`` of the variation (``C s = 0``).

        Parameters
        ----------
        x_d : array_like, shape (..., nstates)
            Reference state (may be complex, as for :meth:`tangent`).
        check : bool, optional
            Refuse states off the manifold, non-finite or complex entries
            (default; see :meth:`retract`); ``False`` skips the checks.

        Returns
        -------
        ndarray, shape (..., nconstraint, nerror)
            The paper's eq. (3) rows for each S².
        """
        x_d = self._state(x_d, "x_d", check, allow_complex=True)
        C = np.zeros(x_d.shape[:-1] + (self.nconstraint, self.nerror),
                     dtype=np.result_type(x_d.dtype, float))
        for c, o in zip(self.components, self._offsets):
            if c.nconstraint:
                C[..., o["con"], o["s"]] = c.constraint(x_d[..., o["x"]])
        return C

    def project(self, x: ArrayLike, *, check: bool = True) -> NDArray:
        """Nearest point of the manifold (see :meth:`Component.project`).

        Parameters
        ----------
        x : array_like, shape (..., nstates)
            State, e.g. perturbed by round-off or noise.
        check : bool, optional
            Refuse non-finite or complex entries and states with no nearest
            point (q = 0, a singular R) by a ``ValueError`` (default).

        Returns
        -------
        ndarray, shape (..., nstates)

        Raises
        ------
        ValueError
            Non-finite entries, or a component with no nearest point.
        """
        if ck.boolean(check, "check"):
            x = ck.real_array(x, "x", shape=(..., self.nstates),
                              what=f"state of {self}")
        x = self._x(x, "x")
        return np.concatenate([c.project(x[..., o["x"]])
                               for c, o in zip(self.components, self._offsets)], -1)

    def metric_keys(self) -> list[tuple[int, str, str]]:
        """(component index, generic name, key) of the paper's metrics.

        The key is the generic name (``"psi_R"``), with ``"_" + component
        name`` appended when several components share it (``"psi_q_q1"``).

        Returns
        -------
        list of tuple
        """
        names = [k for c in self.components for k in c.metric_names]
        return [(i, k, f"{k}_{c.name}" if names.count(k) > 1 else k)
                for i, c in enumerate(self.components) for k in c.metric_names]

    def metrics(self, x: ArrayLike, x_d: ArrayLike, *, check: bool = True
                ) -> dict[str, NDArray]:
        """The paper's error metrics of every component (:meth:`metric_keys`).

        Parameters
        ----------
        x, x_d : array_like, shape (..., nstates)
        check : bool, optional
            Refuse states off the manifold, non-finite or complex entries
            (default; see :meth:`retract`); ``False`` skips the checks.

        Returns
        -------
        dict of str to ndarray
            Vector errors of shape (..., k), Ψ of shape (...).
        """
        x, x_d = self._state(x, "x", check), self._state(x_d, "x_d", check)
        per = [c.metrics(x[..., o["x"]], x_d[..., o["x"]], check=False)
               for c, o in zip(self.components, self._offsets)]
        return {key: per[i][name] for i, name, key in self.metric_keys()}

    def validate(self, x: ArrayLike, name: str = "x", *, tol: float = 1e-9) -> NDArray:
        """Return ``x`` as a float array, or raise if it is not a valid state.

        Parameters
        ----------
        x : array_like, shape (..., nstates)
        name : str
            Argument name used in error messages.
        tol : float, optional
            Tolerance of the manifold checks.

        Returns
        -------
        ndarray

        Raises
        ------
        TypeError, ValueError
            Wrong type or shape, non-finite entries, a non-rotation R, a
            non-unit q, or ω not orthogonal to q.
        """
        x = self._x(x, name)
        if np.iscomplexobj(x):
            raise TypeError(f"{name} must be real, got complex entries")
        x = np.asarray(x, dtype=float)
        if not np.isfinite(x).all():
            idx = np.argwhere(~np.isfinite(x))[0]
            raise ValueError(
                f"{name} must be finite, got {x[tuple(idx)]} at "
                f"{self.state_labels[idx[-1]]!r}"
            )
        for c, o in zip(self.components, self._offsets):
            c.validate(x[..., o["x"]], name, tol=tol)
        return x

    def __getstate__(self) -> dict[str, Any]:
        return {"components": self.components}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["components"])
