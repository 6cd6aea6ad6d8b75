"""Behaviour pinned across refactors: values recorded before issue 17's move.

``tests/data/pre_refactor.json`` (written by ``tests/data/record_baseline.py``
on the commit before the architecture change) holds the paper systems'
A(t), B(t), the LQR tables and closed-loop samples for every integrator and
error map. The refactored package must reproduce them.

Tolerances: the model is compared to 1e-9 relative (a change of the model
at 1e-12 moves S at that level). The recorded tables were solved at
rtol = 1e-8 and, until issue 18's quintic tables, the same grid was chosen
again, so they agreed to 1e-9. The solver now picks another grid, so the
tables are solved here at rtol = 1e-11 and compared to 1e-8, the recorded
tables' own accuracy (measured 4.7e-9 on the spherical pendulum's K; at
rtol 1e-8 on the new grid the quadrotor-load's closed-loop states moved by
3.9e-8, at 1e-11 they keep the 1e-8 bar below).
Closed-loop states to 1e-8 absolute at O(1) scale over 1–2 s of a stable
loop (round-off differences of reordered operations grow at most by the
loop's gain; measured ≤ 1e-12 after the move, except the adaptive runs,
whose step sequence can shift with a round-off change: ≤ 2e-10), inputs to
1e-8 times the largest gain row sum (u = u_d − K s).
"""
import json
import pathlib

import numpy as np
import pytest

import ltvgeo as lg
from ltvgeo.paper import paper_case

DATA = json.loads((pathlib.Path(__file__).parent / "data" / "pre_refactor.json")
                  .read_text())
#: Sign of K relative to the recorded tables (which used u = u_d + K s).
K_SIGN = -1.0
T_OF = {"pendulum3d": 2.0, "spherical": 2.0, "quadload": 1.0}
RUNS = [("rkmk4", dict(dt=2e-3)), ("rk4", dict(dt=2e-3)),
        ("rkmk853", dict(rtol=1e-8)), ("rkmk45", dict(rtol=1e-7))]


def _rel(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return np.abs(a - b).max() / max(1.0, np.abs(b).max())


_CACHE = {}


def _setup(system):
    if system not in _CACHE:
        T = T_OF[system]
        case = paper_case(system, horizon=T, params="printed")
        ltv = lg.variation_linearize(case.plant, case.reference)
        # tabulate=False: the model sampled as before the move (the default
        # table, issue 18, moves S by ~1e-15 and is tested in test_lqr.py;
        # the adaptive closed loops below amplify that to 1e-8 in u near T)
        lqr = lg.finite_horizon_lqr(ltv, case.Q, case.R, case.Qf, rtol=1e-11,
                                    tabulate=False)
        _CACHE[system] = case, ltv, lqr
    return _CACHE[system]


def _systems(slow=("quadload",)):
    return [pytest.param(s, marks=pytest.mark.slow) if s in slow else s
            for s in T_OF]


@pytest.mark.parametrize("system", _systems())
def test_model_and_lqr_tables_unchanged(system):
    case, ltv, lqr = _setup(system)
    rec = DATA[system]
    tt = np.array(rec["t"])
    assert _rel(ltv.A(tt), rec["A"]) <= 1e-9
    assert _rel(ltv.B(tt), rec["B"]) <= 1e-9
    assert _rel(lqr.S(tt), rec["S"]) <= 1e-8
    assert _rel(lqr.K(tt), K_SIGN * np.asarray(rec["K"])) <= 1e-8


@pytest.mark.parametrize("method,kw", [
    pytest.param(m, kw, marks=pytest.mark.slow) if m != "rkmk4" else (m, kw)
    for m, kw in RUNS])
@pytest.mark.parametrize("convention", ["consistent", "paper"])
@pytest.mark.parametrize("system", _systems(slow=("quadload", "spherical")))
def test_closed_loop_unchanged(system, method, kw, convention):
    case, ltv, lqr = _setup(system)
    rec = DATA[system][f"sim_{method}_{convention}"]
    tt = np.array(rec["t"])
    if method in ("rkmk853", "rkmk45"):
        kw = dict(kw, t_eval=tt)
    else:  # the recorded runs predate sub-steps: with them (the default) the
        # pendulum's last step is split and its sample at T moves by 3.7e-4
        # (consistent) / 7.5e-4 (paper), to within 4e-7 / 8e-7 of DOP853 at
        # rtol 1e-11 (the recorded ones are 3.7e-4 / 7.5e-4 from it); the
        # other samples are unchanged (tests/test_simulate_substeps.py)
        kw = dict(kw, substeps=False)
    x0 = next(iter(case.initial_states.values()))
    r = lg.simulate(case.plant, lqr, x0, method=method, convention=convention,
                    progress=False, **kw)
    idx = np.searchsorted(r.time, tt - 1e-12)
    np.testing.assert_allclose(r.time[idx], tt, rtol=0, atol=1e-12)
    assert _rel(r.states[:, idx].T, rec["x"]) <= 1e-8
    # u = u_d - K s: a state difference δx moves u by K δx, and ‖K‖ reaches
    # ~400 at the stiff end of the horizon (an adaptive run whose step
    # sequence shifts with a round-off change of the model shows it there)
    gain = max(1.0, np.abs(lqr.K(tt)).sum(axis=-1).max())
    assert _rel(r.inputs[:, idx].T, rec["u"]) <= 1e-8 * gain
