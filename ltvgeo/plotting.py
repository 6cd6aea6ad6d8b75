"""Figures of responses and studies: errors, the sphere, 3-D paths, success maps.

Every function follows python-control's plotting conventions
(:func:`control.time_response_plot`): without ``ax`` it draws into a new
pyplot figure, so ``plt.show()`` and ``plt.savefig()`` work (close it with
``plt.close(cplt.figure)``); with ``ax`` it draws into the given axes; it
returns a :class:`control.ControlPlot` (``.lines``, ``.axes``, ``.figure``,
``.legend``). ``fig=`` draws into a given figure instead. Nothing here calls
``plt.show()``.

Signals carry their names and units: the components of ``e_x`` and ``e_v``
are the inertial axes x, y, z; those of ``e_R``, ``e_Ω`` (body frame),
``e_q`` and ``e_ω`` are numbered ``e_R[0]``, …. Units assume an SI plant
(m, m/s, rad/s; ``e_R``, ``e_q`` and Ψ are dimensionless, shown as
``[-]``). Error norms and Ψ are drawn on logarithmic axes, where an
exponential decay is a straight line.

The panels follow the paper: error components and Ψ versus time (Figs 3, 4,
6), the direction on the unit sphere with a close-up map around the desired
path (Fig 4), the 3-D path with the desired path and the initial points
(Fig 5), and error norms of several runs overlaid (Figs 6, 7).
"""

from __future__ import annotations

from collections.abc import Sequence

import control
import numpy as np

from . import _checks

__all__ = ["plot_response", "plot_errors", "plot_overlay", "plot_sphere",
           "plot_path_3d", "plot_study", "plot_success_fraction"]

#: Generic metric name -> (mathtext symbol, unit, component naming).
_METRICS = {
    "e_x": ("e_x", "m", "axes"), "e_v": ("e_v", "m/s", "axes"),
    "e_R": ("e_R", "-", "index"), "e_Omega": (r"e_\Omega", "rad/s", "index"),
    "psi_R": (r"\Psi_R", "-", None),
    "e_q": ("e_q", "-", "index"), "e_omega": (r"e_\omega", "rad/s", "index"),
    "psi_q": (r"\Psi_q", "-", None),
}
_AXES = ("x", "y", "z")
_COLORS = ("tab:blue", "tab:orange", "tab:green")
#: Lowest decade shown on a log axis, relative to the largest value.
_LOG_RANGE = 1e-12


def _base(key: str) -> tuple[str, str]:
    """(generic metric name, component suffix) of a metric key."""
    for k in sorted(_METRICS, key=len, reverse=True):
        if key == k or key.startswith(k + "_"):
            return k, key[len(k) + 1:]
    return key, ""


def _symbol(key: str) -> str:
    base, suffix = _base(key)
    sym = _METRICS[base][0] if base in _METRICS else key.replace("_", r"\_")
    return f"${sym}$" + (f" ({suffix})" if suffix else "")


def _unit(key: str) -> str:
    base, _ = _base(key)
    return _METRICS[base][1] if base in _METRICS else "-"


def _axis_label(key: str, *, norm: bool = False) -> str:
    """Axis label of a metric: symbol (its norm for vectors) and unit."""
    base, suffix = _base(key)
    sym = _METRICS[base][0] if base in _METRICS else key.replace("_", r"\_")
    vector = base in _METRICS and _METRICS[base][2] is not None
    if norm and vector:
        sym = rf"\|{sym}\|"
    return f"${sym}$" + (f" ({suffix})" if suffix else "") + f" [{_unit(key)}]"


def _component_labels(key: str, n: int) -> list[str]:
    """Legend names of the ``n`` components of a vector metric."""
    base, _ = _base(key)
    naming = _METRICS.get(base, (None, None, "index"))[2]
    if naming == "axes" and n == 3:
        return list(_AXES)
    sym = _symbol(key)
    return [f"{sym}[{i}]" for i in range(n)]


def _check_response(resp, name="resp"):
    if not hasattr(resp, "metrics") or not hasattr(resp, "space"):
        raise TypeError(f"{name} must be a TrackingResponse, got {type(resp).__name__}")
    if not resp.metrics:
        raise ValueError(f"{name} has no reference, hence no tracking errors to plot")


