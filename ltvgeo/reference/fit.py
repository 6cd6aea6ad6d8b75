"""References through samples, and certified tables of references.

* :func:`from_response` — splines through sampled states and inputs that
  stay on the manifold: each component interpolates its configuration in
  its own fit coordinates (ℝⁿ: itself; S²: ``q``, re-projected ``p/‖p‖``;
  SO(3): sign-continuous quaternions mapped back by the rational
  ``R(p/‖p‖)``), through the components' spline-fit hooks. The Taylor
  coefficients are exact: spline derivatives composed with those maps in
  truncated Taylor arithmetic.
* :func:`resample` — the same through samples of another reference.
* :func:`tabulate` — a piecewise Hermite table from the exact Taylor
  coefficients of a reference at adaptive nodes
  (:func:`ltvgeo.taylor.table.fit_taylor`), with a checked relative error.

Numerical method: :func:`scipy.interpolate.make_interp_spline` (not-a-knot
ends) of degree 7 by default; two-point Hermite interpolation of degree 11.
"""

from __future__ import annotations

import re
import warnings
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._checks import choice, integer, positive, real, real_array, time_grid
from ..spaces import S2, SO3, Euclidean, ProductSpace
from ..taylor import Jet
from ..taylor.protocol import spline_breakpoints, spline_taylor
from ..taylor.table import fit_taylor
from .core import Reference
from .trajectories import check_degree

__all__ = ["from_response", "resample", "tabulate"]


