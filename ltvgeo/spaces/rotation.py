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

from ..geometry import (
    _cross_entries,
    _dexpinv_entries,
    _exp_entries,
    _matmul_entries,
    _tmatmul_entries,
    check_rotation,
    hat,
    so3_log,
)
from .base import Component, broadcast_lead, is_float

__all__ = ["SO3"]


def _log_entries(E):
    """Entries of ``so3_log`` of the row-major entries of a rotation."""
    if is_float(E[0]):
        return so3_log(np.array(E).reshape(3, 3)).tolist()
    M = np.stack(np.broadcast_arrays(*E), axis=-1)
    w = so3_log(M.reshape(M.shape[:-1] + (3, 3)))
    return np.moveaxis(w, -1, 0)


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
    headline_metric: ClassVar[str] = "psi_R"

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

    @property
    def symbol(self) -> str:
        return "SO(3)"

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
        RE = _matmul_entries(x[i : i + 9], _exp_entries(th[j], th[j + 1], th[j + 2]))
        for k in range(9):
            out[i + k] = RE[k]
        for k in range(3):
            out[i + 9 + k] = x[i + 9 + k] + th[j + 3 + k]

    def _error(self, x, xd, out, i, j, convention):
        R, D = x[i : i + 9], xd[i : i + 9]
        w0, w1, w2 = x[i + 9 : i + 12]
        d0, d1, d2 = xd[i + 9 : i + 12]
        if convention == "consistent":
            # e_R = ½ (E − Eᵀ)^∨ with E = R_dᵀR, eq. (2): off-diagonal entries only
            def e(a, b):  # E[a, b] = Σ_k R_d[k, a] R[k, b]
                return D[a] * R[b] + D[a + 3] * R[b + 3] + D[a + 6] * R[b + 6]

            out[j] = 0.5 * (e(2, 1) - e(1, 2))
            out[j + 1] = 0.5 * (e(0, 2) - e(2, 0))
            out[j + 2] = 0.5 * (e(1, 0) - e(0, 1))
            out[j + 3], out[j + 4], out[j + 5] = w0 - d0, w1 - d1, w2 - d2
            return
        E = _tmatmul_entries(D, R)
        if convention == "geodesic":
            out[j], out[j + 1], out[j + 2] = _log_entries(E)
            out[j + 3], out[j + 4], out[j + 5] = w0 - d0, w1 - d1, w2 - d2
            return
        # paper: e_R as above, e_Ω = Ω − RᵀR_dΩ_d = Ω − EᵀΩ_d, eq. (2)
        out[j] = 0.5 * (E[7] - E[5])
        out[j + 1] = 0.5 * (E[2] - E[6])
        out[j + 2] = 0.5 * (E[3] - E[1])
        out[j + 3] = w0 - (E[0] * d0 + E[3] * d1 + E[6] * d2)
        out[j + 4] = w1 - (E[1] * d0 + E[4] * d1 + E[7] * d2)
        out[j + 5] = w2 - (E[2] * d0 + E[5] * d1 + E[8] * d2)

    def _dexpinv(self, th, a, out, j, exact):
        # right action: dexp⁻¹_η(a) = a + ½ η × a + c η × (η × a)
        out[j], out[j + 1], out[j + 2] = _dexpinv_entries(
            th[j], th[j + 1], th[j + 2], a[j], a[j + 1], a[j + 2], 0.5, exact)
        for k in range(3, 6):
            out[j + k] = a[j + k]

    def _renormalize(self, x, out, i):
        # one Newton–Schulz step towards the polar factor: R (3I − RᵀR)/2
        R = x[i : i + 9]
        RM = _matmul_entries(R, _tmatmul_entries(R, R))
        for k in range(9):
            out[i + k] = 1.5 * R[k] - 0.5 * RM[k]
        for k in range(9, 12):
            out[i + k] = x[i + k]

    def _scale(self, x, out, i, j):
        out[j] = out[j + 1] = out[j + 2] = 1.0
        for k in range(3):
            out[j + 3 + k] = abs(x[i + 9 + k])

    def _kinematics(self, x, out, i, o):
        # Ṙ = R Ω̂: row r of R Ω̂ is r × Ω
        w0, w1, w2 = x[i + 9 : i + 12]
        for r in range(3):
            out[o + 3 * r], out[o + 3 * r + 1], out[o + 3 * r + 2] = _cross_entries(
                x[i + 3 * r], x[i + 3 * r + 1], x[i + 3 * r + 2], w0, w1, w2)

    def _psi(self, x, xd, i):  # Ψ_R = trace(I − R_dᵀR)/2
        return 0.5 * (3.0 - sum(x[i + k] * xd[i + k] for k in range(9)))

    # array maps ------------------------------------------------------------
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
        U, _, Vt = np.linalg.svd(self.rotation(x))
        d = np.sign(np.linalg.det(U @ Vt))
        R = (U * np.stack([np.ones_like(d), np.ones_like(d), d], axis=-1)[..., None, :]
             ) @ Vt
        return np.concatenate([R.reshape(R.shape[:-2] + (9,)), x[..., 9:]], axis=-1)

    def validate(self, x, name="x", *, tol=1e-9):
        check_rotation(self.rotation(np.asarray(x)), f"{name} ({self.name})", tol=tol)
