"""Variation-based linearization along a reference (paper Sections II–IV).

The error model is ``ṡ = A(t) s + B(t) δu`` with ``C(t) s = 0``, where ``s``
collects the components' variations (δx, δv; ξ, δω; η, δΩ). Its rows split
in two kinds:

* configuration variations (δx, ξ, η): the closed-form linearized
  kinematics of each component (:meth:`ProductSpace.linear_kinematics`);
* velocity variations (δv, δω, δΩ): the directional derivatives of the
  plant's ``accelerations`` along the push-forward of each unit variation,
  ``d/dε a(t, x_d + ε T(x_d) e_k, u_d)`` (and along each input direction).

**Automatic differentiation by complex step.** The directional derivative of
an analytic function is ``Im a(x_d + i h v)/h`` with an error of order
``h²`` and no subtractive cancellation, so with ``h = 1e-30`` it is exact to
round-off (Squire & Trapp 1998; Martins, Sturdza & Alonso 2003). The
paper's Assumption 3 — dynamics built from sums, dot, cross and matrix
products — makes the accelerations analytic, and numpy evaluates them at
complex arguments unchanged. Functions that are not complex-analytic
(``abs``, ``np.linalg.norm``, ``np.vdot``, comparisons on values) break the
method; :func:`variation_matrices` cross-checks one point against central
finite differences and raises if they disagree. At a complex base point
(needed for time derivatives of A(t) on a complex circle) the derivative is
taken as a Cauchy integral on a small circle in ε instead.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._checks import (
    boolean,
    choice,
    integer,
    positive,
    real,
    real_array,
    times_in_span,
)
from .ltv import LTVSystem
from .reference.core import check_plant

__all__ = ["variation_matrices", "variation_linearize", "verify_linearization",
           "LinearizationReport"]

_H_CS = 1e-30  # complex-step size: error O(h²) relative, no cancellation
_CAUCHY_N = 8  # points on the ε-circle at complex base points
_CAUCHY_R = 1e-2  # ε-circle radius; aliasing error O(r^N) ~ 1e-16
_RESIDUAL_WARN = 1e-4  # relative residual worth a warning (splines: ~1e-8..1e-6)


def _acceleration_derivatives(plant, t, x_d, u_d, dX, dU, params=None):
    """Directional derivatives of the accelerations (with the parameter
    overrides ``params``).

    ``x_d`` (..., n), ``u_d`` (..., m); directions ``dX`` (..., D, n),
    ``dU`` (..., D, m). Returns (..., D, nvel).
    """
    t = np.asarray(t)
    if not (np.iscomplexobj(x_d) or np.iscomplexobj(u_d) or np.iscomplexobj(t)):
        X = x_d[..., None, :] + 1j * _H_CS * dX
        U = u_d[..., None, :] + 1j * _H_CS * dU
        a = plant.acceleration(t[..., None], X, U, params)
        return np.imag(a) / _H_CS
    # complex base point: f'(0) = 1/(N r) Σ (f(r ζ_j) - f(0)) ζ_j^-1 (Cauchy on
    # N points; subtracting f(0), which Σ ζ_j^-1 = 0 removes analytically,
    # makes directions the accelerations do not depend on exactly zero)
    zeta = np.exp(2j * np.pi * np.arange(_CAUCHY_N) / _CAUCHY_N)
    eps = _CAUCHY_R * zeta
    X = x_d[..., None, None, :] + eps[:, None, None] * dX[..., None, :, :]
    U = u_d[..., None, None, :] + eps[:, None, None] * dU[..., None, :, :]
    a = plant.acceleration(t[..., None, None], X, U, params)
    a = a - plant.acceleration(t, x_d, u_d, params)[..., None, None, :]
    return np.einsum("...jdk,j->...dk", a, 1 / zeta) / (_CAUCHY_N * _CAUCHY_R)


def variation_matrices(
    plant, x_d: ArrayLike, u_d: ArrayLike, t: ArrayLike = 0.0, *, check: bool = True,
    params: dict | None = None
) -> tuple[NDArray, NDArray, NDArray]:
    """Automatic variation-based model ``(A, B, C)`` at reference points.

    Parameters
    ----------
    plant : ManifoldSystem
        Any plant on a product of ℝⁿ, S² and SO(3).
    x_d : array_like, shape (..., nstates)
        Reference state(s) (real, or complex for derivatives in time).
    u_d : array_like, shape (..., ninputs)
        Reference input(s).
    t : float or array_like, shape (...), optional
        Time(s), passed to the accelerations.
    check : bool, optional
        Check that real ``x_d`` lie on the manifold (within 1e-8), and
        compare the complex-step derivatives at the first point with central
        finite differences, raising if they disagree (the accelerations are
        then not analytic).
    params : dict, optional
        Overrides of the plant's parameters (checked by
        :meth:`ManifoldSystem.check_params`): the model of the plant with
        those parameters.

    Returns
    -------
    A : ndarray, shape (..., nerror, nerror)
    B : ndarray, shape (..., nerror, ninputs)
    C : ndarray, shape (..., nconstraint, nerror)

    Raises
    ------
    TypeError
        If ``plant`` is not a ManifoldSystem or the arrays are not numeric.
    ValueError
        If shapes are wrong, entries are not finite, (``check``) the states
        are off the manifold or the accelerations are not analytic.

    Examples
    --------
    >>> from ltvgeo.systems import Pendulum3D
    >>> p = Pendulum3D()
    >>> x_d = np.r_[np.eye(3).ravel(), 0.0, 0.0, 1.5]
    >>> A, B, C = variation_matrices(p, x_d, np.zeros(3))
    >>> A.shape, B.shape, C.shape
    ((6, 6), (6, 3), (0, 6))
    """
    from .plant import ManifoldSystem

    if not isinstance(plant, ManifoldSystem):
        raise TypeError(f"plant must be a ManifoldSystem, got {type(plant).__name__}")
    space = plant.space
    check = boolean(check, "check")
    x_d = real_array(x_d, "x_d", shape=(..., space.nstates), allow_complex=True,
                     what=f"reference state(s) of {space}")
    u_d = real_array(u_d, "u_d", shape=(..., plant.ninputs), allow_complex=True,
                     what=f"reference input(s) {', '.join(plant.input_labels)}")
    t = real_array(t, "t", allow_complex=True)
    params = plant.check_params(params) or None
    if check and not np.iscomplexobj(x_d):
        space.validate(x_d, "x_d", tol=1e-8)
    lead = np.broadcast_shapes(x_d.shape[:-1], u_d.shape[:-1], np.shape(t))
    x_d = np.broadcast_to(x_d, lead + x_d.shape[-1:])
    u_d = np.broadcast_to(u_d, lead + u_d.shape[-1:])
    t = np.broadcast_to(np.asarray(t), lead)
    ne, m = space.nerror, plant.ninputs

    # Directions: each unit variation pushed forward, then each unit input.
    E = np.eye(ne)
    dX = np.concatenate(
        [space.tangent(x_d[..., None, :], E, check=False),
         np.zeros(lead + (m, space.nstates))],
        axis=-2,
    )
    dU = np.concatenate([np.zeros((ne, m)), np.eye(m)], axis=0)
    dU = np.broadcast_to(dU, lead + dU.shape)
    # (..., ne + m, nvel)
    D = _acceleration_derivatives(plant, t, x_d, u_d, dX, dU, params)

    if not np.iscomplexobj(D):
        _check_finite(plant, t, D)
    if check and D.size and not np.iscomplexobj(D):
        _check_analytic(plant, t, x_d, u_d, dX, dU, D, params)

    A = space.linear_kinematics(x_d)
    if np.iscomplexobj(D):
        A = A.astype(complex)
    vel = space.error_velocity_indices
    A[..., vel, :] = np.swapaxes(D[..., :ne, :], -1, -2)
    B = np.zeros(lead + (ne, m), dtype=A.dtype)
    B[..., vel, :] = np.swapaxes(D[..., ne:, :], -1, -2)
    return A, B, space.constraint(x_d, check=False)


def _direction_names(plant) -> tuple[list[str], list[str]]:
    space = plant.space
    dirs = list(space.error_labels) + list(plant.input_labels)
    outs = [lb for c in space.components for lb in c.state_labels[c.nconf:]]
    return dirs, outs


def _check_finite(plant, t, D) -> None:
    """Non-finite derivatives: say NaN (or inf) and where, not 'not analytic'."""
    if np.isfinite(D).all():
        return
    idx = tuple(int(i) for i in np.argwhere(~np.isfinite(D))[0])
    dirs, outs = _direction_names(plant)
    tt = np.broadcast_to(np.asarray(t), D.shape[:-2])[idx[:-2]] if D.ndim > 2 else t
    raise ValueError(
        f"the accelerations of plant {plant.name!r} are not finite near the "
        f"reference at t = {float(np.real(tt)):g}: their derivative along "
        f"{dirs[idx[-2]]} is {D[idx]} in d/dt {outs[idx[-1]]} (the accelerations "
        f"return NaN or inf there)")


def _check_analytic(plant, t, x_d, u_d, dX, dU, D, params=None):
    """Raise if complex-step and central differences disagree at one point."""
    idx = (0,) * (x_d.ndim - 1)
    x0, u0, t0 = x_d[idx], u_d[idx], t[idx]
    scale = max(1.0, float(np.abs(x0).max()), float(np.abs(u0).max(initial=0)))
    h = 1e-6 * scale
    ap = plant.acceleration(t0, x0 + h * dX[idx], u0 + h * dU[idx], params)
    am = plant.acceleration(t0, x0 - h * dX[idx], u0 - h * dU[idx], params)
    fd = (ap - am) / (2 * h)
    cs = D[idx]
    _check_finite(plant, t0, fd[None])
    err = np.abs(fd - cs).max()
    tol = 1e-5 * max(1.0, float(np.abs(fd).max()))
    if not err <= tol:
        k = np.unravel_index(np.argmax(np.abs(fd - cs)), cs.shape)
        dirs, outs = _direction_names(plant)
        raise ValueError(
            f"the accelerations of plant {plant.name!r} are not complex-analytic: "
            f"at t = {float(t0):g} the complex-step derivative along {dirs[k[0]]} "
            f"of d/dt {outs[k[1]]} differs from central differences by {err:.3g}. "
            f"Write them with analytic operations (use np.sqrt(x @ x), not "
            f"np.linalg.norm or abs)."
        )


def _check_arguments(plant, ref, method: str) -> None:
    """Types first, naming both arguments (``variation_linearize(space, 'x')``)."""
    from .plant import ManifoldSystem
    from .reference import Reference

    bad = []
    if not isinstance(plant, ManifoldSystem):
        bad.append(f"plant must be a ManifoldSystem, got {type(plant).__name__}")
    if not isinstance(ref, Reference):
        bad.append(f"ref must be a Reference, got {type(ref).__name__}")
    if bad:
        raise TypeError("variation_linearize(plant, ref): " + "; ".join(bad))
    choice(method, "method", ("auto", "analytic"))
    if method == "analytic" and not hasattr(plant, "variation_matrices"):
        raise ValueError(f"plant {plant.name!r} has no analytic model "
                         f"(variation_matrices); use method='auto'")
    check_plant(ref, plant)


def _check_at_start(plant, ref, method: str) -> None:
    """Evaluate the plant once at t0: manifold, finiteness, analyticity, residual."""
    t0, t1 = ref.t_span
    # one evaluation of the reference for every check: t0, then the times
    # of the dynamics residual below and their neighbours at ±h
    h = 1e-5 * (t1 - t0)
    tt = np.linspace(t0 + h, t1 - h, 5)
    X, U = ref.sample(np.r_[t0, tt, tt + h, tt - h])
    x0, u0 = X[0], U[0]
    plant.space.validate(x0, "ref.state(t0)", tol=1e-8)
    where = f"the accelerations of plant {plant.name!r}"
    with np.errstate(all="ignore"):
        a0 = np.asarray(plant.acceleration(t0, x0, u0))
    if not np.isfinite(a0).all():
        i = int(np.argmax(~np.isfinite(a0)))
        lab = [lb for c in plant.space.components for lb in c.state_labels[c.nconf:]]
        raise ValueError(f"{where} returned {a0[i]} for d/dt {lab[i]} at the start "
                         f"of the reference, t = {t0:g} (x_d = {np.round(x0, 6)}, "
                         f"u_d = {np.round(u0, 6)}): they must be finite along it")
    if method == "auto":
        variation_matrices(plant, x0, u0, t0, check=True)
    else:
        plant.variation_matrices(x0, u0)
    # dynamics residual from central differences of the states (any
    # reference, derivatives available or not; error h^2 |d3x/dt3| ~ 1e-10)
    x, u, xp, xm = X[1:6], U[1:6], X[6:11], X[11:16]
    xdot, f = (xp - xm) / (2 * h), plant.vector_field(tt, x, u)
    res = np.linalg.norm(xdot - f, axis=-1) / np.maximum.reduce(
        [np.ones(len(tt)), np.linalg.norm(xdot, axis=-1), np.linalg.norm(f, axis=-1)])
    if res.max() > _RESIDUAL_WARN:
        i = int(np.argmax(res))
        warnings.warn(
            f"the reference {ref.name or ''} is not a trajectory of plant "
            f"{plant.name!r}: relative dynamics residual {res[i]:.3g} at t = "
            f"{tt[i]:g} (> {_RESIDUAL_WARN:g}); the linear model describes the "
            "error dynamics only along solutions (check the reference's input or "
            "the plant's parameters)", UserWarning, stacklevel=3)


def variation_linearize(plant, ref, method: str = "auto", *, check: bool = True
                        ) -> LTVSystem:
    """Variation-based LTV error model of ``plant`` along the reference ``ref``.

    Parameters
    ----------
    plant : ManifoldSystem
        The plant; for ``method="analytic"`` it must provide
        ``variation_matrices(x_d, u_d)`` (the paper's three plants do).
    ref : Reference
        Reference trajectory of the plant (same states and inputs).
    method : {"auto", "analytic"}, optional
        ``"auto"`` differentiates the plant's own accelerations (exact to
        round-off, any plant); ``"analytic"`` uses the plant's closed-form
        model.
    check : bool, optional
        Evaluate the plant once at the start of the span and raise there,
        naming the plant, if the reference state is off the manifold, the
        accelerations are not finite or (``"auto"``) not analytic; warn if
        the reference's dynamics residual exceeds 1e-4 (relative; fits
        through samples reach ~1e-8, and ~1e-6 near their ends).

    Returns
    -------
    LTVSystem
        States named by the variation labels (``eta[0]``, ``dOmega[0]``, …),
        inputs ``d`` + the plant's input names; ``.plant`` and
        ``.reference`` are set. :meth:`LTVSystem.sample` gives A, B and C
        from one evaluation of the model. Its :meth:`LTVSystem.taylor` (time
        derivatives of A, B, C, used by :func:`ltvgeo.ltv_ctrb`) composes the
        reference's Taylor coefficients (``ref.taylor``) with the model on
        complex circles whose radius adapts to the model.

    Raises
    ------
    TypeError
        If ``plant`` is not a ManifoldSystem or ``ref`` not a Reference (the
        message names both).
    ValueError
        If they do not match (sizes, state names), or a check at the start
        fails.

    Examples
    --------
    >>> from ltvgeo.systems import Pendulum3D
    >>> p = Pendulum3D()
    >>> def x_d(t):
    ...     return np.r_[np.eye(3).ravel(), 0.0, 0.0, 0.0]
    >>> ref = Reference(x_d, lambda t: np.zeros(3), (0.0, 1.0))
    >>> ltv = variation_linearize(p, ref)
    >>> ltv.A(0.5).shape, ltv.state_labels[:2]
    ((6, 6), ['eta[0]', 'eta[1]'])
    """
    _check_arguments(plant, ref, method)
    if boolean(check, "check"):
        _check_at_start(plant, ref, method)
    space = plant.space

    def sampler(t):
        x, u = ref.sample(t)
        if method == "analytic":
            return plant.variation_matrices(x, u)
        return variation_matrices(plant, x, u, t, check=False)

    ltv = LTVSystem(
        _from_sampler, _from_sampler, _from_sampler if space.nconstraint else None,
        ref.t_span, nstates=space.nerror, ninputs=plant.ninputs,
        nconstraint=space.nconstraint, states=space.error_labels,
        inputs=["d" + lab for lab in plant.input_labels],
        name=f"{plant.name}_ltv" if plant.name else None, plant=plant,
        reference=ref, taylor=_linearization_taylor(plant, ref, method),
        sampler=sampler, breakpoints=ref.breakpoints,
    )
    ltv.method = method
    return ltv


def _from_sampler(t):
    raise AssertionError("not called: the matrices come from the sampler")


def _series_radii(xc: NDArray, uc: NDArray, groups: list[slice]) -> NDArray:
    """First circles per time from the root test on the reference's series.

    ``ρ_j = min (‖c_j‖/‖c_0‖)^(-1/j)`` over groups of the state (each
    component's configuration and velocity, so that e.g. a large position
    offset does not hide a fast rotation) and the input, each relative to
    its own size: on ``|z| = ρ_j`` term j of the truncated polynomial is as
    large as the group itself, which balances the two errors of coefficient
    j (larger circles blow the polynomial up, smaller ones amplify round-off
    by ``(ρ_j/r)^j``). Rounded to powers of two; per time the smallest, the
    largest and (if distinct) the middle of the ``ρ_j`` are the first
    circles, ``(M, 3)``. The Cauchy engine adapts from there to the model.
    """
    M, K1 = xc.shape[:2]
    if K1 < 2:
        return np.ones((M, 1))
    rho = np.full((M, K1 - 1), np.inf)
    j = np.arange(1, K1)
    for c in [xc[..., g] for g in groups] + [uc]:
        size = np.linalg.norm(c, axis=-1)  # (M, K+1)
        with np.errstate(divide="ignore", invalid="ignore"):
            r = (size[:, 1:] / size[:, :1]) ** (-1.0 / j)
        rho = np.minimum(rho, np.where(np.isfinite(r) & (size[:, :1] > 0), r, np.inf))
    rho = np.where(np.isfinite(rho), rho, 1.0)
    rho = 2.0 ** np.round(np.log2(np.clip(rho, 1e-6, 1e6)))
    lo, hi = rho.min(axis=1), rho.max(axis=1)
    mid = 2.0 ** np.round(0.5 * (np.log2(lo) + np.log2(hi)))
    out = np.stack([lo, mid, hi], axis=1)
    out[:, 1:][out[:, 1:] == out[:, :-1]] = np.nan  # no circle twice
    out[:, 2][out[:, 2] == out[:, 0]] = np.nan
    return out


def _entry_names(space, plant) -> Callable[[int], str]:
    """``describe(p)`` for the flat entries of (A, B, C) in messages."""
    n, m = space.nerror, plant.ninputs
    err, inp = space.error_labels, list(plant.input_labels)

    def describe(p: int) -> str:
        if p < n * n:
            i, j = divmod(p, n)
            return f"A[{i}, {j}] (row {err[i]}, column {err[j]})"
        if p < n * (n + m):
            i, j = divmod(p - n * n, m)
            return f"B[{i}, {j}] (row {err[i]}, input {inp[j]})"
        i, j = divmod(p - n * (n + m), n)
        return f"constraint[{i}, {j}] (column {err[j]})"

    return describe


def _linearization_taylor(plant, ref, method: str) -> Callable:
    """``taylor(t, K, radius=None)``: coefficients of A, B, C at times t.

    The reference's Taylor coefficients (``ref.taylor``) give the polynomials
    ``x_d(t + z) ≈ Σ_j x_j z^j`` and ``u_d(t + z)``; the model (analytic
    ``plant.variation_matrices`` or the automatic one, which works at complex
    points) is evaluated at these polynomials on complex circles ``|z| = r``
    and :func:`ltvgeo.taylor.cauchy.cauchy_series` recovers its coefficients,
    for all times and circles in one batched evaluation, the radius adapting
    to the model (a rational model's singularities are usually closer than
    the reference's). Coefficients up to order K of the composition depend
    only on the reference's coefficients up to order K, so the truncation is
    exact; the off-manifold values at complex z do not matter (both models
    agree with the true one on the manifold, hence as analytic functions of
    t). The entries of A, B and C each form a group that shares the model's
    round-off (see :mod:`ltvgeo.taylor.cauchy`).
    """
    from .taylor.cauchy import TaylorError, cauchy_series, default_npoints

    space = plant.space
    n, m, k = space.nerror, plant.ninputs, space.nconstraint
    P = n * (n + m + k)
    groups = [slice(0, n * n), slice(n * n, n * (n + m)), slice(n * (n + m), P)]
    comps = [space.slices(i) for i in range(len(space.components))]
    series_groups = [g for c in comps
                     for g in (slice(c["x"].start, c["vel"].start), c["vel"])]
    describe = _entry_names(space, plant)

    def model(x, u, z):
        if method == "analytic":
            A, B, C = plant.variation_matrices(x, u)
        else:
            A, B, C = variation_matrices(plant, x, u, z, check=False)
        lead = np.shape(x)[:-1]
        return np.concatenate([np.reshape(A, lead + (-1,)), np.reshape(B, lead + (-1,)),
                               np.reshape(C, lead + (-1,))], axis=-1)

    def taylor(tt, K, radius=None):
        try:
            xc, uc = ref.taylor(tt, K)
        except (TypeError, ValueError) as exc:
            raise type(exc)(
                f"cannot compute the Taylor coefficients of the reference (needed "
                f"for the time derivatives of A, B and C): {exc}") from exc
        center = np.real(model(xc[:, 0], uc[:, 0], tt)).reshape(len(tt), P)

        def g(idx, w):
            X, U = xc[idx, K][:, None], uc[idx, K][:, None]
            for j in range(K - 1, -1, -1):  # Horner in the offset z - t
                X = X * w[..., None] + xc[idx, j][:, None]
                U = U * w[..., None] + uc[idx, j][:, None]
            return model(X, U, tt[idx, None] + w)

        r0 = _series_radii(xc, uc, series_groups) if radius is None else \
            np.broadcast_to(np.asarray(radius, float), tt.shape).copy()
        J = default_npoints(K) // 2 + 1
        per_row = J * max(1, space.nstates) * (1 if method == "analytic" else
                                               8 * (n + m))
        try:
            c = cauchy_series(g, tt, center, K, r0, absolute=False,
                              groups=groups, describe=describe,
                              chunk=max(1, (1 << 20) // per_row))[0]
        except TaylorError as exc:
            raise TaylorError(
                f"time derivatives of the linearized model of {plant.name!r}: "
                f"{exc.detail}",
                "pass radius= a time scale below the smallest radius tried (it "
                "is the first circle tried), or check that the accelerations are "
                "analytic near the reference", t=exc.t, entry=exc.entry,
                radii=exc.radii) from exc
        N = len(tt)
        return (c[..., :n * n].reshape(N, K + 1, n, n),
                c[..., n * n:n * (n + m)].reshape(N, K + 1, n, m),
                c[..., n * (n + m):].reshape(N, K + 1, k, n))

    return taylor


class LinearizationReport:
    """Result of :func:`verify_linearization` (printable).

    Built by :func:`verify_linearization`; its constructor arguments are the
    attributes of the same names.

    Parameters
    ----------
    eps : array_like
        Perturbation sizes ε.
    mismatch : dict of str to ndarray
        Mismatch per model and ε.
    analytic_difference : dict or None
        Analytic-vs-automatic differences.
    slope_tol, match_tol : float
        Tolerances of the verdict ``ok``.
    horizon : float
        Length of the simulated interval.

    Attributes
    ----------
    eps : ndarray
        Perturbation sizes ε.
    mismatch : dict of str to ndarray
        ``max_t ‖error(x(t), x_d(t)) - ε s(t)‖`` per model and ε.
    slope : float
        Fitted exponent of mismatch vs ε (worst over the models checked);
        2 when the model is the first-order expansion of the dynamics.
    slopes : dict of str to float
        Fitted exponent per model.
    analytic_difference : dict or None
        Max relative ``|A_analytic - A_auto|`` and ``|B_analytic - B_auto|``
        over the sampled times, when the plant has an analytic model.
    ok : bool
        ``|slope - 2| <= slope_tol`` for every model and the analytic and
        automatic models agree within ``match_tol``.
    """

    def __init__(self, eps, mismatch, analytic_difference, slope_tol, match_tol,
                 horizon):
        self.eps = np.asarray(eps)
        self.mismatch = mismatch
        self.slopes = {k: float(np.polyfit(np.log(self.eps), np.log(v), 1)[0])
                       for k, v in mismatch.items()}
        self.slope = min(self.slopes.values(), key=lambda s: -abs(s - 2))
        self.analytic_difference = analytic_difference
        self.slope_tol = slope_tol
        self.match_tol = match_tol
        self.horizon = horizon
        ok = all(abs(s - 2) <= slope_tol for s in self.slopes.values())
        if analytic_difference is not None:
            ok = ok and max(analytic_difference.values()) <= match_tol
        self.ok = bool(ok)

    def __bool__(self) -> bool:
        return self.ok

    def __str__(self) -> str:
        lines = [f"Linearization check over {self.horizon:g} s: "
                 f"{'OK' if self.ok else 'FAILED'}"]
        if self.analytic_difference is not None:
            d = self.analytic_difference
            lines.append(f"  analytic vs automatic: max rel |dA| = {d['A']:.2e}, "
                         f"|dB| = {d['B']:.2e} (tol {self.match_tol:.0e})")
        lines.append("  eps        " + "  ".join(f"{e:9.1e}" for e in self.eps))
        for k, v in self.mismatch.items():
            lines.append(f"  {k:<10} " + "  ".join(f"{m:9.2e}" for m in v)
                         + f"   slope {self.slopes[k]:.3f} (want 2 ± "
                         f"{self.slope_tol:g})")
        return "\n".join(lines)

    __repr__ = __str__


def verify_linearization(
    plant, ref, *, ltv=None, times=None, eps=(1e-4, 3e-4, 1e-3, 3e-3, 1e-2),
    horizon: float | None = None, s0=None, du=None, seed: int = 0,
    slope_tol: float = 0.1, match_tol: float = 1e-9, rtol: float = 1e-12,
) -> LinearizationReport:
    """Check a variation-based model against the nonlinear dynamics.

    (a) When the plant has an analytic model, compare it with the automatic
    one at ``times``. (b) Perturb the reference by ``ε s₀`` through the
    retraction (``s₀`` in N(C(t₀))), apply ``u_d + ε δu``, integrate the
    nonlinear plant, and compare ``error(x(t), x_d(t))`` with ``ε s(t)``
    from the LTV model over the horizon. A correct model leaves a mismatch
    of order ε² (fitted slope 2); a model wrong at first order, order ε.

    Parameters
    ----------
    plant : ManifoldSystem
    ref : Reference
        Dynamically feasible reference (its residual bounds the smallest
        mismatch that can be resolved).
    ltv : LTVSystem or dict of str to LTVSystem, optional
        Model(s) to check; default the automatic model and, if the plant has
        one, the analytic model.
    times : array_like, optional
        Times for the analytic-vs-automatic comparison (default 11 points).
    eps : sequence of float, optional
        Perturbation sizes, all > 0.
    horizon : float, optional
        Length of the simulated interval (default ``min(1, span)``).
    s0 : array_like, optional
        Initial variation (projected onto N(C(t₀)) and normalized); default
        random.
    du : callable or array_like, optional
        Input variation δu(t) (default a random constant, each input scaled
        by the norm of its column of B(t₀)).
    seed : int, optional
        Seed for the random ``s0`` and ``du``.
    slope_tol, match_tol : float, optional
        Verdict tolerances: ``|slope - 2| <= slope_tol`` and relative
        analytic-vs-automatic difference ``<= match_tol``.
    rtol : float, optional
        Relative tolerance of the DOP853 integrations.

    Returns
    -------
    LinearizationReport
    """
    eps = real_array(eps, "eps", ndim=1)
    if len(eps) < 2 or not np.all(eps > 0):
        raise ValueError(f"eps must be at least two positive sizes, got {eps!r}")
    _check_arguments(plant, ref, "auto")
    t0, t1 = ref.t_span
    T = min(1.0, t1 - t0) if horizon is None else real(horizon, "horizon")
    if not 0 < T <= t1 - t0 + 1e-12:
        raise ValueError(f"horizon must be in (0, {t1 - t0:g}], got {horizon!r}")
    slope_tol = positive(slope_tol, "slope_tol")
    match_tol = positive(match_tol, "match_tol")
    rtol = real(rtol, "rtol", lo=1e-14, hi=1e-3)
    _check_models(ltv)
    if times is not None:
        times = times_in_span(times, ref.t_span, "the reference's t_span",
                              name="times")
    rng = np.random.default_rng(integer(seed, "seed", lo=0))
    # a table of the reference (rtol 1e-12, far below the ε² mismatches
    # resolved) makes the integrations cheap; splines are cheap already
    fast = ref
    if ref.breakpoints is None:
        try:
            fast = ref.tabulate()
        except (TypeError, ValueError):  # no derivatives (not analytic): as is
            fast = ref
    models, analytic_difference = _verify_models(plant, ref, fast, ltv, times)
    s0 = _initial_variation(plant.space, fast.state(t0), s0, rng)
    du = _input_variation(plant, next(iter(models.values())), t0, du, rng)
    mismatch = _mismatch(plant, fast, models, s0, du, eps, T, rtol)
    return LinearizationReport(eps, mismatch, analytic_difference, slope_tol,
                               match_tol, T)


def _check_models(ltv) -> None:
    """``ltv`` of :func:`verify_linearization`: None, an LTVSystem or a dict."""
    if ltv is None:
        return
    models = ltv if isinstance(ltv, dict) else {"ltv": ltv}
    for key, model in models.items():
        if not isinstance(model, LTVSystem):
            where = "ltv" if model is ltv else f"ltv[{key!r}]"
            raise TypeError(f"{where} must be an LTVSystem (or a dict of them), "
                            f"got {type(model).__name__}")
    if not models:
        raise ValueError("ltv must hold at least one model, got an empty dict")


def _verify_models(plant, ref, fast, ltv, times):
    """The models to check and, for the plant's own two, their difference."""
    if ltv is not None:
        return (dict(ltv) if isinstance(ltv, dict) else {"model": ltv}), None
    models = {"auto": variation_linearize(plant, fast, "auto")}
    if not hasattr(plant, "variation_matrices"):
        return models, None
    models["analytic"] = variation_linearize(plant, fast, "analytic")
    t0, t1 = ref.t_span
    tt = np.linspace(t0, t1, 11) if times is None else np.atleast_1d(times)
    x, u = ref.sample(tt)
    Aa, Ba, _ = plant.variation_matrices(x, u)
    Au, Bu, _ = variation_matrices(plant, x, u, tt, check=False)
    return models, {
        "A": float(np.abs(Aa - Au).max() / max(np.abs(Au).max(), 1e-300)),
        "B": float(np.abs(Ba - Bu).max() / max(np.abs(Bu).max(), 1e-300)),
    }


def _initial_variation(space, x_d0, s0, rng) -> NDArray:
    """``s0`` checked, projected onto N(C(t0)) and normalized."""
    from scipy.linalg import null_space

    C0 = space.constraint(x_d0, check=False)
    N = null_space(C0) if C0.shape[0] else np.eye(space.nerror)
    if s0 is None:
        s0 = rng.normal(size=space.nerror)
    s0 = real_array(s0, "s0", shape=(space.nerror,),
                    what=f"a variation of {space}: {', '.join(space.error_labels)}")
    inside = N @ (N.T @ s0)
    if np.linalg.norm(s0) == 0 or np.linalg.norm(inside) <= 1e-8 * np.linalg.norm(s0):
        raise ValueError(
            "s0 must have a component in N(C(t0)), the variations that satisfy the "
            "constraints: the s0 given lies along the constraint rows C(t0)ᵀ (or "
            "is zero), so there is nothing to check")
    return inside / np.linalg.norm(inside)


def _input_variation(plant, model, t0, du, rng) -> Callable:
    """``du(t)``: default a random constant, each input scaled by |B e_k|."""
    m = plant.ninputs
    if du is None:
        # every input channel (thrust and moments alike) is exercised
        gain = np.linalg.norm(model.B(t0), axis=0)
        vec = rng.normal(size=m) / np.where(gain > 0, gain, 1.0) / np.sqrt(max(m, 1))
    elif callable(du):
        return du
    else:
        vec = real_array(du, "du", shape=(m,))
    return lambda t: vec


def _mismatch(plant, ref, models, s0, du, eps, T, rtol) -> dict:
    """``max_t ‖error(x(t), x_d(t)) - ε s(t)‖`` per model and ε."""
    from scipy.integrate import solve_ivp

    space = plant.space
    t0 = ref.t_span[0]
    t_eval = np.linspace(t0, t0 + T, 41)
    x_ref = ref.state(t_eval)
    x_d0 = x_ref[0]
    tol = dict(rtol=rtol, atol=rtol, method="DOP853")

    def plant_rhs(t, x, e):
        return plant.vector_field(t, x, ref.input(t) + e * np.asarray(du(t)))

    errors = []
    for e in eps:
        x_e = space.retract(x_d0, e * s0, check=False)
        sol = solve_ivp(plant_rhs, (t0, t0 + T), x_e,
                        t_eval=t_eval, args=(e,), **tol)
        if not sol.success:
            raise RuntimeError(f"nonlinear integration failed at eps={e:g}: "
                               f"{sol.message}")
        errors.append(space.error(sol.y.T, x_ref, check=False))
    mismatch = {}
    for name, model in models.items():
        def lin_rhs(t, s, model=model):
            A, B, _ = model.sample(t)
            return A @ s + B @ np.asarray(du(t))

        s_lin = solve_ivp(lin_rhs, (t0, t0 + T), s0, t_eval=t_eval, **tol).y.T
        mismatch[name] = np.array([np.linalg.norm(err - e * s_lin, axis=-1).max()
                                   for e, err in zip(eps, errors)])
    return mismatch
