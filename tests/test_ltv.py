"""Tests of ltvgeo.LTVSystem and ltvgeo.ltvsys."""

import control
import numpy as np
import pytest

from ltvgeo import LTVSystem, ltvsys

A0 = np.array([[0.0, 1.0], [-2.0, -0.3]])
B0 = np.array([[0.0], [1.0]])
TIGHT = dict(rtol=1e-12, atol=1e-13)


def rotating_A(t):
    t = np.asarray(t)
    c, s = np.cos(t), np.sin(t)
    return np.stack([np.stack([0 * t, 1 + 0 * t], -1),
                     np.stack([-1 - 0.5 * c, -0.2 * s], -1)], -2)


def test_constant_matches_statespace():
    sys = ltvsys(A0, B0, t_span=(0, 2))
    T = np.linspace(0, 2, 41)
    u = np.sin(3 * T)
    r1 = control.input_output_response(sys, T, u, [1.0, 0.0], solve_ivp_kwargs=TIGHT)
    r2 = control.input_output_response(control.ss(A0, B0, np.eye(2), 0), T, u,
                                       [1.0, 0.0], solve_ivp_kwargs=TIGHT)
    # both integrated with rtol 1e-12: agreement at the 1e-9 level
    assert np.abs(r1.states - r2.states).max() <= 1e-9


def test_vectorized_sampling_and_at():
    sys = ltvsys(rotating_A, B0, t_span=(0, 10), states=["p", "v"], inputs="f")
    t = np.linspace(0, 10, 7)
    assert sys.A(t).shape == (7, 2, 2)
    assert sys.B(t).shape == (7, 2, 1)
    assert sys.constraint(t).shape == (7, 0, 2)
    assert np.array_equal(sys.A(t)[3], rotating_A(t[3]))
    ss = sys.at(2.0)
    assert isinstance(ss, control.StateSpace)
    assert np.array_equal(ss.A, rotating_A(2.0))
    assert ss.state_labels == ["p", "v"] and ss.input_labels == ["f"]
    lin = sys.linearize([5.0, 5.0], [1.0], t=2.0)
    assert np.array_equal(lin.A, rotating_A(2.0)) and np.array_equal(lin.B, B0)


def test_nonvectorized_callable_is_accepted():
    def A(t):
        return np.array([[0.0, 1.0], [-np.cos(float(t)), 0.0]])

    sys = ltvsys(A, B0, t_span=(0, 1))
    assert sys.A(np.array([0.0, 0.5])).shape == (2, 2, 2)
    assert sys.A(0.5)[1, 0] == -np.cos(0.5)


def test_time_varying_response_matches_direct_integration():
    from scipy.integrate import solve_ivp

    sys = ltvsys(rotating_A, B0, t_span=(0, 4))
    T = np.linspace(0, 4, 41)
    r = control.input_output_response(sys, T, 0.0, [1.0, 0.0], solve_ivp_kwargs=TIGHT)
    ref = solve_ivp(lambda t, x: rotating_A(t) @ x, (0, 4), [1.0, 0.0], t_eval=T,
                    **TIGHT)
    assert np.abs(r.states - ref.y).max() <= 1e-9


def test_interconnect_accepts_ltv():
    sys = ltvsys(rotating_A, B0, t_span=(0, 4), states=["p", "v"], inputs="f",
                 name="plant")
    K = control.ss([], [], [], [[-1.0, -2.0]], inputs=["p", "v"], outputs="f",
                   name="ctrl")
    cl = control.interconnect([sys, K], inplist=[], outlist=["p", "v"])
    r = control.input_output_response(cl, np.linspace(0, 4, 21), 0, [1.0, 0.0])
    assert r.states.shape == (2, 21)
    assert abs(r.states[0, -1]) < abs(r.states[0, 0])


def test_sampled_arrays_are_interpolated():
    tp = np.linspace(0, 2, 201)
    sys = ltvsys(rotating_A(tp), np.broadcast_to(B0, (201, 2, 1)), timepts=tp)
    assert sys.t_span == (0.0, 2.0)
    t = np.array([0.123, 1.777])
    # cubic spline with h = 0.01 on a smooth function: error ~ h^4 ~ 1e-8
    assert np.abs(sys.A(t) - rotating_A(t)).max() <= 1e-8
    with pytest.raises(ValueError, match="t_span"):
        sys.A(2.5)


def test_constraint_rows():
    C = np.array([[1.0, 0.0]])
    sys = ltvsys(A0, B0, constraint=C, t_span=(0, 1))
    assert sys.nconstraint == 1
    assert np.array_equal(sys.constraint(0.3), C)
    assert "1 constraint rows" in str(sys)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(A=np.ones((2, 3)), B=B0), "square"),
        (dict(A=A0, B=np.ones((3, 1))), "rows"),
        (dict(A=A0, B=B0, constraint=np.ones((1, 3))), "columns"),
        (dict(A=np.ones((3, 2, 2)), B=B0, timepts=[0, 1]), "len"),
        (dict(A=A0, B=B0, timepts=[0, 0]), "increasing"),
        (dict(A=np.full((2, 2), np.nan), B=B0), "finite"),
        (dict(A=A0, B=B0, t_span=(1, 1)), "t0 < t1"),
        (dict(A=A0, B=B0, states=["a"]), "states"),
    ],
)
def test_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ltvsys(**kwargs)


def test_is_nonlinear_iosystem():
    sys = ltvsys(A0, B0)
    assert isinstance(sys, LTVSystem) and isinstance(sys, control.NonlinearIOSystem)


def test_tabulated_model():
    """LTVSystem.tabulate: A, B from a Chebyshev table to rtol = 1e-12 (tails
    below rtol/4 of each entry's scale; 1e-11 relative to the matrix between
    the samples), one model evaluation per sample, taylor from the source."""
    sys = ltvsys(rotating_A, lambda t: np.stack([0 * t, 1 + 0.5 * np.sin(3 * t)],
                                                -1)[..., None], t_span=(0, 4))
    tab = sys.tabulate()
    assert tab.source is sys and tab.table.basis == "chebyshev"
    t = np.linspace(0, 4, 1001)
    assert np.abs(tab.A(t) - sys.A(t)).max() <= 1e-11 * np.abs(sys.A(t)).max()
    assert np.abs(tab.B(t) - sys.B(t)).max() <= 1e-11 * np.abs(sys.B(t)).max()
    A, B, C = tab.sample(0.3)
    assert A.shape == (2, 2) and B.shape == (2, 1) and C.shape == (0, 2)
    np.testing.assert_array_equal(tab.taylor(0.3, 3)[0], sys.taylor(0.3, 3)[0])
    assert tab.table_info["evaluations"] < 500
    with pytest.raises(ValueError, match="finite t_span"):
        ltvsys(A0, B0).tabulate()
