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
from ltvgeo.paper import GeodesicFeedback, paper_case


def _fast() -> bool:
    return os.environ.get("LTVGEO_FAST", "").strip() not in ("", "0", "false", "no")


def _quad_trials(case) -> dict:
    trials = dict(case.initial_states)
    x = trials["trial3"].copy()
    x[8] = -x[8]  # q0's z mirrored: the load below the quadrotor
    trials["trial3_mirrored"] = x
    return trials


class ThrustFloor:
    """``u`` of another law with the thrust clipped to ``f ≥ f_min``."""

    def __init__(self, law, f_min=0.0):
        self.law, self.f_min = law, f_min

    def __call__(self, t, x):
        u = np.array(self.law(t, x), dtype=float)
        u[..., 0] = np.maximum(u[..., 0], self.f_min)
        return u


class GainLaw:
    """``u = u_d + K(t) s`` with one of the package's error maps (callable)."""

    def __init__(self, plant, lqr, ref, convention):
        self.plant, self.lqr, self.ref, self.conv = plant, lqr, ref, convention

    def __call__(self, t, x):
        xd = self.ref.state(t)
        s = self.plant.space.error(x, np.broadcast_to(xd, np.shape(x)),
                                   convention=self.conv)
        return self.ref.input(t) + s @ self.lqr.K(t).T


def run(case, ctrl, X0, ref, dt, convention=None):
    """‖e_x(T)‖ per member; ``convention=None`` marks a callable law."""
    kw = dict(reference=ref, dt=dt, max_error=1e3, save_every=50)
    if convention is None:
        resp = ltvgeo.simulate(case.plant, ctrl, X0, vectorized=True, **kw)
    else:
        resp = ltvgeo.simulate(case.plant, ctrl, X0, convention=convention, **kw)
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
            geo = GeodesicFeedback(case.plant, lqr, ref, dt=dt)
            variants = [("consistent", lqr, "consistent"), ("paper", lqr, "paper"),
                        ("geodesic", geo, None)]
            if not params and T == horizons[0]:
                variants += [
                    ("consistent, f>=0",
                     ThrustFloor(GainLaw(case.plant, lqr, ref, "consistent")), None),
                    ("geodesic, f>=0", ThrustFloor(geo), None)]
            if fast:
                variants = [v for v in variants if v[0] in ("consistent", "geodesic")]
            for name, ctrl, conv in variants:
                ex = run(case, ctrl, X0, ref, dt, conv)
                rows.append(dict(T=T, params=params, variant=name,
                                 e_x_final=dict(zip(trials, map(float, ex)))))
                cells = "  ".join(f"{k} {v:9.2e}" for k, v in zip(trials, ex))
                print(f"T={T:4g} {json.dumps(params):<52} {name:<18} {cells}",
                      flush=True)
            print(f"  ({time.perf_counter() - tic:.0f} s)")
    return rows


if __name__ == "__main__":
    main()
