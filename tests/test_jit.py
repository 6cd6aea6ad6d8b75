"""The compiled-kernel wrapper (ltvgeo._jit)."""

import numpy as np

from ltvgeo import _jit


@_jit.njit
def _axpy(a, x, y):
    out = np.empty_like(x)
    for i in range(x.shape[0]):
        out[i] = a * x[i] + y[i]
    return out


def test_kernel_matches_its_python_original():
    # the same IEEE operations in the same order: equal to the last bit
    x, y = np.arange(5.0), np.linspace(-1.0, 1.0, 5)
    np.testing.assert_array_equal(_axpy(0.3, x, y), _axpy.py_func(0.3, x, y))
    np.testing.assert_array_equal(_axpy(0.3, x, y), 0.3 * x + y)


def test_enabled_reports_compilation():
    # a compiled kernel is a numba dispatcher, a disabled one the function
    assert _jit.ENABLED == (_axpy is not _axpy.py_func)