def _responses(responses, labels):
    """A list of responses and their labels (``run 1``, … by default)."""
    if hasattr(responses, "metrics"):
        responses = [responses]
    responses = list(responses)
    if not responses:
        raise ValueError("responses must contain at least one TrackingResponse")
    for k, r in enumerate(responses):
        _check_response(r, f"responses[{k}]")
    if labels is None:
        return responses, [f"run {k + 1}" for k in range(len(responses))]
    if isinstance(labels, str):
        raise TypeError(f"labels must be a sequence of {len(responses)} str, got "
                        f"the str {labels!r}")
    labels = [str(s) for s in labels]
    if len(labels) != len(responses):
        raise ValueError(f"labels must have {len(responses)} entries, got "
                         f"{len(labels)}")
    return responses, labels


def _traces(val, batch: bool):
    """Metric samples as a list of (ncomp, N) arrays, one per trace."""
    val = np.asarray(val)
    scalar = val.ndim == (2 if batch else 1)
    if not batch:
        return [val[None] if scalar else val]
    if scalar:  # (B, N)
        return [v[None] for v in val]
    return [val[:, b] for b in range(val.shape[1])]  # (3, B, N)


#: Margins of the panel grids drawn into new figures [in]: left, right,
#: bottom, top (suptitle and a legend row), between columns, between rows
#: (x label and the legend above the next row).
_MARGINS = (0.8, 0.15, 0.5, 0.85, 0.75, 0.9)


def _fixed_layout(fig, nrow, ncol):
    """Place a grid by fixed margins in inches. A layout engine would do
    the same for these known labels at about half the cost of a figure."""
    W, H = fig.get_size_inches()
    left, right, bottom, top, ws, hs = _MARGINS
    axw = (W - left - right - (ncol - 1) * ws) / ncol
    axh = (H - bottom - top - (nrow - 1) * hs) / nrow
    fig.subplots_adjust(left=left / W, right=1 - right / W, bottom=bottom / H,
                        top=1 - top / H, wspace=ws / axw, hspace=hs / axh)


def _new_grid(rows, *, fig=None, figsize=(6.0, 4.0)):
    """Figure and (nrow, ncol) object array of axes; ``rows[i]`` panels in
    row i, the unused cells removed (``None``). New figures are pyplot's."""
    import matplotlib.pyplot as plt

    nrow, ncol = len(rows), max(rows)
    if fig is None:
        fig = plt.figure(figsize=figsize)
        _fixed_layout(fig, nrow, ncol)
    axes = np.full((nrow, ncol), None, dtype=object)
    for i, n in enumerate(rows):
        for j in range(n):
            axes[i, j] = fig.add_subplot(nrow, ncol, i * ncol + j + 1)
    return fig, axes


def _given_axes(ax, n: int):
    """The axes of ``ax`` (one or an array) in panel order, and as 2-D array."""
    axes = np.atleast_2d(np.asarray(ax, dtype=object))
    flat = [a for a in axes.ravel() if a is not None]
    if len(flat) != n:
        raise ValueError(f"ax must hold {n} axes (one per panel), got {len(flat)}")
    return flat, axes


def _place(axes, panel_axes, per_panel):
    """Object array shaped like ``axes`` with ``per_panel[k]`` at the cell of
    ``panel_axes[k]`` (None elsewhere)."""
    out = np.full(axes.shape, None, dtype=object)
    where = {id(a): idx for idx, a in np.ndenumerate(axes) if a is not None}
    for a, item in zip(panel_axes, per_panel):
        out[where[id(a)]] = item
    return out


_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def _decade(y, pos=None) -> str:
    """Tick label 10ⁿ in plain text (mathtext costs ~10 ms per label)."""
    n = int(round(np.log10(y))) if y > 0 else 0
    return "10" + str(n).translate(_SUPERSCRIPT)


