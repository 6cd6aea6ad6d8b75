"""The baseline: an EKF on the Euclidean embedding of the state.

What a user writes without ltvgeo: the flattened state (R as 9 numbers, q
as 3) is a vector of ℝⁿ, the model ``ẋ = f(x, u)`` is linearized in those
coordinates (``F = ∂f/∂x`` by complex step), the state is predicted by
classical RK4 in ℝⁿ, the innovation is ``y − h(x̂)`` in the embedding of
the measurement (a unit vector as 3 numbers, with covariance ``σ² I₃``),
and after each update the state is re-normalised (``q/‖q‖``, ``ω ⊥ q``,
R onto SO(3) by the polar factor) while the covariance is left as it is.
It is the comparison of the docs page and of the tests: same plant, same
sensors, same data.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _checks
from .filter import FilterDivergence, _intensity, _psd, expm_series
from .measurements import Measurement, UnitVectorValues

__all__ = ["EmbeddedEKF"]

_H = 1e-30  # complex-step size


class EmbeddedEKF:
    """EKF on the embedding ℝⁿ of the flattened state, re-normalised after updates.

    Parameters
    ----------
    plant : ManifoldSystem
    measurement : dict of str to Measurement
        The sensors (as for :class:`VariationEKF`; unit-vector sensors are
        treated as 3 numbers with covariance ``σ² I₃``).
    process_noise : float or array_like
        Intensity in the plant's error coordinates (as for
        :class:`VariationEKF`), pushed forward to the embedding at the
        estimate: ``T Q Tᵀ``.
    x0 : array_like, shape (nstates,)
    P0 : array_like, shape (nerror, nerror)
        In error coordinates; the initial embedding covariance is ``T P0 Tᵀ``.
    renormalize : bool, optional
        Re-normalise the state after each update (default True).

    Attributes
    ----------
    x : ndarray, shape (nstates,)
    P : ndarray, shape (nstates, nstates)
        Covariance in the embedding.
    t : float
    sensors : dict of str to Measurement
    """

    def __init__(self, plant, measurement: Mapping, process_noise: ArrayLike, *,
                 x0: ArrayLike, P0: ArrayLike, renormalize: bool = True):
        from .filter import VariationEKF

        # the sensors bound and checked exactly as the variation filter does
        ref = VariationEKF(plant, measurement, process_noise, x0=x0, P0=P0)
        self.plant, self.space, self.sensors = plant, plant.space, ref.sensors
        self._Q = _intensity(process_noise, "process_noise", self.space)
        self.renormalize = _checks.boolean(renormalize, "renormalize")
        self.t = 0.0
        self.x = ref.x
        T = self._tangent(self.x)
        self.P = T @ ref.P @ T.T

    def _tangent(self, x: NDArray) -> NDArray:
        """Push-forward ``T(x)``, shape (nstates, nerror)."""
        return self.space.tangent(x, np.eye(self.space.nerror), check=False).T

    def tangent_covariance(self) -> NDArray:
        """The covariance pulled back to error coordinates, ``T⁺ P T⁺ᵀ``.

        Returns
        -------
        ndarray, shape (nerror, nerror)
        """
        Tp = np.linalg.pinv(self._tangent(self.x))
        return Tp @ self.P @ Tp.T

    def predict(self, u: ArrayLike, dt: float) -> None:
        """RK4 step in ℝⁿ, ``P ← Φ P Φᵀ + T Q Tᵀ dt`` with ``Φ = exp(F dt)``.

        Parameters
        ----------
        u : array_like, shape (ninputs,)
        dt : float
        """
        u = np.asarray(u, dtype=float)
        x, f = self.x, self.plant.vector_field
        n = len(x)
        X = x + (1j * _H) * np.eye(n)
        F = (f(self.t, X, np.broadcast_to(u, (n, len(u)))).imag / _H).T
        k1 = f(self.t, x, u)
        k2 = f(self.t, x + 0.5 * dt * k1, u)
        k3 = f(self.t, x + 0.5 * dt * k2, u)
        k4 = f(self.t, x + dt * k3, u)
        T = self._tangent(x)
        Phi = expm_series(F * dt)
        self.P = Phi @ self.P @ Phi.T + dt * (T @ self._Q @ T.T)
        self.x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.t += dt

    def update(self, y: Mapping) -> None:
        """Stacked update with ``ν = y − h(x̂)``, then re-normalisation.

        Parameters
        ----------
        y : dict of str to array_like
        """
        x = self.x
        n = len(x)
        X = x + (1j * _H) * np.eye(n)
        nus, Hs, Rs = [], [], []
        for name, ym in y.items():
            m: Measurement = self.sensors[name]
            ym = m.check_value(ym, f"y[{name!r}]")
            Hs.append((np.asarray(m.h(X)).imag / _H).T)
            nus.append(ym - m.predict(x))
            if isinstance(m.space, UnitVectorValues):
                Rs.append(float(m.noise) ** 2 * np.eye(3))
            else:
                Rs.append(m.covariance(ym))
        nu, H = np.concatenate(nus), np.concatenate(Hs)
        from scipy.linalg import block_diag

        R = block_diag(*Rs)
        S = H @ self.P @ H.T + R
        K = np.linalg.solve(S, H @ self.P).T
        IKH = np.eye(n) - K @ H
        self.P = IKH @ self.P @ IKH.T + K @ R @ K.T
        x = x + K @ nu
        if not np.isfinite(x).all():
            raise FilterDivergence("the embedded EKF became non-finite", t=self.t)
        self.x = self.space.project(x, check=False) if self.renormalize else x

    def reset(self, x: ArrayLike, P: ArrayLike, t: float = 0.0) -> None:
        """Set the estimate and the covariance (in error coordinates).

        Parameters
        ----------
        x : array_like, shape (nstates,)
        P : array_like, shape (nerror, nerror)
        t : float, optional
        """
        self.x = self.space.project(np.asarray(x, dtype=float), check=False)
        T = self._tangent(self.x)
        self.P = T @ _psd(P, "P", self.space.nerror) @ T.T
        self.t = float(t)
