"""Reproduction of the paper's Section VI: figures 3–7, their table and PNGs.

Each ``reproduce_fig*`` function builds the figure's cases
(:func:`~ltvgeo.paper.paper_case`), designs the finite-horizon LQR on the
linearization along the flat-output reference, simulates the nonlinear
closed loop from the paper's initial states (one batch per error map and
parameter set, fixed-step RKMK4 on the reference's checked table,
``Reference.tabulate``) and returns one row per trial with its outcome
(:meth:`TrackingResponse.outcome`: ``"converged"``, ``"not converged"``,
``"diverged"``), initial and final headline error and settling time
(thresholds :data:`~ltvgeo.simulate.CONVERGED_TOL`). :func:`reproduce`
runs all of them and writes ``reproduce.json`` and the figures.

The error maps compared (:data:`REPRO_MAPS`): the package's first-order
consistent map, the paper's printed maps (2)/(4), and the geodesic map (the
exact inverse of the retraction, ``convention="geodesic"``).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from .._checks import boolean
from ..simulate import CONVERGED_TOL, simulate
from .cases import PARAMETER_SETS, paper_case
from .outdir import check_out_dir

__all__ = ["REPRO_MAPS", "reproduce", "reproduce_fig3", "reproduce_fig4",
           "reproduce_quadload", "reproduce_fig7", "attraction_fraction",
           "format_reproduction"]

#: Error maps compared by :func:`reproduce`.
REPRO_MAPS = ("consistent", "paper", "geodesic")

#: The metric a figure's table reports, per system.
_HEADLINE = {"pendulum3d": "psi_R", "spherical": "psi_q", "quadload": "e_x"}
#: Fig 7's "bounded" verdict: ‖e_x(t)‖ stays within this of the reference
#: over the whole horizon [m] (twice the extent of the desired path; the
#: runs that leave it end 40–500 m away).
BOUNDED = 10.0


def _fast(fast: bool | None = None) -> bool:
    """``fast`` checked, or (None) from the environment variable LTVGEO_FAST."""
    if fast is not None:
        return boolean(fast, "fast")
    return os.environ.get("LTVGEO_FAST", "").strip() not in ("", "0", "false", "no")


def _closed_loop(case, lqr, X0, convention, *, reference, dt, max_error=1e3,
                 save_every=10, plant=None):
    """Batch closed-loop run of ``case`` with one of :data:`REPRO_MAPS`."""
    plant = case.plant if plant is None else plant
    return simulate(plant, lqr, X0, reference=reference, dt=dt,
                    convention=convention, max_error=max_error, save_every=save_every)


def _rows(resp, names, *, figure, system, convention, horizon, extra=None):
    """Table rows (one per batch member) of a batch response."""
    metric = _HEADLINE[system]
    tol = CONVERGED_TOL[metric]
    v = np.atleast_2d(resp.metric_norm(metric))
    st = np.atleast_1d(resp.settling_time(metric, tol))
    words = np.atleast_1d(resp.outcome())
    rows = []
    for b, name in enumerate(names):
        finals = {k: float(np.atleast_2d(resp.metric_norm(k))[b, -1])
                  for k in resp.metrics}
        row = dict(figure=figure, system=system, trial=name, convention=convention,
                   horizon=float(horizon), metric=metric, tol=tol,
                   initial=float(v[b, 0]), final=float(v[b, -1]),
                   max=float(np.nanmax(v[b])),
                   settling_time=float(st[b]) if np.isfinite(st[b]) else None,
                   outcome=str(words[b]), finals=finals)
        if words[b] == "diverged":
            row["diverged_time"] = float(np.atleast_1d(resp.diverged_time)[b])
        row.update(extra or {})
        rows.append(row)
    return rows


def _labelled(resp, names):
    """Members of a batch response and legend labels with their outcome."""
    words = np.atleast_1d(resp.outcome())
    return ([resp.member(b) for b in range(len(names))],
            [f"{n} ({w})" for n, w in zip(names, words)])


def _savefig(fig, out, name, files):
    import matplotlib.pyplot as plt

    if out is not None:
        Path(out).mkdir(parents=True, exist_ok=True)
        path = Path(out) / name
        fig.savefig(path, dpi=80)
        files.append(path.name)
    plt.close(fig)


def _plotting():
    from .. import plotting

    return plotting


def reproduce_fig3(out=None, *, fast: bool | None = None,
                   horizons: tuple = (10.0, 20.0),
                   maps: tuple = ("consistent", "paper")) -> dict:
    """Fig 3: the 3D pendulum recovering from Ψ_R(0) = 2.

    Runs the paper's case (Section VI-A) for each horizon and error map;
    writes ``fig3_T<h>.png`` (errors and Ψ_R, first map) if ``out`` is given.

    Parameters
    ----------
    out : str or Path, optional
        Directory for the PNG files; none written if omitted.
    fast : bool, optional
        Short horizon (3 s) and a coarse step, for smoke tests. Default:
        the environment variable ``LTVGEO_FAST``.
    horizons : tuple of float, optional
        LQR/simulation horizons (the paper's is 10 s).
    maps : tuple of str, optional
        Error maps, among :data:`REPRO_MAPS`.

    Returns
    -------
    dict
        ``rows`` (one summary dict per run), ``files`` (PNG names),
        ``responses`` (by ``(horizon, map)``).
    """
    fast = _fast(fast)
    horizons, dt = ((3.0,), 5e-3) if fast else (tuple(horizons), 1e-3)
    rows, files, responses = [], [], {}
    for T in horizons:
        case = paper_case("pendulum3d", horizon=T)
        ref, lqr = case.design()
        X0 = case.initial_states["fig3"][None]
        for em in maps:
            resp = _closed_loop(case, lqr, X0, em, reference=ref, dt=dt)
            responses[(T, em)] = resp
            rows += _rows(resp, ["fig3"], figure="3", system="pendulum3d",
                          convention=em, horizon=T)
    if out is not None:
        for T in horizons:
            resp = responses[(T, maps[0])]
            cp = _plotting().plot_errors(
                resp.member(0), title=f"Fig. 3: 3D pendulum from Ψ_R(0) = 2, "
                f"T = {T:g} s, {maps[0]} error map: {resp.outcome()[0]}")
            _savefig(cp.figure, out, f"fig3_T{T:g}.png", files)
    return dict(rows=rows, files=files, responses=responses)


#: Fig 4's two readings of the printed tension: (row label, tension_sign).
TENSION_SIGNS = (("ltvgeo sign", 1), ("opposite sign", -1))


def reproduce_fig4(out=None, *, fast: bool | None = None,
                   maps: tuple = ("consistent", "paper")) -> dict:
    """Fig 4: the spherical pendulum from q₀ = [−√2/2, 0, −√2/2].

    The paper's flat output T_d is read both ways (:data:`TENSION_SIGNS`):
    with ltvgeo's convention (T_d is the cable's force on the mass, q_d =
    −T_d/‖T_d‖, the mass below the pivot; Ψ_q(0) = 0.034) and with the
    opposite sign (q_d = +T_d/‖T_d‖, above the pivot; Ψ_q(0) = 1.97, the
    "very large initial error" of the paper's text). Writes
    ``fig4_errors.png``, ``fig4_errors_opposite.png`` and ``fig4_sphere.png``
    (first map) if ``out`` is given.

    Parameters
    ----------
    out : str or Path, optional
        Directory for the PNG files; none written if omitted.
    fast : bool, optional
        Horizon 3 s and a coarse step instead of 10 s. Default: the
        environment variable ``LTVGEO_FAST``.
    maps : tuple of str, optional
        Error maps, among :data:`REPRO_MAPS`.

    Returns
    -------
    dict
        ``rows`` (with ``variant``: the tension sign), ``files``,
        ``responses`` (by ``(variant, map)``).
    """
    fast = _fast(fast)
    T, dt = (3.0, 5e-3) if fast else (10.0, 1e-3)
    rows, files, responses = [], [], {}
    for variant, sign in TENSION_SIGNS:
        case = paper_case("spherical", horizon=T, tension_sign=sign)
        ref, lqr = case.design()
        X0 = case.initial_states["fig4"][None]
        for em in maps:
            resp = _closed_loop(case, lqr, X0, em, reference=ref, dt=dt)
            responses[(variant, em)] = resp
            rows += _rows(resp, ["fig4"], figure="4", system="spherical",
                          convention=em, horizon=T, extra=dict(variant=variant))
    if out is not None:
        _fig4_figures(responses, maps[0], out, files)
    return dict(rows=rows, files=files, responses=responses)


def _fig4_figures(responses, em, out, files):
    import matplotlib.pyplot as plt

    plotting = _plotting()
    for (variant, _), suffix in zip(TENSION_SIGNS, ("", "_opposite")):
        resp = responses[(variant, em)]
        cp = plotting.plot_errors(
            resp.member(0), title=f"Fig. 4: spherical pendulum, T_d with {variant}, "
            f"{em} error map: {resp.outcome()[0]}")
        _savefig(cp.figure, out, f"fig4_errors{suffix}.png", files)
    fig = plt.figure(figsize=(10.0, 5.0), layout="constrained")
    for k, (variant, _) in enumerate(TENSION_SIGNS):
        resp = responses[(variant, em)]
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        plotting.plot_sphere(resp.member(0), detail=False, ax=ax, title="")
        psi0 = float(resp.metric_norm("psi_q")[0, 0])
        ax.set_title(f"T_d with {variant}: Ψ_q(0) = {psi0:.3g}, "
                     f"{resp.outcome()[0]}", fontsize="medium")
    fig.suptitle("Fig. 4: cable direction q on S², desired (black) and actual")
    _savefig(fig, out, "fig4_sphere.png", files)


def _quad_trials(case, mirrored: bool = True) -> dict:
    trials = dict(case.initial_states)
    if mirrored:
        x = trials["trial3"].copy()
        x[8] = -x[8]  # q₀ z mirrored: the load below the quadrotor
        trials["trial3_mirrored"] = x
    return trials


def attraction_fraction(case, lqr, x0, convention="consistent", *, reference,
                        alphas=None, dt: float = 2e-3, tol: dict | None = None,
                        plant=None) -> dict:
    """Largest fraction of a trial's initial error that still converges.

    A use of :func:`ltvgeo.region_of_attraction` along the trial's geodesic
    error direction, with one round on a grid of α: the initial states
    ``space.interpolate(x_d(0), x0, α)`` run in one batch; a member counts
    if its :meth:`~ltvgeo.TrackingResponse.outcome` is ``"converged"``.

    Parameters
    ----------
    case : PaperCase
        The quadrotor-load case (its plant, unless ``plant`` is given).
    lqr : FiniteHorizonLQR
    x0 : array_like, shape (24,)
    convention : {"consistent", "paper", "geodesic"}, optional
        Error map of the feedback (as in :func:`~ltvgeo.simulate`).
    reference : Reference-like
    alphas : array_like, optional
        Grid (default 0.05, 0.10, …, 1.0).
    dt : float, optional
    tol : dict, optional
        Thresholds passed to :meth:`~ltvgeo.TrackingResponse.outcome`
        (default :data:`~ltvgeo.simulate.CONVERGED_TOL`).
    plant : ManifoldSystem, optional

    Returns
    -------
    dict
        ``alpha_star`` (the largest grid α up to which every member
        converged), ``alphas``, ``converged`` (per α), ``final_e_x``,
        ``max_psi_q`` (largest cable-angle error Ψ_q of each run).
    """
    from ..studies import region_of_attraction

    alphas = np.round(np.arange(0.05, 1.0001, 0.05), 4) if alphas is None \
        else np.sort(np.asarray(alphas, dtype=float))
    plant = case.plant if plant is None else plant
    xd0 = np.asarray(reference.state(reference.t_span[0]), dtype=float)
    direction = plant.space.error(np.asarray(x0, float), xd0, convention="geodesic")
    # one round on the grid: the largest α up to which every grid member
    # converges
    roa = region_of_attraction(plant, lqr, direction, reference=reference,
                               levels=alphas, max_rounds=1, dt=dt,
                               convention=convention, max_error=1e3, tol=tol,
                               save_every=25)
    study = roa.studies[0]
    ok = study.converged
    return dict(alpha_star=float(roa.radius[0]), alphas=alphas.tolist(),
                converged=ok.tolist(), final_e_x=study.final_errors["e_x"].tolist(),
                max_psi_q=study.max_errors["psi_q"].tolist())


def _quad_design(T, pset, plant_params=None):
    """Case, LQR and spline reference of the quadrotor-load."""
    case = paper_case("quadload", horizon=T, params=pset, plant_params=plant_params)
    ref, lqr = case.design()
    return case, lqr, ref


def _mass_label(case) -> str:
    return f"m_L = {case.plant.params['mL']:.4g} kg"


def reproduce_quadload(out=None, *, fast: bool | None = None,
                       maps: tuple = REPRO_MAPS, attraction: bool = True,
                       params: tuple = ("lab", "printed")) -> dict:
    """Figs 5–6: quadrotor with a suspended load, Table I trials 1–3.

    Runs the three trials (and trial 3 with q₀'s z mirrored) with every
    error map and parameter set (:data:`~ltvgeo.paper.PARAMETER_SETS`),
    measures the attraction fraction α* of each trial under the
    ``"printed"`` set (:func:`attraction_fraction`), and writes ``fig5.png``
    (load paths, one panel per set) and ``fig6_<set>.png`` (error norms) if
    ``out`` is given.

    Parameters
    ----------
    out : str or Path, optional
    fast : bool, optional
        Horizon 3 s, no attraction scan, the first parameter set only.
        Default: ``LTVGEO_FAST``.
    maps : tuple of str, optional
    attraction : bool, optional
        Measure α* (three batch runs per map).
    params : tuple of str, optional
        Parameter sets to run.

    Returns
    -------
    dict
        ``rows``, ``attraction`` (``{trial: {map: result}}``), ``files``,
        ``responses`` (by ``(set, map)``), ``designs`` (``{set: (case, lqr,
        reference)}``, reused by :func:`reproduce_fig7`).
    """
    fast = _fast(fast)
    T, dt = (3.0 if fast else 10.0), 2e-3
    params = tuple(params)[:1] if fast else tuple(params)
    rows, files, responses, designs = [], [], {}, {}
    names = None
    for pset in params:
        case, lqr, ref = designs[pset] = _quad_design(T, pset)
        trials = _quad_trials(case)
        names = list(trials)
        X0 = np.stack(list(trials.values()))
        for em in maps:
            resp = _closed_loop(case, lqr, X0, em, reference=ref, dt=dt)
            responses[(pset, em)] = resp
            rows += _rows(resp, names, figure="5-6", system="quadload",
                          convention=em, horizon=T,
                          extra=dict(params=pset, mL=case.plant.params["mL"]))
    attr = {}
    if attraction and not fast and "printed" in designs:
        case, lqr, ref = designs["printed"]
        for name in ("trial1", "trial2", "trial3"):
            attr[name] = {em: attraction_fraction(
                case, lqr, case.initial_states[name], em, reference=ref, dt=dt)
                for em in maps}
    if out is not None:
        _quad_figures(responses, designs, names, maps[0], out, files)
    return dict(rows=rows, attraction=attr, files=files, responses=responses,
                designs=designs)


def _quad_figures(responses, designs, names, em, out, files):
    import matplotlib.pyplot as plt

    plotting = _plotting()
    fig = plt.figure(figsize=(6.4 * len(designs), 5.8), layout="constrained")
    for p, (pset, (case, *_)) in enumerate(designs.items()):
        ax = fig.add_subplot(1, len(designs), p + 1, projection="3d")
        runs, labels = _labelled(responses[(pset, em)], names)
        plotting.plot_path_3d(runs, labels=labels, ax=ax, title="")
        ax.set_title(f"params {pset!r} ({_mass_label(case)}), {em} error map",
                     fontsize="medium")
    fig.suptitle("Fig. 5: load paths of Table I's trials (dots: initial points)")
    _savefig(fig, out, "fig5.png", files)
    for pset, (case, *_) in designs.items():
        runs, labels = _labelled(responses[(pset, em)], names)
        cp = plotting.plot_overlay(
            runs, metrics=["e_x", "psi_q", "psi_R"], labels=labels,
            title=f"Fig. 6: error norms, params {pset!r} ({_mass_label(case)}), "
                  f"{em} error map")
        _savefig(cp.figure, out, f"fig6_{pset}.png", files)


def reproduce_fig7(out=None, *, fast: bool | None = None,
                   maps: tuple = ("consistent", "paper"),
                   factors: tuple = (1.5, 0.9), params: tuple = ("lab", "printed"),
                   nominal: dict | None = None) -> dict:
    """Fig 7: load mass +50 % and −10 %, controller of the nominal model.

    For each parameter set the plant is built with ``m_L = factor × m_L``
    while the reference, its feedforward ``u_d`` and the LQR stay those of
    the nominal model. A row's ``bounded`` says whether ‖e_x(t)‖ ≤
    :data:`BOUNDED` (10 m) over the whole horizon (the paper's claim for
    this figure: "keeps the error bounded"). Writes
    ``fig7_<set>.png`` (load paths, one panel per factor) if ``out`` is given.

    Parameters
    ----------
    out : str or Path, optional
    fast : bool, optional
    maps : tuple of str, optional
    factors : tuple of float, optional
        Load-mass factors (the paper's +50 % and −10 %).
    params : tuple of str, optional
        Nominal parameter sets.
    nominal : dict, optional
        The result of :func:`reproduce_quadload` (its designs are reused
        instead of recomputed).

    Returns
    -------
    dict
        ``rows``, ``files``, ``responses`` (by ``(set, factor, map)``).
    """
    fast = _fast(fast)
    T, dt = (3.0 if fast else 10.0), 2e-3
    params = tuple(params)[:1] if fast else tuple(params)
    rows, files, responses = [], [], {}
    designs = {}
    for pset in params:
        done = (nominal or {}).get("designs", {}).get(pset)
        designs[pset] = done if done and done[0].t_span == (0.0, T) \
            else _quad_design(T, pset)
        case, lqr, ref = designs[pset]
        names = list(case.initial_states)
        X0 = np.stack(list(case.initial_states.values()))
        for fac in factors:
            mL = fac * case.plant.params["mL"]
            plant = paper_case("quadload", horizon=T, params=pset,
                               plant_params={"mL": mL}).plant
            for em in maps:
                resp = _closed_loop(case, lqr, X0, em, reference=ref, dt=dt,
                                    plant=plant)
                responses[(pset, fac, em)] = resp
                new = _rows(resp, names, figure="7", system="quadload",
                            convention=em, horizon=T,
                            extra=dict(params=pset, mL=round(mL, 5), factor=fac))
                for r in new:
                    r["bounded"] = r["outcome"] != "diverged" and r["max"] <= BOUNDED
                rows += new
    if out is not None:
        _fig7_figures(responses, designs, factors, maps[0], out, files)
    return dict(rows=rows, files=files, responses=responses)


def _fig7_figures(responses, designs, factors, em, out, files):
    import matplotlib.pyplot as plt

    plotting = _plotting()
    for pset, (case, *_) in designs.items():
        names = list(case.initial_states)
        fig = plt.figure(figsize=(6.4 * len(factors), 5.8), layout="constrained")
        for p, fac in enumerate(factors):
            ax = fig.add_subplot(1, len(factors), p + 1, projection="3d")
            runs, labels = _labelled(responses[(pset, fac, em)], names)
            plotting.plot_path_3d(runs, labels=labels, ax=ax, title="")
            mL = fac * case.plant.params["mL"]
            ax.set_title(f"({'ab'[p] if p < 2 else p}) m_L {fac - 1:+.0%} "
                         f"(m_L = {mL:.4g} kg)", fontsize="medium")
        fig.suptitle(f"Fig. 7: load mass perturbed, nominal controller of params "
                     f"{pset!r} ({_mass_label(case)}), {em} error map")
        _savefig(fig, out, f"fig7_{pset}.png", files)


def reproduce(out: str | Path = "reproduce", *, fast: bool | None = None,
              verbose: bool = True) -> dict:
    """Reproduce the paper's figures 3–7: PNGs, ``reproduce.json``, table.

    Runs :func:`reproduce_fig3`, :func:`reproduce_fig4`,
    :func:`reproduce_quadload` (figs 5–6, attraction fractions) and
    :func:`reproduce_fig7`, writes their figures and a JSON file with one
    row per trial, error map, horizon and parameter set, and prints the
    table (:func:`format_reproduction`) and one line per figure as it is
    done. ``python -m ltvgeo reproduce`` calls it.

    Parameters
    ----------
    out : str or Path, optional
        Output directory (created).
    fast : bool, optional
        Short horizons, coarse steps, one parameter set, no attraction scan
        (a smoke test). Default: the environment variable ``LTVGEO_FAST``.
    verbose : bool, optional
        Print progress and the table.

    Returns
    -------
    dict
        ``rows``, ``attraction``, ``files``, ``timings_s``, ``fast``.
    """
    fast = _fast(fast)
    verbose = boolean(verbose, "verbose")
    out = check_out_dir(out)
    rows, files, timings, quad = [], [], {}, {}
    tic = time.perf_counter()
    steps = (("fig3", reproduce_fig3, {}), ("fig4", reproduce_fig4, {}),
             ("fig5_6", reproduce_quadload, {}), ("fig7", reproduce_fig7, None))
    for key, fn, kw in steps:
        t = time.perf_counter()
        res = fn(out, fast=fast, **(kw if kw is not None else {"nominal": quad}))
        if key == "fig5_6":
            quad = res
        rows += res["rows"]
        files += res["files"]
        timings[key] = time.perf_counter() - t
        if verbose:
            print(f"  {key:<7} {len(res['rows']):3d} runs  {timings[key]:6.1f} s",
                  flush=True)
    timings["total"] = time.perf_counter() - tic
    summary = dict(fast=bool(fast), rows=rows, attraction=quad.get("attraction", {}),
                   files=files, timings_s=timings, tolerances=dict(CONVERGED_TOL),
                   parameter_sets={k: dict(v.values, source=v.source)
                                   for k, v in PARAMETER_SETS["quadload"].items()},
                   notes="error maps: consistent (package default), paper "
                         "(printed eqs. (2)/(4)), geodesic (exact inverse of "
                         "the retraction); see docs/reproduction.rst")
    (out / "reproduce.json").write_text(json.dumps(summary, indent=2, default=float))
    if verbose:
        print(format_reproduction(summary))
        print(f"wrote {out / 'reproduce.json'}")
        for name in files:
            print(f"wrote {out / name}")
    return summary


def format_reproduction(summary: dict) -> str:
    """The table of outcomes, final errors and settling times of :func:`reproduce`.

    Parameters
    ----------
    summary : dict
        A dict with ``rows`` (and optionally ``attraction``), as returned
        by :func:`reproduce` or by one of the ``reproduce_fig*`` functions.

    Returns
    -------
    str
    """
    head = (f"{'fig':<4}{'system':<11}{'params':<16}{'trial':<16}{'map':<11}"
            f"{'T':>4}  {'metric':<6}{'initial':>10}{'final':>10}"
            f"{'settles':>9}  outcome")
    lines = [head, "-" * len(head)]
    for r in summary["rows"]:
        st = r["settling_time"]
        st_s = f"{st:7.2f} s" if st is not None else "    never"
        params = r.get("params", r.get("variant", ""))
        if "factor" in r:
            params += f" m_L×{r['factor']:g}"
        word = r["outcome"] + (" (bounded)" if r.get("bounded") and
                               r["outcome"] != "converged" else "")
        lines.append(
            f"{r['figure']:<4}{r['system']:<11}{params:<16}{r['trial']:<16}"
            f"{r['convention']:<11}{r['horizon']:4g}  {r['metric']:<6}"
            f"{r['initial']:10.3g}{r['final']:10.3g}{st_s}  {word}")
    lines.append("converged: ran to the end, "
                 + ", ".join(f"{k} ≤ {v:g}" for k, v in CONVERGED_TOL.items())
                 + " at T and ‖s(T)‖ ≤ ‖s(0)‖ (TrackingResponse.outcome); settles: "
                   "time from which the metric stays below its threshold; "
                   f"bounded (Fig. 7): ‖e_x(t)‖ ≤ {BOUNDED:g} m throughout")
    attr = summary.get("attraction") or {}
    if attr:
        lines.append("")
        lines.append("attraction fraction α* under params 'printed' (largest α on a "
                     "0.05 grid such that every initial state retract(x_d(0), a·s0), "
                     "a ≤ α, converges):")
        for trial, d in attr.items():
            lines.append(f"  {trial:<8}" + "  ".join(
                f"{em} {v['alpha_star']:.2f}" for em, v in d.items()))
    return "\n".join(lines)
