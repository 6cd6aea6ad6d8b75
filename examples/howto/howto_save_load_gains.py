"""
Save, load and export a gain table
==================================

A finite-horizon LQR is computed offline; on the robot only the table
``K(t)`` is needed (the paper's Remark 8). :meth:`~ltvgeo.FiniteHorizonLQR.save`
writes it without pickle — ``.npz`` (numpy) or ``.json`` — and
:meth:`~ltvgeo.FiniteHorizonLQR.load` reads it back, reproducing ``K(t)``
bit for bit. :meth:`~ltvgeo.FiniteHorizonLQR.export` samples it at a fixed
rate for a table look-up on an embedded target: a CSV file, or a C99 header
with one function ``ltvgeo_gain(t, K)``. The gains use python-control's sign:
the law is ``u = u_d(t) - K(t) s``.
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
# A name without ``.npz`` or ``.json`` gets ``.npz`` appended, on saving and
# on loading alike.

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
# The time grid, ``S`` and ``K`` with their first and second derivatives
# at the nodes (for the quintic Hermite interpolation), the weights, the
# signal names and the plant's parameters — enough to check you load the
# table you meant:

doc = json.loads((folder / "gains.json").read_text())
print(sorted(doc))

# %%
# A file that is not a gain table — damaged, truncated, from another
# program — raises one exception, :class:`~ltvgeo.GainFileError` (a
# ``ValueError``), naming the file and what is wrong:

(folder / "broken.json").write_text((folder / "gains.json").read_text()[:100])
try:
    ltvgeo.FiniteHorizonLQR.load(folder / "broken.json")
except ltvgeo.GainFileError as exc:
    print(exc)

# %%
# A loaded table has no reference attached; to run it in closed loop, give
# the reference to :func:`~ltvgeo.simulate` (or to
# :meth:`~ltvgeo.FiniteHorizonLQR.controller`):

again = ltvgeo.FiniteHorizonLQR.load(folder / "gains.npz")
x0 = plant.space.retract(ref.state(0.0), np.r_[0.0, 0.2, 0.0, 0.0, 0.0, 0.0])
resp = ltvgeo.simulate(plant, again, x0, reference=ref, dt=0.005)
print(f"Psi_q: {resp.metrics['psi_q'][0]:.3f} -> {resp.metrics['psi_q'][-1]:.1e}")

# %%
# Export for an embedded target
# -----------------------------
# The C header holds the time grid, the gains and the look-up function.
# Linear interpolation between samples 1/rate apart is accurate to
# h²/8 max|K̈| (the bound is computed and returned); ``"hermite"`` stores the
# slopes too, twice the memory for an error ~ h⁴. The return value says what
# it costs and how accurate it is:

for interp in ("linear", "hermite"):
    out = lqr.export(folder / f"gains_{interp}.h", rate=100.0,
                     interpolation=interp)
    print(f"{interp:8s}: {len(out.timepts)} samples, {out.nbytes / 1024:.1f} KiB, "
          f"max |K - K_table| = {out.max_error:.1e} (max |K| = "
          f"{np.abs(lqr.K_table).max():.2f})")
print("\n".join((folder / "gains_linear.h").read_text().splitlines()[:12]))

# %%
# On the target, with ``s`` the error state and ``u_d`` the reference input::
#
#     #include "gains_linear.h"
#     ltvgeo_gain_real K[LTVGEO_GAIN_NINPUTS][LTVGEO_GAIN_NSTATES];
#     ltvgeo_gain(t, K);                 /* 0 inside the horizon */
#     for (i = 0; i < LTVGEO_GAIN_NINPUTS; ++i) {
#         u[i] = u_d[i];
#         for (j = 0; j < LTVGEO_GAIN_NSTATES; ++j) u[i] -= K[i][j] * s[j];
#     }
#
# ``rate=...`` with ``.csv`` writes the same samples as a table for other
# tools:

out = lqr.export(folder / "gains.csv", rate=20.0)
print((folder / "gains.csv").read_text().splitlines()[0][:80], "...")