def from_response(
    resp: Any,
    space: ProductSpace | None = None,
    *,
    plant: Any = None,
    degree: int = 7,
    velocities: str = "data",
    tol: float = 1e-6,
    warn_residual: float | None = 1e-6,
    name: str | None = None,
) -> Reference:
    """Reference through sampled states and inputs, staying on the manifold.

    Each component of the state is interpolated by a spline of degree
    ``degree`` in its fit coordinates (module documentation), so the
    interpolant is on the manifold for all t; inputs are splined
    entry-wise (they must be smooth in time). Velocities
    (``velocities="data"``, the default) are the splined sampled
    velocities, made tangent (``ω ← ω - (ω·q)q`` for S²); they keep the
    data's accuracy at every order. ``velocities="kinematic"`` takes them
    from the configuration interpolant (``v = ẋ``, ``ω = q × q̇``,
    ``Ω = (RᵀṘ)^∨``): kinematics exact, one order of accuracy less.

    Taylor coefficients (:meth:`Reference.taylor`) are exact derivatives of
    the interpolant. Orders ``< degree`` are continuous; order ``degree``
    jumps at the knots, higher orders are 0 (one order less of each with
    ``velocities="kinematic"``). The knots are the reference's
    ``breakpoints``.

    Parameters
    ----------
    resp : control.TimeResponseData or tuple (t, X, U)
        A single-trace response with states (``resp.time``, ``resp.x``,
        ``resp.u``), or arrays: times ``t`` (N,), strictly increasing; states
        ``X`` (N, n) or (n, N); inputs ``U`` (N, m), (m, N) or (N,).
    space : ProductSpace, optional
        Layout of the state. Defaults to ``plant.space``; without either, it
        is inferred from the state labels of a ``TimeResponseData`` when they
        follow ltvgeo's naming (``R[0,0]`` … ``R[2,2]`` followed by a 3-vector
        velocity is SO(3); ``name[0..d-1]`` followed by a velocity of the
        same length is S² if ``d = 3`` and the samples are unit vectors with
        orthogonal velocity, else ℝᵈ).
    plant : ManifoldSystem, optional
        If given, its space and labels are used and the fit's dynamics
        residual is computed (``fit_residual``).
    degree : int, optional
        Spline degree (default 7; at least 3, ≥ 5 recommended).
    velocities : {"data", "kinematic"}, optional
        Where the velocities come from (see above).
    tol : float, optional
        Tolerance of the manifold check of the samples (they are then
        projected on the manifold before fitting).
    warn_residual : float or None, optional
        Warn (``UserWarning``) if the relative fit residual exceeds this.
    name : str, optional
        Name of the reference.

    Returns
    -------
    Reference

    Raises
    ------
    TypeError
        If neither ``space`` nor ``plant`` is given, or ``resp`` is not
        understood.
    ValueError
        On bad shapes, times that are not strictly increasing, too few
        samples for the degree, samples off the manifold, or attitude samples
        more than 90° apart.
    """
    if plant is not None and space is None:
        space = getattr(plant, "space", None)
    if space is None:
        space = _space_from_response(resp, tol)
    if space is None:
        raise TypeError(
            "from_response needs space= (a ProductSpace) or plant= (a "
            "ManifoldSystem) to know the state layout (it can only be inferred "
            "from a TimeResponseData with ltvgeo's state labels)")
    if not isinstance(space, ProductSpace):
        raise TypeError(f"space must be a ProductSpace, got {type(space).__name__}")
    velocities = choice(velocities, "velocities", ("data", "kinematic"))
    degree = check_degree(degree)
    tol = positive(tol, "tol")
    if warn_residual is not None:
        positive(warn_residual, "warn_residual")
    t, X, U, xlab, ulab = _response_arrays(resp, space.nstates,
                                           getattr(plant, "ninputs", None),
                                           f"the states of {space}")
    if plant is not None:
        if getattr(plant, "nstates", space.nstates) != space.nstates:
            raise ValueError(
                f"plant has {plant.nstates} states but space has {space.nstates}")
        xlab = xlab or list(plant.state_labels)
        ulab = ulab or list(plant.input_labels)
    xlab = xlab or space.state_labels
    if len(t) < degree + 1:
        raise ValueError(f"a degree-{degree} spline needs at least {degree + 1} "
                         f"samples, got {len(t)}")
    try:
        X = space.project(space.validate(X, "resp states", tol=tol))
    except ValueError as exc:
        raise ValueError(
            f"{exc}; the samples are projected on the manifold before fitting: "
            "pass a larger tol= to accept them (or simulate with tighter "
            "tolerances)") from None
    fit = _SplineFit(t, X, U, space, degree, velocities == "kinematic")
    ref = Reference(_unused, _unused, (t[0], t[-1]), taylor=fit.taylor, name=name,
                    state_labels=xlab, input_labels=ulab,
                    breakpoints=spline_breakpoints(fit.spline),
                    smoothness=degree - 1 - (velocities == "kinematic"))
    if plant is not None:
        tm = 0.5 * (t[1:] + t[:-1])  # between samples: the largest errors
        tm = tm[:: max(1, len(tm) // 2000)]
        ref.fit_residual = float(ref.residual(plant, tm, relative=True).max())
        if warn_residual is not None and ref.fit_residual > warn_residual:
            warnings.warn(
                f"the spline through the samples has a relative dynamics residual "
                f"of {ref.fit_residual:.3g} (> {warn_residual:g}); sample more "
                "densely, raise the degree, or check that the data satisfy the "
                "plant's dynamics", UserWarning, stacklevel=3)
    return ref


def _unused(t):
    raise AssertionError("not called: the values come from the taylor hook")


class _SplineFit:
    """Splines through sampled states/inputs and their on-manifold Taylor maps."""

    def __init__(self, t, X, U, space, degree, kinematic):
        from scipy.interpolate import make_interp_spline

        self.kinematic = kinematic
        cols, self.layout = [], []
        j = 0
        for i, c in enumerate(space.components):
            conf, vel = c.split(X[:, space.slices(i)["x"]])
            p = c.fit_coordinates(conf)
            nc, nv = p.shape[1], vel.shape[1]
            self.layout.append((c, slice(j, j + nc), slice(j + nc, j + nc + nv)))
            cols += [p, vel]
            j += nc + nv
        self.ucols = slice(j, j + U.shape[1])
        self.spline = make_interp_spline(t, np.concatenate(cols + [U], axis=1),
                                         k=degree, axis=0)

    def taylor(self, t: NDArray, order: int) -> tuple[NDArray, NDArray]:
        K = order + 1 if self.kinematic else order
        J = Jet(np.moveaxis(spline_taylor(self.spline, t, K, warn=False), 1, 0))
        parts = []
        for c, cc, vc in self.layout:
            conf = c.fit_configuration(J[:, cc])
            vel = (c.kinematic_velocity(conf) if self.kinematic
                   else c.fit_velocity(conf, J[:, vc]))
            parts += [conf.truncate(order), vel.truncate(order)]
        x = np.concatenate(parts, axis=-1)
        u = J[:, self.ucols].truncate(order)
        return np.moveaxis(x.coeffs, 0, 1), np.moveaxis(u.coeffs, 0, 1)


def resample(ref: Reference, space: Any, *, dt: float = 0.01, degree: int = 7,
             warn_residual: float | None = 1e-6) -> Reference:
    """A spline copy of a reference through samples every ``dt``.

    Samples ``x_d``, ``u_d`` every ``dt`` over ``t_span`` and passes them
    to :func:`from_response` (on-manifold splines): a spline evaluation
    instead of the flat outputs' circles, at the interpolation error of the
    spline (~1e-10 for ``dt = 0.01``, degree 7 on the paper's references).
    :func:`tabulate` is the certified alternative.

    Parameters
    ----------
    ref : Reference
    space : ProductSpace or ManifoldSystem
        The state layout, or the plant (then the copy's ``fit_residual`` is
        computed).
    dt : float, optional
        Sample spacing (default 0.01; the last sample is at ``t_span[1]``).
    degree : int, optional
        Spline degree (default 7).
    warn_residual : float or None, optional
        As in :func:`from_response`.

    Returns
    -------
    Reference
    """
    t0, t1 = ref.t_span
    dt = real(dt, "dt", lo=0.0, lo_open=True)
    if dt > t1 - t0:
        raise ValueError(f"dt = {dt:g} must not exceed the reference's horizon "
                         f"t1 - t0 = {t1 - t0:g} (it is the sample spacing)")
    degree = check_degree(degree)
    if not isinstance(space, ProductSpace) and not hasattr(space, "space"):
        raise TypeError(f"space must be a ProductSpace or a ManifoldSystem, got "
                        f"{type(space).__name__}")
    n = max(int(np.ceil((t1 - t0) / dt - 1e-9)), degree)
    t = np.linspace(t0, t1, n + 1)
    data = (t,) + tuple(ref.sample(t))
    kw = dict(degree=degree, warn_residual=warn_residual, name=ref.name)
    if isinstance(space, ProductSpace):
        out = from_response(data, space, **kw)
    else:
        out = from_response(data, plant=space, **kw)
    out.state_labels, out.input_labels = ref.state_labels, ref.input_labels
    return out


def tabulate(ref: Reference, *, rtol: float = 1e-12, order: int = 1,
             max_nodes: int = 20000) -> Reference:
    """A certified piecewise Hermite table of a reference.

    See :meth:`Reference.tabulate`.

    Parameters
    ----------
    ref : Reference
    rtol : float, optional
    order : int, optional
    max_nodes : int, optional

    Returns
    -------
    Reference
    """
    rtol = real(rtol, "rtol", lo=1e-15, hi=1.0, lo_open=False, hi_open=True)
    order = integer(order, "order", lo=0, hi=5)
    src = ref.source if ref.source is not None else ref
    n, m = src.nstates, src.ninputs
    # Taylor order at the nodes: degree 11 pieces, or as smooth as the
    # reference is across its breakpoints (spline knots)
    p = 5 if src.smoothness is None else min(5, src.smoothness)
    if p < max(order, 1):
        raise ValueError(
            f"the reference is only C^{src.smoothness} across its breakpoints "
            f"(spline knots), too rough for a table of order {order}: use "
            "splines of higher degree for the flat outputs")

    def coefficients(t, K):
        xc, uc = src.taylor(t, K)
        return np.concatenate([xc, uc], axis=-1)

    table, info = fit_taylor(coefficients, src.t_span, p=p, order=order, rtol=rtol,
                             nodes=src.breakpoints, groups=[slice(0, n),
                                                            slice(n, n + m)],
                             max_nodes=max_nodes)

    def taylor(t, K):
        if K <= order:
            c = table.taylor(t, K)
            return c[..., :n], c[..., n:]
        return src.taylor(t, K)

    out = Reference(_unused, _unused, src.t_span, taylor=taylor, name=src.name,
                    state_labels=src.state_labels, input_labels=src.input_labels,
                    breakpoints=table.breaks, smoothness=p)
    out.source, out.table = src, table
    out.fit_residual = src.fit_residual
    out.table_info = dict(info, rtol=rtol, order=order)
    return out


def _orient(a: NDArray, N: int, n: int | None, what: str) -> NDArray:
    """Return a sampled signal as (N, n), accepting (N, n), (n, N), (N,)."""
    a = real_array(a, what, finite=False)
    if a.ndim == 1 and a.shape[0] == N and n in (None, 1):
        return a[:, None]
    if a.ndim == 2:
        if a.shape[0] == N and (n is None or a.shape[1] == n):
            return a
        if a.shape[1] == N and (n is None or a.shape[0] == n):
            return a.T
    want = f"({N}, {n if n is not None else 'm'})"
    raise ValueError(f"{what} must have shape {want} (or transposed), got {a.shape}")


def _response_arrays(resp, nstates: int, ninputs: int | None,
                     states: str = "the sampled states"):
    xlab = ulab = None
    if isinstance(resp, (tuple, list)):
        if len(resp) != 3:
            raise TypeError("resp must be a TimeResponseData or a tuple (t, X, U)")
        t, X, U = resp
    elif hasattr(resp, "time") and hasattr(resp, "x") and hasattr(resp, "u"):
        t, X, U = resp.time, resp.x, resp.u
        if X is None or np.size(X) == 0:
            raise ValueError("resp has no states (simulate with return_x=True)")
        if np.ndim(X) != 2:
            raise ValueError(
                f"resp must be a single trace, got states of shape {np.shape(X)}")
        xlab = list(getattr(resp, "state_labels", None) or []) or None
        ulab = list(getattr(resp, "input_labels", None) or []) or None
    else:
        raise TypeError("resp must be a control.TimeResponseData or a tuple (t, X, "
                        f"U), got {type(resp).__name__}")
    t = time_grid(t, "the sample times (resp time)", min_len=1)
    N = len(t)
    X = _orient(X, N, nstates, f"the sampled states ({states})")
    U = _orient(np.zeros((N, 0)) if U is None else U, N, ninputs,
                "the sampled inputs")
    if not np.all(np.isfinite(X)) or not np.all(np.isfinite(U)):
        raise ValueError("the sampled states and inputs must be finite")
    if xlab is not None and len(xlab) != X.shape[1]:
        xlab = None
    if ulab is not None and len(ulab) != U.shape[1]:
        ulab = None
    return t, X, U, xlab, ulab


_VEC = re.compile(r"^(.+)\[(\d+)\]$")
_MAT = re.compile(r"^(.+)\[(\d+),(\d+)\]$")


def _vector_name(names: list[str], d: int) -> str | None:
    m = _VEC.match(names[0]) if len(names) == d and d > 0 else None
    if m is None or names != [f"{m.group(1)}[{k}]" for k in range(d)]:
        return None
    return m.group(1)


def _space_from_response(resp, tol: float) -> ProductSpace | None:
    """Infer the layout from the state labels of a TimeResponseData, or None."""
    from ..geometry import is_unit

    names = list(getattr(resp, "state_labels", None) or [])
    X = getattr(resp, "x", None)
    if not names or X is None or np.ndim(X) != 2 or np.shape(X)[0] != len(names):
        return None
    X = np.asarray(X, dtype=float).T
    comps, i, n = [], 0, len(names)
    while i < n:
        m = _MAT.match(names[i])
        if m is not None:
            name = m.group(1)
            vel = _vector_name(names[i + 9: i + 12], 3)
            if vel is None or names[i: i + 9] != [
                    f"{name}[{a},{b}]" for a in range(3) for b in range(3)]:
                return None
            comps.append(SO3(name, velocity=vel))
            i += 12
            continue
        m = _VEC.match(names[i])
        if m is None:
            return None
        name, d = m.group(1), 0
        while i + d < n and names[i + d] == f"{name}[{d}]":
            d += 1
        vel = _vector_name(names[i + d: i + 2 * d], d)
        if vel is None:
            return None
        q, w = X[:, i: i + 3], X[:, i + 3: i + 6]
        if d == 3 and np.all(is_unit(q, tol=tol)) and \
                np.abs(np.sum(q * w, axis=-1)).max() <= tol * max(1, np.abs(w).max()):
            comps.append(S2(name, velocity=vel))
        else:
            comps.append(Euclidean(name, dim=d, velocity=vel))
        i += 2 * d
    try:
        return ProductSpace(comps)
    except (TypeError, ValueError):
        return None
