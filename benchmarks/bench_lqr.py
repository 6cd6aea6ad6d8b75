"""Benchmark of ltvgeo.finite_horizon_lqr: against plain solve_ivp RK45,
and against an earlier commit of ltvgeo in the same run.

Run on demand:

    python benchmarks/bench_lqr.py [--repeats 3] [--only quad]
    python benchmarks/bench_lqr.py --baseline 5e1ffa3 --no-rk45   # speed guard
    python benchmarks/bench_lqr.py --breakdown --only quad        # where time goes
    python benchmarks/bench_lqr.py --expm --no-rk45 --repeats 5   # Magnus corrections
    python benchmarks/bench_lqr.py --smoke   # code paths in seconds (tests)

For each problem it prints the wall time (best of ``--repeats``), the maximal
relative error max_t ‖S(t) - S_ref(t)‖_F / ‖S_ref(t)‖_F on a common set of
evaluation times (2001 uniform points plus 61 points clustered geometrically
at the end of the horizon, where S leaves Qf on the fast time scale), the
model samples per node, and the time ratio RK45 / ltvgeo. S_ref is ltvgeo's
own Magnus solver on a very fine grid that contains the evaluation times (no
interpolation); it is checked against solve_ivp DOP853 at rtol 1e-13
(printed as "ref check").

``--baseline COMMIT`` extracts that commit (``git archive``) and times the
same calls with both packages in fresh subprocesses, alternating, best of
``--repeats`` each, with a fresh model per process: the ratio
``baseline / this`` (> 1: this is faster).

Problems: the paper's 3D pendulum along R_d(t) = R_z(1.5t) R_x(0.6 sin 2t)
(closed-loop eigenvalues down to -3.1e4 s⁻¹ at t = T), once from the
corrected analytic model written out below (cheap A(t), and a hand-written
lean RK45 right-hand side) and once from ``Pendulum3D`` +
``variation_linearize``; the paper's spherical pendulum and quadrotor-load
problems (Section VI, T = 10 s); a random stiff LTV system.
``--smoke`` runs the two cheap problems (the analytic 3D pendulum and the
random stiff system) on a 1 s horizon, once, through the breakdown, the
Magnus-correction comparison and the RK45 table.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from functools import partial
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

ROOT = Path(__file__).resolve().parents[1]
# the package to time: this checkout, or a baseline (--baseline workers)
sys.path.insert(0, os.environ.get("LTVGEO_BENCH_PKG", str(ROOT)))

from ltvgeo.lqr import finite_horizon_lqr  # noqa: E402
from ltvgeo.ltv import ltvsys  # noqa: E402


def hat(v):
    v = np.asarray(v, dtype=float)
    z = np.zeros(v.shape[:-1])
    return np.stack([np.stack([z, -v[..., 2], v[..., 1]], -1),
                     np.stack([v[..., 2], z, -v[..., 0]], -1),
                     np.stack([-v[..., 1], v[..., 0], z], -1)], -2)


def _rot(axis, a):
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    if axis == "z":
        rows = [[c, -s, z], [s, c, z], [z, z, o]]
    else:
        rows = [[o, z, z], [z, c, -s], [z, s, c]]
    return np.stack([np.stack(r, -1) for r in rows], -2)


# ----------------------------------------------------------------------
# 3D pendulum, paper parameters: the corrected analytic model (errata item 3),
# kept as a cheap-to-evaluate copy; problem_pendulum_plant checks that the
# Pendulum3D linearization agrees with it.
# ----------------------------------------------------------------------
PJ = np.diag([0.1006, 0.1006, 0.0127])
PJi = np.linalg.inv(PJ)
PM, PG = 0.2827, 9.81
PRHO = np.array([0.0, 0.0, 0.5])
E3 = np.array([0.0, 0.0, 1.0])


def pend_Rd(t):
    t = np.asarray(t, dtype=float)
    return _rot("z", 1.5 * t) @ _rot("x", 0.6 * np.sin(2 * t))


def pend_Omd(t):
    # R_dᵀ Ṙ_d = R_xᵀ (1.5 e3)^ R_x + (φ̇ e1)^, φ = 0.6 sin 2t
    t = np.asarray(t, dtype=float)
    RxT = np.swapaxes(_rot("x", 0.6 * np.sin(2 * t)), -1, -2)
    return 1.5 * RxT @ E3 + (1.2 * np.cos(2 * t))[..., None] * np.array([1.0, 0, 0])


def pend_A(t, printed=False):
    t = np.asarray(t, dtype=float)
    W = pend_Omd(t)
    q = np.swapaxes(pend_Rd(t), -1, -2) @ E3
    A = np.zeros(t.shape + (6, 6))
    A[..., :3, :3] = -hat(W)
    A[..., :3, 3:] = np.eye(3)
    grav = -PM * PG * hat(PRHO) @ hat(q)
    A[..., 3:, :3] = grav if printed else PJi @ grav
    A[..., 3:, 3:] = PJi @ (hat(W @ PJ) - hat(W) @ PJ)
    return A


def pend_B(t):
    t = np.asarray(t, dtype=float)
    B = np.zeros(t.shape + (6, 3))
    B[..., 3:, :] = PJi
    return B


def pend_error_rate(t, s, dt=1e-6):
    """ṡ of the nonlinear 3D pendulum at x = retract(x_d(t), s), u = u_d(t),
    with η = log(R_dᵀ R), δΩ = Ω - Ω_d (central difference in time)."""
    Rd, Wd = pend_Rd(t), pend_Omd(t)
    R = Rd @ Rotation.from_rotvec(s[:3]).as_matrix()
    W = Wd + s[3:]
    dWd = (pend_Omd(t + dt) - pend_Omd(t - dt)) / (2 * dt)
    ud = PJ @ dWd + np.cross(Wd, PJ @ Wd) + PM * PG * np.cross(PRHO, Rd.T @ E3)
    dW = PJi @ (-np.cross(W, PJ @ W) - PM * PG * np.cross(PRHO, R.T @ E3) + ud)

    def err(tau):
        Rt = R @ Rotation.from_rotvec(tau * W).as_matrix()
        Wt = W + tau * dW
        eta = Rotation.from_matrix(pend_Rd(t + tau).T @ Rt).as_rotvec()
        return np.concatenate([eta, Wt - pend_Omd(t + tau)])

    return (err(dt) - err(-dt)) / (2 * dt)


def check_pendulum_model():
    """Finite-difference Jacobian of the nonlinear error dynamics vs A(t)."""
    worst, worst_printed = 0.0, 0.0
    eps = 1e-4
    for t in (0.3, 2.1, 5.0, 7.7):
        Afd = np.empty((6, 6))
        for j in range(6):
            e = np.zeros(6)
            e[j] = eps
            Afd[:, j] = (pend_error_rate(t, e) - pend_error_rate(t, -e)) / (2 * eps)
        scale = np.abs(Afd).max()
        worst = max(worst, np.abs(Afd - pend_A(t)).max() / scale)
        worst_printed = max(worst_printed,
                            np.abs(Afd - pend_A(t, printed=True)).max() / scale)
    return worst, worst_printed


def pend_lean_rhs(Q, R):
    """Hand-written scalar Riccati right-hand side of the 3D pendulum (the
    kind of lean baseline a user would write: A(t) assembled in place)."""
    G = np.zeros((6, 6))
    G[3:, 3:] = PJi @ np.linalg.inv(R) @ PJi
    A = np.zeros((6, 6))
    A[:3, 3:] = np.eye(3)
    Jd = np.diag(PJ)
    Jid = 1.0 / Jd
    mgr = PM * PG * PRHO[2]

    def rhs(t, y):
        S = y.reshape(6, 6)
        ph = 0.6 * math.sin(2 * t)
        c, s = math.cos(ph), math.sin(ph)
        w0, w1, w2 = 1.2 * math.cos(2 * t), 1.5 * s, 1.5 * c  # Ω_d
        A[0, 1], A[0, 2], A[1, 0], A[1, 2], A[2, 0], A[2, 1] = (
            w2, -w1, -w2, w0, w1, -w0)                             # -Ω̂_d
        # -m g J⁻¹ ρ̂ q̂, ρ = ρ3 e3, q = R_dᵀ e3 = (0, s, c)
        A[3, 0], A[3, 1], A[3, 2] = mgr * Jid[0] * c, 0.0, 0.0
        A[4, 0], A[4, 1], A[4, 2] = 0.0, mgr * Jid[1] * c, -mgr * Jid[1] * s
        A[5, 0:3] = 0.0
        # J⁻¹ ((J Ω_d)^ - Ω̂_d J)
        jw = Jd * (w0, w1, w2)
        M = np.array([[0.0, -jw[2], jw[1]], [jw[2], 0.0, -jw[0]],
                      [-jw[1], jw[0], 0.0]])
        M -= np.array([[0.0, -w2, w1], [w2, 0.0, -w0], [-w1, w0, 0.0]]) * Jd
        A[3:, 3:] = Jid[:, None] * M
        AtS = A.T @ S
        return -(Q + AtS + AtS.T - S @ G @ S).ravel()

    return rhs


def problem_pendulum(T=10.0):
    sys_ = ltvsys(pend_A, pend_B, t_span=(0.0, T))
    Q = np.diag([2.0, 2, 2, 5, 5, 5])
    R = 0.5 * np.eye(3)
    return ("3D pendulum (paper)", sys_, Q, R, 2.5 * np.eye(6),
            pend_lean_rhs(Q, R))


def problem_random_stiff(seed=1, n=6, m=3, T=5.0):
    rng = np.random.default_rng(seed)
    A0, A1 = rng.normal(size=(2, n, n))
    B0, B1 = rng.normal(size=(2, n, m))

    def A(t):
        t = np.asarray(t)[..., None, None]
        return A0 + A1 * np.sin(1.3 * t)

    def B(t):
        t = np.asarray(t)[..., None, None]
        return 10.0 * (B0 + 0.5 * B1 * np.cos(0.7 * t))

    L = rng.normal(size=(n, n))
    Q = L @ L.T / n + 0.1 * np.eye(n)
    return ("random stiff LTV (n=6, m=3)", ltvsys(A, B, t_span=(0.0, T)), Q,
            1e-2 * np.eye(m), 100.0 * np.eye(n), None)


def _pend_Rd_analytic(t):
    # complex-analytic form of R_z(1.5t) R_x(0.6 sin 2t) for the flat map
    t = np.asarray(t)
    a, ph = 1.5 * t, 0.6 * np.sin(2 * t)
    o, z = np.ones_like(t), 0 * t
    Rz = np.stack([np.stack([np.cos(a), -np.sin(a), z], -1),
                   np.stack([np.sin(a), np.cos(a), z], -1),
                   np.stack([z, z, o], -1)], -2)
    Rx = np.stack([np.stack([o, z, z], -1),
                   np.stack([z, np.cos(ph), -np.sin(ph)], -1),
                   np.stack([z, np.sin(ph), np.cos(ph)], -1)], -2)
    return Rz @ Rx


def problem_pendulum_plant():
    from ltvgeo.linearize import variation_linearize
    from ltvgeo.systems import Pendulum3D

    p = Pendulum3D()
    ltv = variation_linearize(p, p.reference(_pend_Rd_analytic, (0.0, 10.0)),
                              method="analytic")
    tt = np.linspace(0.0, 10.0, 11)
    gap = np.abs(ltv.A(tt) - pend_A(tt)).max()
    print(f"Pendulum3D linearization vs the analytic model above: max |dA| = "
          f"{gap:.1e}")
    Q = np.diag([2.0, 2, 2, 5, 5, 5])
    R = 0.5 * np.eye(3)
    return ("3D pendulum (Pendulum3D)", ltv, Q, R, 2.5 * np.eye(6), None)


def problem_spherical():
    from ltvgeo.linearize import variation_linearize
    from ltvgeo.systems import SphericalPendulum

    sp = SphericalPendulum()
    c = np.cos(np.pi / 6)

    def tension(t):  # paper Section VI-B
        return 5 * np.stack([c * np.cos(1.5 * t), c * np.sin(1.5 * t),
                             0.5 + 0 * t], -1)

    ltv = variation_linearize(sp, sp.reference(tension, (0.0, 10.0)),
                              method="analytic")
    return ("spherical pendulum (paper)", ltv, np.diag([50.0] * 3 + [15.0] * 3),
            0.25 * np.eye(3), np.eye(6), None)


def problem_quadrotor():
    from ltvgeo.linearize import variation_linearize
    from ltvgeo.systems import QuadrotorLoad

    q = QuadrotorLoad()
    ref = q.reference(lambda t: np.stack([np.cos(t), np.sin(t), 0.5 * t], -1),
                      lambda t: 0.5 * t, (0.0, 10.0))
    ltv = variation_linearize(q, ref, method="analytic")
    Q = np.diag([0.5] * 6 + [1.0] * 3 + [0.75] * 9)
    return ("quadrotor-load (paper)", ltv, Q, 0.2 * np.eye(4), 0.01 * np.eye(18),
            None)


PROBLEMS = [problem_pendulum, problem_pendulum_plant, problem_spherical,
            problem_quadrotor, problem_random_stiff]
# The plant problems evaluate A(t), B(t) through the flat-output reference
# (~0.2 ms per time point vectorized, ~2 ms per scalar call): there the
# per-call RK45 baseline is slow and is timed once; the DOP853 check of the
# reference is skipped for them (--dop853-all to force it).
CHEAP = {"3D pendulum (paper)", "random stiff LTV (n=6, m=3)"}


# ----------------------------------------------------------------------
def rk45_full(sys_, Q, R, Qf, rhs=None, rtol=1e-6, method="RK45", atol=1e-6):
    """Plain baseline: solve_ivp RK45 on the full vectorized S (n² states),
    calling sys.A(t), sys.B(t) at every right-hand-side evaluation (or the
    given hand-written ``rhs``)."""
    n = Q.shape[0]
    Ri = np.linalg.inv(R)

    def ltv_rhs(t, y):
        S = y.reshape(n, n)
        A, B = sys_.A(t), sys_.B(t)
        AtS = A.T @ S
        return -(Q + AtS + AtS.T - S @ B @ Ri @ B.T @ S).ravel()

    rhs = rhs or ltv_rhs

    t0, t1 = sys_.t_span
    sol = solve_ivp(rhs, (t1, t0), Qf.ravel(), method=method, rtol=rtol,
                    atol=atol, dense_output=True)
    return lambda t: sol.sol(t).T.reshape(-1, n, n)


def tight_reference(sys_, Q, R, Qf, te):
    from ltvgeo.lqr import riccati

    # rtol 1e-11 on the table's own grid refined by the evaluation times:
    # 100x below the errors measured (the flat-reference models carry noise
    # near 1e-12 that keeps rtol 1e-12 from converging within 1e5 nodes)
    grid = finite_horizon_lqr(sys_, Q, R, Qf, rtol=1e-11, progress=False,
                              max_nodes=400_000).timepts
    fine = np.unique(np.concatenate([grid, te]))
    n, m = Q.shape[0], R.shape[0]
    W = riccati.Weights(Q, np.linalg.inv(R), Qf)
    A3, B3 = riccati.Samples(riccati.Model(sys_, n, m)).gauss(fine)
    S = riccati.backward(*riccati.interval_maps(np.diff(fine), A3, W.G(B3), Q), Qf)
    return S[np.searchsorted(fine, te)]


def dop853(sys_, Q, R, Qf, te):
    n = Q.shape[0]
    Ri = np.linalg.inv(R)

    def rhs(t, y):
        S = y.reshape(n, n)
        A, B = sys_.A(t), sys_.B(t)
        return -(Q + A.T @ S + S @ A - S @ B @ Ri @ B.T @ S).ravel()

    t0, t1 = sys_.t_span
    sol = solve_ivp(rhs, (t1, t0), Qf.ravel(), method="DOP853", rtol=1e-13,
                    atol=1e-14, dense_output=True)
    return sol.sol(te).T.reshape(-1, n, n)


def relerr(S, Sref):
    return np.max(np.linalg.norm(S - Sref, axis=(1, 2))
                  / np.linalg.norm(Sref, axis=(1, 2)))


def best_time(f, repeats):
    best, out = np.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t0)
    return best, out


def eval_grid(sys_):
    t0, t1 = sys_.t_span
    return np.unique(np.concatenate([
        np.linspace(t0, t1, 2001), t1 - (t1 - t0) * np.logspace(-8, -1, 61)]))


def _solve(sys_, Q, R, Qf, **kw):
    import inspect

    if "progress" in inspect.signature(finite_horizon_lqr).parameters:
        kw["progress"] = False
    return finite_horizon_lqr(sys_, Q, R, Qf, **kw)


def worker(problem: str, rtol: float, out: str) -> None:
    """One timed solve on a fresh model (run in a subprocess)."""
    _, sys_, Q, R, Qf, _ = globals()[problem]()
    t0 = time.perf_counter()
    lqr = _solve(sys_, Q, R, Qf, rtol=rtol)
    elapsed = time.perf_counter() - t0
    np.save(out, lqr.S(eval_grid(sys_)))
    print(json.dumps({"time": elapsed, "nodes": len(lqr.timepts),
                      "samples": lqr.info.get("model_samples")}))


def _run_worker(pkg: str, problem: str, rtol: float, out: str) -> dict:
    env = dict(os.environ, LTVGEO_BENCH_PKG=pkg, PYTHONPATH=pkg)
    res = subprocess.run([sys.executable, __file__, "--worker", problem,
                          "--rtol", repr(rtol), "--out", out], env=env,
                         capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def compare_baseline(commit: str, makers, repeats: int, rtols) -> None:
    """Time each problem with this checkout and with ``commit`` in fresh
    subprocesses, alternating, best of ``repeats``."""
    tmp = tempfile.mkdtemp(prefix="bench_lqr_")
    base = os.path.join(tmp, "base")
    os.makedirs(base)
    arch = subprocess.run(["git", "-C", str(ROOT), "archive", commit],
                          capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", base], input=arch, check=True)
    print(f"baseline {commit} extracted to {base}\n")
    hdr = (f"{'problem':30s} {'rtol':>6s} {'base [s]':>9s} {'this [s]':>9s} "
           f"{'base/this':>9s} {'err base':>9s} {'err this':>9s} {'nodes':>6s} "
           f"{'samples/node':>12s}")
    print(hdr)
    print("-" * len(hdr))
    for make in makers:
        name, sys_, Q, R, Qf, _ = make()
        Sref = tight_reference(sys_, Q, R, Qf, eval_grid(sys_))
        for rtol in rtols:
            best = {"base": None, "this": None}
            for _ in range(repeats):
                for key, pkg in (("base", base), ("this", str(ROOT))):
                    out = os.path.join(tmp, f"{key}.npy")
                    r = _run_worker(pkg, make.__name__, rtol, out)
                    r["err"] = relerr(np.load(out), Sref)
                    if best[key] is None or r["time"] < best[key]["time"]:
                        best[key] = r
            b, t = best["base"], best["this"]
            spn = t["samples"] / t["nodes"] if t["samples"] else float("nan")
            print(f"{name:30s} {rtol:6.0e} {b['time']:9.3f} {t['time']:9.3f} "
                  f"{b['time'] / t['time']:9.2f} {b['err']:9.1e} {t['err']:9.1e} "
                  f"{t['nodes']:6d} {spn:12.2f}", flush=True)


def breakdown(makers, rtol: float) -> None:
    """Where the time of one solve goes (cProfile, cumulative times)."""
    import cProfile
    import pstats

    from ltvgeo.lqr import _expm, riccati

    parts = [("model sampling", riccati.sample_model),
             ("Magnus interval maps", riccati.interval_maps),
             ("  of which exponentials", _expm.expm_multi),
             ("map composition (backward)", riccati.backward)]
    for make in makers:
        name, sys_, Q, R, Qf, _ = make()
        prof = cProfile.Profile()
        t0 = time.perf_counter()
        prof.enable()
        lqr = _solve(sys_, Q, R, Qf, rtol=rtol)
        prof.disable()
        total = time.perf_counter() - t0
        stats = pstats.Stats(prof).stats
        cum = {}
        for (fname, line, func), (_, _, _, ct, _) in stats.items():
            for label, fn in parts:
                code = fn.__code__
                if (fname, line, func) == (code.co_filename, code.co_firstlineno,
                                           code.co_name):
                    # recursive functions: the top-level calls only
                    cum[label] = cum.get(label, 0.0) + ct
        print(f"{name} (rtol {rtol:g}, {len(lqr.timepts)} nodes, "
              f"{lqr.info.get('samples_per_node', float('nan')):.2f} samples "
              f"per node): {total:.2f} s under the profiler")
        rest = total - sum(cum.get(lbl, 0.0) for lbl, _ in parts
                           if not lbl.startswith("  "))
        for label, _ in parts:
            v = cum.get(label, 0.0)
            print(f"  {label:28s} {v:7.2f} s  {100 * v / total:5.1f} %")
        print(f"  {'the rest':28s} {rest:7.2f} s  {100 * rest / total:5.1f} %\n")


@contextmanager
def _correction_expm(kind: str):
    """Exponentiate the Magnus correction Ω with ``kind``: "taylor" (the
    solver's expm_near_identity) or "multi" (the general expm_multi)."""
    from ltvgeo.lqr import _expm, riccati

    saved = riccati.expm_near_identity
    if kind == "multi":
        riccati.expm_near_identity = lambda X: _expm.expm_multi(X)[0]
    try:
        yield
    finally:
        riccati.expm_near_identity = saved


def compare_expm(makers, repeats: int) -> None:
    """Side by side, same process, alternating, best of ``repeats`` in CPU
    time: the Magnus correction exp(Ω) by expm_near_identity against
    expm_multi, in the interval maps alone (model sampled once beforehand)
    and in the whole default solve; and how far the gains move."""
    from ltvgeo.lqr import riccati

    def cpu(f):
        t0 = time.process_time()
        out = f()
        return time.process_time() - t0, out

    print(f"{'problem':30s} {'part':24s} {'multi [s]':>9s} {'taylor [s]':>10s} "
          f"{'multi/taylor':>12s}")
    for make in makers:
        name, sys_, Q, R, Qf, _ = make()
        lqr = _solve(sys_, Q, R, Qf)           # warm-up, and the grid
        n, m = Q.shape[0], R.shape[0]
        W = riccati.Weights(Q, np.linalg.inv(R), Qf)
        A3, B3 = riccati.Samples(riccati.Model(sys_, n, m)).gauss(lqr.timepts)
        G3, h = W.G(B3), np.diff(lqr.timepts)
        jobs = {"interval maps": partial(riccati.interval_maps, h, A3, G3, Q),
                "whole solve": partial(_solve, sys_, Q, R, Qf)}
        for part, job in jobs.items():
            best, out = {}, {}
            for _ in range(repeats):
                for kind in ("multi", "taylor"):
                    with _correction_expm(kind):
                        t, out[kind] = cpu(job)
                    best[kind] = min(best.get(kind, np.inf), t)
            print(f"{name:30s} {part:24s} {best['multi']:9.3f} "
                  f"{best['taylor']:10.3f} {best['multi'] / best['taylor']:12.2f}")
        a, b = out["multi"], out["taylor"]
        if len(a.timepts) != len(b.timepts):
            print(f"{name:30s} grids differ: {len(a.timepts)} / "
                  f"{len(b.timepts)} nodes\n")
            continue
        dK = np.linalg.norm(a.K_table - b.K_table, axis=(1, 2)).max() \
            / np.linalg.norm(a.K_table, axis=(1, 2)).max()
        print(f"{name:30s} {len(a.timepts)} / {len(b.timepts)} nodes, "
              f"max ‖ΔK‖/max ‖K‖ = {dK:.1e}\n", flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--matched", action="store_true",
                    help="also time RK45/DOP853 at rtol 1e-10 (slow)")
    ap.add_argument("--only", default="",
                    help="run only problems whose name contains this string")
    ap.add_argument("--dop853-all", action="store_true",
                    help="DOP853 reference check also for the plant problems")
    ap.add_argument("--no-dop853", action="store_true",
                    help="skip the (slow) DOP853 check of the reference")
    ap.add_argument("--no-rk45", action="store_true",
                    help="skip the RK45 comparison")
    ap.add_argument("--baseline", metavar="COMMIT",
                    help="compare with this commit of ltvgeo (subprocesses)")
    ap.add_argument("--rtols", default="1e-9,1e-6",
                    help="rtols of the --baseline comparison")
    ap.add_argument("--breakdown", action="store_true",
                    help="where the time of a default solve goes")
    ap.add_argument("--expm", action="store_true",
                    help="Magnus correction exponential: expm_near_identity "
                         "against expm_multi, side by side")
    ap.add_argument("--smoke", action="store_true",
                    help="the cheap problems on 1 s, one repeat, with --breakdown "
                         "and --expm (tests)")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--rtol", type=float, help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        return worker(args.worker, args.rtol, args.out)
    makers = [m for m in PROBLEMS if args.only in m.__name__]
    if args.smoke:
        makers = [partial(m, T=1.0) for m in (problem_pendulum, problem_random_stiff)
                  if args.only in m.__name__]
        args.repeats, args.breakdown, args.expm, args.baseline = 1, True, True, None
    if args.breakdown:
        breakdown(makers, 1e-9)
    if args.expm:
        compare_expm(makers, args.repeats)
    if args.baseline:
        compare_baseline(args.baseline, makers, args.repeats,
                         [float(r) for r in args.rtols.split(",")])
    if not args.no_rk45:
        compare_rk45(makers, args)


def compare_rk45(makers, args):
    fd, fd_printed = check_pendulum_model()  # cheap
    print(f"3D pendulum A(t) vs finite differences of the nonlinear error "
          f"dynamics: max rel. mismatch {fd:.1e} (printed paper model: "
          f"{fd_printed:.1e})\n")
    hdr = (f"{'problem':30s} {'method [nodes]':32s} {'time [s]':>9s} "
           f"{'max rel err':>12s} {'RK45/this':>9s}")
    print(hdr)
    print("-" * len(hdr))
    for make in makers:
        name, sys_, Q, R, Qf, lean = make()
        te = eval_grid(sys_)
        cheap = name in CHEAP
        Sref = tight_reference(sys_, Q, R, Qf, te)
        if not args.no_dop853 and (cheap or args.dop853_all):
            chk = relerr(dop853(sys_, Q, R, Qf, te), Sref)
            print(f"{name:30s} ref check: DOP853 rtol 1e-13 vs reference "
                  f"{chk:.1e}")
        base = [("scipy RK45 rtol 1e-6, ltv.A(t)", None, 1e-6)]
        if lean is not None:
            base.append(("scipy RK45 rtol 1e-6, lean rhs", lean, 1e-6))
        rows = []
        for label, rhs, rt in base:
            t_rk, solrk = best_time(partial(rk45_full, sys_, Q, R, Qf, rhs, rt),
                                    args.repeats if cheap or rhs else 1)
            rows.append((label, t_rk, relerr(solrk(te), Sref)))
        t_ref = rows[-1][1]  # ratios against the fastest (last) baseline
        e_base = rows[-1][2]
        # explicit solvers at (about) ltvgeo's accuracy, for the record
        if args.matched and lean is not None:
            for label, meth in (("scipy RK45 rtol 1e-10", "RK45"),
                                ("scipy DOP853 rtol 1e-10", "DOP853")):
                t_m, solm = best_time(partial(rk45_full, sys_, Q, R, Qf, lean,
                                              1e-10, meth, 1e-16), 1)
                rows.append((label, t_m, relerr(solm(te), Sref)))
        # equal accuracy: ltvgeo at the rtol that lands at or below the
        # fastest baseline's error (its estimates are ~1x the true error)
        rt_eq = float(np.clip(0.7 * e_base, 1e-10, 1e-3))
        runs = [("ltvgeo magnus (default 1e-9)", {}),
                ("ltvgeo magnus rtol=1e-8", {"rtol": 1e-8}),
                ("ltvgeo magnus rtol=1e-6", {"rtol": 1e-6})]
        if rt_eq < 1e-6 * 0.99 or rt_eq > 1e-6 * 1.01:
            runs.append((f"ltvgeo magnus rtol={rt_eq:.1g} (eq.)",
                         {"rtol": float(f"{rt_eq:.1g}")}))
        for label, kw in runs:
            t_l, lqr = best_time(partial(_solve, sys_, Q, R, Qf, **kw),
                                 args.repeats)
            rows.append((f"{label} [{len(lqr.timepts)}]", t_l,
                         relerr(lqr.S(te), Sref)))
        for label, t, e in rows:
            print(f"{name:30s} {label:32s} {t:9.3f} {e:12.2e} {t_ref / t:9.2f}")
        eq = [(t, e) for label, t, e in rows if label.startswith("ltvgeo")
              and e <= e_base]
        if eq:
            t_eq = min(t for t, _ in eq)
            print(f"{name:30s} => fastest ltvgeo run at equal or better accuracy "
                  f"than the RK45 baseline: {t_ref / t_eq:.1f}x faster")
        print()


if __name__ == "__main__":
    main()
