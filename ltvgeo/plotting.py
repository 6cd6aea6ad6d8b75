"""Figures of tracking responses: error components, sphere and 3-D paths.

Each function takes one or several :class:`~ltvgeo.simulate.TrackingResponse`
objects and returns a :class:`matplotlib.figure.Figure`. Nothing here calls
``plt.show()``, and the figures are created with the object-oriented API
(``matplotlib.figure.Figure`` when no ``fig`` is given), so the functions
are safe on headless machines (Agg) and do not touch pyplot's state.

The panels follow the paper: error vector components and Ψ versus time
(Figs 3, 4, 6), the direction on the unit sphere, desired against actual
(Fig 4), the 3-D load path with the desired path and the initial points
(Fig 5), and overlays of several responses (robustness, Fig 7).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

__all__ = ["plot_errors", "plot_sphere", "plot_path_3d", "plot_overlay"]

_TEX = {
    "e_R": r"$e_R$", "e_Omega": r"$e_\Omega$", "psi_R": r"$\Psi_R$",
    "e_q": r"$e_q$", "e_omega": r"$e_\omega$", "psi_q": r"$\Psi_q$",
    "e_x": r"$e_x$", "e_v": r"$e_v$",
}
_COLORS = ("tab:blue", "tab:orange", "tab:green")


def _label(key: str) -> str:
    base = next((k for k in sorted(_TEX, key=len, reverse=True)
                 if key == k or key.startswith(k + "_")), None)
    if base is None:
        return key
    suffix = key[len(base) + 1:]
    return _TEX[base] + (f" ({suffix})" if suffix else "")


def _check_response(resp, name="resp"):
    if not hasattr(resp, "metrics") or not hasattr(resp, "space"):
        raise TypeError(f"{name} must be a TrackingResponse, got {type(resp).__name__}")
    if not resp.metrics:
        raise ValueError(f"{name} has no reference, hence no tracking errors to plot")


def _traces(val, batch: bool):
    """Metric samples as a list of (ncomp, N) arrays, one per trace."""
    val = np.asarray(val)
    scalar = val.ndim == (2 if batch else 1)
    if not batch:
        return [val[None] if scalar else val]
    if scalar:  # (B, N)
        return [v[None] for v in val]
    return [val[:, b] for b in range(val.shape[1])]  # (3, B, N)


def _new_figure(fig, figsize):
    if fig is None:
        fig = Figure(figsize=figsize, layout="constrained")
    return fig


def plot_errors(resp, metrics: Sequence[str] | None = None, *, logy: bool = False,
                fig: Figure | None = None, title: str | None = None) -> Figure:
    """Error vector components and Ψ versus time (paper Figs 3, 4, 6).

    Parameters
    ----------
    resp : TrackingResponse
        A single run or a batch (all members are drawn, thinner).
    metrics : sequence of str, optional
        Keys of ``resp.metrics`` to draw, one panel each (default all, in the
        order of the space's components).
    logy : bool, optional
        Draw Ψ panels on a logarithmic axis.
    fig : matplotlib.figure.Figure, optional
        Figure to draw into (default: a new one).
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        One axes per metric, laid out one row per component; vector metrics
        have one line per component (labelled ``[0]``, ``[1]``, ``[2]``).
    """
    _check_response(resp)
    if metrics is None:  # one row per component, as in the paper's figures
        rows, row = [], []
        comp = None
        for k in resp.metrics:
            c = resp.metric_component(k)
            if row and c != comp:
                rows.append(row)
                row = []
            row.append(k)
            comp = c
        rows.append(row)
    else:
        keys = list(metrics)
        if not keys:
            raise ValueError("metrics must name at least one metric")
        for k in keys:
            if k not in resp.metrics:
                raise ValueError(f"unknown metric {k!r}; have {list(resp.metrics)}")
        rows = [keys[i:i + 3] for i in range(0, len(keys), 3)]
    keys = [k for r in rows for k in r]
    ncol = max(len(r) for r in rows)
    fig = _new_figure(fig, (4.0 * ncol, 2.6 * len(rows)))
    axes = fig.subplots(len(rows), ncol, squeeze=False)
    grid = [(axes[i, j], k) for i, r in enumerate(rows) for j, k in enumerate(r)]
    t = resp.time
    lw = 1.4 if not resp.batch else 0.8
    for ax, key in grid:
        traces = _traces(resp.metrics[key], resp.batch)
        for b, tr in enumerate(traces):
            for i, comp in enumerate(tr):
                ax.plot(t, comp, color=_COLORS[i % 3], lw=lw,
                        alpha=1.0 if len(traces) == 1 else 0.6,
                        label=(f"[{i}]" if tr.shape[0] > 1 else None) if b == 0
                        else None)
        ax.set_ylabel(_label(key))
        ax.set_xlabel("t [s]")
        ax.grid(True, alpha=0.3)
        if key.startswith("psi") and logy:
            ax.set_yscale("log")
        if traces[0].shape[0] > 1:
            ax.legend(loc="best", fontsize="small", ncol=3)
    used = {id(ax) for ax, _ in grid}
    for ax in axes.flat:
        if id(ax) not in used:
            ax.set_visible(False)
    if title is None:
        title = f"Tracking errors: {resp.sysname}"
    fig.suptitle(title)
    return fig


def _component(resp, kind: str, component: str | None):
    space = resp.space
    if component is not None:
        i, c = space.component(component)
        if c.kind != kind:
            raise ValueError(f"component {component!r} is {c.kind}, expected {kind}")
        return i, c
    for i, c in enumerate(space.components):
        if c.kind == kind:
            return i, c
    raise ValueError(f"{resp.space} has no {kind} component")


def _states(resp, sl):
    """Actual states of a component: list of (N, k) arrays, one per trace."""
    x = resp.x[sl]
    if x.ndim == 2:
        return [x.T]
    return [x[:, b].T for b in range(x.shape[1])]


def plot_sphere(resp, component: str | None = None, *, ax=None,
                fig: Figure | None = None, title: str | None = None) -> Figure:
    """Direction ``q(t)`` on the unit sphere, desired against actual (Fig 4).

    Parameters
    ----------
    resp : TrackingResponse
    component : str, optional
        Name of the S² component (default: the first one).
    ax : mpl_toolkits.mplot3d.Axes3D, optional
        3-D axes to draw into.
    fig : matplotlib.figure.Figure, optional
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
        Lines labelled ``"desired"`` (dashed), ``"actual"``; initial points
        as markers.
    """
    _check_response(resp)
    i, c = _component(resp, "s2", component)
    sl = slice(resp.space.slices(i)["x"].start, resp.space.slices(i)["x"].start + 3)
    if ax is None:
        fig = _new_figure(fig, (5.5, 5.0))
        ax = fig.add_subplot(projection="3d")
    else:
        fig = ax.figure
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 37), np.linspace(0, np.pi, 19))
    ax.plot_wireframe(np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v),
                      color="0.8", lw=0.4)
    qd = resp.reference.x[sl].T
    for b, q in enumerate(_states(resp, sl)):
        ax.plot(*q.T, color="tab:blue", lw=1.4, label="actual" if b == 0 else None)
        ax.scatter(*q[0], color="tab:blue", marker="o", s=25)
    ax.plot(*qd.T, "--", color="tab:red", lw=2.0, label="desired")
    ax.scatter(*qd[0], color="tab:red", marker="s", s=25)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("z")
    ax.set_box_aspect((1, 1, 1))
    ax.legend(loc="upper left")
    ax.set_title(title if title is not None else f"{c.name} on the unit sphere")
    return fig


def plot_path_3d(responses, component: str | None = None, *,
                 labels: Sequence[str] | None = None, ax=None,
                 fig: Figure | None = None, title: str | None = None) -> Figure:
    """3-D path of a Euclidean component with the desired path (Fig 5).

    Parameters
    ----------
    responses : TrackingResponse or sequence of them
        Runs (e.g. the trials of Table I) drawn in one axes; the desired
        path is taken from the first.
    component : str, optional
        Name of the ℝ³ component (default: the first Euclidean one).
    labels : sequence of str, optional
        Legend labels of the runs.
    ax, fig, title : optional
        As in :func:`plot_sphere`.

    Returns
    -------
    matplotlib.figure.Figure
        A dashed ``"desired"`` line, one line per run (per member of a
        batch) and a marker at every initial point.
    """
    if hasattr(responses, "metrics"):
        responses = [responses]
    responses = list(responses)
    if not responses:
        raise ValueError("responses must contain at least one TrackingResponse")
    for k, r in enumerate(responses):
        _check_response(r, f"responses[{k}]")
    if labels is not None and len(labels) != len(responses):
        raise ValueError(f"labels must have {len(responses)} entries, got "
                         f"{len(labels)}")
    i, c = _component(responses[0], "euclidean", component)
    if c.dim != 3:
        raise ValueError(f"component {c.name!r} must be 3-dimensional, got {c.dim}")
    x0 = responses[0].space.slices(i)["x"].start
    sl = slice(x0, x0 + 3)
    if ax is None:
        fig = _new_figure(fig, (6.0, 5.0))
        ax = fig.add_subplot(projection="3d")
    else:
        fig = ax.figure
    xd = responses[0].reference.x[sl].T
    ax.plot(*xd.T, "--", color="k", lw=1.8, label="desired")
    for k, r in enumerate(responses):
        color = f"C{k % 10}"
        name = labels[k] if labels is not None else f"run {k + 1}"
        for b, x in enumerate(_states(r, sl)):
            ax.plot(*x.T, color=color, lw=1.3, label=name if b == 0 else None)
            ax.scatter(*x[0], color=color, marker="o", s=30)
    ax.set_xlabel(f"{c.name}[0]")
    ax.set_ylabel(f"{c.name}[1]")
    ax.set_zlabel(f"{c.name}[2]")
    ax.legend(loc="upper left")
    ax.set_title(title if title is not None else f"path of {c.name}")
    return fig


def plot_overlay(responses, metrics: Sequence[str] | None = None, *,
                 labels: Sequence[str] | None = None, logy: bool = False,
                 fig: Figure | None = None, title: str | None = None) -> Figure:
    """Overlay the error magnitudes of several responses (robustness, Fig 7).

    Parameters
    ----------
    responses : sequence of TrackingResponse
        E.g. nominal and perturbed-parameter runs.
    metrics : sequence of str, optional
        Metric keys, one panel each (default: those of the first response).
        Vector metrics are drawn as their Euclidean norm.
    labels : sequence of str, optional
        Legend labels of the responses.
    logy : bool, optional
        Logarithmic vertical axes.
    fig, title : optional

    Returns
    -------
    matplotlib.figure.Figure
        One axes per metric, one line per response (per member of a batch).
    """
    if hasattr(responses, "metrics"):
        responses = [responses]
    responses = list(responses)
    if not responses:
        raise ValueError("responses must contain at least one TrackingResponse")
    for k, r in enumerate(responses):
        _check_response(r, f"responses[{k}]")
    if labels is not None and len(labels) != len(responses):
        raise ValueError(f"labels must have {len(responses)} entries, got "
                         f"{len(labels)}")
    keys = list(responses[0].metrics) if metrics is None else list(metrics)
    ncol = min(3, len(keys))
    nrow = int(np.ceil(len(keys) / ncol))
    fig = _new_figure(fig, (4.0 * ncol, 2.6 * nrow))
    axes = fig.subplots(nrow, ncol, squeeze=False, sharex=True)
    for ax, key in zip(axes.flat, keys):
        for k, r in enumerate(responses):
            if key not in r.metrics:
                raise ValueError(f"responses[{k}] has no metric {key!r}")
            v = np.atleast_2d(r.metric_norm(key))
            name = labels[k] if labels is not None else f"run {k + 1}"
            for b, vb in enumerate(v):
                ax.plot(r.time, vb, color=f"C{k % 10}", lw=1.3,
                        label=name if b == 0 else None)
        norm = "" if key.startswith("psi") else "‖·‖ "
        ax.set_ylabel(norm + _label(key))
        ax.grid(True, alpha=0.3)
        if logy:
            ax.set_yscale("log")
    axes.flat[0].legend(loc="upper right", fontsize="small")
    for ax in axes.flat[len(keys):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(title if title is not None else "Error magnitudes")
    return fig
