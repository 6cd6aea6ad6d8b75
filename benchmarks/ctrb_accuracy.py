"""Accuracy of the Silverman–Meadows blocks and the numbers of docs/controllability.rst.

Run from the repository root: ``python benchmarks/ctrb_accuracy.py
[--compare DIR]`` (``DIR``: another tree, e.g. the pre-refactor commit, run
in the same session; accuracies side by side and time ratios;
``--smoke``: one reference per system and one time, for
tests/test_benchmarks.py).

1. Block accuracy per order: the blocks M_k of :func:`ltv_ctrb` along random
   spherical-pendulum and 3D-pendulum references, against blocks computed
   from exact (Jet) Taylor coefficients of A and B.
2. Ranks, singular-value ratios and invariance residuals of the three paper
   systems along several references (the docs page quotes them).
"""

import os
import sys
import time

import numpy as np

sys.path.insert(0, os.getcwd())  # the tree to measure (run from its root)

import ltvgeo.taylor as tl  # noqa: E402
from ltvgeo import variation_linearize  # noqa: E402
from ltvgeo.controllability import (  # noqa: E402
    _ctrb_blocks,
    constrained_controllability,
    ltv_ctrb,
)
from ltvgeo.systems import Pendulum3D, QuadrotorLoad, SphericalPendulum  # noqa: E402
from ltvgeo.taylor import Jet  # noqa: E402
from tests._jet_refs import (  # noqa: E402
    pendulum3d_reference,
    quadrotor_reference,
    spherical_reference,
)

E3 = np.array([0.0, 0.0, 1.0])
K = 10


def hatj(v):
    z = 0.0 * v[..., 0]
    return tl.stack([tl.stack([z, -v[..., 2], v[..., 1]], -1),
                     tl.stack([v[..., 2], z, -v[..., 0]], -1),
                     tl.stack([-v[..., 1], v[..., 0], z], -1)], -2)


def jets(ref, t):
    xc, uc = ref.taylor(np.array([t]), K)
    return Jet(np.moveaxis(xc, 1, 0)), Jet(np.moveaxis(uc, 1, 0))


def exact_spherical(p, ref, t):
    m, l, g = (p.params[k] for k in "mlg")
    x, f = jets(ref, t)
    q, w = x[..., :3], x[..., 3:]
    A = np.zeros((K + 1, 6, 6))
    B = np.zeros((K + 1, 6, 3))
    A[:, :3, :3] = hatj(w).coeffs[:, 0]
    A[:, :3, 3:] = (np.eye(3) - q[..., :, None] * q[..., None, :]).coeffs[:, 0]
    A[:, 3:, :3] = ((hatj(f - m * g * E3) @ hatj(q)) * (1 / (m * l))).coeffs[:, 0]
    B[:, 3:, :] = (hatj(q) * (1 / (m * l))).coeffs[:, 0]
    return A, B


def exact_pendulum(p, ref, t):
    J, m, rho, g = (p.params[k] for k in ("J", "m", "rho", "g"))
    Jinv = np.linalg.inv(J)
    x, _ = jets(ref, t)
    W, r3 = x[..., 9:12], x[..., 6:9]
    A = np.zeros((K + 1, 6, 6))
    B = np.zeros((K + 1, 6, 3))
    A[:, :3, :3] = (-hatj(W)).coeffs[:, 0]
    A[0, :3, 3:] = np.eye(3)
    A[:, 3:, :3] = (-m * g * (Jinv @ hatj(rho + 0 * W) @ hatj(r3))).coeffs[:, 0]
    A[:, 3:, 3:] = (Jinv @ (hatj(tl.matmul(W, J.T)) - hatj(W) @ J)).coeffs[:, 0]
    B[0, 3:] = Jinv
    return A, B


