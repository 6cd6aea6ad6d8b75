"""Evaluation cost and dynamics residual of references.

For each reference: the time to evaluate ``state(t)`` and ``input(t)`` at
1000 times (best of 3 runs), the cost of one scalar-time call pair (what a
simulator or ``to_iosystem`` pays per step), and the largest relative
dynamics residual over 1001 times in the span. Ratios are against a
baseline measured in the same run: evaluating the flat output itself,
vectorized, at the same 1000 real times.

Run ``python benchmarks/bench_reference.py`` from the repository root.
"""

import time
import warnings

import numpy as np

from ltvgeo import Pendulum3D, QuadrotorLoad, SphericalPendulum, so3_exp
from ltvgeo.trajectories import waypoint_trajectory, yaw_trajectory

T = np.linspace(0.0, 10.0, 1000)
T_RES = np.linspace(0.0, 10.0, 1001)
T_MID = 0.005 + 0.01 * np.arange(1000)  # midway between resampling samples


def paper_attitude(t):
    c, s, z = np.cos(1.5 * t), np.sin(1.5 * t), 0 * t
    return np.array([[c, s, z], [-s, c, z], [z, z, 1 + z]])


def tumbling(t):
    t = np.asarray(t)
    return so3_exp(t[..., None] * np.array([0.3, -0.5, 1.5])) @ \
        so3_exp(np.sin(t)[..., None] * np.array([0.6, 0.2, -0.1]))


def tumbling_2(t):
    t = np.asarray(t)
    return so3_exp(1.5 * t[..., None] * np.array([0, 0, 1.0])) @ \
        so3_exp(0.6 * np.sin(2 * t)[..., None] * np.array([1.0, 0, 0]))


def paper_tension(t):
    c = np.cos(np.pi / 6)
    return 5 * np.array([c * np.cos(1.5 * t), c * np.sin(1.5 * t),
                         np.sin(np.pi / 6) + 0 * t])


def tension_2(t):
    return np.array([np.sin(t), 0.5 * np.cos(2 * t), 9.81 + np.sin(3 * t)])


def tension_3(t):
    return np.array([2 * np.cos(t), 2 * np.sin(t), 15 + 0 * t])


def helix(t):
    return np.array([np.cos(t), np.sin(t), 0.5 * t])


def figure_eight(t):
    return np.array([np.sin(t), np.sin(t) * np.cos(t), 0.3 * np.cos(0.5 * t)])


def cases():
    p3, sp, quad = Pendulum3D(), SphericalPendulum(), QuadrotorLoad()
    span = (0.0, 10.0)
    tw = np.linspace(0.0, 10.0, 6)
    wp = np.array([[0, 0, 0], [1, 1, 0.5], [2, 0, 1], [1, -1, 0.5], [0, 0, 0.2],
                   [0, 0, 0]])
    yield ("Pendulum3D paper (VI-A)", p3, p3.reference(paper_attitude, span),
           paper_attitude)
    yield "Pendulum3D tumbling", p3, p3.reference(tumbling, span), tumbling
    yield "Pendulum3D tumbling 2", p3, p3.reference(tumbling_2, span), tumbling_2
    yield ("SphericalPendulum paper (VI-B)", sp, sp.reference(paper_tension, span),
           paper_tension)
    yield "SphericalPendulum wobble", sp, sp.reference(tension_2, span), tension_2
    yield "SphericalPendulum cone", sp, sp.reference(tension_3, span), tension_3
    yield ("QuadrotorLoad paper (VI-C)", quad,
           quad.reference(helix, lambda t: 0.5 * t, span), helix)
    yield ("QuadrotorLoad figure-eight", quad,
           quad.reference(figure_eight, lambda t: 0.4 * np.sin(0.7 * t), span),
           figure_eight)
    xL = waypoint_trajectory(tw, wp)
    yield ("QuadrotorLoad waypoints (deg 9)", quad,
           quad.reference(xL, yaw_trajectory(tw, [0, 0.5, 1, 0.5, 0, 0]), span), xL)


def best_of(fn, obj, n=3):
    """Best time of ``fn(obj, t)`` over n runs at 1000 times (shifted per run,
    so that no run reuses the cached expansion of the previous one)."""
    best = np.inf
    for i in range(n):
        t = T * (1 - 1e-9 * i)
        t0 = time.perf_counter()
        fn(obj, t)
        best = min(best, time.perf_counter() - t0)
    return best


def flat_eval(flat, t):
    flat(t)


def ref_eval(ref, t):
    ref.state(t)
    ref.input(t)


def scalar_cost(ref, n=100):
    ts = np.linspace(0.0, 10.0, n)
    t0 = time.perf_counter()
    for t in ts:
        ref.state(t)
        ref.input(t)
    return (time.perf_counter() - t0) / n


def main():
    warnings.simplefilter("ignore")
    rows = []
    for label, plant, ref, flat in cases():
        base = best_of(flat_eval, flat)
        t_eval = best_of(ref_eval, ref)
        res = ref.residual(plant, T_RES, relative=True).max()
        rows.append((label, t_eval, t_eval / base, scalar_cost(ref) * 1e3, res))
        # the same reference as an on-manifold spline (Reference.resample)
        t0 = time.perf_counter()
        fast = ref.resample(plant, dt=0.01)
        build = time.perf_counter() - t0
        t_fast = best_of(ref_eval, fast)
        err = max(np.abs(fast.state(T_MID) - ref.state(T_MID)).max(),
                  np.abs(fast.input(T_MID) - ref.input(T_MID)).max())
        rows.append((f"  resample(dt=0.01): build {build:.2f} s, |err| {err:.0e}",
                     t_fast, t_fast / base, scalar_cost(fast) * 1e3,
                     fast.residual(plant, T_RES, relative=True).max()))
    print(f"{'reference':52s} {'s/1000 t':>9s} {'x flat':>8s} "
          f"{'ms/call':>8s} {'max rel residual':>17s}")
    for label, t_eval, ratio, scalar, res in rows:
        print(f"{label:52s} {t_eval:9.4f} {ratio:8.0f} {scalar:8.3f} {res:17.1e}")


if __name__ == "__main__":
    main()
