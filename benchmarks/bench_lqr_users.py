"""End-to-end LQR cost as users meet it: ltvgeo against a scipy user and Drake.

Run on demand (Drake is optional; install it in a separate environment,
``pip install drake``, and run this script with that interpreter):

    python benchmarks/bench_lqr_users.py [--repeats 3] [--only pend]
    python benchmarks/bench_lqr_users.py --smoke   # 0.5 s horizons (tests)

Each timed run starts from the plant and its flat-output reference and
builds a fresh model (``variation_linearize``), so model sampling is timed
on every side:

``ltvgeo``
    ``finite_horizon_lqr(ltv, Q, R, Qf, rtol=...)`` with its defaults (a
    checked table of the model is built inside the call), at the loosest
    rtol of 1e-8, 3e-9, 1e-9 whose error is ≤ 1e-8.
``scipy user``
    samples ``ltv.A`` and ``ltv.B`` on 2001 uniform times, splines them
    (``CubicSpline``) and integrates the Riccati equation backwards with
    ``solve_ivp`` RK45, rtol 1e-6, atol 1e-6 × max|Qf| (what the issue's
    user did).
``scipy user at equal accuracy``
    the same recipe at the cheapest setting of a small ladder (2001, 4001,
    8001, 16001 samples; RK45 rtol 1e-6 ... 1e-10, atol rtol × max|Qf|)
    whose error is ≤ 1e-8: for each sample count the loosest passing rtol
    is a candidate (one run each to find it) unless fewer samples pass at
    that rtol already; the candidates are timed best of ``--repeats`` and
    the fastest is shown. If no setting reaches 1e-8,
    the most accurate one is shown and flagged.
``Drake``
    samples A, B on 4001 times into ``PiecewisePolynomial.FirstOrderHold``,
    wraps them in a ``TrajectoryAffineSystem`` and calls
    ``FiniteHorizonLinearQuadraticRegulator`` with the square-root method
    and Drake's 5th-order Runge–Kutta integrator (its default accuracy,
    1e-4).
``Drake at equal accuracy`` (``--drake-equal``)
    the same with C² cubic splines of the samples and a ladder of RK5
    accuracies (2001, 4001 samples × 1e-9, 1e-10, 1e-11), chosen like the
    scipy user's.

After the rows, a breakdown of ltvgeo's time: the part every side pays
(the reference and ``variation_linearize`` with its default start check,
before any model sample), ltvgeo's model table, and its Riccati solve with
the gain table; and the bound that shared part puts on any ratio
(competitor's time / shared time), whatever the Riccati solver.

Errors are ``max_t ‖S(t) − S_ref(t)‖_F / ‖S_ref(t)‖_F`` on 401 uniform times
plus 40 clustered at the end of the horizon, with S_ref from ltvgeo at rtol
1e-12 on the same model. Ratios are competitor time / ltvgeo time, best of
``--repeats``, measured in the same run.

Problems: the 3D pendulum along the tumbling attitude
R_d(t) = R_z(1.5 t) R_x(0.6 sin 2t) written as users write it (scalar
``np.array`` of entries, not vectorized) and vectorized, T = 4 s, the
paper's weights; the paper's quadrotor-load problem (18 states, T = 10 s).
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import ltvgeo as lg  # noqa: E402
from ltvgeo.paper import paper_case  # noqa: E402

warnings.simplefilter("ignore")


def attitude_scalar(t):
    """R_z(1.5 t) R_x(0.6 sin 2t) from scalars (one time at a time)."""
    a, b = 1.5 * t, 0.6 * np.sin(2 * t)
    Rz = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0],
                   [0.0, 0.0, 1.0]])
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(b), -np.sin(b)],
                   [0.0, np.sin(b), np.cos(b)]])
    return Rz @ Rx


def attitude_vectorized(t):
    """The same attitude for scalar t or an array of times (N, 3, 3)."""
    t = np.asarray(t)  # (complex times too: the derivatives come from them)
    a, b = 1.5 * t, 0.6 * np.sin(2 * t)
    o, z = np.ones_like(t), np.zeros_like(t)
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    Rz = np.stack([np.stack([ca, -sa, z], -1), np.stack([sa, ca, z], -1),
                   np.stack([z, z, o], -1)], -2)
    Rx = np.stack([np.stack([o, z, z], -1), np.stack([z, cb, -sb], -1),
                   np.stack([z, sb, cb], -1)], -2)
    return Rz @ Rx


# horizons and the scipy user's sample counts (smoke() shrinks them)
T_PEND, T_QUAD = 4.0, 10.0
SAMPLES, DRAKE_SAMPLES = 2001, 4001
LADDER_SAMPLES = (2001, 4001, 8001, 16001)
LADDER_RTOLS = (1e-6, 1e-7, 1e-8, 1e-9, 1e-10)
DRAKE_LADDER_SAMPLES = (2001, 4001)
DRAKE_LADDER_ACCURACY = (1e-9, 1e-10, 1e-11)


def smoke():
    """The smallest sizes (tests/test_benchmarks.py): 0.5 s horizons, a
    tenth of the samples, a two-rung ladder."""
    global T_PEND, T_QUAD, SAMPLES, DRAKE_SAMPLES, LADDER_SAMPLES, LADDER_RTOLS
    global DRAKE_LADDER_SAMPLES, DRAKE_LADDER_ACCURACY
    T_PEND, T_QUAD, SAMPLES, DRAKE_SAMPLES = 0.5, 0.5, 201, 401
    LADDER_SAMPLES, LADDER_RTOLS = (201, 401), (1e-6, 1e-8)
    DRAKE_LADDER_SAMPLES, DRAKE_LADDER_ACCURACY = (201,), (1e-8,)


def problems():
    pend = paper_case("pendulum3d", horizon=T_PEND)
    quad = paper_case("quadload", params="printed")
    plant = pend.plant
    return {
        "pend-scalar": (plant, lambda: plant.reference(attitude_scalar,
                                                       (0.0, T_PEND)),
                        pend.Q, pend.R, pend.Qf),
        "pend-vectorized": (plant, lambda: plant.reference(attitude_vectorized,
                                                           (0.0, T_PEND)),
                            pend.Q, pend.R, pend.Qf),
        "quadload": (quad.plant, lambda: quad.plant.reference(
            lambda t: np.array([np.cos(t), np.sin(t), 0.5 * t]),
            lambda t: 0.5 * t, (0.0, T_QUAD)), quad.Q, quad.R, quad.Qf),
    }


def eval_times(t0, t1):
    h = t1 - t0
    end = t1 - h * np.geomspace(1e-6, 0.05, 40)
    return np.unique(np.r_[np.linspace(t0, t1, 401), end])


def relerr(S, Sref):
    num = np.linalg.norm(S - Sref, axis=(-2, -1))
    return float(np.max(num / np.linalg.norm(Sref, axis=(-2, -1))))


def run_shared(plant, make_ref):
    """What every side pays before it samples the model: the reference and
    the model object (``variation_linearize`` with its default start check)."""
    return lg.variation_linearize(plant, make_ref())


def run_ltvgeo(plant, make_ref, Q, R, Qf, rtol):
    ltv = run_shared(plant, make_ref)
    lqr = lg.finite_horizon_lqr(ltv, Q, R, Qf, rtol=rtol, progress=False)
    return lqr.S


def run_table(plant, make_ref, rtol):
    """The shared part plus ltvgeo's checked table of the model (what
    ``finite_horizon_lqr`` builds first, at ``max(1e-12, 1e-3 rtol)``)."""
    return run_shared(plant, make_ref).tabulate(rtol=max(1e-12, 1e-3 * rtol))


def run_scipy(plant, make_ref, Q, R, Qf, nsamp=None, rtol=1e-6):
    nsamp = SAMPLES if nsamp is None else nsamp
    ltv = run_shared(plant, make_ref)
    t0, t1 = ltv.t_span
    tt = np.linspace(t0, t1, nsamp)
    A, B = ltv.A(tt), ltv.B(tt)
    n, m = B.shape[1:]
    Asp, Bsp = CubicSpline(tt, A, axis=0), CubicSpline(tt, B, axis=0)
    Ri = np.linalg.inv(R)

    def rhs(t, y):
        S = y.reshape(n, n)
        At, Bt = Asp(t), Bsp(t)
        AtS = At.T @ S
        SB = S @ Bt
        return -(Q + AtS + AtS.T - SB @ Ri @ SB.T).ravel()

    sol = solve_ivp(rhs, (t1, t0), Qf.ravel(), method="RK45", rtol=rtol,
                    atol=rtol * np.abs(Qf).max(), dense_output=True)

    def S(t):
        return np.moveaxis(sol.sol(np.atleast_1d(t)), -1, 0).reshape(-1, n, n)

    return S


def equal_accuracy(run, ladder_samples, ladder_tols, prob, te, Sref, repeats,
                   name, goal=1e-8):
    """The cheapest ladder setting of ``run(*prob, nsamp=, rtol=)`` with error
    ≤ ``goal``: (time, error, settings), or the most accurate setting,
    flagged. For each sample count the loosest passing tolerance is a
    candidate (one run each to find it) unless fewer samples pass at that
    tolerance already; the candidates are timed best of ``repeats``."""
    cands, tried = [], []
    for nsamp in ladder_samples:
        # loosest first: the first to pass is the cheapest; more samples at
        # a tolerance no looser than a candidate's cost more (dominated)
        for rtol in [r for r in ladder_tols if not cands or r > cands[-1][1]]:
            S = run(*prob, nsamp=nsamp, rtol=rtol)
            e = relerr(S(te), Sref)
            tried.append((e, nsamp, rtol))
            if e <= goal:
                cands.append((nsamp, rtol))
                break
    if not cands:
        e, nsamp, rtol = min(tried)
        t, _ = best(lambda: run(*prob, nsamp=nsamp, rtol=rtol), repeats)
        return t, e, (f"{nsamp} samples, {name} {rtol:g} (best reached; none ≤ "
                      f"{goal:g})")
    rows = []
    for nsamp, rtol in cands:
        t, S = best(lambda a=nsamp, b=rtol: run(*prob, nsamp=a, rtol=b), repeats)
        rows.append((t, relerr(S(te), Sref), f"{nsamp} samples, {name} {rtol:g}"))
    return min(rows)


def scipy_equal_accuracy(prob, te, Sref, repeats, goal=1e-8):
    """The scipy user's cheapest ladder setting with error ≤ ``goal``."""
    return equal_accuracy(run_scipy, LADDER_SAMPLES, LADDER_RTOLS, prob, te,
                          Sref, repeats, "RK45", goal)


