"""The filter's tabulated space maps (ltvgeo.estimation._cache).

Each map of degree ≤ 2 is evaluated from its table's nonzero entries by a
compiled kernel; it is checked against the map itself, against the kernel's
Python original and against the dense product of the whole table (the
evaluation it replaced).
"""

import numpy as np
import pytest

from ltvgeo import S1, S2, SO3, Euclidean, ProductSpace
from ltvgeo.estimation import _cache
from ltvgeo.estimation._cache import QuadraticMap, SpaceMaps

EPS = np.finfo(float).eps
SPACES = {
    "quadload": ProductSpace([Euclidean("x_L", velocity="v_L"), S2("q"), SO3("R")]),
    "chain": ProductSpace([Euclidean("x", dim=2), S2("q1"), S2("q2"), S1("z")]),
    "so3": ProductSpace([SO3("R")]),
}


def _dense(qm, x):
    """``(1, x, x_a x_b) @ table``: the whole table, zeros included."""
    table = np.zeros((qm._terms[0].max() + 1, qm._size))
    table[tuple(qm._terms)] = qm._coef
    pairs = x[qm._pairs[0]] * x[qm._pairs[1]]
    mono = np.concatenate([[1.0], x, pairs])[:len(table)]
    return mono @ table


@pytest.mark.parametrize("name", sorted(SPACES))
def test_tabulated_maps_equal_the_space_maps(name, rng):
    # The tables' coefficients are 0 and ±1 and each output sums at most a
    # few products of two entries, so the tabulated value differs from the
    # space's own map by a few roundings of O(|x|²) terms: 8 eps of the
    # squared state scale. The compiled kernel and its Python original do
    # the same operations in the same order (equal to the bit); the dense
    # product adds the same terms and exact zeros (BLAS may order the
    # nonzero terms differently: 4 eps of the scale).
    space = SPACES[name]
    maps = SpaceMaps(space)
    assert maps._all is not None and maps._all.tabulated
    E = np.eye(space.nerror)
    for x in 2 * rng.normal(size=(5, space.nstates)):
        D, K, C = maps.at(x)
        scale = max(1.0, np.abs(x).max()) ** 2
        want = (space.tangent(x[None, None], E, check=False)[0],
                space.linear_kinematics(x), space.constraint(x, check=False))
        for got, ref in zip((D, K, C), want):
            assert got.shape == ref.shape
            assert np.abs(got - ref).max(initial=0.0) <= 8 * EPS * scale
        qm = maps._all
        out = np.empty(qm._size)
        _cache._polynomial.py_func(x, qm._pairs, qm._terms, qm._coef, out)
        assert np.array_equal(qm(x), out)
        assert np.abs(qm(x) - _dense(qm, x)).max() <= 4 * EPS * scale


def test_fresh_arrays_and_a_map_of_higher_degree(rng):
    # at() returns new arrays each time (the filter keeps and edits them);
    # a map that is not a polynomial of degree ≤ 2 is not tabulated and is
    # called directly
    maps = SpaceMaps(SPACES["so3"])
    x = rng.normal(size=12)
    a, b = maps.at(x), maps.at(x)
    assert all(np.array_equal(u, v) and u is not v and not np.shares_memory(u, v)
               for u, v in zip(a, b))
    # other dtypes and layouts: a complex state gets the map's own values, a
    # strided one the kernel's (the same entries: equal to the bit)
    xc = x + 1e-3j * rng.normal(size=12)
    want = SPACES["so3"].linear_kinematics(xc)
    np.testing.assert_array_equal(maps.kinematics(xc), want)
    strided = np.repeat(x, 2)[::2]
    assert all(np.array_equal(u, v) for u, v in zip(maps.at(strided), a))
    cubic = QuadraticMap(lambda X: X[:, :2] ** 3, 4)
    assert not cubic.tabulated
    np.testing.assert_array_equal(cubic(x[:4]), x[:2] ** 3)
    quad = QuadraticMap(lambda X: np.stack([X[:, 0] * X[:, 3] - 2.5, X[:, 1]], -1), 4)
    assert quad.tabulated
    # 2.5 and the products are exact in binary at these points
    np.testing.assert_array_equal(quad(np.array([1.5, -2.0, 0.0, 4.0])), [3.5, -2.0])
