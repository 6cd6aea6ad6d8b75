"""
Reproducing the paper's simulations (figures 3–7)
=================================================

Section VI of Wu & Sreenath.

One function per figure; each prints a table of outcomes ("converged",
"not converged", "diverged", as :meth:`ltvgeo.TrackingResponse.outcome`
defines them), final errors and the time after which they stay small, for
the package's consistent error map and for the paper's printed maps
(2)/(4) (``convention="paper"``). Fig. 4 reads the paper's tension T_d
with both signs. The quadrotor-load trials run with both parameter sets
(``"lab"``: m_L = 0.5 kg, the authors' lab code; ``"printed"``: ltvgeo's
defaults, m_L = 0.087 kg) and also with the geodesic map
(``convention="geodesic"``), and report how much of each
trial's initial error still converges (α*). ``python -m ltvgeo reproduce``
runs the same code and writes the figures.

Set ``LTVGEO_FAST=1`` for a smoke test (3 s horizons, coarse steps, one
parameter set, no attraction scan; about a minute instead of ten). Pass a
directory as the first argument to write the PNG figures there.

The numbers are discussed on the documentation page "Reproducing the
paper" (docs/reproduction.rst).
"""

from __future__ import annotations

import sys

from ltvgeo.paper import (
    format_reproduction,
    reproduce_fig3,
    reproduce_fig4,
    reproduce_fig7,
    reproduce_quadload,
)


def fig3(out=None):
    """3D pendulum from Ψ_R(0) = 2, horizons 10 s (paper) and 20 s."""
    res = reproduce_fig3(out)
    print(format_reproduction(res), "\n")
    return res


def fig4(out=None):
    """Spherical pendulum from q₀ = [−√2/2, 0, −√2/2], ω₀ = [0, 1.5, 0];
    the tension T_d read with ltvgeo's sign and with the opposite one."""
    res = reproduce_fig4(out)
    print(format_reproduction(res), "\n")
    return res


def fig5_6(out=None):
    """Quadrotor with a load, Table I trials 1–3 (and trial 3 mirrored),
    parameter sets "lab" and "printed"."""
    res = reproduce_quadload(out)
    print(format_reproduction(res), "\n")
    return res


def fig7(out=None, nominal=None):
    """Load mass +50 % and −10 %, controller of the nominal model."""
    res = reproduce_fig7(out, nominal=nominal)
    print(format_reproduction(res), "\n")
    return res


def main(out=None) -> dict:
    """Run every figure; returns their results by figure name."""
    if out is not None:
        from pathlib import Path

        Path(out).mkdir(parents=True, exist_ok=True)
    results = {"fig3": fig3(out), "fig4": fig4(out)}
    results["fig5_6"] = fig5_6(out)
    results["fig7"] = fig7(out, nominal=results["fig5_6"])
    return results


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
