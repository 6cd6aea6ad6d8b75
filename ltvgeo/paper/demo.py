"""The demo pipeline of ``python -m ltvgeo demo SYSTEM``.

:func:`run_demo` runs the whole pipeline on one of the paper's cases and
reports each stage as it finishes, with its wall time:

1. reference — the flat-output reference and its dynamics residual, and
   its checked table (``Reference.tabulate``, relative error ≤ 1e-12) that
   the later stages evaluate;
2. linearization check — :func:`~ltvgeo.verify_linearization` (analytic
   against automatic model, ε² scaling against the nonlinear dynamics
   over the first 0.5 s);
3. controllability — :func:`~ltvgeo.constrained_controllability` at a few
   times (exact Taylor coefficients of the flat-output reference);
4. LQR — :func:`~ltvgeo.finite_horizon_lqr` with a loose rtol (the
   feedback needs far less accuracy than the default's);
5. simulation — every initial state in one batch
   (:func:`~ltvgeo.simulate`, fixed-step RKMK4, tqdm progress bar);
6. figures — PNGs of the errors, error norms, sphere and paths.

It writes ``summary.json`` and the figures to ``out/SYSTEM/`` and returns
the summary. Each trial's outcome is :meth:`TrackingResponse.outcome`'s
word (``"converged"``, ``"not converged"``, ``"diverged"``).
"""

from __future__ import annotations

import json
import os
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from .._checks import boolean, choice, positive
from ..controllability import constrained_controllability
from ..linearize import variation_linearize, verify_linearization
from ..lqr import finite_horizon_lqr
from ..simulate import CONVERGED_TOL, simulate
from .cases import PARAMETER_SETS, paper_case
from .outdir import check_out_dir

__all__ = ["run_demo", "format_summary"]

#: Metrics of the error-norm figure and the headline metric, per system.
_NORMS = {"pendulum3d": ["e_R", "e_Omega", "psi_R"],
          "spherical": ["e_q", "e_omega", "psi_q"],
          "quadload": ["e_x", "psi_q", "psi_R"]}
_HEADLINE = {"pendulum3d": "psi_R", "spherical": "psi_q", "quadload": "e_x"}
#: LQR tolerance: on the quadrotor-load the gains then differ from an
#: rtol = 1e-6 table by 1e-6 relative, far below what the feedback resolves,
#: at half the nodes.
_LQR_RTOL = 1e-4
#: Horizon of the linearization check [s] (41 samples of the ε² mismatch).
_CHECK_HORIZON = 0.5
#: Spacing of the saved samples [s] (figures and metrics).
_SAMPLE = 0.01


class _Stages:
    """Prints one line per pipeline stage as it ends, with its wall time."""

    def __init__(self, verbose: bool, n: int):
        self.verbose, self.n, self.k = verbose, n, 0
        self.timings: dict[str, float] = {}

    @contextmanager
    def stage(self, name: str):
        self.k += 1
        note: dict[str, str] = {}
        tic = time.perf_counter()
        yield note
        dt = time.perf_counter() - tic
        self.timings[name] = dt
        if self.verbose:
            text = note.get("text", "")
            print(f"  [{self.k}/{self.n}] {name:<21}{dt:6.1f} s  {text}", flush=True)


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def _params_lines(case) -> list[str]:
    """The parameter set in use and the other ones, one line each."""
    sets = PARAMETER_SETS[case.name]
    lines = [f"  params {case.params.name!r}: {case.params.source}"]
    lines += [f"  (--params {name}: {p.source})" for name, p in sets.items()
              if name != case.params.name]
    return lines


def _ctrb_summary(ltv, times):
    rows = []
    for t in times:
        r = constrained_controllability(ltv, float(t))
        sv = np.asarray(r.singular_values, dtype=float)
        rows.append(dict(t=float(t), rank=int(r.rank), dim=int(r.dim),
                         controllable=bool(r.controllable),
                         sigma_ratio=float(sv.min() / sv.max()) if sv.size else None))
    return rows


def _trial_summaries(resp, names, headline):
    """Per trial: outcome word, headline settling time, metric norms."""
    words = np.atleast_1d(resp.outcome())
    tol = CONVERGED_TOL[headline]
    settle = np.atleast_1d(resp.settling_time(headline, tol))
    out = {}
    for b, name in enumerate(names):
        tr = dict(outcome=str(words[b]), headline=headline, headline_tol=tol,
                  settling_time=float(settle[b]) if np.isfinite(settle[b]) else None)
        if words[b] == "diverged":
            tr["diverged_time"] = float(np.atleast_1d(resp.diverged_time)[b])
            tr["diverged_cause"] = str(np.atleast_1d(resp.diverged_cause)[b])
        for key in resp.metrics:
            v = np.atleast_2d(resp.metric_norm(key))[b]
            tr[f"{key}_initial"] = float(v[0])
            tr[f"{key}_final"] = float(v[-1])
            tr[f"{key}_max"] = float(np.nanmax(v))
        out[name] = tr
    return out


