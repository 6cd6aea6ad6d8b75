"""Closed-loop simulation on the manifold and tracking responses.

:func:`simulate` integrates a :class:`~ltvgeo.ManifoldSystem` in closed loop
with a controller, with a fixed step or adaptively, keeping the state on
the manifold by construction, vectorized over a batch of initial
conditions. It returns a :class:`TrackingResponse`.

**Methods** (``method=``; :class:`ManifoldIntegrator`):

``"rkmk4"`` (default)
    Runge–Kutta–Munthe-Kaas with the classical RK4 tableau on the group
    acting on the state (positions and velocities additively, ``q ← exp(ŵ)
    q`` on S², ``R ← R exp(η̂)`` on SO(3), a planar rotation on S¹), with
    dexp⁻¹ truncated after the second commutator, ``a ∓ ½ θ × a + 1/12 θ ×
    (θ × a)`` (the next term is O(θ⁴): order 4 is kept). After every step
    the components' round-off clean-up (unit q, ω ⊥ q, one Newton–Schulz
    step for R): the rotations keep the invariants exactly in exact
    arithmetic, the clean-up only stops round-off from accumulating; ω·q is
    conserved by the exact flow when ω̇·q = 0, and the per-step deviation
    of the discrete flow is of the size of the local error, so the tangent
    projection does not lower the order.
``"rk4"``
    Classical RK4 in the embedding ℝⁿ followed by the exact projection
    (SVD polar factor, unit q, ω ⊥ q) after every step; for comparison.
``"rkmk45"``, ``"rkmk853"`` (adaptive)
    The Dormand–Prince pairs 5(4) and 8(5,3) on the group with the
    closed-form so(3) dexp⁻¹ (classical orders 5 and 8 kept), the error
    estimate in the algebra scaled by ``atol + rtol·|x|`` (1 for rotation
    angles), RMS norm, the largest member of a batch deciding (one step
    sequence for the whole batch), PI step control, and dense output at
    ``t_eval`` by the pairs' continuous extensions applied to the algebra
    increment.

Controllers are evaluated at stage times known in advance: a gain schedule
(``FiniteHorizonLQR``) has ``x_d``, ``u_d`` and ``K`` evaluated at all of
them in one vectorized call (per attempted step for the adaptive methods).
The measured speed and accuracy of the methods are on the docs page
"Reproducing the paper" (Integrators and speed).

Modules: :mod:`.api` (``simulate``), :mod:`.laws` (control laws, limits,
noise, disturbances), :mod:`.solvers` (tableaus), :mod:`.integrator`
(:class:`ManifoldIntegrator`), :mod:`.loop` (the stepping loop),
:mod:`.response` (:class:`TrackingResponse`).
"""

from .api import simulate
from .integrator import ADAPTIVE, METHODS, ManifoldIntegrator
from .response import CONVERGED_TOL, TrackingResponse

#: Names of the available integrators.
INTEGRATORS = METHODS

__all__ = ["simulate", "TrackingResponse", "ManifoldIntegrator", "INTEGRATORS",
           "ADAPTIVE", "CONVERGED_TOL"]
