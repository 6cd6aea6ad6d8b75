"""Closed-loop simulation on the manifold and tracking responses.

:func:`simulate` integrates a :class:`~ltvgeo.ManifoldSystem` in closed loop
with a controller, with a fixed step or adaptively, keeping the state on the
manifold by construction, vectorized over a batch of initial conditions. It returns a
:class:`TrackingResponse`, a :class:`control.TimeResponseData` that also
carries the reference, the error state ``s`` and the paper's error metrics.

**Integrators** (``method=``):

``"rkmk4"`` (default)
    Runge–Kutta–Munthe-Kaas method of order 4 (classical RK4 tableau) on the
    group ℝᵏ × SO(3)ʲ acting on the state: Euclidean positions and all
    velocities additively, a direction ``q ∈ S²`` by left rotation
    ``q ← exp(ŵ h) q``, an attitude ``R ∈ SO(3)`` by right rotation
    ``R ← R exp(Ŵ h)``. ``dexp⁻¹`` is truncated after the second
    commutator, ``dexp⁻¹_θ(a) ≈ a ∓ ½ θ × a + 1/12 θ × (θ × a)`` (the next
    non-zero term is O(θ⁴), so the truncation does not lower the order;
    the sign is − for the left action on S², + for the right action on
    SO(3)). After every step a round-off-level clean-up is applied:
    ``q ← q/‖q‖``, ``ω ← ω − (ω·q) q`` and one Newton–Schulz polar step
    ``R ← R (3I − RᵀR)/2``. The rotations keep ‖q‖ = 1 and RᵀR = I exactly
    in exact arithmetic, so the first and last only stop round-off from
    accumulating; ``ω·q`` is conserved by the exact flow when the
    accelerations satisfy ``ω̇·q = 0`` (``d/dt (ω·q) = ω̇·q``), and the
    per-step deviation of the discrete flow is of the size of the local
    truncation error, so the tangent projection does not change the order.
``"rk4"``
    Classical RK4 in the embedding ℝⁿ followed by :meth:`ProductSpace.project`
    (SVD polar factor of R, unit q, ω ⊥ q) after every step. Kept for
    comparison; same cost per step (four plant evaluations).

Choice of the default, by measurement (tests/test_simulate.py): both are
of order 4 (fitted slopes 3.94 and 3.98 on ℝ³ × S² × SO(3) in closed loop,
against DOP853 at rtol 1e-13); at equal cost ``"rkmk4"`` is about 9×
more accurate there (7e-8 against 6e-7 at h = 0.0125), 2× on SO(3) alone,
and exact on rotations at constant angular velocity (the 3D pendulum's
reference is followed to 1e-15); both keep the invariants at round-off
(``‖RᵀR − I‖``, ``|‖q‖ − 1|``, ``|ω·q|`` ≤ 1e-15 after 1e5 steps). Without the
1/12 term of ``dexp⁻¹`` the order drops to 3, and without ``dexp⁻¹``
(Lie–Euler-type stages) to 2.

Both take four evaluations of the plant and of the controller per step; the
controller's stage times are known in advance, so a gain-scheduled
controller (``FiniteHorizonLQR``) has ``x_d``, ``u_d`` and ``K`` evaluated
at all of them in one vectorized call each before the loop.

**Adaptive integrators** (embedded pairs with error control):

``"rkmk853"``
    Runge–Kutta–Munthe-Kaas with the Dormand–Prince 8(5,3) tableau (12
    stages, FSAL, the 5th- and 3rd-order error estimates combined as in
    DOP853, dense output of degree 7 with three extra stages).
``"rkmk45"``
    The same with Dormand–Prince 5(4) (6 stages, FSAL, dense output of
    degree 4 without extra stages).

The coefficients are read from scipy's ``RK45`` and ``DOP853`` classes.
Stage ``i`` is ``θ_i = h Σ_j a_ij k_j``, ``k_i = dexp⁻¹_{θ_i}(f(exp(θ_i)·y₀))``
with the closed-form so(3) inverse
``dexp⁻¹_θ(a) = a ∓ ½ θ × a + (1 − (φ/2) cot(φ/2))/φ² θ × (θ × a)``
(``φ = |θ|``, a series for small ``φ``), so the tableau keeps its classical
order on the group (fitted slopes 5.4 and 8.2 in tests/test_simulate.py;
with dexp⁻¹ truncated after the 1/12 term, which is enough for
``"rkmk4"``, the 8th-order pair falls to order ~4.8). The error estimate
``h Σ e_i k_i`` lives in the algebra, in the layout of ``s``, scaled by
``atol + rtol·size`` per entry (size 1 for rotation entries, ``|x|``,
``|v|``, ``|ω|`` otherwise), RMS norm; the largest member of a batch
decides (one step sequence for the whole batch). Steps are chosen by a PI
controller (safety 0.9, factors 0.2 to 10, β = 0.04) from an initial step
by the Hairer–Nørsett–Wanner heuristic (or ``dt``). Output is at every
accepted step, or at ``t_eval`` through the dense output (the continuous
extension of θ over the step, mapped by the group action), which does not
restrict the steps; the interpolant is less accurate than the step ends
(up to ~10× on the 3D pendulum). Sample instants of a zero-order hold are
step ends. Reference, ``u_d`` and gains are evaluated once per attempted
step at its stage times, vectorized; for an expensive reference (the
flat-output :class:`~ltvgeo.Reference` costs ~1 ms per call)
``reference_dt`` uses a spline copy (``Reference.resample``) instead. A
run whose step falls below ~16 eps·|t|, or that needs more than
``max_steps`` attempts, stops with a divergence cause naming the time.

Choice of the default, by measurement (``benchmarks/bench_sim.py``; table
in docs/reproduction.rst, "Integrators and speed"): at equal accuracy
against ``control.input_output_response``, ``"rkmk853"`` is 20–44× faster
on the 3D pendulum (``"rkmk4"`` 6–7×; a batch of 32: 350× and 80×), and
it resolves the stiff end of a finite-horizon LQR (closed-loop eigenvalues
down to ~-6e4 1/s in the last milliseconds, where ``"rkmk4"`` at
dt = 0.01 has errors of 1e-1).
``"rkmk4"`` stays the default all the same: its fixed grid is what the
demos, the metrics (settling times) and the plots sample on, and ``dt``
keeps meaning the step. Pass ``method="rkmk853"`` (with ``t_eval`` for
output times) for speed or a stiff horizon end.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import control
import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _checks
from .geometry import (
    cross,
    hat,
    psi_s2,
    psi_so3,
    s2_error,
    s2_transport,
    so3_error,
    so3_exp,
    so3_transport,
    vee,
)
from .manifolds import ERROR_CONVENTIONS, ProductSpace
from .plant import ManifoldSystem

__all__ = ["simulate", "TrackingResponse", "INTEGRATORS", "ADAPTIVE",
           "CONVERGED_TOL"]

#: Names of the available integrators (see the module docstring).
INTEGRATORS = ("rkmk4", "rk4", "rkmk45", "rkmk853")

#: The adaptive (embedded, error-controlled) integrators among them.
ADAPTIVE = ("rkmk45", "rkmk853")

_I3 = np.eye(3)
_EPS16 = 16 * np.finfo(float).eps  # smallest relative adaptive step


# single-state kernels on Python floats: for one state (B = 1) a 3×3 product
# in plain arithmetic is several times cheaper than the numpy call overhead
def _rodrigues(w0, w1, w2):
    """Row-major entries of exp(ŵ) (same half-angle form as so3_exp)."""
    p2 = w0 * w0 + w1 * w1 + w2 * w2
    if p2 == 0.0:
        return [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    p = math.sqrt(p2)
    a = math.sin(p) / p
    b = math.sin(0.5 * p) / p
    b = 2.0 * b * b
    # exp(ŵ) = I + a ŵ + b ŵ², ŵ² = w wᵀ − |w|² I
    return [1.0 + b * (w0 * w0 - p2), -a * w2 + b * w0 * w1, a * w1 + b * w0 * w2,
            a * w2 + b * w0 * w1, 1.0 + b * (w1 * w1 - p2), -a * w0 + b * w1 * w2,
            -a * w1 + b * w0 * w2, a * w0 + b * w1 * w2, 1.0 + b * (w2 * w2 - p2)]


def _matmul3(A, B):
    """Row-major 3×3 product of two 9-lists."""
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = A
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = B
    return [a0 * b0 + a1 * b3 + a2 * b6, a0 * b1 + a1 * b4 + a2 * b7,
            a0 * b2 + a1 * b5 + a2 * b8,
            a3 * b0 + a4 * b3 + a5 * b6, a3 * b1 + a4 * b4 + a5 * b7,
            a3 * b2 + a4 * b5 + a5 * b8,
            a6 * b0 + a7 * b3 + a8 * b6, a6 * b1 + a7 * b4 + a8 * b7,
            a6 * b2 + a7 * b5 + a8 * b8]


def _dexpinv3(t0, t1, t2, a0, a1, a2, half, exact):
    """dexp⁻¹_t(a) = a + half t × a + c t × (t × a) on floats."""
    p2 = t0 * t0 + t1 * t1 + t2 * t2
    if not exact:
        c = 1.0 / 12.0
    elif p2 < 1e-2:
        c = 1.0 / 12.0 + p2 * (1.0 / 720.0 + p2 * (1.0 / 30240.0
                                                  + p2 * (1.0 / 1209600.0)))
    else:
        p = math.sqrt(p2)
        c = (1.0 - 0.5 * p / math.tan(0.5 * p)) / p2
    x0, x1, x2 = t1 * a2 - t2 * a1, t2 * a0 - t0 * a2, t0 * a1 - t1 * a0
    y0, y1, y2 = t1 * x2 - t2 * x1, t2 * x0 - t0 * x2, t0 * x1 - t1 * x0
    return (a0 + half * x0 + c * y0, a1 + half * x1 + c * y1,
            a2 + half * x2 + c * y2)


class _Layout:
    """Index tables of a ProductSpace for the vectorized integrator kernels.

    The kernels take states of shape (B, nstates) (the integrator always
    works on a batch, B = 1 for a single run). The Lie-algebra increment
    ``θ`` of a state has the layout of the variation ``s`` (per component:
    configuration part, velocity part).
    """

    def __init__(self, space: ProductSpace):
        self.space = space
        n = space.nstates
        self.n = n
        add_y, add_th, gidx = [], [], []
        q_idx, w_idx, qth, R_idx, W_idx, Rth = [], [], [], [], [], []
        diff_x, diff_s, vel_x, vel_s = [], [], [], []
        for i, c in enumerate(space.components):
            o = space.slices(i)
            x0, s0 = o["x"].start, o["s"].start
            vel = list(range(o["vel"].start, o["vel"].stop))
            svel = list(range(o["svel"].start, o["svel"].stop))
            acc = [n + k for k in range(o["acc"].start, o["acc"].stop)]
            sconf = list(range(s0, s0 + c.nvel))
            gidx += vel + acc  # θ = (velocity, acceleration) per component
            add_y += vel
            add_th += svel
            if c.kind == "euclidean":
                add_y += list(range(x0, x0 + c.nconf))
                add_th += sconf
                diff_x += list(range(x0, x0 + c.nstates))
                diff_s += list(range(s0, s0 + c.nerror))
                continue
            vel_x += vel
            vel_s += svel
            if c.kind == "s2":
                q_idx.append(list(range(x0, x0 + 3)))
                w_idx.append(vel)
                qth.append(sconf)
            elif c.kind == "so3":
                R_idx.append(np.arange(x0, x0 + 9).reshape(3, 3))
                W_idx.append(vel)
                Rth.append(sconf)
            else:  # pragma: no cover - all foundation components handled
                raise TypeError(f"unsupported component kind {c.kind!r}")

        def ii(v, shape):
            return np.array(v, dtype=int).reshape(shape)

        self.gidx = ii(gidx, (-1,))
        self.gidx_list = [int(g) for g in gidx]
        self.add_y, self.add_th = ii(add_y, (-1,)), ii(add_th, (-1,))
        self.ns2, self.nso3 = len(q_idx), len(R_idx)
        self.q_idx, self.w_idx = ii(q_idx, (-1, 3)), ii(w_idx, (-1, 3))
        self.R_idx, self.W_idx = ii(R_idx, (-1, 3, 3)), ii(W_idx, (-1, 3))
        # rotation blocks: S² ones first, then SO(3) ones
        self.th_idx = ii(qth + Rth, (-1, 3))
        self.xi_s, self.eta_s = ii(qth, (-1, 3)), ii(Rth, (-1, 3))
        self.dw_s = ii([list(range(i + 3, i + 6)) for i in self.xi_s[:, 0]], (-1, 3))
        self.dW_s = ii([list(range(i + 3, i + 6)) for i in self.eta_s[:, 0]], (-1, 3))
        self.nrot = len(self.th_idx)
        half = np.array([-0.5] * self.ns2 + [0.5] * self.nso3)
        self.half = half[:, None, None]
        # consistent map: all velocity errors are plain differences
        self.diff = {
            "consistent": (ii(diff_x + vel_x, (-1,)), ii(diff_s + vel_s, (-1,))),
            "paper": (ii(diff_x, (-1,)), ii(diff_s, (-1,))),
        }
        self.nerror = space.nerror
        # state index giving each entry of s its magnitude (size()); the
        # rotation configuration entries are overwritten with 1
        size_idx = np.zeros(space.nerror, dtype=int)
        rot_conf = []
        for i, c in enumerate(space.components):
            o = space.slices(i)
            x0, s0 = o["x"].start, o["s"].start
            if c.kind == "euclidean":
                size_idx[s0 : s0 + c.nstates] = np.arange(x0, x0 + c.nstates)
            else:
                size_idx[s0 + 3 : s0 + 6] = np.arange(o["vel"].start,
                                                       o["vel"].stop)
                rot_conf += list(range(s0, s0 + 3))
        self.size_idx = size_idx
        self.rot_conf = ii(rot_conf, (-1,))
        # per component: kind, state offset, variation offset, rotation block
        # (kernels work on basic slices: much cheaper than fancy indexing on
        # the small arrays of a single run)
        self.blocks = []
        nr = {"s2": 0, "so3": self.ns2}
        for i, c in enumerate(space.components):
            o = space.slices(i)
            r = None
            if c.kind in nr:
                r = nr[c.kind]
                nr[c.kind] += 1
            self.blocks.append((c.kind, o["x"].start, o["s"].start, c.nstates, r))

    # Lie-group kernels -----------------------------------------------------
    def algebra(self, y, acc):
        """Algebra element of the vector field: (velocity, acceleration)."""
        return np.concatenate([y, acc], axis=-1)[:, self.gidx]

    def act(self, y0, th, need_hat=True):
        """Action of exp(θ) on the states y0 (B, n); θ (B, nerror).

        Returns the new states and hat(θ) of the rotation blocks (reused by
        :meth:`dexpinv` at the same θ), or None without rotation blocks.
        """
        B = len(y0)
        if B == 1 and not need_hat:
            return self._act1(y0, th), None
        y = np.empty_like(y0)
        H = E = None
        if self.nrot:
            t = th[:, self.th_idx]
            H = hat(t) if need_hat else None
            E = so3_exp(t)
        for kind, x0, s0, ns, r in self.blocks:
            if kind == "euclidean":
                y[:, x0 : x0 + ns] = y0[:, x0 : x0 + ns] + th[:, s0 : s0 + ns]
            elif kind == "s2":  # q <- exp(ŵh) q, ω additively
                y[:, x0 : x0 + 3] = (E[:, r] @ y0[:, x0 : x0 + 3, None])[..., 0]
                y[:, x0 + 3 : x0 + 6] = (y0[:, x0 + 3 : x0 + 6]
                                         + th[:, s0 + 3 : s0 + 6])
            else:  # R <- R exp(Ŵh), Ω additively
                R = y0[:, x0 : x0 + 9].reshape(B, 3, 3)
                y[:, x0 : x0 + 9] = (R @ E[:, r]).reshape(B, 9)
                y[:, x0 + 9 : x0 + 12] = (y0[:, x0 + 9 : x0 + 12]
                                          + th[:, s0 + 3 : s0 + 6])
        return y, H

    def dexpinv(self, H, F):
        """Truncated dexp⁻¹_θ(F) on the rotation blocks (identity elsewhere).

        ``H`` is hat(θ) of the rotation blocks (from :meth:`act`).
        dexp⁻¹_θ(a) = a − ½[θ, a] + 1/12 [θ, [θ, a]] + O(θ⁴) for the left
        action (S²); the right action (SO(3)) has + ½.
        """
        if H is None:
            return F
        M = _I3 + H @ (self.half * _I3 + (1.0 / 12.0) * H)
        rot = (M @ F[:, self.th_idx][..., None])[..., 0]
        F = F.copy()
        if self.nrot == 1:
            s0 = self.th_idx[0, 0]
            F[:, s0 : s0 + 3] = rot[:, 0]
        else:
            F[:, self.th_idx] = rot
        return F

    def _act1(self, y0, th):
        """:meth:`act` for one state, on Python floats."""
        return np.array([self.act_list(y0[0].tolist(), th[0].tolist())])

    def act_list(self, y, t):
        """:meth:`act` on a state and an increment given as lists (``y`` is
        modified and returned)."""
        for kind, x0, s0, ns, _r in self.blocks:
            if kind == "euclidean":
                for i in range(ns):
                    y[x0 + i] += t[s0 + i]
                continue
            E = _rodrigues(t[s0], t[s0 + 1], t[s0 + 2])
            if kind == "s2":
                q0, q1, q2 = y[x0 : x0 + 3]
                y[x0 : x0 + 3] = [E[0] * q0 + E[1] * q1 + E[2] * q2,
                                  E[3] * q0 + E[4] * q1 + E[5] * q2,
                                  E[6] * q0 + E[7] * q1 + E[8] * q2]
                v = x0 + 3
            else:
                y[x0 : x0 + 9] = _matmul3(y[x0 : x0 + 9], E)
                v = x0 + 9
            y[v] += t[s0 + 3]
            y[v + 1] += t[s0 + 4]
            y[v + 2] += t[s0 + 5]
        return y

    def dexpinv_th(self, th, F, exact=True):
        """dexp⁻¹_θ(F) from θ itself: closed form, or truncated after the
        second commutator (``exact=False``, the ``"rkmk4"`` method)."""
        if not self.nrot:
            return F
        if len(F) == 1:
            return np.array([self.dexpinv_list(th[0].tolist(), F[0].tolist(),
                                               exact)])
        if exact:
            return self.dexpinv_exact(th, F)
        return self.dexpinv(hat(th[:, self.th_idx]), F)

    def dexpinv_list(self, t, f, exact=True):
        """:meth:`dexpinv_th` for one state on lists (``f`` is modified and
        returned)."""
        for kind, _x0, s0, _ns, _r in self.blocks:
            if kind == "euclidean":
                continue
            f[s0 : s0 + 3] = _dexpinv3(t[s0], t[s0 + 1], t[s0 + 2], f[s0],
                                       f[s0 + 1], f[s0 + 2],
                                       -0.5 if kind == "s2" else 0.5, exact)
        return f

    def dexpinv_exact(self, th, F):
        """Closed-form dexp⁻¹_θ(F) on the rotation blocks (identity elsewhere).

        ``dexp⁻¹_θ(a) = a ∓ ½ θ × a + c(|θ|) θ × (θ × a)`` with
        ``c(φ) = (1 − (φ/2) cot(φ/2)) / φ²`` (− for the left action on S²,
        + for the right action on SO(3)); ``c`` by its Taylor series
        ``1/12 + φ²/720 + φ⁴/30240 + φ⁶/1209600`` for ``φ² < 1e-2``
        (truncation < 1e-16 relative there). Exact, so any Runge–Kutta
        tableau keeps its classical order.
        """
        if not self.nrot:
            return F
        if self.nrot == 1:
            s0 = self.th_idx[0, 0]
            t, a = th[:, s0 : s0 + 3], F[:, s0 : s0 + 3]
        else:
            t, a = th[:, self.th_idx], F[:, self.th_idx]
        p2 = (t * t).sum(axis=-1)[..., None]
        if np.all(p2 < 1e-2):
            c = 1.0 / 12.0 + p2 * (1.0 / 720.0 + p2 * (1.0 / 30240.0
                                                      + p2 * (1.0 / 1209600.0)))
        else:
            with np.errstate(divide="ignore", invalid="ignore"):
                ph = np.sqrt(p2)
                c = np.where(p2 < 1e-2,
                             1.0 / 12.0 + p2 * (1.0 / 720.0 + p2 * (
                                 1.0 / 30240.0 + p2 * (1.0 / 1209600.0))),
                             (1.0 - 0.5 * ph / np.tan(0.5 * ph)) / p2)
        ta = cross(t, a)
        half = self.half[:, :, 0] if self.nrot > 1 else self.half[0, 0, 0]
        rot = a + half * ta + c * cross(t, ta)
        F = F.copy()
        if self.nrot == 1:
            F[:, s0 : s0 + 3] = rot
        else:
            F[:, self.th_idx] = rot
        return F

    def size(self, y):
        """Magnitudes in the layout of ``s`` for the step-size control.

        |entries| of Euclidean components and of velocities; 1 for the
        rotation (configuration) part of S² and SO(3) components.
        """
        out = np.abs(y[:, self.size_idx])
        if self.nrot:
            out[:, self.rot_conf] = 1.0
        return out

    def clean(self, y):
        """Round-off-level re-normalization (unit q, ω ⊥ q, polar R), in place."""
        B = len(y)
        for kind, x0, _s0, _ns, _r in self.blocks:
            if kind == "s2":
                q = y[:, x0 : x0 + 3]
                q = q / np.sqrt((q * q).sum(axis=1))[:, None]
                w = y[:, x0 + 3 : x0 + 6]
                y[:, x0 : x0 + 3] = q
                y[:, x0 + 3 : x0 + 6] = w - (w * q).sum(axis=1)[:, None] * q
            elif kind == "so3":  # one Newton–Schulz step towards the polar factor
                R = y[:, x0 : x0 + 9].reshape(B, 3, 3)
                R = 1.5 * R - 0.5 * (R @ (np.swapaxes(R, -1, -2) @ R))
                y[:, x0 : x0 + 9] = R.reshape(B, 9)
        return y

    # error map -------------------------------------------------------------
    def _error1(self, x, xd, paper):
        """:meth:`error` for one state, on Python floats."""
        return np.array([self.error_list(x[0].tolist(), xd.tolist(), paper)])

    def error_list(self, xl, dl, paper):
        """:meth:`error` of one state given as a list, against ``dl``."""
        s = [0.0] * self.nerror
        for kind, x0, s0, ns, _r in self.blocks:
            if kind == "euclidean":
                for i in range(ns):
                    s[s0 + i] = xl[x0 + i] - dl[x0 + i]
                continue
            nc = 3 if kind == "s2" else 9
            w0, w1, w2 = xl[x0 + nc : x0 + nc + 3]
            d0, d1, d2 = dl[x0 + nc : x0 + nc + 3]
            if kind == "s2":
                q0, q1, q2 = xl[x0 : x0 + 3]
                p0, p1, p2 = dl[x0 : x0 + 3]
                # e_q = q_d × q, eq. (4)
                s[s0 : s0 + 3] = [p1 * q2 - p2 * q1, p2 * q0 - p0 * q2,
                                  p0 * q1 - p1 * q0]
                if paper:  # e_ω = ω − ω_d + (q·ω_d) q
                    c = q0 * d0 + q1 * d1 + q2 * d2
                    s[s0 + 3 : s0 + 6] = [w0 - d0 + c * q0, w1 - d1 + c * q1,
                                          w2 - d2 + c * q2]
                else:
                    s[s0 + 3 : s0 + 6] = [w0 - d0, w1 - d1, w2 - d2]
                continue
            R = xl[x0 : x0 + 9]
            D = dl[x0 : x0 + 9]
            # E = R_dᵀ R (row-major), e_R = ½ (E − Eᵀ)^∨, eq. (2)
            E = [D[i] * R[j] + D[i + 3] * R[j + 3] + D[i + 6] * R[j + 6]
                 for i in range(3) for j in range(3)]
            s[s0 : s0 + 3] = [0.5 * (E[7] - E[5]), 0.5 * (E[2] - E[6]),
                              0.5 * (E[3] - E[1])]
            if paper:  # e_Ω = Ω − EᵀΩ_d
                s[s0 + 3 : s0 + 6] = [
                    w0 - (E[0] * d0 + E[3] * d1 + E[6] * d2),
                    w1 - (E[1] * d0 + E[4] * d1 + E[7] * d2),
                    w2 - (E[2] * d0 + E[5] * d1 + E[8] * d2)]
            else:
                s[s0 + 3 : s0 + 6] = [w0 - d0, w1 - d1, w2 - d2]
        return s

    def error(self, x, xd, convention="consistent"):
        """Fast ``space.error(x, xd, convention)``; x (B, n), xd (n,) or (B, n)."""
        B = len(x)
        paper = convention == "paper"
        if B == 1 and np.ndim(xd) == 1:
            return self._error1(x, xd, paper)
        s = np.empty((B, self.nerror))
        for kind, x0, s0, ns, _r in self.blocks:
            if kind == "euclidean":
                s[:, s0 : s0 + ns] = x[:, x0 : x0 + ns] - xd[..., x0 : x0 + ns]
                continue
            nc = 3 if kind == "s2" else 9
            w, wd = x[:, x0 + nc : x0 + nc + 3], xd[..., x0 + nc : x0 + nc + 3]
            if kind == "s2":
                q, qd = x[:, x0 : x0 + 3], xd[..., x0 : x0 + 3]
                s[:, s0 : s0 + 3] = cross(qd, q)  # e_q = q_d × q, eq. (4)
                if paper:  # e_ω = ω + q̂²ω_d = ω − ω_d + (q·ω_d) q, eq. (4)
                    s[:, s0 + 3 : s0 + 6] = w - wd + (q * wd).sum(axis=1)[:, None] * q
                else:
                    s[:, s0 + 3 : s0 + 6] = w - wd
            else:
                R = x[:, x0 : x0 + 9].reshape(B, 3, 3)
                Rd = xd[..., x0 : x0 + 9].reshape(xd.shape[:-1] + (3, 3))
                E = np.swapaxes(Rd, -1, -2) @ R
                # e_R = ½ (R_dᵀR − RᵀR_d)^∨, eq. (2)
                s[:, s0 : s0 + 3] = 0.5 * vee(E - np.swapaxes(E, -1, -2))
                if paper:  # e_Ω = Ω − RᵀR_dΩ_d, eq. (2)
                    s[:, s0 + 3 : s0 + 6] = w - (np.swapaxes(E, -1, -2)
                                                 @ wd[..., None])[..., 0]
                else:
                    s[:, s0 + 3 : s0 + 6] = w - wd
        return s


# ----------------------------------------------------------------------------
# control laws
# ----------------------------------------------------------------------------
class _Law:
    """Control law evaluated at stage ``j`` of the precomputed stage times."""

    uses_error = False  # whether __call__ uses the error s of the state

    def prepare(self, tau: NDArray) -> None:
        """Precompute what is known at the stage times ``tau``."""

    def __call__(self, j: int, t: float, y: NDArray, s: NDArray | None) -> NDArray:
        raise NotImplementedError


class _FeedforwardLaw(_Law):
    """No controller: u = u_d(t) if there is a reference, else 0."""

    def __init__(self, m, reference):
        self.m, self.reference = m, reference

    def prepare(self, tau):
        if self.reference is None:
            self.ud = np.zeros((len(tau), self.m))
        else:
            self.ud = np.asarray(self.reference.input(tau), dtype=float).reshape(
                len(tau), self.m)

    def __call__(self, j, t, y, s):
        if len(y) == 1:
            return self.ud[j : j + 1]
        return np.broadcast_to(self.ud[j], (len(y), self.m))


class _GainLaw(_Law):
    """u = u_d(t) + K(t) error(x, x_d(t)), K, x_d, u_d precomputed."""

    uses_error = True

    def __init__(self, K, reference, m, n_err):
        self.Kfun, self.reference, self.m, self.nerr = K, reference, m, n_err

    def prepare(self, tau):
        K = np.asarray(self.Kfun(tau), dtype=float)
        if K.shape != (len(tau), self.m, self.nerr):
            raise ValueError(
                f"controller.K(t) must return shape (N, {self.m}, {self.nerr}) for "
                f"N times, got {K.shape}")
        self.K = K
        self.ud = np.asarray(self.reference.input(tau), dtype=float).reshape(
            len(tau), self.m)
        xd = np.asarray(self.reference.state(tau), dtype=float)
        self.xd = xd.reshape(len(tau), xd.shape[-1])

    def __call__(self, j, t, y, s):
        return self.ud[j] + s @ self.K[j].T


class _CallableLaw(_Law):
    """Any callable u(t, x); batched if it supports it (probed), else looped."""

    def __init__(self, fn, m, vectorized=None, name="controller"):
        self.fn, self.m, self.vectorized, self.name = fn, m, vectorized, name

    def _one(self, t, x):
        u = np.asarray(self.fn(t, x), dtype=float)
        if u.size != self.m:
            raise ValueError(
                f"{self.name}(t, x) must return {self.m} inputs, got shape {u.shape}")
        return u.reshape(self.m)

    def _loop(self, t, y):
        return np.stack([self._one(t, yi) for yi in y])

    def __call__(self, j, t, y, s):
        if len(y) == 1 and not self.vectorized:
            return self._one(t, y[0])[None]
        if self.vectorized is None:  # probe once: batched call == loop?
            ref = self._loop(t, y)
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    ub = np.asarray(self.fn(t, y), dtype=float)
                self.vectorized = bool(ub.shape == ref.shape and np.allclose(
                    ub, ref, rtol=1e-12, atol=1e-12, equal_nan=True))
            except Exception:  # noqa: BLE001 - any failure means "not batched"
                self.vectorized = False
            return ref
        if self.vectorized:
            u = np.asarray(self.fn(t, y), dtype=float)
            if u.shape != (len(y), self.m):
                raise ValueError(
                    f"batched {self.name}(t, x) must return shape ({len(y)}, "
                    f"{self.m}), got {u.shape}")
            return u
        return self._loop(t, y)


def _iosystem_law(sys, plant):
    if sys.nstates != 0:
        raise ValueError(
            f"controller IOSystem {sys.name!r} must have no states (a static "
            f"state feedback), got {sys.nstates}")
    if sys.ninputs != plant.nstates or sys.noutputs != plant.ninputs:
        raise ValueError(
            f"controller IOSystem {sys.name!r} must map the {plant.nstates} plant "
            f"states to the {plant.ninputs} plant inputs, got {sys.ninputs} inputs "
            f"and {sys.noutputs} outputs")
    empty = np.zeros(0)

    def fn(t, x):
        return sys.output(t, empty, x)

    return _CallableLaw(fn, plant.ninputs, vectorized=False, name="controller.output")


def _lqr_parts(controller):
    """(K, reference) of a FiniteHorizonLQR-like object, else None.

    Duck-typed: an object with a callable ``K(t)`` (vectorized, (N, m, n))
    and a reference as ``.reference`` or ``.ltv.reference`` (None if it has
    none: then the reference passed to :func:`simulate` is used). The IOSystem of
    ``FiniteHorizonLQR.controller()`` takes the same fast path when it
    carries the LQR as an attribute ``lqr``.
    """
    lqr = controller
    if isinstance(controller, control.InputOutputSystem):
        lqr = getattr(controller, "lqr", None)
        if lqr is None:
            return None
    K = getattr(lqr, "K", None)
    if not callable(K):
        return None
    ref = getattr(lqr, "reference", None)
    if ref is None:
        ref = getattr(getattr(lqr, "ltv", None), "reference", None)
    return K, ref


def _controller_span(controller):
    """Horizon of a controller if it has one (timepts or t_span), else None."""
    for obj in (controller, getattr(controller, "lqr", None),
                getattr(controller, "ltv", None)):
        if obj is None:
            continue
        tp = getattr(obj, "timepts", None)
        if tp is not None and np.ndim(tp) == 1 and len(tp) >= 2:
            return float(tp[0]), float(tp[-1])
        ts = getattr(obj, "t_span", None)
        if ts is not None and np.all(np.isfinite(ts)):
            return float(ts[0]), float(ts[1])
    return None


def _as_control_law(controller, plant, reference, *, vectorized=None):
    """Turn ``controller`` into a :class:`_Law` and the reference it tracks.

    Returns
    -------
    law : _Law
    reference : Reference-like or None
        ``reference`` if given, else the controller's own.
    """
    m = plant.ninputs
    if controller is None:
        return _FeedforwardLaw(m, reference), reference
    parts = _lqr_parts(controller)
    if parts is not None:
        K, ref = parts
        if ref is None:
            ref = reference
        if ref is None:
            raise ValueError(
                "controller has a gain K(t) but no reference (expected .reference "
                "or .ltv.reference, or pass reference=) to compute the error from")
        return _GainLaw(K, ref, m, plant.space.nerror), (
            reference if reference is not None else ref)
    if isinstance(controller, control.NonlinearIOSystem):
        return _iosystem_law(controller, plant), reference
    if isinstance(controller, control.InputOutputSystem):
        raise TypeError(
            f"controller must be a static NonlinearIOSystem, got "
            f"{type(controller).__name__}")
    if callable(controller):
        return _CallableLaw(controller, m, vectorized=vectorized), reference
    raise TypeError(
        "controller must be None, a callable u(t, x), a NonlinearIOSystem with no "
        f"states, or a FiniteHorizonLQR; got {type(controller).__name__}")


# ----------------------------------------------------------------------------
# response
# ----------------------------------------------------------------------------
#: Final-error thresholds of a "converged" run (:meth:`TrackingResponse.outcome`):
#: the paper's Ψ ≤ 1e-3 on S² and SO(3), 1 cm on Euclidean positions.
CONVERGED_TOL = {"psi_R": 1e-3, "psi_q": 1e-3, "e_x": 1e-2}

_METRIC_NAMES = {
    "so3": ("e_R", "e_Omega", "psi_R"),
    "s2": ("e_q", "e_omega", "psi_q"),
    "euclidean": ("e_x", "e_v"),
}


def _metric_keys(space: ProductSpace) -> list[tuple[int, str, str]]:
    """(component index, generic key, public key) of the paper's metrics."""
    kinds = [c.kind for c in space.components]
    out = []
    for i, c in enumerate(space.components):
        several = kinds.count(c.kind) > 1
        for key in _METRIC_NAMES[c.kind]:
            out.append((i, key, f"{key}_{c.name}" if several else key))
    return out


