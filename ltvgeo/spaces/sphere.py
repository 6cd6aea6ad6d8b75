"""The unit-sphere component S²: direction ``q`` and angular velocity ``ω``.

Group SO(3) × ℝ³ acting on TS² by ``exp(θ)·(q, ω) = (exp(ŵ) q, ω + δω)``
(left rotation of the direction, θ = (w, δω)); its dexp⁻¹ is that of so(3)
for a left action, ``a − ½ w × a + c(|w|) w × (w × a)``. Kinematics
``q̇ = ω × q`` with ``ω · q = 0``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .. import _checks
from ..geometry import (
    _abs,
    _add,
    _atan2,
    _cross3,
    _dexpinv3,
    _dot3,
    _mul,
    _rotate3,
    _sqrt,
    _sub,
    check_unit,
    hat,
)
from .base import Component, broadcast_lead, tangent_disc

__all__ = ["S2"]


def _tangent(w, q):
    """``w − (w·q) q``: the part of ``w`` tangent at the unit vector ``q``
    (entries as floats or batch rows, like the row kernels)."""
    c = _dot3(w, q)
    return [a - c * b for a, b in zip(w, q)]


def _angle_over_sine(sn, cs):
    """``atan2(sn, cs) / sn`` with the limit 1 at ``sn = 0``."""
    theta = _atan2(sn, cs)
    if type(sn) is float:
        return theta / sn if sn > 0.0 else 1.0
    ok = sn > 0.0
    return np.where(ok, theta / np.where(ok, sn, 1.0), 1.0)


@dataclass(frozen=True)
class S2(Component):
    """Unit-sphere component S²: direction ``q`` and angular velocity ``ω``.

    Kinematics ``q̇ = ω × q`` with ``ω · q = 0``. Variation ``s = (ξ, δω)``
    with ``q = exp(ξ̂) q_d`` and ``ω = ω_d + δω``; it satisfies the two
    constraints of the paper's eq. (3): ``q_dᵀ ξ = 0`` and
    ``q_dᵀ δω - ω_dᵀ q̂_d ξ = 0``.

    Error maps: ``ξ = e_q = q_d × q`` (eq. (4)) with ``δω = ω − ω_d``
    (consistent) or ``e_ω = ω + q̂²ω_d`` (paper, eq. (4)); the geodesic map
    takes ``ξ = ∠(q_d, q) · (q_d × q)/|q_d × q|`` (zero at antipodal points,
    where the axis is undefined).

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
    metric_names: ClassVar[tuple[str, ...]] = ("e_q", "e_omega", "psi_q")
    dims: ClassVar[tuple[int, int]] = (3, 3)
    manifold: ClassVar[str] = "S2"
    headline_metric: ClassVar[str] = "psi_q"

    @property
    def nconstraint(self) -> int:
        return 2

    def _default_velocity(self) -> str:
        return "omega" if self.name == "q" else "omega_" + self.name

    def _error_names(self):
        xi = "xi" if self.name == "q" else "xi_" + self.name
        return xi, "d" + self.velocity_name

    # row kernels -----------------------------------------------------------
    def _act(self, x, th, out, i, j):
        # q <- exp(ŵ) q, ω <- ω + δω
        out[i : i + 3] = _rotate3(th[j : j + 3], x[i : i + 3])
        out[i + 3 : i + 6] = _add(x[i + 3 : i + 6], th[j + 3 : j + 6])

    def _retract(self, x, s, out, i, j):
        # exp(ξ̂) q_d, ω_d + δω, then ω made tangent: its component along q is
        # second-order small for s in N(C) and would leave TS²
        self._act(x, s, out, i, j)
        out[i + 3 : i + 6] = _tangent(out[i + 3 : i + 6], out[i : i + 3])

    def _error(self, x, xd, out, i, j, convention):
        q, w = x[i : i + 3], x[i + 3 : i + 6]
        qd, wd = xd[i : i + 3], xd[i + 3 : i + 6]
        e = _cross3(qd, q)  # e_q = q_d × q, eq. (4)
        if convention == "geodesic":  # angle times axis: the log of S²
            e = _mul(_angle_over_sine(_sqrt(_dot3(e, e)), _dot3(qd, q)), e)
        out[j : j + 3] = e
        dw = _sub(w, wd)
        if convention == "paper":  # e_ω = ω + q̂²ω_d = ω − ω_d + (q·ω_d) q, eq. (4)
            dw = _add(dw, _mul(_dot3(q, wd), q))
        out[j + 3 : j + 6] = dw

    def _dexpinv(self, th, a, out, j, exact):
        # left action: dexp⁻¹_w(a) = a − ½ w × a + c w × (w × a)
        out[j : j + 3] = _dexpinv3(th[j : j + 3], a[j : j + 3], -0.5, exact)
        out[j + 3 : j + 6] = a[j + 3 : j + 6]

    def _renormalize(self, x, out, i):
        # q <- q/‖q‖, ω <- ω − (ω·q) q
        q, w = x[i : i + 3], x[i + 3 : i + 6]
        r = 1.0 / _sqrt(_dot3(q, q))
        q = out[i : i + 3] = [r * a for a in q]
        out[i + 3 : i + 6] = _tangent(w, q)

    def _scale(self, x, out, i, j):
        out[j] = out[j + 1] = out[j + 2] = 1.0
        out[j + 3 : j + 6] = _abs(x[i + 3 : i + 6])

    def _kinematics(self, x, out, i, o):
        out[o : o + 3] = _cross3(x[i + 3 : i + 6], x[i : i + 3])

    def _psi(self, x, xd, i):  # Ψ_q = 1 − q · q_d
        return 1.0 - _dot3(x[i : i + 3], xd[i : i + 3])

    # array maps ------------------------------------------------------------
    def sample(self, x_d, radius, speed, rng, n):
        # uniform on the cap ∠(q, q_d) ≤ radius: cos ∠ uniform in [cos r, 1];
        # q = exp(θ â) q_d with the axis â ⊥ q_d uniform
        q_d, w_d = x_d[:3], x_d[3:]
        r = min(float(radius), np.pi)
        theta = np.arccos(1.0 - rng.uniform(size=n) * (1.0 - np.cos(r)))
        axis = tangent_disc(rng, np.broadcast_to(q_d, (n, 3)), 1.0)
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
        q = (np.cos(theta)[:, None] * q_d
             + np.sin(theta)[:, None] * np.cross(axis, q_d))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        w = w_d - np.sum(w_d * q, axis=1, keepdims=True) * q  # ω_d made tangent
        return np.concatenate([q, w + tangent_disc(rng, q, speed)], axis=1)

    def tangent(self, x_d, s):
        q_d = x_d[..., :3]
        xi, dw = self._split_error(s)
        return np.concatenate(broadcast_lead(np.cross(xi, q_d), dw), axis=-1)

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
        nq = np.linalg.norm(x[..., :3], axis=-1, keepdims=True)
        if not np.all(nq > 0):
            raise ValueError(f"x ({self.name}) must be nonzero to be projected onto "
                             f"the sphere, got {self.name} = 0")
        q = x[..., :3] / nq
        w = x[..., 3:]
        w = w - np.sum(w * q, axis=-1, keepdims=True) * q
        return np.concatenate([q, w], axis=-1)

    def residuals(self, x):
        q, w = self.split(np.asarray(x))
        return {f"|‖{self.name}‖ - 1|": np.abs(np.linalg.norm(q, axis=-1) - 1.0),
                f"{self.velocity_name}·{self.name}": np.abs(np.sum(q * w, axis=-1))}

    def validate(self, x, name="x", *, tol=1e-9):
        q, w = self.split(np.asarray(x))
        tol = _checks.nonnegative(tol, "tol")
        if q.dtype == np.float64:  # fast acceptance; the checks below word a refusal
            dn = np.abs(np.sqrt(np.sum(q * q, axis=-1)) - 1.0)
            dot = np.abs(np.sum(q * w, axis=-1))
            wn = np.sqrt(np.sum(w * w, axis=-1))
            if np.all(dn <= tol) and np.all(dot <= tol * np.maximum(1.0, wn)):
                return
        check_unit(q, f"{name} ({self.name})", tol=tol)
        dot = np.abs(np.sum(q * w, axis=-1))
        if np.any(dot > tol * np.maximum(1.0, np.linalg.norm(w, axis=-1))):
            raise ValueError(
                f"{name} ({self.velocity_name}) must be orthogonal to {self.name} "
                f"(ω·q = 0 within tol={tol:g}), got |ω·q| = {float(np.max(dot)):.3g}"
            )

    # spline-fit hooks (ltvgeo.reference fits sampled states on the manifold)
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
