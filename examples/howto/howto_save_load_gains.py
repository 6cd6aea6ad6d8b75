"""
Save and load a gain table
==========================

A finite-horizon LQR is computed offline; on the robot only the table
``K(t)`` is needed. :meth:`~ltvgeo.FiniteHorizonLQR.save` writes it without
pickle — ``.npz`` (numpy) or ``.json`` — and
:meth:`~ltvgeo.FiniteHorizonLQR.load` reads it back, reproducing ``K(t)``
bit for bit.
"""

import json
import tempfile
from pathlib import Path

import numpy as np

import ltvgeo
from ltvgeo.testing import assert_gain_table_equal

plant = ltvgeo.SphericalPendulum()
ref = plant.reference(lambda t: np.stack([np.cos(t), np.sin(t), 4 + 0 * t], -1),
                      (0.0, 3.0))
ltv = ltvgeo.variation_linearize(plant, ref)
lqr = ltvgeo.finite_horizon_lqr(ltv, np.eye(6), np.eye(3), np.eye(6), rtol=1e-6)
print(lqr)

# %%
# Save, load, compare
# -------------------

folder = Path(tempfile.mkdtemp())
lqr.save(folder / "gains.npz")
lqr.save(folder / "gains.json")
for name in ("gains.npz", "gains.json"):
    path = folder / name
    again = ltvgeo.FiniteHorizonLQR.load(path)
    assert_gain_table_equal(lqr, again)  # bit-exact by default
    t = np.linspace(0.0, 3.0, 7)
    print(f"{name}: {path.stat().st_size / 1024:.0f} KiB, "
          f"max |ΔK| = {np.abs(again.K(t) - lqr.K(t)).max():.1e}")

# %%
# What the file holds
# -------------------
# The time grid, ``S`` and ``K`` with their slopes at the nodes (for the
# cubic Hermite interpolation), the weights, the signal names and the
# plant's parameters — enough to check you load the table you meant:

doc = json.loads((folder / "gains.json").read_text())
print(sorted(doc))

# %%
# A loaded table has no reference attached; to run it in closed loop, give
# the reference to :func:`~ltvgeo.simulate` (or to
# :meth:`~ltvgeo.FiniteHorizonLQR.controller`):

again = ltvgeo.FiniteHorizonLQR.load(folder / "gains.npz")
x0 = plant.space.retract(ref.state(0.0), np.r_[0.0, 0.2, 0.0, 0.0, 0.0, 0.0])
resp = ltvgeo.simulate(plant, again, x0, reference=ref, dt=0.005)
print(f"Psi_q: {resp.metrics['psi_q'][0]:.3f} -> {resp.metrics['psi_q'][-1]:.1e}")
