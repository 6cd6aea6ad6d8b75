"""Benchmark: one predict + update cycle of the quadrotor-load filter.

The variation-based EKF of the paper's quadrotor-load (24 states, 18 error
coordinates, 2 constraint rows) along the paper's trial-1 reference, with
an IMU at 200 Hz (gyroscope, gravity and magnetic directions: a 7-number
innovation) and, every fourth cycle, the quadrotor position and the
camera's load direction (5 more). One *cycle* is ``predict(u, 5 ms)``
followed by the stacked update of the sensors due; the steady state is the
IMU-only cycle (the 50 Hz cycle is reported separately).

Configurations measured in the same run (CPU time of the thread, best of
``--repeat`` blocks of ``--cycles`` cycles, after a warm-up):

* ``taylor2`` / ``rkmk4``: the prediction of the estimate (the second-order
  Lie–Taylor step from the linearization's own evaluation of the
  accelerations, or the project's RKMK4 integrator with its first stage
  reused);
* ``automatic`` / ``analytic``: the covariance model (one complex-step
  evaluation of the accelerations, or ``QuadrotorLoad.variation_matrices``).

Reference costs, measured in the same run, put the numbers in scale on a
shared machine: one evaluation of the plant's accelerations
(``acceleration_function``: real, and complex along the 18 directions),
one 18 × 18 matrix product, and one ``ManifoldIntegrator.step`` (RKMK4);
the table gives the IMU cycle in units of the matrix product and of the
complex evaluation (ratios are steadier than µs on a loaded machine).
The accuracy of ``taylor2`` against RKMK4 is reported as the largest
difference of the estimates after the whole run (same data).

Run ``python benchmarks/bench_ekf.py [--cycles N] [--repeat R]`` from the
repository root (``--smoke``: 20 cycles, one repeat, a tenth of the
reference-cost loops; what tests/test_benchmarks.py runs).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import ltvgeo as lg  # noqa: E402
from ltvgeo.estimation import (  # noqa: E402
    VariationEKF,
    body_vector,
    direction,
    gyroscope,
    point_position,
)
from ltvgeo.paper import paper_case  # noqa: E402

DT = 0.005  # IMU period


def sensors(quad):
    L = quad.params["L"]
    return {
        "gyro": gyroscope(quad, "R", noise=0.01, rate=200.0),
        "g": body_vector(quad, "R", [0, 0, 1], noise=0.02, rate=200.0),
        "mag": body_vector(quad, "R", [np.cos(1.0), 0, -np.sin(1.0)], noise=0.03,
                           rate=200.0),
        "pos": point_position(quad, {"x_L": 1.0, "q": -L}, noise=0.02, rate=50.0),
        "cam": direction(quad, "q", noise=0.02, rate=50.0),
    }


def data(ref, ekf, n, seed=0):
    """Inputs and noisy measurements along the reference (n cycles)."""
    rng = np.random.default_rng(seed)
    t = DT * np.arange(n + 1)
    X, U = ref.state(t), ref.input(t)
    Y = []
    for k in range(1, n + 1):
        names = ["gyro", "g", "mag"] + (["pos", "cam"] if k % 4 == 0 else [])
        Y.append({s: ekf.sensors[s].sample(X[k], rng) for s in names})
    return U, Y


def timed(ekf, x0, P0, U, Y):
    """CPU time per cycle (µs) of the IMU-only and the 50 Hz cycles."""
    ekf.reset(x0, P0, 0.0)
    imu, full = [], []
    clock = time.thread_time
    for k, y in enumerate(Y):
        a = clock()
        ekf.predict(U[k], DT)
        ekf.update(y)
        (full if len(y) > 3 else imu).append(clock() - a)
    return 1e6 * np.mean(imu), 1e6 * np.mean(full)


def reference_costs(quad, x, u, repeat, scale=1.0):
    acc = quad.acceleration_function()
    X = x + 1e-30j * np.ones((18, 24))
    Ub = np.broadcast_to(u, (18, 4))
    M = np.random.default_rng(0).normal(size=(18, 18))
    integ = lg.ManifoldIntegrator(quad, "rkmk4")
    out = {}
    for name, f, n in [("acc (real)", lambda: acc(0.0, x, u), 300),
                       ("acc (complex, 18 dirs)", lambda: acc(0.0, X, Ub), 300),
                       ("18x18 matmul", lambda: M @ M, 3000),
                       ("ManifoldIntegrator.step", lambda: integ.step(0.0, x, u, DT),
                        100)]:
        n = max(1, int(n * scale))
        best = np.inf
        for _ in range(repeat):
            a = time.thread_time()
            for _ in range(n):
                f()
            best = min(best, (time.thread_time() - a) / n)
        out[name] = 1e6 * best
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=400)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--smoke", action="store_true",
                    help="20 cycles, 1 repeat: the code paths in seconds (tests)")
    args = ap.parse_args(argv)
    if args.smoke:
        args.cycles, args.repeat = 20, 1
    case = paper_case("quadload")
    quad = case.plant
    ref = case.reference.resample(quad, dt=0.01)
    x0 = ref.state(0.0)
    P0 = 0.01 * np.eye(18)
    Qc = 0.1
    configs = [("taylor2", "automatic"), ("taylor2", "analytic"),
               ("rkmk4", "automatic"), ("rkmk4", "analytic")]
    filters = {c: VariationEKF(quad, sensors(quad), Qc, x0=x0, P0=P0, dt=DT,
                               method=c[0], linearization=c[1]) for c in configs}
    U, Y = data(ref, filters[configs[0]], args.cycles)
    for f in filters.values():  # warm-up
        timed(f, x0, P0, U[:21], Y[:20])
    best = {c: (np.inf, np.inf) for c in configs}
    for _ in range(args.repeat):  # interleaved: the same machine load for each
        for c, f in filters.items():
            r = timed(f, x0, P0, U, Y)
            best[c] = (min(best[c][0], r[0]), min(best[c][1], r[1]))
    refs = reference_costs(quad, x0, ref.input(0.0), args.repeat,
                           scale=0.1 if args.smoke else 1.0)
    mm, cx = refs["18x18 matmul"], refs["acc (complex, 18 dirs)"]
    print(f"quadrotor-load V-EKF, {args.cycles} cycles of {DT * 1e3:g} ms, best of "
          f"{args.repeat} (CPU µs per cycle; in units of the reference costs "
          "below, same run)")
    print(f"  {'prediction':<10} {'covariance':<11} {'IMU cycle':>10} "
          f"{'50 Hz cycle':>12} {'IMU/matmul':>11} {'IMU/acc(cx)':>12}")
    for c in configs:
        imu, full = best[c]
        print(f"  {c[0]:<10} {c[1]:<11} {imu:10.0f} {full:12.0f} {imu / mm:11.0f} "
              f"{imu / cx:12.1f}")
    est = {}
    for c in (("taylor2", "automatic"), ("rkmk4", "automatic")):
        f = filters[c]
        f.reset(x0, P0, 0.0)
        for k, y in enumerate(Y):
            f.predict(U[k], DT)
            f.update(y)
        est[c[0]] = f.x
    d = quad.space.error(est["taylor2"], est["rkmk4"], convention="geodesic")
    print(f"  taylor2 vs rkmk4 after {args.cycles} cycles: max |Δs| = "
          f"{np.abs(d).max():.1e}")
    print("reference costs on this machine (CPU µs, best of "
          f"{args.repeat}):")
    for k, v in refs.items():
        print(f"  {k:<26} {v:8.1f}")


if __name__ == "__main__":
    main()
