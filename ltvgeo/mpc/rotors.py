"""Map between a quadrotor's (f, M) input and its four rotor thrusts.

Geometry ("+" configuration, body frame b₁ b₂ b₃ with b₃ along the thrust,
e₃ up as in design.md §3): rotor i sits at ``r_i = d (b₁, b₂, −b₁, −b₂)``
and produces the thrust ``f_i b₃`` and the drag torque ``σ_i c f_i b₃``
(spins ``σ = (−1, +1, −1, +1)``: rotors 1 and 3 turn one way, 2 and 4 the
other). Summing forces and moments about the centre of mass,

    f = Σ f_i,    M = Σ (r_i × f_i b₃ + σ_i c f_i b₃),

i.e. ``[f, M₁, M₂, M₃]ᵀ = Γ [f₁, f₂, f₃, f₄]ᵀ`` with

    Γ = [[ 1,  1,  1,  1],
         [ 0,  d,  0, −d],
         [−d,  0,  d,  0],
         [−c,  c, −c,  c]]

(the mixer of Lee, Leok & McClamroch, CDC 2010, eq. (2)). The paper's
quadrotor gives no arm length or torque coefficient; the defaults here are
assumptions for a 0.5 kg vehicle: arm length ``d = 0.17 m`` (0.34 m motor to
motor) and ``c = 0.016 m`` (drag torque per unit thrust, typical of 8–10 inch
propellers, 0.01–0.02 m).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _checks
from .limits import InputLimits, check_order, limit_vector

__all__ = ["ARM_LENGTH", "TORQUE_COEFFICIENT", "rotor_mixer", "rotor_thrusts",
           "rotor_thrust_limits"]

#: Default arm length d (m): centre of mass to rotor axis (an assumption).
ARM_LENGTH = 0.17
#: Default rotor drag-torque coefficient c (m): yaw torque per unit thrust.
TORQUE_COEFFICIENT = 0.016

_SPIN = np.array([-1.0, 1.0, -1.0, 1.0])


def rotor_mixer(arm_length: float = ARM_LENGTH,
                torque_coefficient: float = TORQUE_COEFFICIENT) -> NDArray:
    """The 4 × 4 map Γ with ``(f, M) = Γ (f₁, f₂, f₃, f₄)`` (module docstring).

    Built from the rotor positions and spins (``r_i × f_i b₃ + σ_i c f_i b₃``).

    Parameters
    ----------
    arm_length : float, optional
        d > 0 (m); default :data:`ARM_LENGTH`.
    torque_coefficient : float, optional
        c > 0 (m); default :data:`TORQUE_COEFFICIENT`.

    Returns
    -------
    ndarray, shape (4, 4)

    Examples
    --------
    >>> from ltvgeo.mpc import rotor_mixer
    >>> rotor_mixer(0.2, 0.01)
    array([[ 1.  ,  1.  ,  1.  ,  1.  ],
           [ 0.  ,  0.2 ,  0.  , -0.2 ],
           [-0.2 ,  0.  ,  0.2 ,  0.  ],
           [-0.01,  0.01, -0.01,  0.01]])
    """
    d = _checks.positive(arm_length, "arm_length")
    c = _checks.positive(torque_coefficient, "torque_coefficient")
    e1, e2, e3 = np.eye(3)
    r = d * np.stack([e1, e2, -e1, -e2])
    moments = np.cross(r, e3) + (_SPIN * c)[:, None] * e3
    return np.vstack([np.ones(4), moments.T]) + 0.0  # + 0.0: no negative zeros


def rotor_thrusts(u: ArrayLike, arm_length: float = ARM_LENGTH,
                  torque_coefficient: float = TORQUE_COEFFICIENT) -> NDArray:
    """Rotor thrusts ``(f₁, …, f₄) = Γ⁻¹ (f, M)`` of inputs ``u = (f, M)``.

    Parameters
    ----------
    u : array_like, shape (..., 4)
    arm_length, torque_coefficient : float, optional
        As in :func:`rotor_mixer`.

    Returns
    -------
    ndarray, shape (..., 4)

    Examples
    --------
    Hover of the default quadrotor-load (m_Q + m_L = 0.587 kg): equal thrusts.

    >>> from ltvgeo.mpc import rotor_thrusts
    >>> np.round(rotor_thrusts([0.587 * 9.81, 0.0, 0.0, 0.0]), 4)
    array([1.4396, 1.4396, 1.4396, 1.4396])
    """
    u = _checks.real_array(u, "u", shape=(..., 4))
    G = np.linalg.inv(rotor_mixer(arm_length, torque_coefficient))
    return u @ G.T


def rotor_thrust_limits(f_max: ArrayLike, f_min: ArrayLike = 0.0, *,
                        arm_length: float = ARM_LENGTH,
                        torque_coefficient: float = TORQUE_COEFFICIENT
                        ) -> InputLimits:
    """Per-rotor thrust limits ``f_min ≤ f_i ≤ f_max`` as limits on (f, M).

    For ``input_bounds`` of :func:`~ltvgeo.variation_mpc` on the
    quadrotor-load (input ``(f, M)``).

    Parameters
    ----------
    f_max : float or array_like (4,)
        Largest thrust of each rotor (N).
    f_min : float or array_like (4,), optional
        Smallest thrust (default 0: rotors push only).
    arm_length, torque_coefficient : float, optional
        As in :func:`rotor_mixer`.

    Returns
    -------
    InputLimits
        ``G = Γ⁻¹``, named ``f_1`` … ``f_4``.

    Raises
    ------
    ValueError
        ``f_min > f_max`` for a rotor, or non-finite limits.

    Examples
    --------
    >>> lim = rotor_thrust_limits(1.3 * 1.44)
    >>> lim.names, bool(lim.violation([5.76, 0.0, 0.0, 0.0]) == 0.0)
    (('f_1', 'f_2', 'f_3', 'f_4'), True)
    """
    names = ("f_1", "f_2", "f_3", "f_4")
    hi = limit_vector(f_max, "f_max", 4)
    lo = limit_vector(f_min, "f_min", 4)
    if not (np.isfinite(hi).all() and np.isfinite(lo).all()):
        raise ValueError("rotor thrust limits f_min, f_max must be finite")
    check_order(lo, hi, "rotor_thrust_limits (f_min, f_max)", names)
    G = np.linalg.inv(rotor_mixer(arm_length, torque_coefficient))
    return InputLimits(G, lo, hi, names)
