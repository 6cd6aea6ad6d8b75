"""The benchmarks run: every script of benchmarks/ in its ``--smoke`` mode.

No test runs the benchmarks otherwise, so they broke silently (issue 18:
bench_sim had been broken for a whole stop). Each test runs one script in a
subprocess, as a user does (``python benchmarks/x.py --smoke`` from the
repository root), and checks its exit status and its table: the rows it
must print, by name, with finite numbers. No timing is asserted (shared
machine); accuracies are asserted only where the script's own purpose
states them (a loose bound, said why at each).

The whole file takes a few minutes (bench_lqr_kernels compiles numba
kernels, bench_sim runs python-control on a stiff loop), hence ``slow``.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow

NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def run(script: str, *args: str, timeout: float = 600) -> str:
    """stdout of ``python benchmarks/<script> --smoke *args`` (rc 0 asserted)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    res = subprocess.run([sys.executable, str(ROOT / "benchmarks" / script),
                          "--smoke", *args], cwd=ROOT, env=env, capture_output=True,
                         text=True, timeout=timeout)
    assert res.returncode == 0, (f"{script} --smoke failed (rc {res.returncode}):\n"
                                 f"{res.stdout[-3000:]}\n{res.stderr[-3000:]}")
    return res.stdout


def row(out: str, label: str, count: int = 1, lines: int = 1) -> list[float]:
    """The numbers after ``label`` on the first of the ``lines`` lines that
    start with it (after indentation); at least ``count``, all finite."""
    found = [ln for ln in out.splitlines() if ln.strip().startswith(label)]
    assert len(found) == lines, f"{len(found)} lines start with {label!r} in:\n{out}"
    for ln in found:
        assert not re.search(r"\b(nan|inf)\b", ln[ln.index(label) + len(label):],
                             re.I), ln
    line = found[0][found[0].index(label) + len(label):]
    nums = [float(x) for x in NUMBER.findall(line)]
    assert len(nums) >= count and all(math.isfinite(x) for x in nums), found[0]
    return nums


def test_bench_ekf():
    out = run("bench_ekf.py")
    assert "quadrotor-load V-EKF, 20 cycles" in out
    for pred in ("taylor2", "rkmk4"):
        for cov in ("automatic", "analytic"):
            us = row(out, f"{pred:<10} {cov:<11}".rstrip(), 4)
            assert all(v > 0 for v in us[:4])
    # the second-order Lie-Taylor prediction against RKMK4 over 20 steps of
    # 5 ms: 8e-7 measured; 1e-4 would be a first-order (broken) step
    assert row(out, "taylor2 vs rkmk4 after 20 cycles: max |Δs| =")[0] < 1e-4
    for cost in ("acc (real)", "acc (complex, 18 dirs)", "18x18 matmul",
                 "ManifoldIntegrator.step"):
        assert row(out, cost)[0] > 0


def test_bench_lqr():
    out = run("bench_lqr.py")
    for name in ("3D pendulum (paper)", "random stiff LTV (n=6, m=3)"):
        # the breakdown, the Magnus-correction comparison, the RK45 table
        assert row(out, f"{name} (rtol 1e-09,", 3)[0] > 0   # nodes
        assert row(out, f"{name:30s} interval maps", 3)
        ref_check = row(out, f"{name:30s} ref check: DOP853 rtol 1e-13 vs reference")
        # the solver's rtol-1e-11 reference against DOP853 at 1e-13: 2e-13 and
        # 3e-12 measured; above 1e-10 the errors below would be meaningless
        assert ref_check[0] < 1e-10
        e = row(out, f"{name:30s} ltvgeo magnus (default 1e-9)", 3)
        assert e[-2] < 1e-8   # the default rtol 1e-9 reaches 1e-9 (10x margin)
        assert row(out, f"{name:30s} => fastest ltvgeo run")
    # the analytic 3D pendulum model matches the nonlinear error dynamics to
    # the finite differences' own error (~1e-7 at eps = 1e-4)
    assert row(out, "3D pendulum A(t) vs finite differences")[0] < 1e-6


def test_bench_lqr_users():
    out = run("bench_lqr_users.py")
    for name, n in (("pend-scalar", 6), ("pend-vectorized", 6), ("quadload", 18)):
        assert f"{name}  (n = {n}, T = 0.5 s)" in out
    for label in ("ltvgeo", "scipy user", "scipy, equal acc."):
        row(out, label, 3, lines=3)
    # ltvgeo's rtol ladder stops at the first rtol reaching 1e-8
    assert "ltvgeo" in out and all(
        float(ln.split()[2]) <= 1e-8 for ln in out.splitlines()
        if ln.strip().startswith("ltvgeo "))
    # the breakdown of ltvgeo's time and the bound of the shared part
    assert len(row(out, "breakdown:", 3, lines=3)) == 3
    assert len(row(out, "bound on any ratio", 2, lines=3)) >= 2


def test_bench_lqr_kernels():
    pytest.importorskip("numba")
    out = run("bench_lqr_kernels.py")
    assert "pend-vectorized: fine pass of" in out
    # the numba prototypes compute the numpy kernels' results (round-off)
    for part in ("maps", "backward"):
        diff = re.search(r"difference (\S+)\)", next(
            ln for ln in out.splitlines() if ln.strip().startswith(part))).group(1)
        assert float(diff) < 1e-10
    solve = row(out, "solve", 8)
    assert all(e <= 1e-8 for e in solve[1::2])  # errors of the four solves


