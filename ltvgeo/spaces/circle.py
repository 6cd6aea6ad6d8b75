"""The planar-rotation component S¹ ≅ SO(2): a unit vector in ℝ² and its rate.

The state is ``z = (cos φ, sin φ)`` with the angular rate ``ω = φ̇``
(3 entries, kinematics ``ż = ω J z`` with ``J`` the rotation by +90°). The
group SO(2) × ℝ acts by ``exp(θ)·(z, ω) = (Rot(φ) z, ω + δω)``, θ = (φ, δω);
it is commutative, so dexp⁻¹ is the identity and the variation obeys
``φ̇ = δω`` exactly. No constraint rows (``z`` has one degree of freedom and
``s`` has one angle).

This file is the whole component: sizes, labels, maps and metrics. It is
the example of how a new manifold plugs into ltvgeo (docs: Architecture).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..geometry import _atan2, _cos, _sin, _sqrt
from .base import Component

__all__ = ["S1"]


@dataclass(frozen=True)
class S1(Component):
    """Planar-rotation component S¹: unit vector ``z`` in ℝ² and rate ``ω``.

    ``z = (cos φ, sin φ)`` and ``ω = φ̇``; variation ``s = (δφ, δω)`` with
    ``z = Rot(δφ) z_d``, ``ω = ω_d + δω``. Error maps: ``δφ = z_d × z =
    sin(φ − φ_d)`` (consistent and paper: in the plane there is no transport
    of the rate) or ``δφ = atan2(z_d × z, z_d · z)`` (geodesic).

    Parameters
    ----------
    name : str
        Name of the unit vector, e.g. ``"z"``.
    velocity : str, optional
        Rate name (default ``"omega_" + name``).

    Examples
    --------
    >>> c = S1("z")
    >>> c.state_labels, c.error_labels
    (['z[0]', 'z[1]', 'omega_z[0]'], ['phi_z[0]', 'domega_z[0]'])
    >>> x_d = np.array([1.0, 0.0, 0.5])
    >>> np.round(c.error(c.retract(x_d, [0.3, 0.1]), x_d, convention="geodesic"), 12)
    array([0.3, 0.1])
    """

    kind: ClassVar[str] = "s1"
    metric_names: ClassVar[tuple[str, ...]] = ("e_theta", "e_dtheta", "psi_theta")
    dims: ClassVar[tuple[int, int]] = (2, 1)
    manifold: ClassVar[str] = "S1"
    headline_metric: ClassVar[str] = "psi_theta"

    def _default_velocity(self) -> str:
        return "omega_" + self.name

    def _error_names(self):
        return "phi_" + self.name, "d" + self.velocity_name

    # row kernels -----------------------------------------------------------
    def _act(self, x, th, out, i, j):
        c, s = _cos(th[j]), _sin(th[j])
        z0, z1 = x[i], x[i + 1]
        out[i], out[i + 1] = c * z0 - s * z1, s * z0 + c * z1
        out[i + 2] = x[i + 2] + th[j + 1]

    def _error(self, x, xd, out, i, j, convention):
        z0, z1, d0, d1 = x[i], x[i + 1], xd[i], xd[i + 1]
        sn = d0 * z1 - d1 * z0  # z_d × z = sin(φ − φ_d)
        out[j] = _atan2(sn, d0 * z0 + d1 * z1) if convention == "geodesic" else sn
        out[j + 1] = x[i + 2] - xd[i + 2]

    def _renormalize(self, x, out, i):
        r = 1.0 / _sqrt(x[i] * x[i] + x[i + 1] * x[i + 1])
        out[i], out[i + 1], out[i + 2] = x[i] * r, x[i + 1] * r, x[i + 2]

    def _scale(self, x, out, i, j):
        out[j] = 1.0
        out[j + 1] = abs(x[i + 2])

    def _kinematics(self, x, out, i, o):  # ż = ω J z
        w = x[i + 2]
        out[o], out[o + 1] = -w * x[i + 1], w * x[i]

    def _psi(self, x, xd, i):  # Ψ = 1 − z · z_d = 1 − cos(φ − φ_d)
        return 1.0 - (x[i] * xd[i] + x[i + 1] * xd[i + 1])

    # array maps ------------------------------------------------------------
    def sample(self, x_d, radius, speed, rng, n):
        phi = rng.uniform(-1.0, 1.0, n) * min(float(radius), np.pi)
        c, sn = np.cos(phi), np.sin(phi)
        z0, z1 = x_d[0], x_d[1]
        z = np.stack([c * z0 - sn * z1, sn * z0 + c * z1], axis=1)
        return np.concatenate([z, x_d[2] + speed * rng.uniform(-1.0, 1.0, (n, 1))],
                              axis=1)

    def tangent(self, x_d, s):
        x_d, s = np.asarray(x_d), np.asarray(s)
        phi = s[..., 0]
        return np.stack(np.broadcast_arrays(-phi * x_d[..., 1], phi * x_d[..., 0],
                                            s[..., 1]), axis=-1)

    def linear_kinematics(self, x_d):
        # δφ̇ = δω: the action is commutative, no ω_d term
        return np.broadcast_to(np.array([[0.0, 1.0]]), np.shape(x_d)[:-1] + (1, 2)
                               ).copy()

    def project(self, x):
        x = np.array(x, dtype=float)
        nz = np.linalg.norm(x[..., :2], axis=-1, keepdims=True)
        if not np.all(nz > 0):
            raise ValueError(f"x ({self.name}) must be nonzero to be projected onto "
                             f"the circle, got {self.name} = 0")
        z = x[..., :2] / nz
        return np.concatenate([z, x[..., 2:]], axis=-1)

    def residuals(self, x):
        z = np.asarray(x)[..., :2]
        return {f"|‖{self.name}‖ - 1|": np.abs(np.linalg.norm(z, axis=-1) - 1.0)}

    def validate(self, x, name="x", *, tol=1e-9):
        z = np.asarray(x)[..., :2]
        err = np.abs(np.linalg.norm(z, axis=-1) - 1.0)
        if not np.all(err <= tol):
            raise ValueError(
                f"{name} ({self.name}) must be a unit vector in R^2 (|‖z‖ - 1| <= "
                f"tol={tol:g}), got ‖{self.name}‖ - 1 = {float(np.max(err)):.3g}")

    # spline-fit hooks (ltvgeo.reference fits sampled states on the manifold)
    def fit_configuration(self, p):
        """``z = p/‖p‖``: exactly unit for every ``p ≠ 0``.

        Parameters
        ----------
        p : ndarray or Jet, shape (..., 2)

        Returns
        -------
        ndarray or Jet, shape (..., 2)
        """
        return p / np.sqrt((p * p).sum(axis=-1))[..., None]

    def kinematic_velocity(self, conf):
        """``ω = z × ż = z₀ ż₁ − z₁ ż₀`` of a Jet of unit vectors.

        Parameters
        ----------
        conf : Jet, shape (..., 2)

        Returns
        -------
        Jet, shape (..., 1)
        """
        dz = conf.derivative()
        z = conf.truncate(dz.order)
        return (z[..., 0] * dz[..., 1] - z[..., 1] * dz[..., 0])[..., None]
