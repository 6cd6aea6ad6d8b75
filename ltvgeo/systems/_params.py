"""Validation of physical parameters shared by the paper's plants.

The checks are those of :mod:`ltvgeo._checks` (numpy scalars accepted,
``TypeError`` for strings, bools and complex numbers, ``ValueError`` for
values out of range), with the physical ranges of the parameters.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .. import _checks as ck


def positive(value, name: str) -> float:
    """Return ``value`` as a float, or raise unless it is finite and > 0."""
    v = ck.real(value, name, finite=False)
    if not (np.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be a finite positive number, got {value!r}")
    return v


def nonnegative(value, name: str) -> float:
    """Return ``value`` as a float, or raise unless it is finite and >= 0."""
    v = ck.real(value, name, finite=False)
    if not (np.isfinite(v) and v >= 0):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return v


def spd_matrix(J, name: str = "J", *, rtol: float = 1e-10) -> np.ndarray:
    """Return ``J`` as a 3x3 float array, or raise unless symmetric positive definite.

    A 3-vector is taken as a diagonal.
    """
    J = ck.real_array(J, name, what="a 3x3 matrix or its diagonal")
    if J.shape == (3,):
        J = np.diag(J)
    if J.shape != (3, 3):
        raise ValueError(f"{name} must be a 3x3 matrix or a 3-vector diagonal, "
                         f"got shape {J.shape}")
    scale = np.abs(J).max()
    if np.abs(J - J.T).max() > rtol * scale:
        raise ValueError(f"{name} must be symmetric, got max|{name} - {name}ᵀ| = "
                         f"{np.abs(J - J.T).max():.3g}")
    eig = np.linalg.eigvalsh(0.5 * (J + J.T))
    if eig.min() <= 0:
        raise ValueError(f"{name} must be positive definite, got eigenvalues {eig}")
    return 0.5 * (J + J.T)


def vector3(v, name: str) -> np.ndarray:
    """Return ``v`` as a finite float 3-vector, or raise."""
    return ck.real_array(v, name, shape=(3,), what="a 3-vector")


@lru_cache(maxsize=64)
def _inv3_cached(key: bytes) -> np.ndarray:
    return np.linalg.inv(np.frombuffer(key).reshape(3, 3))


def inv3(J: np.ndarray) -> np.ndarray:
    """Inverse of a 3x3 inertia, cached on its value (hot path of accelerations).

    Keyed by the matrix bytes, so parameters changed through ``params`` are
    never served a stale inverse.
    """
    J = np.ascontiguousarray(J, dtype=float)
    return _inv3_cached(J.tobytes())


def member_scalar(v):
    """A parameter that may hold one value per batch member, shaped to
    broadcast against (..., k) vectors: a float, or shape (B, 1)."""
    if type(v) is float:  # the common case, fast
        return v
    v = np.asarray(v)
    return v if v.ndim == 0 else v[..., None]


def matvec(J, v):
    """``J v`` for a 3x3 matrix (or one per batch member, (B, 3, 3))."""
    J = np.asarray(J)
    if J.ndim == 2:
        return v @ J.T
    return np.einsum("...ij,...j->...i", J, v)


def inverse(J):
    """Inverse of a 3x3 inertia, or of one per batch member."""
    J = np.asarray(J)
    return inv3(J) if J.ndim == 2 else np.linalg.inv(J)
