"""Accuracy of ltvgeo.taylor.taylor_coefficients per derivative order.

For each test function the Taylor coefficients c_k = f^(k)(t)/k!, k = 1..12,
are computed at 201 times and compared with closed forms.  Printed: the max
relative error per group of orders (relative to |c_k|, or where c_k = 0 to
the geometric mean of its neighbours), and the smallest ratio of the
estimated error (full_output) to the true error.  The timing line compares
with one real evaluation of f measured in the same run.  Run from the repo
root (``--compare DIR`` also runs it on another tree, e.g. the
pre-refactor commit, in the same session):

    PYTHONPATH=. python benchmarks/taylor_accuracy.py [--compare DIR]

``--smoke`` (tests/test_benchmarks.py): every 10th time of each grid, and
100 times timed once.
"""

import math
import time

import numpy as np

from ltvgeo.taylor import taylor_coefficients

K = 13  # one more than reported, so that order 12 has two neighbours
FACT = np.array([math.factorial(k) for k in range(K + 1)], dtype=float)
KK = np.arange(K + 1)[None, :]


def cos_c(t, w=1.0, phase=0.0):
    # cos(x + k pi/2) from cos x, sin x (adding k pi/2 in floating point would
    # itself cost eps |x|)
    x = w * t[:, None] + phase
    ck = np.array([1.0, 0.0, -1.0, 0.0])[KK % 4]
    sk = np.array([0.0, 1.0, 0.0, -1.0])[KK % 4]
    return w**KK * (np.cos(x) * ck - np.sin(x) * sk) / FACT


def runge_c(t):
    # 1/(1+t^2) = Im 1/(t - i); c_k of 1/(t - i) is (-1)^k / (t - i)^(k+1)
    return (((-1.0) ** KK) / (t[:, None] - 1j) ** (KK + 1)).imag


POLY = np.array([0.5, -1.0, 2.0, 0.25, -0.75, 0.1])  # degree 5, low -> high


def poly_c(t):
    p = np.polynomial.Polynomial(POLY)
    return np.stack([p.deriv(k)(t) / FACT[k] for k in range(K + 1)], axis=1)


def load_c(t):
    lin = np.zeros((t.size, K + 1))
    lin[:, 0], lin[:, 1] = 0.5 * t, 0.5
    return np.stack([cos_c(t), cos_c(t, 1.0, -np.pi / 2), lin], axis=-1)


def sqrt_c(t):  # sqrt(2 + t), branch point at -2
    p = 0.5
    b = np.array(
        [
            math.gamma(p + 1) / (math.gamma(k + 1) * math.gamma(p - k + 1))
            for k in range(K + 1)
        ]
    )
    return b * (2 + t[:, None]) ** (p - KK)


GRID = np.linspace(-3.0, 3.0, 201)
CASES = [
    ("cos t", np.cos, GRID, cos_c),
    ("exp t", np.exp, GRID, lambda t: np.exp(t)[:, None] / FACT),
    ("sin 5t", lambda t: np.sin(5 * t), GRID, lambda t: cos_c(t, 5.0, -np.pi / 2)),
    ("1/(1+t^2) (poles +-i)", lambda t: 1 / (1 + t**2), GRID, runge_c),
    (
        "sqrt(2+t), t in [-1,3]",
        lambda t: np.sqrt(2 + t),
        np.linspace(-1, 3, 201),
        sqrt_c,
    ),
    (
        "polynomial degree 5",
        lambda t: np.polynomial.polynomial.polyval(t, POLY),
        GRID,
        poly_c,
    ),
    (
        "[cos t, sin t, t/2], t in [0,10]",
        lambda t: np.array([np.cos(t), np.sin(t), 0.5 * t]),
        np.linspace(0, 10, 201),
        load_c,
    ),
    ("cos t, t in [100, 106]", np.cos, np.linspace(100, 106, 201), cos_c),
]


