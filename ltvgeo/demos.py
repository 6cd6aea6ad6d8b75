"""The paper's simulation cases (Section VI) and the demo pipeline of the CLI.

:func:`paper_case` returns a plant, its flat-output reference, the LQR
weights and the initial states of the paper's Section VI for one of the
three systems; :func:`run_demo` runs the whole pipeline on it — reference,
linearization check, state-constrained controllability, finite-horizon LQR,
closed-loop simulation of the nonlinear plant — and writes a summary and
figures. ``python -m ltvgeo demo {pendulum3d,spherical,quadload}`` calls it.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .controllability import constrained_controllability
from .linearize import variation_linearize, verify_linearization
from .lqr import finite_horizon_lqr
from .simulate import simulate
from .systems import Pendulum3D, QuadrotorLoad, SphericalPendulum

__all__ = ["PaperCase", "paper_case", "run_demo", "SYSTEMS"]

#: Names accepted by :func:`paper_case` and the command line.
SYSTEMS = ("pendulum3d", "spherical", "quadload")

_S2 = np.sqrt(2.0)
_S3 = np.sqrt(3.0)
_S6 = np.sqrt(6.0)


@dataclass
class PaperCase:
    """One of the paper's simulation set-ups (Section VI).

    Attributes
    ----------
    name : str
    plant : ManifoldSystem
    reference : Reference
    Q, R, Qf : ndarray
        LQR weights (the paper's Q₁, Q₂, P_T).
    initial_states : dict of str to ndarray
        The paper's initial conditions, by trial name.
    notes : str
        Where the set-up comes from and what had to be assumed.
    """

    name: str
    plant: Any
    reference: Any
    Q: np.ndarray
    R: np.ndarray
    Qf: np.ndarray
    initial_states: dict = field(default_factory=dict)
    notes: str = ""

    @property
    def t_span(self) -> tuple[float, float]:
        """Horizon of the reference (and of the LQR)."""
        return self.reference.t_span


def _paper_attitude(t):
    # Section VI-A: R_d(t) = [[c, s, 0], [-s, c, 0], [0, 0, 1]], ω₀ = 1.5
    c, s, z = np.cos(1.5 * t), np.sin(1.5 * t), 0 * t
    return np.array([[c, s, z], [-s, c, z], [z, z, 1 + z]])


def _paper_tension(t):
    # Section VI-B: T_d(t) = 5 [cos(π/6) cos 1.5t, cos(π/6) sin 1.5t, sin(π/6)]
    c = np.cos(np.pi / 6)
    return 5 * np.array([c * np.cos(1.5 * t), c * np.sin(1.5 * t),
                         np.sin(np.pi / 6) + 0 * t])


def _paper_load_path(t):
    # Section VI-C: x_L(t) = [cos t, sin t, 0.5 t]
    return np.array([np.cos(t), np.sin(t), 0.5 * t])


def _paper_yaw(t):
    # Section VI-C: ψ_d(t) = 0.5 t (printed "≡ 0.5t")
    return 0.5 * t


def _quad_state(xL, vL, q, w, R, W):
    return np.r_[xL, vL, q, w, np.asarray(R, float).ravel(), W].astype(float)


def paper_case(system: str, *, horizon: float | None = None,
               plant_params: dict | None = None) -> PaperCase:
    """The paper's Section VI set-up for ``system``.

    Parameters
    ----------
    system : {"pendulum3d", "spherical", "quadload"}
    horizon : float, optional
        Length of the reference and LQR horizon. Defaults: 20 s for the 3D
        pendulum (with the paper's T = 10 s, Ψ_R(T) ≈ 2–3e-3, see the
        reproduction page), 10 s for the others.
    plant_params : dict, optional
        Keyword arguments for the plant constructor (e.g. ``{"mL": 0.13}``);
        the reference and weights stay those of the paper.

    Returns
    -------
    PaperCase

    Examples
    --------
    >>> from ltvgeo.demos import paper_case
    >>> case = paper_case("spherical")
    >>> case.plant.name, case.t_span, sorted(case.initial_states)
    ('spherical_pendulum', (0.0, 10.0), ['paper'])
    """
    if system not in SYSTEMS:
        raise ValueError(f"system must be one of {SYSTEMS}, got {system!r}")
    kw = dict(plant_params or {})
    if system == "pendulum3d":
        T = 20.0 if horizon is None else float(horizon)
        plant = Pendulum3D(**kw)
        ref = plant.reference(_paper_attitude, (0.0, T), name="paper VI-A")
        x0 = np.r_[np.diag([1.0, -1.0, -1.0]).ravel(), -1.5, 0.8, 1.0]
        return PaperCase(
            "pendulum3d", plant, ref, np.diag([2.0, 2, 2, 5, 5, 5]),
            0.5 * np.eye(3), 2.5 * np.eye(6), {"paper": x0},
            "Section VI-A: R_0 = diag(1, -1, -1) (Ψ_R(0) = 2), "
            "Ω_0 = [-1.5, 0.8, 1.0]; u_d ≡ 0 on this reference (errata).",
        )
    if system == "spherical":
        T = 10.0 if horizon is None else float(horizon)
        plant = SphericalPendulum(**kw)
        ref = plant.reference(_paper_tension, (0.0, T), name="paper VI-B")
        x0 = np.r_[-_S2 / 2, 0.0, -_S2 / 2, 0.0, 1.5, 0.0]
        return PaperCase(
            "spherical", plant, ref, np.diag([50.0, 50, 50, 15, 15, 15]),
            0.25 * np.eye(3), np.eye(6), {"paper": x0},
            "Section VI-B with m = l = 1 (not given in the paper); horizon "
            "not given, 10 s assumed.",
        )
    T = 10.0 if horizon is None else float(horizon)
    plant = QuadrotorLoad(**kw)
    ref = plant.reference(_paper_load_path, _paper_yaw, (0.0, T), name="paper VI-C")
    trials = {
        "trial1": _quad_state([0, 5, -1.5], [0, 0, 0], [0, 0, -1], [0, 0, 0],
                              np.diag([1.0, -1, -1]), [0, 0, 0]),
        "trial2": _quad_state([0, 0, 0], [0, -1, -1], [0, _S3 / 2, -0.5],
                              [-0.5, 0, 0], np.eye(3), [1.5, 0, 1]),
        "trial3": _quad_state([-1, 0, 1], [0, 0, 0], [_S2 / 4, _S6 / 4, _S2 / 2],
                              [0, 0, 0], np.eye(3), [0, 0, 0]),
    }
    Q = np.diag(np.r_[0.5 * np.ones(6), np.ones(3), 0.75 * np.ones(9)])
    return PaperCase(
        "quadload", plant, ref, Q, 0.2 * np.eye(4), 0.01 * np.eye(18), trials,
        "Section VI-C, Table I, with m_Q = 0.5, m_L = 0.087, L = 1, "
        "J = diag(2.32e-3, 2.32e-3, 4e-3) (not given in the paper); "
        "horizon not given, 10 s assumed.",
    )


def _ctrb_summary(ltv, times):
    rows = []
    for t in times:
        r = constrained_controllability(ltv, float(t))
        sv = np.asarray(r.singular_values, dtype=float)
        rows.append(dict(t=float(t), rank=int(r.rank), dim=int(r.dim),
                         controllable=bool(r.controllable),
                         sigma_ratio=float(sv.min() / sv.max()) if sv.size else None))
    return rows


def _trial_summary(resp, final_tol):
    t = np.asarray(resp.time)
    out = dict(diverged=bool(np.any(resp.diverged)))
    if out["diverged"]:
        out["diverged_time"] = float(np.min(resp.diverged_time))
        out["diverged_cause"] = str(resp.diverged_cause)
    for key, val in resp.metrics.items():
        v = np.asarray(val, dtype=float)
        series = np.linalg.norm(v, axis=0) if v.ndim == 2 else v
        out[f"{key}_final"] = float(series[-1])
        out[f"{key}_max"] = float(np.nanmax(series))
    key = "e_x" if "e_x" in resp.metrics else ("psi_R" if "psi_R" in resp.metrics
                                               else "psi_q")
    out["settle_metric"] = key
    out["settle_tol"] = final_tol[key]
    st = resp.settling_time(key, final_tol[key])
    out["settling_time"] = float(st) if np.isfinite(st) else None
    out["t_final"] = float(t[-1])
    return out


_FINAL_TOL = {"psi_R": 1e-3, "psi_q": 1e-3, "e_x": 0.01}


def run_demo(system: str, out: str | Path = "results", *, fast: bool = False,
             convention: str = "consistent", dt: float = 1e-3,
             max_error: float = 1e3, figures: bool = True,
             verbose: bool = True) -> dict:
    """Full pipeline on the paper's case: summary dict, ``summary.json``, PNGs.

    Steps: flat-output reference (dynamics residual), automatic
    linearization checked against the analytic model and the nonlinear
    dynamics (ε² slope), state-constrained controllability at a few times,
    finite-horizon LQR, closed-loop simulation of the nonlinear plant from
    the paper's initial states, error metrics, settling times, figures.

    Parameters
    ----------
    system : {"pendulum3d", "spherical", "quadload"}
    out : str or Path, optional
        Output directory (created).
    fast : bool, optional
        Shorter horizon (4 s) and larger step, for smoke tests.
    convention : {"consistent", "paper"}, optional
        Error map of the feedback.
    dt : float, optional
        Simulation step.
    max_error : float, optional
        A trial whose error state exceeds this norm is stopped and reported
        as diverged.
    figures : bool, optional
        Write PNG figures.
    verbose : bool, optional
        Print the summary table.

    Returns
    -------
    dict
        The summary (also written to ``out/summary.json``).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    timings = {}
    tic = time.perf_counter()
    case = paper_case(system, horizon=4.0 if fast else None)
    plant, ref = case.plant, case.reference
    t0, t1 = case.t_span
    grid = np.linspace(t0, t1, 101)
    residual = float(ref.residual(plant, grid, relative=True).max())
    timings["reference_s"] = time.perf_counter() - tic

    tic = time.perf_counter()
    ltv = variation_linearize(plant, ref, method="auto")
    check = verify_linearization(plant, ref, horizon=0.5 if fast else 1.0)
    timings["linearization_check_s"] = time.perf_counter() - tic

    tic = time.perf_counter()
    ctrb = _ctrb_summary(ltv, np.linspace(t0, t1, 3 if fast else 5))
    timings["controllability_s"] = time.perf_counter() - tic

    tic = time.perf_counter()
    # rtol 1e-6 on S: gains accurate far beyond what the feedback needs,
    # ~5x cheaper than the default 1e-9 (benchmarks/bench_lqr.py)
    lqr = finite_horizon_lqr(ltv, case.Q, case.R, case.Qf, rtol=1e-6)
    timings["lqr_s"] = time.perf_counter() - tic

    # the exact flat reference costs ~0.1 ms per time point; the simulation
    # evaluates it at every stage time, so use an on-manifold spline copy
    # (error ≤ 1e-12, see Reference.resample)
    sim_ref = ref.resample(plant, dt=0.01)
    trials = {}
    responses = {}
    tic = time.perf_counter()
    for name, x0 in case.initial_states.items():
        resp = simulate(plant, lqr, x0, reference=sim_ref, convention=convention,
                        dt=4 * dt if fast else dt, max_error=max_error)
        responses[name] = resp
        trials[name] = _trial_summary(resp, _FINAL_TOL)
    timings["simulation_s"] = time.perf_counter() - tic

    summary = dict(
        system=system, notes=case.notes, horizon_s=t1 - t0, convention=convention,
        reference_residual_rel=residual,
        linearization=dict(ok=check.ok, slope=check.slope,
                           analytic_vs_auto=check.analytic_difference),
        controllability=ctrb,
        state_constrained_controllable=all(r["controllable"] for r in ctrb),
        lqr=dict(nodes=int(len(lqr.timepts)), method="magnus", rtol=1e-6),
        trials=trials, timings_s=timings,
    )
    if figures:
        summary["figures"] = _figures(case, responses, out)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    if verbose:
        print(format_summary(summary))
        print(f"wrote {out / 'summary.json'}")
    return summary


def _figures(case, responses, out: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from . import plotting

    files = []
    for name, resp in responses.items():
        fig = plotting.plot_errors(resp)
        fig.suptitle(f"{case.name} {name}: tracking errors")
        path = out / f"{case.name}_{name}_errors.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        files.append(path.name)
    if case.name in ("spherical", "quadload"):
        name, resp = next(iter(responses.items()))
        fig = plotting.plot_sphere(resp)
        path = out / f"{case.name}_{name}_sphere.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        files.append(path.name)
    if case.name == "quadload":
        # trials that left the reference's neighbourhood would dwarf the path
        near = [r for r in responses.values()
                if not np.any(r.diverged)
                and np.linalg.norm(np.asarray(r.metrics["e_x"])[:, -1]) < 1.0]
        fig = plotting.plot_path_3d(near or list(responses.values()))
        path = out / "quadload_paths.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        files.append(path.name)
    return files


def format_summary(summary: dict) -> str:
    """A readable table of a :func:`run_demo` summary."""
    lines = [f"ltvgeo demo: {summary['system']} (horizon {summary['horizon_s']:g} s, "
             f"error map {summary['convention']})",
             "  reference residual (relative)   "
             f"{summary['reference_residual_rel']:.2e}"]
    lin = summary["linearization"]
    diff = lin["analytic_vs_auto"]
    diff_s = f", analytic vs auto {max(diff.values()):.1e}" if diff else ""
    lines.append(f"  linearization ε² slope          {lin['slope']:.3f} "
                 f"({'ok' if lin['ok'] else 'FAILED'}{diff_s})")
    c = summary["controllability"]
    ranks = ", ".join(f"{r['rank']}/{r['dim']}" for r in c)
    smin = min(r["sigma_ratio"] for r in c if r["sigma_ratio"] is not None)
    lines.append(f"  constrained controllability     rank {ranks} "
                 f"(σ_min/σ_max ≥ {smin:.1e}): "
                 f"{'yes' if summary['state_constrained_controllable'] else 'NO'}")
    lines.append(f"  LQR table                       {summary['lqr']['nodes']} nodes")
    lines.append(f"  {'trial':<10}{'metric':<8}{'final':>11}{'max':>11}"
                 f"{'settles':>10}  status")
    for name, tr in summary["trials"].items():
        key = tr["settle_metric"]
        st = tr["settling_time"]
        st_s = f"{st:8.2f} s" if st is not None else "     never"
        if tr["diverged"]:
            status = f"diverged at {tr['diverged_time']:.2f} s"
        elif tr[key + "_final"] <= tr["settle_tol"]:
            status = f"converged (< {tr['settle_tol']:g})"
        else:
            status = "not converged"
        lines.append(f"  {name:<10}{key:<8}{tr[key + '_final']:11.3e}"
                     f"{tr[key + '_max']:11.3e}{st_s}  {status}")
    t = summary["timings_s"]
    lines.append("  timings " + ", ".join(f"{k[:-2]} {v:.2f} s" for k, v in t.items()))
    return "\n".join(lines)
