"""Geometry of SO(3) and S²: hat/vee, exponential and logarithm, error maps.

Every function accepts a leading batch axis (any number of leading
dimensions): vectors have shape ``(..., 3)`` and matrices ``(..., 3, 3)``.
Conventions (design.md §3): ``hat(x) @ y == cross(x, y)``, ``vee`` inverts
``hat``, ``so3_exp`` is Rodrigues' formula, rotation matrices act on column
vectors and are flattened row-major in state vectors.

Input checks: every public map checks its arguments by default -- finite
entries, rotation matrices (``RᵀR = I``, ``det R = +1``) and unit vectors
within :data:`CHECK_TOL`, skew-symmetric matrices for :func:`vee` -- and
raises ``ValueError`` naming the argument (``TypeError`` for non-numeric or,
where a rotation or a unit vector is expected, complex input), so that
``so3_log(2 * I)`` or ``s2_error(2 * q, q_d)`` cannot return a plausible
wrong value. ``check=False`` skips the checks (garbage in, garbage out) for
inner loops that guarantee their inputs; ltvgeo's own hot paths use the
private kernels at the end of this module, which never check.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _checks as ck

__all__ = [
    "CHECK_TOL",
    "cross",
    "hat",
    "vee",
    "so3_exp",
    "so3_log",
    "so3_error",
    "so3_transport",
    "s2_error",
    "s2_transport",
    "psi_so3",
    "psi_s2",
    "is_rotation",
    "is_unit",
    "check_rotation",
    "check_unit",
]

#: Tolerance of the input checks of the public maps: entries of ``RᵀR - I``,
#: ``‖q‖ - 1`` and of ``M + Mᵀ`` (relative to ``max(1, |M|)``) for ``vee``.
#: Loose enough for matrices and vectors rounded to single precision (~1e-7),
#: tight enough to refuse anything that is not a rotation or a unit vector.
CHECK_TOL = 1e-6

# Below this value of theta**2, log uses the Taylor series of theta/sin(theta)
# (truncation error ~ theta**6/5040 < 1e-20 relative).
_SMALL_THETA2 = 1e-6

# hat(v) = v[..., _HAT_INDEX] * _HAT_SIGN: one gather, no per-entry writes.
_HAT_INDEX = np.array([[0, 2, 1], [2, 0, 0], [1, 0, 0]])
_HAT_SIGN = np.array([[0.0, -1.0, 1.0], [1.0, 0.0, -1.0], [-1.0, 1.0, 0.0]])
_CROSS_1 = np.array([1, 2, 0])
_CROSS_2 = np.array([2, 0, 1])


def _vectors(v: ArrayLike, name: str) -> NDArray:
    try:
        v = np.asarray(v)
    except ValueError as exc:  # ragged nested sequences
        raise TypeError(f"{name} must be a numeric array: {exc}") from None
    if v.dtype.kind not in "biufc":  # (cheaper than np.issubdtype: hot path)
        raise TypeError(f"{name} must be a numeric array, got dtype {v.dtype}")
    if v.ndim < 1 or v.shape[-1] != 3:
        raise ValueError(f"{name} must have shape (..., 3), got {v.shape}")
    return v


def _matrices(m: ArrayLike, name: str) -> NDArray:
    try:
        m = np.asarray(m)
    except ValueError as exc:  # ragged nested sequences
        raise TypeError(f"{name} must be a numeric array: {exc}") from None
    if m.dtype.kind not in "biufc":
        raise TypeError(f"{name} must be a numeric array, got dtype {m.dtype}")
    if m.ndim < 2 or m.shape[-2:] != (3, 3):
        raise ValueError(f"{name} must have shape (..., 3, 3), got {m.shape}")
    return m


def _check_flag(check) -> bool:
    return check if check is True or check is False else ck.boolean(check, "check")


def _finite(a: NDArray, name: str) -> NDArray:
    """``a`` (real or complex) if all its entries are finite, else ValueError."""
    if not np.isfinite(a).all():
        idx = tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])
        where = f" at index {idx}" if idx else ""
        raise ValueError(f"{name} must be finite, got {a[idx]}{where}")
    return a


def _real(a: NDArray, name: str, what: str) -> NDArray:
    if np.iscomplexobj(a):
        raise TypeError(f"{name} must be real ({what}), got complex entries")
    return a


def _rotations(R: ArrayLike, name: str, check: bool) -> NDArray:
    """Rotation-matrix argument: checked (see :func:`check_rotation`) or not."""
    if _check_flag(check):
        return check_rotation(R, name, tol=CHECK_TOL)
    return _matrices(R, name)


def _units(q: ArrayLike, name: str, check: bool) -> NDArray:
    """Unit-vector argument: checked (see :func:`check_unit`) or not."""
    if _check_flag(check):
        return check_unit(q, name, tol=CHECK_TOL)
    return _vectors(q, name)


def _finite_vectors(v: ArrayLike, name: str, check: bool) -> NDArray:
    v = _vectors(v, name)
    return _finite(v, name) if _check_flag(check) else v


def hat(v: ArrayLike, *, check: bool = True) -> NDArray:
    """Skew-symmetric matrix of a 3-vector: ``hat(v) @ y == cross(v, y)``.

    Parameters
    ----------
    v : array_like, shape (..., 3)
        Vector(s); real or complex.
    check : bool, optional
        Refuse non-finite entries (default); ``False`` skips the check.

    Returns
    -------
    ndarray, shape (..., 3, 3)

    Raises
    ------
    TypeError
        Non-numeric ``v``.
    ValueError
        Wrong shape, or (``check``) a NaN or infinite entry.

    Examples
    --------
    >>> hat([1.0, 2.0, 3.0])
    array([[ 0., -3.,  2.],
           [ 3.,  0., -1.],
           [-2.,  1.,  0.]])
    """
    return _hat(_finite_vectors(v, "v", check))


def _hat(v: NDArray) -> NDArray:
    """:func:`hat` without the checks (arrays of shape (..., 3))."""
    v = np.asarray(v)
    return v[..., _HAT_INDEX] * _HAT_SIGN


def cross(a: ArrayLike, b: ArrayLike) -> NDArray:
    """Cross product over the last axis, ``a × b`` (fast for small arrays).

    Same result as :func:`numpy.cross` for 3-vectors with broadcasting of the
    leading axes, a few times faster on single vectors; analytic, so complex
    arguments pass through. Like :func:`numpy.cross` it does not check its
    arguments (it is the package's inner-loop product).

    Parameters
    ----------
    a, b : array_like, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 3)

    Examples
    --------
    >>> cross([1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    array([0., 0., 1.])
    """
    a, b = np.asarray(a), np.asarray(b)
    return a[..., _CROSS_1] * b[..., _CROSS_2] - a[..., _CROSS_2] * b[..., _CROSS_1]


def vee(M: ArrayLike, *, check: bool = True) -> NDArray:
    """Inverse of :func:`hat`: the vector of a skew-symmetric matrix.

    Only the entries below the diagonal are read, ``vee(M) = [M21, M02, M10]``,
    so ``vee(hat(v)) == v`` exactly. ``M`` must be skew-symmetric: by default
    a matrix with ``max|M + Mᵀ| > CHECK_TOL · max(1, max|M|)`` is refused
    (for a general matrix take its skew part ``(M - Mᵀ)/2`` first).

    Parameters
    ----------
    M : array_like, shape (..., 3, 3)
        Real or complex.
    check : bool, optional
        Refuse non-finite or non-skew-symmetric ``M`` (default).

    Returns
    -------
    ndarray, shape (..., 3)

    Raises
    ------
    TypeError
        Non-numeric ``M``.
    ValueError
        Wrong shape, or (``check``) non-finite or not skew-symmetric.

    Examples
    --------
    >>> vee(hat([1.0, 2.0, 3.0]))
    array([1., 2., 3.])
    """
    M = _matrices(M, "M")
    if _check_flag(check):
        _finite(M, "M")
        asym = np.abs(M + np.swapaxes(M, -1, -2)).max(initial=0.0)
        scale = max(1.0, float(np.abs(M).max(initial=0.0)))
        if asym > CHECK_TOL * scale:
            raise ValueError(
                f"M must be skew-symmetric (M = -Mᵀ within {CHECK_TOL:g} of "
                f"max(1, |M|)), got max|M + Mᵀ| = {asym:.3g}; pass the skew "
                f"part (M - Mᵀ)/2 for a general matrix")
    return np.stack([M[..., 2, 1], M[..., 0, 2], M[..., 1, 0]], axis=-1)


def so3_exp(w: ArrayLike, *, check: bool = True) -> NDArray:
    """Rotation matrix ``exp(hat(w))`` by Rodrigues' formula.

    ``exp(ŵ) = I + (sin θ/θ) ŵ + ((1 - cos θ)/θ²) ŵ²`` with ``θ² = w·w``,
    the second coefficient in the half-angle form ``2 (sin(θ/2)/θ)²`` (no
    cancellation at small θ) and ``θ = sqrt(θ² + 1e-300)``, so ``w = 0``
    gives the limits 1 and 1/2 exactly without a branch. Both coefficients
    are even in θ and written with ``w·w`` (not ``|w|²``): the formula is
    analytic and accepts complex ``w``.

    Parameters
    ----------
    w : array_like, shape (..., 3)
        Rotation vector(s) (axis times angle, radians).
    check : bool, optional
        Refuse non-finite entries (default).

    Returns
    -------
    ndarray, shape (..., 3, 3)

    Raises
    ------
    TypeError
        Non-numeric ``w``.
    ValueError
        Wrong shape, or (``check``) a NaN or infinite entry.

    Examples
    --------
    >>> R = so3_exp([0.0, 0.0, np.pi / 2])
    >>> np.allclose(R @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    True
    """
    w = _finite_vectors(w, "w", check)
    W = _hat(w)
    theta = np.sqrt(np.einsum("...i,...i->...", w, w) + 1e-300)
    a = np.sin(theta) / theta
    b = np.sin(0.5 * theta) / theta
    b = 2.0 * b * b
    return np.eye(3) + a[..., None, None] * W + b[..., None, None] * (W @ W)


def so3_log(R: ArrayLike, *, check: bool = True) -> NDArray:
    """Rotation vector ``w`` with ``so3_exp(w) == R`` and ``|w| <= π``.

    Robust over the whole group: the angle is ``atan2(sin θ, cos θ)`` from
    the skew and trace parts, small angles use ``θ/sin θ`` by its Taylor
    series, and for ``θ > π/2`` the axis is read from the symmetric part
    ``(R + Rᵀ)/2 - cos θ I = (1 - cos θ) a aᵀ`` (well conditioned up to and at
    θ = π), with its sign fixed by the skew part. At exactly θ = π the sign
    of the axis is arbitrary (both are valid logarithms).

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        Rotation matrices.
    check : bool, optional
        Refuse anything but rotation matrices within :data:`CHECK_TOL`
        (default; see :func:`check_rotation`): the formula returns a
        plausible but meaningless vector for e.g. ``2 I`` or a reflection.

    Returns
    -------
    ndarray, shape (..., 3)

    Raises
    ------
    TypeError
        Non-numeric or (``check``) complex ``R``.
    ValueError
        Wrong shape, or (``check``) not a rotation matrix.

    Examples
    --------
    >>> w = np.array([0.3, -0.2, 0.1])
    >>> np.allclose(so3_log(so3_exp(w)), w)
    True
    """
    return _so3_log(_rotations(R, "R", check))


def _so3_log(R: NDArray) -> NDArray:
    """:func:`so3_log` without the checks."""
    R = np.asarray(R, dtype=float)
    s = 0.5 * np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0],
                        R[..., 1, 0] - R[..., 0, 1]], axis=-1)  # sin θ · a
    sin_t = np.linalg.norm(s, axis=-1)
    cos_t = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    theta = np.arctan2(sin_t, cos_t)

    # θ <= π/2: w = s θ / sin θ (series for tiny θ: θ/sin θ = 1 + θ²/6 + 7θ⁴/360).
    t2 = theta**2
    small = t2 < _SMALL_THETA2
    safe_sin = np.where(small | (cos_t < 0), 1.0, sin_t)
    factor = np.where(small, 1 + t2 / 6 + 7 * t2**2 / 360, theta / safe_sin)
    w_near = s * factor[..., None]

    # θ > π/2: axis from the symmetric part.
    sym = 0.5 * (R + np.swapaxes(R, -1, -2)) - cos_t[..., None, None] * np.eye(3)
    diag = np.diagonal(sym, axis1=-2, axis2=-1)
    k = np.argmax(diag, axis=-1)
    col = np.take_along_axis(sym, k[..., None, None], axis=-1)[..., 0]
    axis = col / np.linalg.norm(col, axis=-1, keepdims=True).clip(1e-300)
    sign = np.where(np.sum(axis * s, axis=-1) < 0, -1.0, 1.0)
    w_far = axis * (sign * theta)[..., None]

    return np.where((cos_t < 0)[..., None], w_far, w_near)


def so3_error(R: ArrayLike, R_d: ArrayLike, *, check: bool = True) -> NDArray:
    """Attitude error ``e_R = ½ (R_dᵀ R - Rᵀ R_d)^∨`` (paper eq. (2)).

    ``e_R = sin θ · a`` for ``R_dᵀR = exp(θ â)``, so ``e_R = η + O(|η|³)`` for
    ``R = R_d exp(η̂)``.

    Parameters
    ----------
    R, R_d : array_like, shape (..., 3, 3)
        Actual and desired rotation matrices.
    check : bool, optional
        Refuse anything but rotation matrices (default).

    Returns
    -------
    ndarray, shape (..., 3)

    Raises
    ------
    TypeError, ValueError
        As :func:`so3_log`, naming ``R`` or ``R_d``.

    Examples
    --------
    >>> R_d = np.eye(3)
    >>> np.allclose(so3_error(so3_exp([1e-3, 0, 0]), R_d), [1e-3, 0, 0])
    True
    """
    R = _rotations(R, "R", check)
    R_d = _rotations(R_d, "R_d", check)
    E = np.swapaxes(R_d, -1, -2) @ R
    return 0.5 * vee(E - np.swapaxes(E, -1, -2), check=False)


def so3_transport(R: ArrayLike, R_d: ArrayLike, Omega_d: ArrayLike, *,
                  check: bool = True) -> NDArray:
    """Transport map ``Rᵀ R_d Ω_d`` of the paper's eq. (2).

    Parameters
    ----------
    R, R_d : array_like, shape (..., 3, 3)
        Rotation matrices.
    Omega_d : array_like, shape (..., 3)
    check : bool, optional
        Refuse non-rotations and a non-finite ``Omega_d`` (default).

    Returns
    -------
    ndarray, shape (..., 3)

    Raises
    ------
    TypeError, ValueError
        As :func:`so3_log` and :func:`hat`, naming the argument.
    """
    R = _rotations(R, "R", check)
    R_d = _rotations(R_d, "R_d", check)
    Omega_d = _finite_vectors(Omega_d, "Omega_d", check)
    return np.einsum("...ji,...jk,...k->...i", R, R_d, Omega_d)


def s2_error(q: ArrayLike, q_d: ArrayLike, *, check: bool = True) -> NDArray:
    """Direction error ``e_q = q_d × q`` (paper eq. (4)).

    For ``q = exp(ξ̂) q_d`` with ``ξ ⊥ q_d``, ``e_q = ξ + O(|ξ|³)``.

    Parameters
    ----------
    q, q_d : array_like, shape (..., 3)
        Actual and desired unit vectors.
    check : bool, optional
        Refuse anything but unit vectors within :data:`CHECK_TOL` (default;
        see :func:`check_unit`).

    Returns
    -------
    ndarray, shape (..., 3)

    Raises
    ------
    TypeError
        Non-numeric or (``check``) complex input.
    ValueError
        Wrong shape, or (``check``) not a unit vector, naming ``q`` or ``q_d``.

    Examples
    --------
    >>> s2_error([0.0, 1.0, 0.0], [1.0, 0.0, 0.0])
    array([0., 0., 1.])
    """
    q = _units(q, "q", check)
    q_d = _units(q_d, "q_d", check)
    return np.cross(q_d, q)


def s2_transport(q: ArrayLike, omega_d: ArrayLike, *, check: bool = True) -> NDArray:
    """Transport map ``-q̂² ω_d`` of the paper's eq. (4).

    ``-q̂² ω = (I - q qᵀ) ω`` for unit ``q``: the part of ``ω_d`` orthogonal
    to ``q``.

    Parameters
    ----------
    q : array_like, shape (..., 3)
        Unit vector(s).
    omega_d : array_like, shape (..., 3)
    check : bool, optional
        Refuse a non-unit ``q`` and a non-finite ``omega_d`` (default).

    Returns
    -------
    ndarray, shape (..., 3)

    Raises
    ------
    TypeError, ValueError
        As :func:`s2_error`, naming the argument.
    """
    q = _units(q, "q", check)
    omega_d = _finite_vectors(omega_d, "omega_d", check)
    return -np.cross(q, np.cross(q, omega_d))


def psi_so3(R: ArrayLike, R_d: ArrayLike, *, check: bool = True) -> NDArray:
    """Configuration error ``Ψ_R = trace(I - R_dᵀ R)/2`` in [0, 2].

    Parameters
    ----------
    R, R_d : array_like, shape (..., 3, 3)
        Rotation matrices.
    check : bool, optional
        Refuse anything but rotation matrices (default).

    Returns
    -------
    ndarray, shape (...)

    Raises
    ------
    TypeError, ValueError
        As :func:`so3_error`.

    Examples
    --------
    >>> float(psi_so3(np.diag([1.0, -1.0, -1.0]), np.eye(3)))
    2.0
    """
    R = _rotations(R, "R", check)
    R_d = _rotations(R_d, "R_d", check)
    return 0.5 * (3.0 - np.einsum("...ij,...ij->...", R_d, R))


def psi_s2(q: ArrayLike, q_d: ArrayLike, *, check: bool = True) -> NDArray:
    """Configuration error ``Ψ_q = 1 - q · q_d`` in [0, 2].

    Parameters
    ----------
    q, q_d : array_like, shape (..., 3)
        Unit vectors.
    check : bool, optional
        Refuse anything but unit vectors (default).

    Returns
    -------
    ndarray, shape (...)

    Raises
    ------
    TypeError, ValueError
        As :func:`s2_error`.
    """
    q = _units(q, "q", check)
    q_d = _units(q_d, "q_d", check)
    return 1.0 - np.sum(q * q_d, axis=-1)


def _tol(tol) -> float:
    return ck.nonnegative(tol, "tol")


def _label(name) -> str:
    if not isinstance(name, str):
        raise TypeError(f"name must be a str (the argument's name, for "
                        f"messages), got {ck._show(name)}")
    return name


def is_rotation(R: ArrayLike, *, tol: float = 1e-9) -> NDArray | bool:
    """Whether ``R`` is a rotation matrix: ``‖RᵀR - I‖_max <= tol``, det > 0.

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
    tol : float, optional
        Tolerance on the entries of ``RᵀR - I`` (>= 0).

    Returns
    -------
    bool or ndarray of bool, shape (...)
        False for non-finite or complex matrices.

    Raises
    ------
    TypeError
        Non-numeric ``R`` or a ``tol`` that is not a real number.
    ValueError
        Wrong shape of ``R``, or a negative or non-finite ``tol``.

    Examples
    --------
    >>> is_rotation(np.eye(3)), is_rotation(np.diag([1.0, 1.0, -1.0]))
    (True, False)
    """
    R = _matrices(R, "R")
    tol = _tol(tol)
    if np.iscomplexobj(R):
        return np.zeros(R.shape[:-2], bool) if R.ndim > 2 else False
    with np.errstate(invalid="ignore"):
        dev = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max(axis=(-2, -1))
        ok = (dev <= tol) & (np.linalg.det(R) > 0) & np.isfinite(R).all((-2, -1))
    return bool(ok) if ok.ndim == 0 else ok


def is_unit(q: ArrayLike, *, tol: float = 1e-9) -> NDArray | bool:
    """Whether ``q`` has unit Euclidean norm: ``|‖q‖ - 1| <= tol``.

    Parameters
    ----------
    q : array_like, shape (..., 3)
    tol : float, optional
        Tolerance (>= 0).

    Returns
    -------
    bool or ndarray of bool, shape (...)
        False for non-finite or complex vectors.

    Raises
    ------
    TypeError
        Non-numeric ``q`` or a ``tol`` that is not a real number.
    ValueError
        Wrong shape of ``q``, or a negative or non-finite ``tol``.

    Examples
    --------
    >>> is_unit([0.0, 0.6, 0.8]), is_unit([1.0, 1.0, 0.0])
    (True, False)
    """
    q = _vectors(q, "q")
    tol = _tol(tol)
    if np.iscomplexobj(q):
        return np.zeros(q.shape[:-1], bool) if q.ndim > 1 else False
    with np.errstate(invalid="ignore"):
        ok = np.abs(np.linalg.norm(q, axis=-1) - 1.0) <= tol
    return bool(ok) if ok.ndim == 0 else ok


def check_rotation(R: ArrayLike, name: str = "R", *, tol: float = 1e-9) -> NDArray:
    """Return ``R`` as a float array or raise if it is not a rotation matrix.

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
    name : str
        Argument name used in the error message.
    tol : float, optional
        Tolerance passed to :func:`is_rotation`.

    Returns
    -------
    ndarray

    Raises
    ------
    TypeError
        If ``R`` is not numeric, or complex.
    ValueError
        If the shape is wrong, entries are not finite, or ``R`` is not in SO(3).
    """
    name = _label(name)
    R = _real(_matrices(R, name), name, "a rotation matrix")
    R = _finite(np.asarray(R, dtype=float), name)
    ok = np.asarray(is_rotation(R, tol=tol))
    if not ok.all():
        bad = np.argwhere(~ok)[0] if ok.ndim else ()
        Rb = R[tuple(bad)]
        dev = np.abs(Rb.T @ Rb - np.eye(3)).max()
        where = f" at index {tuple(int(i) for i in bad)}" if ok.ndim else ""
        raise ValueError(
            f"{name} must be a rotation matrix (RᵀR = I, det R = +1 within "
            f"tol={tol:g}){where}: max|RᵀR - I| = {dev:.3g}, "
            f"det = {np.linalg.det(Rb):.6g}"
        )
    return R


def check_unit(q: ArrayLike, name: str = "q", *, tol: float = 1e-9) -> NDArray:
    """Return ``q`` as a float array or raise if it is not a unit vector.

    Parameters
    ----------
    q : array_like, shape (..., 3)
    name : str
        Argument name used in the error message.
    tol : float, optional
        Tolerance passed to :func:`is_unit`.

    Returns
    -------
    ndarray

    Raises
    ------
    TypeError
        If ``q`` is not numeric, or complex.
    ValueError
        If the shape is wrong, entries are not finite, or ``‖q‖ ≠ 1``.
    """
    name = _label(name)
    q = _real(_vectors(q, name), name, "a unit vector")
    q = _finite(np.asarray(q, dtype=float), name)
    ok = np.asarray(is_unit(q, tol=tol))
    if not ok.all():
        bad = tuple(np.argwhere(~ok)[0]) if ok.ndim else ()
        nrm = np.linalg.norm(q[bad])
        where = f" at index {tuple(int(i) for i in bad)}" if ok.ndim else ""
        raise ValueError(
            f"{name} must be a unit vector (|‖q‖ - 1| <= tol={tol:g}){where}, "
            f"got ‖{name}‖ = {nrm:.12g}"
        )
    return q


# ----------------------------------------------------------------------------
# Private kernels on blocks of entries (used by ltvgeo.spaces)
#
# A block is a few consecutive entries of a state, a sequence whose items
# are Python floats for a single state (plain float arithmetic costs a
# fraction of a numpy call on a tiny array) or arrays of batch values (one
# array per entry: "rows"). Every formula below is written once, in plain
# arithmetic on the entries, and serves both; a batch member's result is
# computed by the same operations in the same order as the single state's,
# whatever the batch around it. Blocks are returned as lists. Scalar
# functions go to ``math`` for finite Python floats and to numpy otherwise
# (arrays, complex values, and inf/NaN, for which ``math`` raises "math
# domain error").
# ----------------------------------------------------------------------------
def _is_finite_float(x) -> bool:
    return type(x) is float and x - x == 0.0


def _sqrt(x):
    if type(x) is float and x - x == 0.0 and x >= 0.0:
        return math.sqrt(x)
    return np.sqrt(x)


def _sin(x):
    return math.sin(x) if type(x) is float and x - x == 0.0 else np.sin(x)


def _cos(x):
    return math.cos(x) if type(x) is float and x - x == 0.0 else np.cos(x)


def _atan2(y, x):
    if type(y) is float and type(x) is float:
        return math.atan2(y, x)
    return np.arctan2(y, x)


def _add(a, b):
    return [x + y for x, y in zip(a, b)]


def _sub(a, b):
    return [x - y for x, y in zip(a, b)]


def _mul(c, a):
    """An entry (float or batch values) times a block."""
    return [c * x for x in a]


def _abs(a):
    return [abs(x) for x in a]


def _dot3(a, b):
    """``a · b`` of two 3-blocks (one entry)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _dot(a, b):
    """``a · b`` of two blocks of any length (one entry), summed in order."""
    it = zip(a, b)
    x, y = next(it)
    out = x * y
    for x, y in it:
        out = out + x * y
    return out


def _hat3(w):
    """Row-major entries of ``ŵ`` (a 9-block from a 3-block)."""
    w0, w1, w2 = w
    return [0.0, -w2, w1, w2, 0.0, -w0, -w1, w0, 0.0]


def _cross3(a, b):
    """``a × b`` of two 3-blocks."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return [a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0]


#: below this θ² the coefficients of :func:`_exp3` come from their Taylor
#: series through θ⁸ (truncation < 1e-17 relative for θ² < 0.02)
_EXP_SERIES_THETA2 = 0.02


def _exp_series(p2):
    # sin θ/θ = 1 − θ²/6 + θ⁴/120 − θ⁶/5040 + θ⁸/362880 − ...
    # (1 − cos θ)/θ² = 1/2 − θ²/24 + θ⁴/720 − θ⁶/40320 + θ⁸/3628800 − ...
    a = 1.0 + p2 * (-1.0 / 6.0 + p2 * (1.0 / 120.0 + p2 * (-1.0 / 5040.0
                                                          + p2 * (1.0 / 362880.0))))
    b = 0.5 + p2 * (-1.0 / 24.0 + p2 * (1.0 / 720.0 + p2 * (-1.0 / 40320.0
                                                           + p2 * (1.0 / 3628800.0))))
    return a, b


def _exp_closed(p2, sqrt, sin):
    p = sqrt(p2)
    a = sin(p) / p
    b = sin(0.5 * p) / p
    return a, 2.0 * b * b


def _exp_coefficients(p2):
    """``a = sin θ/θ`` and ``b = (1 − cos θ)/θ²`` at ``θ² = p2``, per entry.

    The series below :data:`_EXP_SERIES_THETA2` (no sines: the stage
    increments of an integrator are small rotations), the closed form
    ``2 (sin(θ/2)/θ)²`` above; an array of batch values takes the closed form
    only where it is needed, so each value gets the formula its own θ
    selects.
    """
    if type(p2) is float and p2 - p2 == 0.0:
        if p2 < _EXP_SERIES_THETA2:
            return _exp_series(p2)
        return _exp_closed(p2, math.sqrt, math.sin)
    p2 = np.asarray(p2)
    if np.iscomplexobj(p2) or not np.isfinite(p2).all():  # (θ = 0 as a limit)
        return _exp_closed(p2 + 1e-300, np.sqrt, np.sin)
    if p2.ndim == 0:
        return _exp_coefficients(float(p2))
    a, b = _exp_series(p2)
    big = np.flatnonzero(p2.reshape(-1) >= _EXP_SERIES_THETA2)
    if len(big):  # (a, b are new contiguous arrays)
        ca, cb = _exp_closed(p2.reshape(-1)[big], np.sqrt, np.sin)
        a.reshape(-1)[big], b.reshape(-1)[big] = ca, cb
    return a, b


def _exp3(w):
    """Row-major entries of ``exp(ŵ)`` (Rodrigues, as :func:`so3_exp`).

    ``exp(ŵ) = I + a ŵ + b ŵ²`` with ``ŵ² = w wᵀ − θ² I``, ``a = sin θ/θ``,
    ``b = (1 − cos θ)/θ²`` (:func:`_exp_coefficients`).
    """
    w0, w1, w2 = w
    p2 = w0 * w0 + w1 * w1 + w2 * w2
    a, b = _exp_coefficients(p2)
    aw0, aw1, aw2 = a * w0, a * w1, a * w2
    b01, b02, b12 = b * (w0 * w1), b * (w0 * w2), b * (w1 * w2)
    return [1.0 + b * (w0 * w0 - p2), b01 - aw2, b02 + aw1,
            b01 + aw2, 1.0 + b * (w1 * w1 - p2), b12 - aw0,
            b02 - aw1, b12 + aw0, 1.0 + b * (w2 * w2 - p2)]


def _rotate3(w, v):
    """``exp(ŵ) v = v + a w × v + b w × (w × v)`` (3-blocks; Rodrigues with
    the coefficients of :func:`_exp3`, without forming the matrix)."""
    w0, w1, w2 = w
    v0, v1, v2 = v
    a, b = _exp_coefficients(w0 * w0 + w1 * w1 + w2 * w2)
    x0, x1, x2 = w1 * v2 - w2 * v1, w2 * v0 - w0 * v2, w0 * v1 - w1 * v0
    y0, y1, y2 = w1 * x2 - w2 * x1, w2 * x0 - w0 * x2, w0 * x1 - w1 * x0
    return [v0 + a * x0 + b * y0, v1 + a * x1 + b * y1, v2 + a * x2 + b * y2]


def _matvec3(M, v):
    """``M v`` (M a 9-block of row-major entries, v a 3-block)."""
    m0, m1, m2, m3, m4, m5, m6, m7, m8 = M
    v0, v1, v2 = v
    return [m0 * v0 + m1 * v1 + m2 * v2, m3 * v0 + m4 * v1 + m5 * v2,
            m6 * v0 + m7 * v1 + m8 * v2]


def _matmul3(A, B):
    """Row-major entries of ``A B`` (3 × 3, 9-blocks)."""
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = A
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = B
    return [a0 * b0 + a1 * b3 + a2 * b6, a0 * b1 + a1 * b4 + a2 * b7,
            a0 * b2 + a1 * b5 + a2 * b8,
            a3 * b0 + a4 * b3 + a5 * b6, a3 * b1 + a4 * b4 + a5 * b7,
            a3 * b2 + a4 * b5 + a5 * b8,
            a6 * b0 + a7 * b3 + a8 * b6, a6 * b1 + a7 * b4 + a8 * b7,
            a6 * b2 + a7 * b5 + a8 * b8]


def _t3(A):
    """Row-major entries of ``Aᵀ`` (a 9-block)."""
    return [A[0], A[3], A[6], A[1], A[4], A[7], A[2], A[5], A[8]]


def _tmatmul3(A, B):
    """Row-major entries of ``Aᵀ B`` (3 × 3, 9-blocks)."""
    return _matmul3(_t3(A), B)


def _gram3(A):
    """Row-major entries of ``AᵀA`` (symmetric: six entries computed, in the
    order of :func:`_tmatmul3`)."""
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = A
    g0 = a0 * a0 + a3 * a3 + a6 * a6
    g1 = a0 * a1 + a3 * a4 + a6 * a7
    g2 = a0 * a2 + a3 * a5 + a6 * a8
    g4 = a1 * a1 + a4 * a4 + a7 * a7
    g5 = a1 * a2 + a4 * a5 + a7 * a8
    g8 = a2 * a2 + a5 * a5 + a8 * a8
    return [g0, g1, g2, g1, g4, g5, g2, g5, g8]


def _tmatvec3(M, v):
    """``Mᵀ v`` (M a 9-block of row-major entries, v a 3-block)."""
    return _matvec3(_t3(M), v)


def _dexpinv_coefficient(p2, exact: bool):
    """``c(φ) = (1 − (φ/2) cot(φ/2))/φ²`` of dexp⁻¹ on so(3), ``φ² = p2``.

    ``exact=False`` gives the truncation 1/12 (after the second commutator).
    For ``φ² < 1e-2`` the Taylor series ``1/12 + φ²/720 + φ⁴/30240 +
    φ⁶/1209600`` is used (truncation < 1e-16 relative there).
    """
    if not exact:
        return 1.0 / 12.0
    if type(p2) is float and p2 - p2 == 0.0:
        if p2 >= 1e-2:
            p = math.sqrt(p2)
            return (1.0 - 0.5 * p / math.tan(0.5 * p)) / p2
        return _dexpinv_series(p2)
    if not np.all(p2 < 1e-2):
        with np.errstate(divide="ignore", invalid="ignore"):
            p = np.sqrt(p2)
            closed = (1.0 - 0.5 * p / np.tan(0.5 * p)) / p2
        return np.where(p2 < 1e-2, _dexpinv_series(p2), closed)
    return _dexpinv_series(p2)


def _dexpinv_series(p2):
    return 1.0 / 12.0 + p2 * (1.0 / 720.0 + p2 * (1.0 / 30240.0
                                                 + p2 * (1.0 / 1209600.0)))


def _dexpinv3(t, a, half, exact: bool):
    """``dexp⁻¹_θ(a) = a + half θ × a + c(|θ|) θ × (θ × a)`` (3-blocks).

    ``half = −½`` for a left action (``q ← exp(θ̂) q``), ``+½`` for a right
    action (``R ← R exp(θ̂)``); ``c`` from :func:`_dexpinv_coefficient`.
    """
    t0, t1, t2 = t
    a0, a1, a2 = a
    c = _dexpinv_coefficient(t0 * t0 + t1 * t1 + t2 * t2, exact)
    x0, x1, x2 = t1 * a2 - t2 * a1, t2 * a0 - t0 * a2, t0 * a1 - t1 * a0
    y0, y1, y2 = t1 * x2 - t2 * x1, t2 * x0 - t0 * x2, t0 * x1 - t1 * x0
    return [a0 + half * x0 + c * y0, a1 + half * x1 + c * y1, a2 + half * x2 + c * y2]
