"""The component base class: one configuration with its velocity.

A component owns every map of its manifold (design.md §3): the retraction
and the group action, the error maps, the linearized kinematics, the
constraint rows, the exact projection, the cheap re-normalization, dexp⁻¹,
the step-size scale and the paper's metrics. :class:`ProductSpace` only
stacks components.

**Rows.** The maps that integrators call at every stage (``act``, ``error``,
``dexpinv``, ``algebra``, ``renormalize``, ``scale``, ``kinematics``) are
written once, as kernels on *row containers*: ``x[k]`` is entry ``k`` of
the state (or of ``s``). For a single state the container is a list of
Python floats (plain float arithmetic costs a fraction of a numpy call on a
tiny array); for a batch it is a list of arrays, ``x[k]`` holding entry
``k`` of every member (an array of shape ``(k, B)`` serves as well: its
rows are the entries). The kernels are written in plain arithmetic on the
entries with the block primitives of :mod:`ltvgeo.geometry` (``_exp3``,
``_matmul3``, ``_cross3``, ...), so one formula serves both: a batch is a
few hundred numpy operations per stage whatever its size, and every member
is computed by the same operations in the same order as its single run.
The public batch-first methods (arrays of shape ``(..., n)``) call the same
kernels, so every formula exists once. A kernel reads its component's
entries at offsets ``i`` (in ``x``) and ``j`` (in ``s``) and writes them
into ``out`` (a list) at the same offsets.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _checks as ck

__all__ = ["Component", "BatchMaps", "ERROR_CONVENTIONS", "STATE_TOL"]

#: How far a state given to the checked maps (``retract``, ``error``,
#: ``tangent``, ``constraint``, ``metrics``) may be off its manifold:
#: ``|‖q‖ − 1|``, ``max|RᵀR − I|``, ``|ω·q|`` ≤ 1e-4 admits the drift of a
#: general-purpose integrator (``solve_ivp`` on the flattened state) and
#: refuses mistakes (a non-rotation, ``‖q‖ = 2``, a wrong layout).
STATE_TOL = 1e-4

#: Error maps: ``"consistent"`` agrees with the variation to first order
#: (design.md §3); ``"paper"`` is the paper's printed eqs. (2) and (4), whose
#: velocity errors carry a transport map and differ from δΩ, δω at first
#: order when Ω_d, ω_d ≠ 0 (errata item 2); ``"geodesic"`` is the exact
#: inverse of the retraction (log on S², ``so3_log(R_dᵀR)`` on SO(3),
#: velocity differences), equal to the consistent map to first order but
#: not saturating at large errors.
ERROR_CONVENTIONS = ("consistent", "paper", "geodesic")


def check_convention(convention: Any) -> str:
    """Return ``convention`` if it is one of :data:`ERROR_CONVENTIONS`."""
    from .._checks import choice

    return choice(convention, "convention", ERROR_CONVENTIONS)


def apply_rows(kernel, arrays, nout: int) -> NDArray:
    """Evaluate a row kernel on batch-first arrays.

    Parameters
    ----------
    kernel : callable
        ``kernel(*rows, out)``, writing ``nout`` entries into ``out``.
    arrays : sequence of ndarray
        Arguments of shape ``(..., k)``; leading axes broadcast.
    nout : int
        Number of output entries.

    Returns
    -------
    ndarray, shape (..., nout)
    """
    arrays = [np.asarray(a) for a in arrays]
    dtype = np.result_type(*arrays, float)
    lead = np.broadcast_shapes(*(a.shape[:-1] for a in arrays))
    out = [0.0] * nout
    if not lead:  # single points: the float kernels
        kernel(*[a.astype(dtype, copy=False).tolist() for a in arrays], out)
        return np.array(out, dtype=dtype)
    kernel(*[list(np.moveaxis(a.astype(dtype, copy=False), -1, 0)) for a in arrays],
           out)
    return np.stack(np.broadcast_arrays(*[np.asarray(v, dtype=dtype) for v in out]
                                        + [np.empty(lead, dtype)])[:-1], axis=-1)


def stack_rows(y) -> NDArray:
    """The rows of a batch container as one array, shape (k, B).

    Entries that are constants (floats) are broadcast to the batch.
    """
    try:
        return np.array(y, dtype=float)
    except ValueError:  # a float among the rows
        B = next(np.shape(v) for v in y if np.ndim(v))
        out = np.empty((len(y),) + B)
        for k, v in enumerate(y):
            out[k] = v
        return out


def store_rows(dst: NDArray, y) -> None:
    """Write the entries of a container into an array of shape (k, ...)."""
    try:
        dst[...] = y
    except ValueError:  # a float among the rows
        for k, v in enumerate(y):
            dst[k] = v


def is_single(y) -> bool:
    """Whether a row container holds one state (floats) rather than a batch."""
    return np.ndim(y[0]) == 0


class BatchMaps:
    """The batch-first maps of components and products, from their row kernels.

    A subclass provides the row kernels ``_rk_act``, ``_rk_retract``,
    ``_rk_error``, ``_rk_dexpinv``, ``_rk_algebra``, ``_rk_renormalize``,
    ``_rk_scale`` (on whole containers), the sizes and the argument checks
    ``_x`` (states) and ``_s`` (variations).
    """

    def act(self, x: ArrayLike, theta: ArrayLike) -> NDArray:
        """Group action ``exp(θ)·x`` used by the Lie-group integrators.

        Euclidean entries and all velocities move additively, ``q ← exp(ŵ) q``
        on S², ``R ← R exp(η̂)`` on SO(3), ``z ← Rot(φ) z`` on S¹. It equals
        :meth:`retract` except that S²'s retraction also makes ω tangent to
        the new ``q``.

        Parameters
        ----------
        x : array_like, shape (..., nstates)
        theta : array_like, shape (..., nerror)
            Algebra element in the layout of ``s``.

        Returns
        -------
        ndarray, shape (..., nstates)
        """
        return apply_rows(self._rk_act, (self._x(x, "x"), self._s(theta, "theta")),
                          self.nstates)

    def _state(self, x: ArrayLike, name: str, check: bool, *,
               allow_complex: bool = False) -> NDArray:
        """State argument: with ``check``, real, finite and on the manifold
        within :data:`STATE_TOL` (TypeError/ValueError naming ``name``); else
        only shaped. ``allow_complex``: maps analytic in the state (complex
        steps), whose real part is checked."""
        if not ck.boolean(check, "check"):
            return self._x(x, name)
        x = ck.real_array(x, name, shape=(..., self.nstates), what=f"state of {self}",
                          allow_complex=allow_complex)
        self._check_state(x.real, name)
        return x

    def _variation(self, s: ArrayLike, name: str, check: bool) -> NDArray:
        """Variation argument: real and finite with ``check``, else only shaped."""
        if not check:
            return self._s(s, name)
        return ck.real_array(s, name, shape=(..., self.nerror),
                             what=f"variation of {self}")

    def retract(self, x_d: ArrayLike, s: ArrayLike, *, check: bool = True) -> NDArray:
        """Point on the manifold reached from ``x_d`` along variation ``s``.

        Parameters
        ----------
        x_d : array_like, shape (..., nstates)
            Reference state.
        s : array_like, shape (..., nerror)
            Variation.
        check : bool, optional
            Refuse (``TypeError``/``ValueError`` naming the argument) an
            ``x_d`` off the manifold (beyond
            :data:`~ltvgeo.spaces.base.STATE_TOL`) and non-finite or complex
            entries (default). ``check=False`` is the unchecked fast path
            for inner loops.

        Returns
        -------
        ndarray, shape (..., nstates)
            The retracted state: ``x_d + δx``, ``exp(ξ̂) q_d`` or
            ``R_d exp(η̂)``, with the velocity shifted by its variation.
        """
        x_d = self._state(x_d, "x_d", check)
        s = self._variation(s, "s", check)
        if not check:
            return apply_rows(self._rk_retract, (x_d, s), self.nstates)
        with np.errstate(all="ignore"):  # overflow: refused below
            out = apply_rows(self._rk_retract, (x_d, s), self.nstates)
        if not np.isfinite(out).all():
            raise ValueError(f"s is too large to retract: the result overflows "
                             f"(max|s| = {np.abs(s).max():.3g})")
        return out

    def error(self, x: ArrayLike, x_d: ArrayLike, *, convention: str = "consistent",
              check: bool = True) -> NDArray:
        """Error coordinates ``s`` of ``x`` relative to ``x_d``.

        With the default ``convention="consistent"``,
        ``error(retract(x_d, s), x_d) = s + O(|s|²)`` for ``s`` satisfying the
        constraints. ``convention="paper"`` uses the paper's printed maps (2)
        and (4), which differ at first order when the reference rotates;
        ``convention="geodesic"`` is the exact inverse of :meth:`retract`
        (``so3_log`` on SO(3), the angle-axis log on S²).

        Parameters
        ----------
        x, x_d : array_like, shape (..., nstates)
        convention : {"consistent", "paper", "geodesic"}, optional
            See :data:`ERROR_CONVENTIONS`.
        check : bool, optional
            Refuse states off the manifold, non-finite or complex (default;
            see :meth:`retract`).

        Returns
        -------
        ndarray, shape (..., nerror)
        """
        check_convention(convention)
        x, x_d = self._state(x, "x", check), self._state(x_d, "x_d", check)
        return apply_rows(lambda a, b, o: self._rk_error(a, b, o, convention),
                          (x, x_d), self.nerror)

    def dexpinv(self, theta: ArrayLike, a: ArrayLike, *, exact: bool = True
                ) -> NDArray:
        """Inverse differential of the exponential, ``dexp⁻¹_θ(a)``.

        The identity on commutative factors (ℝⁿ, S¹ and all velocities).

        Parameters
        ----------
        theta, a : array_like, shape (..., nerror)
            Algebra elements in the layout of ``s``.
        exact : bool, optional
            Closed form (default), or truncated after the second commutator
            (enough for order 4).

        Returns
        -------
        ndarray, shape (..., nerror)
        """
        return apply_rows(lambda t, b, o: self._rk_dexpinv(t, b, o, bool(exact)),
                          (self._s(theta, "theta"), self._s(a, "a")), self.nerror)

    def algebra(self, x: ArrayLike, accelerations: ArrayLike) -> NDArray:
        """The vector field as an algebra element (velocities, accelerations).

        Parameters
        ----------
        x : array_like, shape (..., nstates)
        accelerations : array_like, shape (..., nvel)

        Returns
        -------
        ndarray, shape (..., nerror)
        """
        return apply_rows(self._rk_algebra, (self._x(x, "x"), accelerations),
                          self.nerror)

    def renormalize(self, x: ArrayLike) -> NDArray:
        """Cheap round-off clean-up, for states on the manifold to round-off.

        One Newton–Schulz step for R, ``q/‖q‖`` and ``ω − (ω·q) q`` on S²: a
        few flops per entry, after every integrator step. :meth:`project`
        is the exact nearest point (an SVD per rotation), for states that
        may be further off.

        Parameters
        ----------
        x : array_like, shape (..., nstates)

        Returns
        -------
        ndarray, shape (..., nstates)
        """
        return apply_rows(self._rk_renormalize, (self._x(x, "x"),), self.nstates)

    def scale(self, x: ArrayLike) -> NDArray:
        """Magnitudes of the entries of ``s`` at ``x``, for error norms.

        Parameters
        ----------
        x : array_like, shape (..., nstates)

        Returns
        -------
        ndarray, shape (..., nerror)
            1 for rotation angles, ``|x|`` for positions and velocities.
        """
        return apply_rows(self._rk_scale, (self._x(x, "x"),), self.nerror)

    def tangent(self, x_d: ArrayLike, s: ArrayLike) -> NDArray:
        """Push-forward ``d/dε retract(x_d, ε s)`` at ε = 0 (linear in ``s``).

        Parameters
        ----------
        x_d, s : array_like
            As for :meth:`retract`.

        Returns
        -------
        ndarray, shape (..., nstates)
            The tangent vector in flattened state coordinates.
        """
        raise NotImplementedError

    def constraint(self, x_d: ArrayLike) -> NDArray:
        """Constraint matrix ``C(x_d)`` of the variation (``C s = 0``).

        Parameters
        ----------
        x_d : array_like, shape (..., nstates)
            Reference state.

        Returns
        -------
        ndarray, shape (..., nconstraint, nerror)
            The paper's eq. (3) rows for each S² (no rows for ℝⁿ, SO(3), S¹).
        """
        raise NotImplementedError

    def project(self, x: ArrayLike) -> NDArray:
        """Nearest point of the manifold (exact; rotation polar factor with
        det +1, unit q, ω ⊥ q, unit z).

        Parameters
        ----------
        x : array_like, shape (..., nstates)
            State, e.g. perturbed by round-off or noise.

        Returns
        -------
        ndarray, shape (..., nstates)
        """
        raise NotImplementedError


@dataclass(frozen=True)
class Component(BatchMaps):
    """Base class of a configuration component with its velocity.

    Subclasses define the sizes and the maps; the maps work on the
    component's own slice of the state (``nstates`` entries) and of the
    variation ``s`` (``nerror = 2 nvel`` entries: configuration variation,
    then velocity variation), with any leading batch axes.

    A new component (a torus, SE(3), ...) is one subclass: ``dims`` and
    ``manifold`` (or the ``nconf``, ``nvel``, ``symbol`` properties), the
    row kernels ``_act``, ``_error`` (and, if they are not
    the identity or the defaults, ``_dexpinv``, ``_renormalize``,
    ``_retract``), ``_scale``, ``_kinematics``, ``_psi``, and the array maps
    ``tangent``, ``linear_kinematics``, ``constraint``, ``project`` and
    ``validate``. See :class:`~ltvgeo.spaces.S1` for a small example.

    Parameters
    ----------
    name : str
        Configuration name, e.g. ``"q"``.
    velocity : str, optional
        Velocity name (default: chosen by the subclass).
    """

    name: str
    velocity: str | None = None
    #: kind tag of the component (kept for modules that have not moved to
    #: the hooks yet; code in ltvgeo.spaces never branches on it)
    kind: ClassVar[str] = ""
    #: generic names of the paper metrics: configuration error, velocity
    #: error and (if any) the configuration error function Ψ
    metric_names: ClassVar[tuple[str, ...]] = ()
    #: the metric whose final value decides "converged" (a key of
    #: :data:`ltvgeo.CONVERGED_TOL`)
    headline_metric: ClassVar[str | None] = None
    #: (configuration size, velocity size) of a fixed-size component
    dims: ClassVar[tuple[int, int]] = (0, 0)
    #: name of the manifold of a fixed-size component (``str(space)``)
    manifold: ClassVar[str] = ""

    def __post_init__(self):
        ck.text(self.name, "name", nonempty=True)
        ck.text(self.velocity, "velocity", nonempty=True, allow_none=True)

    # sizes -----------------------------------------------------------------
    @property
    def nconf(self) -> int:
        """Length of the flattened configuration."""
        return self.dims[0]

    @property
    def nvel(self) -> int:
        """Length of the velocity (and of its acceleration)."""
        return self.dims[1]

    @property
    def nstates(self) -> int:
        """Length of the flattened state (configuration and velocity)."""
        return self.nconf + self.nvel

    @property
    def nerror(self) -> int:
        """Length of the variation ``s`` of this component."""
        return 2 * self.nvel

    @property
    def nconstraint(self) -> int:
        """Number of constraint rows ``C s = 0`` contributed."""
        return 0

    @property
    def symbol(self) -> str:
        """Name of the manifold, e.g. ``"S2"`` (used by ``str(space)``)."""
        return self.manifold

    @property
    def velocity_name(self) -> str:
        """Name of the velocity signal."""
        return self.velocity if self.velocity else self._default_velocity()

    def _default_velocity(self) -> str:
        return "d" + self.name

    # labels ----------------------------------------------------------------
    def _conf_labels(self) -> list[str]:
        return [f"{self.name}[{i}]" for i in range(self.nconf)]

    @property
    def state_labels(self) -> list[str]:
        """Names of the flattened state entries."""
        vel = [f"{self.velocity_name}[{i}]" for i in range(self.nvel)]
        return self._conf_labels() + vel

    @property
    def error_labels(self) -> list[str]:
        """Names of the variation entries."""
        c, v = self._error_names()
        n = self.nvel
        return [f"{c}[{i}]" for i in range(n)] + [f"{v}[{i}]" for i in range(n)]

    def _error_names(self) -> tuple[str, str]:
        return "d" + self.name, "d" + self.velocity_name

    def split(self, x: NDArray) -> tuple[NDArray, NDArray]:
        """Split a state slice into configuration and velocity.

        Parameters
        ----------
        x : ndarray, shape (..., nstates)
            State slice of this component.

        Returns
        -------
        conf : ndarray, shape (..., nconf)
        vel : ndarray, shape (..., nvel)
        """
        return x[..., : self.nconf], x[..., self.nconf :]

    def _split_error(self, s: NDArray) -> tuple[NDArray, NDArray]:
        return s[..., : self.nvel], s[..., self.nvel :]

    # row kernels (see the module docstring) --------------------------------
    def _act(self, x, th, out, i: int, j: int) -> None:
        """``out = exp(θ)·x``: the group action, θ in the layout of ``s``."""
        raise NotImplementedError

    def _retract(self, x, s, out, i: int, j: int) -> None:
        """``out = retract(x, s)``; the action unless the subclass adds a
        projection (S² keeps ω tangent)."""
        self._act(x, s, out, i, j)

    def _error(self, x, xd, out, i: int, j: int, convention: str) -> None:
        """``out = error(x, x_d)`` (entries ``j ... j + nerror``)."""
        raise NotImplementedError

    def _dexpinv(self, th, a, out, j: int, exact: bool) -> None:
        """``out = dexp⁻¹_θ(a)``; the identity for commutative actions."""
        out[j : j + self.nerror] = a[j : j + self.nerror]

    def _algebra(self, x, acc, out, i: int, k: int, j: int) -> None:
        """``out = (velocity, acceleration)``: the vector field in the algebra.

        Every component's action moves its configuration by the first half
        of θ and its velocity additively by the second, so the generator of
        the flow is its velocity and its acceleration.
        """
        v, n = i + self.nconf, self.nvel
        out[j : j + n] = x[v : v + n]
        out[j + n : j + 2 * n] = acc[k : k + n]

    def _renormalize(self, x, out, i: int) -> None:
        """``out`` = round-off clean-up of ``x`` (the identity by default)."""
        out[i : i + self.nstates] = x[i : i + self.nstates]

    def _scale(self, x, out, i: int, j: int) -> None:
        """Magnitudes in the layout of ``s`` for step-size error norms."""
        raise NotImplementedError

    def _kinematics(self, x, out, i: int, o: int) -> None:
        """``out[o ... o + nconf]`` = the configuration derivative."""
        raise NotImplementedError

    def _psi(self, x, xd, i: int):
        """The configuration error function Ψ (one entry), if any."""
        return None

    # the batch-first maps (BatchMaps) on this component alone --------------
    def _x(self, x, name):
        return np.asarray(x)

    def _check_state(self, x, name):
        self.validate(x, name, tol=STATE_TOL)

    _s = _x

    def _rk_act(self, x, th, out):
        self._act(x, th, out, 0, 0)

    def _rk_retract(self, x, s, out):
        self._retract(x, s, out, 0, 0)

    def _rk_error(self, x, xd, out, convention):
        self._error(x, xd, out, 0, 0, convention)

    def _rk_dexpinv(self, th, a, out, exact):
        self._dexpinv(th, a, out, 0, exact)

    def _rk_algebra(self, x, acc, out):
        self._algebra(x, acc, out, 0, 0, 0)

    def _rk_renormalize(self, x, out):
        self._renormalize(x, out, 0)

    def _rk_scale(self, x, out):
        self._scale(x, out, 0, 0)

    def kinematics(self, x: ArrayLike) -> NDArray:
        """Time derivative of the configuration, given the state.

        Parameters
        ----------
        x : array_like, shape (..., nstates)
            State slice.

        Returns
        -------
        ndarray, shape (..., nconf)
            ``ẋ = v``, ``q̇ = ω × q`` or ``Ṙ = RΩ̂`` (flattened).
        """
        return apply_rows(lambda a, o: self._kinematics(a, o, 0, 0), (x,), self.nconf)

    def metrics(self, x: ArrayLike, x_d: ArrayLike, *, check: bool = True
                ) -> dict[str, NDArray]:
        """The paper's error metrics of this component (generic names).

        The configuration and velocity errors of the printed maps (eqs. (2),
        (4)): ``e_R``, ``e_Omega``, ``psi_R`` on SO(3); ``e_q``, ``e_omega``,
        ``psi_q`` on S²; ``e_x``, ``e_v`` on ℝⁿ (see :attr:`metric_names`).

        Parameters
        ----------
        x, x_d : array_like, shape (..., nstates)
        check : bool, optional
            Refuse states off the manifold, non-finite or complex entries
            (default; see :meth:`retract`); ``False`` skips the checks.

        Returns
        -------
        dict of str to ndarray
            Vector errors of shape (..., nvel), Ψ of shape (...).
        """
        x, x_d = self._state(x, "x", check), self._state(x_d, "x_d", check)
        e = self.error(x, x_d, convention="paper", check=False)
        names = self.metric_names
        out = {names[0]: e[..., : self.nvel], names[1]: e[..., self.nvel :]}
        if len(names) > 2:
            def psi(a, b, o):
                o[0] = self._psi(a, b, 0)

            out[names[2]] = apply_rows(psi, (x, x_d), 1)[..., 0]
        return out

    # array maps (overridden; documented on BatchMaps) ---------------------
    def constraint(self, x_d):
        return np.zeros(np.shape(x_d)[:-1] + (0, self.nerror))

    def project(self, x):
        return np.array(x, dtype=float)

    def linear_kinematics(self, x_d: NDArray) -> NDArray:
        """Rows of ``A`` for the configuration variation.

        Parameters
        ----------
        x_d : ndarray, shape (..., nstates)
            Reference state slice.

        Returns
        -------
        ndarray, shape (..., nvel, nerror)
            The linearized kinematics, e.g. ``η̇ = −Ω̂_d η + δΩ``.
        """
        raise NotImplementedError

    def sample(self, x_d: NDArray, radius: float, speed: float,
               rng: np.random.Generator, n: int) -> NDArray:
        """Uniform random states around ``x_d``, on the manifold.

        The configuration is uniform (in the manifold's volume) on the
        geodesic ball of the given ``radius`` about that of ``x_d``; the
        velocity is uniform on the ball of radius ``speed`` about that of
        ``x_d`` (in the tangent space of the new configuration).

        Parameters
        ----------
        x_d : ndarray, shape (nstates,)
            Centre (this component's slice).
        radius : float
            Geodesic radius of the configuration ball (metres on ℝⁿ, the
            rotation angle on SO(3), the angle between directions on S²).
        speed : float
            Radius of the velocity ball (the velocity's units).
        rng : numpy.random.Generator
        n : int
            Number of samples.

        Returns
        -------
        ndarray, shape (n, nstates)
        """
        raise NotImplementedError

    def residuals(self, x: NDArray) -> dict[str, NDArray]:
        """The component's manifold invariants, as deviations from zero.

        Parameters
        ----------
        x : ndarray, shape (n, nstates)
            State slices.

        Returns
        -------
        dict of str to ndarray, shape (n,)
            One entry per invariant, named as the error messages print it
            (e.g. ``"max|RᵀR - I|"``, ``"|‖q‖ - 1|"``); empty for a vector
            space.
        """
        return {}

    def validate(self, x: NDArray, name: str = "x", *, tol: float = 1e-9) -> None:
        """Raise ``ValueError`` if ``x`` is not a valid state of this component.

        Parameters
        ----------
        x : ndarray, shape (..., nstates)
            State slice.
        name : str, optional
            Argument name used in error messages.
        tol : float, optional
            Tolerance of the manifold checks.
        """

    # How ltvgeo.reference fits sampled states on the manifold: the
    # configuration is interpolated in fit coordinates and mapped back onto
    # the manifold at every time; the maps act on arrays and on
    # ltvgeo.taylor.Jet (exact truncated Taylor arithmetic), so the fit's
    # derivatives of every order are exact derivatives of the interpolant.
    def fit_coordinates(self, conf: NDArray) -> NDArray:
        """Coordinates in which sampled configurations are interpolated.

        Parameters
        ----------
        conf : ndarray, shape (N, nconf)
            Configurations sampled in time order.

        Returns
        -------
        ndarray, shape (N, ncoord)
        """
        return np.asarray(conf, dtype=float)

    def fit_configuration(self, p):
        """Configuration on the manifold from interpolated fit coordinates.

        Parameters
        ----------
        p : ndarray or Jet, shape (..., ncoord)

        Returns
        -------
        ndarray or Jet, shape (..., nconf)
        """
        return p

    def fit_velocity(self, conf, vel):
        """Interpolated velocity made consistent with the configuration.

        Parameters
        ----------
        conf : ndarray or Jet, shape (..., nconf)
        vel : ndarray or Jet, shape (..., nvel)

        Returns
        -------
        ndarray or Jet, shape (..., nvel)
        """
        return vel

    def kinematic_velocity(self, conf):
        """Velocity from the time derivative of a configuration Jet.

        Parameters
        ----------
        conf : Jet, shape (..., nconf)
            Of order K.

        Returns
        -------
        Jet, shape (..., nvel)
            Of order K - 1.
        """
        raise NotImplementedError

def unit_vectors(rng: np.random.Generator, n: int, dim: int) -> NDArray:
    """``n`` directions uniform on the unit sphere of ℝ^dim (normalized
    Gaussians; a zero draw, probability 0, is replaced by e₁)."""
    v = rng.standard_normal((n, dim))
    nv = np.linalg.norm(v, axis=1, keepdims=True)
    ok = nv[:, 0] > 0
    v[~ok], nv[~ok] = np.eye(dim)[0], 1.0
    return v / nv


def ball(rng: np.random.Generator, n: int, dim: int, radius: float) -> NDArray:
    """``n`` points uniform in the ball of ``radius`` in ℝ^dim."""
    return unit_vectors(rng, n, dim) * (radius * rng.uniform(size=(n, 1))
                                        ** (1.0 / dim))


def tangent_disc(rng: np.random.Generator, q: NDArray, radius: float) -> NDArray:
    """Points uniform in the disc of ``radius`` in the plane ⊥ each unit ``q``
    (shape (n, 3))."""
    v = rng.standard_normal(q.shape)
    v -= np.sum(v * q, axis=1, keepdims=True) * q
    nv = np.linalg.norm(v, axis=1, keepdims=True)
    bad = nv[:, 0] == 0  # (probability 0)
    if bad.any():
        v[bad] = np.cross(q[bad], np.eye(3)[np.argmin(np.abs(q[bad]), axis=1)])
        nv[bad] = np.linalg.norm(v[bad], axis=1, keepdims=True)
    return v / nv * (radius * np.sqrt(rng.uniform(size=(len(q), 1))))


def broadcast_lead(a: NDArray, b: NDArray) -> tuple[NDArray, NDArray]:
    """Broadcast the leading (batch) axes of two arrays, keeping last axes."""
    lead = np.broadcast_shapes(a.shape[:-1], b.shape[:-1])
    return (np.broadcast_to(a, lead + a.shape[-1:]),
            np.broadcast_to(b, lead + b.shape[-1:]))