def block_accuracy(nref=5):
    rng = np.random.default_rng(0)
    worst, seconds = {}, {}
    for name, P, mkref, exact in (
            ("spherical", SphericalPendulum, spherical_reference, exact_spherical),
            ("pendulum3d", Pendulum3D, pendulum3d_reference, exact_pendulum)):
        for method in ("analytic", "auto"):
            err, spent = np.zeros(K + 1), 0.0
            for _ in range(nref):
                p = P()
                ref = mkref(p, rng, speed=rng.uniform(0.5, 3))
                ltv = variation_linearize(p, ref, method)
                t = rng.uniform(0, 2)
                Ae, Be = exact(p, ref, t)
                want = _ctrb_blocks(Ae, Be, -1)
                t0 = time.perf_counter()
                got = np.hsplit(ltv_ctrb(ltv, t, order=K, stop=False), K + 1)
                spent += time.perf_counter() - t0
                e = [np.linalg.norm(g - w) / np.linalg.norm(w)
                     for g, w in zip(got, want)]
                err = np.maximum(err, e)
            worst[f"{name} {method}"] = [float(v) for v in err]
            seconds[f"{name} {method}"] = spent / nref
    return worst, seconds


def systems_table(nref=4, times=(0.25, 1.0, 1.75)):
    rng = np.random.default_rng(1)
    cases = []
    for _ in range(nref):
        p = Pendulum3D()
        cases.append(("pendulum3d", p, pendulum3d_reference(p, rng, speed=2.0)))
    for _ in range(nref):
        p = SphericalPendulum()
        cases.append(("spherical", p, spherical_reference(p, rng, speed=2.0)))
    p = QuadrotorLoad()
    cases.append(("quadload paper", p, quadrotor_reference(p)))
    for _ in range(nref - 1):
        cases.append(("quadload random", p, quadrotor_reference(p, rng)))
    lines, total = [], 0.0
    for name, p, ref in cases:
        ltv = variation_linearize(p, ref, "analytic")
        for t in times:
            t0 = time.perf_counter()
            res = constrained_controllability(ltv, t)
            dt = time.perf_counter() - t0
            total += dt
            sv = res.singular_values
            paper = ltv_ctrb(ltv, t, sign=+1, full_output=True)
            full = ltv_ctrb(ltv, t, full_output=True, order=min(ltv.nstates - 1, 8),
                            stop=False)
            inv = max(res.invariance_relative.values(), default=0.0)
            lines.append(
                f"  {name:16s} t={t:4.2f}: rank {res.rank}/{res.dim} "
                f"orders 0..{res.ctrb.order} ratio {sv[-1] / sv[0]:.1e} "
                f"inv {inv:.0e} | unconstrained rank {full.rank}/{ltv.nstates}"
                f" (next sv {_next_sv(full):.0e}) | paper sign {paper.rank} | "
                f"{dt * 1e3:.0f} ms")
    return lines, total


def _next_sv(res):
    s = res.singular_values
    return s[res.rank] / s[0] if res.rank < len(s) else 0.0


def main():
    import argparse
    import json

    from _compare import baseline

    ap = argparse.ArgumentParser()
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--compare", metavar="DIR",
                    help="also run on another tree (e.g. the pre-refactor commit)")
    ap.add_argument("--smoke", action="store_true",
                    help="one reference per system, one time (tests)")
    args = ap.parse_args()
    nref = 1 if args.smoke else 5
    worst, seconds = block_accuracy(nref)
    lines, total = (systems_table(1, (1.0,)) if args.smoke else systems_table())
    if args.json:
        print(json.dumps(dict(worst=worst, seconds=seconds, total=total)))
        return
    base = None
    if args.compare:
        base = baseline(__file__, args.compare)
    print(f"Relative error of block M_k (worst of {nref} references), k = 0..{K}; "
          "seconds per ltv_ctrb(order=10)")
    for key, e in worst.items():
        print(f"  {key:20s} " + " ".join(f"{v:.0e}" for v in e)
              + f"  {seconds[key]:.3f} s")
        if base:
            b = base["worst"][key]
            print(f"  {'  (baseline)':20s} " + " ".join(f"{v:.0e}" for v in b)
                  + f"  {base['seconds'][key]:.3f} s: "
                  f"{base['seconds'][key] / seconds[key]:.2f}x")
    print("\nPaper systems (analytic models; ratio = sigma_min / sigma_max of the")
    print("scaled matrix; rank on N(C) for the constrained ones)")
    print("\n".join(lines))
    print(f"constrained_controllability, all cases: {total:.2f} s"
          + (f"; baseline {base['total']:.2f} s: {base['total'] / total:.2f}x"
             if base else ""))


if __name__ == "__main__":
    main()
