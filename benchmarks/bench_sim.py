"""Benchmark: ``ltvgeo.simulate`` vs ``control.input_output_response``.

The same closed loop (plant, controller u = u_d(t) - K(t) e(x, x_d(t)),
reference) is integrated both ways; both are sampled every 0.1 s and
compared against a tight solution (``solve_ivp`` DOP853, rtol 1e-12, in
the embedding, with the exact reference). Accuracy is the largest state
error over the samples.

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
1. ``pendulum3d/flat``: the 3D pendulum with its flat-output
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
repository root.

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
        return reference.input(t) + gains.K(t) @ s

    ctrl = control.nlsys(None, out, inputs=plant.state_labels,
                         outputs=plant.input_labels, name="ctrl")
    return control.interconnect([plant, ctrl], inputs=[],
                                outputs=plant.state_labels, name="cl")


def tight_solution(plant, make, x0, T, tsample):
    gains, reference = make()
    space = plant.space

    def rhs(t, x):
        s = space.error(x, reference.state(t), check=False)  # (trial stages)
        u = reference.input(t) + gains.K(t) @ s
        return plant.vector_field(t, x, u)

    sol = solve_ivp(rhs, (0.0, T), x0, method="DOP853", rtol=1e-12, atol=1e-13,
                    t_eval=tsample)
    return sol.y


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


def compare(name, plant, make, x0, T, kw, x_true, tsample, repeat, flush, rows):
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
    for i, rtol in enumerate(LADDER):  # loosest rung at least as accurate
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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter horizon, fewer rows")
    ap.add_argument("--repeat", type=int, default=3,
                    help="timed runs per measurement, best taken (default 3)")
    ap.add_argument("--baseline", metavar="DIR",
                    help="time simulate against the ltvgeo of another checkout")
    args = ap.parse_args(argv)
    if args.baseline:
        compare_baseline(args.baseline, 2.0 if args.quick else 5.0,
                         8 if args.quick else 32, max(1, args.repeat))
        return
    T = 2.0 if args.quick else 5.0
    B = 8 if args.quick else 32
    repeat = 1 if args.quick else max(1, args.repeat)
    plant = Pendulum3D()
    x0 = initial_states(plant, analytic_reference(plant, T), 1)[0]
    tsample = np.linspace(0.0, T, int(round(T / 0.1)) + 1)
    print(f"python-control {control.__version__}, numpy {np.__version__}; "
          f"horizon T = {T:g} s; best of {repeat}")

    flat_ref = plant.reference(R_d, (0.0, T))
    flat_gains, kind = make_gains(plant, flat_ref, T)  # built once, not timed
    print(f"gains (flat case): {kind}")

    def make_flat():
        return flat_gains, flat_ref

    def make_analytic():
        ref = analytic_reference(plant, T)
        return GainTable(ref, T), ref

    def flush():
        # the Reference caches its last sample array: a repeated run must not
        # find its own first evaluation there
        flat_ref.state(0.123456)

    # warm-up (first-call costs of the reference machinery and numpy) so that
    # neither side pays them inside its timing
    flat_ref.state(np.linspace(0.0, T, 7))
    flat_ref.state(0.123)
    simulate(plant, flat_gains, x0, (0.0, 0.1), reference=flat_ref, dt=0.05)
    simulate(plant, flat_gains, x0, (0.0, 0.1), reference=flat_ref,
             method="rkmk853", reference_dt=0.05)
    rows = []
    x_flat = tight_solution(plant, make_flat, x0, T, tsample)
    flat_cases = [dict(dt=0.02), dict(dt=0.01), dict(dt=0.005),
                  dict(method="rkmk853", rtol=1e-6),
                  dict(method="rkmk853", rtol=1e-6, reference_dt=0.05),
                  dict(method="rkmk853", rtol=1e-8, reference_dt=0.05)]
    if args.quick:
        flat_cases = flat_cases[1:2] + flat_cases[4:5]
    for kw in flat_cases:
        compare("pendulum3d/flat", plant, make_flat, x0, T, kw, x_flat, tsample,
                repeat, flush, rows)
    x_an = tight_solution(plant, make_analytic, x0, T, tsample)
    an_cases = [dict(dt=0.02), dict(dt=0.01), dict(dt=0.005),
                dict(method="rkmk45", rtol=1e-7),
                dict(method="rkmk853", rtol=1e-5), dict(method="rkmk853", rtol=1e-7),
                dict(method="rkmk853", rtol=1e-9)]
    if args.quick:
        an_cases = an_cases[1:2] + an_cases[5:6]
    found = {}
    for kw in an_cases:
        found[_label(kw)] = compare("pendulum3d/analytic", plant, make_analytic,
                                    x0, T, kw, x_an, tsample, repeat, flush, rows)
    X0 = initial_states(plant, analytic_reference(plant, T), B, seed=1)
    for kw in (dict(dt=0.01), dict(method="rkmk853", rtol=1e-7)):
        rtol = found.get(_label(kw)) or 1e-8
        compare_batch(plant, make_analytic, X0, T, kw, rtol, repeat, rows)
    print("\nratios (input_output_response time / simulate time), same run:")
    for name, label, *_, rel, ratio in rows:
        shown = "" if rel == "=" else rel
        print(f"  {name:<20} {label:<28} {shown}{ratio:.1f}x")


if __name__ == "__main__":
    main()
