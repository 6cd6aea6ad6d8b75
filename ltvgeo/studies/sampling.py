"""Random initial states for studies: uniform on geodesic balls, per component.

Each component samples its configuration uniformly (in the manifold's
volume) on the geodesic ball about the centre and its velocity uniformly on
a ball about the centre's velocity (:meth:`ltvgeo.ProductSpace.sample`):
a ball in ℝⁿ, a spherical cap on S² (``cos ∠`` uniform), a Haar-uniform
ball of rotation angles on SO(3) (angle density ∝ sin²(θ/2)), an arc on
S¹. Every sample is on the manifold by construction.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _checks as ck

__all__ = ["sample_states"]


def _space(source):
    from ..spaces import ProductSpace

    if isinstance(source, ProductSpace):
        return source
    space = getattr(source, "space", None)
    if isinstance(space, ProductSpace):
        return space
    raise TypeError(f"source must be a ProductSpace or a plant with a .space, got "
                    f"{type(source).__name__}")


def sample_states(source, around, n: int, scale: dict[str, float], *,
                  seed: int | np.random.Generator | None = None) -> NDArray:
    """Random states uniform on geodesic balls about ``around``, per component.

    Parameters
    ----------
    source : ProductSpace or ManifoldSystem
        The space (or a plant on it).
    around : array_like, shape (nstates,), or Reference-like
        The centre: a state, or a reference (its state at the start of its
        ``t_span``).
    n : int
        Number of samples.
    scale : dict of str to float
        Radius per name, in the user's units: configuration names take the
        geodesic radius (metres for ℝⁿ positions, the rotation angle for
        SO(3), the angle between directions for S², in radians; angles
        above π are π), velocity names the radius of the velocity ball
        (m/s, rad/s). Names left out keep the centre's value.
    seed : int or numpy.random.Generator, optional

    Returns
    -------
    ndarray, shape (n, nstates)
        States on the manifold.

    Raises
    ------
    TypeError
        ``source`` is not a space or a plant; ``scale`` not a dict.
    ValueError
        Unknown names in ``scale``, negative radii, ``around`` off the
        manifold.

    Examples
    --------
    >>> from ltvgeo import ProductSpace, SO3, psi_so3
    >>> space = ProductSpace([SO3("R")])
    >>> x = sample_states(space, np.r_[np.eye(3).ravel(), 0, 0, 0], 1000,
    ...                   {"R": np.pi / 2, "Omega": 0.1}, seed=0)
    >>> bool(np.all(psi_so3(x[:, :9].reshape(-1, 3, 3), np.eye(3)) <= 1 + 1e-12))
    True
    """
    space = _space(source)
    n = ck.integer(n, "n", lo=1)
    if not isinstance(scale, dict):
        raise TypeError(f"scale must be a dict of radii by name, got "
                        f"{type(scale).__name__}")
    radii = {k: ck.real(v, f"scale[{k!r}]", lo=0.0) for k, v in scale.items()}
    if callable(getattr(around, "state", None)) and hasattr(around, "t_span"):
        around = np.asarray(around.state(float(around.t_span[0])), dtype=float)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(
        None if seed is None else ck.integer(seed, "seed", lo=0))
    around = space.validate(around, "around", tol=1e-6)
    return space.sample(around, radii, n, rng)


def _directions(space, around: ArrayLike, states: ArrayLike) -> NDArray:
    """Geodesic error coordinates of ``states`` about ``around`` (directions
    for :func:`ltvgeo.region_of_attraction`)."""
    return space.error(np.asarray(states, dtype=float), np.asarray(around, float),
                       convention="geodesic")
