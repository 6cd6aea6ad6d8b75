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

__all__ = ["PaperCase", "paper_case", "run_demo", "SYSTEMS", "reproduce",
           "reproduce_fig3", "reproduce_fig4", "reproduce_quadload", "reproduce_fig7",
           "format_reproduction", "attraction_fraction", "geodesic_error",
           "interpolate_state", "GeodesicFeedback", "REPRO_MAPS", "REPRO_TOL"]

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


# ----------------------------------------------------------------------------
# Reproduction of the paper's Section VI (figures 3–7)
# ----------------------------------------------------------------------------
#: Error maps compared by :func:`reproduce`: the package's first-order
#: consistent map, the paper's printed maps (2)/(4), and the geodesic map
#: (the exact inverse of the retraction, see :class:`GeodesicFeedback`).
REPRO_MAPS = ("consistent", "paper", "geodesic")


def _s2_log(q, q_d):
    """Rotation vector ξ ⊥ q_d, |ξ| < π, with exp(ξ̂) q_d = q."""
    from .geometry import cross

    c = np.clip(np.sum(q * q_d, axis=-1), -1.0, 1.0)
    axis = cross(q_d, q)
    s = np.linalg.norm(axis, axis=-1)
    theta = np.arctan2(s, c)
    ok = s > 1e-300
    return axis * np.where(ok, theta / np.where(ok, s, 1.0), 1.0)[..., None]


def geodesic_error(space, x, x_d) -> np.ndarray:
    """Geodesic error coordinates: the exact inverse of ``space.retract``.

    ``ξ = log`` on S² (angle times axis, ``|ξ| = ∠(q, q_d)``), ``η =
    so3_log(R_dᵀR)`` on SO(3), velocity differences ``ω − ω_d``, ``Ω − Ω_d``
    and ``x − x_d`` elsewhere. It agrees with the consistent map
    (``ξ = q_d × q``, ``η = e_R``) to first order but does not saturate:
    ``|q_d × q| = sin ∠`` and ``|e_R| = sin θ`` fall back to 0 at 180°,
    the geodesic coordinates grow to π.

    Parameters
    ----------
    space : ProductSpace
    x : array_like, shape (n,) or (B, n)
    x_d : array_like, shape (n,) or (B, n)

    Returns
    -------
    ndarray, shape (B, nerror)

    Examples
    --------
    >>> from ltvgeo.demos import geodesic_error
    >>> from ltvgeo.systems import SphericalPendulum
    >>> sp = SphericalPendulum().space
    >>> xd = np.r_[0, 0, -1.0, 0, 0, 0]
    >>> s = np.r_[2.5, 0, 0, 0.3, 0, 0]  # 143° off, ω ⊥ q
    >>> bool(np.allclose(geodesic_error(sp, sp.retract(xd, s), xd), s))
    True
    """
    from .geometry import so3_log

    x = np.atleast_2d(np.asarray(x, dtype=float))
    x_d = np.broadcast_to(np.asarray(x_d, dtype=float), x.shape)
    B = len(x)
    s = np.empty((B, space.nerror))
    for i, c in enumerate(space.components):
        o = space.slices(i)
        a, ad = x[:, o["x"]], x_d[:, o["x"]]
        s0 = o["s"].start
        if c.kind == "euclidean":
            s[:, o["s"]] = a - ad
        elif c.kind == "s2":
            s[:, s0:s0 + 3] = _s2_log(a[:, :3], ad[:, :3])
            s[:, s0 + 3:s0 + 6] = a[:, 3:] - ad[:, 3:]
        else:
            R, Rd = a[:, :9].reshape(B, 3, 3), ad[:, :9].reshape(B, 3, 3)
            s[:, s0:s0 + 3] = so3_log(np.swapaxes(Rd, -1, -2) @ R)
            s[:, s0 + 3:s0 + 6] = a[:, 9:] - ad[:, 9:]
    return s


