"""The variation-based EKF as python-control I/O systems.

:func:`create_vekf_iosystem` is the manifold counterpart of
:func:`control.create_estimator_iosystem`: inputs the measurements and the
plant input ``(y, u)`` by name, outputs the estimate ``x̂`` by name, states
the estimate and the covariance entries. :func:`create_sensor_iosystem`
turns the plant state into the sensors' (noise-free) signals, so that
plant, sensors, estimator and :func:`~ltvgeo.create_tvlqr_iosystem`'s
controller connect in :func:`control.interconnect`.

* **Continuous time** (``dt=None``, for continuous plants): the
  Kalman–Bucy form on the manifold, ``dx̂/dt = f(x̂, u) + T(x̂) Π K ν`` and
  ``Ṗ = AP + PAᵀ + ΠQΠ − K R Kᵀ`` with ``K = P Hᵀ R⁻¹``, ``ν`` the
  innovation in each measurement's own space, ``A``, ``H`` the variation
  model and measurement Jacobians at the estimate, ``Π`` the projector onto
  N(C(x̂)); the sensors' noise covariances are read as intensities (as
  python-control reads ``RN`` of a continuous estimator). The state is
  integrated in the embedding by python-control's solver: the estimate is
  projected onto the manifold (and P onto N(C)) wherever it is used.
* **Discrete time** (``dt`` given): one :meth:`VariationEKF.update` with the
  sensors due at step ``k`` (their periods must be multiples of ``dt``; a
  NaN entry marks a missing sample) and one :meth:`VariationEKF.predict`
  over ``dt`` per step: the state at step ``k`` is the prediction
  ``x̂[k|k−1]``, as in python-control's discrete estimator.
"""

from __future__ import annotations

import copy

import numpy as np
from scipy.linalg.lapack import dposv as _dposv

from .. import _checks
from .filter import VariationEKF, _block_diag, projector

__all__ = ["create_vekf_iosystem", "create_sensor_iosystem"]

_H_CS = 1e-30


def _labels(spec, n: int, name: str, fmt_args) -> list[str]:
    if isinstance(spec, str):
        return [spec.format(i=i, label=lab) for i, lab in enumerate(fmt_args)]
    labels = list(spec)
    if len(labels) != n or not all(isinstance(s, str) for s in labels):
        raise ValueError(f"{name} must be a format string or {n} names, got "
                         f"{_checks._show(spec)}")
    return labels


def create_sensor_iosystem(estimator: VariationEKF, *, name: str = "sensors"):
    """The sensors of a filter as a static system: plant state in, ``y`` out.

    Parameters
    ----------
    estimator : VariationEKF
        Its sensors (in their order) give the outputs.
    name : str, optional

    Returns
    -------
    control.NonlinearIOSystem
        Inputs named as the plant's states, outputs the sensors' labels
        (``gyro[0]``, ...), noise-free.

    Examples
    --------
    >>> from ltvgeo.estimation import create_sensor_iosystem
    >>> from ltvgeo import SphericalPendulum
    >>> from ltvgeo.estimation import VariationEKF, point_position
    >>> sp = SphericalPendulum()
    >>> x0 = np.r_[0.0, 0.0, -1.0, 0.0, 0.0, 0.0]
    >>> ekf = VariationEKF(sp, point_position(sp, {"q": 1.0}, 0.02, name="p"),
    ...                    0.01, x0=x0, P0=0.1)
    >>> create_sensor_iosystem(ekf).output_labels
    ['p[0]', 'p[1]', 'p[2]']
    """
    import control

    if not isinstance(estimator, VariationEKF):
        raise TypeError(f"estimator must be a VariationEKF, got "
                        f"{_checks._show(estimator)}")
    sensors = list(estimator.sensors.values())
    labels = [lab for m in sensors for lab in m.labels]

    def out(t, x, u, params):
        return np.concatenate([m.predict(np.asarray(u, dtype=float)) for m in sensors])

    return control.nlsys(None, out, inputs=list(estimator.plant.state_labels),
                         outputs=labels, name=name, dt=0)


