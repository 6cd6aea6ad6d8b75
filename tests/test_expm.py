"""Tests of the near-identity exponential of the Magnus corrections
(ltvgeo.lqr._expm.expm_near_identity)."""

import math

import numpy as np
import pytest
from scipy.linalg import expm

from ltvgeo.lqr._expm import _THETA, expm_multi, expm_near_identity

EPS = np.finfo(float).eps   # 2^-52 = 2 u


def _scaled(rng, k, norms, nonnormal=False):
    """Random k x k matrices with the given Frobenius norms."""
    X = rng.normal(size=(len(norms), k, k))
    if nonnormal:   # strongly non-normal: a large strictly upper part
        X = np.triu(X, 1) + 0.1 * X
    return X * (norms / np.linalg.norm(X, axis=(1, 2)))[:, None, None]


@pytest.mark.parametrize("k", [6, 36])
@pytest.mark.parametrize("nonnormal", [False, True])
def test_matches_scipy_from_1e_8_to_1(k, nonnormal):
    # norms 1e-8 .. 1 cover every Taylor degree 1..12 and the expm_multi
    # fallback above 0.33. Tolerance 4 eps x ‖e^X‖_F: the truncation error
    # is ≤ u = eps/2 in absolute terms (degree choice) and ‖e^X‖_F ≥
    # √k e^(-‖X‖_F/√k) ≥ 1 here,
    # the rounding of the sum is about u per entry (the terms after X fall
    # off geometrically), and scipy's Padé result carries its own error of a
    # few u; measured max 1.3 eps
    rng = np.random.default_rng(k + nonnormal)
    X = _scaled(rng, k, np.logspace(-8, 0, 300), nonnormal)
    P = expm_near_identity(X)
    ref = np.stack([expm(x) for x in X])
    err = np.linalg.norm(P - ref, axis=(1, 2)) / np.linalg.norm(ref, axis=(1, 2))
    assert err.max() <= 4 * EPS, err.max() / EPS


@pytest.mark.parametrize("m", range(1, len(_THETA) + 1))
def test_degree_limit_is_sharp_on_rank_one(m):
    # X = x e1 e1ᵀ makes the Frobenius bound ‖X^j‖ ≤ ‖X‖^j an equality, so
    # exp(X)[0, 0] = e^x carries the full truncation error of degree m at
    # x = θ_m (the largest norm that uses degree m): it must stay below
    # u = eps/2, plus eps/2 for rounding the result. A θ_m twice too large
    # would leave an error ≥ 2^(m+1) x 0.83 u (≥ 3.3 eps for m ≥ 2)
    x = _THETA[m - 1] * (1.0 - 1e-12)
    tail = math.fsum(x ** j / math.factorial(j) for j in range(m + 1, m + 40))
    assert tail <= EPS / 2
    X = np.zeros((1, 5, 5))
    X[0, 0, 0] = x
    P = expm_near_identity(X)[0]
    assert abs(P[0, 0] - math.exp(x)) <= EPS * math.exp(x)
    want = np.eye(5)
    want[0, 0] = P[0, 0]
    assert np.array_equal(P, want)   # the other entries are exactly I's


def test_result_does_not_depend_on_the_batch():
    # the degree is chosen per matrix and the partial-batch products touch
    # only the matrices that still need a term: a matrix's result has the
    # same bits alone, in a shuffled batch, and in any slice of it
    rng = np.random.default_rng(3)
    norms = np.concatenate([[0.0], np.logspace(-9, 0.3, 40), _THETA * 1.01])
    X = _scaled(rng, 12, np.maximum(norms, 1e-300))
    X[0] = 0.0
    whole = expm_near_identity(X)
    alone = np.stack([expm_near_identity(x[None])[0] for x in X])
    assert np.array_equal(whole, alone)
    perm = rng.permutation(len(X))
    assert np.array_equal(expm_near_identity(X[perm]), whole[perm])
    assert np.array_equal(expm_near_identity(X[5:17]), whole[5:17])
    assert np.array_equal(whole[0], np.eye(12))
    # the input is not modified (the Taylor terms are not written into X)
    X0 = X.copy()
    expm_near_identity(X)
    assert np.array_equal(X, X0)


def test_fallback_above_the_degree_12_limit():
    # ‖X‖_F > θ_12 ≈ 0.33 goes to expm_multi unchanged (same bits), also
    # inside a batch where the other matrices take the Taylor path
    assert 0.32 < _THETA[-1] < 0.34
    rng = np.random.default_rng(4)
    big = _scaled(rng, 8, np.array([_THETA[-1] * 1.001, 0.5, 1.0, 3.0, 20.0]))
    small = _scaled(rng, 8, np.array([1e-6, 1e-2, 0.2]))
    X = np.concatenate([small[:2], big, small[2:]])
    P = expm_near_identity(X)
    assert np.array_equal(P[2:7], expm_multi(big)[0])
    ref = np.stack([expm(x) for x in X])
    err = np.linalg.norm(P - ref, axis=(1, 2)) / np.linalg.norm(ref, axis=(1, 2))
    # expm_multi's own bar in test_lqr (norm up to 20: squarings)
    assert err.max() <= 1e-12