def _check_model(plant, sim_ref, horizon):
    check = verify_linearization(plant, sim_ref, horizon=horizon)
    diff = check.analytic_difference or {}
    text = (f"ε² slope {check.slope:.3f} ({'ok' if check.ok else 'FAILED'})"
            + (f", analytic vs automatic {max(diff.values()):.1e}" if diff else ""))
    return dict(ok=bool(check.ok), slope=float(check.slope),
                analytic_vs_auto=diff), text


def run_demo(system: str, out: str | Path = "results", *, params: str | None = None,
             fast: bool = False, horizon: float | None = None,
             convention: str = "consistent", dt: float | None = None,
             max_error: float = 1e3, figures: bool = True,
             verbose: bool = True) -> dict:
    """Full pipeline on the paper's case: summary dict, ``summary.json``, PNGs.

    Parameters
    ----------
    system : {"pendulum3d", "spherical", "quadload"}
    out : str or Path, optional
        Parent directory; the files go to ``out/system/`` (created).
    params : str, optional
        Parameter set (default: :data:`~ltvgeo.paper.DEFAULT_PARAMS`,
        ``"lab"`` for the quadrotor-load, under which all three Table I
        trials converge).
    fast : bool, optional
        Horizon 3 s (and 5 ms steps for the pendulums), for smoke tests.
    horizon : float, optional
        Reference and LQR horizon (default the case's; overrides ``fast``).
    convention : {"consistent", "paper"}, optional
        Error map of the feedback.
    dt : float, optional
        Simulation step (default the case's: 1 ms for the pendulums, 2 ms
        for the quadrotor-load).
    max_error : float, optional
        A trial whose error state exceeds this norm is stopped: "diverged".
    figures : bool, optional
        Write PNG figures.
    verbose : bool, optional
        Print one line per stage, a progress bar, the table and the files
        written.

    Returns
    -------
    dict
        The summary (also written to ``out/system/summary.json``), with
        ``files``: the paths written.
    """
    convention = choice(convention, "convention", ("consistent", "paper"))
    fast, figures, verbose = (boolean(v, k) for k, v in (
        ("fast", fast), ("figures", figures), ("verbose", verbose)))
    dt = positive(dt, "dt", allow_none=True)
    max_error = positive(max_error, "max_error")
    case = paper_case(system, params=params, horizon=horizon if horizon is not None
                      else (3.0 if fast else None))
    if dt is not None and dt > case.t_span[1] - case.t_span[0]:
        raise ValueError(f"dt = {dt:g} is longer than the horizon "
                         f"{case.t_span[1] - case.t_span[0]:g} s")
    check_out_dir(os.path.join(check_out_dir(out), system))  # before computing
    plant, (t0, t1) = case.plant, case.t_span
    if verbose:
        print(f"ltvgeo demo {system}: horizon {t1 - t0:g} s, error map {convention}")
        print("\n".join(_params_lines(case)), flush=True)
    log = _Stages(verbose, 6 if figures else 5)
    with log.stage("reference") as note:
        residual = float(case.reference.residual(
            plant, np.linspace(t0, t1, 101), relative=True).max())
        # the flat reference costs ~0.1 ms per time; the later stages
        # evaluate its checked table (relative error <= 1e-12)
        sim_ref = case.reference.tabulate()
        note["text"] = f"flat outputs → x_d, u_d; dynamics residual {residual:.1e}"
    with log.stage("linearization check") as note:
        lin, note["text"] = _check_model(plant, sim_ref, min(_CHECK_HORIZON, t1 - t0))
    with log.stage("controllability") as note:
        ctrb, note["text"] = _controllability(case, 3 if fast else 5)
    with log.stage("LQR") as note:
        lqr = finite_horizon_lqr(variation_linearize(plant, sim_ref), case.Q, case.R,
                                 case.Qf, rtol=_LQR_RTOL)
        note["text"] = f"{len(lqr.timepts)} nodes (rtol {_LQR_RTOL:g})"
    step = dt if dt is not None else (
        5e-3 if fast and system != "quadload" else case.dt)
    with log.stage("simulation") as note:
        resp, trials, note["text"] = _simulate(case, lqr, sim_ref, convention, step,
                                               max_error, verbose)
    summary = dict(
        system=system, notes=case.notes, horizon_s=t1 - t0, convention=convention,
        dt=step, params=dict(name=case.params.name, source=case.params.source,
                             values=_jsonable(plant.params)),
        reference_residual_rel=residual, linearization=lin, controllability=ctrb,
        state_constrained_controllable=all(r["controllable"] for r in ctrb),
        lqr=dict(nodes=int(len(lqr.timepts)), method="magnus", rtol=_LQR_RTOL),
        converged_tol={k: CONVERGED_TOL[k] for _i, k, _key in plant.space.metric_keys()
                       if k in CONVERGED_TOL},
        trials=trials, timings_s=log.timings)
    folder = Path(out) / system
    folder.mkdir(parents=True, exist_ok=True)
    files = []
    if figures:
        with log.stage("figures") as note:
            files = _figures(case, resp, trials, convention, folder)
            note["text"] = f"{len(files)} PNG"
    path = folder / "summary.json"
    summary["files"] = [str(path)] + [str(f) for f in files]
    path.write_text(json.dumps(_jsonable(summary), indent=2))
    if verbose:
        print(format_summary(summary))
        print("\n".join(f"wrote {f}" for f in summary["files"]))
    return summary


