"""Quadrotor with a cable-suspended point-mass load (paper Section IV-C)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import real
from .._jit import njit
from ..geometry import _hat, cross
from ..plant import ManifoldSystem
from ..reference import Reference, require_nonzero
from ..spaces import S2, SO3, Euclidean, ProductSpace
from ..taylor.protocol import protocol
from ._params import inverse, nonnegative, positive, spd_matrix

__all__ = ["QuadrotorLoad"]

E3 = np.array([0.0, 0.0, 1.0])
_I3 = np.eye(3)
_I3.flags.writeable = False
_FLOAT, _COMPLEX = np.dtype(float), np.dtype(complex)
_NPAR = 22  # (mQ, mL, L, g, J row-major, J⁻¹ row-major)


@njit
def _accelerations_kernel(x, u, c, out):
    """Write the accelerations of the B states ``x`` (24, B) with inputs
    ``u`` (4, B) into ``out`` (9, B): entry ``k`` of every member in row
    ``k``, the integrators' layout (:mod:`ltvgeo.spaces.base`); ``c`` (1 or
    B, 22) holds the parameters ``(mQ, mL, L, g, J, J⁻¹)`` of all members or
    of each.

    Real or complex (the complex step). Products and sums in index order,
    divisions by the masses last, as the formula reads.
    """
    each = c.shape[0] > 1
    for r in range(x.shape[1]):
        p = c[r] if each else c[0]
        mQ, mL, L, g = p[0], p[1], p[2], p[3]
        q0, q1, q2, w0, w1, w2 = x[6, r], x[7, r], x[8, r], x[9, r], x[10, r], x[11, r]
        b0, b1, b2 = x[14, r], x[17, r], x[20, r]  # R e₃ (row-major R)
        W0, W1, W2 = x[21, r], x[22, r], x[23, r]
        f, M0, M1, M2 = u[0, r], u[1, r], u[2, r], u[3, r]
        F0, F1, F2 = f * b0, f * b1, f * b2  # f R e₃
        V0 = p[4] * W0 + p[5] * W1 + p[6] * W2  # J Ω
        V1 = p[7] * W0 + p[8] * W1 + p[9] * W2
        V2 = p[10] * W0 + p[11] * W1 + p[12] * W2
        d0, d1, d2 = w1 * q2 - w2 * q1, w2 * q0 - w0 * q2, w0 * q1 - w1 * q0  # q̇
        qF = q0 * F0 + q1 * F1 + q2 * F2
        mQL = mQ * L
        s = qF - mQL * (d0 * d0 + d1 * d1 + d2 * d2)
        m = mQ + mL
        N0 = M0 - (W1 * V2 - W2 * V1)  # M − Ω × JΩ
        N1 = M1 - (W2 * V0 - W0 * V2)
        N2 = M2 - (W0 * V1 - W1 * V0)
        out[0, r] = s * q0 / m  # v̇_L = s q/(m_Q + m_L) − g e₃
        out[1, r] = s * q1 / m
        out[2, r] = s * q2 / m - g
        out[3, r] = (F1 * q2 - F2 * q1) / mQL  # ω̇ = −q × F/(m_Q L)
        out[4, r] = (F2 * q0 - F0 * q2) / mQL
        out[5, r] = (F0 * q1 - F1 * q0) / mQL
        out[6, r] = p[13] * N0 + p[14] * N1 + p[15] * N2  # Ω̇ = J⁻¹ N
        out[7, r] = p[16] * N0 + p[17] * N1 + p[18] * N2
        out[8, r] = p[19] * N0 + p[20] * N1 + p[21] * N2


@lru_cache(maxsize=64)
def _packed(mQ: float, mL: float, L: float, g: float, J: bytes) -> NDArray:
    Jm = np.frombuffer(J).reshape(3, 3)
    c = np.concatenate([[mQ, mL, L, g], Jm.ravel(), inverse(Jm).ravel()])[None]
    c.flags.writeable = False
    return c


def _parameters(params, lead: tuple) -> NDArray:
    """The kernel's parameter rows: (1, 22), or one row per member of the
    batch ``lead`` (parameters with a leading batch axis)."""
    mQ, mL, L, g, J = params["mQ"], params["mL"], params["L"], params["g"], params["J"]
    if type(mQ) is type(mL) is type(L) is type(g) is float and J.shape == (3, 3):
        if not (J.flags.c_contiguous and J.dtype == _FLOAT):
            J = np.ascontiguousarray(J, dtype=float)
        return _packed(mQ, mL, L, g, J.tobytes())
    B = int(np.prod(lead))
    c = np.empty(lead + (_NPAR,))
    for k, v in enumerate((mQ, mL, L, g)):  # a value, or one per leading member
        v = np.asarray(v, dtype=float)
        c[..., k] = v.reshape(v.shape + (1,) * (len(lead) - v.ndim))
    J = np.asarray(J, dtype=float)
    lj = J.shape[:-2] + (1,) * (len(lead) - J.ndim + 2)
    c[..., 4:13] = J.reshape(lj + (9,))
    c[..., 13:] = inverse(J).reshape(lj + (9,))
    c = c.reshape(B, _NPAR)
    c.flags.writeable = False  # the kernel's one parameter type (read-only)
    return c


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
        # the formula of the class docstring, one compiled kernel for a single
        # state, the complex step's batch and the studies' batches (whose
        # states the integrators hold entry by entry: x.T without a copy)
        lead = x.shape[:-1]
        if u.shape[:-1] != lead:
            lead = np.broadcast_shapes(lead, u.shape[:-1])
            x, u = np.broadcast_to(x, lead + (24,)), np.broadcast_to(u, lead + (4,))
        dt = x.dtype  # float64 or complex128 rows for the kernel
        if not (dt is u.dtype and (dt is _FLOAT or dt is _COMPLEX)):
            dt = _COMPLEX if np.iscomplexobj(x) or np.iscomplexobj(u) else _FLOAT
        X = (x if x.ndim == 2 else x.reshape(-1, 24)).T  # entries first
        U = (u if u.ndim == 2 else u.reshape(-1, 4)).T
        if X.dtype is not dt or not X.flags.c_contiguous:
            X = np.ascontiguousarray(X, dtype=dt)
        if U.dtype is not dt or not U.flags.c_contiguous:
            U = np.ascontiguousarray(U, dtype=dt)
        out = np.empty((9, X.shape[1]), dtype=dt)
        _accelerations_kernel(X, U, _parameters(params, lead), out)
        return out.T if len(lead) == 1 else out.T.reshape(lead + (9,))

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