def drake_equal_accuracy(prob, te, Sref, repeats, goal=1e-8):
    """Drake's cheapest setting with error ≤ ``goal``: cubic splines of the
    samples, RK5 at a ladder of accuracies."""
    def run(*p, nsamp, rtol):
        return run_drake(*p, nsamp=nsamp, cubic=True, accuracy=rtol)

    return equal_accuracy(run, DRAKE_LADDER_SAMPLES, DRAKE_LADDER_ACCURACY,
                          prob, te, Sref, repeats, "cubic, RK5 accuracy", goal)


def run_drake(plant, make_ref, Q, R, Qf, nsamp=None, cubic=False,
              accuracy=None):
    from pydrake.systems.analysis import SimulatorConfig  # noqa: F401
    from pydrake.systems.controllers import (
        FiniteHorizonLinearQuadraticRegulator,
        FiniteHorizonLinearQuadraticRegulatorOptions,
    )
    from pydrake.systems.primitives import TrajectoryAffineSystem
    from pydrake.trajectories import PiecewisePolynomial

    nsamp = DRAKE_SAMPLES if nsamp is None else nsamp
    ltv = run_shared(plant, make_ref)
    t0, t1 = ltv.t_span
    tt = np.linspace(t0, t1, nsamp)
    A, B = ltv.A(tt), ltv.B(tt)
    n, m = B.shape[1:]
    if cubic:  # C² cubic splines (non-periodic ends)
        spline = PiecewisePolynomial.CubicWithContinuousSecondDerivatives
        Atr, Btr = (spline(tt.tolist(), list(M), False) for M in (A, B))
    else:
        Atr = PiecewisePolynomial.FirstOrderHold(tt, list(A))
        Btr = PiecewisePolynomial.FirstOrderHold(tt, list(B))
    zero_n = PiecewisePolynomial(np.zeros((n, 1)))
    C = PiecewisePolynomial(np.zeros((1, n)))
    D = PiecewisePolynomial(np.zeros((1, m)))
    y0 = PiecewisePolynomial(np.zeros((1, 1)))
    sys_ = TrajectoryAffineSystem(Atr, Btr, zero_n, C, D, y0)
    ctx = sys_.CreateDefaultContext()
    opts = FiniteHorizonLinearQuadraticRegulatorOptions()
    opts.Qf = Qf
    opts.use_square_root_method = True
    opts.simulator_config.integration_scheme = "runge_kutta5"
    if accuracy is not None:  # Drake's default is 1e-4
        opts.simulator_config.accuracy = accuracy
    opts.x0 = PiecewisePolynomial(np.zeros((n, 1)))
    opts.u0 = PiecewisePolynomial(np.zeros((m, 1)))
    res = FiniteHorizonLinearQuadraticRegulator(sys_, ctx, t0, t1, Q, R, opts)

    def S(t):
        return np.stack([res.S.value(float(ti)) for ti in np.atleast_1d(t)])

    return S


