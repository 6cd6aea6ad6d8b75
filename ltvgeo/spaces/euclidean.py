"""The Euclidean component ℝⁿ: position ``x`` and velocity ``v = ẋ``.

Group ℝⁿ × ℝⁿ acting by translation: ``exp(θ)·(x, v) = (x + δx, v + δv)``,
so the retraction, the action and every error map are differences, and
dexp⁻¹ is the identity.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..geometry import _abs, _add, _sub
from .base import Component, ball

__all__ = ["Euclidean"]


@dataclass(frozen=True)
class Euclidean(Component):
    """Euclidean component ℝⁿ: position ``x`` and velocity ``v = ẋ``.

    Parameters
    ----------
    name : str
        Position name, e.g. ``"x_L"``.
    dim : int, optional
        Dimension n (default 3).
    velocity : str, optional
        Velocity name (default ``"v"`` for ``"x"``, else ``"d" + name``).

    Examples
    --------
    >>> Euclidean("x", dim=2).state_labels
    ['x[0]', 'x[1]', 'v[0]', 'v[1]']
    """

    dim: int = 3
    kind: ClassVar[str] = "euclidean"
    metric_names: ClassVar[tuple[str, ...]] = ("e_x", "e_v")
    headline_metric: ClassVar[str] = "e_x"

    def __init__(self, name: str, dim: int = 3, velocity: str | None = None):
        from .._checks import integer

        object.__setattr__(self, "name", name)
        object.__setattr__(self, "velocity", velocity)
        object.__setattr__(self, "dim", integer(dim, "dim", lo=1))
        self.__post_init__()

    @property
    def nconf(self) -> int:
        return self.dim

    @property
    def nvel(self) -> int:
        return self.dim

    @property
    def symbol(self) -> str:
        return f"R^{self.dim}"

    def _default_velocity(self) -> str:
        return "v" if self.name == "x" else "d" + self.name

    # row kernels -----------------------------------------------------------
    def _act(self, x, th, out, i, j):
        n = 2 * self.dim
        out[i : i + n] = _add(x[i : i + n], th[j : j + n])

    def _error(self, x, xd, out, i, j, convention):
        n = 2 * self.dim
        out[j : j + n] = _sub(x[i : i + n], xd[i : i + n])

    def _scale(self, x, out, i, j):
        n = 2 * self.dim
        out[j : j + n] = _abs(x[i : i + n])

    def _kinematics(self, x, out, i, o):
        d = self.dim
        out[o : o + d] = x[i + d : i + 2 * d]

    # array maps ------------------------------------------------------------
    def sample(self, x_d, radius, speed, rng, n):
        d = self.dim
        return np.concatenate([x_d[:d] + ball(rng, n, d, radius),
                               x_d[d:] + ball(rng, n, d, speed)], axis=1)

    def tangent(self, x_d, s):
        return np.broadcast_to(s, np.broadcast_shapes(np.shape(x_d), np.shape(s)))

    def linear_kinematics(self, x_d):
        n = self.dim
        row = np.concatenate([np.zeros((n, n)), np.eye(n)], axis=1)
        return np.broadcast_to(row, np.shape(x_d)[:-1] + row.shape).copy()

    # spline-fit hooks (ltvgeo.reference fits sampled states on the manifold)
    def kinematic_velocity(self, conf):
        """``v = ẋ`` of a configuration Jet (see :meth:`Component.kinematic_velocity`).

        Parameters
        ----------
        conf : Jet, shape (..., dim)

        Returns
        -------
        Jet, shape (..., dim)
        """
        return conf.derivative()