def test_bench_montecarlo():
    out = run("bench_montecarlo.py")
    assert "design:" in out and "100 steps of 0.002 s per trial" in out
    row(out, "loop of single simulate()", 6)
    for B in (1, 8, 32):
        n = row(out, f"monte_carlo, batch of {B}", 7)
        assert n[0] == B and 0 <= n[-1] <= B   # trials, converged
    assert row(out, "monte_carlo, 32, processes", 7)[0] == 32
    assert row(out, "rkmk45 (rtol 1e-6) over 0.2 s: single run", 4)


def test_bench_mpc():
    pytest.importorskip("osqp")
    out = run("bench_mpc.py")
    for name in ("quadload", "pendulum3d"):
        assert f"== {name}: N = 20, dt = 0.02, 1 s reference ==" in out
    nums = row(out, "osqp", 11, lines=2)
    assert nums[-2] == 0   # fallbacks
    # the sparse formulation keeps its predictions on the constraint (OSQP
    # tolerance 1e-5)
    assert row(out, "sparse+eq", 5)[-1] < 1e-4
    row(out, "setup (once): model", 4, lines=2)


def test_bench_reference():
    out = run("bench_reference.py")
    labels = ("Pendulum3D paper (VI-A)", "Pendulum3D tumbling",
              "Pendulum3D tumbling, scalar-only", "SphericalPendulum paper (VI-B)",
              "SphericalPendulum wobble", "QuadrotorLoad paper (VI-C)",
              "QuadrotorLoad figure-eight", "QuadrotorLoad waypoints (deg 9)")
    for label in labels:
        # (the tumbling label is a prefix of the scalar-only one's)
        lines = 4 if label == "Pendulum3D tumbling" else 2
        v = row(out, label, 10, lines=lines)
        # the table's error against the flat reference between the nodes:
        # certified 1e-12 relative, entries of size <= ~30 (2e-14 measured)
        assert v[8] < 1e-10
    assert "ratios in this run" in out


def test_bench_sim():
    out = run("bench_sim.py", timeout=900)
    assert "horizon T = 0.5 s; best of 1" in out
    for case in ("pendulum3d/flat", "pendulum3d/scalar"):
        assert f"{case}: gains finite_horizon_lqr" in out
    # the table the tight solutions stand on meets its certificate (1e-12)
    for x_rel in re.findall(r"x_d relative error (\S+),", out):
        assert float(x_rel) < 1e-12
    # the tight solution at rtol 1e-10 against 1e-11: its error estimate
    diffs = re.findall(r"rtol 1e-10 vs 1e-11 differ by (\S+);", out)
    assert len(diffs) == 2 and all(float(d) < 1e-7 for d in diffs)
    rows = [("pendulum3d/flat", "rkmk4 dt=0.01"),
            ("pendulum3d/flat", "rkmk853 rtol=0.0001 ref_dt=0.05"),
            ("pendulum3d/scalar", "rkmk4 dt=0.01"),
            ("pendulum3d/scalar", "rkmk853 rtol=0.0001 ref_dt=0.05"),
            ("pendulum3d/analytic", "rkmk4 dt=0.01"),
            ("pendulum3d/analytic", "rkmk853 rtol=0.0001"),
            ("batch B=2", "rkmk4 dt=0.01"), ("batch B=2", "rkmk853 rtol=0.0001")]
    for name, label in rows:
        # the measured row and its line in the summary of ratios
        row(out, f"{name:<20} {label}", 5, lines=2)
    assert "ratios (input_output_response time / simulate time), same run:" in out


def test_ctrb_accuracy():
    out = run("ctrb_accuracy.py")
    for key in ("spherical analytic", "spherical auto", "pendulum3d analytic",
                "pendulum3d auto"):
        e = row(out, key, 12)
        # blocks M_0..M_10 against exact Jet coefficients: round-off for the
        # analytic models, ~1e-12 for the automatic ones (4e-13 measured)
        assert max(e[:11]) < 1e-9
    ranks = re.findall(r": rank (\d+)/(\d+) ", out)
    # the paper's systems are controllable on N(C) along their references
    assert len(ranks) == 3 and all(a == b for a, b in ranks)


def test_taylor_accuracy():
    out = run("taylor_accuracy.py")
    for name in ("cos t", "exp t", "sin 5t", "1/(1+t^2) (poles +-i)",
                 "sqrt(2+t), t in [-1,3]", "polynomial degree 5",
                 "[cos t, sin t, t/2], t in [0,10]", "cos t, t in [100, 106]"):
        lines = 2 if name == "cos t" else 1  # (a prefix of the last label)
        e = row(out, name, 4, lines=lines)
        # orders 1-6 near round-off (the branch point of sqrt(2+t) at
        # distance 1 is the worst: 5e-13 measured), and the error estimate
        # is an upper bound of the true error (est/true >= 1)
        assert e[0] < 1e-10 and e[3] >= 1
    for order in (2, 6, 12):
        assert row(out, f"100 times, order {order:2d}, 3 components:", 2)