def rel_errors(c, ex):
    """(M, K+1, P) -> per-order max relative error over times and components.

    Relative to max(|c_k|, sqrt(|c_(k-1) c_(k+1)|)) per component (a zero of
    f^(k) says nothing about the accuracy), or to the largest such scale over
    the components where all of it vanishes (polynomial parts).
    """
    ex = ex.reshape(c.shape)
    a = np.abs(ex)
    nb = np.zeros_like(a)
    nb[:, 1:-1] = np.sqrt(a[:, :-2] * a[:, 2:])
    own = np.maximum(a, nb)
    comp = own.max(axis=2, keepdims=True)
    den = np.where(own > 0, own, np.where(comp > 0, comp, np.inf))
    return (np.abs(c - ex) / den).max(axis=(0, 2))


def accuracy_rows(stride=1):
    groups = [(1, 6), (7, 9), (10, 12)]
    rows = []
    for name, f, t, exact in CASES:
        t = t[::stride]
        c, info = taylor_coefficients(f, t, K, full_output=True)
        c = c.reshape(t.size, K + 1, -1)
        ex = exact(t).reshape(c.shape)
        rel = rel_errors(c, ex)
        err = np.abs(c - ex)
        est = info["error"].reshape(c.shape)
        ratio = np.min(np.where(err[:, 1:] > 0,
                                est[:, 1:] / np.maximum(err[:, 1:], 1e-300), np.inf))
        rows.append(dict(name=name, groups=[float(np.max(rel[a: b + 1]))
                                            for a, b in groups], ratio=float(ratio)))
    return rows


def timing_rows(n=1000, repeat=3):
    t = np.linspace(0, 10, n)
    f = lambda t: np.array([np.cos(t), np.sin(t), 0.5 * t])  # noqa: E731
    taylor_coefficients(f, t, 2)  # warm-up
    t0 = time.perf_counter()
    for _ in range(10):
        f(t)
    base = (time.perf_counter() - t0) / 10
    rows = []
    for order in (2, 6, 12):
        best = np.inf
        for i in range(repeat):
            t0 = time.perf_counter()
            taylor_coefficients(f, t * (1 - 1e-9 * i), order)
            best = min(best, time.perf_counter() - t0)
        rows.append(dict(order=order, seconds=best, base=base, n=n))
    return rows


def main():
    import argparse
    import json

    from _compare import baseline

    ap = argparse.ArgumentParser()
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--compare", metavar="DIR")
    ap.add_argument("--smoke", action="store_true",
                    help="every 10th time, 100 times timed once (tests)")
    args = ap.parse_args()
    if args.smoke:
        acc, tim = accuracy_rows(stride=10), timing_rows(n=100, repeat=1)
    else:
        acc, tim = accuracy_rows(), timing_rows()
    if args.json:
        print(json.dumps(dict(acc=acc, tim=tim)))
        return
    base = None
    if args.compare:
        base = baseline(__file__, args.compare)
    print(f"{'function':34s}  k=1-6      k=7-9      k=10-12    est/true (min)")
    for i, r in enumerate(acc):
        print(f"{r['name']:34s}" + "".join(f"  {x:9.1e}" for x in r["groups"])
              + f"  {r['ratio']:8.2g}")
        if base:
            b = base["acc"][i]
            print(f"{'  (baseline)':34s}" + "".join(f"  {x:9.1e}" for x in b["groups"])
                  + f"  {b['ratio']:8.2g}")
    print()
    for i, r in enumerate(tim):
        line = (f"{r['n']} times, order {r['order']:2d}, 3 components: "
                f"{r['seconds'] * 1e3:6.1f} ms = {r['seconds'] / r['base']:5.0f} x one "
                "real evaluation")
        if base:
            b = base["tim"][i]
            line += (f"; baseline {b['seconds'] * 1e3:6.1f} ms: "
                     f"{b['seconds'] / r['seconds']:.2f}x")
        print(line)


if __name__ == "__main__":
    main()
