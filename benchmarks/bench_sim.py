"""Benchmark: ``ltvgeo.simulate`` vs ``control.input_output_response``.

The same closed loop (plant, controller u = u_d(t) - K(t) e(x, x_d(t)),
reference) is integrated both ways; both are sampled every 0.1 s and
compared against a tight solution (``solve_ivp`` DOP853, rtol 1e-12, in
the embedding). Accuracy is the largest state error over the samples.

The tight solution is independent of both timed sides: its integrator is
neither, and for the flat references it evaluates ``x_d``, ``u_d`` from
``reference.tabulate(rtol=1e-12)``, built once outside every timed region
(a flat evaluation costs ~1 ms; DOP853 at rtol 1e-12 needs ~10⁴ of them).
The table is certified: :meth:`ltvgeo.Reference.tabulate` refines until
its error, checked against the exact flat values at three points per
interval, is below rtol/4 relative to each entry's size, and this script
checks it again against the flat reference at four other points per
interval and prints the largest errors (~1e-15). The tight solution is
computed at rtol 1e-12 and 1e-13 and their difference printed: the
estimate of its error (measured once at T = 1 s: 7e-11 between the two
rtols, while the 1e-12 solutions on the table and on the flat reference
differ by 4e-12, so the table's error does not show; the table made it
11x cheaper). The rtol-1e-13 solution is the reference of the errors.
(The table is built the way ``finite_horizon_lqr`` tabulates the
reference its controller tracks; python-control evaluates the flat
reference itself.)

Equal accuracy: python-control's tolerance is the *loosest* rung of the
ladder rtol = 1e-3, 1e-4, ..., 1e-12 (atol = rtol/100) whose error is at
most ``simulate``'s. Two cases have no equal-accuracy comparison and are
reported as such, with the ratio marked as a bound:

* even python-control's loosest rung is more accurate than ``simulate``
  (``simulate`` is inaccurate at that setting): the ratio would flatter
  ``simulate``; it is printed as an upper bound ``<=``;
* even the tightest rung is less accurate than ``simulate``: python-control
  would need more work still; the ratio is a lower bound ``>=``.

Wall times are the best of ``--repeat`` runs (each side; the reference's
one-entry sample cache is flushed before every timed run), and all ratios
are printed in the same run.

Cases
-----
1. ``pendulum3d/flat`` (vectorized attitude R_z(1.5 t)) and
   ``pendulum3d/scalar`` (the same attitude written for one time at a time,
   as in ``bench_lqr_users.attitude_scalar``; its LQR is designed on it):
   the 3D pendulum with its flat-output
   :class:`ltvgeo.Reference` (derivatives by the package, ~1 ms per call)
   and gains from ``finite_horizon_lqr`` (closed-loop eigenvalue -249 1/s
   over the whole horizon and down to ~-6e4 1/s in the last milliseconds,
   where the gains grow towards Qf). ``"rkmk4"`` evaluates the reference
   once at all stage times; ``"rkmk853"`` (adaptive) with
   ``reference_dt=0.05`` evaluates a spline copy built inside the timed
   call; python-control evaluates the flat reference at every call.
2. ``pendulum3d/analytic``: the same loop with a closed-form reference and
   a spline-tabulated PD gain (cheap to evaluate; the integrators' own
   overhead dominates).
3. ``batch``: B initial conditions of case 2, one vectorized ``simulate``
   call against B ``input_output_response`` calls at the rtol found for the
   single run at the same setting.

Run ``python benchmarks/bench_sim.py [--quick] [--repeat N]`` from the
repository root. ``--smoke`` (tests/test_benchmarks.py) runs every code
path in about half a minute: T = 0.5 s, loose settings, only the loosest
rung of the ladder, tight solutions at rtol 1e-10 and 1e-11. (The gains of
the LQR loop rise towards Qf in the last milliseconds; the fixed-step rows
stay stable there by ``simulate``'s sub-steps, which do not resolve that
boundary layer: their error is the step's own, ~3e-3 at dt = 0.01.)

``--baseline DIR`` instead times every ``simulate`` case against another
checkout of ltvgeo (e.g. ``git worktree add /tmp/pre <commit>``) in the same
process, interleaved (each repetition runs each case with both packages,
alternating which goes first), and prints the ratio of the best CPU times
(``time.process_time``: on a shared machine the other processes' load
cancels) with the largest state difference between the two.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import control
import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ltvgeo import Pendulum3D, Reference, so3_exp  # noqa: E402
from ltvgeo.simulate import simulate  # noqa: E402

W_D = np.array([0.0, 0.0, 1.5])  # spin of the inverted reference (paper VI-A)
LADDER = [10.0 ** -k for k in range(3, 13)]  # python-control rtol, loose first


def R_d(t):
    c, s, z = np.cos(1.5 * t), np.sin(1.5 * t), 0 * t
    return np.array([[c, -s, z], [s, c, z], [z, z, 1 + z]])


def R_d_scalar(t):
    """R_d for one time at a time, as users write it (``np.array`` of scalar
    expressions and literals: an array ``t`` fails, the package evaluates the
    callable time by time)."""
    c, s = np.cos(1.5 * t), np.sin(1.5 * t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def analytic_reference(plant, T):
    """Same reference as the flat one, in closed form (u_d ≡ 0: errata 9)."""
    def state(t):
        t = np.asarray(t, float)
        R = so3_exp(t[..., None] * W_D)
        return np.concatenate([R.reshape(t.shape + (9,)),
                               np.broadcast_to(W_D, t.shape + (3,))], axis=-1)

    return Reference(state, lambda t: np.zeros(np.shape(t) + (3,)), (0.0, T))


class GainTable:
    """K(t) tabulated on a grid and splined (what an LQR gain table costs).

    A PD gain scaled by the inertia, K = J [25 I, 10 I] (1 + 0.2 sin t):
    the same closed-loop bandwidth about every axis, so the loop is not
    stiff (an unscaled gain on the thin pendulum's J₃ = 0.0127 would be).
    """

    def __init__(self, reference, T, J=None):  # noqa: D107
        J = Pendulum3D().params["J"] if J is None else J
        tp = np.linspace(0.0, T, 201)
        K0 = np.hstack([25.0 * J, 10.0 * J])  # u = u_d - K s
        K = K0 * (1 + 0.2 * np.sin(tp))[:, None, None]
        self._sp = CubicSpline(tp, K, axis=0)
        self.reference = reference
        self.timepts = tp

    def K(self, t):
        return self._sp(np.asarray(t, float))


def make_gains(plant, reference, T):
    try:
        from ltvgeo import finite_horizon_lqr, variation_linearize
    except ImportError:
        return GainTable(reference, T), "spline-tabulated PD gain"
    ltv = variation_linearize(plant, reference)
    lqr = finite_horizon_lqr(ltv, np.eye(6), 0.1 * np.eye(3), np.eye(6))
    return lqr, "finite_horizon_lqr(Q = I, R = 0.1 I, Qf = I)"


def closed_loop(plant, gains, reference):
    """The python-control closed loop (same law as FiniteHorizonLQR.controller)."""
    space = plant.space

    def out(t, x, u, params):
        # check=False: python-control evaluates at zero states, and its
        # integrators' trial stages leave the manifold (docs: errors page)
        s = space.error(np.asarray(u, float), reference.state(t), check=False)
        return reference.input(t) - gains.K(t) @ s

    ctrl = control.nlsys(None, out, inputs=plant.state_labels,
                         outputs=plant.input_labels, name="ctrl")
    return control.interconnect([plant, ctrl], inputs=[],
                                outputs=plant.state_labels, name="cl")


def tight_solution(plant, gains, reference, x0, T, tsample, rtol=1e-12):
    """DOP853 in the embedding at ``rtol`` (atol = rtol/10) on ``reference``
    (the flat cases pass its certified table: see the module docstring)."""
    space = plant.space

    def rhs(t, x):
        s = space.error(x, reference.state(t), check=False)  # (trial stages)
        u = reference.input(t) - gains.K(t) @ s
        return plant.vector_field(t, x, u)

    sol = solve_ivp(rhs, (0.0, T), x0, method="DOP853", rtol=rtol, atol=rtol / 10,
                    t_eval=tsample)
    if sol.status != 0:
        raise RuntimeError(f"tight solution failed: {sol.message}")
    return sol.y


def checked_table(reference, T, rtol=1e-12):
    """``reference.tabulate(rtol)`` and its largest errors against the exact
    (flat) values at 4 points per table interval: of ``x_d`` relative to its
    largest entry, of ``u_d`` absolute (here u_d ≡ 0, errata 9: the flat
    values are round-off of size 1e-18, so no relative error means much)."""
    t0 = time.perf_counter()
    tab = reference.tabulate(rtol=rtol)
    build = time.perf_counter() - t0
    br = tab.table.breaks
    t = np.unique(np.concatenate([br[:-1, None] + np.diff(br)[:, None]
                                  * np.array([0.13, 0.37, 0.61, 0.89])]).ravel())
    xe, ue = reference.sample(t)
    xt, ut = tab.sample(t)
    return tab, dict(build=build, nodes=br.size, checked=t.size,
                     x_rel=float(np.abs(xt - xe).max() / np.abs(xe).max()),
                     u_abs=float(np.abs(ut - ue).max()))


def best_time(fn, repeat, flush):
    """Best wall time of ``repeat`` calls (``flush()`` untimed before each)."""
    best, out = np.inf, None
    for _ in range(repeat):
        flush()
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def initial_states(plant, reference, B, seed=0):
    rng = np.random.default_rng(seed)
    s = np.zeros((B, 6))
    s[:, :3] = rng.normal(size=(B, 3)) * 0.3
    s[:, 3:] = rng.normal(size=(B, 3)) * 0.3
    return plant.space.retract(reference.state(0.0), s)


def _label(kw):
    if kw.get("method", "rkmk4") in ("rkmk4", "rk4"):
        return f"{kw.get('method', 'rkmk4')} dt={kw['dt']:g}"
    extra = f" ref_dt={kw['reference_dt']:g}" if kw.get("reference_dt") else ""
    return f"{kw['method']} rtol={kw['rtol']:g}{extra}"


def sim_kwargs(kw, tsample):
    kw = dict(kw)
    if kw.get("method", "rkmk4") not in ("rkmk4", "rk4"):
        kw.setdefault("atol", kw["rtol"] * 1e-2)
        kw["t_eval"] = tsample
    return kw


def compare(name, plant, make, x0, T, kw, x_true, tsample, repeat, flush, rows,
            ladder=LADDER):
    """One row: ``simulate`` with settings ``kw`` against the ladder."""
    label = _label(kw)

    def run_sim():
        gains, reference = make()
        return simulate(plant, gains, x0, (0.0, T), reference=reference,
                        **sim_kwargs(kw, tsample))

    t_sim, r = best_time(run_sim, repeat, flush)
    if r.diverged:
        print(f"{name:<20} {label:<28} numerically unstable at this setting "
              f"({r.diverged_cause}); skipped", flush=True)
        return None
    if kw.get("method", "rkmk4") in ("rkmk4", "rk4"):
        r_s = r.states[:, np.searchsorted(r.time, tsample - 1e-9)]
    else:
        r_s = r.states
    e_sim = np.abs(r_s - x_true).max()

    def run_ct(rtol):
        gains, reference = make()
        cl = closed_loop(plant, gains, reference)
        return control.input_output_response(
            cl, tsample, X0=x0, solve_ivp_method="RK45",
            solve_ivp_kwargs=dict(rtol=rtol, atol=rtol * 1e-2))

    chosen = None
    for i, rtol in enumerate(ladder):  # loosest rung at least as accurate
        t_c, rc = best_time(lambda rtol=rtol: run_ct(rtol), 1, flush)
        e_c = np.abs(rc.states - x_true).max()
        if e_c <= e_sim:
            chosen = (rtol, t_c, e_c, "<=" if i == 0 else "=")
            break
    if chosen is None:  # even the tightest rung is less accurate
        chosen = (rtol, t_c, e_c, ">=")
    rtol, t_c, e_c, rel = chosen
    if repeat > 1:
        t_c = min(t_c, best_time(lambda: run_ct(rtol), repeat - 1, flush)[0])
    ratio = t_c / t_sim
    note = {"=": "", "<=": "  (no equal-accuracy point: python-control's "
            "loosest rtol is already more accurate; upper bound)",
            ">=": "  (no equal-accuracy point: python-control's tightest rtol "
            "is less accurate; lower bound)"}[rel]
    shown = "" if rel == "=" else rel
    print(f"{name:<20} {label:<28} {t_sim:7.3f} s err {e_sim:7.1e} "
          f"nfev {r.stats.get('nfev', 4 * r.nsteps):5d} | RK45 rtol={rtol:<6g} "
          f"{t_c:7.3f} s err {e_c:7.1e} | ratio {shown}{ratio:.1f}x{note}",
          flush=True)
    rows.append((name, label, t_sim, e_sim, rtol, t_c, e_c, rel, ratio))
    return rtol


def compare_batch(plant, make, X0, T, kw, rtol, repeat, rows):
    gains, reference = make()
    t_sim, rb = best_time(lambda: simulate(plant, gains, X0, (0.0, T),
                                           reference=reference, **kw),
                          repeat, lambda: None)
    cl = closed_loop(plant, gains, reference)

    def loop():
        return [control.input_output_response(
            cl, [0.0, T], X0=x0, solve_ivp_method="RK45",
            solve_ivp_kwargs=dict(rtol=rtol, atol=rtol * 1e-2)).states[:, -1]
            for x0 in X0]

    t_ct, xs = best_time(loop, 1, lambda: None)
    diff = np.abs(np.array(xs).T - rb.states[:, :, -1]).max()
    name = f"batch B={len(X0)}"
    label = _label(kw)
    print(f"{name:<20} {label:<28} {t_sim:7.3f} s                          | "
          f"{len(X0)} x RK45 rtol={rtol:g} {t_ct:7.3f} s (max diff {diff:.1e}) | "
          f"ratio {t_ct / t_sim:.1f}x", flush=True)
    rows.append((name, label, t_sim, np.nan, rtol, t_ct, diff, "=", t_ct / t_sim))


def _load_baseline(path):
    """The ltvgeo package of another checkout, imported as ``ltvgeo_baseline``."""
    import importlib
    import shutil
    import tempfile

    src = Path(path).resolve() / "ltvgeo"
    if not src.is_dir():
        raise SystemExit(f"--baseline: no ltvgeo package in {path}")
    tmp = Path(tempfile.mkdtemp(prefix="ltvgeo_baseline_"))
    shutil.copytree(src, tmp / "ltvgeo_baseline")  # relative imports inside
    sys.path.insert(0, str(tmp))
    return importlib.import_module("ltvgeo_baseline")


def _cases(lg, T, B):
    """(name, run, flush) of the timed simulate cases, built with package lg."""
    plant = lg.Pendulum3D()

    def state(t):
        t = np.asarray(t, float)
        R = lg.so3_exp(t[..., None] * W_D)
        return np.concatenate([R.reshape(t.shape + (9,)),
                               np.broadcast_to(W_D, t.shape + (3,))], axis=-1)

    aref = lg.Reference(state, lambda t: np.zeros(np.shape(t) + (3,)), (0.0, T))
    x0 = initial_states(plant, aref, 1)[0]
    X0 = initial_states(plant, aref, B, seed=1)
    fref = plant.reference(R_d, (0.0, T))
    ltv = lg.variation_linearize(plant, fref)
    flqr = lg.finite_horizon_lqr(ltv, np.eye(6), 0.1 * np.eye(3), np.eye(6))
    tsample = np.linspace(0.0, T, int(round(T / 0.1)) + 1)
    J = plant.params["J"]
    out = []
    for kw in (dict(dt=0.02), dict(dt=0.01), dict(dt=0.005),
               dict(method="rkmk853", rtol=1e-6),
               dict(method="rkmk853", rtol=1e-6, reference_dt=0.05),
               dict(method="rkmk853", rtol=1e-8, reference_dt=0.05)):
        out.append((f"pendulum3d/flat {_label(kw)}",
                    lambda kw=kw: lg.simulate(plant, flqr, x0, (0.0, T), reference=fref,
                                              **sim_kwargs(kw, tsample)),
                    lambda: fref.state(0.123456)))
    def analytic(x, kw):
        return lg.simulate(plant, GainTable(aref, T, J), x, (0.0, T), reference=aref,
                           **kw)

    for kw in (dict(dt=0.02), dict(dt=0.01), dict(dt=0.005),
               dict(method="rkmk45", rtol=1e-7), dict(method="rkmk853", rtol=1e-5),
               dict(method="rkmk853", rtol=1e-7), dict(method="rkmk853", rtol=1e-9)):
        out.append((f"pendulum3d/analytic {_label(kw)}",
                    lambda kw=kw: analytic(x0, sim_kwargs(kw, tsample)), lambda: None))
    for kw in (dict(dt=0.01), dict(method="rkmk853", rtol=1e-7)):
        out.append((f"batch B={B} {_label(kw)}", lambda kw=kw: analytic(X0, kw),
                    lambda: None))
    return out


def compare_baseline(path, T, B, repeat):
    import ltvgeo

    base = _load_baseline(path)
    sides = {"baseline": _cases(base, T, B), "this": _cases(ltvgeo, T, B)}
    names = [c[0] for c in sides["this"]]
    best = {(n, k): np.inf for n in names for k in sides}
    results = {}
    for k, cases in sides.items():  # warm-up; the results compared
        for name, run, _ in cases:
            results[(name, k)] = run()
    for r in range(repeat):
        for i, name in enumerate(names):
            for k in (("baseline", "this") if r % 2 == 0 else ("this", "baseline")):
                _, run, flush = sides[k][i]
                flush()
                t0 = time.process_time()
                run()
                best[(name, k)] = min(best[(name, k)], time.process_time() - t0)
    print(f"baseline {path} against this checkout; best of {repeat}, CPU time")
    print(f"{'case':<50} {'baseline':>9} {'this':>9} {'ratio':>6}  max|Δx|")
    for name in names:
        a, b = best[(name, "baseline")], best[(name, "this")]
        ra, rb = results[(name, "baseline")], results[(name, "this")]
        same = np.shape(ra.states) == np.shape(rb.states)
        dx = np.abs(np.asarray(ra.states) - np.asarray(rb.states)).max() if same \
            else np.nan
        note = "  (both diverge: numerically unstable setting)" if np.any(rb.diverged) \
            else ""
        print(f"{name:<50} {a:9.4f} {b:9.4f} {b / a:6.2f}  {dx:.1e}{note}")


def settings(args):
    """Horizon, batch size, repeats, tight rtol, ladder and the rows to run."""
    flat = [dict(dt=0.02), dict(dt=0.01), dict(dt=0.005),
            dict(method="rkmk853", rtol=1e-6),
            dict(method="rkmk853", rtol=1e-6, reference_dt=0.05),
            dict(method="rkmk853", rtol=1e-8, reference_dt=0.05)]
    analytic = [dict(dt=0.02), dict(dt=0.01), dict(dt=0.005),
                dict(method="rkmk45", rtol=1e-7),
                dict(method="rkmk853", rtol=1e-5), dict(method="rkmk853", rtol=1e-7),
                dict(method="rkmk853", rtol=1e-9)]
    batch = [dict(dt=0.01), dict(method="rkmk853", rtol=1e-7)]
    if args.smoke:  # the code paths in seconds: loose settings, short ladder
        flat = [dict(dt=0.01), dict(method="rkmk853", rtol=1e-4, reference_dt=0.05)]
        analytic = batch = [dict(dt=0.01), dict(method="rkmk853", rtol=1e-4)]
        return dict(T=0.5, B=2, repeat=1, tight=1e-10, ladder=LADDER[:1],
                    flat=flat, analytic=analytic, batch=batch)
    if args.quick:
        flat, analytic = flat[1:2] + flat[4:5], analytic[1:2] + analytic[5:6]
    return dict(T=2.0 if args.quick else 5.0, B=8 if args.quick else 32,
                repeat=1 if args.quick else max(1, args.repeat), tight=1e-12,
                ladder=LADDER, flat=flat, analytic=analytic, batch=batch)


def flat_rows(name, plant, reference, x0, tsample, cfg, rows):
    """The rows of one flat reference: gains (untimed), the checked table and
    the tight solution on it (untimed), then ``simulate`` against the ladder."""
    T = cfg["T"]
    gains, kind = make_gains(plant, reference, T)  # built once, not timed

    def flush():
        # the Reference caches its last sample array: a repeated run must not
        # find its own first evaluation there
        reference.state(0.123456)

    # warm-up (first-call costs of the reference machinery and numpy, the
    # gains' own reference table) so that neither side pays them when timed
    reference.state(np.linspace(0.0, T, 7))
    reference.state(0.123)
    simulate(plant, gains, x0, (0.0, 0.1), reference=reference, dt=0.01)
    simulate(plant, gains, x0, (0.0, 0.1), reference=reference,
             method="rkmk853", reference_dt=0.05)
    tab, chk = checked_table(reference, T)
    t0 = time.perf_counter()
    x_loose = tight_solution(plant, gains, tab, x0, T, tsample, cfg["tight"])
    x_true = tight_solution(plant, gains, tab, x0, T, tsample, cfg["tight"] / 10)
    print(f"{name}: gains {kind}\n  reference table (untimed): {chk['nodes']} nodes "
          f"in {chk['build']:.2f} s; against the flat reference at {chk['checked']} "
          f"points: x_d relative error {chk['x_rel']:.1e}, u_d absolute error "
          f"{chk['u_abs']:.1e} N m\n  tight solution (DOP853 on the table, untimed): "
          f"rtol {cfg['tight']:g} vs {cfg['tight'] / 10:g} differ by "
          f"{np.abs(x_loose - x_true).max():.1e}; {time.perf_counter() - t0:.1f} s",
          flush=True)
    for kw in cfg["flat"]:
        compare(name, plant, lambda: (gains, reference), x0, T, kw, x_true, tsample,
                cfg["repeat"], flush, rows, cfg["ladder"])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter horizon, fewer rows")
    ap.add_argument("--smoke", action="store_true",
                    help="0.5 s horizon, loose settings, two rows per case (tests)")
    ap.add_argument("--repeat", type=int, default=3,
                    help="timed runs per measurement, best taken (default 3)")
    ap.add_argument("--baseline", metavar="DIR",
                    help="time simulate against the ltvgeo of another checkout")
    args = ap.parse_args(argv)
    if args.baseline:
        compare_baseline(args.baseline, 2.0 if args.quick else 5.0,
                         8 if args.quick else 32, max(1, args.repeat))
        return
    cfg = settings(args)
    T, B, repeat = cfg["T"], cfg["B"], cfg["repeat"]
    plant = Pendulum3D()
    x0 = initial_states(plant, analytic_reference(plant, T), 1)[0]
    tsample = np.linspace(0.0, T, int(round(T / 0.1)) + 1)
    print(f"python-control {control.__version__}, numpy {np.__version__}; "
          f"horizon T = {T:g} s; best of {repeat}")
    rows = []
    flat_rows("pendulum3d/flat", plant, plant.reference(R_d, (0.0, T)), x0, tsample,
              cfg, rows)
    flat_rows("pendulum3d/scalar", plant, plant.reference(R_d_scalar, (0.0, T)), x0,
              tsample, cfg, rows)

    def make_analytic():
        ref = analytic_reference(plant, T)
        return GainTable(ref, T), ref

    x_an = tight_solution(plant, *make_analytic(), x0, T, tsample, cfg["tight"] / 10)
    found = {}
    for kw in cfg["analytic"]:
        found[_label(kw)] = compare("pendulum3d/analytic", plant, make_analytic,
                                    x0, T, kw, x_an, tsample, repeat, lambda: None,
                                    rows, cfg["ladder"])
    X0 = initial_states(plant, analytic_reference(plant, T), B, seed=1)
    for kw in cfg["batch"]:
        rtol = found.get(_label(kw)) or 1e-8
        compare_batch(plant, make_analytic, X0, T, kw, rtol, repeat, rows)
    print("\nratios (input_output_response time / simulate time), same run:")
    for name, label, *_, rel, ratio in rows:
        shown = "" if rel == "=" else rel
        print(f"  {name:<20} {label:<28} {shown}{ratio:.1f}x")


if __name__ == "__main__":
    main()
