"""Benchmark: time per control step of ``ltvgeo.variation_mpc``.

Closed loops on the paper's references, 20-step horizon at dt = 0.02 s:

1. ``quadload``: the quadrotor-load (paper VI-C, 10 s) with per-rotor thrust
   limits 0 ≤ f_i ≤ 1.3 × hover, from half of the paper's trial-1 error
   (the limits are active in about a tenth of the samples);
2. ``pendulum3d``: the 3D pendulum (paper VI-A, 20 s) with torque limits
   |M_i| ≤ 2 N m from the paper's initial state (Ψ_R = 2; the limits are
   reached only at the start; with 0.5 N m it never recovers).

Each control step ``u = mpc(t, x)`` is timed from outside (wall time of the
call: error map, reading the step's rows of the precomputed tables, the
solver's value update and numeric refactorization, its iterations, the
clip onto the limits and the record), and split with the controller's own
records into

* ``data``: the error map and the step's QP data (``build_time``);
* ``update``: the solver's ``update()`` (refactorization);
* ``solve``: its iterations.

The discretization of the model along the reference (exact ZOH, bases,
discrete Riccati) and the condensed QP matrices are computed once at
construction (``setup``); a step only reads them. What the discretization
would cost per step if it were done on-line (ZOH of the N intervals of the
horizon and their condensing) is measured separately (``on-line model``).

Alternatives measured in the same run:

* ``piqp``: the same condensed QP solved by PIQP (dense interior point);
* ``sparse+eq``: the sparse formulation (states as variables, equality
  rows for the dynamics and for C s = 0, full coordinates) with OSQP and
  value updates — the largest |C s| of its predictions is reported.

Statistics are medians and 99th percentiles over the steps of a run, the
best of ``--repeat`` runs, as wall time and as the thread's CPU time (the
machine is shared: the wall-time tail includes time taken by other
processes; the CPU time is the step's own work); run
``python benchmarks/bench_mpc.py [--quick] [--repeat N]`` from the
repository root (``--smoke``: 1 s references, one run, the sparse
baseline included; what tests/test_benchmarks.py runs).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import scipy.sparse as sp

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import ltvgeo as lg  # noqa: E402
from ltvgeo.mpc import (  # noqa: E402
    discrete_tvlqr,
    rotor_thrust_limits,
    variation_mpc,
    zoh_discretize,
)
from ltvgeo.mpc.discrete import held_feedforward, reduced_model  # noqa: E402
from ltvgeo.mpc.qp import condense  # noqa: E402
from ltvgeo.paper import paper_case  # noqa: E402

HOVER = (0.5 + 0.087) * 9.81 / 4


def _case(name, T=None):
    if name == "quadload":
        case = paper_case("quadload", params="printed", horizon=T)
        xd0 = case.reference.state(0.0)
        x0 = case.plant.space.interpolate(xd0, case.initial_states["trial1"], 0.5)
        return case, rotor_thrust_limits(1.3 * HOVER), x0
    case = paper_case("pendulum3d", horizon=T)
    return case, (-2.0, 2.0), case.initial_states["fig3"]


class _Timed:
    """Wrap a controller; record the wall and CPU (thread) time of every call."""

    def __init__(self, ctrl):
        self.ctrl, self.times, self.cpu = ctrl, [], []

    def __call__(self, t, x):
        c0 = time.thread_time()
        t0 = time.perf_counter()
        u = self.ctrl(t, x)
        self.times.append(time.perf_counter() - t0)
        self.cpu.append(time.thread_time() - c0)
        return u


def _run(case, ctrl, x0, dt):
    timed = _Timed(ctrl)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        resp = lg.simulate(case.plant, timed, x0, case.reference.t_span,
                           reference=case.reference, sample_time=dt,
                           dt=min(dt, 0.005), max_error=1e3)
    return np.array(timed.times), np.array(timed.cpu), resp


def _stats(x):
    return 1e3 * np.median(x), 1e3 * np.percentile(x, 99)


# ----------------------------------------------------------------------------
# baseline: sparse formulation with equality rows (full coordinates)
# ----------------------------------------------------------------------------
class SparseEqMPC:
    """States as variables; rows: dynamics, C s_{j+1} = 0, input limits.

    Set up once; each step updates P, A values (fixed pattern), l, u and
    warm-starts OSQP (the library's choices for the condensed QP).
    """

    def __init__(self, case, ltv, lim, N, dt, settings):
        import osqp

        self.case, self.N = case, N
        dl = discrete_tvlqr(ltv, case.Q, case.R, case.Qf, dt)
        tp = dl.timepts
        K, n, m = len(tp) - 1, dl.Ad.shape[1], dl.Bd.shape[2]
        self.tp, self.n, self.m, self.K = tp, n, m, K
        ext = K + N + 1
        self.Ad = np.concatenate([dl.Ad, np.repeat(np.eye(n)[None], N, 0)])
        self.Bd = np.concatenate([dl.Bd, np.zeros((N, n, m))])
        C = ltv.constraint(tp)
        self.C = np.concatenate([C, np.repeat(C[-1:], N, 0)])
        self.nc = C.shape[1]
        W = np.concatenate([np.repeat((dt * case.Q)[None], K, 0),
                            np.zeros((ext - K, n, n))])
        self.W, self.S = W, np.concatenate([dl.S, np.repeat(dl.S[-1:], N, 0)])
        ub = held_feedforward(case.reference, tp)
        self.ub = np.concatenate([ub, np.repeat(ub[-1:], N, 0)])
        Gu = self.ub @ lim.G.T
        self.lo, self.hi, self.G = lim.lo - Gu, lim.hi - Gu, lim.G
        self.xd = case.reference.state(tp)
        self.Rh = dt * case.R
        b = m + n
        self.b = b
        nrow = N * (n + self.nc + m)
        rows, cols = [], []

        def block(r0, c0, nr, nc_, count, dr, dc):
            r, c = np.meshgrid(np.arange(nr), np.arange(nc_), indexing="ij")
            j = np.arange(count)[:, None, None]
            rows.append((r0 + j * dr + r).ravel())
            cols.append((c0 + j * dc + c).ravel())

        jj = np.arange(N)[:, None]
        rows.append((jj * n + np.arange(n)).ravel())
        cols.append((jj * b + m + np.arange(n)).ravel())
        block(0, 0, n, m, N, n, b)                       # -B
        block(n, m, n, n, N - 1, n, b)                   # -A
        block(N * n, m, self.nc, n, N, self.nc, b)       # C
        block(N * (n + self.nc), 0, m, m, N, m, b)       # G
        self.A_perm, A0 = self._perm(rows, cols, (nrow, N * b))
        pr, pc = [], []
        iu_m, iu_n = np.triu_indices(m), np.triu_indices(n)
        pr.append((jj * b + iu_m[0]).ravel())
        pc.append((jj * b + iu_m[1]).ravel())
        pr.append((jj * b + m + iu_n[0]).ravel())
        pc.append((jj * b + m + iu_n[1]).ravel())
        self.P_perm, P0 = self._perm(pr, pc, (N * b, N * b))
        self.iu_m, self.iu_n = iu_m, iu_n
        self.l, self.u = np.zeros(nrow), np.zeros(nrow)
        Px, Ax = self._values(0)
        P0.data, A0.data = Px, Ax
        self._bounds(0, np.zeros(n))
        self.prob = osqp.OSQP()
        self.prob.setup(P0, np.zeros(N * b), A0, self.l, self.u, **settings)
        self.max_Cs = 0.0

    @staticmethod
    def _perm(rows, cols, shape):
        r, c = np.concatenate(rows), np.concatenate(cols)
        M = sp.coo_matrix((np.arange(1, len(r) + 1, dtype=float), (r, c)),
                          shape=shape).tocsc()
        M.sort_indices()
        return (M.data - 1).astype(np.intp), M

    def _values(self, k):
        N, n = self.N, self.n
        Ax = np.concatenate([np.ones(N * n), -self.Bd[k:k + N].ravel(),
                             -self.Ad[k + 1:k + N].ravel(),
                             self.C[k + 1:k + N + 1].ravel(),
                             np.tile(self.G.ravel(), N)])[self.A_perm]
        Wn = np.concatenate([self.W[k + 1:k + N], self.S[min(k + N, self.K)][None]])
        Px = np.concatenate([np.tile(self.Rh[self.iu_m], N),
                             Wn[:, self.iu_n[0], self.iu_n[1]].ravel()])[self.P_perm]
        return Px, Ax

    def _bounds(self, k, s0):
        N, n, nc, m = self.N, self.n, self.nc, self.m
        self.l[:n] = self.u[:n] = self.Ad[k] @ s0
        r0 = N * (n + nc)
        self.l[r0:r0 + N * m] = self.lo[k:k + N].ravel()
        self.u[r0:r0 + N * m] = self.hi[k:k + N].ravel()

    def __call__(self, t, x):
        k = int(round((t - self.tp[0]) / (self.tp[1] - self.tp[0])))
        space = self.case.plant.space
        s = space.error(x, self.xd[k])
        Ck = self.C[k]
        s = s - np.linalg.pinv(Ck) @ (Ck @ s)       # onto N(C(t_k))
        self._bounds(k, s)
        Px, Ax = self._values(k)
        self.prob.update(Px=Px, Ax=Ax, l=self.l, u=self.u)
        res = self.prob.solve(raise_error=False)
        X = res.x.reshape(self.N, self.b)
        Sp = X[:, self.m:]
        end = min(self.N, self.K - k)
        if end > 0:
            Cs = np.einsum("nij,nj->ni", self.C[k + 1:k + 1 + end], Sp[:end])
            self.max_Cs = max(self.max_Cs, float(np.abs(Cs).max()))
        u = self.ub[k] + X[0, :self.m]
        return u


# ----------------------------------------------------------------------------
def online_model_cost(mpc, k, repeat=5):
    """Seconds to discretize and condense one step's horizon on-line."""
    N, dt = mpc.horizon, mpc.dt
    ltv = mpc.ltv
    t_end = ltv.t_span[1]
    tp = mpc.timepts[k] + dt * np.arange(N + 1)
    tp = tp[tp <= t_end + 1e-12]
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        Ad, Bd = zoh_discretize(ltv, tp)
        Nb, Ar, Br = reduced_model(ltv, tp, Ad, Bd, "reduced")
        if Nb is None:
            Nb = np.broadcast_to(np.eye(Ad.shape[1]), (len(tp),) + Ad.shape[1:])
        NT = np.swapaxes(Nb, 1, 2)
        nz = Nb.shape[2]
        W = dt * (NT @ mpc.Q @ Nb)
        condense(Ar, Br, np.concatenate([W, W[-1:]]), np.concatenate([W, W[-1:]]),
                 dt * mpc.R, len(Ar), 1) if nz else None
        best = min(best, time.perf_counter() - t0)
    return best


def bench_case(name, repeat, quick, solvers=("osqp", "piqp"), smoke=False):
    import importlib.util

    # PIQP is optional (not a dependency of ltvgeo): measured when installed
    solvers = [s for s in solvers if importlib.util.find_spec(s) is not None]
    T = 1.0 if smoke else 4.0 if quick else None
    case, lim, x0 = _case(name, T)
    ltv = lg.variation_linearize(case.plant, case.reference)
    dt, N = 0.02, 20
    rows = []
    mpc0 = None
    for solver in solvers:
        kw = {} if solver == "osqp" else {"solver": "piqp"}
        best = None
        for _ in range(repeat):
            mpc = variation_mpc(case.plant, case.reference, case.Q, case.R, N, dt,
                                Qf=case.Qf, ltv=ltv, input_bounds=lim, **kw)
            times, cpu, resp = _run(case, mpc, x0, dt)
            h = mpc.history()
            stats = dict(step=_stats(times), cpu=_stats(cpu),
                         data=_stats(h["build_time"]),
                         update=_stats(h["update_time"]),
                         solve=_stats(h["solve_time"]),
                         iters=np.percentile(h["iterations"], [50, 99]),
                         setup=mpc.setup_time,
                         failed=int(np.sum(h["fallback"] != "")))
            if best is None or stats["step"][0] < best["step"][0]:
                best, mpc_best, resp_best = stats, mpc, resp
        if solver == "osqp":
            mpc0 = mpc_best
        key = _final_key(resp_best)
        best["final"] = (key, float(resp_best.metric_norm(key)[-1]))
        rows.append((solver, best))
    if name == "quadload" and (smoke or not quick):
        settings = dict(eps_abs=1e-5, eps_rel=1e-5, check_termination=5,
                        warm_starting=True, polishing=False, verbose=False)
        best = None
        for _ in range(repeat):
            base = SparseEqMPC(case, ltv, lim, N, dt, settings)
            times, cpu, resp = _run(case, base, x0, dt)
            if best is None or np.median(times) < best[0][0] / 1e3:
                best = (_stats(times), _stats(cpu), base.max_Cs)
        rows.append(("sparse+eq", dict(step=best[0], cpu=best[1], max_Cs=best[2])))
    online = online_model_cost(mpc0, 10)
    return case, rows, online


def _final_key(resp):
    return "e_x" if "e_x" in resp.metrics else "psi_R"


def report(name, case, rows, online):
    print(f"\n== {name}: N = 20, dt = 0.02, {case.t_span[1]:g} s reference ==")
    print(f"{'solver':<10} {'wall med':>8} {'p99':>6} {'cpu med':>8} {'p99':>6} | "
          f"{'data':>6} {'update':>7} {'solve':>6} (median ms) | iters med/p99 | "
          f"fallbacks | final")
    for solver, st in rows:
        c = st["cpu"]
        if "data" not in st:
            print(f"{solver:<10} {st['step'][0]:8.3f} {st['step'][1]:6.3f} "
                  f"{c[0]:8.3f} {c[1]:6.3f} | (sparse baseline; max |C s| on "
                  f"predictions {st['max_Cs']:.2e})")
            continue
        it = st["iters"]
        fk, fv = st["final"]
        print(f"{solver:<10} {st['step'][0]:8.3f} {st['step'][1]:6.3f} "
              f"{c[0]:8.3f} {c[1]:6.3f} | "
              f"{st['data'][0]:6.3f} {st['update'][0]:7.3f} {st['solve'][0]:6.3f} | "
              f"{it[0]:5.0f} / {it[1]:5.0f} | {st['failed']:9d} | {fk} = {fv:.2e}")
    s = rows[0][1]["setup"]
    print(f"setup (once): model {s['model']:.3f} s, condense {s['condense']:.3f} s, "
          f"solver {s['solver']:.3f} s; on-line model per step would cost "
          f"{1e3 * online:.2f} ms")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="4 s references")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--smoke", action="store_true",
                    help="1 s references, one run, with the sparse baseline (tests)")
    args = ap.parse_args(argv)
    if args.smoke:
        args.repeat = 1
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    for name in ("quadload", "pendulum3d"):
        case, rows, online = bench_case(name, args.repeat, args.quick,
                                        smoke=args.smoke)
        report(name, case, rows, online)


if __name__ == "__main__":
    main()