def create_vekf_iosystem(estimator: VariationEKF, *, dt: float | None = None,
                         estimate_labels="xhat[{i}]",
                         covariance_labels="P[{i},{j}]",
                         measurement_labels=None, control_labels=None,
                         name: str | None = None):
    """The variation-based EKF as an I/O system, like ``create_estimator_iosystem``.

    Parameters
    ----------
    estimator : VariationEKF
        The filter: plant, sensors, noise and the initial estimate (the
        system's ``x0`` attribute holds the matching initial state).
    dt : float, optional
        None (default): continuous time (Kalman–Bucy on the manifold);
        a sample period: discrete time (predict and update per step).
    estimate_labels : str or list of str, optional
        Output names: a format string with ``{i}`` and/or ``{label}`` (the
        plant's state label), default ``"xhat[{i}]"``, or ``nstates`` names.
    covariance_labels : str or list of str, optional
        Names of the covariance states, format with ``{i}``, ``{j}``.
    measurement_labels : list of str, optional
        Names of the measurement inputs (default the sensors' labels, in
        the filter's sensor order).
    control_labels : list of str, optional
        Names of the plant-input inputs (default the plant's input labels).
    name : str, optional

    Returns
    -------
    control.NonlinearIOSystem
        Inputs ``(y, u)``, outputs ``x̂`` (on the manifold), states ``x̂``
        and ``P`` (row-major); attributes ``x0`` (the initial state
        ``[x̂₀, P₀]``) and ``estimator``.

    Raises
    ------
    TypeError
        Not a VariationEKF.
    ValueError
        Bad labels; in discrete time, a sensor period that is not a
        multiple of ``dt``.

    Examples
    --------
    >>> from ltvgeo import SphericalPendulum
    >>> from ltvgeo.estimation import VariationEKF, point_position
    >>> sp = SphericalPendulum()
    >>> x0 = np.r_[0.0, 0.0, -1.0, 0.0, 0.0, 0.0]
    >>> ekf = VariationEKF(sp, point_position(sp, {"q": 1.0}, 0.02, name="p"),
    ...                    0.01, x0=x0, P0=0.1)
    >>> est = create_vekf_iosystem(ekf)
    >>> est.input_labels
    ['p[0]', 'p[1]', 'p[2]', 'f[0]', 'f[1]', 'f[2]']
    >>> est.nstates, est.output_labels[:2]
    (42, ['xhat[0]', 'xhat[1]'])
    """
    import control

    if not isinstance(estimator, VariationEKF):
        raise TypeError(f"estimator must be a VariationEKF, got "
                        f"{_checks._show(estimator)}")
    ekf = copy.copy(estimator)
    plant, space = ekf.plant, ekf.space
    n, ne, m = space.nstates, space.nerror, plant.ninputs
    sensors = list(ekf.sensors.values())
    sizes = [s.size for s in sensors]
    ny = sum(sizes)
    ylab = [lab for s in sensors for lab in s.labels]
    ylab = ylab if measurement_labels is None else _labels(
        measurement_labels, ny, "measurement_labels", ylab)
    ulab = list(plant.input_labels) if control_labels is None else _labels(
        control_labels, m, "control_labels", plant.input_labels)
    xlab = _labels(estimate_labels, n, "estimate_labels", plant.state_labels)
    pairs = [(i, j) for i in range(ne) for j in range(ne)]
    plab = (_labels([covariance_labels.format(i=i, j=j) for i, j in pairs], ne * ne,
                    "covariance_labels", pairs) if isinstance(covariance_labels, str)
            else _labels(covariance_labels, ne * ne, "covariance_labels", pairs))
    splits = np.cumsum(sizes)[:-1]
    dt = _checks.positive(dt, "dt", allow_none=True)

    if dt is None:
        updfcn = _continuous(ekf, sensors, splits, ny)
    else:
        updfcn = _discrete(ekf, sensors, splits, ny, dt)

    def outfcn(t, z, inp, params):
        return space.project(np.asarray(z[:n], dtype=float), check=False)

    sys = control.nlsys(updfcn, outfcn, inputs=ylab + ulab, outputs=xlab,
                        states=xlab + plab, name=name or "vekf",
                        dt=0 if dt is None else dt)
    sys.x0 = np.concatenate([ekf.x, ekf.P.ravel()])
    sys.estimator = ekf
    return sys


def _continuous(ekf, sensors, splits, ny):
    space = ekf.space
    n, ne = space.nstates, space.nerror
    Q = ekf._Q

    def updfcn(t, z, inp, params):
        z = np.asarray(z, dtype=float)
        x = space.project(z[:n], check=False)
        P = z[n:].reshape(ne, ne)
        P = 0.5 * (P + P.T)
        inp = np.asarray(inp, dtype=float)
        ys, u = np.split(inp[:ny], splits), inp[ny:]
        A, acc = ekf.linearize(x, u, t)
        C = ekf._constraint(x)
        Pi = projector(C) if C.shape[0] else np.eye(ne)
        P = Pi @ P @ Pi
        X = np.empty((ne + 1, n), dtype=complex)
        X[:] = x
        X[1:] += (1j * _H_CS) * ekf._maps.directions(x)
        parts = [s.linearize(X, y, _H_CS) for s, y in zip(sensors, ys)]
        nu = np.concatenate([p[0] for p in parts])
        H = np.concatenate([p[1] for p in parts])
        R = _block_diag([p[2] for p in parts])
        _, W, info = _dposv(R, np.concatenate([H @ P, nu[:, None]], axis=1))
        if info:
            raise np.linalg.LinAlgError("measurement noise intensity is not "
                                        "positive definite")
        K = W[:, :-1].T  # P Hᵀ R⁻¹
        ds = Pi @ (P @ (H.T @ W[:, -1]))
        xdot = space.vector_field(x, acc) + space.tangent(x, ds, check=False)
        Pdot = A @ P + P @ A.T + Pi @ Q @ Pi - K @ R @ K.T
        return np.concatenate([xdot, (0.5 * (Pdot + Pdot.T)).ravel()])

    return updfcn


def _discrete(ekf, sensors, splits, ny, dt):
    from .feedback import _every

    space = ekf.space
    n, ne = space.nstates, space.nerror
    every = [_every(s.period, dt, f"sensor {s.name!r}") for s in sensors]
    t0 = ekf.t

    def updfcn(t, z, inp, params):
        z = np.asarray(z, dtype=float)
        inp = np.asarray(inp, dtype=float)
        ys, u = np.split(inp[:ny], splits), inp[ny:]
        ekf.reset(z[:n], z[n:].reshape(ne, ne), t)
        k = int(round((t - t0) / dt))
        due = {s.name: y for s, y, e in zip(sensors, ys, every)
               if k % e == 0 and np.isfinite(y).all()}
        if due:
            ekf.update(due)
        ekf.predict(u, dt)
        return np.concatenate([ekf.x, ekf.P.ravel()])

    return updfcn
