"""Bring your own system: a spherical pendulum on a free-flying cart, ℝ³ × S².

The paper does not treat this plant. It is written only as accelerations on
a product space; ltvgeo linearizes it automatically along a reference made
from its flat output (the bob position) and checks the linear model against
the nonlinear dynamics (mismatch ∝ ε², fitted slope 2).

Physics: cart of mass M at x driven by a force F, bob of mass m at
p = x + l q on a massless rod, gravity -g e₃ on both. With a = ẍ + g e₃,

    (M I + m q qᵀ) a = F + m l |q̇|² q,     l ω̇ = -q × a,

solved in closed form by Sherman–Morrison. Run: ``python
examples/byo_cart_pendulum.py``.
"""

import numpy as np

from ltvgeo import (
    S2,
    Euclidean,
    ManifoldSystem,
    ProductSpace,
    Reference,
    variation_linearize,
    verify_linearization,
)

M, m, l, g = 1.5, 0.3, 0.8, 9.81
E3 = np.array([0.0, 0.0, 1.0])


def accelerations(t, x, u, params):
    """Cart acceleration and rod angular acceleration (analytic numpy only)."""
    q, w = x[6:9], x[9:12]
    qdot = np.cross(w, q)
    rhs = u + m * l * (qdot @ qdot) * q
    a = (rhs - m / (M + m) * (q @ rhs) * q) / M  # (M I + m q qᵀ)⁻¹ rhs
    return np.concatenate([a - g * E3, -np.cross(q, a) / l])


space = ProductSpace([Euclidean("x"), S2("q")])
plant = ManifoldSystem(space, accelerations, inputs=["F[0]", "F[1]", "F[2]"],
                       name="cart_pendulum")


def bob_path(t):
    """Flat output: the bob circles and climbs."""
    return np.array([np.cos(0.8 * t), np.sin(0.8 * t), 0.3 * t])


def flat_map(t, p):
    """State (x, v, q, ω) and input F from the bob position (Jets)."""
    acc = p.derivative().derivative() + g * E3
    q = -acc / np.sqrt((acc * acc).sum(axis=-1))[..., None]
    x = p - l * q
    v = x.derivative()
    w = np.cross(q, q.derivative())
    F = M * (v.derivative() + g * E3) + m * acc
    return np.concatenate([x, v, q, w], axis=-1), F


ref = Reference.from_flat_outputs(flat_map, [bob_path], [4], (0.0, 10.0),
                                  name="climbing circle")


def main():
    t = np.linspace(0, 10, 201)
    print(f"plant: {plant}")
    print(f"reference residual (relative): "
          f"{ref.residual(plant, t, relative=True).max():.2e}")
    ltv = variation_linearize(plant, ref)
    print(f"linear model: {ltv}")
    print(f"|C B| max over the span: "
          f"{np.abs(ltv.constraint(t) @ ltv.B(t)).max():.2e}")
    report = verify_linearization(plant, ref, horizon=1.0)
    print(report)
    return report


if __name__ == "__main__":
    main()