def _controllability(case, n):
    """Constrained controllability at ``n`` times, on the flat reference
    (the rank test needs its exact Taylor coefficients)."""
    ltv = variation_linearize(case.plant, case.reference)
    rows = _ctrb_summary(ltv, np.linspace(*case.t_span, n))
    ok = all(r["controllable"] for r in rows)
    ranks = ", ".join(str(k) for k in sorted({r["rank"] for r in rows}))
    where = " on N(C)" if case.plant.space.nconstraint else ""
    return rows, (f"rank {ranks} of {rows[0]['dim']}{where} at {n} times: "
                  + ("controllable" if ok else "NOT controllable"))


def _simulate(case, lqr, sim_ref, convention, step, max_error, progress):
    """All trials in one batch; the response, per-trial summaries, a note."""
    names = list(case.initial_states)
    resp = simulate(case.plant, lqr, np.stack(list(case.initial_states.values())),
                    reference=sim_ref, convention=convention, dt=step,
                    max_error=max_error, progress=progress,
                    save_every=max(1, int(round(_SAMPLE / step))))
    trials = _trial_summaries(resp, names, _HEADLINE[case.name])
    words = [t["outcome"] for t in trials.values()]
    counts = ", ".join(f"{words.count(w)} {w}" for w in
                       ("converged", "not converged", "diverged") if w in words)
    return resp, trials, (f"{len(names)} trial(s) in one batch, RKMK4 dt = "
                          f"{step:g} s: {counts}")


def _figures(case, resp, trials, convention, folder: Path) -> list[Path]:
    """The demo's PNGs: errors per trial, error norms, sphere, load paths."""
    import matplotlib.pyplot as plt

    from .. import plotting

    names = list(trials)
    runs = [resp.member(b) for b in range(len(names))]
    labels = [f"{n} ({trials[n]['outcome']})" for n in names]
    where = f"params {case.params.name!r}, {convention} error map"
    made = []
    for run, name, label in zip(runs, names, labels):
        cp = plotting.plot_errors(run, title=f"{case.name} {label}: tracking "
                                  f"errors ({where})")
        made.append((cp.figure, f"errors_{name}.png"))
    cp = plotting.plot_overlay(runs, _NORMS[case.name], labels=labels,
                               title=f"{case.name}: error norms ({where})")
    made.append((cp.figure, "error_norms.png"))
    if case.name in ("spherical", "quadload"):
        cp = plotting.plot_sphere(runs, labels=labels,
                                  title=f"{case.name}: cable direction q ({where})")
        made.append((cp.figure, "sphere.png"))
    if case.name == "quadload":
        cp = plotting.plot_path_3d(runs, labels=labels,
                                   title=f"quadload: load path x_L ({where})")
        made.append((cp.figure, "paths.png"))
    files = []
    for fig, name in made:
        fig.savefig(folder / name, dpi=100)
        plt.close(fig)
        files.append(folder / name)
    return files


def format_summary(summary: dict) -> str:
    """A readable table of a :func:`run_demo` summary.

    Parameters
    ----------
    summary : dict
        As returned by :func:`run_demo` (or read from ``summary.json``).

    Returns
    -------
    str
    """
    lines = [f"{'trial':<10}{'metric':<8}{'initial':>11}{'final':>11}"
             f"{'settles':>10}  outcome"]
    for name, tr in summary["trials"].items():
        key = tr["headline"]
        st = tr["settling_time"]
        st_s = f"{st:8.2f} s" if st is not None else "     never"
        word = tr["outcome"]
        if word == "diverged":
            word += f" at {tr['diverged_time']:.2f} s"
        lines.append(f"{name:<10}{key:<8}{tr[key + '_initial']:11.3e}"
                     f"{tr[key + '_final']:11.3e}{st_s}  {word}")
    tol = ", ".join(f"{k} ≤ {v:g}" for k, v in summary["converged_tol"].items())
    lines.append(f"converged: ran to T with {tol} at T and ‖s(T)‖ ≤ ‖s(0)‖; "
                 "settles: from then on below the threshold")
    return "\n".join(lines)
