"""LQR test problems shared by the ``test_lqr*`` modules.

``exact_problem`` is a time-varying, coupled and stiff LQR problem whose
Riccati solution is known in closed form, so accuracy tests need no
reference integration: in rotating coordinates ``s = U(t) z``
(``U = exp(t ŵ)``) the problem is diagonal, ``S = U diag(σ_i(t)) Uᵀ`` with
``σ_i(t) = c_i + (φ_i - c_i) exp(-λ_i (T - t))`` (end transients on the
time scales 1/λ_i, down to 1e-4 s), for the scalar systems
``ż_i = a_i(t) z_i + b_i(t) u_i`` with ``a_i = (b_i² σ_i² - σ̇_i - q) /
(2 σ_i)`` (the scalar Riccati equation solved for a). With Q = q I and
R = I the weights stay constant under the rotation, and
``A = U diag(a) Uᵀ + ŵ``, ``B = U diag(b)``.
"""

import types

import numpy as np
from scipy.integrate import solve_ivp

from ltvgeo import hat, so3_exp
from ltvgeo.ltv import ltvsys


def exact_problem(seed, T=2.0, lam=(1e4, 300.0, 5.0), duck=False):
    """(ltv, Q, R, Qf, S_exact) of the closed-form problem above; ``duck``:
    the model as a bare namespace with A(t), B(t) (no per-call argument
    checks: cheap for per-step integrators)."""
    rng = np.random.default_rng(seed)
    c = rng.uniform(0.5, 2.0, 3)
    phi = rng.uniform(5.0, 50.0, 3)
    lam = np.asarray(lam, dtype=float)
    beta = rng.uniform(0.5, 2.0, 3)
    om = rng.uniform(0.5, 3.0, 3)
    w = rng.normal(size=3)
    q = 1.0

    def sigma(t):
        e = np.exp(-lam * (T - np.asarray(t)[..., None]))
        return c + (phi - c) * e, (phi - c) * lam * e

    def b(t):
        return beta * (1 + 0.3 * np.sin(om * np.asarray(t)[..., None]))

    def a(t):
        s, ds = sigma(t)
        return (b(t) ** 2 * s * s - ds - q) / (2 * s)

    def U(t):
        return so3_exp(np.asarray(t, dtype=float)[..., None] * w)

    def diag(v):
        return v[..., :, None] * np.eye(3)

    def A(t):
        Ut = U(t)
        return Ut @ diag(a(t)) @ np.swapaxes(Ut, -1, -2) + hat(w)

    def B(t):
        return U(t) @ diag(b(t))

    def S(t):
        Ut = U(t)
        return Ut @ diag(sigma(t)[0]) @ np.swapaxes(Ut, -1, -2)

    Qf = S(T)
    model = (types.SimpleNamespace(A=A, B=B, t_span=(0.0, T), nstates=3,
                                   ninputs=3) if duck else
             ltvsys(A, B, t_span=(0.0, T)))
    return model, q * np.eye(3), np.eye(3), 0.5 * (Qf + Qf.T), S


def random_problem(seed, n=3, m=2, stiff=False, T=2.0):
    """Random smooth LTV system and weights. ``stiff``: large B, small R,
    large Qf (closed-loop eigenvalues ~ -1e3 .. -1e7 near T)."""
    rng = np.random.default_rng(seed)
    A0, A1, A2 = rng.normal(size=(3, n, n))
    B0, B1 = rng.normal(size=(2, n, m))
    w1, w2 = rng.uniform(0.5, 3.0, size=2)
    bscale = 10.0 if stiff else 1.0

    def A(t):
        t = np.asarray(t)[..., None, None]
        return A0 + A1 * np.sin(w1 * t) + 0.5 * A2 * np.cos(w2 * t)

    def B(t):
        t = np.asarray(t)[..., None, None]
        return bscale * (B0 + 0.5 * B1 * np.sin(w2 * t))

    L = rng.normal(size=(n, n))
    Q = L @ L.T / n + 0.1 * np.eye(n)
    R = (1e-2 if stiff else 1.0) * np.diag(rng.uniform(0.5, 2.0, size=m))
    Qf = (1e3 if stiff else 1.0) * np.eye(n)
    return ltvsys(A, B, t_span=(0.0, T)), Q, R, Qf


def reference_S(sys, Q, R, Qf, t_eval, method="Radau"):
    """Tight reference: full (non-symmetrized) Riccati with solve_ivp,
    rtol 1e-12 (Radau handles the stiff end; DOP853 for smooth problems)."""
    n = Q.shape[0]
    Ri = np.linalg.inv(R)

    def rhs(t, y):
        S = y.reshape(n, n)
        A, B = sys.A(t), sys.B(t)
        return -(Q + A.T @ S + S @ A - S @ B @ Ri @ B.T @ S).ravel()

    t0, t1 = sys.t_span
    sol = solve_ivp(rhs, (t1, t0), Qf.ravel(), method=method, rtol=1e-12,
                    atol=1e-14 * max(1.0, np.abs(Qf).max()), dense_output=True)
    assert sol.success
    return sol.sol(t_eval).T.reshape(-1, n, n)


def relerr(S, Sref):
    """max_t ‖S(t) - S_ref(t)‖_F / ‖S_ref(t)‖_F."""
    return np.max(np.linalg.norm(S - Sref, axis=(-2, -1))
                  / np.linalg.norm(Sref, axis=(-2, -1)))


def eval_times(t0, t1, seed=0):
    """40 random times, 25 clustered geometrically at the stiff end, the ends."""
    rng = np.random.default_rng(seed)
    near_end = t1 - (t1 - t0) * np.logspace(-7, -1, 25)
    return np.sort(np.concatenate([rng.uniform(t0, t1, 40), near_end, [t0, t1]]))