def _metrics(space: ProductSpace, x: NDArray, xd: NDArray) -> dict[str, NDArray]:
    """Paper metrics; x, xd of shape (..., nstates); results (..., 3) or (...)."""
    per = {}
    for i, c in enumerate(space.components):
        sl = space.slices(i)["x"]
        xs, xds = x[..., sl], xd[..., sl]
        if c.kind == "so3":
            R, Rd = c.rotation(xs), c.rotation(xds)
            per[i] = {"e_R": so3_error(R, Rd),  # eq. (2)
                      "e_Omega": xs[..., 9:] - so3_transport(R, Rd, xds[..., 9:]),
                      "psi_R": psi_so3(R, Rd)}
        elif c.kind == "s2":
            q, qd = xs[..., :3], xds[..., :3]
            per[i] = {"e_q": s2_error(q, qd),  # eq. (4)
                      "e_omega": xs[..., 3:] - s2_transport(q, xds[..., 3:]),
                      "psi_q": psi_s2(q, qd)}
        else:
            d = xs - xds
            per[i] = {"e_x": d[..., : c.dim], "e_v": d[..., c.dim :]}
    return {pub: per[i][key] for i, key, pub in _metric_keys(space)}


class TrackingResponse(control.TimeResponseData):
    """Closed-loop response on the manifold with its tracking errors.

    A :class:`control.TimeResponseData` whose outputs and states are the
    plant state and whose inputs are the applied inputs, labelled with the
    plant's signal names. For a batch of ``B`` initial conditions it is a
    multi-trace response (arrays indexed by signal, trace, time). Built by
    :func:`simulate`.

    Parameters
    ----------
    time : ndarray, shape (N,)
    states : ndarray, shape (nstates, N) or (nstates, B, N)
    inputs : ndarray, shape (ninputs, N) or (ninputs, B, N)
    plant : ManifoldSystem
        Source of the labels, the space and the parameters.
    reference : Reference-like, optional
    reference_states, reference_inputs : ndarray, optional
        x_d, u_d sampled on ``time``, shapes (nstates, N), (ninputs, N).
    s : ndarray, optional
    metrics : dict, optional
    diverged, diverged_time, diverged_cause : optional
    convention, method, dt, sample_time, nsteps : optional
        Settings of the run.
    batch : bool, optional
        Whether the data are multi-trace.
    title : str, optional
    stats : dict, optional
        Integrator statistics (adaptive methods).

    Attributes
    ----------
    reference : control.TimeResponseData or None
        The reference sampled on :attr:`time` (``.states`` = x_d, ``.inputs``
        = u_d); its attribute ``source`` is the reference object.
    s : ndarray, shape (nerror, N) or (nerror, B, N), or None
        Error state ``space.error(x, x_d, convention=...)``.
    error_labels : list of str
        Names of the rows of ``s``.
    metrics : dict of str to ndarray
        The paper's errors: ``e_R``, ``e_Omega`` (eq. (2): ``Ω − RᵀR_dΩ_d``),
        ``psi_R`` for SO(3) components; ``e_q``, ``e_omega`` (eq. (4):
        ``ω + q̂²ω_d``), ``psi_q`` for S²; ``e_x``, ``e_v`` for ℝⁿ. Vectors
        have shape (3, N) (or (3, B, N)), Ψ shape (N,) (or (B, N)). If the
        space has several components of one kind, the keys get the
        component name appended, e.g. ``e_q_q1``, ``psi_q_q2``.
    diverged : bool or ndarray of bool, shape (B,)
        Whether the run (each member) stopped early.
    diverged_time : float or ndarray
        Time at which divergence was detected (NaN if it was not).
    diverged_cause : str or list of str
        Readable cause ('' if the run did not diverge).
    space : ProductSpace
    convention : str
        Error map used for ``s`` and by gain-scheduled controllers.
    method, dt, sample_time : str, float, float or None
        Integrator settings actually used (``dt``: the mean step of an
        adaptive method).
    stats : dict
        Adaptive methods: ``nsteps`` (accepted), ``nrejected``, ``nfev``
        (plant evaluations), ``min_step``, ``max_step``; empty otherwise.
    """

    def __init__(self, time, states, inputs, *, plant, reference=None,
                 reference_states=None, reference_inputs=None, s=None,
                 metrics=None, diverged=False, diverged_time=np.nan,
                 diverged_cause="", convention="consistent", method="rkmk4",
                 dt=None, sample_time=None, nsteps=None, batch=False, title=None,
                 stats=None):
        super().__init__(
            time, states, states=states, inputs=inputs,
            output_labels=plant.state_labels, state_labels=plant.state_labels,
            input_labels=plant.input_labels, issiso=False, multi_trace=batch,
            trace_labels=[f"x0[{b}]" for b in range(np.shape(states)[1])]
            if batch else None,
            trace_types=[None] * np.shape(states)[1] if batch else None,
            sysname=plant.name, params=dict(plant.params or {}), title=title,
            success=not np.any(diverged),
            message=None if not np.any(diverged) else "; ".join(
                c for c in np.atleast_1d(diverged_cause) if c),
        )
        self.space = plant.space
        self.batch = bool(batch)
        self.error_labels = plant.space.error_labels
        self.s = s
        self.metrics = metrics if metrics is not None else {}
        self.diverged = diverged
        self.diverged_time = diverged_time
        self.diverged_cause = diverged_cause
        self.convention = convention
        self.method = method
        self.dt = dt
        self.sample_time = sample_time
        self.nsteps = nsteps
        self.stats = dict(stats) if stats is not None else {}
        if reference_states is not None:
            self.reference = control.TimeResponseData(
                time, reference_states, states=reference_states,
                inputs=reference_inputs, output_labels=plant.state_labels,
                state_labels=plant.state_labels, input_labels=plant.input_labels,
                issiso=False, sysname="reference")
            self.reference.source = reference
        else:
            self.reference = None

    # -----------------------------------------------------------------------
    @property
    def x_d(self) -> NDArray | None:
        """Reference states on :attr:`time`, shape (nstates, N)."""
        return None if self.reference is None else self.reference.x

    @property
    def u_d(self) -> NDArray | None:
        """Reference inputs on :attr:`time`, shape (ninputs, N)."""
        return None if self.reference is None else self.reference.u

    def metric_component(self, metric: str) -> str:
        """Name of the space component a metric belongs to.

        Parameters
        ----------
        metric : str
            A key of :attr:`metrics`.

        Returns
        -------
        str
            The component's configuration name (e.g. ``"q"``, ``"R"``).
        """
        for i, _key, pub in _metric_keys(self.space):
            if pub == metric:
                return self.space.components[i].name
        raise KeyError(f"unknown metric {metric!r}; have {sorted(self.metrics)}")

    def metric_norm(self, metric: str) -> NDArray:
        """Magnitude of a metric over time: the Euclidean norm of a vector
        metric (or of ``"s"``), the value of a Ψ.

        Parameters
        ----------
        metric : str
            A key of :attr:`metrics`, or ``"s"`` for the whole error state.

        Returns
        -------
        ndarray, shape (N,) or (B, N)
        """
        if metric == "s":
            if self.s is None:
                raise ValueError("this response has no reference, hence no s")
            val = self.s
        elif metric in self.metrics:
            val = self.metrics[metric]
        else:
            raise KeyError(f"unknown metric {metric!r}; have "
                           f"{sorted(self.metrics) + ['s']}")
        if metric.startswith("psi"):
            return np.abs(val)
        with np.errstate(invalid="ignore"):
            return np.sqrt(np.sum(val * val, axis=0))

    def settling_time(self, metric: str, below: float) -> float | NDArray:
        """Time after which a metric's magnitude stays below a threshold.

        Parameters
        ----------
        metric : str
            A key of :attr:`metrics` (vector metrics use their Euclidean
            norm), or ``"s"`` for the error state.
        below : float
            Threshold.

        Returns
        -------
        float or ndarray, shape (B,)
            The first sample time from which on all samples are below
            ``below``; ``inf`` if the last sample is not (never settled
            within the simulated horizon, or the run diverged).
        """
        v = self.metric_norm(metric)
        with np.errstate(invalid="ignore"):
            ok = v < below  # NaN (after divergence) counts as not below
        # index of the first sample of the final all-True run
        rev = np.flip(ok, axis=-1)
        nbad_tail = np.argmin(rev, axis=-1)  # number of trailing True samples
        all_ok = rev.all(axis=-1)
        ntrue = np.where(all_ok, ok.shape[-1], nbad_tail)
        idx = ok.shape[-1] - ntrue
        t = np.where(ntrue > 0, self.t[np.minimum(idx, len(self.t) - 1)], np.inf)
        return float(t) if np.ndim(t) == 0 else t

    def final_errors(self) -> dict[str, float | NDArray]:
        """Magnitude of every metric at the last sample (per member).

        Returns
        -------
        dict of str to float or ndarray
            Metric name → final magnitude (Euclidean norm for vector
            metrics); arrays of shape (B,) for a batch.
        """
        return {k: self.metric_norm(k)[..., -1] for k in self.metrics}

    def outcome(self, tol: dict[str, float] | None = None) -> str | NDArray:
        """The run's outcome in the package's three words.

        ``"diverged"``
            The run stopped early: the state became non-finite, the error
            norm exceeded ``max_error``, or the adaptive step collapsed
            (:attr:`diverged_cause` says which, and when).
        ``"converged"``
            It ran to the end, every headline metric (Ψ of each S² and SO(3)
            component, ``‖e_x‖`` of each Euclidean one) ends below its
            threshold in :data:`CONVERGED_TOL` (or ``tol``), and the error
            state ends no larger than it began (``‖s(T)‖ ≤ ‖s(0)‖``).
        ``"not converged"``
            Anything else: bounded, but not (yet) at the reference.

        Parameters
        ----------
        tol : dict of str to float, optional
            Thresholds overriding :data:`CONVERGED_TOL`, keyed by the generic
            metric name (``"psi_R"``, ``"psi_q"``, ``"e_x"``).

        Returns
        -------
        str, or ndarray of str of shape (B,) for a batch
        """
        thresholds = dict(CONVERGED_TOL)
        if tol is not None:
            if not isinstance(tol, dict):
                raise TypeError(f"tol must be a dict of thresholds, got {tol!r}")
            unknown = set(tol) - set(CONVERGED_TOL)
            if unknown:
                raise ValueError(f"tol has unknown metrics {sorted(unknown)}; "
                                 f"expected keys among {sorted(CONVERGED_TOL)}")
            thresholds.update({k: float(v) for k, v in tol.items()})
        shape = np.shape(self.diverged)
        ok = np.ones(shape, bool)
        if self.metrics:
            with np.errstate(invalid="ignore"):
                for _i, key, pub in _metric_keys(self.space):
                    if key in thresholds:
                        ok &= self.metric_norm(pub)[..., -1] <= thresholds[key]
                if self.s is not None:
                    ns = self.metric_norm("s")
                    # (a floor of √eps: a run started on the reference
                    # may end at round-off above its zero initial error)
                    ok &= ns[..., -1] <= np.maximum(ns[..., 0], 1.5e-8)
        words = np.where(np.asarray(self.diverged), "diverged",
                         np.where(ok, "converged", "not converged"))
        return str(words) if words.ndim == 0 else words

    @property
    def converged(self) -> bool | NDArray:
        """Whether :meth:`outcome` is ``"converged"`` (per member)."""
        out = np.asarray(self.outcome()) == "converged"
        return bool(out) if out.ndim == 0 else out

    def plot(self, kind: str = "errors", **kwargs):
        """Plot the response, as python-control's ``TimeResponseData.plot``.

        The figure is made with pyplot (``plt.show()``, ``plt.savefig()``
        work), ``ax=`` draws into given axes, and the result is a
        :class:`control.ControlPlot`; see :func:`ltvgeo.plotting.plot_response`.

        Parameters
        ----------
        kind : {"errors", "states"}, optional
            ``"errors"``: the paper's error components and Ψ versus time
            (:func:`ltvgeo.plotting.plot_errors`); ``"states"``:
            python-control's time-response plot of states and inputs.
        **kwargs
            Passed on to the plotting function.

        Returns
        -------
        control.ControlPlot
        """
        from .plotting import plot_response

        return plot_response(self, kind, **kwargs)

    def __str__(self) -> str:
        t0, t1 = (self.t[0], self.t[-1]) if len(self.t) else (np.nan, np.nan)
        B = f", {self.ntraces} members" if self.batch else ""
        lines = [
            f"TrackingResponse of {self.sysname!r} on {self.space}{B}",
            f"  t in [{t0:g}, {t1:g}], {len(self.t)} samples, method={self.method}, "
            f"dt={self.dt:g}" + (f", sample_time={self.sample_time:g}"
                                 if self.sample_time else "")
            + f", error map: {self.convention}",
        ]
        if self.batch:
            words = self.outcome()
            lines.append("  outcome: " + ", ".join(
                f"{int(np.sum(words == w))} {w}"
                for w in ("converged", "not converged", "diverged")))
        elif self.diverged:
            lines.append(f"  outcome: diverged at t = {self.diverged_time:g}: "
                         f"{self.diverged_cause}")
        else:
            lines.append(f"  outcome: {self.outcome()}")
        if self.metrics:
            lines.append(f"  {'metric':<12} {'initial':>11} {'final':>11} "
                         f"{'max':>11}")
            for k in self.metrics:
                v = self.metric_norm(k)
                with np.errstate(invalid="ignore"), warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    if self.batch:  # worst member
                        v = np.nanmax(v, axis=0)
                    vmax = np.nanmax(v) if np.isfinite(v).any() else np.nan
                lines.append(f"  {k:<12} {v[0]:11.4g} {v[-1]:11.4g} {vmax:11.4g}")
        return "\n".join(lines)

    __repr__ = object.__repr__

    def member(self, b: int) -> TrackingResponse:
        """The single-run response of member ``b`` of a batch.

        Parameters
        ----------
        b : int
            Index of the member (negative indices count from the end).

        Returns
        -------
        TrackingResponse
            States, inputs, ``s``, metrics and divergence report of that
            member; time, reference and settings are shared with the batch.

        Raises
        ------
        TypeError
            If ``b`` is not an integer.
        ValueError
            If the response is not a batch, or ``b`` is out of range.
        """
        import copy

        if not self.batch:
            raise ValueError("member() needs a batch response, this is a single run")
        B = self.ntraces
        b = _checks.integer(b, "b", lo=-B, hi=B - 1) % B
        x, u = self.x[:, b], self.u[:, b]
        div = bool(np.atleast_1d(self.diverged)[b])
        cause = np.atleast_1d(self.diverged_cause)[b] if div else ""
        one = copy.copy(self)
        control.TimeResponseData.__init__(
            one, self.time, x, states=x, inputs=u, output_labels=self.state_labels,
            state_labels=self.state_labels, input_labels=self.input_labels,
            issiso=False, sysname=self.sysname, params=self.params,
            title=self.title, success=not div, message=str(cause) or None)
        one.batch = False
        one.s = None if self.s is None else self.s[:, b]
        one.metrics = {k: np.asarray(v)[..., b, :] for k, v in self.metrics.items()}
        one.diverged = div
        one.diverged_time = float(np.atleast_1d(self.diverged_time)[b])
        one.diverged_cause = str(cause)
        one.stats = dict(self.stats)
        return one


