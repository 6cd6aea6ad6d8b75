"""Accuracy of ltvgeo.taylor.taylor_coefficients per derivative order.

Prints, for each test function, the relative error of the Taylor coefficients
c_k = f^(k)(t)/k! (k = 1..12) against closed forms, and the ratio of the
estimated error (full_output) to the true error.  Run from the repo root:

    python benchmarks/taylor_accuracy.py
"""

import math
import time

import numpy as np

from ltvgeo.taylor import taylor_coefficients

K = 12
FACT = np.array([math.factorial(k) for k in range(K + 1)], dtype=float)


def exact_cos(t, w=1.0, phase=0.0):
    k = np.arange(K + 1)
    return w**k * np.cos(w * t + phase + k * np.pi / 2) / FACT


def exact_runge(t):
    # 1/(1+t^2) = Im(1/(t - i)) ; c_k of 1/(t-i) is (-1)^k/(t-i)^(k+1)
    k = np.arange(K + 1)
    return (((-1.0) ** k) / (t - 1j) ** (k + 1)).imag


POLY = np.array([0.5, -1.0, 2.0, 0.25, -0.75, 0.1])  # degree 5, low->high


def exact_poly(t):
    p = np.polynomial.Polynomial(POLY)
    return np.array([p.deriv(k)(t) / FACT[k] for k in range(K + 1)])


CASES = [
    ("cos t, t=0.3", np.cos, 0.3, lambda t: exact_cos(t)),
    ("exp t, t=0.3", np.exp, 0.3, lambda t: np.exp(t) / FACT),
    ("sin 5t, t=0.3", lambda t: np.sin(5 * t), 0.3,
     lambda t: exact_cos(t, 5.0, -np.pi / 2)),
    ("1/(1+t^2), t=0", lambda t: 1 / (1 + t**2), 0.0, exact_runge),
    ("1/(1+t^2), t=0.7", lambda t: 1 / (1 + t**2), 0.7, exact_runge),
    ("poly deg 5, t=0.3", lambda t: np.polynomial.polynomial.polyval(t, POLY),
     0.3, exact_poly),
    ("[cos t, sin t, t/2], t=7",
     lambda t: np.array([np.cos(t), np.sin(t), 0.5 * t]), 7.0,
     lambda t: np.stack([exact_cos(t), exact_cos(t, 1.0, -np.pi / 2),
                         np.r_[0.5 * t, 0.5, np.zeros(K - 1)]], axis=-1)),
    ("cos t, t=100", np.cos, 100.0, lambda t: exact_cos(t)),
]


def measure(f, t, exact):
    c, info = taylor_coefficients(f, t, K, full_output=True)
    ex = exact(t)
    c = c.reshape(K + 1, -1)
    ex = ex.reshape(K + 1, -1)
    err = np.abs(c - ex)
    nz = np.abs(ex) > 0
    rel = np.where(nz, err / np.where(nz, np.abs(ex), 1.0), np.nan)
    zero_err = np.where(nz, np.nan, err)  # absolute error of exact zeros
    est = info["error"].reshape(K + 1, -1)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(err > 0, est / err, np.inf)
    return rel, zero_err, ratio


def main():
    groups = [(1, 6), (7, 9), (10, 12)]
    print(f"{'function':28s}" + "".join(f"  k={a}-{b:<6d}" for a, b in groups)
          + "  exact-zero abs err   min est/true")
    for name, f, t, exact in CASES:
        rel, zero_err, ratio = measure(f, t, exact)
        cols = []
        for a, b in groups:
            r = rel[a : b + 1]
            cols.append(np.nanmax(r) if np.isfinite(r).any() else np.nan)
        z = np.nanmax(zero_err[1:]) if np.isfinite(zero_err[1:]).any() else np.nan
        print(f"{name:28s}" + "".join(f"  {c:10.1e}" for c in cols)
              + f"  {z:10.1e}       {np.min(ratio[1:]):8.2g}")
    t = np.linspace(0, 10, 1000)
    f = lambda t: np.array([np.cos(t), np.sin(t), 0.5 * t])  # noqa: E731
    t0 = time.perf_counter()
    taylor_coefficients(f, t, 12)
    dt = time.perf_counter() - t0
    t0 = time.perf_counter()
    f(t)
    base = time.perf_counter() - t0
    print(f"1000 times x order 12 x 3 components: {dt * 1e3:.1f} ms "
          f"({dt / base:.0f}x one real evaluation of f on the 1000 times)")


if __name__ == "__main__":
    main()
