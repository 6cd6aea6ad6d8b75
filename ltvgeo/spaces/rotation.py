"""The rotation component SO(3): attitude ``R`` and body angular velocity ``Ω``.

Group SO(3) × ℝ³ acting by ``exp(θ)·(R, Ω) = (R exp(η̂), Ω + δΩ)`` (right
rotation, θ = (η, δΩ)); its dexp⁻¹ is that of so(3) for a right action,
``a + ½ η × a + c(|η|) η × (η × a)``. Kinematics ``Ṙ = R Ω̂``; ``R`` is
flattened row-major.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from .. import _checks
from ..geometry import (
    _abs,
    _add,
    _dexpinv3,
    _dot,
    _exp3,
    _gram3,
    _hat3,
    _matmul3,
    _sub,
    _tmatmul3,
    _tmatvec3,
    check_rotation,
    hat,
    so3_exp,
    so3_log,
)
from .base import Component, ball, broadcast_lead, unit_vectors

_EYE3 = np.eye(3)

__all__ = ["SO3"]


def _log_entries(E):
    """``so3_log`` of a 9-block of row-major rotation entries (a 3-block)."""
    A = np.stack(np.broadcast_arrays(*E), axis=-1)  # (..., 9)
    w = so3_log(A.reshape(A.shape[:-1] + (3, 3)))
    return w.tolist() if w.ndim == 1 else list(np.moveaxis(w, -1, 0))


@dataclass(frozen=True)
class SO3(Component):
    """Rotation component SO(3): attitude ``R`` and body angular velocity ``Ω``.

    Kinematics ``Ṙ = R Ω̂``. Variation ``s = (η, δΩ)`` with
    ``R = R_d exp(η̂)`` and ``Ω = Ω_d + δΩ``. The consistent error map is
    ``η ≈ e_R``, ``δΩ = Ω - Ω_d``; the paper's eq. (2) uses the transported
    ``e_Ω = Ω - RᵀR_dΩ_d ≈ δΩ - Ω̂_d η`` instead (errata item 2); the
    geodesic map takes ``η = so3_log(R_dᵀR)``.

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
    metric_names: ClassVar[tuple[str, ...]] = ("e_R", "e_Omega", "psi_R")
    dims: ClassVar[tuple[int, int]] = (9, 3)
    manifold: ClassVar[str] = "SO(3)"
    headline_metric: ClassVar[str] = "psi_R"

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

    # row kernels -----------------------------------------------------------
    def _act(self, x, th, out, i, j):
        # R <- R exp(η̂), Ω <- Ω + δΩ
        out[i : i + 9] = _matmul3(x[i : i + 9], _exp3(th[j : j + 3]))
        out[i + 9 : i + 12] = _add(x[i + 9 : i + 12], th[j + 3 : j + 6])

    def _error(self, x, xd, out, i, j, convention):
        w, wd = x[i + 9 : i + 12], xd[i + 9 : i + 12]
        if convention == "consistent":  # only the skew part of E = R_dᵀR
            d, r = xd[i : i + 9], x[i : i + 9]

            def e(a, b):  # E[a, b] = Σ_c R_d[c, a] R[c, b]
                return d[a] * r[b] + d[a + 3] * r[b + 3] + d[a + 6] * r[b + 6]

            out[j] = 0.5 * (e(2, 1) - e(1, 2))
            out[j + 1] = 0.5 * (e(0, 2) - e(2, 0))
            out[j + 2] = 0.5 * (e(1, 0) - e(0, 1))
            out[j + 3 : j + 6] = _sub(w, wd)
            return
        E = _tmatmul3(xd[i : i + 9], x[i : i + 9])  # R_dᵀ R
        if convention == "geodesic":
            out[j : j + 3] = _log_entries(E)
        else:  # e_R = ½ (E − Eᵀ)^∨, eq. (2)
            out[j] = 0.5 * (E[7] - E[5])
            out[j + 1] = 0.5 * (E[2] - E[6])
            out[j + 2] = 0.5 * (E[3] - E[1])
        if convention == "paper":  # e_Ω = Ω − RᵀR_dΩ_d = Ω − EᵀΩ_d, eq. (2)
            out[j + 3 : j + 6] = _sub(w, _tmatvec3(E, wd))
        else:
            out[j + 3 : j + 6] = _sub(w, wd)

    def _dexpinv(self, th, a, out, j, exact):
        # right action: dexp⁻¹_η(a) = a + ½ η × a + c η × (η × a)
        out[j : j + 3] = _dexpinv3(th[j : j + 3], a[j : j + 3], 0.5, exact)
        out[j + 3 : j + 6] = a[j + 3 : j + 6]

    def _renormalize(self, x, out, i):
        # one Newton–Schulz step towards the polar factor: R (3I − RᵀR)/2
        R = x[i : i + 9]
        out[i : i + 9] = [1.5 * r - 0.5 * m for r, m in zip(R, _matmul3(R, _gram3(R)))]
        out[i + 9 : i + 12] = x[i + 9 : i + 12]

    def _scale(self, x, out, i, j):
        out[j] = out[j + 1] = out[j + 2] = 1.0
        out[j + 3 : j + 6] = _abs(x[i + 9 : i + 12])

    def _kinematics(self, x, out, i, o):  # Ṙ = R Ω̂
        out[o : o + 9] = _matmul3(x[i : i + 9], _hat3(x[i + 9 : i + 12]))

    def _psi(self, x, xd, i):  # Ψ_R = trace(I − R_dᵀR)/2
        return 0.5 * (3.0 - _dot(x[i : i + 9], xd[i : i + 9]))

    # array maps ------------------------------------------------------------
    def sample(self, x_d, radius, speed, rng, n):
        # Haar measure on the ball |η| ≤ r: the angle has density ∝ sin²(θ/2),
        # CDF (θ − sin θ)/(r − sin r), inverted by bisection (to 1e-15 rad)
        r = min(float(radius), np.pi)
        target = rng.uniform(size=n) * (r - np.sin(r))
        lo, hi = np.zeros(n), np.full(n, r)
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            low = mid - np.sin(mid) < target
            lo, hi = np.where(low, mid, lo), np.where(low, hi, mid)
        eta = unit_vectors(rng, n, 3) * (0.5 * (lo + hi))[:, None]
        R = self.rotation(x_d) @ so3_exp(eta)
        return np.concatenate([R.reshape(n, 9), x_d[9:] + ball(rng, n, 3, speed)],
                              axis=1)

    def tangent(self, x_d, s):
        R_d = self.rotation(x_d)
        eta, dW = self._split_error(s)
        dR = R_d @ hat(eta)
        dR, dW = broadcast_lead(dR.reshape(dR.shape[:-2] + (9,)), dW)
        return np.concatenate([dR, dW], axis=-1)

    def linear_kinematics(self, x_d):
        # η̇ = -Ω̂_d η + δΩ (eq. (1) corrected: δΩ = η̇ + Ω̂_d η, errata 1).
        W = -hat(x_d[..., 9:])
        return np.concatenate([W, np.broadcast_to(np.eye(3), W.shape)], axis=-1)

    def project(self, x):
        # nearest rotation in the Frobenius norm: U diag(1, 1, det UVᵀ) Vᵀ
        x = np.array(x, dtype=float)
        U, sv, Vt = np.linalg.svd(self.rotation(x))
        if not np.all(sv[..., -1] > 1e-12 * sv[..., 0]):  # no unique polar factor
            raise ValueError(f"x ({self.name}) must be a nonsingular 3x3 matrix to be "
                             f"projected onto SO(3), got singular values "
                             f"{np.min(sv[..., -1]):.3g} / {np.max(sv[..., 0]):.3g}")
        d = np.sign(np.linalg.det(U @ Vt))
        R = (U * np.stack([np.ones_like(d), np.ones_like(d), d], axis=-1)[..., None, :]
             ) @ Vt
        return np.concatenate([R.reshape(R.shape[:-2] + (9,)), x[..., 9:]], axis=-1)

    def residuals(self, x):
        R = self.rotation(np.asarray(x))
        dev = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max(axis=(-2, -1))
        return {"max|RᵀR - I|": dev, "|det R - 1|": np.abs(np.linalg.det(R) - 1.0)}

    def validate(self, x, name="x", *, tol=1e-9):
        R = self.rotation(np.asarray(x))
        tol = _checks.nonnegative(tol, "tol")
        if R.dtype == np.float64:  # fast acceptance; check_rotation words a refusal
            dev = np.abs(np.swapaxes(R, -1, -2) @ R - _EYE3).max(initial=0.0)
            if dev <= tol and np.all(np.linalg.det(R) > 0):
                return
        check_rotation(R, f"{name} ({self.name})", tol=tol)

    # spline-fit hooks (ltvgeo.reference fits sampled states on the manifold)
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