# ----------------------------------------------------------------------------
# simulate
# ----------------------------------------------------------------------------
def _check_span(span, t0, t1, what):
    if span is None:
        return
    r0, r1 = float(span[0]), float(span[1])
    tol = 1e-9 * max(1.0, abs(r0), abs(r1))
    if t0 < r0 - tol or t1 > r1 + tol:
        raise ValueError(
            f"t_span = ({t0:g}, {t1:g}) must lie inside {what} ({r0:g}, {r1:g})")


def _plant_accel(plant, params):
    """A fast acceleration callable acc(t, y (B, n), u (B, m)) -> (B, nvel).

    It has an attribute ``one``: acc.one(t, y (n,), u (m,)) -> (nvel,), or
    None when the plant overrides ``acceleration``.
    """
    merged = plant._params(params)
    fast = type(plant).acceleration is ManifoldSystem.acceleration
    fn = plant._accelerations
    if not fast:
        def acc(t, y, u):
            return np.asarray(plant.acceleration(np.full(len(y), t), y, u, params))
        acc.one = None
        return acc

    def one(t, y, u):
        return fn(t, y, u, merged)

    if plant.vectorized:
        def acc(t, y, u):
            if len(y) == 1:
                return np.asarray(fn(t, y[0], u[0], merged))[None]
            return np.asarray(fn(np.full(len(y), t), y, u, merged))
        acc.one = one
        return acc

    def acc(t, y, u):
        if len(y) == 1:
            return np.asarray(fn(t, y[0], u[0], merged))[None]
        return np.stack([np.asarray(fn(t, yi, ui, merged)) for yi, ui in zip(y, u)])

    acc.one = one
    return acc

