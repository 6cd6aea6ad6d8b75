"""Benchmark: ``ltvgeo.simulate`` vs ``control.input_output_response``.

The same closed loop (plant, controller u = u_d(t) + K(t) e(x, x_d(t)),
reference) is integrated both ways; both final states are compared against
a tight solution (``solve_ivp`` DOP853, rtol 1e-12, in the embedding), and
python-control's tolerance is chosen as the loosest one of a ladder that is
at least as accurate as ``simulate`` at its step size ("equal accuracy").
Wall times and their ratio are printed in the same run.

Cases
-----
1. ``pendulum3d/flat``: the 3D pendulum with its flat-output
   :class:`ltvgeo.Reference` (derivatives by the package), gains K(t) from
   ``finite_horizon_lqr`` when available, else a spline-tabulated
   time-varying PD gain. ``simulate`` evaluates the reference and the gains
   once at all stage times; python-control at every right-hand-side call.
2. ``pendulum3d/analytic``: the same loop with a closed-form reference
   (cheap to evaluate; the integrators' own overhead dominates).
3. ``batch``: B initial conditions of case 2, one vectorized ``simulate``
   call against B ``input_output_response`` calls.

Run ``python benchmarks/bench_sim.py [--quick]`` from the repository root.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import control
import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ltvgeo import Pendulum3D, Reference, so3_exp  # noqa: E402
from ltvgeo.simulate import simulate  # noqa: E402

W_D = np.array([0.0, 0.0, 1.5])  # spin of the inverted reference (paper VI-A)


def R_d(t):
    c, s, z = np.cos(1.5 * t), np.sin(1.5 * t), 0 * t
    return np.array([[c, -s, z], [s, c, z], [z, z, 1 + z]])


def analytic_reference(plant, T):
    """Same reference as the flat one, in closed form (u_d ≡ 0: errata 9)."""
    def state(t):
        t = np.asarray(t, float)
        R = so3_exp(t[..., None] * W_D)
        return np.concatenate([R.reshape(t.shape + (9,)),
                               np.broadcast_to(W_D, t.shape + (3,))], axis=-1)

    return Reference(state, lambda t: np.zeros(np.shape(t) + (3,)), (0.0, T))


class GainTable:
    """K(t) tabulated on a grid and splined (what an LQR gain table costs)."""

    def __init__(self, reference, T):
        tp = np.linspace(0.0, T, 201)
        K0 = -np.hstack([3.0 * np.eye(3), 1.0 * np.eye(3)])
        K = K0 * (1 + 0.2 * np.sin(tp))[:, None, None]
        self._sp = CubicSpline(tp, K, axis=0)
        self.reference = reference
        self.timepts = tp

    def K(self, t):
        return self._sp(np.asarray(t, float))


def make_gains(plant, reference, T):
    try:
        from ltvgeo import finite_horizon_lqr, variation_linearize
    except ImportError:
        return GainTable(reference, T), "spline-tabulated PD gain"
    ltv = variation_linearize(plant, reference)
    lqr = finite_horizon_lqr(ltv, np.eye(6), 0.1 * np.eye(3), np.eye(6))
    return lqr, "finite_horizon_lqr"


def closed_loop(plant, gains, reference):
    """The python-control closed loop (same law as FiniteHorizonLQR.controller)."""
    space = plant.space

    def out(t, x, u, params):
        s = space.error(np.asarray(u, float), reference.state(t))
        return reference.input(t) + gains.K(t) @ s

    ctrl = control.nlsys(None, out, inputs=plant.state_labels,
                         outputs=plant.input_labels, name="ctrl")
    return control.interconnect([plant, ctrl], inputs=[],
                                outputs=plant.state_labels, name="cl")


def tight_solution(plant, gains, reference, x0, T):
    space = plant.space

    def rhs(t, x):
        u = reference.input(t) + gains.K(t) @ space.error(x, reference.state(t))
        return plant.vector_field(t, x, u)

    sol = solve_ivp(rhs, (0.0, T), x0, method="DOP853", rtol=1e-12, atol=1e-13)
    return sol.y[:, -1]


def timed(fn, repeat=1):
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def initial_states(plant, reference, B, seed=0):
    rng = np.random.default_rng(seed)
    s = np.zeros((B, 6))
    s[:, :3] = rng.normal(size=(B, 3)) * 0.3
    s[:, 3:] = rng.normal(size=(B, 3)) * 0.3
    return plant.space.retract(reference.state(0.0), s)


def compare(name, plant, gains, reference, x0, T, dt, rtols, repeat):
    x_true = tight_solution(plant, gains, reference, x0, T)
    t_sim, r = timed(lambda: simulate(plant, gains, x0, (0.0, T), reference=reference,
                                      dt=dt), repeat)
    e_sim = np.abs(r.states[:, -1] - x_true).max()
    cl = closed_loop(plant, gains, reference)
    t_ct = e_ct = rtol_used = None
    for rtol in rtols:  # loosest tolerance at least as accurate as simulate
        t_c, rc = timed(lambda rtol=rtol: control.input_output_response(
            cl, [0.0, T], X0=x0, solve_ivp_method="RK45",
            solve_ivp_kwargs=dict(rtol=rtol, atol=rtol * 1e-2)), 1)
        e_c = np.abs(rc.states[:, -1] - x_true).max()
        t_ct, e_ct, rtol_used = t_c, e_c, rtol
        if e_c <= e_sim:
            break
    print(f"{name:<22} simulate dt={dt:<6g} {t_sim:8.3f} s  err {e_sim:8.1e} | "
          f"input_output_response RK45 rtol={rtol_used:<6g} {t_ct:8.3f} s  "
          f"err {e_ct:8.1e} | ratio {t_ct / t_sim:6.1f}x")
    return t_ct / t_sim, rtol_used


def compare_batch(plant, gains, reference, X0, T, dt, rtol):
    t_sim, rb = timed(lambda: simulate(plant, gains, X0, (0.0, T), reference=reference,
                                       dt=dt))
    cl = closed_loop(plant, gains, reference)

    def loop():
        return [control.input_output_response(
            cl, [0.0, T], X0=x0, solve_ivp_method="RK45",
            solve_ivp_kwargs=dict(rtol=rtol, atol=rtol * 1e-2)).states[:, -1]
            for x0 in X0]

    t_ct, xs = timed(loop)
    diff = np.abs(np.array(xs).T - rb.states[:, :, -1]).max()
    print(f"{'batch B=' + str(len(X0)):<22} simulate dt={dt:<6g} {t_sim:8.3f} s  "
          f"| {len(X0)} x input_output_response rtol={rtol:g} {t_ct:8.3f} s  "
          f"(max diff {diff:.1e}) | ratio {t_ct / t_sim:6.1f}x")
    return t_ct / t_sim


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter horizon")
    args = ap.parse_args(argv)
    T = 2.0 if args.quick else 5.0
    B = 8 if args.quick else 32
    repeat = 1 if args.quick else 2
    plant = Pendulum3D()
    flat = plant.reference(R_d, (0.0, T))
    analytic = analytic_reference(plant, T)
    x0 = initial_states(plant, analytic, 1)[0]
    rtols = [1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11]

    print(f"python-control {control.__version__}, numpy {np.__version__}; "
          f"horizon T = {T:g} s")
    g_flat, how = make_gains(plant, flat, T)
    print(f"gains: {how}")
    ratios = {}
    ratios["flat"], _ = compare("pendulum3d/flat", plant, g_flat, flat, x0, T, 0.02,
                                rtols, repeat)
    g_an = GainTable(analytic, T) if how != "finite_horizon_lqr" else g_flat
    for dt in (0.05, 0.02, 0.01):
        ratios[f"analytic dt={dt:g}"], rtol = compare(
            "pendulum3d/analytic", plant, g_an, analytic, x0, T, dt, rtols, repeat)
        if dt == 0.02:
            rtol_batch = rtol
    X0 = initial_states(plant, analytic, B, seed=1)
    ratios["batch"] = compare_batch(plant, g_an, analytic, X0, T, 0.02, rtol_batch)
    print("ratios (input_output_response time / simulate time): "
          + ", ".join(f"{k} {v:.1f}x" for k, v in ratios.items()))


if __name__ == "__main__":
    main()
