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
    """K(t) tabulated on a grid and splined (what an LQR gain table costs).

    A PD gain scaled by the inertia, K = -J [25 I, 10 I] (1 + 0.2 sin t):
    the same closed-loop bandwidth about every axis, so the loop is not
    stiff (an unscaled gain on the thin pendulum's J₃ = 0.0127 would be).
    """

    def __init__(self, reference, T, J=None):
        J = Pendulum3D().params["J"] if J is None else J
        tp = np.linspace(0.0, T, 201)
        K0 = -np.hstack([25.0 * J, 10.0 * J])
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


def tight_solution(plant, make, x0, T, tsample):
    gains, reference = make()
    space = plant.space

    def rhs(t, x):
        u = reference.input(t) + gains.K(t) @ space.error(x, reference.state(t))
        return plant.vector_field(t, x, u)

    sol = solve_ivp(rhs, (0.0, T), x0, method="DOP853", rtol=1e-12, atol=1e-13,
                    t_eval=tsample)
    return sol.y


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def initial_states(plant, reference, B, seed=0):
    rng = np.random.default_rng(seed)
    s = np.zeros((B, 6))
    s[:, :3] = rng.normal(size=(B, 3)) * 0.3
    s[:, 3:] = rng.normal(size=(B, 3)) * 0.3
    return plant.space.retract(reference.state(0.0), s)


def _on(time_grid, tsample):
    return np.searchsorted(time_grid, tsample - 1e-9)


def compare(name, plant, make, x0, T, dt, rtols):
    """Time both integrators; accuracy = max state error over the sample
    times against DOP853."""
    tsample = np.linspace(0.0, T, int(round(T / 0.1)) + 1)
    x_true = tight_solution(plant, make, x0, T, tsample)

    def run_sim():
        gains, reference = make()
        return simulate(plant, gains, x0, (0.0, T), reference=reference, dt=dt)

    t_sim, r = timed(run_sim)
    if r.diverged:
        print(f"{name:<22} simulate dt={dt:<6g} numerically unstable at this step "
              f"({r.diverged_cause}); skipped")
        return None, None
    e_sim = np.abs(r.states[:, _on(r.time, tsample)] - x_true).max()
    t_ct = e_ct = rtol_used = None
    for rtol in rtols:  # loosest tolerance at least as accurate as simulate
        def run_ct(rtol=rtol):
            gains, reference = make()
            cl = closed_loop(plant, gains, reference)
            return control.input_output_response(
                cl, tsample, X0=x0, solve_ivp_method="RK45",
                solve_ivp_kwargs=dict(rtol=rtol, atol=rtol * 1e-2))

        t_c, rc = timed(run_ct)
        e_c = np.abs(rc.states - x_true).max()
        t_ct, e_ct, rtol_used = t_c, e_c, rtol
        if e_c <= e_sim:
            break
    print(f"{name:<22} simulate dt={dt:<6g} {t_sim:8.3f} s  err {e_sim:8.1e} | "
          f"input_output_response RK45 rtol={rtol_used:<6g} {t_ct:8.3f} s  "
          f"err {e_ct:8.1e} | ratio {t_ct / t_sim:6.1f}x")
    return t_ct / t_sim, rtol_used


def compare_batch(plant, make, X0, T, dt, rtol):
    gains, reference = make()
    t_sim, rb = timed(lambda: simulate(plant, gains, X0, (0.0, T),
                                       reference=reference, dt=dt))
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
    plant = Pendulum3D()
    x0 = initial_states(plant, analytic_reference(plant, T), 1)[0]
    rtols = [1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11]
    print(f"python-control {control.__version__}, numpy {np.__version__}; "
          f"horizon T = {T:g} s")

    flat_ref = plant.reference(R_d, (0.0, T))
    flat_gains = make_gains(plant, flat_ref, T)[0]  # built once, not timed

    def make_flat():
        # the Reference caches only its last sample array, and no two timed
        # runs evaluate it at the same times, so sharing it is fair
        return flat_gains, flat_ref

    def make_analytic():
        ref = analytic_reference(plant, T)
        return GainTable(ref, T), ref

    print(f"gains: {make_gains_kind(plant, T)}")
    # warm-up (first-call costs of the reference machinery and numpy) so that
    # neither side pays them inside its timing
    flat_ref.state(np.linspace(0.0, T, 7))
    flat_ref.state(0.123)
    simulate(plant, flat_gains, x0, (0.0, 0.1), reference=flat_ref, dt=0.05)
    ratios = {}
    for dt in (0.02, 0.01):
        ratios[f"flat dt={dt:g}"], _ = compare("pendulum3d/flat", plant, make_flat,
                                               x0, T, dt, rtols)
    rtol_batch = 1e-8
    for dt in (0.02, 0.01, 0.005):
        ratios[f"analytic dt={dt:g}"], rtol = compare(
            "pendulum3d/analytic", plant, make_analytic, x0, T, dt, rtols)
        if dt == 0.01 and rtol is not None:
            rtol_batch = rtol
    X0 = initial_states(plant, analytic_reference(plant, T), B, seed=1)
    ratios["batch"] = compare_batch(plant, make_analytic, X0, T, 0.01, rtol_batch)
    print("ratios (input_output_response time / simulate time): "
          + ", ".join(f"{k} {v:.1f}x" for k, v in ratios.items() if v is not None))


def make_gains_kind(plant, T):
    try:
        from ltvgeo import finite_horizon_lqr  # noqa: F401
    except ImportError:
        return "spline-tabulated time-varying PD gain (no finite_horizon_lqr yet)"
    return "finite_horizon_lqr(Q = I, R = 0.1 I, Qf = I)"


if __name__ == "__main__":
    main()