# ----------------------------------------------------------------------------
# adaptive Runge–Kutta–Munthe-Kaas
# ----------------------------------------------------------------------------
_TABLEAUS: dict[str, tuple] = {}


def _tableau(method):
    """(A, b, c, E, E3, order, error order) of an embedded pair.

    The coefficients are those of scipy's explicit Runge–Kutta classes
    (``RK45``: Dormand–Prince 5(4); ``DOP853``: Dormand–Prince 8(5,3));
    ``E`` (and ``E3`` for DOP853) weight the ``n_stages + 1`` stages, the
    last one being the derivative at the new point (FSAL).
    """
    if method not in _TABLEAUS:
        from scipy.integrate import DOP853, RK45

        cls = RK45 if method == "rkmk45" else DOP853
        ns = cls.n_stages
        A0 = np.asarray(cls.A, dtype=float)[:ns, :ns]
        A = np.zeros((ns, ns))  # RK45 stores the strictly lower part only
        A[: A0.shape[0], : A0.shape[1]] = A0
        b = np.asarray(cls.B, dtype=float)[:ns]
        c = np.asarray(cls.C, dtype=float)[:ns]
        if method == "rkmk45":
            E, E3 = np.asarray(cls.E, dtype=float), None
            dense = (np.asarray(cls.P, dtype=float),)  # (ns + 1, 4)
        else:
            E, E3 = np.asarray(cls.E5, dtype=float), np.asarray(cls.E3, dtype=float)
            dense = (np.asarray(cls.A_EXTRA, dtype=float),
                     np.asarray(cls.C_EXTRA, dtype=float),
                     np.asarray(cls.D, dtype=float))
        if E.shape != (ns + 1,) or A.shape != (ns, ns):  # pragma: no cover
            raise RuntimeError(f"unexpected {cls.__name__} tableau shapes")
        _TABLEAUS[method] = (A, b, c, E, E3, cls.order, cls.error_estimator_order,
                             dense)
    return _TABLEAUS[method]


