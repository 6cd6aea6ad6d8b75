"""
Compare linearizations: variation-based, Euclidean, geometric
=============================================================

The paper's claim is that a TV-LQR designed on the *variation-based*
linearization keeps working from large attitude errors, where a
linearization of the rotation matrix as nine numbers does not. This how-to
puts it to a test on the 3D pendulum of Section VI-A (spinning upright about
its axis, the paper's weights), from random initial attitudes up to 180°,
with three controllers:

(a) ltvgeo's TV-LQR on the variation-based model (error η, δΩ);
(b) a TV-LQR designed on the Euclidean embedding, as a python-control user
    would write it without ltvgeo: the state is R (9 numbers) and Ω, the
    model comes from finite differences of the vector field about
    ``x_d(t)``, the Riccati equation is integrated with ``solve_ivp`` and
    the feedback is ``u = u_d − K(t) (x − x_d)``;
(c) a geometric tracking controller (Lee, Leok & McClamroch 2010): PD on
    ``e_R``, ``e_Ω`` with the LQR's initial gains, cancellation of the
    gyroscopic and gravity moments and the reference feedforward.

What we found (400 trials, T = 20 s, rkmk4 at 10 ms): (a) converges from
400 of 400 attitudes, (b) from 398 (both failures start with Ψ_R(0) > 1.75,
more than 139° off), (c) from 400. On this case the Euclidean design is not the
failure the paper's argument suggests: with gains that track the
reference, its first-order model of R as nine numbers still steers every
initial attitude home but two of the nearly inverted ones. The difference the
variation-based model makes is in the guarantees and the model size (6
states, no uncontrollable normal directions), less in the success rate.

All three run as one Monte Carlo study each (:func:`ltvgeo.monte_carlo`)
from the same initial states, sampled uniformly over SO(3)
(:func:`ltvgeo.sample_states`), and are judged by the same outcome
(:meth:`ltvgeo.TrackingResponse.outcome`: Ψ_R(T) ≤ 10⁻³).
"""

import os

import matplotlib.pyplot as plt
import numpy as np
from scipy.integrate import solve_ivp

import ltvgeo as lg
from ltvgeo.paper import paper_case
from ltvgeo.plotting import plot_success_fraction

FAST = os.environ.get("LTVGEO_FAST") == "1"  # fewer trials for CI builds
N = 60 if FAST else 400
DT = 0.01

case = paper_case("pendulum3d")  # T = 20 s, Q = diag(2,2,2,5,5,5), R = 0.5 I
plant, T = case.plant, case.t_span[1]
ref, lqr = case.design()

# %%
# (b) The Euclidean TV-LQR
# ------------------------
# A python-control user linearizes ``ẋ = f(x, u)`` in the 12 coordinates
# about ``(x_d(t), u_d(t))`` (central differences), weights the nine entries
# of R as the paper weights η (a small rotation moves R by ``R_d η̂``, whose
# squared Frobenius norm is ``2|η|²``: weight 1 per entry matches Q's 2 on
# η) and integrates the Riccati equation backwards.

n, m = plant.nstates, plant.ninputs
Qe = np.diag(np.r_[np.ones(9), 5.0 * np.ones(3)])
Qfe = np.diag(np.r_[1.25 * np.ones(9), 2.5 * np.ones(3)])
Ri = np.linalg.inv(case.R)


def jacobians(t, h=1e-6):
    x, u = ref.state(t), ref.input(t)
    E = np.eye(n + m) * h
    X = np.r_[x[None] + E[:, :n], x[None] - E[:, :n]]
    U = np.r_[u[None] + E[:, n:], u[None] - E[:, n:]]
    F = plant.vector_field(t, X, U)
    D = (F[: n + m] - F[n + m:]) / (2 * h)
    return D[:n].T, D[n:].T  # A (n, n), B (n, m)


def riccati(t, svec):
    A, B = jacobians(t)
    S = svec.reshape(n, n)
    dS = -(Qe + A.T @ S + S @ A - S @ B @ Ri @ B.T @ S)
    return dS.ravel()


sol = solve_ivp(riccati, (T, 0.0), Qfe.ravel(), rtol=1e-8, atol=1e-10)
tk = sol.t[::-1]  # the solver's own nodes: dense where S changes fast (near T)
Ke = np.array([Ri @ jacobians(t)[1].T @ S.reshape(n, n)
               for t, S in zip(tk, sol.y.T[::-1])])


