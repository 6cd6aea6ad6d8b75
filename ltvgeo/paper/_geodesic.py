"""The geodesic error map and the LQR law built on it (paper cases only).

:func:`geodesic_error` is the exact inverse of ``space.retract`` (``ξ = log``
on S², ``η = so3_log(R_dᵀR)`` on SO(3)), :func:`interpolate_state` moves a
fraction of the way along it, and :class:`GeodesicFeedback` feeds it back
through an LQR gain table. They serve the reproduction's third error map and
the attraction fractions; the package's spaces will provide the map as an
error convention of their own, and these will then call it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["geodesic_error", "interpolate_state", "GeodesicFeedback"]


def _s2_log(q, q_d):
    """Rotation vector ξ ⊥ q_d, |ξ| < π, with exp(ξ̂) q_d = q."""
    from ..geometry import cross

    c = np.clip(np.sum(q * q_d, axis=-1), -1.0, 1.0)
    axis = cross(q_d, q)
    s = np.linalg.norm(axis, axis=-1)
    theta = np.arctan2(s, c)
    ok = s > 1e-300
    return axis * np.where(ok, theta / np.where(ok, s, 1.0), 1.0)[..., None]


def geodesic_error(space, x, x_d) -> np.ndarray:
    """Geodesic error coordinates: the exact inverse of ``space.retract``.

    ``ξ = log`` on S² (angle times axis, ``|ξ| = ∠(q, q_d)``), ``η =
    so3_log(R_dᵀR)`` on SO(3), velocity differences ``ω − ω_d``, ``Ω − Ω_d``
    and ``x − x_d`` elsewhere. It agrees with the consistent map
    (``ξ = q_d × q``, ``η = e_R``) to first order but does not saturate:
    ``|q_d × q| = sin ∠`` and ``|e_R| = sin θ`` fall back to 0 at 180°,
    the geodesic coordinates grow to π.

    Parameters
    ----------
    space : ProductSpace
    x : array_like, shape (n,) or (B, n)
    x_d : array_like, shape (n,) or (B, n)

    Returns
    -------
    ndarray, shape (B, nerror)

    Examples
    --------
    >>> import numpy as np
    >>> from ltvgeo.paper import geodesic_error
    >>> from ltvgeo.systems import SphericalPendulum
    >>> sp = SphericalPendulum().space
    >>> xd = np.r_[0, 0, -1.0, 0, 0, 0]
    >>> s = np.r_[2.5, 0, 0, 0.3, 0, 0]  # 143° off, ω ⊥ q
    >>> bool(np.allclose(geodesic_error(sp, sp.retract(xd, s), xd), s))
    True
    """
    from ..geometry import so3_log

    x = np.atleast_2d(np.asarray(x, dtype=float))
    x_d = np.broadcast_to(np.asarray(x_d, dtype=float), x.shape)
    B = len(x)
    s = np.empty((B, space.nerror))
    for i, c in enumerate(space.components):
        o = space.slices(i)
        a, ad = x[:, o["x"]], x_d[:, o["x"]]
        s0 = o["s"].start
        if c.kind == "euclidean":
            s[:, o["s"]] = a - ad
        elif c.kind == "s2":
            s[:, s0:s0 + 3] = _s2_log(a[:, :3], ad[:, :3])
            s[:, s0 + 3:s0 + 6] = a[:, 3:] - ad[:, 3:]
        else:
            R, Rd = a[:, :9].reshape(B, 3, 3), ad[:, :9].reshape(B, 3, 3)
            s[:, s0:s0 + 3] = so3_log(np.swapaxes(Rd, -1, -2) @ R)
            s[:, s0 + 3:s0 + 6] = a[:, 9:] - ad[:, 9:]
    return s


def interpolate_state(space, x_d, x0, alpha) -> np.ndarray:
    """States a fraction ``alpha`` of the way from ``x_d`` to ``x0``.

    ``retract(x_d, α · geodesic_error(x0, x_d))``: along geodesics on S² and
    SO(3), linearly in the velocities; ``α = 0`` gives ``x_d``, ``α = 1``
    gives ``x0`` (up to round-off). Used to measure how much of a trial's
    initial error a controller still recovers from.

    Parameters
    ----------
    space : ProductSpace
    x_d, x0 : array_like, shape (n,)
    alpha : float or array_like, shape (A,)

    Returns
    -------
    ndarray, shape (A, n)
    """
    alpha = np.atleast_1d(np.asarray(alpha, dtype=float))
    if alpha.ndim != 1:
        raise ValueError(
            f"alpha must be a scalar or 1-D array, got shape {alpha.shape}")
    x_d = np.asarray(x_d, dtype=float)
    s = geodesic_error(space, x0, x_d)[0]
    X = space.retract(np.broadcast_to(x_d, (len(alpha), len(x_d))),
                      alpha[:, None] * s[None])
    return space.project(X)


class GeodesicFeedback:
    """The LQR law ``u = u_d + K(t) s`` with the geodesic error map.

    A vectorized callable ``u(t, x)`` for :func:`~ltvgeo.simulate`. The
    feedback coordinates are :func:`geodesic_error`, the exact inverse of
    the retraction the linearization is built on; with the default (sine)
    maps the feedback of a 120° cable error is that of a 60° one.

    Parameters
    ----------
    plant : ManifoldSystem
    lqr : FiniteHorizonLQR
    reference : Reference-like
        What ``x_d``, ``u_d`` are read from (e.g. ``Reference.resample``).
    dt : float, optional
        Step of the simulation it is used in: ``K``, ``x_d``, ``u_d`` are
        tabulated on its stage times (other times are evaluated directly).
    """

    def __init__(self, plant, lqr, reference, *, dt: float | None = None):
        self.plant, self.lqr, self.reference = plant, lqr, reference
        self._t0 = float(reference.t_span[0])
        self._h = None
        if dt is not None:
            t0, t1 = lqr.timepts[0], lqr.timepts[-1]
            n = int(round((t1 - t0) / (0.5 * dt)))
            tau = np.linspace(t0, t1, n + 1)
            self._t0, self._h = float(t0), (t1 - t0) / n
            self._K = np.asarray(lqr.K(tau))
            self._xd = np.asarray(reference.state(tau))
            self._ud = np.asarray(reference.input(tau))

    def _at(self, t):
        if self._h is not None:
            j = (t - self._t0) / self._h
            k = int(round(j))
            if abs(j - k) < 1e-6 and 0 <= k < len(self._K):
                return self._K[k], self._xd[k], self._ud[k]
        return (np.asarray(self.lqr.K(t)), np.asarray(self.reference.state(t)),
                np.asarray(self.reference.input(t)))

    def __call__(self, t, x):
        """Input for state(s) ``x`` (shape (n,) or (B, n)) at time ``t``."""
        K, xd, ud = self._at(float(t))
        s = geodesic_error(self.plant.space, x, xd)
        u = ud + s @ K.T
        return u[0] if np.ndim(x) == 1 else u
