"""Cost and accuracy of references: flat outputs, tables, splines.

For each reference of the paper's systems (and a scalar-only attitude):

* the flat reference itself: ``sample(t)`` at 1000 times and one scalar
  time (what a simulator pays per step), its largest relative dynamics
  residual;
* ``Reference.tabulate()`` (certified Hermite table, rtol 1e-12): build
  time, nodes, the same evaluation costs, the largest error against the
  flat reference between the nodes, and its residual;
* ``Reference.resample(dt=0.01)`` (on-manifold spline) when available;
* a scipy user's table: ``make_interp_spline`` (degree 7) entry-wise
  through the same samples, build and evaluation.

Times are best of 3 in this run; ratios are against the flat reference
measured in the same run. ``--compare DIR`` also runs this script with
``PYTHONPATH=DIR`` (e.g. a checkout of the pre-refactor commit) in a
subprocess and prints the ratios of the costs both versions have.

Run ``python benchmarks/bench_reference.py [--compare DIR]`` from the
repository root (``--smoke``: 1 s references, 100 times, one run; what
tests/test_benchmarks.py runs).
"""

import argparse
import json
import os
import sys
import time
import warnings

import numpy as np

sys.path.insert(0, os.getcwd())

from ltvgeo import Pendulum3D, QuadrotorLoad, SphericalPendulum, so3_exp  # noqa: E402

try:
    from ltvgeo.reference import waypoint_trajectory, yaw_trajectory
except ImportError:  # the pre-refactor layout
    from ltvgeo.trajectories import waypoint_trajectory, yaw_trajectory

SPAN = 10.0  # the references' horizon (--smoke: 1 s)
REPEAT = 3   # timed runs, best taken (--smoke: 1)
T = np.linspace(0.0, SPAN, 1000)
T_RES = np.linspace(0.0, SPAN, 1001)
T_MID = 0.005 + 0.01 * np.arange(1000)  # between the 0.01 samples


def smoke():
    """The smallest sizes (tests/test_benchmarks.py): 1 s, 100 times, 1 run."""
    global SPAN, REPEAT, T, T_RES, T_MID
    SPAN, REPEAT = 1.0, 1
    T, T_RES = np.linspace(0.0, SPAN, 100), np.linspace(0.0, SPAN, 101)
    T_MID = 0.005 + 0.01 * np.arange(100)


def paper_attitude(t):
    c, s, z = np.cos(1.5 * t), np.sin(1.5 * t), 0 * t
    return np.array([[c, s, z], [-s, c, z], [z, z, 1 + z]])


def tumbling(t):
    """Issue 18's tumbling attitude R_z(1.5 t) R_x(0.6 sin 2t), vectorized."""
    t = np.asarray(t)
    return so3_exp(1.5 * t[..., None] * np.array([0, 0, 1.0])) @ \
        so3_exp(0.6 * np.sin(2 * t)[..., None] * np.array([1.0, 0, 0]))


def tumbling_scalar(t):
    """The same as users write it: np.array of scalar expressions, one time."""
    a, b = 1.5 * t, 0.6 * np.sin(2 * t)
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    Rz = np.array([[ca, -sa, 0.0], [sa, ca, 0.0], [0.0, 0.0, 1.0]])
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cb, -sb], [0.0, sb, cb]])
    return Rz @ Rx


def paper_tension(t):
    c = np.cos(np.pi / 6)
    return 5 * np.array([c * np.cos(1.5 * t), c * np.sin(1.5 * t),
                         np.sin(np.pi / 6) + 0 * t])


def tension_2(t):
    return np.array([np.sin(t), 0.5 * np.cos(2 * t), 9.81 + np.sin(3 * t)])


def helix(t):
    return np.array([np.cos(t), np.sin(t), 0.5 * t])


def figure_eight(t):
    return np.array([np.sin(t), np.sin(t) * np.cos(t), 0.3 * np.cos(0.5 * t)])


