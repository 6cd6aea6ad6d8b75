"""Benchmark: Monte Carlo studies of the quadrotor-load, batched vs single runs.

The paper's quadrotor-with-load case (Section VI-C, the "printed"
parameters, its weights, T = 10 s, fixed-step ``"rkmk4"`` at dt = 2e-3,
i.e. 5000 steps per trial) from random initial errors in the style of
Table I's trial 1: the load displaced up to 5 m, the quadrotor's attitude
off by up to 180°, the cable up to 0.3 rad off, velocities at the
reference's (``ltvgeo.sample_states``).

Measured, all in the same run:

* ``monte_carlo`` in process with batches of 1, 32, 256 and 1000 trials
  (the batch of 1 and the batch of 32 run fewer trials, see ``--trials``);
* the 1000 trials with ``engine="processes"`` (one process per core);
* the baseline: a loop of single ``simulate`` calls (a few trials, the time
  per trial extrapolated) — what a user without batches writes;
* the adaptive ``"rkmk45"`` (rtol 1e-6): a single run and a batch.

Reported: wall and CPU time per trial, µs per step per trial, and the
ratio to the single-run loop. ``--quick`` shortens the horizon to 2 s;
``--smoke`` (tests/test_benchmarks.py) to 0.2 s, with batches of 1, 8, 32
and 32 trials in processes.

Run ``python benchmarks/bench_montecarlo.py [--quick]`` from the repository
root (the LQR design takes ~10 s first).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import ltvgeo as lg  # noqa: E402
from ltvgeo.paper import paper_case  # noqa: E402

SCALE = {"x_L": 5.0, "R": np.pi, "q": 0.3}


def timed(fn):
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w, time.process_time() - c


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="T = 2 s")
    ap.add_argument("--singles", type=int, default=3,
                    help="single simulate calls timed for the baseline")
    ap.add_argument("--smoke", action="store_true",
                    help="T = 0.2 s, batches up to 32, one single run (tests)")
    args = ap.parse_args(argv)
    T = 0.2 if args.smoke else 2.0 if args.quick else 10.0
    batches, ntrials, nadapt = (1, 32, 256, 1000), 1000, 64
    if args.smoke:
        batches, ntrials, nadapt, args.singles = (1, 8, 32), 32, 8, 1
    dt = 2e-3
    steps = int(round(T / dt))
    case = paper_case("quadload", params="printed", horizon=T)
    (ref, lqr), w, _ = timed(case.design)
    print(f"design: {w:.1f} s (T = {T:g} s, {steps} steps of {dt:g} s per trial)")
    plant = case.plant
    X = lg.sample_states(plant, ref, ntrials, SCALE, seed=1)
    kw = dict(reference=ref, dt=dt, progress=False)
    rows = []

    def row(label, n, wall, cpu, res=None):
        per = wall / n
        rows.append((label, n, per, cpu / n, 1e6 * wall / (n * steps),
                     1e6 * cpu / (n * steps),
                     "" if res is None else res.summary().counts["converged"]))

    # warm-up, untimed: the plant's compiled kernels load (or compile, on a
    # machine that has not run them yet) for one state and for batches
    lg.simulate(plant, lqr, X[0], (0.0, 10 * dt), reference=ref, dt=dt)
    lg.monte_carlo(plant, lqr, X[:2], (0.0, 10 * dt), **kw)
    # baseline: a loop of single simulate calls
    def singles():
        for x in X[: args.singles]:
            lg.simulate(plant, lqr, x, reference=ref, dt=dt)
    _, w, c = timed(singles)
    row("loop of single simulate()", args.singles, w, c)
    for B in batches:
        res, w, c = timed(lambda B=B: lg.monte_carlo(plant, lqr, X[:B], **kw))
        row(f"monte_carlo, batch of {B}", B, w, c, res)
    res, w, c = timed(lambda: lg.monte_carlo(plant, lqr, X, engine="processes",
                                             **kw))
    row(f"monte_carlo, {ntrials}, processes", ntrials, w, c, res)
    base = rows[0][2]
    print(f"\n{'':<32}{'trials':>7}{'s/trial':>10}{'cpu s/trial':>12}"
          f"{'µs/step/trial':>15}{'cpu µs':>8}{'× faster':>10}{'conv.':>7}")
    for label, n, per, cper, us, cus, conv in rows:
        print(f"{label:<32}{n:>7}{per:>10.4f}{cper:>12.4f}{us:>15.2f}{cus:>8.2f}"
              f"{base / per:>10.1f}{conv!s:>7}")
    print("(processes: CPU time of the parent only)")
    # adaptive: one run and a batch (one step sequence per member)
    Ta = min(T, 2.0)
    r1, w1, _ = timed(lambda: lg.simulate(plant, lqr, X[0], (0.0, Ta), reference=ref,
                                          method="rkmk45"))
    n1 = r1.stats["nsteps"] + r1.stats["nrejected"]
    rb, wb, _ = timed(lambda: lg.simulate(plant, lqr, X[:nadapt], (0.0, Ta),
                                          reference=ref, method="rkmk45"))
    nb = rb.stats["nsteps"] + rb.stats["nrejected"]
    print(f"\nrkmk45 (rtol 1e-6) over {Ta:g} s: single run {1e3 * w1 / n1:.2f} ms per "
          f"step attempt ({n1} attempts); batch of {nadapt} "
          f"{1e3 * wb / nb / nadapt:.3f} ms per "
          f"attempt per trial ({nb} attempts, the batch's largest error decides)")


if __name__ == "__main__":
    main()
