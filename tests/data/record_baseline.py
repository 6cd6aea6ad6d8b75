"""Record the pre-refactor behaviour that tests/test_regression.py pins.

Run once on the commit before the architecture change (issue 17); the JSON
it writes is committed. Gains are recorded with the sign of that commit
(u = u_d + K s); the test converts.
"""
import json
import pathlib

import numpy as np

import ltvgeo as lg
from ltvgeo.paper import paper_case


def main():
    out = {"commit_note": "recorded before the spaces/simulate/lqr refactor"}
    T_OF = {"pendulum3d": 2.0, "spherical": 2.0, "quadload": 1.0}
    for system, T in T_OF.items():
        case = paper_case(system, horizon=T)
        ltv = lg.variation_linearize(case.plant, case.reference)
        lqr = lg.finite_horizon_lqr(ltv, case.Q, case.R, case.Qf, rtol=1e-8)
        tt = np.linspace(0.0, T, 5)
        x0 = next(iter(case.initial_states.values()))
        rows = {"t": tt.tolist(), "K": lqr.K(tt).tolist(), "S": lqr.S(tt).tolist(),
                "A": ltv.A(tt).tolist(), "B": ltv.B(tt).tolist()}
        for method, kw in (("rkmk4", dict(dt=2e-3)), ("rk4", dict(dt=2e-3)),
                           ("rkmk853", dict(rtol=1e-8, t_eval=tt)),
                           ("rkmk45", dict(rtol=1e-7, t_eval=tt))):
            for conv in ("consistent", "paper"):
                r = lg.simulate(case.plant, lqr, x0, method=method, progress=False,
                                convention=conv, **kw)
                idx = np.searchsorted(r.time, tt - 1e-12)
                rows[f"sim_{method}_{conv}"] = {
                    "t": r.time[idx].tolist(), "x": r.states[:, idx].T.tolist(),
                    "u": r.inputs[:, idx].T.tolist()}
        out[system] = rows
    p = pathlib.Path(__file__).with_name("pre_refactor.json")
    p.write_text(json.dumps(out))
    print("wrote", p, p.stat().st_size, "bytes")


if __name__ == "__main__":
    main()
