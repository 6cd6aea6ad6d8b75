"""Hypothesis strategies for ltvgeo objects (requires hypothesis).

Every strategy shrinks toward a simple object: rotations toward the
identity, unit vectors toward e₃, SPD matrices toward multiples of I,
states toward rest, flat outputs toward constants.

Examples
--------
>>> from hypothesis import given
>>> from ltvgeo.testing.strategies import rotations
>>> @given(rotations())
... def test_orthonormal(R):
...     assert np.allclose(R.T @ R, np.eye(3))
>>> test_orthonormal()
"""

from __future__ import annotations

import numpy as np

try:
    from hypothesis import strategies as st
except ImportError as exc:  # pragma: no cover - exercised without hypothesis
    raise ImportError(
        "ltvgeo.testing.strategies needs hypothesis: pip install 'ltvgeo[test]'"
    ) from exc

from ..geometry import so3_exp

__all__ = [
    "rotations",
    "unit_vectors",
    "tangent_vectors",
    "spd_matrices",
    "states",
    "smooth_attitudes",
    "smooth_paths",
]

_coord = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False, width=64)


def _vec(n, scale=1.0):
    return st.lists(_coord, min_size=n, max_size=n).map(
        lambda v: scale * np.array(v, dtype=float))


@st.composite
def rotations(draw, max_angle: float = np.pi):
    """Rotation matrices ``exp(ŵ)``, ``|w| <= max_angle`` (shrinks to I).

    Parameters
    ----------
    max_angle : float, optional
        Largest rotation angle (default π: all of SO(3)).

    Returns
    -------
    hypothesis.strategies.SearchStrategy
        Strategy of (3, 3) rotation matrices.
    """
    w = draw(_vec(3))
    n = np.linalg.norm(w)
    if n > 1:
        w = w / n
    return so3_exp(w * max_angle)


@st.composite
def unit_vectors(draw):
    """Unit 3-vectors (shrinks toward e₃).

    Returns
    -------
    hypothesis.strategies.SearchStrategy
        Strategy of (3,) unit vectors.
    """
    v = draw(_vec(3)) + np.array([0.0, 0.0, 1.5])
    return v / np.linalg.norm(v)


@st.composite
def tangent_vectors(draw, q, scale: float = 1.0):
    """Vectors orthogonal to the unit vector ``q`` (shrinks to 0).

    Parameters
    ----------
    q : array_like, shape (3,)
        Unit vector.
    scale : float, optional
        Largest entry before the projection onto ``q``'s tangent plane.

    Returns
    -------
    hypothesis.strategies.SearchStrategy
        Strategy of (3,) vectors ``v`` with ``v · q = 0``.
    """
    q = np.asarray(q, dtype=float)
    v = draw(_vec(3, scale))
    return v - (v @ q) * q


@st.composite
def spd_matrices(draw, n: int = 3, min_eig: float = 1e-2, max_eig: float = 10.0):
    """Symmetric positive definite n×n matrices with eigenvalues in [min, max].

    Parameters
    ----------
    n : int, optional
        Size (default 3, e.g. an inertia matrix).
    min_eig, max_eig : float, optional
        Range of the eigenvalues.

    Returns
    -------
    hypothesis.strategies.SearchStrategy
        Strategy of (n, n) SPD matrices.
    """
    eig = np.array(draw(st.lists(st.floats(min_eig, max_eig), min_size=n,
                                 max_size=n)))
    M = draw(_vec(n * n)).reshape(n, n)
    Q, _ = np.linalg.qr(np.eye(n) + M)
    return (Q * eig) @ Q.T


@st.composite
def states(draw, space, speed: float = 1.0):
    """Valid states of ``space``: R ∈ SO(3), unit q with ω ⊥ q, unit z on S¹, any x, v.

    Parameters
    ----------
    space : ProductSpace
        The configuration space.
    speed : float, optional
        Largest velocity entry (and Euclidean position entry).

    Returns
    -------
    hypothesis.strategies.SearchStrategy
        Strategy of flattened states, shape (space.nstates,).
    """
    parts = []
    for c in space.components:
        try:
            component_state = _COMPONENT_STATES[type(c).kind]
        except KeyError:
            raise TypeError(f"no state strategy for the component {c!r} (kind "
                            f"{type(c).kind!r}); register one in "
                            "ltvgeo.testing.strategies._COMPONENT_STATES") from None
        parts.append(component_state(draw, c, speed))
    return np.concatenate(parts)


def _circle_state(draw, c, speed):
    phi = draw(st.floats(-np.pi, np.pi))
    return np.r_[np.cos(phi), np.sin(phi), draw(_vec(1, speed))]


def _sphere_state(draw, c, speed):
    q = draw(unit_vectors())
    return np.r_[q, draw(tangent_vectors(q, speed))]


#: One hypothesis strategy per kind of component (strategies live with the
#: tests' tools, not in ltvgeo.spaces, which does not depend on hypothesis):
#: a new component registers its own here.
_COMPONENT_STATES = {
    "euclidean": lambda draw, c, speed: draw(_vec(2 * c.dim, speed)),
    "s1": _circle_state,
    "s2": _sphere_state,
    "so3": lambda draw, c, speed: np.r_[draw(rotations()).ravel(),
                                        draw(_vec(3, speed))],
}


@st.composite
def smooth_attitudes(draw, rate: float = 1.5):
    """Analytic attitude flat outputs ``R(t) = exp(t â) exp(sin(ωt) b̂)``.

    Parameters
    ----------
    rate : float, optional
        Largest entry of the spin axis ``a``.

    Returns
    -------
    hypothesis.strategies.SearchStrategy
        Strategy of vectorized callables ``R(t)``, usable with
        :meth:`ltvgeo.Pendulum3D.reference`; their ``params`` attribute
        holds ``a``, ``b`` and ``omega``.
    """
    a = draw(_vec(3, rate))
    b = draw(_vec(3, 0.8))
    omega = draw(st.floats(0.2, 2.0))

    def attitude(t):
        t = np.asarray(t)
        return so3_exp(t[..., None] * a) @ so3_exp(np.sin(omega * t)[..., None] * b)

    attitude.params = dict(a=a, b=b, omega=omega)
    return attitude


@st.composite
def smooth_paths(draw, dim: int = 3, amplitude: float = 1.0, harmonics: int = 2):
    """Analytic paths ``x(t) = c + v t + Σ_k a_k sin(ω_k t + φ_k)``.

    Parameters
    ----------
    dim : int, optional
        Dimension of ``x``.
    amplitude : float, optional
        Largest entry of the amplitudes ``a_k``.
    harmonics : int, optional
        Number of sine terms.

    Returns
    -------
    hypothesis.strategies.SearchStrategy
        Strategy of vectorized callables ``x(t)`` (e.g. load positions for
        :meth:`ltvgeo.QuadrotorLoad.reference`); their ``params`` attribute
        holds the coefficients.
    """
    c = draw(_vec(dim))
    v = draw(_vec(dim, 0.5))
    terms = [(draw(_vec(dim, amplitude)), draw(st.floats(0.2, 2.0)),
              draw(st.floats(0.0, 2 * np.pi))) for _ in range(harmonics)]

    def path(t):
        t = np.asarray(t)
        x = c + v * t[..., None]
        for a, w, phi in terms:
            x = x + a * np.sin(w * t[..., None] + phi)
        return x

    path.params = dict(c=c, v=v, terms=terms)
    return path