def _check_adaptive_args(rtol, atol, max_step, max_steps, t_eval, t0, t1):
    for name, v in (("rtol", rtol), ("atol", atol)):
        if isinstance(v, bool) or not isinstance(
                v, (int, float, np.floating, np.integer)) or not (
                np.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a positive finite number, got {v!r}")
    if rtol < 1e-14:
        raise ValueError(f"rtol must be >= 1e-14 (round-off), got {rtol!r}")
    if not (max_step > 0):
        raise ValueError(f"max_step must be positive, got {max_step!r}")
    if isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) \
            or max_steps < 1:
        raise ValueError(f"max_steps must be a positive integer, got {max_steps!r}")
    if t_eval is None:
        return None
    te = np.asarray(t_eval, dtype=float)
    tol = 1e-12 * max(1.0, abs(t0), abs(t1))
    if te.ndim != 1 or not len(te) or not np.all(np.isfinite(te)) \
            or np.any(np.diff(te) <= 0) or te[0] < t0 - tol or te[-1] > t1 + tol:
        raise ValueError(
            f"t_eval must be a non-empty, strictly increasing 1-D array inside "
            f"t_span = ({t0:g}, {t1:g})")
    return np.clip(te, t0, t1)


class _AdaptiveRun:
    """One run of an embedded RKMK pair with step-size control.

    The stages are those of the Munthe-Kaas method on the algebra: with
    ``θ_i = h Σ_j a_ij k_j``, ``k_i = dexp⁻¹_{θ_i}(f(exp(θ_i)·y₀))`` (closed
    form, :meth:`_Layout.dexpinv_exact`), the new point ``exp(h Σ b_i k_i)·y₀``
    and the error estimate ``h Σ e_i k_i`` in the algebra, the last stage
    being ``dexp⁻¹_θ(f(y₁))`` at the new point; ``f(y₁)`` itself is the
    first stage of the next step (FSAL). Reference, inputs and gains are
    evaluated per attempted step, once, vectorized over its stage times.
    One step size for the whole batch (the largest member error decides).
    """

    SAFETY, MIN_FAC, MAX_FAC, BETA = 0.9, 0.2, 10.0, 0.04

    def __init__(self, **kw):
        self.__dict__.update(kw)
        self.failed: dict[int, tuple[float, str]] = {}
        self.last: dict[int, tuple] = {}

    # ------------------------------------------------------------------
    def run(self):
        A, bw, c, E, E3, order, qerr, dense = _tableau(self.method)
        ns = len(bw)
        # stage times of one step (stage 0 is the FSAL one of the previous
        # step), then the extra stages of the DOP853 dense output
        cc = np.r_[c[1:], 1.0]
        if E3 is not None and self.t_eval is not None:
            cc = np.r_[cc, dense[1]]
        lay, law, conv = self.lay, self.law, self.convention
        acc_fn, check, ref = self.acc_fn, self.check, self.reference
        t0, t1, B, n, m = self.t0, self.t1, self.B, self.n, self.m
        rtol, atol = float(self.rtol), float(self.atol)
        need_s, reuse_s = self.need_s, self.reuse_s
        gain_xd = isinstance(law, _GainLaw) and law.reference is ref
        scale_t = max(1.0, abs(t0), abs(t1))
        snap = 1e-12 * scale_t
        hold = self.sample_time is not None
        samples = np.zeros(0)
        if hold:
            k = np.arange(1, int(np.floor((t1 - t0) / self.sample_time + 1e-9)) + 1)
            samples = t0 + self.sample_time * k
            samples = samples[samples < t1 - snap]
        breaks = np.unique(np.r_[samples, t1])
        if len(breaks) > 1:  # merge breakpoints closer than the snap tolerance
            breaks = breaks[np.r_[np.diff(breaks) > snap, True]]
        is_sample = np.zeros(len(breaks), bool)
        if len(samples):
            pos = np.searchsorted(breaks, samples - snap)
            is_sample[np.clip(pos, 0, len(breaks) - 1)] = True
        te = self.t_eval
        ts, xs, us = [], [], []
        pending = []  # dense outputs whose inputs are computed after the run
        active = np.arange(B)
        self.active = active

        def save(t, Y, u):
            if u is None:
                pending.append((len(ts), t, Y, active))
                u = np.full((len(Y), m), np.nan)
            if len(active) == B:
                xs.append(Y)
                us.append(u)
            else:
                X = np.full((B, n), np.nan)
                U = np.full((B, m), np.nan)
                X[active], U[active] = Y, u
                xs.append(X)
                us.append(U)
            ts.append(t)

        def law_u(j, t, y, s=None):
            if law.uses_error and s is None:
                s = lay.error(y, law.xd[j], conv)
            return law(j, t, y, s)

        def F(t, y, u):
            return lay.algebra(y, acc_fn(t, y, u))

        def xd_at(j, t):
            if not need_s:
                return None
            if gain_xd:
                return law.xd[j]
            return np.asarray(ref.state(t), dtype=float).reshape(n)

        def dense_out(t, h, Y, Kst, th1, touts, shape, u_hold):
            """Save the continuous extension at ``touts`` inside (t, t + h).

            The classical dense output of the pair, applied to the algebra
            coordinates θ(σ) of the step (θ(0) = 0, θ(1) = th1), mapped
            by exp(θ(σ))·y₀. Returns the number of extra evaluations.
            """
            sig = (touts - t) / h
            if E3 is None:  # RK45: θ(σ) = h Σ_i k_i P_i(σ), P of degree 4
                (P,) = dense
                Q = P.T @ Kst  # (4, size)
                pw = np.cumprod(np.repeat(sig[:, None], P.shape[1], axis=1), axis=1)
                thetas = h * (pw @ Q)
                nf = 0
            else:  # DOP853: three extra stages, interpolant of degree 7
                AE, CE, D = dense  # their law data: prepared with the step
                nx = ns + 1 + len(CE)
                Kx = np.empty((nx, Kst.shape[1]))
                Kx[: ns + 1] = Kst
                for sidx in range(ns + 1, nx):
                    a = AE[sidx - ns - 1]
                    th = ((h * a[:sidx]) @ Kx[:sidx]).reshape(shape)
                    y = lay.act(Y, th, need_hat=False)[0]
                    ts_ = t + CE[sidx - ns - 1] * h
                    ui = u_hold if hold else law_u(sidx - 1, ts_, y)
                    Kx[sidx] = lay.dexpinv_th(th, F(ts_, y, ui)).ravel()
                d = th1.ravel()
                Fp = np.empty((3 + len(D), d.size))
                Fp[0] = d
                Fp[1] = h * Kst[0] - d
                Fp[2] = 2.0 * d - h * (Kst[ns] + Kst[0])
                Fp[3:] = h * (D @ Kx)
                x = sig[:, None]
                thetas = np.zeros((len(sig), d.size))
                for i, fi in enumerate(Fp[::-1]):
                    thetas += fi
                    thetas *= x if i % 2 == 0 else 1.0 - x
                nf = len(CE)
            M, nb = len(touts), len(Y)
            # all output states of the step as one batch of M·B states
            yo = lay.clean(lay.act(np.tile(Y, (M, 1)),
                                   thetas.reshape(M * nb, shape[1]),
                                   need_hat=False)[0]).reshape(M, nb, n)
            for k, to in enumerate(touts):
                save(to, yo[k], u_hold if hold else None)
            return nf

        def fill_inputs():
            """Inputs of the dense outputs: the law at their states, with
            x_d, u_d, K evaluated at all their times in one call."""
            if not pending:
                return
            law.prepare(np.array([p[1] for p in pending]))
            for j, (i, tp, Yp, act) in enumerate(pending):
                u = law_u(j, tp, Yp)
                if len(act) == B:
                    us[i] = u
                else:
                    us[i][act] = u

        acc_one = getattr(acc_fn, "one", None)
        fused = (isinstance(law, _GainLaw) and not hold and acc_one is not None
                 and lay.nerror == len(lay.gidx_list))
        paper = conv == "paper"
        gidx = lay.gidx_list
        nfev = 0
        t = t0
        Y = self.Y
        law.prepare(np.array([t0]))
        prv = (t0, Y, np.full((B, m), np.nan))
        xd0 = xd_at(0, t0)
        gone, s0 = check(t0, xd0, Y, act=active, prv=prv)
        if gone is not None:
            keep = np.setdiff1d(np.arange(len(Y)), gone)
            Y, active = Y[keep], active[keep]
            s0 = None if s0 is None else s0[keep]
        self.active = active
        stats = dict(nsteps=0, nrejected=0, nfev=0, min_step=np.nan,
                     max_step=np.nan)
        self.stats = stats
        if not len(Y):
            self._finish(ts, xs, us, n, m, B)
            return
        u = law_u(0, t0, Y, s0 if reuse_s else None)
        u_hold = u if hold else None
        ie = 0  # next output time of t_eval
        if te is None or abs(te[0] - t0) <= snap:
            save(t0, Y, u)
            ie = 1
        f = F(t0, Y, u)
        nfev += 1

        # initial step (Hairer–Nørsett–Wanner II.4), or the given dt
        span = t1 - t0
        max_step = min(float(self.max_step), span)
        if self.h0 is not None:
            h = min(float(self.h0), max_step)
        else:
            sc0 = atol + rtol * lay.size(Y)
            d0 = np.sqrt(np.mean((lay.size(Y) / sc0) ** 2, axis=1)).max()
            d1 = np.sqrt(np.mean((f / sc0) ** 2, axis=1)).max()
            h = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
            h = min(h, max_step)
            law.prepare(np.array([t0 + h]))
            y1 = lay.act(Y, h * f, need_hat=False)[0]
            f1 = F(t0 + h, y1, u_hold if hold else law_u(0, t0 + h, y1))
            nfev += 1
            if np.isfinite(f1).all():
                d2 = np.sqrt(np.mean(((f1 - f) / sc0) ** 2, axis=1)).max() / h
                dm = max(d1, d2)
                h1 = (max(1e-6, h * 1e-3) if dm <= 1e-15
                      else (0.01 / dm) ** (1.0 / (order + 1)))
                h = min(100 * h, h1, max_step)
        k_exp = 1.0 / (qerr + 1)
        alpha = k_exp - 0.75 * self.BETA
        err_old = 1e-4
        ib = 0  # next breakpoint
        nrej = nacc = attempts = 0
        hmin_taken, hmax_taken = np.inf, 0.0
        bar, bar_pos = self.bar, 0
        save_every = self.save_every
        while True:
            tb = breaks[ib]
            rejected = False
            while True:  # attempts of one step
                attempts += 1
                hmin = _EPS16 * max(abs(t), 1.0)
                hit = t + h >= tb - snap
                if hit:
                    h = tb - t
                if h < hmin or attempts > self.max_steps:
                    why = (f"adaptive step size {h:.3g} fell below the minimum "
                           f"{hmin:.3g} at t = {t:.6g} (stiffness, a singularity or "
                           f"a non-finite right-hand side; rtol = {rtol:g})"
                           if h < hmin else
                           f"max_steps = {self.max_steps} step attempts exceeded at "
                           f"t = {t:.6g} (the loop is very stiff or rtol = {rtol:g} "
                           "is too tight; raise max_steps or use a fixed-step "
                           "method)")
                    for r, b in enumerate(active):
                        self.failed[int(b)] = (t, why)
                        self.last[int(b)] = (t, Y[r], u[r])
                    self.active = active[:0]
                    stats.update(nsteps=nacc, nrejected=nrej, nfev=nfev,
                                 min_step=hmin_taken, max_step=hmax_taken)
                    fill_inputs()
                    self._finish(ts, xs, us, n, m, B)
                    return
                tn = tb if hit else t + h
                law.prepare(t + h * cc)
                Kst = np.empty((ns + 1, f.size))
                Kst[0] = f.ravel()
                shape = f.shape
                y = Y
                try:
                    if fused and len(Y) == 1:
                        # one state, gain law: the stages on Python floats
                        # (same formulas as the array kernels)
                        y0l = Y[0].tolist()
                        xdl = law.xd.tolist()
                        for i in range(1, ns):
                            tl = ((h * A[i, :i]) @ Kst[:i]).tolist()
                            yl = lay.act_list(y0l.copy(), tl)
                            y = np.array(yl)
                            j = i - 1
                            sv = np.array(lay.error_list(yl, xdl[j], paper))
                            a = acc_one(t + c[i] * h, y, law.ud[j] + law.K[j] @ sv)
                            fl = yl + np.asarray(a, dtype=float).tolist()
                            Kst[i] = lay.dexpinv_list(tl, [fl[g] for g in gidx])
                    else:
                        for i in range(1, ns):
                            th = ((h * A[i, :i]) @ Kst[:i]).reshape(shape)
                            y = lay.act(Y, th, need_hat=False)[0]
                            ti = t + c[i] * h
                            ui = u_hold if hold else law_u(i - 1, ti, y)
                            Kst[i] = lay.dexpinv_th(th, F(ti, y, ui)).ravel()
                    th = ((h * bw) @ Kst[:ns]).reshape(shape)
                    y = Yn = lay.clean(lay.act(Y, th, need_hat=False)[0])
                    xdn = xd_at(ns - 1, tn)
                    sn = lay.error(Yn, xdn, conv) if need_s else None
                    un = u_hold if hold else law_u(ns - 1, tn, Yn,
                                                   sn if reuse_s else None)
                    fn = F(tn, Yn, un)
                    Kst[ns] = lay.dexpinv_th(th, fn).ravel()
                    nfev += ns
                    err = self._error_norm(Kst, E, E3, h, Y, Yn, shape, atol, rtol)
                except (ArithmeticError, np.linalg.LinAlgError, ValueError):
                    # only a failure at a non-finite stage state means "step
                    # too large"; anything else is the caller's error
                    if np.isfinite(y).all():
                        raise
                    err = np.inf
                if err <= 1.0:
                    break
                rejected = True
                nrej += 1
                fac = (self.MIN_FAC if not np.isfinite(err)
                       else max(self.MIN_FAC, self.SAFETY * err ** -k_exp))
                h *= fac
            # accepted ----------------------------------------------------
            if te is not None:  # dense output strictly inside the step
                hi = int(np.searchsorted(te, tn - snap))
                if hi > ie:
                    nfev += dense_out(t, h, Y, Kst, th, te[ie:hi], shape, u_hold)
                    ie = hi
            nacc += 1
            hmin_taken, hmax_taken = min(hmin_taken, h), max(hmax_taken, h)
            if err == 0.0:
                fac = self.MAX_FAC
            else:
                fac = self.SAFETY * err ** -alpha * err_old ** self.BETA
                fac = min(self.MAX_FAC, max(self.MIN_FAC, fac))
            if rejected:
                fac = min(1.0, fac)
            err_old = max(err, 1e-4)
            prv = (t, Y, u)
            t, Y, u, f = tn, Yn, un, fn
            gone, sn = check(tn, xdn, Yn, s=sn, act=active, prv=prv)
            if gone is not None:
                keep = np.setdiff1d(np.arange(len(Y)), gone)
                Y, active, u, f = Y[keep], active[keep], u[keep], f[keep]
                sn = None if sn is None else sn[keep]
                if hold:
                    u_hold = u_hold[keep]
                self.active = active
                if not len(Y):
                    break
            if hit and is_sample[ib]:  # sample instant: new held input
                u_hold = u = law_u(ns - 1, t, Y, sn if reuse_s else None)
                f = F(t, Y, u)
                nfev += 1
            last = hit and ib == len(breaks) - 1
            if te is None:
                if nacc % save_every == 0 or last:
                    save(t, Y, u)
            elif ie < len(te) and abs(te[ie] - t) <= snap:
                save(t, Y, u)
                ie += 1
            if bar is not None:
                p = int(1000 * (t - t0) / span)
                if p > bar_pos:
                    bar.update(p - bar_pos)
                    bar_pos = p
            if last:
                break
            if hit:
                ib += 1
            h = min(h * fac, max_step)
        stats.update(nsteps=nacc, nrejected=nrej, nfev=nfev, min_step=hmin_taken,
                     max_step=hmax_taken)
        self.active = active
        fill_inputs()
        self._finish(ts, xs, us, n, m, B)

    def _error_norm(self, Kst, E, E3, h, Y, Yn, shape, atol, rtol):
        lay = self.lay
        sc = atol + rtol * np.maximum(lay.size(Y), lay.size(Yn))
        e = (E @ Kst).reshape(shape) / sc
        if E3 is None:  # RMS norm of h Σ e_i k_i / scale
            en = abs(h) * np.sqrt(np.mean(e * e, axis=1))
        else:  # DOP853: the 5th- and 3rd-order estimates combined (Hairer)
            e3 = (E3 @ Kst).reshape(shape) / sc
            n5, n3 = (e * e).sum(axis=1), (e3 * e3).sum(axis=1)
            den = n5 + 0.01 * n3
            with np.errstate(divide="ignore", invalid="ignore"):
                en = np.where(den > 0, abs(h) * n5 / np.sqrt(den * shape[1]), 0.0)
        en = float(en.max())
        return en if np.isfinite(en) else np.inf

    def _finish(self, ts, xs, us, n, m, B):
        if ts:
            self.t_out = np.asarray(ts, dtype=float)
            self.X_out = np.stack(xs, axis=1)
            self.U_out = np.stack(us, axis=1)
        else:
            self.t_out = np.zeros(0)
            self.X_out = np.zeros((B, 0, n))
            self.U_out = np.zeros((B, 0, m))