def gain(t):
    """K(t), linear between the solver's nodes (a spline would overshoot
    where S leaves Qf within milliseconds of T)."""
    i = int(np.clip(np.searchsorted(tk, t) - 1, 0, len(tk) - 2))
    w = (t - tk[i]) / (tk[i + 1] - tk[i])
    return (1 - w) * Ke[i] + w * Ke[i + 1]


def euclidean_lqr(t, x):
    """u = u_d - K(t) (x - x_d) with x the 12 numbers (R, Ω); batched."""
    return ref.input(t) - (x - ref.state(t)) @ gain(t).T


# %%
# (c) The geometric controller
# ----------------------------
# ``M = −K_R e_R − K_Ω e_Ω + Ω × JΩ − J(Ω̂ RᵀR_d Ω_d − RᵀR_d Ω̇_d) + m g ρ × Rᵀe₃``
# with the errors of the paper's eq. (2) and ``K_R``, ``K_Ω`` the two blocks
# of the LQR gain at t = 0 (so (a) and (c) start from the same gains).

p = plant.params
J, mg_rho = p["J"], p["m"] * p["g"] * p["rho"]
K0 = lqr.K(0.0)
KR, KW = K0[:, :3], K0[:, 3:]


def geometric(t, x):
    x = np.atleast_2d(x)
    R = x[:, :9].reshape(-1, 3, 3)
    W = x[:, 9:]
    xd = ref.state(t)
    Rd, Wd = xd[:9].reshape(3, 3), xd[9:]
    h = 1e-5  # Ω̇_d by a central difference of the reference
    dWd = (ref.state(t + h)[9:] - ref.state(t - h)[9:]) / (2 * h) \
        if h < t < T - h else np.zeros(3)
    E = np.swapaxes(Rd.T @ R, 1, 2)  # Rᵀ R_d
    eR = 0.5 * lg.vee(np.swapaxes(E, 1, 2) - E)
    eW = W - E @ Wd
    JW = W @ J.T
    M = (-eR @ KR.T - eW @ KW.T + np.cross(W, JW)
         - (np.cross(W, E @ Wd) - E @ dWd) @ J.T
         + np.cross(mg_rho, x[:, 6:9]))
    return M if len(M) > 1 else M[0]


# %%
# The study
# ---------
# Initial attitudes uniform over SO(3) about R_d(0) (the Haar measure:
# rotation angles up to 180°), the reference's angular velocity.

X0 = lg.sample_states(plant, ref, N, {"R": np.pi}, seed=2024)
kw = dict(reference=ref, dt=DT, progress=False, max_error=1e3, seed=0)
studies = {
    "(a) variation TV-LQR (ltvgeo)": lg.monte_carlo(plant, lqr, X0, **kw),
    "(b) Euclidean TV-LQR (R as 9 numbers)": lg.monte_carlo(plant, euclidean_lqr,
                                                            X0, **kw),
    "(c) geometric PD + feedforward": lg.monte_carlo(plant, geometric, X0, **kw),
}
for name, res in studies.items():
    s = res.summary()
    lo, hi = s.interval
    print(f"{name:<40} converged {s.counts['converged']:>4}/{N}  "
          f"({s.success_rate:.2f}, 95 % CI {lo:.2f}-{hi:.2f}), "
          f"diverged {s.counts['diverged']}")

# %%
# Success fraction against the initial Ψ_R
# ----------------------------------------
# Ψ_R = (1 − cos θ) for a rotation error θ: 2 is upside down (180°).

edges = np.linspace(0.0, 2.0, 9)
cp = plot_success_fraction(list(studies.values()), list(studies),
                                       "psi_R", bins=edges,
                                       title=f"3D pendulum, {N} random initial "
                                             f"attitudes, T = {T:g} s")
plt.show()

# %%
# Per bin, the numbers behind the figure:

idx = np.clip(np.searchsorted(edges, X0[:, 0] * 0 + studies[next(iter(studies))]
                              .initial_errors["psi_R"], side="right") - 1, 0, 7)
print(f"{'Ψ_R(0) bin':<14}" + "".join(f"{k[:3]:>8}" for k in studies) + "  trials")
for b in range(8):
    sel = idx == b
    fr = [f"{r.converged[sel].mean():8.2f}" if sel.any() else "     nan"
          for r in studies.values()]
    print(f"{edges[b]:.2f} - {edges[b + 1]:.2f}   " + "".join(fr) + f"  {sel.sum():6d}")
