"""
Why Table I's trials 2 and 3 do not converge with m_L = 0.087 kg
================================================================

With the quadrotor-load parameter set ``"printed"`` (ltvgeo's defaults,
m_Q = 0.5, m_L = 0.087, L = 1; the paper gives none) trial 1 converges,
trials 2 and 3 leave the reference under both the consistent and the
paper's error maps; with the authors' lab's m_L = 0.5 kg (set ``"lab"``,
the demo's default) all three converge. This script tests the candidate
causes one at a time, each against the same three trials (and trial 3 with
q₀'s z mirrored), and prints ‖e_x(T)‖:

* the horizon (T = 10 s, the paper's, against 20 s);
* the error map (consistent, the paper's printed maps, geodesic);
* a thrust floor f ≥ 0 (a real quadrotor cannot push; the model can);
* the unstated parameters (masses, cable length, inertia);

Nothing is tuned: each variant is a fixed alternative named in advance.
Set ``LTVGEO_FAST=1`` for a smoke test (short horizons, two variants).
"""

from __future__ import annotations

import json
import os
import time

import numpy as np

import ltvgeo
from ltvgeo.paper import paper_case


def _fast() -> bool:
    return os.environ.get("LTVGEO_FAST", "").strip() not in ("", "0", "false", "no")


def _quad_trials(case) -> dict:
    trials = dict(case.initial_states)
    x = trials["trial3"].copy()
    x[8] = -x[8]  # q0's z mirrored: the load below the quadrotor
    trials["trial3_mirrored"] = x
    return trials


#: A thrust floor f ≥ 0 (a real quadrotor cannot push): simulate's actuator
#: limits on the input (f, M).
THRUST_FLOOR = ([0.0, -np.inf, -np.inf, -np.inf], np.inf)


def run(case, lqr, X0, ref, dt, convention, limits=None):
    """‖e_x(T)‖ per member of the LQR closed loop with one error map."""
    resp = ltvgeo.simulate(case.plant, lqr, X0, reference=ref, dt=dt,
                           convention=convention, input_limits=limits,
                           max_error=1e3, save_every=50)
    return np.atleast_2d(resp.metric_norm("e_x"))[:, -1]


def main() -> list[dict]:
    fast = _fast()
    dt = 2e-3
    horizons = (3.0,) if fast else (10.0, 20.0)
    param_sets = [{}] if fast else [
        {}, {"mL": 0.2}, {"mL": 0.5}, {"mQ": 1.0}, {"L": 0.5},
        {"mQ": 1.5, "mL": 0.5, "J": (0.0347, 0.0458, 0.0977)},
    ]
    rows = []
    for T in horizons:
        for params in param_sets:
            if T != horizons[0] and params:
                continue  # the longer horizon only with the default parameters
            tic = time.perf_counter()
            case = paper_case("quadload", params="printed", horizon=T,
                              plant_params=params)
            ref, lqr = case.design()
            trials = _quad_trials(case)
            X0 = np.stack(list(trials.values()))
            variants = [("consistent", "consistent", None), ("paper", "paper", None),
                        ("geodesic", "geodesic", None)]
            if not params and T == horizons[0]:
                variants += [("consistent, f>=0", "consistent", THRUST_FLOOR),
                             ("geodesic, f>=0", "geodesic", THRUST_FLOOR)]
            if fast:
                variants = [v for v in variants if v[0] in ("consistent", "geodesic")]
            for name, conv, limits in variants:
                ex = run(case, lqr, X0, ref, dt, conv, limits)
                rows.append(dict(T=T, params=params, variant=name,
                                 e_x_final=dict(zip(trials, map(float, ex)))))
                cells = "  ".join(f"{k} {v:9.2e}" for k, v in zip(trials, ex))
                print(f"T={T:4g} {json.dumps(params):<52} {name:<18} {cells}",
                      flush=True)
            print(f"  ({time.perf_counter() - tic:.0f} s)")
    return rows


if __name__ == "__main__":
    main()