def _tabulate_references(reference, law, space, reference_dt):
    """Spline copies (``resample``) of the reference and the law's reference.

    The same object is tabulated once, so identity checks (the law tracking
    the response's reference) still hold.
    """
    if isinstance(reference_dt, bool) or not isinstance(
            reference_dt, (int, float, np.floating, np.integer)) or not (
            np.isfinite(reference_dt) and reference_dt > 0):
        raise ValueError(
            f"reference_dt must be a positive finite number, got {reference_dt!r}")
    tabs: dict[int, Any] = {}

    def tab(ref):
        if ref is None:
            return None
        if id(ref) not in tabs:
            if not callable(getattr(ref, "resample", None)):
                raise TypeError(
                    f"reference_dt needs a reference with a resample(space, dt=...) "
                    f"method (ltvgeo.Reference), got {type(ref).__name__}")
            tabs[id(ref)] = ref.resample(space, dt=float(reference_dt),
                                         warn_residual=None)
        return tabs[id(ref)]

    reference = tab(reference)
    if getattr(law, "reference", None) is not None:
        law.reference = tab(law.reference)
    return reference, law


def simulate(
    plant: ManifoldSystem,
    controller: Any,
    x0: ArrayLike,
    t_span: tuple[float, float] | None = None,
    *,
    reference: Any = None,
    dt: float | None = None,
    method: str = "rkmk4",
    rtol: float = 1e-6,
    atol: float = 1e-9,
    t_eval: ArrayLike | None = None,
    max_step: float = np.inf,
    max_steps: int = 100_000,
    reference_dt: float | None = None,
    sample_time: float | None = None,
    convention: str = "consistent",
    max_error: float = 1e6,
    save_every: int = 1,
    params: dict | None = None,
    vectorized: bool | None = None,
    progress: bool = False,
    x0_tol: float = 1e-9,
) -> TrackingResponse:
    """Simulate a plant in closed loop on its manifold.

    With a fixed step (``"rkmk4"``, ``"rk4"``) or adaptively with error
    control (``"rkmk853"``, ``"rkmk45"``); see the module docstring for the
    methods and the measurements behind the default.

    Parameters
    ----------
    plant : ManifoldSystem
        The plant (it may have other parameters than the controller was
        designed for: robustness studies simulate a perturbed plant).
    controller : FiniteHorizonLQR, NonlinearIOSystem, callable or None
        * a ``FiniteHorizonLQR`` (anything with a vectorized ``K(t)`` and a
          reference): ``u = u_d(t) + K(t) s`` with
          ``s = space.error(x, x_d(t), convention=convention)``; ``x_d``,
          ``u_d`` and ``K`` are evaluated at all stage times at once
          (adaptive methods: once per attempted step at its stage times);
        * a static ``control.NonlinearIOSystem`` (no states) with the plant
          state as inputs and the plant input as outputs (called once per
          member and stage);
        * a callable ``u(t, x)``: called with ``x`` of shape (B, n) if it
          supports batches (probed once by comparing with member-by-member
          calls, or set ``vectorized``), else with ``x`` of shape (n,);
        * ``None``: open loop, ``u = u_d(t)`` (or 0 without a reference).
    x0 : array_like, shape (nstates,) or (B, nstates)
        Initial state(s); each must be on the manifold within ``x0_tol``
        (it is then projected exactly onto it). With shape (B, nstates),
        B initial conditions are simulated at once (vectorized).
    t_span : (float, float), optional
        Time interval. Default: the controller's horizon (``timepts`` or
        ``t_span`` of a ``FiniteHorizonLQR``), else the reference's
        ``t_span``. It must lie inside both.
    reference : Reference-like, optional
        Duck-typed: ``state(t)``, ``input(t)`` for scalar or 1-D array ``t``
        and ``t_span``. Default: the controller's reference. Needed for
        ``s``, the metrics and the ``max_error`` test. A gain-scheduled
        controller with a reference of its own keeps using that one for its
        feedback; ``reference`` then only sets what the response is measured
        against. It is evaluated once per time point, vectorized (the stage
        times of the integrator), so its cost is paid once per run.
    dt : float, optional
        Fixed-step methods: the step size (default 1e-3; reduced so that
        the steps fit ``t_span`` and ``sample_time`` exactly). Adaptive
        methods: the initial step (default: chosen from the tolerances).
    method : {"rkmk4", "rk4", "rkmk853", "rkmk45"}, optional
        Integrator (see the module docstring); default ``"rkmk4"``.
    rtol, atol : float, optional
        Adaptive methods: relative and absolute tolerance of the local
        error per step (defaults 1e-6, 1e-9), in the layout of ``s``; the
        global error is typically within ~10·rtol·max|x| on smooth loops.
        Ignored by the fixed-step methods.
    t_eval : array_like, optional
        Adaptive methods: increasing output times inside ``t_span``,
        computed by dense output (they do not limit the step). Default:
        every accepted step (subsampled by ``save_every``). Fixed-step
        methods reject it (they save on their step grid).
    max_step : float, optional
        Adaptive methods: largest step (default unbounded).
    max_steps : int, optional
        Adaptive methods: largest number of step attempts (default 1e5);
        more count as divergence ("max_steps ... exceeded").
    reference_dt : float, optional
        If given, the reference (and the controller's) is replaced for the
        run by its spline copy ``reference.resample(space, dt=reference_dt)``
        (needs a ``resample`` method, e.g. :class:`~ltvgeo.Reference`),
        built once in ~N evaluations; useful when the reference is costly
        per call (flat outputs) and the method evaluates it per step. The
        interpolation error (measured ~1e-14 at 0.05 on the 3D pendulum's
        reference) adds to the integration error; the response is still
        measured against the original reference.
    sample_time : float, optional
        If given, the controller runs at this fixed rate with zero-order
        hold: it is evaluated at ``t0 + k*sample_time`` on the state at that
        time and its output is held until the next sample (the step is
        reduced to ``sample_time / ceil(sample_time / dt)``, so the
        integrator never steps across a sample instant).
    convention : {"consistent", "paper"}, optional
        Error map of ``s`` (and of gain-scheduled controllers).
    max_error : float, optional
        Divergence threshold on ‖s‖ (on the largest velocity magnitude when
        there is no reference). A non-finite state always counts as
        divergence.
    save_every : int, optional
        Keep every ``save_every``-th step in the response (the last time is
        always kept); adaptive methods without ``t_eval``: every
        ``save_every``-th accepted step.
    params : dict, optional
        Parameters overriding the plant's for its accelerations.
    vectorized : bool, optional
        Whether a callable controller accepts a batch (default: probe).
    progress : bool, optional
        Show a tqdm progress bar if tqdm is installed (ignored otherwise).
    x0_tol : float, optional
        Tolerance of the manifold check of ``x0``.

    Returns
    -------
    TrackingResponse
        If the run diverges (non-finite state, ‖s‖ > ``max_error``, or an
        arithmetic/linear-algebra error raised by the plant or controller at
        a non-finite stage state), it stops there: a single run is truncated
        at the last valid state (no NaN in the data); in a batch the
        diverged members' samples after their last valid state are NaN and
        the others go on. ``diverged``, ``diverged_time``,
        ``diverged_cause`` report it (per member in a batch). Adaptive
        methods also stop when the step size collapses or ``max_steps`` is
        exceeded, and report ``stats`` (``nsteps``, ``nrejected``, ``nfev``,
        ``min_step``, ``max_step``); their ``dt`` is the mean step.

    Raises
    ------
    TypeError
        Wrong types of ``plant`` or ``controller``.
    ValueError
        ``x0`` off the manifold or of the wrong shape, ``dt <= 0``,
        ``t_span`` empty or outside the reference's, unknown ``method`` or
        ``convention``, non-positive tolerances, ``t_eval`` not increasing
        or outside ``t_span`` (or given to a fixed-step method).

    Examples
    --------
    A free rigid body spinning about a principal axis, open loop:

    >>> from ltvgeo.simulate import simulate
    >>> space = ProductSpace([SO3("R")])
    >>> J = np.diag([1.0, 2.0, 3.0])
    >>> def acc(t, x, u, params):
    ...     W = x[..., 9:12]
    ...     return np.linalg.solve(J, (u - np.cross(W, W @ J))[..., None])[..., 0]
    >>> body = ManifoldSystem(space, acc, inputs=3, vectorized=True)
    >>> x0 = np.concatenate([np.eye(3).ravel(), [0.0, 0.0, 1.0]])
    >>> resp = simulate(body, None, x0, (0.0, 1.0), dt=0.01)
    >>> R1 = resp.states[:9, -1].reshape(3, 3)
    >>> bool(np.allclose(R1, so3_exp([0.0, 0.0, 1.0]), atol=1e-12))
    True

    The same adaptively, sampled at 11 times:

    >>> resp = simulate(body, None, x0, (0.0, 1.0), method="rkmk853",
    ...                 t_eval=np.linspace(0.0, 1.0, 11))
    >>> R1 = resp.states[:9, -1].reshape(3, 3)
    >>> bool(np.allclose(R1, so3_exp([0.0, 0.0, 1.0]), atol=1e-12))
    True
    >>> resp.stats["nsteps"] < 10
    True
    """
    if not isinstance(plant, ManifoldSystem):
        raise TypeError(f"plant must be a ManifoldSystem, got {type(plant).__name__}")
    if method not in INTEGRATORS:
        raise ValueError(f"method must be one of {INTEGRATORS}, got {method!r}")
    if convention not in ERROR_CONVENTIONS:
        raise ValueError(
            f"convention must be one of {ERROR_CONVENTIONS}, got {convention!r}")
    if dt is not None and not (isinstance(dt, (int, float, np.floating, np.integer))
                               and np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive finite number, got {dt!r}")
    if sample_time is not None and not (np.isfinite(sample_time) and sample_time > 0):
        raise ValueError(f"sample_time must be positive, got {sample_time!r}")
    if isinstance(save_every, bool) or not isinstance(save_every, (int, np.integer)) \
            or save_every < 1:
        raise ValueError(f"save_every must be a positive integer, got {save_every!r}")
    if not (max_error > 0):
        raise ValueError(f"max_error must be positive, got {max_error!r}")
    space = plant.space
    n, m = plant.nstates, plant.ninputs

    law, reference = _as_control_law(controller, plant, reference,
                                     vectorized=vectorized)

    # time grid ---------------------------------------------------------------
    ctrl_span = _controller_span(controller)
    if t_span is None:
        # the controller's horizon binds first (gains may end before the
        # reference does), then the reference's span
        span = ctrl_span
        if span is None and reference is not None:
            span = getattr(reference, "t_span", None)
        if span is None:
            raise ValueError("t_span is required when neither a reference nor the "
                             "controller defines a horizon")
        t_span = span
    try:
        t0, t1 = (float(v) for v in t_span)
    except (TypeError, ValueError):
        raise ValueError(f"t_span must be a pair (t0, t1), got {t_span!r}") from None
    if not (np.isfinite(t0) and np.isfinite(t1) and t1 > t0):
        raise ValueError(f"t_span must satisfy t0 < t1 (finite), got {t_span!r}")
    if reference is not None:
        _check_span(getattr(reference, "t_span", None), t0, t1,
                    "the reference's t_span")
    if isinstance(law, _GainLaw) and reference is not law.reference:
        _check_span(getattr(law.reference, "t_span", None), t0, t1,
                    "the controller's reference's t_span")
    _check_span(ctrl_span, t0, t1, "the controller's horizon")
    reference_src = reference  # what the response is measured against
    if reference_dt is not None:
        reference, law = _tabulate_references(reference, law, space, reference_dt)
    adaptive = method in ADAPTIVE
    hold = 0
    if adaptive:
        t_eval = _check_adaptive_args(rtol, atol, max_step, max_steps, t_eval,
                                      t0, t1)
    else:
        if dt is None:
            dt = 1e-3
        if t_eval is not None:
            raise ValueError(
                f"t_eval is for the adaptive methods {ADAPTIVE}; method "
                f"{method!r} saves on its step grid (use save_every)")
        if sample_time is not None:
            hold = max(1, math.ceil(sample_time / dt - 1e-9))
            dt = sample_time / hold
        nsteps = max(1, math.ceil((t1 - t0) / dt - 1e-9))
        tgrid = t0 + dt * np.arange(nsteps + 1)
        tgrid[-1] = t1
        if nsteps > 1 and tgrid[-2] >= t1:  # pragma: no cover - round-off guard
            tgrid = np.linspace(t0, t1, nsteps + 1)
        hs = np.diff(tgrid)
        tau = np.empty(2 * nsteps + 1)  # stage times: t_n, t_n + h/2, ...
        tau[0::2] = tgrid
        tau[1::2] = tgrid[:-1] + 0.5 * hs

    # initial states ----------------------------------------------------------
    x0 = np.asarray(x0)
    if x0.ndim not in (1, 2) or x0.shape[-1] != n:
        raise ValueError(
            f"x0 must have shape ({n},) or (B, {n}) (state of {space}), got "
            f"{x0.shape}")
    batch = x0.ndim == 2
    if batch and len(x0) == 0:
        raise ValueError("x0 must contain at least one initial state")
    x0 = space.validate(x0, "x0", tol=x0_tol)
    Y = np.atleast_2d(space.project(x0))
    B = len(Y)

    xd_steps = ud_steps = None
    if not adaptive:
        law.prepare(tau)
    # the reference is evaluated once per time point (it may be expensive):
    # a law tracking the same reference already has it at the stage times
    if reference is not None and not adaptive:
        if getattr(law, "reference", None) is reference and hasattr(law, "xd"):
            xd_steps = law.xd[0::2]
        else:
            xd_steps = np.asarray(reference.state(tgrid), dtype=float).reshape(
                nsteps + 1, n)
        if getattr(law, "reference", None) is reference:
            ud_steps = law.ud[0::2]
    acc_fn = _plant_accel(plant, params)
    lay = _Layout(space)
    # validate the plant's output shape once through the public method
    a_chk = np.asarray(plant.acceleration(t0, Y[0], np.zeros(m), params))
    if a_chk.shape != (space.nvel,):  # pragma: no cover - plant checks this
        raise ValueError(f"plant accelerations must have shape ({space.nvel},)")

    if not adaptive:
        save_steps = np.unique(np.r_[np.arange(0, nsteps + 1, save_every), nsteps])
        save_pos = np.full(nsteps + 1, -1)
        save_pos[save_steps] = np.arange(len(save_steps))
        Ns = len(save_steps)
        X_out = np.full((B, Ns, n), np.nan)
        U_out = np.full((B, Ns, m), np.nan)
    last_t = np.full(B, t1)  # time, state, input of the last valid state
    last_x = np.full((B, n), np.nan)
    last_u = np.full((B, m), np.nan)
    div = np.zeros(B, bool)
    div_t = np.full(B, np.nan)
    div_cause = [""] * B
    active = np.arange(B)

    bar = None
    if progress:
        try:
            from tqdm.auto import tqdm

            bar = tqdm(total=1000 if adaptive else nsteps, desc="simulate",
                       unit="‰" if adaptive else "step", leave=False)
        except ImportError:  # optional dependency
            bar = None
    bar_every = 1 if adaptive else max(1, nsteps // 200)

    need_s = reference is not None
    vel_idx = space.velocity_indices
    max_error2 = float(max_error) ** 2
    finite_max = bool(np.isfinite(max_error))
    rkmk = method != "rk4"
    labels_x, labels_s = space.state_labels, space.error_labels
    # the error computed for the divergence test is reused by a gain law
    # tracking the same reference (same point, same time)
    reuse_s = isinstance(law, _GainLaw) and law.reference is reference

    def law_u(j, t, y, s=None):
        if law.uses_error and s is None:
            s = lay.error(y, law.xd[j], convention)
        return law(j, t, y, s)

    def F(j, t, y, u):
        a = acc_fn(t, y, u)
        if rkmk:
            return lay.algebra(y, a)
        return space.vector_field(y, a)

    def check(tk, xdk, y, s=None, act=None, prv=None):
        """Rows of ``y`` (active members) diverged at time tk, and s(y).

        ``xdk`` is x_d(tk) (None without a reference); ``s`` the error of
        ``y`` if already computed; ``act``, ``prv``: the members the rows
        belong to and the last (t, Y, u) (default: those of the fixed-step
        loop).
        """
        act = active if act is None else act
        prev = prev_ref[0] if prv is None else prv
        if need_s:
            # fast path: every state entry enters s, so a NaN/inf anywhere
            # makes ‖s‖² non-finite and the comparison False
            if s is None:
                s = lay.error(y, xdk, convention)
            n2 = np.einsum("bi,bi->b", s, s)
            if np.all(n2 <= max_error2) and (finite_max or np.isfinite(n2).all()):
                return None, s
        elif np.isfinite(y).all() and np.all(np.abs(y[:, vel_idx]) <= max_error):
            return None, s
        bad = ~np.isfinite(y).all(axis=1)
        if need_s:
            big = ~(np.sqrt(np.sum(s * s, axis=1)) <= max_error)
        else:
            big = ~(np.abs(y[:, vel_idx]).max(axis=1) <= max_error)
        big &= ~bad
        out = []
        for r in np.flatnonzero(bad | big):
            b = act[r]
            if bad[r]:
                col = int(np.flatnonzero(~np.isfinite(y[r]))[0])
                cause = (f"state became non-finite at t = {tk:.6g}: {labels_x[col]!r}"
                         f" = {y[r, col]}; last finite state at t = {prev[0]:.6g}")
                last_t[b], last_x[b], last_u[b] = prev[0], prev[1][r], prev[2][r]
            elif need_s:
                col = int(np.argmax(np.abs(s[r])))
                cause = (f"error norm ||s|| = {np.linalg.norm(s[r]):.4g} exceeded "
                         f"max_error = {max_error:g} at t = {tk:.6g} (largest entry "
                         f"{labels_s[col]!r} = {s[r, col]:.4g})")
            else:
                col = int(vel_idx[np.argmax(np.abs(y[r, vel_idx]))])
                cause = (f"velocity {labels_x[col]!r} = {y[r, col]:.4g} exceeded "
                         f"max_error = {max_error:g} at t = {tk:.6g}")
            if batch:
                cause = f"member {b}: {cause}"
            div[b], div_t[b], div_cause[b] = True, tk, cause
            if big[r]:  # the state itself is finite: it is the last valid one
                last_t[b], last_x[b] = tk, y[r]
                last_u[b] = prev[2][r]  # u at tk not computed: hold the last
            out.append(r)
        return np.array(out, dtype=int), s

    u_hold = None
    prev_ref = [(t0, Y, np.full((B, m), np.nan))]
    if adaptive:
        with np.errstate(all="ignore"):
            run = _AdaptiveRun(
                method=method, lay=lay, law=law, acc_fn=acc_fn, check=check,
                reference=reference, need_s=need_s, reuse_s=reuse_s,
                convention=convention, t0=t0, t1=t1, Y=Y, B=B, n=n, m=m,
                rtol=rtol, atol=atol, h0=dt, max_step=max_step,
                max_steps=max_steps, t_eval=t_eval, sample_time=sample_time,
                save_every=save_every, bar=bar)
            run.run()
        active = run.active
        t_out, X_out, U_out = run.t_out, run.X_out, run.U_out
        nsteps = run.stats["nsteps"]
        dt = (t_out[-1] - t0) / max(1, nsteps) if len(t_out) else np.nan
        for b, (t_b, cause) in run.failed.items():  # step-size failures
            div[b], div_t[b] = True, t_b
            div_cause[b] = f"member {b}: {cause}" if batch else cause
            last_t[b], last_x[b], last_u[b] = run.last[b]
        stats = run.stats
    else:
        stats = None
    with np.errstate(all="ignore"):
        for k in range(nsteps + 1 if not adaptive else 0):
            t = tgrid[k]
            gone, s0 = check(t, xd_steps[k] if need_s else None, Y)
            if gone is not None:
                keep = np.setdiff1d(np.arange(len(Y)), gone)
                Y, active = Y[keep], active[keep]
                s0 = None if s0 is None else s0[keep]
                if u_hold is not None:
                    u_hold = u_hold[keep]
                if not len(Y):
                    break
            j = 2 * k
            s_law = s0 if reuse_s else None
            if hold:
                if k % hold == 0 and k < nsteps:  # sample instant: update the hold
                    u_hold = law_u(j, t, Y, s_law)
                u0 = u_hold
            else:
                u0 = law_u(j, t, Y, s_law)
            p = save_pos[k]
            if p >= 0:
                if len(active) == B:
                    X_out[:, p], U_out[:, p] = Y, u0
                else:
                    X_out[active, p], U_out[active, p] = Y, u0
            prev_ref[0] = (t, Y, u0)
            if k == nsteps:
                break
            h = hs[k]
            tm = t + 0.5 * h
            y0 = Y
            y = y0
            try:
                k1 = F(j, t, y0, u0)
                th = (0.5 * h) * k1
                if rkmk:
                    act, dxi = lay.act, lay.dexpinv_th
                    y = act(y0, th, need_hat=False)[0]
                    u = u_hold if hold else law_u(j + 1, tm, y)
                    k2 = dxi(th, F(j + 1, tm, y, u), exact=False)
                    th = (0.5 * h) * k2
                    y = act(y0, th, need_hat=False)[0]
                    u = u_hold if hold else law_u(j + 1, tm, y)
                    k3 = dxi(th, F(j + 1, tm, y, u), exact=False)
                    th = h * k3
                    y = act(y0, th, need_hat=False)[0]
                    u = u_hold if hold else law_u(j + 2, t + h, y)
                    k4 = dxi(th, F(j + 2, t + h, y, u), exact=False)
                    th = (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
                    # fresh array: cleaning in place is safe
                    Y = lay.clean(act(y0, th, need_hat=False)[0])
                else:
                    y = y0 + th
                    k2 = F(j + 1, tm, y, u_hold if hold else law_u(j + 1, tm, y))
                    y = y0 + (0.5 * h) * k2
                    k3 = F(j + 1, tm, y, u_hold if hold else law_u(j + 1, tm, y))
                    y = y0 + h * k3
                    k4 = F(j + 2, t + h, y, u_hold if hold else law_u(j + 2, t + h, y))
                    Y = space.project(y0 + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4))
            except (ArithmeticError, np.linalg.LinAlgError, ValueError) as exc:
                # only a failure on a non-finite stage state is divergence
                if np.isfinite(y).all():
                    raise
                cause = (f"{type(exc).__name__} in the plant or controller at a "
                         f"non-finite stage state during the step from t = {t:.6g}"
                         f": {exc}; last finite state at t = {t:.6g}")
                for r, b in enumerate(active):
                    div[b], div_t[b] = True, t + h
                    div_cause[b] = f"member {b}: {cause}" if batch else cause
                    last_t[b], last_x[b], last_u[b] = t, Y[r], u0[r]
                break
            if bar is not None and (k + 1) % bar_every == 0:
                bar.update(bar_every)
    if bar is not None:
        bar.close()

    # assemble ------------------------------------------------------------------
    if not adaptive:
        t_out = tgrid[save_steps]
    if not batch:
        if div[0]:
            # truncate at the last valid state, appended if not on the save grid
            keep = t_out <= last_t[0] + 1e-12 * max(1.0, abs(t1))
            keep &= np.isfinite(X_out[0]).all(axis=1)
            t_out, X_o, U_o = t_out[keep], X_out[0, keep], U_out[0, keep]
            if not len(t_out) or t_out[-1] < last_t[0]:
                t_out = np.r_[t_out, last_t[0]]
                X_o = np.vstack([X_o, last_x[0]])
                u_last = last_u[0] if np.isfinite(last_u[0]).all() else (
                    U_o[-1] if len(U_o) else np.zeros(m))
                U_o = np.vstack([U_o, u_last])
            if not np.isfinite(U_o).all():  # u at the detection step not computed
                U_o = np.where(np.isfinite(U_o), U_o, 0.0)
            X_out, U_out = X_o[None], U_o[None]
        states = X_out[0].T
        inputs = U_out[0].T
    else:
        if div.all():  # nothing ran to the end: cut the time axis
            alive = np.isfinite(X_out).all(axis=2).any(axis=0)
            cut = int(np.flatnonzero(alive)[-1]) + 1
            t_out, X_out, U_out = t_out[:cut], X_out[:, :cut], U_out[:, :cut]
        states = np.moveaxis(X_out, 2, 0)  # (n, B, N)
        inputs = np.moveaxis(U_out, 2, 0)

    xr = ur = s_out = metrics = None
    if reference is not None:
        if adaptive or reference is not reference_src:
            # one vectorized evaluation of the (original) reference at the
            # output times
            xr = np.asarray(reference_src.state(t_out), dtype=float).reshape(
                len(t_out), n)
            ud_steps = None
        else:
            # every output time is a grid time (truncation happens at steps)
            idx = np.clip(np.searchsorted(tgrid, t_out), 0, nsteps)
            xr = xd_steps[idx]
        if ud_steps is not None:
            ur = ud_steps[idx]
        else:
            ur = np.asarray(reference_src.input(t_out), dtype=float).reshape(
                len(t_out), m)
        xs = np.moveaxis(states, 0, -1)  # (..., N, n)
        with np.errstate(invalid="ignore"):
            s_out = np.moveaxis(space.error(xs, xr, convention=convention), -1, 0)
            metrics = {k: (np.moveaxis(v, -1, 0) if v.ndim == xs.ndim else v)
                       for k, v in _metrics(space, xs, xr).items()}
        xr, ur = xr.T, ur.T

    if batch:
        dv, dvt, dvc = div.copy(), div_t, div_cause
    else:
        dv, dvt, dvc = bool(div[0]), float(div_t[0]), div_cause[0]
    return TrackingResponse(
        t_out, states, inputs, plant=plant, reference=reference_src,
        reference_states=xr, reference_inputs=ur, s=s_out, metrics=metrics,
        diverged=dv, diverged_time=dvt, diverged_cause=dvc, convention=convention,
        method=method, dt=float(dt), sample_time=sample_time, nsteps=nsteps,
        batch=batch, stats=stats,
    )
