"""Command line: ``python -m ltvgeo demo ...`` and ``python -m ltvgeo reproduce``.

``python -m ltvgeo reproduce --out DIR [--fast]`` writes the paper's
figures 3–7 as PNG, ``reproduce.json`` (final errors and settling times
per trial, error map, horizon and parameter set, attraction fractions) and
prints the table (:func:`ltvgeo.demos.reproduce`).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np


def _demo_rigid_body(out: Path) -> dict:
    """Torque-free tumbling rigid body on SO(3): invariants after simulation."""
    import control

    from . import SO3, ManifoldSystem, ProductSpace, is_rotation

    J = np.diag([0.1006, 0.1006, 0.0127])

    def acc(t, x, u, params):
        W = x[9:12]
        return np.linalg.solve(J, u - np.cross(W, J @ W))

    body = ManifoldSystem(ProductSpace([SO3("R")]), acc, inputs=3, name="body")
    x0 = np.r_[np.eye(3).ravel(), -1.5, 0.8, 1.0]
    T = np.linspace(0.0, 10.0, 1001)
    t0 = time.perf_counter()
    resp = control.input_output_response(
        body, T, 0.0, x0, solve_ivp_kwargs=dict(rtol=1e-10, atol=1e-12)
    )
    wall = time.perf_counter() - t0
    R = resp.states[:9].T.reshape(-1, 3, 3)
    W = resp.states[9:].T
    energy = 0.5 * np.einsum("ni,ij,nj->n", W, J, W)
    return {
        "system": "torque-free rigid body (3D pendulum inertia)",
        "horizon_s": float(T[-1]),
        "simulation_wall_s": wall,
        "max_orthogonality_error": float(
            np.abs(np.swapaxes(R, 1, 2) @ R - np.eye(3)).max()
        ),
        "all_rotations": bool(np.all(is_rotation(R, tol=1e-6))),
        "energy_drift_rel": float(np.abs(energy / energy[0] - 1).max()),
    }


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m ltvgeo``."""
    parser = argparse.ArgumentParser(prog="python -m ltvgeo")
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="run the full pipeline on a paper system")
    demo.add_argument("system", choices=["pendulum3d", "spherical", "quadload"])
    demo.add_argument("--out", default="results", help="output directory")
    rep = sub.add_parser(
        "reproduce", help="reproduce the paper's figures 3-7 (PNG, reproduce.json)")
    rep.add_argument("--out", default="reproduce", help="output directory")
    rep.add_argument("--fast", action="store_true",
                     help="short horizons and coarse steps (smoke test, ~1 min)")
    args = parser.parse_args(argv)

    if args.command == "reproduce":
        from .demos import reproduce

        reproduce(args.out, fast=True if args.fast else None)
        return 0

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    summary = {"requested": args.system, **_demo_rigid_body(out)}
    width = max(len(k) for k in summary)
    for key, value in summary.items():
        shown = f"{value:.3e}" if isinstance(value, float) else value
        print(f"{key:<{width}}  {shown}")
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(f"wrote {out / 'summary.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