def _log_axis(ax):
    """Logarithmic y axis with decade ticks, spanning at least two decades
    and at most ``_LOG_RANGE`` below its largest value (exact zeros and
    round-off tails would otherwise set the scale). No minor ticks: over
    many decades they only cost drawing time (about half of a figure's)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullLocator

    ax.set_yscale("log")
    ax.yaxis.set_major_locator(LogLocator(numticks=7))
    ax.yaxis.set_major_formatter(FuncFormatter(_decade))
    ax.yaxis.set_minor_locator(NullLocator())
    ys = [np.asarray(ln.get_ydata(), float) for ln in ax.get_lines()]
    ys = np.concatenate([y[np.isfinite(y) & (y > 0)] for y in ys]) if ys else []
    if len(ys):  # at least two decades, so that decade ticks are labelled
        top = ys.max()
        ax.set_ylim(min(max(ys.min(), top * _LOG_RANGE) / 2, top / 100), top * 2)


def _finish(fig, axes, lines, title, legends=None):
    if title:
        fig.suptitle(title)
    return control.ControlPlot(lines, axes, fig, legend=legends)


def _panel_rows(resp, metrics):
    """Metric keys laid out one row per space component (or 3 per row)."""
    if metrics is not None:
        keys = [metrics] if isinstance(metrics, str) else list(metrics)
        if not keys:
            raise ValueError("metrics must name at least one metric")
        for k in keys:
            if not isinstance(k, str) or k not in resp.metrics:
                raise ValueError(f"metrics has the unknown metric {k!r}; the "
                                 f"response has {list(resp.metrics)}")
        return [keys[i:i + 3] for i in range(0, len(keys), 3)]
    rows, row, comp = [], [], None
    for k in resp.metrics:
        c = resp.metric_component(k)
        if row and c != comp:
            rows.append(row)
            row = []
        row.append(k)
        comp = c
    return rows + [row]


def plot_errors(resp, metrics: Sequence[str] | None = None, *, logy: bool = True,
                ax=None, fig=None, title: str | None = None):
    """Error vector components and Ψ versus time (paper Figs 3, 4, 6).

    Parameters
    ----------
    resp : TrackingResponse
        A single run or a batch (all members are drawn, thinner).
    metrics : sequence of str, optional
        Keys of ``resp.metrics`` to draw, one panel each (default all, one
        row per space component, as in the paper's figures).
    logy : bool, optional
        Draw the Ψ panels on a logarithmic axis (default); the signed
        components stay linear.
    ax : array of matplotlib.axes.Axes, optional
        One axes per panel (in panel order), e.g. from ``plt.subplots``.
    fig : matplotlib.figure.Figure, optional
        Figure to add the panels to (default: a new pyplot figure).
    title : str, optional
        Figure title (default: the system's name).

    Returns
    -------
    control.ControlPlot
        ``.axes`` of shape (rows, columns) (unused cells ``None``), ``.lines``
        the Line2D objects of each axes; vector metrics have one line per
        component, labelled with the signal name (``x``, ``y``, ``z`` for
        Euclidean errors, ``e_R[0]`` … otherwise).
    """
    _check_response(resp)
    logy = _checks.boolean(logy, "logy")
    rows = _panel_rows(resp, metrics)
    keys = [k for r in rows for k in r]
    if ax is not None:
        panel_axes, axes = _given_axes(ax, len(keys))
        fig = panel_axes[0].figure
    else:
        ncol = max(len(r) for r in rows)
        fig, axes = _new_grid([len(r) for r in rows], fig=fig,
                              figsize=(4.2 * ncol, 0.85 + 2.9 * len(rows)))
        panel_axes = [a for a in axes.ravel() if a is not None]
    lw = 0.8 if resp.batch else 1.4
    per_panel = []
    for a, key in zip(panel_axes, keys):
        traces = _traces(resp.metrics[key], resp.batch)
        ncomp = traces[0].shape[0]
        names = _component_labels(key, ncomp)
        drawn = []
        for b, tr in enumerate(traces):
            for c, comp in enumerate(tr):
                drawn += a.plot(resp.time, comp, color=_COLORS[c % 3], lw=lw,
                                alpha=1.0 if len(traces) == 1 else 0.6,
                                label=names[c] if b == 0 and ncomp > 1 else None)
        a.set_ylabel(_axis_label(key))
        a.set_xlabel("t [s]")
        a.grid(True, alpha=0.3)
        if logy and ncomp == 1 and _base(key)[0].startswith("psi"):
            _log_axis(a)
        if ncomp > 1:  # above the axes: never over the data
            a.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=3,
                     fontsize="small", frameon=False, borderaxespad=0.1)
        per_panel.append(drawn)
    return _finish(fig, axes, _place(axes, panel_axes, per_panel),
                   title if title is not None else f"Tracking errors: {resp.sysname}")


def plot_overlay(responses, metrics: Sequence[str] | None = None, *,
                 labels: Sequence[str] | None = None, logy: bool = True,
                 ax=None, fig=None, title: str | None = None):
    """Error norms and Ψ of several responses overlaid (paper Figs 6, 7).

    Parameters
    ----------
    responses : TrackingResponse or sequence of them
        E.g. the trials of Table I, or nominal and perturbed-parameter runs.
    metrics : sequence of str, optional
        Metric keys, one panel each (default: those of the first response).
        Vector metrics are drawn as their Euclidean norm.
    labels : sequence of str, optional
        Legend labels of the responses (default ``run 1``, …).
    logy : bool, optional
        Logarithmic vertical axes (default).
    ax : array of matplotlib.axes.Axes, optional
        One axes per metric.
    fig : matplotlib.figure.Figure, optional
    title : str, optional

    Returns
    -------
    control.ControlPlot
        One axes per metric, one line per response (per member of a batch).
    """
    responses, labels = _responses(responses, labels)
    logy = _checks.boolean(logy, "logy")
    keys = list(responses[0].metrics) if metrics is None else (
        [metrics] if isinstance(metrics, str) else list(metrics))
    if not keys:
        raise ValueError("metrics must name at least one metric")
    for key in keys:
        for k, r in enumerate(responses):
            if not isinstance(key, str) or key not in r.metrics:
                raise ValueError(f"metrics has {key!r}, which responses[{k}] does "
                                 f"not have; it has {list(r.metrics)}")
    if ax is not None:
        panel_axes, axes = _given_axes(ax, len(keys))
        fig = panel_axes[0].figure
    else:
        ncol = min(3, len(keys))
        rows = [min(ncol, len(keys) - i) for i in range(0, len(keys), ncol)]
        fig, axes = _new_grid(rows, fig=fig,
                              figsize=(4.2 * ncol, 0.85 + 2.9 * len(rows)))
        panel_axes = [a for a in axes.ravel() if a is not None]
    per_panel = []
    for a, key in zip(panel_axes, keys):
        drawn = []
        for k, r in enumerate(responses):
            for b, vb in enumerate(np.atleast_2d(r.metric_norm(key))):
                drawn += a.plot(r.time, vb, color=f"C{k % 10}", lw=1.3,
                                label=labels[k] if b == 0 else None)
        a.set_ylabel(_axis_label(key, norm=True))
        a.set_xlabel("t [s]")
        a.grid(True, alpha=0.3)
        if logy:
            _log_axis(a)
        per_panel.append(drawn)
    # above the first row of panels: never over the data
    leg = panel_axes[0].legend(loc="lower left", bbox_to_anchor=(0.0, 1.0),
                               ncol=min(4, len(responses)), fontsize="small",
                               frameon=False, borderaxespad=0.1)
    legends = _place(axes, panel_axes[:1], [leg])
    return _finish(fig, axes, _place(axes, panel_axes, per_panel),
                   title if title is not None else "Error norms", legends)


def _component(resp, kind: str, component: str | None):
    space = resp.space
    if component is not None:
        _checks.text(component, "component")
        names = [c.name for c in space.components]
        if component not in names:
            raise ValueError(f"component {component!r} is not in {space}; its "
                             f"components are {names}")
        i, c = space.component(component)
        if c.kind != kind:
            raise ValueError(f"component {component!r} is {c.kind}, expected {kind}")
        return i, c
    for i, c in enumerate(space.components):
        if c.kind == kind:
            return i, c
    raise ValueError(f"{resp.space} has no {kind} component")


def _xyz(resp, i):
    """Slice of the first three state entries of component ``i``."""
    start = resp.space.slices(i)["x"].start
    return slice(start, start + 3)


def _members(resp, sl):
    """Per trace: the (N, 3) samples of ``resp.x[sl]``."""
    x = resp.x[sl]
    return [x.T] if x.ndim == 2 else [x[:, b].T for b in range(x.shape[1])]


def _tangent_map(q, center, e1, e2):
    """Azimuthal equidistant map around ``center``: (N, 2) in degrees.

    The map is continuous except at the antipode of ``center``; a path
    crossing it would jump across the map, so the line is broken there
    (a NaN row between samples more than 90° apart on the map).
    """
    c = np.clip(q @ center, -1.0, 1.0)
    theta = np.degrees(np.arccos(c))
    u, v = q @ e1, q @ e2
    r = np.hypot(u, v)
    r = np.where(r > 0, r, 1.0)
    m = np.stack([theta * u / r, theta * v / r], axis=-1)
    jump = np.flatnonzero(np.linalg.norm(np.diff(m, axis=0), axis=1) > 90.0)
    return np.insert(m, jump + 1, np.nan, axis=0)


def _sphere_panel(a, qd, runs, labels):
    a.computed_zorder = False  # draw in call order: the desired path on top
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 25), np.linspace(0, np.pi, 13))
    a.plot_wireframe(np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v),
                     color="0.85", lw=0.3)
    drawn = []
    for k, q in enumerate(runs):
        drawn += a.plot(*q.T, color=f"C{k % 10}", lw=1.0, label=labels[k])
        a.scatter(*q[0], color=f"C{k % 10}", marker="o", s=20, depthshade=False)
    drawn += a.plot(*qd.T, color="k", lw=2.6, label="desired $q_d$")
    a.scatter(*qd[0], color="k", marker="s", s=16, depthshade=False)
    for setticks in (a.set_xticks, a.set_yticks, a.set_zticks):
        setticks([-1.0, 0.0, 1.0])
    a.set_xlabel("x [-]")
    a.set_ylabel("y [-]")
    a.set_zlabel("z [-]")
    a.set_box_aspect((1, 1, 1))
    a.view_init(elev=20.0, azim=-60.0)
    return drawn


def _detail_panel(a, qd, runs, labels):
    """Close-up around the mean desired direction (angles in degrees)."""
    center = qd.mean(axis=0)
    center /= np.linalg.norm(center)
    e1 = np.cross(center, [0.0, 0.0, 1.0] if abs(center[2]) < 0.9 else [1.0, 0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(center, e1)
    d = _tangent_map(qd, center, e1, e2)
    maps = [_tangent_map(q, center, e1, e2) for q in runs]
    # tight around the desired path and the runs (a margin of 15 %, at
    # least 5° and at most the whole map, 180°)
    extent = max([np.nanmax(np.abs(d))] + [np.nanmax(np.abs(m)) for m in maps])
    lim = float(np.clip(1.15 * extent, 5.0, 180.0))
    drawn = []
    for k, m in enumerate(maps):
        drawn += a.plot(*m.T, color=f"C{k % 10}", lw=1.0, label=labels[k])
    drawn += a.plot(*d.T, color="k", lw=2.6, label="desired $q_d$")
    a.plot(*d[0], "ks", ms=5)
    a.set_xlim(-lim, lim)
    a.set_ylim(-lim, lim)
    a.set_aspect("equal")
    a.set_xlabel("angle from mean $q_d$, along $e_1$ [deg]")
    a.set_ylabel("along $e_2$ [deg]")
    a.grid(True, alpha=0.3)
    a.set_title("close-up (azimuthal equidistant map)", fontsize="medium")
    return drawn


def plot_sphere(responses, component: str | None = None, *,
                labels: Sequence[str] | None = None, detail: bool = True,
                ax=None, fig=None, title: str | None = None):
    """Direction ``q(t)`` on the unit sphere, desired against actual (Fig 4).

    Parameters
    ----------
    responses : TrackingResponse or sequence of them
        Runs drawn together (each member of a batch gets its own colour);
        the desired path is taken from the first.
    component : str, optional
        Name of the S² component (default: the first one).
    labels : sequence of str, optional
        Legend labels of the runs (default ``run 1``, …; ``actual`` for a
        single run).
    detail : bool, optional
        Add a close-up panel: an azimuthal equidistant map (angles in
        degrees) around the mean desired direction, where a small desired
        circle (e.g. the quadrotor's cable, a few degrees off the vertical)
        is visible.
    ax : matplotlib axes, optional
        A 3-D axes (and, with ``detail``, a 2-D one after it).
    fig : matplotlib.figure.Figure, optional
    title : str, optional

    Returns
    -------
    control.ControlPlot
        Axes of shape (1, 1) or (1, 2); the desired path is the thick black
        line labelled ``"desired $q_d$"``, initial points are markers.
    """
    responses, labels = _responses(responses, labels)
    detail = _checks.boolean(detail, "detail")
    if labels == ["run 1"] and not responses[0].batch:
        labels = ["actual"]
    i, c = _component(responses[0], "s2", component)
    sl = _xyz(responses[0], i)
    qd = responses[0].reference.x[sl].T
    runs, names = [], []
    for r, lab in zip(responses, labels):
        qs = _members(r, sl)
        runs += qs
        names += [lab] if len(qs) == 1 else [f"{lab} [{b}]" for b in range(len(qs))]
    npan = 2 if detail else 1
    if ax is not None:
        axs = list(np.asarray(ax, dtype=object).ravel())
        if len(axs) != npan:
            raise ValueError(f"ax must hold {npan} axes (3-D first), got {len(axs)}")
        fig = axs[0].figure
    else:
        import matplotlib.pyplot as plt

        fig = fig if fig is not None else plt.figure(
            figsize=(5.2 * npan, 4.8), layout="constrained")
        axs = [fig.add_subplot(1, npan, 1, projection="3d")]
        if detail:
            axs.append(fig.add_subplot(1, npan, 2))
    lines = np.empty((1, npan), dtype=object)
    lines[0, 0] = _sphere_panel(axs[0], qd, runs, names)
    if detail:
        lines[0, 1] = _detail_panel(axs[1], qd, runs, names)
    leg = axs[-1].legend(loc="upper right", fontsize="small")
    legends = np.array([[None] * (npan - 1) + [leg]], dtype=object)
    axes = np.array([axs], dtype=object)
    return _finish(fig, axes, lines, title if title is not None
                   else f"{c.name} on the unit sphere", legends)


#: Runs reaching farther than this many times the size of the desired path
#: and initial points are clipped (:func:`plot_path_3d`).
_FAR = 3.0


def _path_box(xd, runs, margin):
    """Cube (centre, half side) around the desired path, the initial points
    and every run that stays within ``_FAR`` times their size."""
    pts = np.vstack([xd, [x[0] for x in runs]])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    center = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo).max() + margin
    reach = [np.nanmax(np.abs(x - center)) for x in runs]
    near = [r for r in reach if r <= _FAR * half]
    return center, max([half] + [r + 0.05 * half for r in near])


def plot_path_3d(responses, component: str | None = None, *,
                 labels: Sequence[str] | None = None, margin: float = 1.0,
                 ax=None, fig=None, title: str | None = None):
    """3-D path of a Euclidean component with the desired path (Fig 5).

    The axes are equal and span a cube around the desired path, the initial
    points (plus ``margin``) and every run that stays within three times
    that size. A run going farther is drawn up to where it leaves the cube,
    marked ✕, and its legend entry says when: every run is shown without a
    far-off one shrinking the others.

    Parameters
    ----------
    responses : TrackingResponse or sequence of them
        Runs (e.g. the trials of Table I); the desired path is taken from
        the first.
    component : str, optional
        Name of the ℝ³ component (default: the first Euclidean one).
    labels : sequence of str, optional
        Legend labels of the runs (default ``run 1``, …).
    margin : float, optional
        Margin of the cube around the desired path and the initial points,
        in the component's unit (default 1).
    ax : mpl_toolkits.mplot3d.Axes3D, optional
    fig : matplotlib.figure.Figure, optional
    title : str, optional

    Returns
    -------
    control.ControlPlot
        One 3-D axes: a dashed ``"desired"`` line, one line per run (per
        member of a batch) and a marker at every initial point.
    """
    responses, labels = _responses(responses, labels)
    margin = _checks.nonnegative(margin, "margin")
    i, c = _component(responses[0], "euclidean", component)
    if c.dim != 3:
        raise ValueError(f"component {c.name!r} must be 3-dimensional, got {c.dim}")
    sl = _xyz(responses[0], i)
    if ax is None:
        import matplotlib.pyplot as plt

        fig = fig if fig is not None else plt.figure(figsize=(6.4, 5.6),
                                                     layout="constrained")
        ax = fig.add_subplot(projection="3d")
    else:
        ax = np.asarray(ax, dtype=object).ravel()[0]
        fig = ax.figure
    xd = responses[0].reference.x[sl].T
    runs = [(r, lab, x) for r, lab in zip(responses, labels) for x in _members(r, sl)]
    center, half = _path_box(xd, [x for *_, x in runs], margin)
    ax.computed_zorder = False  # draw in call order: the desired path on top
    drawn = []
    for k, (r, lab, x) in enumerate(runs):
        out = np.flatnonzero(~(np.abs(x - center) <= half).all(axis=1))
        end = out[0] if len(out) else len(x)
        note = f" (leaves the plot at t = {r.time[end]:.2f} s, ✕)" if len(out) else ""
        drawn += ax.plot(*x[:end].T, color=f"C{k % 10}", lw=1.3, label=lab + note)
        ax.scatter(*x[0], color=f"C{k % 10}", marker="o", s=40, depthshade=False)
        if len(out):
            ax.scatter(*x[end - 1], color=f"C{k % 10}", marker="x", s=60,
                       depthshade=False)
    drawn = ax.plot(*xd.T, "--", color="k", lw=1.8, label="desired") + drawn
    for setlim, j in ((ax.set_xlim, 0), (ax.set_ylim, 1), (ax.set_zlim, 2)):
        setlim(center[j] - half, center[j] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel(f"{c.name} x [m]")
    ax.set_ylabel(f"{c.name} y [m]")
    ax.set_zlabel(f"{c.name} z [m]")
    leg = ax.legend(handles=drawn, loc="upper left", fontsize="small")
    return _finish(fig, np.array([[ax]], dtype=object),
                   np.array([[drawn]], dtype=object),
                   title if title is not None else f"path of {c.name}",
                   np.array([[leg]], dtype=object))


def plot_response(resp, kind: str = "errors", **kwargs):
    """Plot a :class:`~ltvgeo.TrackingResponse` (``TrackingResponse.plot``).

    Parameters
    ----------
    resp : TrackingResponse
    kind : {"errors", "states"}, optional
        ``"errors"``: :func:`plot_errors`; ``"states"``: python-control's
        :func:`control.time_response_plot` of the states and inputs.
    **kwargs
        Passed on (e.g. ``ax=``, ``title=``).

    Returns
    -------
    control.ControlPlot
    """
    kind = _checks.choice(kind, "kind", ("errors", "states"))
    if kind == "errors":
        return plot_errors(resp, **kwargs)
    return control.time_response_plot(resp, **kwargs)


# ----------------------------------------------------------------------------
# robustness studies
# ----------------------------------------------------------------------------
_OUTCOME_STYLE = {"converged": ("tab:green", "o"), "not converged": ("tab:orange", "s"),
                  "diverged": ("tab:red", "x")}


def _positive_log(ax, axis: str, values) -> None:
    v = np.asarray(values, float)
    if np.any(np.isfinite(v) & (v > 0)):
        getattr(ax, f"set_{axis}scale")("log")


def plot_study(result, x: str | None = None, y: str | None = None, *,
               metrics: Sequence[str] | None = None, fig=None, title=None):
    """Success map over the initial errors and histograms of the final errors.

    Left: each trial at its initial errors (metric ``x`` against metric
    ``y``, or against the trial index), coloured by outcome (converged,
    not converged, diverged). Right: histograms of the final magnitudes of
    the headline metrics over the trials that did not diverge, on
    logarithmic bins, with the thresholds of "converged" as dashed lines.

    Parameters
    ----------
    result : MonteCarloResult
    x, y : str, optional
        Metric keys of the map's axes (default: the first two headline
        metrics; the trial index if there is only one).
    metrics : sequence of str, optional
        Metrics of the histograms (default: the headline metrics).
    fig : matplotlib.figure.Figure, optional
    title : str, optional

    Returns
    -------
    control.ControlPlot
    """
    import matplotlib.pyplot as plt

    heads = list(result.headline)
    x = x if x is not None else (heads[0] if heads else None)
    y = y if y is not None else (heads[1] if len(heads) > 1 else None)
    for name, key in (("x", x), ("y", y)):
        if key is not None and key not in result.initial_errors:
            raise ValueError(f"{name} must be a metric among "
                             f"{sorted(result.initial_errors)}, got {key!r}")
    metrics = list(metrics) if metrics is not None else heads
    n = max(1, len(metrics))
    if fig is None:
        fig = plt.figure(figsize=(9.0, 3.6), layout="constrained")
    gs = fig.add_gridspec(n, 2, width_ratios=[1.2, 1.0])
    ax_map = fig.add_subplot(gs[:, 0])
    lines = []
    xv = result.initial_errors[x] if x is not None else np.arange(result.n_trials)
    yv = result.initial_errors[y] if y is not None else np.arange(result.n_trials)
    for word, (color, marker) in _OUTCOME_STYLE.items():
        sel = result.outcome == word
        if sel.any():
            lines.append(ax_map.scatter(xv[sel], yv[sel], s=14, color=color,
                                        marker=marker,
                                        label=f"{word} ({int(sel.sum())})"))
    ax_map.set_xlabel(("initial " + _axis_label(x, norm=True)) if x else "trial")
    ax_map.set_ylabel(("initial " + _axis_label(y, norm=True)) if y else "trial")
    if x is not None:
        _positive_log(ax_map, "x", xv)
    if y is not None:
        _positive_log(ax_map, "y", yv)
    leg = ax_map.legend(fontsize="small", loc="best")
    axes = [ax_map]
    ok = ~result.diverged
    for i, key in enumerate(metrics):
        a = fig.add_subplot(gs[i, 1])
        v = np.asarray(result.final_errors[key], float)[ok]
        v = v[np.isfinite(v) & (v > 0)]
        if len(v):
            lo, hi = np.log10(v.min()), np.log10(v.max())
            bins = np.logspace(lo - 0.05, max(hi, lo + 0.1) + 0.05, 30)
            a.hist(v, bins=bins, color="tab:blue")
            a.set_xscale("log")
        thr = result.tol.get(_base(key)[0])
        if thr is not None:
            a.axvline(thr, color="k", ls="--", lw=1)
        a.set_xlabel("final " + _axis_label(key, norm=True))
        a.set_ylabel("trials")
        axes.append(a)
    s = result.summary()
    lo, hi = s.interval
    fig.suptitle(title if title is not None else
                 f"{result.plant_name}: {s.counts['converged']}/{s.n_trials} "
                 f"converged ({100 * s.confidence:g} % interval {lo:.2f}–{hi:.2f})",
                 fontsize="medium")
    return control.ControlPlot(np.array([lines], dtype=object),
                               np.array(axes, dtype=object), fig, legend=[leg])


def plot_success_fraction(results, labels: Sequence[str], metric: str, *,
                          bins=10, ax=None, title=None, confidence: float = 0.95):
    """Fraction of converged trials against an initial error, per study.

    Trials are binned by their initial ``metric``; each study is a line of
    its per-bin success fractions with a band of the Wilson score interval.

    Parameters
    ----------
    results : sequence of MonteCarloResult
    labels : sequence of str
        One legend label per study.
    metric : str
        Initial-error metric of the bins (e.g. ``"psi_R"``).
    bins : int or array_like, optional
        Number of equal bins over the common range, or the bin edges.
    ax : matplotlib.axes.Axes, optional
    title : str, optional
    confidence : float, optional
        Level of the bands.

    Returns
    -------
    control.ControlPlot
    """
    import matplotlib.pyplot as plt

    from .studies.montecarlo import wilson_interval

    results, labels = list(results), list(labels)
    if len(results) != len(labels):
        raise ValueError("labels must have one entry per result")
    allv = np.concatenate([r.initial_errors[metric] for r in results])
    edges = (np.linspace(allv.min(), allv.max(), int(bins) + 1)
             if np.ndim(bins) == 0 else np.asarray(bins, float))
    if ax is None:
        fig, ax = plt.subplots(figsize=(6.0, 4.0), layout="constrained")
    fig = ax.figure
    mid = 0.5 * (edges[:-1] + edges[1:])
    lines = []
    styles = [("o", "-"), ("s", "--"), ("^", ":"), ("D", "-.")]
    for i, (r, lab) in enumerate(zip(results, labels)):
        marker, ls = styles[i % len(styles)]
        idx = np.clip(np.searchsorted(edges, r.initial_errors[metric], side="right")
                      - 1, 0, len(mid) - 1)
        k = np.array([np.sum(r.converged[idx == b]) for b in range(len(mid))])
        n = np.array([np.sum(idx == b) for b in range(len(mid))])
        frac = np.where(n > 0, k / np.maximum(n, 1), np.nan)
        band = np.array([wilson_interval(int(a), int(b), confidence) if b else
                         (np.nan, np.nan) for a, b in zip(k, n)])
        (ln,) = ax.plot(mid, frac, marker=marker, ls=ls, label=lab, mfc="none")
        ax.fill_between(mid, band[:, 0], band[:, 1], color=ln.get_color(), alpha=0.15)
        lines.append(ln)
    ax.set_xlabel("initial " + _axis_label(metric, norm=True))
    ax.set_ylabel("fraction converged [-]")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(True, alpha=0.3)
    leg = ax.legend(fontsize="small", loc="lower left")
    if title:
        ax.set_title(title, fontsize="medium")
    return control.ControlPlot(np.array([lines], dtype=object),
                               np.array([ax], dtype=object), fig, legend=[leg])