def interpolate_state(space, x_d, x0, alpha) -> np.ndarray:
    """States a fraction ``alpha`` of the way from ``x_d`` to ``x0``.

    ``retract(x_d, α · geodesic_error(x0, x_d))``: along geodesics on S² and
    SO(3), linearly in the velocities; ``α = 0`` gives ``x_d``, ``α = 1``
    gives ``x0`` (up to round-off). Used to measure how much of a trial's
    initial error a controller still recovers from.

    Parameters
    ----------
    space : ProductSpace
    x_d, x0 : array_like, shape (n,)
    alpha : float or array_like, shape (A,)

    Returns
    -------
    ndarray, shape (A, n)
    """
    alpha = np.atleast_1d(np.asarray(alpha, dtype=float))
    if alpha.ndim != 1:
        raise ValueError(
            f"alpha must be a scalar or 1-D array, got shape {alpha.shape}")
    x_d = np.asarray(x_d, dtype=float)
    s = geodesic_error(space, x0, x_d)[0]
    X = space.retract(np.broadcast_to(x_d, (len(alpha), len(x_d))),
                      alpha[:, None] * s[None])
    return space.project(X)


class GeodesicFeedback:
    """The LQR law ``u = u_d - K(t) s`` with the geodesic error map.

    A vectorized callable ``u(t, x)`` for :func:`~ltvgeo.simulate`. The
    feedback coordinates are :func:`geodesic_error`, the exact inverse of
    the retraction the linearization is built on; with the default (sine)
    maps the feedback of a 120° cable error is that of a 60° one.

    Parameters
    ----------
    plant : ManifoldSystem
    lqr : FiniteHorizonLQR
    reference : Reference-like
        What ``x_d``, ``u_d`` are read from (e.g. ``Reference.resample``).
    dt : float, optional
        Step of the simulation it is used in: ``K``, ``x_d``, ``u_d`` are
        tabulated on its stage times (other times are evaluated directly).
    """

    def __init__(self, plant, lqr, reference, *, dt: float | None = None):
        self.plant, self.lqr, self.reference = plant, lqr, reference
        self._t0 = float(reference.t_span[0])
        self._h = None
        if dt is not None:
            t0, t1 = lqr.timepts[0], lqr.timepts[-1]
            n = int(round((t1 - t0) / (0.5 * dt)))
            tau = np.linspace(t0, t1, n + 1)
            self._t0, self._h = float(t0), (t1 - t0) / n
            self._K = np.asarray(lqr.K(tau))
            self._xd = np.asarray(reference.state(tau))
            self._ud = np.asarray(reference.input(tau))

    def _at(self, t):
        if self._h is not None:
            j = (t - self._t0) / self._h
            k = int(round(j))
            if abs(j - k) < 1e-6 and 0 <= k < len(self._K):
                return self._K[k], self._xd[k], self._ud[k]
        return (np.asarray(self.lqr.K(t)), np.asarray(self.reference.state(t)),
                np.asarray(self.reference.input(t)))

    def __call__(self, t, x):
        """Input for state(s) ``x`` (shape (n,) or (B, n)) at time ``t``."""
        K, xd, ud = self._at(float(t))
        s = geodesic_error(self.plant.space, x, xd)
        u = ud - s @ K.T
        return u[0] if np.ndim(x) == 1 else u


#: Thresholds of "converged" per settling metric: Ψ ≤ 1e-3, ‖e_x‖ ≤ 1 cm.
REPRO_TOL = {"psi_R": 1e-3, "psi_q": 1e-3, "e_x": 0.01}


def _fast() -> bool:
    import os

    return os.environ.get("LTVGEO_FAST", "").strip() not in ("", "0", "false", "no")


def _closed_loop(case, lqr, X0, error_map, *, reference, dt, max_error=1e3,
                 save_every=10, plant=None):
    """Batch closed-loop run of ``case`` with one of :data:`REPRO_MAPS`."""
    plant = case.plant if plant is None else plant
    if error_map == "geodesic":
        ctrl = GeodesicFeedback(case.plant, lqr, reference, dt=dt)
        return simulate(plant, ctrl, X0, reference=reference, dt=dt,
                        convention="consistent", max_error=max_error,
                        save_every=save_every, vectorized=True)
    return simulate(plant, lqr, X0, reference=reference, dt=dt,
                    convention=error_map, max_error=max_error, save_every=save_every)


