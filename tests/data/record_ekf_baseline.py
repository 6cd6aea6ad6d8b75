"""Record the V-EKF's estimates that tests/test_estimation.py pins.

Run once on the commit before the filter's speed work (issue 14, "Speed");
the JSON it writes is committed. A short run of the quadrotor-load filter
(the benchmark's sensors: IMU every cycle, position and camera every fourth,
one long prediction of two steps) for each prediction method and covariance
model, and of the spherical pendulum with a full-state sensor: the estimate and
the NIS after every update, the covariance after some (``KEEP_P``).
"""
import json
import pathlib

import numpy as np

import ltvgeo as lg
from ltvgeo.estimation import (
    VariationEKF,
    body_vector,
    direction,
    full_state,
    gyroscope,
    point_position,
)
from ltvgeo.paper import paper_case

DT, CYCLES = 0.005, 24
KEEP_P = (3, 4, 10, 11, 23)  # cycles whose covariance is recorded


def quad_sensors(quad):
    L = quad.params["L"]
    return {
        "gyro": gyroscope(quad, "R", noise=0.01, rate=200.0),
        "g": body_vector(quad, "R", [0, 0, 1], noise=0.02, rate=200.0),
        "mag": body_vector(quad, "R", [np.cos(1.0), 0, -np.sin(1.0)], noise=0.03,
                           rate=200.0),
        "pos": point_position(quad, {"x_L": 1.0, "q": -L}, noise=0.02, rate=50.0),
        "cam": direction(quad, "q", noise=0.02, rate=50.0),
    }


def quad_data(quad, ekf):
    """Truth, inputs and measurements along trial 1 (seeded), and the
    filter's initial state (the truth perturbed on the manifold)."""
    case = paper_case("quadload")
    ref = case.reference
    rng = np.random.default_rng(7)
    t = DT * np.arange(CYCLES + 1)
    X, U = ref.state(t), ref.input(t)
    Y = []
    for k in range(1, CYCLES + 1):
        names = ["gyro", "g", "mag"] + (["pos", "cam"] if k % 4 == 0 else [])
        Y.append({s: ekf.sensors[s].sample(X[k], rng) for s in names})
    x0 = quad.space.project(quad.space.retract(X[0], 0.05 * rng.normal(size=18)))
    return x0, U, Y


def run_quad(quad, method, linearization):
    x0 = paper_case("quadload").reference.state(0.0)
    ekf = VariationEKF(quad, quad_sensors(quad), 0.1, x0=x0, P0=0.05, dt=DT,
                       method=method, linearization=linearization)
    x0, U, Y = quad_data(quad, ekf)
    ekf.reset(x0, 0.05**2 * np.eye(18), 0.0)
    out = {"x": [], "P": [], "nis": []}
    for k, y in enumerate(Y):
        ekf.predict(U[k], 2 * DT if k == 10 else None)  # k = 10: two steps
        out["nis"].append(ekf.update(y).nis)
        out["x"].append(ekf.x.tolist())
        if k in KEEP_P:
            out["P"].append(ekf.P.tolist())
    return out


def run_spherical():
    sp = lg.SphericalPendulum()
    rng = np.random.default_rng(11)
    x = np.r_[np.sin(0.3), 0.0, -np.cos(0.3), 0.0, 0.5, 0.0]
    x0 = sp.space.project(sp.space.retract(x, 0.1 * rng.normal(size=6)))
    ekf = VariationEKF(sp, full_state(sp, noise=0.05), 0.05, x0=x0, P0=0.1, dt=0.01)
    integ = lg.ManifoldIntegrator(sp, "rkmk4")
    out = {"x": [], "P": [], "nis": []}
    for _ in range(12):
        u = 0.1 * rng.normal(size=3)
        ekf.predict(u)
        x = integ.step(0.0, x, u, 0.01)
        out["nis"].append(ekf.update(ekf.sensors["state"].sample(x, rng)).nis)
        out["x"].append(ekf.x.tolist())
        out["P"].append(ekf.P.tolist())
    return out


def main():
    quad = lg.QuadrotorLoad()
    out = {"commit_note": "recorded before the V-EKF speed work (issue 14)"}
    for method in ("taylor2", "rkmk4"):
        for lin in ("automatic", "analytic"):
            out[f"quadload_{method}_{lin}"] = run_quad(quad, method, lin)
    out["spherical_full_state"] = run_spherical()
    p = pathlib.Path(__file__).with_name("ekf_baseline.json")
    p.write_text(json.dumps(out))
    print("wrote", p, p.stat().st_size, "bytes")


if __name__ == "__main__":
    main()
