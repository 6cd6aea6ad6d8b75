"""Riccati kernels: batched numpy (ltvgeo.lqr.riccati) against numba prototypes.

Run on demand (numba needed; a few minutes, most of it compiling):

    python benchmarks/bench_lqr_kernels.py [--rounds 9]
    python benchmarks/bench_lqr_kernels.py --smoke   # 3D pendulum, 0.5 s (tests)

The record of a decision (issue 18): is a compiled kernel worth it for the
Riccati solve? Two prototypes, written as numba kernels in the style of
``ltvgeo/_jit.py`` (explicit loops, ``@`` on 2-D blocks, no ``np.linalg``):

``maps``
    :func:`ltvgeo.lqr.riccati.interval_maps` one interval at a time: the
    midpoint-centred Magnus step (two degree-16 Taylor exponentials sharing
    the powers of ``h H_m``, the same squarings), the near-identity
    exponential and the maps ``(E, Γ, W)`` (Gauss–Jordan inverse of Φ₂₂).
``backward``
    :func:`ltvgeo.lqr.riccati.backward` as the sequential recursion
    ``S_k = W + Eᵀ S (I + Γ S)⁻¹ E`` (Gaussian elimination), instead of
    numpy's vectorized odd–even reduction.

The inputs are the fine pass of ``finite_horizon_lqr`` at rtol 1e-8 on the
problems of ``bench_lqr_users.py`` (captured from a solve). Printed: the
first-call compile time (no cache), the best of ``--rounds`` interleaved
runs of each variant, the ratio numpy / numba, the largest relative
difference of the results, and the end-to-end solve with either or both
kernels patched in (model sampling included, as in ``bench_lqr_users``).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np
from numba import njit

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_lqr_users as users  # noqa: E402

import ltvgeo as lg  # noqa: E402
from ltvgeo.lqr import _expm, riccati  # noqa: E402

warnings.simplefilter("ignore")

SQ15 = math.sqrt(15.0)
TAYLOR = _expm._TAYLOR
LOG2_TAIL = _expm._LOG2_TAIL
THETA = _expm._THETA


# ----------------------------------------------------------------------
# numba prototypes
# ----------------------------------------------------------------------
@njit(nogil=True)
def _fro2(X):
    s = 0.0
    for i in range(X.shape[0]):
        for j in range(X.shape[1]):
            s += X[i, j] * X[i, j]
    return s


@njit(nogil=True)
def _logaddexp2(a, b):
    m = max(a, b)
    if m == -np.inf:
        return m
    return m + math.log2(2.0 ** (a - m) + 2.0 ** (b - m))


@njit(nogil=True)
def _squarings(ln, alpha):
    la = math.log2(abs(alpha))
    for s in range(65):
        tail = _logaddexp2(_logaddexp2(ln[0] + (la - s) + LOG2_TAIL[0],
                                       ln[1] + 2 * (la - s) + LOG2_TAIL[1]),
                           ln[2] + 3 * (la - s) + LOG2_TAIL[2])
        if 4.0 * (ln[3] + 4.0 * (la - s)) + tail <= -53.0:
            return s
    return 64


@njit(nogil=True)
def _taylor16(X, X2, X3, X4, alpha, s):
    k = X.shape[0]
    f = alpha * 2.0 ** (-s)
    f2 = f * f
    f3 = f2 * f
    Y4 = X4 * (f2 * f2)
    P = TAYLOR[16] * Y4 + (TAYLOR[13] * f) * X + (TAYLOR[14] * f2) * X2 \
        + (TAYLOR[15] * f3) * X3
    for i in range(k):
        P[i, i] += TAYLOR[12]
    for j in (2, 1, 0):
        B = (TAYLOR[4 * j + 1] * f) * X + (TAYLOR[4 * j + 2] * f2) * X2 \
            + (TAYLOR[4 * j + 3] * f3) * X3
        for i in range(k):
            B[i, i] += TAYLOR[4 * j]
        P = B + P @ Y4
    for _ in range(s):
        P = P @ P
    return P


@njit(nogil=True)
def _sinv(X):
    n = X.shape[0] // 2
    out = np.empty_like(X)
    for i in range(n):
        for j in range(n):
            out[i, j] = X[n + j, n + i]
            out[i, n + j] = -X[j, n + i]
            out[n + i, j] = -X[n + j, i]
            out[n + i, n + j] = X[j, i]
    return out


@njit(nogil=True)
def _ham(A, G, Q, h):
    n = A.shape[0]
    H = np.empty((2 * n, 2 * n))
    for i in range(n):
        for j in range(n):
            H[i, j] = h * A[i, j]
            H[i, n + j] = -h * G[i, j]
            H[n + i, j] = -h * Q[i, j]
            H[n + i, n + j] = -h * A[j, i]
    return H


@njit(nogil=True)
def _near_identity(X):
    k = X.shape[0]
    deg = np.searchsorted(THETA, math.sqrt(_fro2(X))) + 1
    P = X.copy()
    for i in range(k):
        P[i, i] += 1.0
    term = X
    for m in range(2, deg + 1):
        term = (term @ X) * (1.0 / m)
        P += term
    return P  # (the prototype skips the degree > 12 fallback: not reached)


@njit(nogil=True)
def _solve(M, B):
    """M⁻¹ B by Gaussian elimination with partial pivoting."""
    n, m = M.shape[0], B.shape[1]
    a = M.copy()
    b = B.copy()
    for c in range(n):
        p = c
        for r in range(c + 1, n):
            if abs(a[r, c]) > abs(a[p, c]):
                p = r
        for j in range(n):
            a[c, j], a[p, j] = a[p, j], a[c, j]
        for j in range(m):
            b[c, j], b[p, j] = b[p, j], b[c, j]
        for r in range(c + 1, n):
            f = a[r, c] / a[c, c]
            for j in range(c + 1, n):
                a[r, j] -= f * a[c, j]
            for j in range(m):
                b[r, j] -= f * b[c, j]
    for c in range(n - 1, -1, -1):
        for j in range(m):
            s = b[c, j]
            for k in range(c + 1, n):
                s -= a[c, k] * b[k, j]
            b[c, j] = s / a[c, c]
    return b


@njit(nogil=True)
def maps_kernel(h, A3, G3, Q, E, Gm, W):
    """riccati.interval_maps, one interval at a time."""
    n = Q.shape[0]
    zero = np.zeros((n, n))
    ln = np.empty(4)
    a = SQ15 / 10.0
    for i in range(h.shape[0]):
        X = _ham(A3[i, 1], G3[i, 1], Q, h[i])
        X2 = X @ X
        X3 = X2 @ X
        X4 = X2 @ X2
        ln[0] = 0.5 * math.log2(_fro2(X))
        ln[1] = 0.5 * math.log2(_fro2(X2))
        ln[2] = 0.5 * math.log2(_fro2(X3))
        ln[3] = 0.5 * math.log2(_fro2(X4))
        Ea = _taylor16(X, X2, X3, X4, a, _squarings(ln, a))
        Eh = _taylor16(X, X2, X3, X4, 0.5, _squarings(ln, 0.5))
        Eai = _sinv(Ea)
        K1 = Ea @ _ham(A3[i, 0] - A3[i, 1], G3[i, 0] - G3[i, 1], zero, 1.0) @ Eai
        K3 = Eai @ _ham(A3[i, 2] - A3[i, 1], G3[i, 2] - G3[i, 1], zero, 1.0) @ Ea
        a2 = (SQ15 / 3.0) * h[i] * (K3 - K1)
        a3 = (10.0 / 3.0) * h[i] * (K3 + K1)
        Phi = Eh @ _near_identity(a3 / 12.0 + (a2 @ a3 - a3 @ a2) / 240.0) @ Eh
        P22i = _solve(Phi[n:, n:].copy(), np.eye(n))
        E[i] = P22i.T
        g = -Phi[:n, n:].copy() @ P22i
        w = -P22i @ Phi[n:, :n].copy()
        Gm[i] = 0.5 * (g + g.T)
        W[i] = 0.5 * (w + w.T)


@njit(nogil=True)
def backward_kernel(E, G, W, Sf, S):
    """riccati.backward as the sequential recursion."""
    N, n = E.shape[0], Sf.shape[0]
    S[N] = Sf
    eye = np.eye(n)
    for k in range(N - 1, -1, -1):
        s = S[k + 1].copy()
        Y = W[k] + E[k].T @ (s @ _solve(eye + G[k] @ s, E[k]))
        S[k] = 0.5 * (Y + Y.T)


def maps_numba(h, A3, G3, Q, progress=None):
    E, G, W = (np.empty((len(h),) + Q.shape) for _ in range(3))
    maps_kernel(h, A3, G3, Q, E, G, W)
    return E, G, W


def backward_numba(E, G, W, Sf):
    S = np.empty((len(E) + 1,) + Sf.shape)
    backward_kernel(E, G, W, Sf, S)
    return S


# ----------------------------------------------------------------------
# measurement
# ----------------------------------------------------------------------
def fine_pass(name):
    """(problem, inputs of the fine pass's interval_maps) at rtol 1e-8."""
    plant, make_ref, Q, R, Qf = users.problems()[name]
    seen = []
    orig = riccati.interval_maps

    def capture(h, A3, G3, Qb, progress=None):
        seen.append((h, A3, G3, Qb))
        return orig(h, A3, G3, Qb, progress)

    riccati.interval_maps = capture
    try:
        users.run_ltvgeo(plant, make_ref, Q, R, Qf, 1e-8)
    finally:
        riccati.interval_maps = orig
    return (plant, make_ref, Q, R, Qf), seen[0]


def race(variants, rounds):
    """Best of ``rounds`` interleaved runs: ({name: seconds}, {name: result})."""
    best, out = dict.fromkeys(variants, np.inf), {}
    for _ in range(rounds):
        for k, f in variants.items():
            t = time.perf_counter()
            out[k] = f()
            best[k] = min(best[k], time.perf_counter() - t)
    return best, out


def reldiff(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return float(np.max(np.linalg.norm(a - b, axis=(-2, -1))
                        / np.linalg.norm(b, axis=(-2, -1))))


def measure(name, rounds, solve_rounds=None):
    """Print the kernel and end-to-end comparisons on one problem."""
    prob, (h, A3, G3, Q) = fine_pass(name)
    t = time.perf_counter()
    maps_numba(h[:2], A3[:2], G3[:2], Q)
    t_maps = time.perf_counter() - t
    E, G, W = riccati.interval_maps(h, A3, G3, Q)
    t = time.perf_counter()
    backward_numba(E[:2], G[:2], W[:2], Q)
    t_back = time.perf_counter() - t
    N = len(h)
    print(f"\n{name}: fine pass of {N} intervals, 2n = {2 * Q.shape[0]} "
          f"(compile: maps {t_maps:.1f} s, backward {t_back:.1f} s)")
    tm, om = race({"numpy": lambda: riccati.interval_maps(h, A3, G3, Q),
                   "numba": lambda: maps_numba(h, A3, G3, Q)}, rounds)
    d = max(reldiff(a, b) for a, b in zip(om["numba"], om["numpy"]))
    print(f"  maps      numpy {tm['numpy'] * 1e3:7.1f} ms  numba "
          f"{tm['numba'] * 1e3:7.1f} ms  ratio {tm['numpy'] / tm['numba']:4.2f}  "
          f"({tm['numpy'] / N * 1e6:.0f} vs {tm['numba'] / N * 1e6:.0f} µs per "
          f"interval; difference {d:.0e})")
    tb, ob = race({"numpy": lambda: riccati.backward(E, G, W, Q),
                   "numba": lambda: backward_numba(E, G, W, Q)}, rounds)
    print(f"  backward  numpy {tb['numpy'] * 1e3:7.1f} ms  numba "
          f"{tb['numba'] * 1e3:7.1f} ms  ratio {tb['numpy'] / tb['numba']:4.2f}  "
          f"(difference {reldiff(ob['numba'], ob['numpy']):.0e})")
    orig = (riccati.interval_maps, riccati.backward)
    patches = {"numpy": orig, "numba maps": (maps_numba, orig[1]),
               "numba backward": (orig[0], backward_numba),
               "numba both": (maps_numba, backward_numba)}

    def solve(p):
        riccati.interval_maps, riccati.backward = p
        try:
            return users.run_ltvgeo(*prob, 1e-8)
        finally:
            riccati.interval_maps, riccati.backward = orig

    ltv = lg.variation_linearize(prob[0], prob[1]())
    te = users.eval_times(*ltv.t_span)
    Sref = lg.finite_horizon_lqr(ltv, *prob[2:], rtol=1e-12, progress=False).S(te)
    ts, os_ = race({k: lambda p=p: solve(p) for k, p in patches.items()},
                   max(3, rounds // 2) if solve_rounds is None else solve_rounds)
    print("  solve    " + "  ".join(
        f"{k} {ts[k]:.3f} s (x{ts['numpy'] / ts[k]:.2f}, error "
        f"{users.relerr(os_[k](te), Sref):.1e})" for k in patches))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=9)
    ap.add_argument("--smoke", action="store_true",
                    help="the 3D pendulum on 0.5 s, one round (tests; the "
                         "compilation still takes its time)")
    args = ap.parse_args(argv)
    if args.smoke:
        users.smoke()
        measure("pend-vectorized", 1, 1)
        return
    for name in ("quadload", "pend-vectorized"):
        measure(name, args.rounds)


if __name__ == "__main__":
    main()
