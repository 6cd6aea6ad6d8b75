"""Quadrotor with a cable-suspended point-mass load (paper Section IV-C)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import real
from ..geometry import _hat, cross
from ..plant import ManifoldSystem
from ..reference import Reference, require_nonzero
from ..spaces import S2, SO3, Euclidean, ProductSpace
from ..taylor.protocol import protocol
from ._params import (
    inverse,
    matvec,
    member_scalar,
    nonnegative,
    positive,
    spd_matrix,
)

__all__ = ["QuadrotorLoad"]

E3 = np.array([0.0, 0.0, 1.0])
_I3 = np.eye(3)
_FLOAT = np.dtype(float)
_I3.flags.writeable = False
# The three cross products of the accelerations, w × q, F × q and W × JW, as
# one product of two gathers from Z = (x, F, JW): a × b = a' b' − a'' b''
# with a' = a[1, 2, 0], b' = b[2, 0, 1], a'' = a[2, 0, 1], b'' = b[1, 2, 0]
# (the same operations, in the same order, as geometry.cross); the primed
# factors of all three first, then the double-primed
_PAIRS = ((9, 6), (24, 6), (21, 27))  # w, q; F, q; W, JW: offsets in Z
_A_IDX = np.array([a + i for a, _ in _PAIRS for i in (1, 2, 0)]
                  + [a + i for a, _ in _PAIRS for i in (2, 0, 1)])
_B_IDX = np.array([b + i for _, b in _PAIRS for i in (2, 0, 1)]
                  + [b + i for _, b in _PAIRS for i in (1, 2, 0)])


def _crosses(Z):
    """``(w × q, F × q, W × JW)`` from ``Z = (x, F, JW)``, shape (..., 9)."""
    ab = Z[..., _A_IDX] * Z[..., _B_IDX]
    return ab[..., :9] - ab[..., 9:]


def _dot(a, b):
    """``a · b`` over the last axis (3-vectors), summed in index order, kept
    as a last axis of length 1."""
    ab = a * b
    return (ab[..., 0] + ab[..., 1] + ab[..., 2])[..., None]


def _accelerations_floats(x, u, mQ, mL, L, g, J):
    """The accelerations of one real state on floats (a list each): the
    operations of the array formula, in its order (matrix-vector products
    summed in index order)."""
    q0, q1, q2, w0, w1, w2 = x[6:12]
    b0, b1, b2 = x[14], x[17], x[20]
    W0, W1, W2 = x[21:24]
    f, M0, M1, M2 = u
    F0, F1, F2 = f * b0, f * b1, f * b2
    (J00, J01, J02), (J10, J11, J12), (J20, J21, J22) = J.tolist()
    V0 = J00 * W0 + J01 * W1 + J02 * W2  # JW
    V1 = J10 * W0 + J11 * W1 + J12 * W2
    V2 = J20 * W0 + J21 * W1 + J22 * W2
    d0, d1, d2 = w1 * q2 - w2 * q1, w2 * q0 - w0 * q2, w0 * q1 - w1 * q0  # q̇
    qF = q0 * F0 + q1 * F1 + q2 * F2
    s = qF - mQ * L * (d0 * d0 + d1 * d1 + d2 * d2)
    m, mQL = mQ + mL, mQ * L
    N0 = M0 - (W1 * V2 - W2 * V1)  # M − W × JW
    N1 = M1 - (W2 * V0 - W0 * V2)
    N2 = M2 - (W0 * V1 - W1 * V0)
    (K00, K01, K02), (K10, K11, K12), (K20, K21, K22) = inverse(J).tolist()
    return np.array([
        s * q0 / m - 0.0, s * q1 / m - 0.0, s * q2 / m - g,
        (F1 * q2 - F2 * q1) / mQL, (F2 * q0 - F0 * q2) / mQL,
        (F0 * q1 - F1 * q0) / mQL,
        K00 * N0 + K01 * N1 + K02 * N2, K10 * N0 + K11 * N1 + K12 * N2,
        K20 * N0 + K21 * N1 + K22 * N2])


class QuadrotorLoad(ManifoldSystem):
    """Quadrotor carrying a point-mass load on a massless cable.

    State ``(x_L, v_L, q, ω, R, Ω)`` (24 entries; ``q`` points from the
    quadrotor to the load, so the quadrotor is at ``x_Q = x_L - L q``),
    input ``(f, M)``: thrust along ``R e₃`` and body moment (4). Dynamics
    (paper Section IV-C)::

        (m_Q + m_L)(v̇_L + g e₃) = (q · f R e₃ - m_Q L (q̇ · q̇)) q
        m_Q L ω̇ = -q × f R e₃
        J Ω̇ + Ω × J Ω = M

    Parameters
    ----------
    mQ, mL : float, optional
        Quadrotor and load masses (defaults 0.5 and 0.087; the paper gives
        none, design.md §3).
    L : float, optional
        Cable length (default 1).
    J : array_like, optional
        Quadrotor inertia, symmetric positive definite (default
        ``diag(2.32e-3, 2.32e-3, 4e-3)``).
    g : float, optional
        Gravity (default 9.81).
    name : str, optional

    Examples
    --------
    >>> quad = QuadrotorLoad()
    >>> quad.nstates, quad.ninputs, quad.input_labels
    (24, 4, ['f', 'M[0]', 'M[1]', 'M[2]'])
    """

    param_validators = dict(mQ=positive, mL=positive, L=positive, J=spd_matrix,
                            g=nonnegative)

    def __init__(self, mQ: float = 0.5, mL: float = 0.087, L: float = 1.0,
                 J: ArrayLike = (2.32e-3, 2.32e-3, 4e-3), g: float = 9.81,
                 name: str | None = "quadrotor_load"):
        params = self.check_params(dict(mQ=mQ, mL=mL, L=L, J=J, g=g), "")
        space = ProductSpace([Euclidean("x_L", velocity="v_L"), S2("q"), SO3("R")])
        super().__init__(space, self._accelerations,
                         inputs=["f", "M[0]", "M[1]", "M[2]"], params=params,
                         name=name, vectorized=True)

    #: batches may carry one parameter set per member (leading batch axis)
    member_params = True

    @staticmethod
    def _accelerations(t, x, u, params):
        # the formula of the class docstring in few numpy calls (a filter and
        # the automatic linearization evaluate it at every step): the three
        # cross products in one, dot products summed in index order
        mQ, mL, L, g = (member_scalar(params[k]) for k in ("mQ", "mL", "L", "g"))
        J = params["J"]
        if x.ndim == 1 and x.dtype == _FLOAT and u.dtype == _FLOAT \
                and J.ndim == 2 and type(mQ) is type(mL) is type(L) is type(g) is float:
            return _accelerations_floats(x.tolist(), u.tolist(), mQ, mL, L, g, J)
        q = x[..., 6:9]
        b3 = x[..., 14:21:3]  # R e₃: third column of row-major R
        F = u[..., 0:1] * b3
        JW = matvec(J, x[..., 21:24])
        Z = np.concatenate([x, F, JW], axis=-1)
        c = _crosses(Z)
        qdot = c[..., 0:3]
        qF = _dot(q, F)
        qq = _dot(qdot, qdot)
        vdot = (qF - mQ * L * qq) * q / (mQ + mL) - g * E3
        wdot = c[..., 3:6] / (mQ * L)  # -q × F
        Wdot = matvec(inverse(J), u[..., 1:4] - c[..., 6:9])
        return np.concatenate([vdot, wdot, Wdot], axis=-1)

    def reference(self, load_position, yaw, t_span: tuple[float, float], *,
                  name: str | None = None) -> Reference:
        """Reference from the flat outputs load position ``x_L(t)`` and yaw ``ψ(t)``.

        Differential flatness (paper Section VI-C, after Sreenath et al.
        2013), computed exactly in truncated Taylor arithmetic (x_L up to
        its 6th derivative, ψ up to its 2nd)::

            q = -(ẍ_L + g e₃)/‖ẍ_L + g e₃‖,   ω = q × q̇,   x_Q = x_L - L q
            f R e₃ = m_Q (ẍ_Q + g e₃) + m_L (ẍ_L + g e₃),   f = ‖f R e₃‖
            b₁c = [cos ψ, sin ψ, 0],  b₂ = b₃ × b₁c/‖·‖,  b₁ = b₂ × b₃
            R = [b₁ b₂ b₃],  Ω̂ = RᵀṘ,  M = J Ω̇ + Ω × JΩ

        Parameters
        ----------
        load_position : callable or protocol object
            ``x_L(t)`` -> 3-vector, analytic in ``t`` (or with known
            derivatives, e.g. a degree ≥ 7 spline from
            :func:`ltvgeo.waypoint_trajectory`).
        yaw : callable, protocol object or float
            ``ψ(t)`` (radians); a number means constant yaw.
        t_span : (float, float)
        name : str, optional

        Returns
        -------
        Reference
            With the plant's state and input names.

        Raises
        ------
        TypeError
            If ``yaw`` is neither callable nor a real number, or
            ``load_position`` is not callable.
        FlatSingularityError
            At free fall of the load (``ẍ_L = -g e₃``), zero thrust, or a yaw
            direction parallel to the thrust.

        Examples
        --------
        >>> quad = QuadrotorLoad()
        >>> xL = lambda t: np.array([np.cos(t), np.sin(t), 0.5 * t])
        >>> ref = quad.reference(xL, lambda t: 0.5 * t, (0.0, 10.0))
        >>> x = ref.state(1.0)
        >>> bool(abs(np.linalg.norm(x[6:9]) - 1) < 1e-12)
        True
        """
        p = self.params
        mQ, mL, L, J, g = (p[k] for k in ("mQ", "mL", "L", "J", "g"))
        rotation = self.space.component("R")[1]
        if not callable(yaw):
            psi0 = real(yaw, "yaw")  # a constant yaw angle (radians)

            def yaw(t, psi0=psi0):
                return psi0 + 0 * np.asarray(t)
        if not callable(load_position) and protocol(load_position) is None:
            raise TypeError("load_position must be a callable x_L(t) or an object "
                            "with known derivatives (e.g. a scipy spline), got "
                            f"{type(load_position).__name__}")

        def flat_map(t, xL, psi):
            vL = xL.derivative()
            aL = vL.derivative()
            a = aL + g * E3
            a2 = (a * a).sum(axis=-1)
            require_nonzero(np.sqrt(a2.value), t, "‖ẍ_L + g e₃‖ (load in free fall)")
            na = np.sqrt(a2)
            q = -a / na[..., None]
            qdot = q.derivative()
            w = np.cross(q, qdot)
            aQ = (xL - L * q).derivative().derivative()
            F = mQ * (aQ + g * E3) + mL * a
            F2 = (F * F).sum(axis=-1)
            require_nonzero(np.sqrt(F2.value), t, "thrust ‖f R e₃‖")
            f = np.sqrt(F2)
            b3 = F / f[..., None]
            b1c = np.stack([np.cos(psi), np.sin(psi), 0 * psi], axis=-1)
            c = np.cross(b3, b1c)
            c2 = (c * c).sum(axis=-1)
            require_nonzero(np.sqrt(c2.value), t,
                            "‖b₃ × b₁c‖ (yaw direction parallel to thrust)")
            nc = np.sqrt(c2)
            b2 = c / nc[..., None]
            b1 = np.cross(b2, b3)
            R = np.stack([b1, b2, b3], axis=-1)  # columns b1, b2, b3
            n = len(t)
            W = rotation.kinematic_velocity(R.reshape(n, 9))  # Ω̂ = RᵀṘ
            M = W.derivative() @ J.T + np.cross(W, W @ J.T)
            x = np.concatenate([xL, vL, q, w, R.reshape(n, 9), W], axis=-1)
            u = np.concatenate([f[..., None], M], axis=-1)
            return x, u

        return Reference.from_flat_outputs(flat_map, [load_position, yaw], [6, 2],
                                           t_span, shapes=[(3,), ()],
                                           names=["load_position", "yaw"], name=name,
                                           state_labels=self.state_labels,
                                           input_labels=self.input_labels)

    def variation_matrices(self, x_d: ArrayLike, u_d: ArrayLike
                           ) -> tuple[NDArray, NDArray, NDArray]:
        """Analytic variation-based model ``(A, B, C)`` along ``(x_d, u_d)``.

        The paper's eq. (7) and Appendix A with the corrections of errata 8:
        ``b₄₁ = -q̂_d R_d e₃/(m_Q L)``, ``A₄₃ = -(f_d/(m_Q L)) (R_d e₃)^ q̂_d``,
        ``A₆₆ = J⁻¹((JΩ_d)^ - Ω̂_d J)``; the kinematic blocks use
        ``A₃₃ = ω̂_d`` and ``A₅₅ = -Ω̂_d`` (errata 1, 5).

        Parameters
        ----------
        x_d : array_like, shape (..., 24)
        u_d : array_like, shape (..., 4)

        Returns
        -------
        A : ndarray, shape (..., 18, 18)
        B : ndarray, shape (..., 18, 4)
        C : ndarray, shape (..., 2, 18)
        """
        p = self.params
        mQ, mL, L, J = p["mQ"], p["mL"], p["L"], p["J"]
        x_d, u_d = np.asarray(x_d), np.asarray(u_d)
        lead = x_d.shape[:-1]
        if u_d.shape[:-1] != lead:
            lead = np.broadcast_shapes(lead, u_d.shape[:-1])
            x_d = np.broadcast_to(x_d, lead + (24,))
            u_d = np.broadcast_to(u_d, lead + (4,))
        q, w = x_d[..., 6:9], x_d[..., 9:12]
        R = x_d[..., 12:21].reshape(lead + (3, 3))
        W = x_d[..., 21:24]
        f = u_d[..., 0]
        b3 = R[..., :, 2]
        F = f[..., None] * b3
        qdot = cross(w, q)  # geometry.cross: np.cross's operations, faster
        m = mQ + mL
        I3 = _I3
        qq_T = q[..., :, None] * q[..., None, :]
        hq, hw = _hat(q), _hat(w)
        R_he3 = R @ _hat(E3)
        f_ = f[..., None, None]
        scal = (np.sum(q * F, -1) - mQ * L * np.sum(qdot * qdot, -1))[..., None, None]
        Jinv = inverse(J)

        dt = np.result_type(x_d, u_d, float)
        A = np.zeros(lead + (18, 18), dtype=dt)
        B = np.zeros(lead + (18, 4), dtype=dt)
        A[..., 0:3, 3:6] = I3
        # (m_Q + m_L) δv̇_L rows, eq. (7): A23, A24, A25, b21
        A[..., 3:6, 6:9] = -(scal * I3 + q[..., :, None] * F[..., None, :]) @ hq / m
        A[..., 3:6, 9:12] = 2 * mQ * L * q[..., :, None] * (qdot[..., None, :] @ hq) / m
        A[..., 3:6, 12:15] = -f_ * qq_T @ R_he3 / m
        B[..., 3:6, 0] = (qq_T @ b3[..., :, None])[..., 0] / m
        # ξ̇ = ω̂_d ξ + (I - q_d q_dᵀ) δω
        A[..., 6:9, 6:9] = hw
        A[..., 6:9, 9:12] = I3 - qq_T
        # m_Q L δω̇ rows: A43, A45, b41 (errata 8)
        A[..., 9:12, 6:9] = -f_ * _hat(b3) @ hq / (mQ * L)
        A[..., 9:12, 12:15] = f_ * hq @ R_he3 / (mQ * L)
        B[..., 9:12, 0] = -cross(q, b3) / (mQ * L)
        # η̇ = -Ω̂_d η + δΩ;  J δΩ̇ = ((JΩ_d)^ - Ω̂_d J) δΩ + δM
        A[..., 12:15, 12:15] = -_hat(W)
        A[..., 12:15, 15:18] = I3
        A[..., 15:18, 15:18] = Jinv @ (_hat(W @ J.T) - _hat(W) @ J)
        B[..., 15:18, 1:4] = Jinv
        return A, B, self.space.constraint(x_d, check=False)
