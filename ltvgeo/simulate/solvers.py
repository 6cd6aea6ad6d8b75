"""Runge–Kutta tableaus as small objects, constants from the literature.

Each :class:`Tableau` holds the Butcher coefficients of an explicit method,
optionally an embedded error estimate and a continuous extension (dense
output), typed from the publications named in ``source``. The integrators
(:mod:`ltvgeo.simulate.integrator`) apply them on the manifold; the tests
check the order conditions and compare with scipy's copies when present.

Conventions: stages are numbered from 0; ``E`` (and ``E3``) weight the
``nstages + 1`` derivatives of a step, the last one being the derivative at
the new point (FSAL); the dense output has ``len(c_extra)`` extra stages
whose coefficients ``a_extra`` weight all earlier derivatives, and is
evaluated in Hairer's form ::

    θ(σ) = σ (r₁ + (1−σ)(r₂ + σ (r₃ + (1−σ)(r₄ + σ (r₅ + ...)))))
    r₁ = Δ,  r₂ = h k₀ − Δ,  r₃ = Δ − h k_new − r₂,  r₄₊ = h D k

with ``Δ = h Σ bᵢ kᵢ`` the increment of the step.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

__all__ = ["Tableau", "DenseOutput", "RK4", "DOPRI5", "DOP853", "TABLEAUS"]


@dataclass(frozen=True)
class DenseOutput:
    """Continuous extension of an embedded pair (Hairer's form).

    Attributes
    ----------
    D : ndarray, shape (p, nstages + 1 + len(c_extra))
        Weights of the terms ``r₄ ...`` (one row each).
    a_extra : ndarray, shape (len(c_extra), nstages + 1 + len(c_extra))
        Coefficients of the extra stages (lower triangular in the extras).
    c_extra : ndarray
        Nodes of the extra stages.
    degree : int
        Degree of the interpolating polynomial.
    """

    D: NDArray
    a_extra: NDArray
    c_extra: NDArray
    degree: int


@dataclass(frozen=True)
class Tableau:
    """Butcher tableau of an explicit Runge–Kutta method (with an optional
    embedded error estimate and dense output).

    Attributes
    ----------
    name : str
    A : ndarray, shape (s, s)
        Strictly lower triangular stage coefficients.
    b : ndarray, shape (s,)
        Weights of the solution.
    c : ndarray, shape (s,)
        Nodes.
    order : int
        Classical order of the solution.
    error_order : int or None
        Order of the (lower-order) error estimate, None without one.
    E : ndarray, shape (s + 1,) or None
        Weights of the error estimate over the stages and the derivative at
        the new point.
    E3 : ndarray, shape (s + 1,) or None
        Second estimate (DOP853's 3rd-order one), combined as in Hairer's
        code.
    dense : DenseOutput or None
    source : str
        Where the constants come from.
    nstages : int
        Number of stages ``s`` (derived).
    """

    name: str
    A: NDArray
    b: NDArray
    c: NDArray
    order: int
    error_order: int | None = None
    E: NDArray | None = None
    E3: NDArray | None = None
    dense: DenseOutput | None = None
    source: str = ""
    nstages: int = field(init=False, repr=False, compare=False)
    _rows: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        for name in ("A", "b", "c", "E", "E3"):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, np.asarray(v, dtype=float))
        # nonzero pattern of each row of A, for cheap stage combinations
        rows = tuple(np.flatnonzero(self.A[i, :i]) for i in range(len(self.b)))
        object.__setattr__(self, "_rows", rows)
        object.__setattr__(self, "nstages", len(self.b))

    @property
    def embedded(self) -> bool:
        """Whether the tableau has an error estimate."""
        return self.E is not None

    @cached_property
    def stability_interval(self) -> float:
        """End ``x`` of the real stability interval: ``|R(−y)| ≤ 1`` on
        ``0 ≤ y ≤ x``.

        ``R(z) = 1 + Σₖ (bᵀ A^{k−1} 𝟙) zᵏ`` is the stability polynomial of
        the explicit method (degree ``nstages``; Hairer & Wanner, Solving
        ODEs II, Sec. IV.2); ``x`` is its smallest crossing of ``|R| = 1``
        on the negative real axis (2.7853 for the classical RK4).

        Returns
        -------
        float
            ``inf`` if ``|R(−y)|`` never exceeds 1.
        """
        coef, v = [1.0], np.ones(self.nstages)
        for k in range(1, self.nstages + 1):
            coef.append(float(self.b @ v) * (-1.0) ** k)  # R(−y) in powers of y
            v = self.A @ v
        p = np.polynomial.Polynomial(coef)
        ends = sorted(r.real for q in (p - 1.0, p + 1.0) for r in q.roots()
                      if abs(r.imag) <= 1e-9 * abs(r) and r.real > 1e-9)
        for r in ends:  # a crossing, not a touch
            if abs(p(r * (1 + 1e-9))) > 1.0:
                return float(r)
        return float(np.inf)

    def nonzero(self, i: int) -> NDArray:
        """Indices ``j`` of the nonzero ``a_ij`` of stage ``i``.

        Parameters
        ----------
        i : int
            Stage index (1 ... s − 1).

        Returns
        -------
        ndarray of int
        """
        return self._rows[i]


def _lower(rows, n):
    """An n × n strictly lower triangular matrix from its rows (row i: i values)."""
    A = np.zeros((n, n))
    for i, r in enumerate(rows, start=1):
        A[i, : len(r)] = r
    return A


#: Classical fourth-order Runge–Kutta method (W. Kutta, "Beitrag zur
#: näherungsweisen Integration totaler Differentialgleichungen", Z. Math.
#: Phys. 46, 1901; Hairer, Nørsett & Wanner, Solving ODEs I, Table II.1.2).
RK4 = Tableau(
    name="RK4",
    A=_lower([[1 / 2], [0, 1 / 2], [0, 0, 1]], 4),
    b=[1 / 6, 1 / 3, 1 / 3, 1 / 6],
    c=[0, 1 / 2, 1 / 2, 1],
    order=4,
    source="Kutta (1901); Hairer, Nørsett & Wanner, Solving ODEs I, Table II.1.2",
)

# Dormand & Prince 5(4), J. R. Dormand and P. J. Prince, "A family of embedded
# Runge-Kutta formulae", J. Comput. Appl. Math. 6 (1980) 19-26, Table 2
# (Hairer, Nørsett & Wanner, Table II.5.2). FSAL: the 7th stage is the
# derivative at the new point.
_DP5_B = [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84]
_DP5_BHAT = [5179 / 57600, 0, 7571 / 16695, 393 / 640, -92097 / 339200,
             187 / 2100, 1 / 40]
#: Dormand–Prince 5(4) with Shampine's dense output of order 4 (L. F.
#: Shampine, "Some practical Runge-Kutta formulas", Math. Comp. 46 (1986)
#: 135-150; the coefficients d₁ ... d₇ of Hairer & Wanner's code dopri5).
DOPRI5 = Tableau(
    name="DOPRI5",
    A=_lower([[1 / 5],
              [3 / 40, 9 / 40],
              [44 / 45, -56 / 15, 32 / 9],
              [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729],
              [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656]], 6),
    b=_DP5_B,
    c=[0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1],
    order=5,
    error_order=4,
    E=np.array(_DP5_B + [0.0]) - np.array(_DP5_BHAT),
    dense=DenseOutput(
        D=np.array([[-12715105075 / 11282082432, 0, 87487479700 / 32700410799,
                     -10690763975 / 1880347072, 701980252875 / 199316789632,
                     -1453857185 / 822651844, 69997945 / 29380423]]),
        a_extra=np.zeros((0, 7)), c_extra=np.zeros(0), degree=4),
    source="Dormand & Prince (1980), Table 2; dense output Shampine (1986) as in "
           "Hairer & Wanner's dopri5",
)


def _sparse_rows(n, rows):
    """A matrix with ``n`` columns from {row: {column (1-based): value}}."""
    M = np.zeros((len(rows), n))
    for r, entries in enumerate(rows):
        for col, v in entries.items():
            M[r, col - 1] = v
    return M


# DOP853: E. Hairer, S. P. Nørsett and G. Wanner, Solving Ordinary Differential
# Equations I, 2nd ed., Springer 1993, Section II.10, with the coefficients of
# the authors' code dop853.f (Dormand–Prince 8(5,3)); stage numbers as there
# (1-based): stage 13 is the derivative at the new point, 14-16 the extra
# stages of the dense output of order 7.
_DOP853_A = _sparse_rows(12, [
    {},
    {1: 5.26001519587677318785587544488e-2},
    {1: 1.97250569845378994544595329183e-2, 2: 5.91751709536136983633785987549e-2},
    {1: 2.95875854768068491816892993775e-2, 3: 8.87627564304205475450678981324e-2},
    {1: 2.41365134159266685502369798665e-1, 3: -8.84549479328286085344864962717e-1,
     4: 9.24834003261792003115737966543e-1},
    {1: 3.7037037037037037037037037037e-2, 4: 1.70828608729473871279604482173e-1,
     5: 1.25467687566822425016691814123e-1},
    {1: 3.7109375e-2, 4: 1.70252211019544039314978060272e-1,
     5: 6.02165389804559606850219397283e-2, 6: -1.7578125e-2},
    {1: 3.70920001185047927108779319836e-2, 4: 1.70383925712239993810214054705e-1,
     5: 1.07262030446373284651809199168e-1, 6: -1.53194377486244017527936158236e-2,
     7: 8.27378916381402288758473766002e-3},
    {1: 6.24110958716075717114429577812e-1, 4: -3.36089262944694129406857109825e0,
     5: -8.68219346841726006818189891453e-1, 6: 2.75920996994467083049415600797e1,
     7: 2.01540675504778934086186788979e1, 8: -4.34898841810699588477366255144e1},
    {1: 4.77662536438264365890433908527e-1, 4: -2.48811461997166764192642586468e0,
     5: -5.90290826836842996371446475743e-1, 6: 2.12300514481811942347288949897e1,
     7: 1.52792336328824235832596922938e1, 8: -3.32882109689848629194453265587e1,
     9: -2.03312017085086261358222928593e-2},
    {1: -9.3714243008598732571704021658e-1, 4: 5.18637242884406370830023853209e0,
     5: 1.09143734899672957818500254654e0, 6: -8.14978701074692612513997267357e0,
     7: -1.85200656599969598641566180701e1, 8: 2.27394870993505042818970056734e1,
     9: 2.49360555267965238987089396762e0, 10: -3.0467644718982195003823669022e0},
    {1: 2.27331014751653820792359768449e0, 4: -1.05344954667372501984066689879e1,
     5: -2.00087205822486249909675718444e0, 6: -1.79589318631187989172765950534e1,
     7: 2.79488845294199600508499808837e1, 8: -2.85899827713502369474065508674e0,
     9: -8.87285693353062954433549289258e0, 10: 1.23605671757943030647266201528e1,
     11: 6.43392746015763530355970484046e-1},
])
_DOP853_B = _sparse_rows(12, [{
    1: 5.42937341165687622380535766363e-2, 6: 4.45031289275240888144113950566e0,
    7: 1.89151789931450038304281599044e0, 8: -5.8012039600105847814672114227e0,
    9: 3.1116436695781989440891606237e-1, 10: -1.52160949662516078556178806805e-1,
    11: 2.01365400804030348374776537501e-1, 12: 4.47106157277725905176885569043e-2}])[0]
_DOP853_C = [0.0, 0.526001519587677318785587544488e-01,
             0.789002279381515978178381316732e-01,
             0.118350341907227396726757197510e+00,
             0.281649658092772603273242802490e+00,
             0.333333333333333333333333333333e+00, 0.25e+00,
             0.307692307692307692307692307692e+00,
             0.651282051282051282051282051282e+00, 0.6e+00,
             0.857142857142857142857142857142e+00, 1.0]
# 5th-order estimate (er₁ ... er₁₂ of dop853.f) and the 3rd-order one,
# b − b̂ with b̂ = (bhh₁, bhh₂, bhh₃) at stages 1, 9, 12
_DOP853_E5 = _sparse_rows(13, [{
    1: 0.1312004499419488073250102996e-01, 6: -0.1225156446376204440720569753e+01,
    7: -0.4957589496572501915214079952e+00, 8: 0.1664377182454986536961530415e+01,
    9: -0.3503288487499736816886487290e+00, 10: 0.3341791187130174790297318841e+00,
    11: 0.8192320648511571246570742613e-01,
    12: -0.2235530786388629525884427845e-01}])[0]
_DOP853_E3 = np.r_[_DOP853_B, 0.0] - _sparse_rows(13, [{
    1: 0.244094488188976377952755905512e+00, 9: 0.733846688281611857341361741547e+00,
    12: 0.220588235294117647058823529412e-01}])[0]
_DOP853_A_EXTRA = _sparse_rows(16, [
    {1: 5.61675022830479523392909219681e-2, 7: 2.53500210216624811088794765333e-1,
     8: -2.46239037470802489917441475441e-1, 9: -1.24191423263816360469010140626e-1,
     10: 1.5329179827876569731206322685e-1, 11: 8.20105229563468988491666602057e-3,
     12: 7.56789766054569976138603589584e-3, 13: -8.298e-3},
    {1: 3.18346481635021405060768473261e-2, 6: 2.83009096723667755288322961402e-2,
     7: 5.35419883074385676223797384372e-2, 8: -5.49237485713909884646569340306e-2,
     11: -1.08347328697249322858509316994e-4, 12: 3.82571090835658412954920192323e-4,
     13: -3.40465008687404560802977114492e-4, 14: 1.41312443674632500278074618366e-1},
    {1: -4.28896301583791923408573538692e-1, 6: -4.69762141536116384314449447206e0,
     7: 7.68342119606259904184240953878e0, 8: 4.06898981839711007970213554331e0,
     9: 3.56727187455281109270669543021e-1, 13: -1.39902416515901462129418009734e-3,
     14: 2.9475147891527723389556272149e0, 15: -9.15095847217987001081870187138e0},
])
_DOP853_D = _sparse_rows(16, [
    {1: -0.84289382761090128651353491142e+01, 6: 0.56671495351937776962531783590e+00,
     7: -0.30689499459498916912797304727e+01, 8: 0.23846676565120698287728149680e+01,
     9: 0.21170345824450282767155149946e+01, 10: -0.87139158377797299206789907490e+00,
     11: 0.22404374302607882758541771650e+01, 12: 0.63157877876946881815570249290e+00,
     13: -0.88990336451333310820698117400e-01, 14: 0.18148505520854727256656404962e+02,
     15: -0.91946323924783554000451984436e+01,
     16: -0.44360363875948939664310572000e+01},
    {1: 0.10427508642579134603413151009e+02, 6: 0.24228349177525818288430175319e+03,
     7: 0.16520045171727028198505394887e+03, 8: -0.37454675472269020279518312152e+03,
     9: -0.22113666853125306036270938578e+02, 10: 0.77334326684722638389603898808e+01,
     11: -0.30674084731089398182061213626e+02, 12: -0.93321305264302278729567221706e+01,
     13: 0.15697238121770843886131091075e+02, 14: -0.31139403219565177677282850411e+02,
     15: -0.93529243588444783865713862664e+01, 16: 0.35816841486394083752465898540e+02},
    {1: 0.19985053242002433820987653617e+02, 6: -0.38703730874935176555105901742e+03,
     7: -0.18917813819516756882830838328e+03, 8: 0.52780815920542364900561016686e+03,
     9: -0.11573902539959630126141871134e+02, 10: 0.68812326946963000169666922661e+01,
     11: -0.10006050966910838403183860980e+01, 12: 0.77771377980534432092869265740e+00,
     13: -0.27782057523535084065932004339e+01, 14: -0.60196695231264120758267380846e+02,
     15: 0.84320405506677161018159903784e+02, 16: 0.11992291136182789328035130030e+02},
    {1: -0.25693933462703749003312586129e+02, 6: -0.15418974869023643374053993627e+03,
     7: -0.23152937917604549567536039109e+03, 8: 0.35763911791061412378285349910e+03,
     9: 0.93405324183624310003907691704e+02, 10: -0.37458323136451633156875139351e+02,
     11: 0.10409964950896230045147246184e+03, 12: 0.29840293426660503123344363579e+02,
     13: -0.43533456590011143754432175058e+02, 14: 0.96324553959188282948394950600e+02,
     15: -0.39177261675615439165231486172e+02,
     16: -0.14972683625798562581422125276e+03},
])

#: Dormand–Prince 8(5,3) with its dense output of order 7 (DOP853).
DOP853 = Tableau(
    name="DOP853",
    A=_DOP853_A,
    b=_DOP853_B,
    c=_DOP853_C,
    order=8,
    error_order=7,
    E=_DOP853_E5,
    E3=_DOP853_E3,
    dense=DenseOutput(D=_DOP853_D, a_extra=_DOP853_A_EXTRA,
                      c_extra=np.array([0.1, 0.2, 0.777777777777777777777777777778]),
                      degree=7),
    source="Hairer, Nørsett & Wanner, Solving ODEs I (1993), Sec. II.10; "
           "coefficients of dop853.f",
)

#: The tableaus by name.
TABLEAUS = {t.name: t for t in (RK4, DOPRI5, DOP853)}