def cases():
    p3, sp, quad = Pendulum3D(), SphericalPendulum(), QuadrotorLoad()
    span = (0.0, SPAN)
    tw = np.linspace(0.0, 10.0, 6)  # (--smoke: the first second of it)
    wp = np.array([[0, 0, 0], [1, 1, 0.5], [2, 0, 1], [1, -1, 0.5], [0, 0, 0.2],
                   [0, 0, 0]])
    yield "Pendulum3D paper (VI-A)", p3, lambda: p3.reference(paper_attitude, span)
    yield "Pendulum3D tumbling", p3, lambda: p3.reference(tumbling, span)
    yield "Pendulum3D tumbling, scalar-only", p3, \
        lambda: p3.reference(tumbling_scalar, span)
    yield ("SphericalPendulum paper (VI-B)", sp,
           lambda: sp.reference(paper_tension, span))
    yield "SphericalPendulum wobble", sp, lambda: sp.reference(tension_2, span)
    yield ("QuadrotorLoad paper (VI-C)", quad,
           lambda: quad.reference(helix, lambda t: 0.5 * t, span))
    yield ("QuadrotorLoad figure-eight", quad,
           lambda: quad.reference(figure_eight, lambda t: 0.4 * np.sin(0.7 * t),
                                  span))
    yield ("QuadrotorLoad waypoints (deg 9)", quad,
           lambda: quad.reference(waypoint_trajectory(tw, wp),
                                  yaw_trajectory(tw, [0, 0.5, 1, 0.5, 0, 0]), span))


def best_of(fn, n=None):
    n = REPEAT if n is None else n
    best = np.inf
    for i in range(n):
        t0 = time.perf_counter()
        fn(i)
        best = min(best, time.perf_counter() - t0)
    return best


def sample(ref, t):
    if hasattr(ref, "sample"):
        return ref.sample(t)
    return ref.state(t), ref.input(t)


def costs(ref, n_scalar=50):
    """Seconds per 1000 times (batch, shifted per run) and per scalar call."""
    batch = best_of(lambda i: sample(ref, T * (1 - 1e-9 * (i + 1)))) * 1000 / T.size
    ts = np.linspace(0.0, SPAN, n_scalar)
    scalar = best_of(lambda i: [sample(ref, float(t)) for t in ts]) / n_scalar
    return batch, scalar


def scipy_table(ref, dt=0.01):
    """What a scipy user does: sample, spline entry-wise, evaluate."""
    from scipy.interpolate import make_interp_spline

    t = np.linspace(0.0, SPAN, int(round(SPAN / dt)) + 1)
    t0 = time.perf_counter()
    x, u = sample(ref, t)
    spl = make_interp_spline(t, np.hstack([x, u]), k=7, axis=0)
    build = time.perf_counter() - t0
    batch = best_of(lambda i: spl(T * (1 - 1e-9 * (i + 1)))) * 1000 / T.size
    ts = np.linspace(0.0, SPAN, 50)
    scalar = best_of(lambda i: [spl(float(s)) for s in ts]) / 50
    xe, ue = sample(ref, T_MID)
    err = np.abs(spl(T_MID) - np.hstack([xe, ue])).max()
    return dict(build=build, batch=batch, scalar=scalar, err=float(err))


