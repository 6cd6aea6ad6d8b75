"""
How robust is my controller?
============================

"Does it track?" is the first question; "from where, with which plant, with
what sensors?" the next. This tutorial takes the quadrotor with a suspended
load (the paper's Section VI-C, its TV-LQR) through the study tools:

1. random initial states on the manifold (:func:`ltvgeo.sample_states`);
2. a Monte Carlo study (:func:`ltvgeo.monte_carlo`) and its result: success
   rate with a confidence interval, errors, settling times, a success map;
3. a region of attraction along chosen directions
   (:func:`ltvgeo.region_of_attraction`);
4. what real plants meet: thrust saturation, measurement noise and an
   uncertain load mass, per trial;
5. the same study on several processes, or on a Dask cluster.
"""

import os

import matplotlib.pyplot as plt
import numpy as np

import ltvgeo as lg
from ltvgeo.paper import paper_case

FAST = os.environ.get("LTVGEO_FAST") == "1"  # shorter horizon, fewer trials (CI)
T = 3.0 if FAST else 10.0
N = 48 if FAST else 500
# "converged" thresholds: the package's (Ψ ≤ 1e-3, ‖e_x‖ ≤ 1 cm at T) over
# the full 10 s; the 3 s smoke-test horizon of the docs build asks only that
# the trial is well on its way (20 cm, Ψ ≤ 0.05): its numbers are a demo
TOL = {"e_x": 0.2, "psi_q": 0.05, "psi_R": 0.05} if FAST else None

case = paper_case("quadload", params="printed", horizon=T)
quad = case.plant
ref, lqr = case.design()  # spline copy of the flat reference, TV-LQR

# %%
# Random initial states
# ---------------------
# :func:`~ltvgeo.sample_states` draws each component uniformly on a geodesic
# ball about the reference's initial state: here the load up to 2 m away, the
# cable up to 30° off, the quadrotor's attitude up to 90° off, its body rate
# up to 1 rad/s off. Radii are in the user's units (m, rad, rad/s); the
# samples are on the manifold (unit q, ω ⊥ q, R a rotation) by construction.

scale = {"x_L": 2.0, "q": np.deg2rad(30), "R": np.pi / 2, "Omega": 1.0}
X0 = lg.sample_states(quad, ref, N, scale, seed=1)
print(X0.shape, "states; ‖q‖ - 1 up to", np.abs(np.linalg.norm(X0[:, 6:9], axis=1)
                                                - 1).max())

# %%
# A Monte Carlo study
# -------------------
# One call; the trials run as vectorized batches (a tqdm bar shows progress
# unless ``progress=False``). The study keeps per trial what it needs —
# outcome, initial, final and largest errors, settling time, divergence —
# not the trajectories.

res = lg.monte_carlo(quad, lqr, X0, reference=ref, dt=case.dt, progress=False,
                     seed=0, tol=TOL)
print(res.summary())

# %%
# ``res.plot()`` maps the outcome over the initial errors and shows the final
# errors' histograms (the dashed line: the threshold of "converged").

res.plot(x="e_x", y="psi_R")
plt.show()

# %%
# The per-trial arrays are plain numpy (``res.converged``,
# ``res.final_errors["e_x"]``, ``res.settling_time``, ``res.diverged_at``)
# and ``res.to_pandas()`` gives one row per trial (pandas is an optional
# extra: ``pip install "ltvgeo[pandas]"``).

df = res.to_pandas()
print(df[["outcome", "initial psi_R", "final e_x", "settling_time"]].head())

# %%
# A region of attraction
# ----------------------
# How far can the attitude be off, along a given axis, and still converge?
# :func:`~ltvgeo.region_of_attraction` bisects along directions of the error
# (variations at ``x_d(0)``; here rotations of the quadrotor about its body
# x and z axes, scale = angle in rad), all directions in one batch per round.
# It stops when every bracket is narrower than ``resolution``.

D = np.zeros((2, quad.space.nerror))
D[0, 12] = 1.0  # η about body x
D[1, 14] = 1.0  # η about body z
roa = lg.region_of_attraction(quad, lqr, D, reference=ref, radius=np.pi,
                              resolution=0.1 if FAST else 0.02,
                              points=4 if FAST else 8, dt=case.dt, tol=TOL)
print(roa)

# %%
# What real plants meet
# ---------------------
# The same initial states with
#
# * the thrust limited to 0 … 1.5 (m_Q + m_L) g and the moments to ±0.05 N m
#   (``input_limits``: the applied, limited input is what the plant gets);
# * a noisy state measurement: the controller sees ``x ⊕ n``, a Gaussian
#   tangent vector of 1 cm, 1° and 0.01 rad/s-ish per entry
#   (``measurement_noise``), each trial with its own stream;
# * a load mass uncertain by ±20 % per trial (``params`` as a sampler of the
#   trial's random generator).

p = quad.params
fmax = 1.5 * (p["mQ"] + p["mL"]) * p["g"]
limits = ([0.0, -0.05, -0.05, -0.05], [fmax, 0.05, 0.05, 0.05])
sigma = np.r_[0.01 * np.ones(3), 0.01 * np.ones(3), np.deg2rad(1) * np.ones(3),
              0.01 * np.ones(3), np.deg2rad(1) * np.ones(3), 0.01 * np.ones(3)]
real = lg.monte_carlo(quad, lqr, X0, reference=ref, dt=case.dt, progress=False,
                      input_limits=limits, measurement_noise=sigma, seed=0, tol=TOL,
                      params=lambda rng: {"mL": p["mL"] * rng.uniform(0.8, 1.2)})
print(real.summary())
print("largest applied thrust", real.max_inputs[:, 0].max(), "<=", fmax)

# %%
# A trial of the study can be repeated alone: its parameters, initial state
# and noise seed are kept.

k = int(np.argmax(real.final_errors["e_x"]))
again = lg.simulate(quad, lqr, X0[k], reference=ref, dt=case.dt,
                    input_limits=limits, measurement_noise=sigma,
                    params=real.params[k], seed=real.noise_seed(k))
print(f"trial {k}: study {real.final_errors['e_x'][k]:.6g} m, alone "
      f"{again.final_errors()['e_x']:.6g} m")

# %%
# More cores, more machines
# -------------------------
# ``engine="processes"`` runs the chunks on local processes (one per core);
# a ``dask.distributed.Client`` runs them on a cluster. The results are the
# same bit for bit whatever the engine and the chunk size: every trial's
# arithmetic depends on its own data only.
#
# .. code-block:: python
#
#     res = lg.monte_carlo(quad, lqr, X0, reference=ref, engine="processes")
#
#     from dask.distributed import Client, LocalCluster
#     client = Client(LocalCluster(n_workers=4))   # on a laptop
#     client = Client("tcp://scheduler:8786")      # or on a cluster
#     res = lg.monte_carlo(quad, lqr, X0, reference=ref, engine=client)
#
# (``pip install "ltvgeo[dask]"``.) Here, two processes on this machine:

if not FAST:  # (the docs' smoke test skips the process start-up, ~10 s)
    fast = lg.monte_carlo(quad, lqr, X0, reference=ref, dt=case.dt,
                          progress=False, seed=0, tol=TOL, engine="processes")
    print("identical to the in-process study:",
          all(np.array_equal(fast.final_errors[k], res.final_errors[k],
                             equal_nan=True) for k in res.final_errors))
