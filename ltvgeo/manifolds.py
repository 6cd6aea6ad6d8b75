"""Configuration spaces: ℝⁿ, S² and SO(3) components and their products.

A *component* is a configuration together with its velocity (design.md §3):

=========  =================  ==============  ================  =====================
component  state (flattened)  kinematics      variation ``s``   retraction
=========  =================  ==============  ================  =====================
ℝⁿ         x (n), v (n)       ẋ = v           δx, δv            x_d + δx, v_d + δv
S²         q (3), ω (3)       q̇ = ω × q       ξ, δω             exp(ξ̂) q_d, ω_d + δω
SO(3)      R (9), Ω (3)       Ṙ = R Ω̂         η, δΩ             R_d exp(η̂), Ω_d + δΩ
=========  =================  ==============  ================  =====================

Rotation matrices are flattened row-major. A :class:`ProductSpace` stacks
components: states, variations and constraint rows are concatenated in
component order. All methods accept a leading batch axis.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .geometry import (
    check_rotation,
    check_unit,
    hat,
    s2_transport,
    so3_error,
    so3_exp,
    so3_transport,
)

__all__ = ["Component", "Euclidean", "S2", "SO3", "ProductSpace", "ERROR_CONVENTIONS"]

#: Error maps: ``"consistent"`` agrees with the variation to first order
#: (design.md §3); ``"paper"`` is the paper's printed eqs. (2) and (4), whose
#: velocity errors carry a transport map and differ from δΩ, δω at first
#: order when Ω_d, ω_d ≠ 0 (errata item 2).
ERROR_CONVENTIONS = ("consistent", "paper")


def _check_convention(convention: str) -> None:
    if convention not in ERROR_CONVENTIONS:
        raise ValueError(
            f"convention must be one of {ERROR_CONVENTIONS}, got {convention!r}"
        )


@dataclass(frozen=True)
class Component:
    """Base class of a configuration component with its velocity.

    Subclasses define the sizes and the geometric maps; all maps work on the
    component's own slice of the state (``nstates`` entries) and of the
    variation (``nerror`` entries), with any leading batch axes.

    Parameters
    ----------
    name : str
        Configuration name, e.g. ``"q"``.
    velocity : str, optional
        Velocity name (default: chosen by the subclass).
    """

    name: str
    velocity: str | None = None
    #: kind of the component ("euclidean", "s2", "so3")
    kind: ClassVar[str] = ""

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise TypeError(f"name must be a non-empty str, got {self.name!r}")

    # sizes -----------------------------------------------------------------
    @property
    def nconf(self) -> int:
        """Length of the flattened configuration."""
        raise NotImplementedError

    @property
    def nvel(self) -> int:
        """Length of the velocity (and of its acceleration)."""
        raise NotImplementedError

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

    # helpers ---------------------------------------------------------------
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

    # geometric maps (overridden) -------------------------------------------
    def retract(self, x_d: NDArray, s: NDArray) -> NDArray:
        """Point on the manifold reached from ``x_d`` along variation ``s``.

        Parameters
        ----------
        x_d : ndarray, shape (..., nstates)
            Reference state slice.
        s : ndarray, shape (..., nerror)
            Variation.

        Returns
        -------
        ndarray, shape (..., nstates)
            The retracted state: ``x_d + δx``, ``exp(ξ̂) q_d`` or
            ``R_d exp(η̂)``, with the velocity shifted by its variation.
        """
        raise NotImplementedError

    def error(
        self, x: NDArray, x_d: NDArray, convention: str = "consistent"
    ) -> NDArray:
        """Error coordinates of ``x`` relative to ``x_d`` (≈ variation).

        Parameters
        ----------
        x, x_d : ndarray, shape (..., nstates)
            State and reference state slices.
        convention : {"consistent", "paper"}, optional
            ``"consistent"`` agrees with the variation to first order;
            ``"paper"`` uses the paper's printed eqs. (2) and (4).

        Returns
        -------
        ndarray, shape (..., nerror)
            The error coordinates.
        """
        raise NotImplementedError

    def tangent(self, x_d: NDArray, s: NDArray) -> NDArray:
        """``d/dε retract(x_d, ε s)`` at ε = 0, in flattened state coordinates.

        Parameters
        ----------
        x_d : ndarray, shape (..., nstates)
            Reference state slice.
        s : ndarray, shape (..., nerror)
            Variation.

        Returns
        -------
        ndarray, shape (..., nstates)
            The push-forward of ``s`` (linear in ``s``).
        """
        raise NotImplementedError

    def kinematics(self, x: NDArray) -> NDArray:
        """Time derivative of the configuration, given the state.

        Parameters
        ----------
        x : ndarray, shape (..., nstates)
            State slice.

        Returns
        -------
        ndarray, shape (..., nconf)
            ``ẋ = v``, ``q̇ = ω × q`` or ``Ṙ = RΩ̂`` (flattened).
        """
        raise NotImplementedError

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

    def constraint(self, x_d: NDArray) -> NDArray:
        """Constraint rows of this component.

        Parameters
        ----------
        x_d : ndarray, shape (..., nstates)
            Reference state slice.

        Returns
        -------
        ndarray, shape (..., nconstraint, nerror)
            Rows of ``C(x_d)`` (none for ℝⁿ and SO(3)).
        """
        return np.zeros(x_d.shape[:-1] + (0, self.nerror))

    def project(self, x: NDArray) -> NDArray:
        """Nearest point of the manifold (for states perturbed by round-off).

        Parameters
        ----------
        x : ndarray, shape (..., nstates)
            State slice.

        Returns
        -------
        ndarray, shape (..., nstates)
            The projected state.
        """
        return np.array(x, dtype=float)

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

    # --- spline-fit hooks (taylor branch) ---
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
    # --- end of spline-fit hooks ---


@dataclass(frozen=True)
class Euclidean(Component):
    """Euclidean component ℝⁿ: position ``x`` and velocity ``v = ẋ``.

    Parameters
    ----------
    name : str
        Position name, e.g. ``"x_L"``.
    dim : int, optional
        Dimension n (default 3).
    velocity : str, optional
        Velocity name (default ``"v"`` for ``"x"``, else ``"d" + name``).

    Examples
    --------
    >>> Euclidean("x", dim=2).state_labels
    ['x[0]', 'x[1]', 'v[0]', 'v[1]']
    """

    dim: int = 3
    kind: ClassVar[str] = "euclidean"

    def __init__(self, name: str, dim: int = 3, velocity: str | None = None):
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "velocity", velocity)
        if isinstance(dim, bool) or not isinstance(dim, (int, np.integer)) or dim < 1:
            raise ValueError(f"dim must be a positive integer, got {dim!r}")
        object.__setattr__(self, "dim", int(dim))
        self.__post_init__()

    @property
    def nconf(self) -> int:
        return self.dim

    @property
    def nvel(self) -> int:
        return self.dim

    def _default_velocity(self) -> str:
        return "v" if self.name == "x" else "d" + self.name

    def retract(self, x_d, s):
        return x_d + s

    def error(self, x, x_d, convention="consistent"):
        _check_convention(convention)
        return x - x_d

    def tangent(self, x_d, s):
        return np.broadcast_to(s, np.broadcast_shapes(np.shape(x_d), np.shape(s)))

    def kinematics(self, x):
        return x[..., self.dim :]

    def linear_kinematics(self, x_d):
        n = self.dim
        row = np.concatenate([np.zeros((n, n)), np.eye(n)], axis=1)
        return np.broadcast_to(row, x_d.shape[:-1] + row.shape).copy()

    def validate(self, x, name="x", *, tol=1e-9):
        pass

    # --- spline-fit hooks (taylor branch) ---
    def kinematic_velocity(self, conf):
        """``v = ẋ`` of a configuration Jet (see :meth:`Component.kinematic_velocity`).

        Parameters
        ----------
        conf : Jet, shape (..., dim)

        Returns
        -------
        Jet, shape (..., dim)
        """
        return conf.derivative()
    # --- end of spline-fit hooks ---


@dataclass(frozen=True)
class S2(Component):
    """Unit-sphere component S²: direction ``q`` and angular velocity ``ω``.

    Kinematics ``q̇ = ω × q`` with ``ω · q = 0``. Variation ``s = (ξ, δω)``
    with ``q = exp(ξ̂) q_d`` and ``ω = ω_d + δω``; it satisfies the two
    constraints of the paper's eq. (3): ``q_dᵀ ξ = 0`` and
    ``q_dᵀ δω - ω_dᵀ q̂_d ξ = 0``.

    Parameters
    ----------
    name : str
        Direction name, e.g. ``"q"``.
    velocity : str, optional
        Angular-velocity name (default ``"omega"`` for ``"q"``).

    Examples
    --------
    >>> S2("q").error_labels[:3]
    ['xi[0]', 'xi[1]', 'xi[2]']
    """

    kind: ClassVar[str] = "s2"

    def __init__(self, name: str, velocity: str | None = None):
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "velocity", velocity)
        self.__post_init__()

    @property
    def nconf(self) -> int:
        return 3

    @property
    def nvel(self) -> int:
        return 3

    @property
    def nconstraint(self) -> int:
        return 2

    def _default_velocity(self) -> str:
        return "omega" if self.name == "q" else "omega_" + self.name

    def _error_names(self):
        xi = "xi" if self.name == "q" else "xi_" + self.name
        return xi, "d" + self.velocity_name

    def retract(self, x_d, s):
        q_d, w_d = self.split(x_d)
        xi, dw = self._split_error(s)
        q = np.einsum("...ij,...j->...i", so3_exp(xi), q_d)
        w = w_d + dw
        # Keep ω tangent: remove its (second-order small, for s in N(C))
        # component along q so the retracted state is on TS².
        w = w - np.sum(w * q, axis=-1, keepdims=True) * q
        return np.concatenate([q, w], axis=-1)

    def error(self, x, x_d, convention="consistent"):
        _check_convention(convention)
        q, w = self.split(x)
        q_d, w_d = self.split(x_d)
        xi = np.cross(q_d, q)  # e_q, eq. (4)
        if convention == "paper":
            dw = w - s2_transport(q, w_d)  # e_ω = ω + q̂²ω_d, eq. (4)
        else:
            dw = w - w_d
        return np.concatenate([xi, dw], axis=-1)

    def tangent(self, x_d, s):
        q_d = x_d[..., :3]
        xi, dw = self._split_error(s)
        return np.concatenate(_broadcast_lead(np.cross(xi, q_d), dw), axis=-1)

    def kinematics(self, x):
        q, w = self.split(x)
        return np.cross(w, q)

    def linear_kinematics(self, x_d):
        # ξ̇ = ω̂_d ξ + (I - q_d q_dᵀ) δω (design.md §3; the paper's q_d q_dᵀ ω̂_d ξ
        # agrees on ξ ⊥ q_d, ω̂_d makes C A + Ċ vanish identically, errata 5).
        q_d, w_d = self.split(x_d)
        P = np.eye(3) - q_d[..., :, None] * q_d[..., None, :]
        return np.concatenate([hat(w_d), P], axis=-1)

    def constraint(self, x_d):
        # Paper eq. (3): q_dᵀ ξ = 0 and q_dᵀ δω - ω_dᵀ q̂_d ξ = 0.
        q_d, w_d = self.split(x_d)
        zero = np.zeros_like(q_d)
        row1 = np.concatenate([q_d, zero], axis=-1)
        row2 = np.concatenate([-np.einsum("...i,...ij->...j", w_d, hat(q_d)), q_d], -1)
        return np.stack([row1, row2], axis=-2)

    def project(self, x):
        x = np.array(x, dtype=float)
        q = x[..., :3] / np.linalg.norm(x[..., :3], axis=-1, keepdims=True)
        w = x[..., 3:]
        w = w - np.sum(w * q, axis=-1, keepdims=True) * q
        return np.concatenate([q, w], axis=-1)

    def validate(self, x, name="x", *, tol=1e-9):
        q, w = self.split(np.asarray(x))
        check_unit(q, f"{name} ({self.name})", tol=tol)
        dot = np.abs(np.sum(q * w, axis=-1))
        if np.any(dot > tol * np.maximum(1.0, np.linalg.norm(w, axis=-1))):
            raise ValueError(
                f"{name} ({self.velocity_name}) must be orthogonal to {self.name} "
                f"(ω·q = 0 within tol={tol:g}), got |ω·q| = {float(np.max(dot)):.3g}"
            )

    # --- spline-fit hooks (taylor branch) ---
    def fit_configuration(self, p):
        """``q = p/‖p‖``: exactly unit for every ``p ≠ 0``.

        Parameters
        ----------
        p : ndarray or Jet, shape (..., 3)

        Returns
        -------
        ndarray or Jet, shape (..., 3)
        """
        return p / np.sqrt((p * p).sum(axis=-1))[..., None]

    def fit_velocity(self, conf, vel):
        """``ω - (ω·q) q``: the interpolated ω made tangent to S² at q.

        Parameters
        ----------
        conf : ndarray or Jet, shape (..., 3)
        vel : ndarray or Jet, shape (..., 3)

        Returns
        -------
        ndarray or Jet, shape (..., 3)
        """
        return vel - (vel * conf).sum(axis=-1)[..., None] * conf

    def kinematic_velocity(self, conf):
        """``ω = q × q̇`` of a Jet of unit vectors (⊥ q exactly).

        Parameters
        ----------
        conf : Jet, shape (..., 3)

        Returns
        -------
        Jet, shape (..., 3)
        """
        return np.cross(conf, conf.derivative())
    # --- end of spline-fit hooks ---


@dataclass(frozen=True)
class SO3(Component):
    """Rotation component SO(3): attitude ``R`` and body angular velocity ``Ω``.

    Kinematics ``Ṙ = R Ω̂``. Variation ``s = (η, δΩ)`` with
    ``R = R_d exp(η̂)`` and ``Ω = Ω_d + δΩ``. The consistent error map is
    ``η ≈ e_R``, ``δΩ = Ω - Ω_d``; the paper's eq. (2) uses the transported
    ``e_Ω = Ω - RᵀR_dΩ_d ≈ δΩ - Ω̂_d η`` instead (errata item 2).

    Parameters
    ----------
    name : str
        Attitude name, e.g. ``"R"``.
    velocity : str, optional
        Body angular-velocity name (default ``"Omega"`` for ``"R"``).

    Examples
    --------
    >>> SO3("R").state_labels[:3]
    ['R[0,0]', 'R[0,1]', 'R[0,2]']
    """

    kind: ClassVar[str] = "so3"

    def __init__(self, name: str, velocity: str | None = None):
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "velocity", velocity)
        self.__post_init__()

    @property
    def nconf(self) -> int:
        return 9

    @property
    def nvel(self) -> int:
        return 3

    def _default_velocity(self) -> str:
        return "Omega" if self.name == "R" else "Omega_" + self.name

    def _conf_labels(self):
        return [f"{self.name}[{i},{j}]" for i in range(3) for j in range(3)]

    def _error_names(self):
        eta = "eta" if self.name == "R" else "eta_" + self.name
        return eta, "d" + self.velocity_name

    def rotation(self, x: NDArray) -> NDArray:
        """The rotation matrix of a state slice.

        Parameters
        ----------
        x : ndarray, shape (..., 12)
            State slice of this component.

        Returns
        -------
        ndarray, shape (..., 3, 3)
            ``R`` (the first 9 entries, row-major).
        """
        return x[..., :9].reshape(x.shape[:-1] + (3, 3))

    def retract(self, x_d, s):
        R_d = self.rotation(x_d)
        eta, dW = self._split_error(s)
        R = R_d @ so3_exp(eta)
        return np.concatenate([R.reshape(R.shape[:-2] + (9,)), x_d[..., 9:] + dW], -1)

    def error(self, x, x_d, convention="consistent"):
        _check_convention(convention)
        R, R_d = self.rotation(x), self.rotation(x_d)
        eta = so3_error(R, R_d)  # e_R, eq. (2)
        if convention == "paper":
            dW = x[..., 9:] - so3_transport(R, R_d, x_d[..., 9:])  # e_Ω, eq. (2)
        else:
            dW = x[..., 9:] - x_d[..., 9:]
        return np.concatenate([eta, dW], axis=-1)

    def tangent(self, x_d, s):
        R_d = self.rotation(x_d)
        eta, dW = self._split_error(s)
        dR = R_d @ hat(eta)
        dR, dW = _broadcast_lead(dR.reshape(dR.shape[:-2] + (9,)), dW)
        return np.concatenate([dR, dW], axis=-1)

    def kinematics(self, x):
        R = self.rotation(x)
        dR = R @ hat(x[..., 9:])
        return dR.reshape(dR.shape[:-2] + (9,))

    def linear_kinematics(self, x_d):
        # η̇ = -Ω̂_d η + δΩ (eq. (1) corrected: δΩ = η̇ + Ω̂_d η, errata 1).
        W = -hat(x_d[..., 9:])
        return np.concatenate([W, np.broadcast_to(np.eye(3), W.shape)], axis=-1)

    def project(self, x):
        x = np.array(x, dtype=float)
        U, _, Vt = np.linalg.svd(self.rotation(x))
        R = U @ Vt
        return np.concatenate([R.reshape(R.shape[:-2] + (9,)), x[..., 9:]], axis=-1)

    def validate(self, x, name="x", *, tol=1e-9):
        check_rotation(self.rotation(np.asarray(x)), f"{name} ({self.name})", tol=tol)

    # --- spline-fit hooks (taylor branch) ---
    def fit_coordinates(self, conf):
        """Sign-continuous unit quaternions ``(x, y, z, w)`` of sampled attitudes.

        Interpolating quaternions interpolates on the group (through the
        double cover S³), with no chart singularity and no entry-wise
        interpolation of R.

        Parameters
        ----------
        conf : ndarray, shape (N, 9)
            Rotations (row-major) in time order.

        Returns
        -------
        ndarray, shape (N, 4)

        Raises
        ------
        ValueError
            If neighbouring samples are more than 90° apart.
        """
        from scipy.spatial.transform import Rotation

        p = Rotation.from_matrix(np.asarray(conf, float).reshape(-1, 3, 3)).as_quat()
        d = np.sum(p[1:] * p[:-1], axis=-1)
        p *= np.cumprod(np.r_[1.0, np.where(d < 0, -1.0, 1.0)])[:, None]
        # |p_k · p_k-1| = cos(θ/2) for a rotation θ between neighbouring samples
        bad = np.abs(d) < np.cos(np.pi / 4)
        if np.any(bad):
            k = int(np.argmax(bad))
            angle = np.degrees(2 * np.arccos(min(1.0, abs(d[k]))))
            raise ValueError(f"attitude samples {k} and {k + 1} of {self.name!r} are "
                             f"{angle:.0f}° apart (more than 90°): sample the "
                             "attitude more densely")
        return p

    def fit_configuration(self, p):
        """Flattened ``R(p/‖p‖)`` of quaternions ``(x, y, z, w)``, rational in p.

        Exactly orthogonal for every ``p ≠ 0`` (arrays and Jets).

        Parameters
        ----------
        p : ndarray or Jet, shape (..., 4)

        Returns
        -------
        ndarray or Jet, shape (..., 9)
        """
        x, y, z, w = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
        xx, yy, zz, ww = x * x, y * y, z * z, w * w
        xy, xz, yz, wx, wy, wz = x * y, x * z, y * z, w * x, w * y, w * z
        R = np.stack([ww + xx - yy - zz, 2 * (xy - wz), 2 * (xz + wy),
                      2 * (xy + wz), ww - xx + yy - zz, 2 * (yz - wx),
                      2 * (xz - wy), 2 * (yz + wx), ww - xx - yy + zz], axis=-1)
        return R / (xx + yy + zz + ww)[..., None]

    def kinematic_velocity(self, conf):
        """Body angular velocity ``Ω = (RᵀṘ)^∨`` of a Jet of rotations.

        Takes the skew part of ``RᵀṘ`` (exactly skew for an exact rotation),
        so round-off in R does not leak into Ω. The one implementation of
        this map in ltvgeo (flat maps and fits use it).

        Parameters
        ----------
        conf : Jet, shape (..., 9)
            Row-major rotations, order K.

        Returns
        -------
        Jet, shape (..., 3)
            Order K - 1.
        """
        R = conf.reshape(conf.shape[:-1] + (3, 3))
        S = R.swapaxes(-1, -2) @ R.derivative()
        return np.stack([S[..., 2, 1] - S[..., 1, 2], S[..., 0, 2] - S[..., 2, 0],
                         S[..., 1, 0] - S[..., 0, 1]], axis=-1) * 0.5
    # --- end of spline-fit hooks ---


@dataclass(frozen=True)
class ProductSpace:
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
    """

    components: tuple[Component, ...]
    _offsets: dict = field(init=False, repr=False, compare=False)

    def __init__(self, components):
        if isinstance(components, Component):
            components = [components]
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

    def _compute_offsets(self):
        x = s = v = k = 0
        out = []
        for c in self.components:
            out.append(
                dict(
                    x=slice(x, x + c.nstates),
                    s=slice(s, s + c.nerror),
                    vel=slice(x + c.nconf, x + c.nstates),
                    svel=slice(s + c.nvel, s + c.nerror),
                    acc=slice(v, v + c.nvel),
                    con=slice(k, k + c.nconstraint),
                )
            )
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

    # shape checks -----------------------------------------------------------
    def _x(self, x: ArrayLike, name: str) -> NDArray:
        x = np.asarray(x)
        if x.dtype == object or not np.issubdtype(x.dtype, np.number):
            raise TypeError(f"{name} must be a numeric array, got dtype {x.dtype}")
        if x.ndim < 1 or x.shape[-1] != self.nstates:
            raise ValueError(
                f"{name} must have shape (..., {self.nstates}) (state of "
                f"{self!s}), got {x.shape}"
            )
        return x

    def _s(self, s: ArrayLike, name: str = "s") -> NDArray:
        s = np.asarray(s)
        if s.dtype == object or not np.issubdtype(s.dtype, np.number):
            raise TypeError(f"{name} must be a numeric array, got dtype {s.dtype}")
        if s.ndim < 1 or s.shape[-1] != self.nerror:
            raise ValueError(
                f"{name} must have shape (..., {self.nerror}) (variation of "
                f"{self!s}), got {s.shape}"
            )
        return s

    def __str__(self) -> str:
        names = {"euclidean": lambda c: f"R^{c.dim}", "s2": lambda c: "S2",
                 "so3": lambda c: "SO(3)"}
        return " x ".join(f"{names[c.kind](c)}[{c.name}]" for c in self.components)

    # maps -------------------------------------------------------------------
    def _per_component(self, fn, *arrays, out_key):
        parts = []
        for c, o in zip(self.components, self._offsets):
            parts.append(fn(c, *[a[..., o[k]] for a, k in arrays]))
        return np.concatenate(parts, axis=-1) if out_key else parts

    def retract(self, x_d: ArrayLike, s: ArrayLike) -> NDArray:
        """State reached from ``x_d`` along the variation ``s``.

        Parameters
        ----------
        x_d : array_like, shape (..., nstates)
        s : array_like, shape (..., nerror)

        Returns
        -------
        ndarray, shape (..., nstates)
        """
        x_d, s = self._x(x_d, "x_d"), self._s(s)
        x_d, s = _broadcast_lead(x_d, s)
        return self._per_component(
            lambda c, a, b: c.retract(a, b), (x_d, "x"), (s, "s"), out_key=True
        )

    def error(self, x: ArrayLike, x_d: ArrayLike, *, convention: str = "consistent"
              ) -> NDArray:
        """Error coordinates ``s`` of ``x`` relative to ``x_d``.

        With the default ``convention="consistent"``,
        ``error(retract(x_d, s), x_d) = s + O(|s|²)`` for ``s`` satisfying the
        constraints. ``convention="paper"`` uses the paper's printed maps (2)
        and (4), which differ at first order when the reference rotates.

        Parameters
        ----------
        x, x_d : array_like, shape (..., nstates)
        convention : {"consistent", "paper"}, optional

        Returns
        -------
        ndarray, shape (..., nerror)
        """
        _check_convention(convention)
        x, x_d = self._x(x, "x"), self._x(x_d, "x_d")
        x, x_d = _broadcast_lead(x, x_d)
        return self._per_component(
            lambda c, a, b: c.error(a, b, convention), (x, "x"), (x_d, "x"),
            out_key=True,
        )

    def tangent(self, x_d: ArrayLike, s: ArrayLike) -> NDArray:
        """Push-forward ``d/dε retract(x_d, ε s)|₀`` (linear in ``s``).

        Parameters
        ----------
        x_d : array_like, shape (..., nstates)
        s : array_like, shape (..., nerror)

        Returns
        -------
        ndarray, shape (..., nstates)
        """
        x_d, s = self._x(x_d, "x_d"), self._s(s)
        x_d, s = _broadcast_lead(x_d, s)
        return self._per_component(
            lambda c, a, b: c.tangent(a, b), (x_d, "x"), (s, "s"), out_key=True
        )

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
        return self._per_component(lambda c, a: c.kinematics(a), (x, "x"),
                                   out_key=False)

    def vector_field(self, x: ArrayLike, accelerations: ArrayLike) -> NDArray:
        """State derivative from the kinematics and the stacked accelerations.

        Parameters
        ----------
        x : array_like, shape (..., nstates)
        accelerations : array_like, shape (..., nvel)

        Returns
        -------
        ndarray, shape (..., nstates)
        """
        x = self._x(x, "x")
        acc = np.asarray(accelerations)
        parts = []
        for c, o in zip(self.components, self._offsets):
            parts.append(c.kinematics(x[..., o["x"]]))
            parts.append(np.broadcast_to(acc[..., o["acc"]],
                                         parts[-1].shape[:-1] + (c.nvel,)))
        return np.concatenate(parts, axis=-1)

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

    def constraint(self, x_d: ArrayLike) -> NDArray:
        """Constraint matrix ``C(x_d)``: shape (..., nconstraint, nerror).

        Zero rows when the space has no S² component.

        Parameters
        ----------
        x_d : array_like, shape (..., nstates)
            Reference state.

        Returns
        -------
        ndarray, shape (..., nconstraint, nerror)
            The stacked constraint rows (paper eq. (3) for each S²).
        """
        x_d = self._x(x_d, "x_d")
        C = np.zeros(x_d.shape[:-1] + (self.nconstraint, self.nerror),
                     dtype=np.result_type(x_d.dtype, float))
        for c, o in zip(self.components, self._offsets):
            if c.nconstraint:
                C[..., o["con"], o["s"]] = c.constraint(x_d[..., o["x"]])
        return C

    def project(self, x: ArrayLike) -> NDArray:
        """Nearest valid state (polar factor of R, unit q, ω ⊥ q).

        Parameters
        ----------
        x : array_like, shape (..., nstates)
            State, e.g. perturbed by integration round-off.

        Returns
        -------
        ndarray, shape (..., nstates)
            The projected state.
        """
        x = self._x(x, "x")
        return self._per_component(lambda c, a: c.project(a), (x, "x"), out_key=True)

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


def _broadcast_lead(a: NDArray, b: NDArray) -> tuple[NDArray, NDArray]:
    """Broadcast the leading (batch) axes of two arrays, keeping last axes."""
    lead = np.broadcast_shapes(a.shape[:-1], b.shape[:-1])
    return (np.broadcast_to(a, lead + a.shape[-1:]),
            np.broadcast_to(b, lead + b.shape[-1:]))