def measure():
    warnings.simplefilter("ignore")
    rows = []
    for label, plant, make in cases():
        t0 = time.perf_counter()
        ref = make()
        row = dict(label=label, make=time.perf_counter() - t0)
        row["flat_batch"], row["flat_scalar"] = costs(ref)
        row["flat_residual"] = float(ref.residual(plant, T_RES, relative=True).max())
        if hasattr(ref, "tabulate"):
            t0 = time.perf_counter()
            tab = ref.tabulate()
            row["tab_build"] = time.perf_counter() - t0
            row["tab_nodes"] = int(tab.table.breaks.size)
            row["tab_batch"], row["tab_scalar"] = costs(tab)
            xe, ue = sample(ref, T_MID)
            xt, ut = sample(tab, T_MID)
            row["tab_err"] = float(max(np.abs(xt - xe).max(), np.abs(ut - ue).max()))
            row["tab_residual"] = float(tab.residual(plant, T_RES,
                                                     relative=True).max())
        fresh = make()  # no evaluation of ref reused (the old one-entry caches)
        t0 = time.perf_counter()
        fast = fresh.resample(plant, dt=0.01)
        row["resample_build"] = time.perf_counter() - t0
        row["resample_batch"], row["resample_scalar"] = costs(fast)
        sc = scipy_table(ref)
        row.update({f"scipy_{k}": v for k, v in sc.items()})
        rows.append(row)
    return rows


def _us(r, k):
    return f"{1e3 * r[k]:9.2f}" if k in r else f"{'-':>9s}"


def _usc(r, k):
    return f"{1e6 * r[k]:8.0f}" if k in r else f"{'-':>8s}"


def _table(r):
    if "tab_build" not in r:
        return ""
    return (f"{r['tab_build']:7.2f} {r['tab_nodes']:5d} {r['tab_err']:8.0e} "
            f"{r['tab_residual']:8.0e}")


def report(rows):
    print(f"{'reference':34s} {'flat':>9s} {'table':>9s} {'scipy':>9s} "
          f"{'flat':>8s} {'table':>8s} {'scipy':>8s} {'table':>7s} {'nodes':>5s} "
          f"{'table':>8s} {'residual':>8s}")
    print(f"{'':34s} {'µs/t':>9s} {'µs/t':>9s} {'µs/t':>9s} {'µs/call':>8s} "
          f"{'µs/call':>8s} {'µs/call':>8s} {'build s':>7s} {'':>5s} {'|err|':>8s} "
          f"{'table':>8s}")
    for r in rows:
        print(f"{r['label']:34s} {_us(r, 'flat_batch')} {_us(r, 'tab_batch')} "
              f"{_us(r, 'scipy_batch')} {_usc(r, 'flat_scalar')} "
              f"{_usc(r, 'tab_scalar')} {_usc(r, 'scipy_scalar')} {_table(r)}")
    print("\nratios in this run (flat / table, scipy / table):")
    for r in rows:
        if "tab_batch" in r:
            print(f"  {r['label']:34s} batch {r['flat_batch'] / r['tab_batch']:7.0f}x "
                  f"{r['scipy_batch'] / r['tab_batch']:6.2f}x   scalar "
                  f"{r['flat_scalar'] / r['tab_scalar']:6.0f}x "
                  f"{r['scipy_scalar'] / r['tab_scalar']:6.2f}x   (scipy |err| "
                  f"{r['scipy_err']:.0e}, build {r['scipy_build']:.2f} s)")


def compare(rows, base_dir):
    from _compare import baseline

    base = {r["label"]: r for r in baseline(__file__, base_dir)}
    print(f"\nagainst {base_dir} in the same run (baseline time / this time):")
    for r in rows:
        b = base.get(r["label"])
        if b is None:
            continue
        print(f"  {r['label']:34s} flat batch {b['flat_batch'] / r['flat_batch']:6.2f}x"
              f"  flat scalar {b['flat_scalar'] / r['flat_scalar']:6.2f}x"
              f"  resample build {b['resample_build'] / r['resample_build']:6.2f}x"
              f"  residual {b['flat_residual']:.0e} -> {r['flat_residual']:.0e}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--compare", metavar="DIR")
    ap.add_argument("--smoke", action="store_true",
                    help="1 s references, 100 times, one run (tests)")
    args = ap.parse_args()
    if args.smoke:
        smoke()
    rows = measure()
    if args.json:
        print(json.dumps(rows))
        return
    report(rows)
    if args.compare:
        compare(rows, args.compare)


if __name__ == "__main__":
    main()