def _rows(resp, names, *, figure, system, error_map, horizon, metric, extra=None):
    """Summary rows (one per batch member) of a batch response."""
    tol = REPRO_TOL[metric]
    v = np.atleast_2d(resp.metric_norm(metric))
    st = np.atleast_1d(resp.settling_time(metric, tol))
    div = np.atleast_1d(resp.diverged)
    div_t = np.atleast_1d(resp.diverged_time)
    rows = []
    for b, name in enumerate(names):
        finals = {k: float(np.atleast_2d(resp.metric_norm(k))[b, -1])
                  for k in resp.metrics}
        final, peak = float(v[b, -1]), float(np.nanmax(v[b]))
        if div[b]:
            status = f"diverged at {div_t[b]:.2f} s"
        elif final <= tol:
            status = "converged"
        elif metric == "e_x" and final > 10.0 * max(1.0, float(v[b, 0])):
            status = "diverged"  # left the reference (falls, tumbles)
        else:
            status = "not converged"
        row = dict(figure=figure, system=system, trial=name, error_map=error_map,
                   horizon=float(horizon), metric=metric, tol=tol,
                   initial=float(v[b, 0]), final=final, max=peak,
                   settling_time=float(st[b]) if np.isfinite(st[b]) else None,
                   status=status, finals=finals)
        row.update(extra or {})
        rows.append(row)
    return rows


def _lqr_for(case):
    ltv = variation_linearize(case.plant, case.reference)
    return finite_horizon_lqr(ltv, case.Q, case.R, case.Qf)


def _savefig(fig, out, name, files):
    import matplotlib.pyplot as plt

    if out is not None:
        path = Path(out) / name
        fig.savefig(path, dpi=80)
        files.append(path.name)
    plt.close(fig)


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from . import plotting

    return plt, plotting