def best(f, repeats):
    out, tbest = None, np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        out = f()
        tbest = min(tbest, time.perf_counter() - t)
    return tbest, out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--only", default="")
    ap.add_argument("--drake-equal", action="store_true",
                    help="also Drake at equal accuracy (a ladder; minutes per "
                         "problem, hours on the quadrotor-load)")
    ap.add_argument("--smoke", action="store_true",
                    help="0.5 s horizons, 201 samples, one repeat (tests)")
    args = ap.parse_args(argv)
    if args.smoke:
        smoke()
        args.repeats = 1
    try:
        import pydrake  # noqa: F401
        have_drake = True
    except ImportError:
        have_drake = False
        print("(Drake not installed: its column is skipped)")
    for name, (plant, make_ref, Q, R, Qf) in problems().items():
        if args.only and args.only not in name:
            continue
        ltv = lg.variation_linearize(plant, make_ref())
        te = eval_times(*ltv.t_span)
        Sref = lg.finite_horizon_lqr(ltv, Q, R, Qf, rtol=1e-12, progress=False).S(te)
        rows = {}
        prob = (plant, make_ref, Q, R, Qf)
        for rtol in (1e-8, 3e-9, 1e-9):
            t_l, S = best(lambda r=rtol, p=prob: run_ltvgeo(*p, r), args.repeats)
            e_l = relerr(S(te), Sref)
            if e_l <= 1e-8:
                break
        rows["ltvgeo"] = (t_l, e_l, f"rtol {rtol:g}")
        t_s, S = best(lambda p=prob: run_scipy(*p), args.repeats)
        rows["scipy user"] = (t_s, relerr(S(te), Sref), f"{SAMPLES} samples, RK45 1e-6")
        rows["scipy, equal acc."] = scipy_equal_accuracy(prob, te, Sref, args.repeats)
        if have_drake:
            t_d, S = best(lambda p=prob: run_drake(*p),
                          max(1, args.repeats - 1))
            rows["Drake"] = (t_d, relerr(S(te), Sref),
                             f"{DRAKE_SAMPLES} samples, sqrt, RK5")
            if args.drake_equal:
                rows["Drake, equal acc."] = drake_equal_accuracy(
                    prob, te, Sref, max(1, args.repeats - 1))
        # the floor: the part every side pays, and ltvgeo's model table
        t_sh, _ = best(lambda p=prob: run_shared(*p[:2]), args.repeats)
        t_tab, _ = best(lambda p=prob, r=rtol: run_table(*p[:2], r), args.repeats)
        print(f"\n{name}  (n = {ltv.nstates}, T = {ltv.t_span[1]:g} s)")
        print(f"  {'':18} {'time':>9} {'error':>9} {'ratio':>7}  settings")
        for k, (t, e, how) in rows.items():
            print(f"  {k:18} {t:8.3f}s {e:9.1e} {t / t_l:6.1f}x  {how}", flush=True)
        print(f"  breakdown: {t_sh:.4f}s reference and model object (every side "
              f"pays it), {t_tab - t_sh:.4f}s ltvgeo's model table, "
              f"{t_l - t_tab:.4f}s its Riccati solve and gain table")
        print("  bound on any ratio (competitor / shared part): "
              + ", ".join(f"{k} <= {t / t_sh:.0f}x" for k, (t, _, _) in rows.items()
                          if k != "ltvgeo"))


if __name__ == "__main__":
    main()
