"""Spherical pendulum on S² (paper Section IV-B)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..geometry import _hat, cross
from ..plant import ManifoldSystem
from ..reference import Reference, require_nonzero
from ..spaces import S2, ProductSpace
from ._params import member_scalar, nonnegative, positive

__all__ = ["SphericalPendulum"]

E3 = np.array([0.0, 0.0, 1.0])


class SphericalPendulum(ManifoldSystem):
    """Point mass on a massless link: ``m l ω̇ = q × (f - m g e₃)``, ``q̇ = ω × q``.

    State ``(q, ω)`` with ``ω · q = 0`` (6 entries), input the force ``f``
    (3) on the mass. The paper gives no mass or length; the defaults are
    ``m = 1``, ``l = 1`` (design.md §3).

    Parameters
    ----------
    m : float, optional
        Mass (default 1).
    l : float, optional
        Link length (default 1).
    g : float, optional
        Gravity (default 9.81).
    name : str, optional

    Examples
    --------
    >>> SphericalPendulum().state_labels
    ['q[0]', 'q[1]', 'q[2]', 'omega[0]', 'omega[1]', 'omega[2]']
    """

    param_validators = dict(m=positive, l=positive, g=nonnegative)

    def __init__(self, m: float = 1.0, l: float = 1.0, g: float = 9.81,
                 name: str | None = "spherical_pendulum"):
        params = self.check_params(dict(m=m, l=l, g=g), "")
        super().__init__(ProductSpace([S2("q")]), self._accelerations,
                         inputs=["f[0]", "f[1]", "f[2]"], params=params, name=name,
                         vectorized=True)

    #: batches may carry one parameter set per member (leading batch axis)
    member_params = True

    @staticmethod
    def _accelerations(t, x, u, params):
        m, l, g = (member_scalar(params[k]) for k in ("m", "l", "g"))
        q = x[..., :3]
        return cross(q, u - m * g * E3) / (m * l)

    def reference(self, tension, t_span: tuple[float, float], *,
                  name: str | None = None) -> Reference:
        """Reference from the flat output: the cable tension ``T_d(t)``.

        Convention (design.md §3): ``T_d`` is the force the cable exerts on
        the mass, pointing from the mass toward the pivot, so
        ``q_d = -T_d/‖T_d‖``, ``ω_d = q_d × q̇_d`` and
        ``f_d = m l q̈_d + m g e₃ - T_d``. The paper's Section VI-B
        ``T_d = 5[cos(π/6) cos 1.5t, cos(π/6) sin 1.5t, sin(π/6)]`` points
        up: the mass hangs below the pivot.

        Parameters
        ----------
        tension : callable or protocol object
            ``tension(t)`` -> 3-vector, analytic in ``t`` (or with known
            derivatives).
        t_span : (float, float)
        name : str, optional

        Returns
        -------
        Reference

        Raises
        ------
        FlatSingularityError
            Where the tension vanishes (the direction is undefined).

        Examples
        --------
        >>> sp = SphericalPendulum()
        >>> T = lambda t: 5 * np.array([np.cos(np.pi / 6) * np.cos(1.5 * t),
        ...                             np.cos(np.pi / 6) * np.sin(1.5 * t),
        ...                             np.sin(np.pi / 6) + 0 * t])
        >>> ref = sp.reference(T, (0.0, 10.0))
        >>> np.round(ref.state(0.0)[:3], 6) + 0.0
        array([-0.866025,  0.      , -0.5     ])
        """
        p = self.params
        m, l, g = p["m"], p["l"], p["g"]

        def flat_map(t, T):
            T2 = (T * T).sum(axis=-1)
            require_nonzero(np.sqrt(T2.value), t, "cable tension ‖T_d‖")
            nT = np.sqrt(T2)
            q = -T / nT[..., None]
            qdot = q.derivative()
            w = np.cross(q, qdot)
            f = m * l * qdot.derivative() + m * g * E3 - T
            return np.concatenate([q, w], axis=-1), f

        return Reference.from_flat_outputs(flat_map, [tension], [2], t_span,
                                           shapes=[(3,)], names=["tension"],
                                           name=name,
                                           state_labels=self.state_labels,
                                           input_labels=self.input_labels)

    def variation_matrices(self, x_d: ArrayLike, u_d: ArrayLike
                           ) -> tuple[NDArray, NDArray, NDArray]:
        """Analytic variation-based model ``(A, B, C)`` along ``(x_d, u_d)``.

        The paper's Section IV-B model corrected (errata 5): the gravity
        block is ``A₂₁ = (f_d - m g e₃)^ q̂_d / (m l)`` (a hat is missing in
        print) and ``A₁₁ = ω̂_d`` (equal to the printed ``q_d q_dᵀ ω̂_d`` on
        N(C), and making ``C A + Ċ = 0`` identically). ``C`` is eq. (3).

        Parameters
        ----------
        x_d : array_like, shape (..., 6)
        u_d : array_like, shape (..., 3)

        Returns
        -------
        A : ndarray, shape (..., 6, 6)
        B : ndarray, shape (..., 6, 3)
        C : ndarray, shape (..., 2, 6)
        """
        p = self.params
        m, l, g = p["m"], p["l"], p["g"]
        x_d, u_d = np.asarray(x_d), np.asarray(u_d)
        q, w = x_d[..., :3], x_d[..., 3:6]
        lead = np.broadcast_shapes(x_d.shape[:-1], u_d.shape[:-1])
        A = np.zeros(lead + (6, 6), dtype=np.result_type(x_d, u_d, float))
        A[..., :3, :3] = _hat(w)
        A[..., :3, 3:] = np.eye(3) - q[..., :, None] * q[..., None, :]
        A[..., 3:, :3] = _hat(u_d - m * g * E3) @ _hat(q) / (m * l)
        B = np.zeros(lead + (6, 3), dtype=A.dtype)
        B[..., 3:, :] = _hat(q) / (m * l)
        return A, B, self.space.constraint(np.broadcast_to(x_d, lead + (6,)),
                                           check=False)
