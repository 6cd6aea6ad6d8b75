"""The paper's simulation cases (Section VI) and their parameter sets.

:func:`paper_case` builds, for one of the three systems, the plant, its
flat-output reference, the LQR weights (the paper's Q₁, Q₂, P_T) and the
initial states of Section VI, as a :class:`PaperCase`. Nothing is computed
here beyond the plant and the (lazy) flat-output reference.

The paper prints the 3D pendulum's parameters but not the spherical
pendulum's nor the quadrotor-load's. :data:`PARAMETER_SETS` names the
sets used for them and says where each comes from:

``"printed"``
    The values printed in the paper where it prints them (the 3D pendulum
    of Section VI-A), and ltvgeo's plant defaults where it does not
    (spherical pendulum m = l = 1; quadrotor-load m_Q = 0.5 kg,
    m_L = 0.087 kg, L = 1 m, J = diag(2.32, 2.32, 4)·10⁻³ kg m²).
``"lab"`` (quadrotor-load only)
    The values of the authors' lab's quadrotor-with-load MATLAB code
    (github.com/HybridRobotics/Quad-Load, ``main.m``): the same m_Q, L and
    J, and m_L = 0.5 kg. With it all three Table I trials converge, as in
    the paper's Figs 5–6; with m_L = 0.087 kg trials 2 and 3 do not
    (docs: "Reproducing the paper's simulations").
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._checks import choice, integer, real
from ..systems import Pendulum3D, QuadrotorLoad, SphericalPendulum

__all__ = ["SYSTEMS", "PARAMETER_SETS", "DEFAULT_PARAMS", "ParameterSet",
           "PaperCase", "paper_case"]

#: Names accepted by :func:`paper_case` and the command line.
SYSTEMS = ("pendulum3d", "spherical", "quadload")

_S2 = np.sqrt(2.0)
_S3 = np.sqrt(3.0)
_S6 = np.sqrt(6.0)


@dataclass(frozen=True)
class ParameterSet:
    """A named set of plant parameters and where it comes from.

    Attributes
    ----------
    name : str
    values : dict
        Keyword arguments of the plant constructor (on top of its defaults).
    source : str
        One line: where the values come from and what they do.
    """

    name: str
    values: dict
    source: str


#: Parameter sets by system (see the module docstring).
PARAMETER_SETS = {
    "pendulum3d": {"printed": ParameterSet(
        "printed", {}, "the paper's Section VI-A values (J, m, ρ)")},
    "spherical": {"printed": ParameterSet(
        "printed", {}, "m = l = 1 (the paper prints none)")},
    "quadload": {
        "lab": ParameterSet(
            "lab", {"mL": 0.5},
            "m_L = 0.5 kg, as in the authors' lab's quadrotor-with-load MATLAB "
            "code (HybridRobotics/Quad-Load): all three Table I trials converge"),
        "printed": ParameterSet(
            "printed", {},
            "ltvgeo's defaults, m_L = 0.087 kg (the paper prints no masses): "
            "Table I's trials 2 and 3 do not converge"),
    },
}

#: The parameter set :func:`paper_case` and the demo use by default.
DEFAULT_PARAMS = {"pendulum3d": "printed", "spherical": "printed", "quadload": "lab"}


@dataclass
class PaperCase:
    """One of the paper's simulation set-ups (Section VI).

    Attributes
    ----------
    name : str
        The system (one of :data:`SYSTEMS`).
    plant : ManifoldSystem
    reference : Reference
    Q, R, Qf : ndarray
        LQR weights (the paper's Q₁, Q₂, P_T).
    initial_states : dict of str to ndarray
        The paper's initial conditions, by trial name (``"fig3"``,
        ``"fig4"``, Table I's ``"trial1"`` … ``"trial3"``).
    notes : str
        Where the set-up comes from and what had to be assumed.
    params : ParameterSet
        The parameter set of the plant.
    dt : float
        Integrator step the reproduction uses for this system (the
        quadrotor-load's fast attitude loop needs ≤ 2 ms; 5 ms is unstable).
    """

    name: str
    plant: Any
    reference: Any
    Q: np.ndarray
    R: np.ndarray
    Qf: np.ndarray
    initial_states: dict = field(default_factory=dict)
    notes: str = ""
    params: ParameterSet | None = None
    dt: float = 1e-3

    @property
    def t_span(self) -> tuple[float, float]:
        """Horizon of the reference (and of the LQR)."""
        return self.reference.t_span

    def design(self, *, rtol: float | None = None,
               reference_dt: float | None = None):
        """The reference's table and the finite-horizon LQR designed on it.

        The flat-output reference costs about 0.1 ms per evaluation; its
        checked table (:meth:`Reference.tabulate`, relative error ≤ 1e-12)
        costs microseconds and is what the linearization, the LQR and the
        simulations evaluate.

        Parameters
        ----------
        rtol : float, optional
            Relative tolerance of :func:`~ltvgeo.finite_horizon_lqr`
            (default its own).
        reference_dt : float, optional
            Use a spline copy with this sample spacing
            (:meth:`Reference.resample`) instead of the table.

        Returns
        -------
        reference : Reference
        lqr : FiniteHorizonLQR
        """
        from ..linearize import variation_linearize
        from ..lqr import finite_horizon_lqr

        ref = (self.reference.tabulate() if reference_dt is None
               else self.reference.resample(self.plant, dt=reference_dt))
        kw = {} if rtol is None else {"rtol": rtol}
        lqr = finite_horizon_lqr(variation_linearize(self.plant, ref), self.Q,
                                 self.R, self.Qf, **kw)
        return ref, lqr


def _paper_attitude(t):
    # Section VI-A: R_d(t) = [[c, s, 0], [-s, c, 0], [0, 0, 1]], ω₀ = 1.5
    c, s, z = np.cos(1.5 * t), np.sin(1.5 * t), 0 * t
    return np.array([[c, s, z], [-s, c, z], [z, z, 1 + z]])


def _paper_tension(t):
    # Section VI-B: T_d(t) = 5 [cos(π/6) cos 1.5t, cos(π/6) sin 1.5t, sin(π/6)]
    c = np.cos(np.pi / 6)
    return 5 * np.array([c * np.cos(1.5 * t), c * np.sin(1.5 * t),
                         np.sin(np.pi / 6) + 0 * t])


def _opposite_tension(t):
    # the same T_d read with the opposite sign convention (q_d = +T_d/‖T_d‖)
    return -_paper_tension(t)


def _paper_load_path(t):
    # Section VI-C: x_L(t) = [cos t, sin t, 0.5 t]
    return np.array([np.cos(t), np.sin(t), 0.5 * t])


def _paper_yaw(t):
    # Section VI-C: ψ_d(t) = 0.5 t (printed "≡ 0.5t")
    return 0.5 * t


def _quad_state(xL, vL, q, w, R, W):
    return np.r_[xL, vL, q, w, np.asarray(R, float).ravel(), W].astype(float)


def _pendulum3d(plant, T):
    ref = plant.reference(_paper_attitude, (0.0, T), name="paper VI-A")
    x0 = np.r_[np.diag([1.0, -1.0, -1.0]).ravel(), -1.5, 0.8, 1.0]
    return dict(reference=ref, Q=np.diag([2.0, 2, 2, 5, 5, 5]), R=0.5 * np.eye(3),
                Qf=2.5 * np.eye(6), initial_states={"fig3": x0}, dt=1e-3,
                notes="Section VI-A: R_0 = diag(1, -1, -1) (Ψ_R(0) = 2), "
                      "Ω_0 = [-1.5, 0.8, 1.0]; u_d ≡ 0 on this reference "
                      "(errata item 6).")


def _spherical(plant, T, tension_sign):
    flat = _paper_tension if tension_sign > 0 else _opposite_tension
    ref = plant.reference(flat, (0.0, T), name="paper VI-B")
    x0 = np.r_[-_S2 / 2, 0.0, -_S2 / 2, 0.0, 1.5, 0.0]
    sign = ("" if tension_sign > 0 else
            "; T_d read with the opposite sign (q_d = +T_d/‖T_d‖)")
    return dict(reference=ref, Q=np.diag([50.0, 50, 50, 15, 15, 15]),
                R=0.25 * np.eye(3), Qf=np.eye(6), initial_states={"fig4": x0},
                dt=1e-3, notes="Section VI-B; horizon not given, 10 s assumed" + sign)


def _quadload(plant, T):
    ref = plant.reference(_paper_load_path, _paper_yaw, (0.0, T), name="paper VI-C")
    trials = {  # Table I
        "trial1": _quad_state([0, 5, -1.5], [0, 0, 0], [0, 0, -1], [0, 0, 0],
                              np.diag([1.0, -1, -1]), [0, 0, 0]),
        "trial2": _quad_state([0, 0, 0], [0, -1, -1], [0, _S3 / 2, -0.5],
                              [-0.5, 0, 0], np.eye(3), [1.5, 0, 1]),
        "trial3": _quad_state([-1, 0, 1], [0, 0, 0], [_S2 / 4, _S6 / 4, _S2 / 2],
                              [0, 0, 0], np.eye(3), [0, 0, 0]),
    }
    Q = np.diag(np.r_[0.5 * np.ones(6), np.ones(3), 0.75 * np.ones(9)])
    return dict(reference=ref, Q=Q, R=0.2 * np.eye(4), Qf=0.01 * np.eye(18),
                initial_states=trials, dt=2e-3,
                notes="Section VI-C, Table I; horizon not given, 10 s assumed.")


def paper_case(system: str, *, params: str | None = None,
               horizon: float | None = None, plant_params: dict | None = None,
               tension_sign: int = 1) -> PaperCase:
    """The paper's Section VI set-up for ``system``.

    Parameters
    ----------
    system : {"pendulum3d", "spherical", "quadload"}
    params : str, optional
        Name of the plant parameter set among ``PARAMETER_SETS[system]``
        (default :data:`DEFAULT_PARAMS`: ``"lab"`` for the quadrotor-load,
        ``"printed"`` for the pendulums).
    horizon : float, optional
        Length of the reference and LQR horizon. Defaults: 20 s for the 3D
        pendulum (with the paper's T = 10 s, Ψ_R(T) ≈ 2–3e-3, see the
        reproduction page), 10 s for the others.
    plant_params : dict, optional
        Plant keyword arguments on top of the parameter set (e.g.
        ``{"mL": 0.75}``); the reference and weights stay those of the paper.
    tension_sign : {1, -1}, optional
        Spherical pendulum only: ``1`` reads the paper's flat output T_d as
        the force of the cable on the mass (ltvgeo's convention, q_d =
        −T_d/‖T_d‖, the mass below the pivot); ``-1`` the opposite sign.

    Returns
    -------
    PaperCase

    Examples
    --------
    >>> from ltvgeo.paper import paper_case
    >>> case = paper_case("spherical")
    >>> case.plant.name, case.t_span, sorted(case.initial_states)
    ('spherical_pendulum', (0.0, 10.0), ['fig4'])
    >>> paper_case("quadload").plant.params["mL"]
    0.5
    """
    system = choice(system, "system", SYSTEMS)
    sets = PARAMETER_SETS[system]
    pset = sets[choice(DEFAULT_PARAMS[system] if params is None else params,
                       f"params (for {system})", sets)]
    if integer(tension_sign, "tension_sign") not in (1, -1):
        raise ValueError(f"tension_sign must be 1 or -1, got {tension_sign!r}")
    if tension_sign != 1 and system != "spherical":
        raise ValueError("tension_sign applies to the spherical pendulum only")
    if plant_params is not None and not isinstance(plant_params, dict):
        raise TypeError("plant_params must be a dict, got "
                        f"{type(plant_params).__name__}")
    default_T = 20.0 if system == "pendulum3d" else 10.0
    T = default_T if horizon is None else real(horizon, "horizon", lo=0.0,
                                               lo_open=True)
    kw = {**pset.values, **(plant_params or {})}
    if system == "pendulum3d":
        plant = Pendulum3D(**kw)
        parts = _pendulum3d(plant, T)
    elif system == "spherical":
        plant = SphericalPendulum(**kw)
        parts = _spherical(plant, T, tension_sign)
    else:
        plant = QuadrotorLoad(**kw)
        parts = _quadload(plant, T)
    parts["notes"] += f" Parameters {pset.name!r}: {pset.source}."
    return PaperCase(system, plant, params=pset, **parts)
