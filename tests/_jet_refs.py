"""Random analytic, dynamically feasible references with exact Taylor coefficients.

Each builder writes the flat map once in numpy expressions that also accept
:class:`ltvgeo.taylor.Jet` arguments, so the same code yields the values
(order 0) and the exact Taylor coefficients of ``x_d`` and ``u_d`` (truncated
Taylor arithmetic). Used by the controllability tests and docs numbers.
"""

import numpy as np
from scipy.spatial.transform import Rotation

import ltvgeo.taylor as tl
from ltvgeo import Reference
from ltvgeo.taylor import Jet

E3 = np.array([0.0, 0.0, 1.0])


def _hat_const(a):
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]], float)


def _rot(axis, angle):
    """exp(angle * hat(axis)) for a fixed unit axis and a Jet angle (N,)."""
    K = _hat_const(axis)
    s, c = np.sin(angle)[..., None, None], np.cos(angle)[..., None, None]
    return np.eye(3) + s * K + (1 - c) * (K @ K)


def _vee(M):
    return tl.stack([M[..., 2, 1], M[..., 0, 2], M[..., 1, 0]], axis=-1)


def _trig(rng, n=2, amp=1.0):
    """Random analytic scalar function: sum of a few sines (and a linear term)."""
    a = amp * rng.normal(size=n) / n
    w = rng.uniform(0.3, 1.5, size=n)
    p = rng.uniform(0, 2 * np.pi, size=n)
    lin = amp * rng.normal() * 0.5

    def f(t):
        out = lin * t
        for ai, wi, pi in zip(a, w, p):
            out = out + ai * np.sin(wi * t + pi)
        return out

    return f


def _random_unit(rng):
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def random_attitude(rng, speed=1.0):
    """R(t) = R0 exp(th1(t) a^) exp(th2(t) b^) with random analytic angles."""
    R0 = Rotation.random(random_state=rng.integers(1 << 31)).as_matrix()
    a, b = _random_unit(rng), _random_unit(rng)
    th1, th2 = _trig(rng, amp=speed), _trig(rng, amp=speed)
    return lambda t: R0 @ _rot(a, th1(t)) @ _rot(b, th2(t))


def _jet_reference(build, extra, t_span):
    """Reference from ``build(t) -> (x, u)`` written for Jets of order >= extra."""

    def taylor(tt, K):
        x, u = build(Jet.variable(np.asarray(tt, float), K + extra))
        return (np.moveaxis(x.truncate(K).coeffs, 0, 1),
                np.moveaxis(u.truncate(K).coeffs, 0, 1))

    def value(t, i):
        tt = np.atleast_1d(np.asarray(t, float))
        v = taylor(tt, 0)[i][:, 0]
        return v[0] if np.ndim(t) == 0 else v

    return Reference(lambda t: value(t, 0), lambda t: value(t, 1), t_span,
                     taylor=taylor)


def pendulum3d_reference(plant, rng, T=2.0, speed=1.0):
    """Random attitude trajectory for :class:`Pendulum3D`, with its input."""
    p = plant.params
    J, m, rho, g = p["J"], p["m"], p["rho"], p["g"]
    Rf = random_attitude(rng, speed)

    def build(t):
        R = Rf(t)
        W = _vee(R.mT @ R.derivative())
        Wd = W.derivative()
        JW = tl.matmul(W, J.T)
        u = tl.matmul(Wd, J.T) + np.cross(W, JW) + m * g * np.cross(rho, R[..., 2, :])
        N = R.shape[0]
        x = tl.concatenate([R.reshape(N, 9), W], axis=-1)
        return x, u

    return _jet_reference(build, 2, (0.0, T))


def spherical_reference(plant, rng, T=2.0, speed=1.0, spin=None):
    """Random feasible trajectory for :class:`SphericalPendulum`.

    q(t) = R(t) q0 for a random analytic attitude R(t) (or a rotation about
    e3 at rate ``spin`` when given); input f = m l q̈ + m g e3 + τ(t) q.
    """
    p = plant.params
    m, l, g = p["m"], p["l"], p["g"]
    if spin is None:
        Rf = random_attitude(rng, speed)
    else:
        Rf = lambda t: _rot(E3, spin * t)  # noqa: E731
    q0 = _random_unit(rng)
    tau = _trig(rng, amp=5.0)

    def build(t):
        q = tl.matmul(Rf(t), q0)
        qd = q.derivative()
        w = np.cross(q, qd)
        f = m * l * qd.derivative() + m * g * E3 + tau(t)[..., None] * q
        return tl.concatenate([q, w], axis=-1), f

    return _jet_reference(build, 2, (0.0, T))


def quadrotor_reference(plant, rng=None, T=2.0, xL=None, yaw=None):
    """Flat-output reference for :class:`QuadrotorLoad` (design.md §3).

    ``xL(t)`` and ``yaw(t)`` default to random smooth curves (when ``rng``
    is given) or the paper's ``x_L = [cos t, sin t, 0.5 t]``, ``ψ = 0.5 t``.
    """
    p = plant.params
    mQ, mL, L, J, g = (p[k] for k in ("mQ", "mL", "L", "J", "g"))
    if xL is None:
        if rng is None:  # the paper's Section VI-C flat output
            def xL(t):
                return tl.stack([np.cos(t), np.sin(t), 0.5 * t], axis=-1)
        else:
            fx = [_trig(rng, amp=1.0) for _ in range(3)]

            def xL(t):
                return tl.stack([f(t) for f in fx], axis=-1)
    if yaw is None:
        yaw = (lambda t: 0.5 * t) if rng is None else _trig(rng, amp=0.5)

    def build(t):
        x = xL(t)
        v = x.derivative()
        aL = v.derivative()
        q = -tl.normalize(aL + g * E3)
        xQ = x - L * q
        aQ = xQ.derivative().derivative()
        F = mQ * (aQ + g * E3) + mL * (aL + g * E3)
        f = tl.norm(F)
        b3 = F * tl.reciprocal(f)[..., None]
        psi = yaw(t)
        b1c = tl.stack([np.cos(psi), np.sin(psi), 0.0 * psi], axis=-1)
        b2 = tl.normalize(np.cross(b3, b1c))
        b1 = np.cross(b2, b3)
        R = tl.stack([b1, b2, b3], axis=-1)
        W = _vee(R.mT @ R.derivative())
        Wd = W.derivative()
        M = tl.matmul(Wd, J.T) + np.cross(W, tl.matmul(W, J.T))
        w = np.cross(q, q.derivative())
        N = R.shape[0]
        xs = tl.concatenate([x, v, q, w, R.reshape(N, 9), W], axis=-1)
        return xs, tl.concatenate([f[..., None], M], axis=-1)

    return _jet_reference(build, 6, (0.0, T))
