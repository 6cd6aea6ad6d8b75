"""3D pendulum on SO(3) (paper Section IV-A)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..geometry import _hat, check_rotation, cross
from ..plant import ManifoldSystem
from ..reference import Reference
from ..spaces import SO3, ProductSpace
from ._params import (
    inverse,
    matvec,
    member_scalar,
    nonnegative,
    positive,
    spd_matrix,
    vector3,
)

__all__ = ["Pendulum3D"]

E3 = np.array([0.0, 0.0, 1.0])


class Pendulum3D(ManifoldSystem):
    """Rigid body on a frictionless pivot: ``J Ω̇ + Ω × JΩ = -m g ρ × Rᵀe₃ + u``.

    State ``(R, Ω)`` (12 entries, R row-major), input the body moment ``u``
    (3). Defaults are the paper's Section VI-A values.

    Parameters
    ----------
    J : array_like, optional
        Inertia about the pivot, symmetric positive definite 3x3 (or its
        diagonal). Default ``diag(0.1006, 0.1006, 0.0127)``.
    m : float, optional
        Mass (default 0.2827).
    rho : array_like, optional
        Pivot-to-centre-of-mass vector in the body frame (default ``0.5 e₃``).
    g : float, optional
        Gravity (default 9.81).
    name : str, optional

    Examples
    --------
    >>> p = Pendulum3D()
    >>> p.nstates, p.ninputs, p.input_labels
    (12, 3, ['u[0]', 'u[1]', 'u[2]'])
    """

    param_validators = dict(J=spd_matrix, m=positive, rho=vector3, g=nonnegative)

    def __init__(self, J: ArrayLike = (0.1006, 0.1006, 0.0127), m: float = 0.2827,
                 rho: ArrayLike = (0.0, 0.0, 0.5), g: float = 9.81,
                 name: str | None = "pendulum3d"):
        params = self.check_params(dict(J=J, m=m, rho=rho, g=g), "")
        super().__init__(ProductSpace([SO3("R")]), self._accelerations,
                         inputs=["u[0]", "u[1]", "u[2]"], params=params, name=name,
                         vectorized=True)

    #: batches may carry one parameter set per member (leading batch axis)
    member_params = True

    @staticmethod
    def _accelerations(t, x, u, params):
        J, m, rho, g = params["J"], params["m"], params["rho"], params["g"]
        W = x[..., 9:12]
        Rt_e3 = x[..., 6:9]  # third row of R = Rᵀ e₃
        mg = member_scalar(m) * member_scalar(g)
        rhs = (-cross(W, matvec(J, W)) - mg * cross(rho, Rt_e3) + u)
        return matvec(inverse(J), rhs)

    def reference(self, attitude, t_span: tuple[float, float], *,
                  name: str | None = None) -> Reference:
        """Reference from the flat output ``R_d(t)`` (paper Section VI-A).

        ``Ω̂_d = R_dᵀ Ṙ_d`` and ``u_d = J Ω̇_d + Ω_d × JΩ_d + m g ρ × R_dᵀe₃``,
        computed exactly in truncated Taylor arithmetic from the
        derivatives of ``attitude`` (two orders more than the state).

        Parameters
        ----------
        attitude : callable or protocol object
            ``attitude(t)`` -> 3x3 rotation matrix; an analytic numpy
            expression of ``t`` (write constants as ``0 * t``, ``1 + 0 * t``
            to keep it vectorized), or an object with known derivatives (see
            :mod:`ltvgeo.taylor`).
        t_span : (float, float)
        name : str, optional

        Returns
        -------
        Reference

        Raises
        ------
        ValueError
            If ``attitude(t)`` is not a rotation matrix.

        Examples
        --------
        >>> p = Pendulum3D()
        >>> def R_d(t):
        ...     c, s, z = np.cos(1.5 * t), np.sin(1.5 * t), 0 * t
        ...     return np.array([[c, s, z], [-s, c, z], [z, z, 1 + z]])
        >>> ref = p.reference(R_d, (0.0, 10.0))
        >>> np.round(ref.state(1.0)[9:], 12) + 0.0
        array([ 0. ,  0. , -1.5])
        >>> float(np.abs(ref.input(np.linspace(0, 10, 11))).max()) < 1e-12
        True
        """
        p = self.params
        J, m, rho, g = p["J"], p["m"], p["rho"], p["g"]
        rotation = self.space.components[0]

        def flat_map(t, R):
            check_rotation(R.value, "attitude(t)", tol=1e-8)
            Rt = R.swapaxes(-1, -2)
            M = len(t)
            W = rotation.kinematic_velocity(R.reshape(M, 9))  # Ω̂_d = R_dᵀ Ṙ_d
            Wdot = W.derivative()
            u = (Wdot @ J.T + np.cross(W, W @ J.T)
                 + m * g * np.cross(np.broadcast_to(rho, W.shape), Rt[..., :, 2]))
            x = np.concatenate([R.reshape(M, 9), W], axis=-1)
            return x, u

        return Reference.from_flat_outputs(flat_map, [attitude], [2], t_span,
                                           shapes=[(3, 3)], names=["attitude"],
                                           name=name,
                                           state_labels=self.state_labels,
                                           input_labels=self.input_labels)

    def variation_matrices(self, x_d: ArrayLike, u_d: ArrayLike
                           ) -> tuple[NDArray, NDArray, NDArray]:
        """Analytic variation-based model ``(A, B, C)`` along ``(x_d, u_d)``.

        The paper's Section IV-A matrix corrected (errata 3): the gravity
        block carries ``J⁻¹``, ``A₂₁ = -m g J⁻¹ ρ̂ (R_dᵀe₃)^``, and
        ``B = [0; J⁻¹]``; ``A₁₁ = -Ω̂_d`` from eq. (1) corrected (errata 1).
        ``C`` has no rows.

        Parameters
        ----------
        x_d : array_like, shape (..., 12)
        u_d : array_like, shape (..., 3)

        Returns
        -------
        A : ndarray, shape (..., 6, 6)
        B : ndarray, shape (..., 6, 3)
        C : ndarray, shape (..., 0, 6)
        """
        p = self.params
        J, m, rho, g = p["J"], p["m"], p["rho"], p["g"]
        x_d = np.asarray(x_d)
        Jinv = np.linalg.inv(J)
        W = x_d[..., 9:12]
        lead = x_d.shape[:-1]
        A = np.zeros(lead + (6, 6), dtype=complex if np.iscomplexobj(x_d) else float)
        A[..., :3, :3] = -_hat(W)
        A[..., :3, 3:] = np.eye(3)
        A[..., 3:, :3] = -m * g * Jinv @ _hat(rho) @ _hat(x_d[..., 6:9])
        A[..., 3:, 3:] = Jinv @ (_hat(W @ J.T) - _hat(W) @ J)
        B = np.zeros(lead + (6, 3))
        B[..., 3:, :] = Jinv
        return A, B, np.zeros(lead + (0, 6))