def reproduce_fig3(out=None, *, fast: bool | None = None,
                   horizons: tuple = (10.0, 20.0),
                   maps: tuple = ("consistent", "paper")) -> dict:
    """Fig 3: the 3D pendulum recovering from Ψ_R(0) = 2.

    Runs the paper's case (Section VI-A) for each horizon and error map;
    writes ``fig3_T<h>.png`` (errors and Ψ_R, consistent map) if ``out`` is
    given.

    Parameters
    ----------
    out : str or Path, optional
        Directory for the PNG files (created); none written if omitted.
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
    fast = _fast() if fast is None else fast
    horizons, dt = ((3.0,), 5e-3) if fast else (tuple(horizons), 1e-3)
    rows, files, responses = [], [], {}
    for T in horizons:
        case = paper_case("pendulum3d", horizon=T)
        lqr = _lqr_for(case)
        ref = case.reference.resample(case.plant, dt=0.01)
        X0 = case.initial_states["paper"][None]
        for em in maps:
            resp = _closed_loop(case, lqr, X0, em, reference=ref, dt=dt)
            responses[(T, em)] = resp
            rows += _rows(resp, ["paper"], figure="3", system="pendulum3d",
                          error_map=em, horizon=T, metric="psi_R")
    if out is not None:
        plt, plotting = _plt()
        for T in horizons:
            resp = responses[(T, maps[0])]
            fig = plotting.plot_errors(
                resp, title=f"Fig. 3: 3D pendulum from Ψ_R(0) = 2, T = {T:g} s "
                f"({maps[0]} error map)")
            _savefig(fig, out, f"fig3_T{T:g}.png", files)
    return dict(rows=rows, files=files, responses=responses)


def reproduce_fig4(out=None, *, fast: bool | None = None,
                   maps: tuple = ("consistent", "paper")) -> dict:
    """Fig 4: the spherical pendulum from q₀ = [−√2/2, 0, −√2/2].

    Writes ``fig4_errors.png`` and ``fig4_sphere.png`` (consistent map) if
    ``out`` is given.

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
        ``rows``, ``files``, ``responses`` as in :func:`reproduce_fig3`.
    """
    fast = _fast() if fast is None else fast
    T, dt = (3.0, 5e-3) if fast else (10.0, 1e-3)
    case = paper_case("spherical", horizon=T)
    lqr = _lqr_for(case)
    ref = case.reference.resample(case.plant, dt=0.01)
    X0 = case.initial_states["paper"][None]
    rows, files, responses = [], [], {}
    for em in maps:
        resp = _closed_loop(case, lqr, X0, em, reference=ref, dt=dt)
        responses[(T, em)] = resp
        rows += _rows(resp, ["paper"], figure="4", system="spherical",
                      error_map=em, horizon=T, metric="psi_q")
    if out is not None:
        plt, plotting = _plt()
        resp = responses[(T, maps[0])]
        fig = plotting.plot_errors(
            resp, title=f"Fig. 4: spherical pendulum ({maps[0]} error map)")
        _savefig(fig, out, "fig4_errors.png", files)
        fig = plotting.plot_sphere(resp, title="Fig. 4: cable direction q on S²")
        _savefig(fig, out, "fig4_sphere.png", files)
    return dict(rows=rows, files=files, responses=responses)


def _quad_trials(case, mirrored: bool = True) -> dict:
    trials = dict(case.initial_states)
    if mirrored:
        x = trials["trial3"].copy()
        x[8] = -x[8]  # q₀ z mirrored: the load below the quadrotor
        trials["trial3_mirrored"] = x
    return trials


def attraction_fraction(case, lqr, x0, error_map="consistent", *, reference,
                        alphas=None, dt: float = 2e-3, tol: float = 0.05,
                        plant=None) -> dict:
    """Largest fraction of a trial's initial error that still converges.

    Simulates (in one batch) the initial states ``interpolate_state(x_d(0),
    x0, α)`` for every α of a grid and calls a member converged if it did
    not diverge and ``‖e_x(T)‖ ≤ tol`` (the diverging ones end 10–1000 m
    away, the converging ones within millimetres, so the verdict does not
    depend on ``tol``).

    Parameters
    ----------
    case : PaperCase
        The quadrotor-load case (its plant, unless ``plant`` is given).
    lqr : FiniteHorizonLQR
    x0 : array_like, shape (24,)
    error_map : {"consistent", "paper", "geodesic"}, optional
    reference : Reference-like
    alphas : array_like, optional
        Grid (default 0.05, 0.10, …, 1.0).
    dt : float, optional
    tol : float, optional
    plant : ManifoldSystem, optional

    Returns
    -------
    dict
        ``alpha_star`` (the largest grid α up to which every member
        converged), ``alphas``, ``converged`` (per α), ``final_e_x``,
        ``max_psi_q`` (largest cable-angle error Ψ_q of each run).
    """
    alphas = np.round(np.arange(0.05, 1.0001, 0.05), 4) if alphas is None \
        else np.asarray(alphas, dtype=float)
    xd0 = np.asarray(reference.state(reference.t_span[0]), dtype=float)
    X = interpolate_state(case.plant.space, xd0, np.asarray(x0, float), alphas)
    resp = _closed_loop(case, lqr, X, error_map, reference=reference, dt=dt,
                        save_every=25, plant=plant)
    ex = np.atleast_2d(resp.metric_norm("e_x"))[:, -1]
    ok = ~np.atleast_1d(resp.diverged) & (ex <= tol)
    bad = np.flatnonzero(~ok)
    a_star = float(alphas[bad[0] - 1]) if len(bad) and bad[0] > 0 else (
        0.0 if len(bad) else float(alphas[-1]))
    psi_q = np.atleast_2d(resp.metric_norm("psi_q"))
    return dict(alpha_star=a_star, alphas=alphas.tolist(), converged=ok.tolist(),
                final_e_x=ex.tolist(), max_psi_q=np.nanmax(psi_q, axis=1).tolist())


def _path_panel(ax, responses, labels, title, *, box=3.0):
    """Load paths near the reference; a run that leaves it is drawn up to
    where ‖e_x‖ exceeds ``box`` or 1.5× its initial value (marked ✕)."""
    ref = responses[0].reference.x[0:3]
    ax.plot(*ref, "--", color="k", lw=1.6, label="desired")
    for k, (r, name) in enumerate(zip(responses, labels)):
        x = np.asarray(r.states[0:3], dtype=float)
        ex = np.asarray(r.metric_norm("e_x"), dtype=float)
        last = ex[np.isfinite(ex)][-1]
        leaves = last > max(1.0, ex[0]) or not np.isfinite(ex[-1])
        far = np.flatnonzero(~(ex <= max(box, 1.5 * ex[0]))) if leaves else []
        end = far[0] if len(far) else x.shape[1]
        lab = name + ("" if not len(far) else " (leaves, ✕)")
        ax.plot(*x[:, :end], color=f"C{k}", lw=1.3, label=lab)
        ax.scatter(*x[:, 0], color=f"C{k}", s=45, depthshade=False)
        if len(far):
            ax.scatter(*x[:, end - 1], color=f"C{k}", marker="x", s=60,
                       depthshade=False)
    ax.set_xlabel("x_L[0]")
    ax.set_ylabel("x_L[1]")
    ax.set_zlabel("x_L[2]")
    ax.set_title(title, fontsize="medium")
    ax.legend(loc="upper left", fontsize="x-small")


def reproduce_quadload(out=None, *, fast: bool | None = None,
                       maps: tuple = REPRO_MAPS, attraction: bool = True,
                       alt_params: dict | None = None) -> dict:
    """Figs 5–6: quadrotor with a suspended load, Table I trials 1–3.

    Runs the three trials (and trial 3 with q₀'s z mirrored) with every
    error map, with the default parameters and with ``alt_params``
    (default ``{"mL": 0.5}``, a parameter set under which all three trials
    converge), measures the attraction fraction α* of each trial
    (:func:`attraction_fraction`), and writes ``fig5.png`` (load paths) and
    ``fig6.png`` / ``fig6_alt.png`` (error magnitudes) if ``out`` is given.

    Parameters
    ----------
    out : str or Path, optional
    fast : bool, optional
        Horizon 3 s, coarse step, no attraction scan and no alternative
        parameters. Default: ``LTVGEO_FAST``.
    maps : tuple of str, optional
    attraction : bool, optional
        Measure α* (three batch runs per map).
    alt_params : dict, optional
        Plant parameters of the second set (``{}`` to skip).

    Returns
    -------
    dict
        ``rows``, ``attraction`` (``{trial: {map: result}}``), ``files``,
        ``responses``, ``lqr`` (the nominal controller, reused by
        :func:`reproduce_fig7`).
    """
    fast = _fast() if fast is None else fast
    T, dt = (3.0, 2e-3) if fast else (10.0, 2e-3)
    if alt_params is None:
        alt_params = {} if fast else {"mL": 0.5}
    if fast:
        attraction = False
    case = paper_case("quadload", horizon=T)
    lqr = _lqr_for(case)
    ref = case.reference.resample(case.plant, dt=0.01)
    trials = _quad_trials(case)
    names = list(trials)
    X0 = np.stack(list(trials.values()))
    rows, files, responses, attr = [], [], {}, {}
    sets = [("default", case, lqr, ref)]
    if alt_params:
        alt = paper_case("quadload", horizon=T, plant_params=alt_params)
        sets.append((json.dumps(alt_params), alt, _lqr_for(alt),
                     alt.reference.resample(alt.plant, dt=0.01)))
    for pname, c, ctrl, r in sets:
        for em in maps:
            resp = _closed_loop(c, ctrl, X0, em, reference=r, dt=dt)
            responses[(pname, em)] = resp
            rows += _rows(resp, names, figure="5-6", system="quadload",
                          error_map=em, horizon=T, metric="e_x",
                          extra=dict(params=pname))
    if attraction:
        for name in ("trial1", "trial2", "trial3"):
            attr[name] = {em: attraction_fraction(case, lqr, trials[name], em,
                                                  reference=ref, dt=dt)
                          for em in maps}
    if out is not None:
        plt, plotting = _plt()
        panels = [k for k in sets]
        fig = plt.figure(figsize=(6.0 * len(panels), 5.2))
        for p, (pname, *_rest) in enumerate(panels):
            ax = fig.add_subplot(1, len(panels), p + 1, projection="3d")
            resp = responses[(pname, maps[0])]
            parts = [_member(resp, b) for b in range(3)]
            _path_panel(ax, parts, ["trial 1", "trial 2", "trial 3"],
                        f"{_params_label(pname)}, {maps[0]} error map")
        fig.suptitle("Fig. 5: load paths, Table I trials (bold: initial points)")
        fig.tight_layout()
        _savefig(fig, out, "fig5.png", files)
        for pname, suffix in [(s[0], "" if i == 0 else "_alt")
                              for i, s in enumerate(sets)]:
            resp = responses[(pname, maps[0])]
            fig = plotting.plot_overlay(
                [_member(resp, b) for b in range(len(names))],
                metrics=["e_x", "e_R", "e_q"], labels=names, logy=True,
                title=f"Fig. 6: error magnitudes, {_params_label(pname)}, "
                      f"{maps[0]} error map")
            for ax in fig.axes:  # exact zeros at t = 0 would set the scale
                ax.set_ylim(bottom=1e-6)
            _savefig(fig, out, f"fig6{suffix}.png", files)
    return dict(rows=rows, attraction=attr, files=files, responses=responses,
                lqr=lqr, case=case, reference=ref)


def _params_label(pname: str) -> str:
    if pname == "default":
        return "default parameters (m_L = 0.087 kg)"
    return "parameters " + ", ".join(f"{k} = {v}" for k, v in json.loads(pname).items())


def _member(resp, b):
    """Member ``b`` of a batch response as a single-run TrackingResponse."""
    from .simulate import TrackingResponse

    st = np.asarray(resp.states)[:, b]
    return TrackingResponse(
        resp.time, st, np.asarray(resp.inputs)[:, b], plant=_PlantView(resp),
        reference_states=resp.reference.x, reference_inputs=resp.reference.u,
        s=None if resp.s is None else resp.s[:, b],
        metrics={k: np.asarray(v)[..., b, :] for k, v in resp.metrics.items()},
        diverged=bool(np.atleast_1d(resp.diverged)[b]),
        diverged_time=float(np.atleast_1d(resp.diverged_time)[b]),
        convention=resp.convention, dt=resp.dt, batch=False)


class _PlantView:
    """What TrackingResponse needs of a plant, read back from a response."""

    def __init__(self, resp):
        self.space = resp.space
        self.state_labels = list(resp.state_labels)
        self.input_labels = list(resp.input_labels)
        self.name = resp.sysname
        self.params = dict(resp.params or {})


def reproduce_fig7(out=None, *, fast: bool | None = None,
                   maps: tuple = ("consistent", "paper"),
                   factors: tuple = (1.5, 0.9), nominal: dict | None = None) -> dict:
    """Fig 7: load mass +50 % and −10 %, controller of the nominal model.

    The plant is built with ``m_L = factor × 0.087`` while the reference,
    its feedforward ``u_d`` and the LQR stay those of the nominal model.
    Writes ``fig7.png`` (load paths, one panel per factor) if ``out`` is
    given.

    Parameters
    ----------
    out : str or Path, optional
    fast : bool, optional
    maps : tuple of str, optional
    factors : tuple of float, optional
        Load-mass factors (the paper's +50 % and −10 %).
    nominal : dict, optional
        The result of :func:`reproduce_quadload` (its nominal LQR and
        reference are reused instead of recomputed).

    Returns
    -------
    dict
        ``rows`` (status ``"bounded"`` when ‖e_x(T)‖ ≤ 1 m), ``files``,
        ``responses``.
    """
    fast = _fast() if fast is None else fast
    T, dt = (3.0, 2e-3) if fast else (10.0, 2e-3)
    if nominal is not None and nominal["case"].t_span == (0.0, T):
        case, lqr, ref = nominal["case"], nominal["lqr"], nominal["reference"]
    else:
        case = paper_case("quadload", horizon=T)
        lqr = _lqr_for(case)
        ref = case.reference.resample(case.plant, dt=0.01)
    mL0 = case.plant.params["mL"]
    names = list(case.initial_states)
    X0 = np.stack(list(case.initial_states.values()))
    rows, files, responses = [], [], {}
    for fac in factors:
        plant = paper_case("quadload", horizon=T,
                           plant_params={"mL": fac * mL0}).plant
        for em in maps:
            resp = _closed_loop(case, lqr, X0, em, reference=ref, dt=dt, plant=plant)
            responses[(fac, em)] = resp
            new = _rows(resp, names, figure="7", system="quadload",
                        error_map=em, horizon=T, metric="e_x",
                        extra=dict(params=json.dumps({"mL": round(fac * mL0, 5)})))
            for r in new:
                if r["status"] == "not converged" and r["final"] <= 1.0:
                    r["status"] = "bounded"
            rows += new
    if out is not None:
        plt, _ = _plt()
        fig = plt.figure(figsize=(6.0 * len(factors), 5.2))
        for p, fac in enumerate(factors):
            ax = fig.add_subplot(1, len(factors), p + 1, projection="3d")
            resp = responses[(fac, maps[0])]
            _path_panel(ax, [_member(resp, b) for b in range(len(names))],
                        ["trial 1", "trial 2", "trial 3"],
                        f"({'ab'[p] if p < 2 else p}) m_L {fac - 1:+.0%} "
                        f"(m_L = {fac * mL0:.4g} kg), {maps[0]} error map")
        fig.suptitle("Fig. 7: load mass perturbed, nominal controller")
        fig.tight_layout()
        _savefig(fig, out, "fig7.png", files)
    return dict(rows=rows, files=files, responses=responses)


def reproduce(out: str | Path = "reproduce", *, fast: bool | None = None,
              verbose: bool = True) -> dict:
    """Reproduce the paper's figures 3–7: PNGs, ``reproduce.json``, table.

    Runs :func:`reproduce_fig3`, :func:`reproduce_fig4`,
    :func:`reproduce_quadload` (figs 5–6, attraction fractions) and
    :func:`reproduce_fig7`, writes their figures and a JSON file with one
    row per trial, error map, horizon and parameter set, and prints the
    table (:func:`format_reproduction`). ``python -m ltvgeo reproduce``
    calls it.

    Parameters
    ----------
    out : str or Path, optional
        Output directory (created).
    fast : bool, optional
        Short horizons, coarse steps, no attraction scan (a smoke test,
        about a minute). Default: the environment variable ``LTVGEO_FAST``.
    verbose : bool, optional
        Print the table.

    Returns
    -------
    dict
        ``rows``, ``attraction``, ``files``, ``timings_s``, ``fast``.
    """
    fast = _fast() if fast is None else fast
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows, files, timings = [], [], {}
    tic = time.perf_counter()
    for key, fn in (("fig3", reproduce_fig3), ("fig4", reproduce_fig4)):
        t = time.perf_counter()
        res = fn(out, fast=fast)
        rows += res["rows"]
        files += res["files"]
        timings[key] = time.perf_counter() - t
    t = time.perf_counter()
    quad = reproduce_quadload(out, fast=fast)
    rows += quad["rows"]
    files += quad["files"]
    timings["fig5_6"] = time.perf_counter() - t
    t = time.perf_counter()
    res = reproduce_fig7(out, fast=fast, nominal=quad)
    rows += res["rows"]
    files += res["files"]
    timings["fig7"] = time.perf_counter() - t
    timings["total"] = time.perf_counter() - tic
    summary = dict(fast=bool(fast), rows=rows, attraction=quad["attraction"],
                   files=files, timings_s=timings,
                   tolerances=REPRO_TOL,
                   notes="error maps: consistent (package default), paper "
                         "(printed eqs. (2)/(4)), geodesic (exact inverse of "
                         "the retraction); see docs/reproduction.rst")
    (out / "reproduce.json").write_text(json.dumps(summary, indent=2, default=float))
    if verbose:
        print(format_reproduction(summary))
        print(f"wrote {out / 'reproduce.json'} and {len(files)} figures")
    return summary


def format_reproduction(summary: dict) -> str:
    """The table of final errors and settling times of :func:`reproduce`.

    Parameters
    ----------
    summary : dict
        A dict with ``rows`` (and optionally ``attraction``), as returned
        by :func:`reproduce` or by one of the ``reproduce_fig*`` functions.

    Returns
    -------
    str
    """
    head = (f"{'fig':<4}{'system':<11}{'params':<14}{'trial':<16}{'map':<11}"
            f"{'T':>4}  {'metric':<6}{'initial':>10}{'final':>10}"
            f"{'settles':>9}  status")
    lines = [head, "-" * len(head)]
    for r in summary["rows"]:
        st = r["settling_time"]
        st_s = f"{st:7.2f} s" if st is not None else "    never"
        params = r.get("params", "")
        params = "" if params in ("", "default") else params.replace('"', "")
        lines.append(
            f"{r['figure']:<4}{r['system']:<11}{params:<14}{r['trial']:<16}"
            f"{r['error_map']:<11}{r['horizon']:4g}  {r['metric']:<6}"
            f"{r['initial']:10.3g}{r['final']:10.3g}{st_s}  {r['status']}")
    lines.append("settles: time after which the metric stays below "
                 + ", ".join(f"{k} {v:g}" for k, v in REPRO_TOL.items()))
    attr = summary.get("attraction") or {}
    if attr:
        lines.append("")
        lines.append("attraction fraction α* (largest α on a 0.05 grid such that every "
                     "initial state retract(x_d(0), a·s0), a ≤ α, converges):")
        for trial, d in attr.items():
            lines.append(f"  {trial:<8}" + "  ".join(
                f"{em} {v['alpha_star']:.2f}" for em, v in d.items()))
    return "\n".join(lines)
