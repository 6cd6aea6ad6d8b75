"""The gain table of a finite-horizon LQR: :class:`FiniteHorizonLQR`.

The table stores, at the nodes of its time grid, the Riccati solution S,
the gain ``K = R⁻¹ Bᵀ S`` (python-control's and Drake's sign: the tracking
law is ``u = u_d(t) - K(t) s``) and their first two time derivatives, and
interpolates both by piecewise quintic Hermite polynomials (6th order,
:mod:`ltvgeo.lqr.hermite`; tables with first derivatives only, such as
files of format ``/2``, interpolate by cubic Hermite), so it needs no
access to the LTV model. It is saved and loaded without pickle
(:mod:`ltvgeo.lqr.files`), exported for embedded targets, and turned into a
python-control I/O system by :meth:`FiniteHorizonLQR.controller`.
"""

from __future__ import annotations

import functools
import warnings
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _checks
from ..spaces.base import BatchMaps
from . import files
from .files import GainExport
from .hermite import hermite

__all__ = ["FiniteHorizonLQR"]


class FiniteHorizonLQR:
    """Gain table of a finite-horizon time-varying LQR.

    Created by :func:`finite_horizon_lqr` or :meth:`load`; not meant to be
    modified after construction.

    Parameters
    ----------
    timepts : array_like (N,)
        Strictly increasing grid.
    S, dS : array_like (N, n, n)
        Riccati solution and its time derivative at the nodes.
    K, dK : array_like (N, m, n)
        Gain ``K = R⁻¹ Bᵀ S`` (the law is ``u = u_d - K s``) and its time
        derivative at the nodes.
    Q, R, Qf : array_like
        Weights (recorded).
    ddS, ddK : array_like, optional
        Second time derivatives of S (N, n, n) and K (N, m, n) at the
        nodes, both or neither: with them the table interpolates by quintic
        Hermite, without them by cubic Hermite.
    state_labels, input_labels : list of str, optional
        Names of s and u (default ``s[i]``, ``u[i]``).
    params : dict, optional
        Plant parameters, JSON-compatible.
    method : str, optional
        How the table was computed (recorded).
    extrapolate : {"error", "hold"}, optional
        Policy outside ``[timepts[0], timepts[-1]]``.
    interpolation : {"quintic_hermite", "cubic_hermite"}, optional
        Default from ``ddS``/``ddK``; if given it must agree with them.
    plant, reference : object, optional
        Used by :meth:`controller` (not saved).
    info : dict, optional
        Diagnostics (not saved; see :func:`finite_horizon_lqr`).
    coordinates : {"full", "reduced"}, optional
        Coordinates the LQR problem was posed in (recorded; the table always
        acts on the full error s, see :func:`finite_horizon_lqr`).
    tabulate_reference : bool, optional
        Replace a smooth ``reference`` by its checked table on first use
        (see :attr:`reference`; what ``finite_horizon_lqr(tabulate=True)``
        asks for).

    Attributes
    ----------
    timepts : ndarray (N,)
        Grid on which S and K are stored.
    S_table, dS_table : ndarray (N, n, n)
        Riccati solution and its time derivative on the grid.
    K_table, dK_table : ndarray (N, m, n)
        Gain and its time derivative on the grid.
    ddS_table, ddK_table : ndarray or None
        Second time derivatives on the grid (None for a cubic table).
    Q, R, Qf : ndarray
        Weights.
    state_labels, input_labels : list of str
    params : dict
        The plant's parameters (JSON-compatible), empty for a generic LTV.
    method : str
    extrapolate : {"error", "hold"}
        Policy for times outside ``[timepts[0], timepts[-1]]``: raise a
        ``ValueError`` (default) or hold the end values.
    interpolation : {"quintic_hermite", "cubic_hermite"}
        ``"quintic_hermite"`` (error ~ h⁶/46080 max|S⁽⁶⁾| between nodes h
        apart) when the second derivatives are stored, else
        ``"cubic_hermite"`` (~ h⁴/384 max|S⁽⁴⁾|).
    coordinates : {"full", "reduced"}
        ``"reduced"``: the gains were computed on z with ``s = N(t) z``;
        ``K(t)`` and ``S(t)`` vanish on the constrained directions
        (``S Cᵀ = 0``, ``K Cᵀ = 0``).
    plant, reference : object or None
        Kept from the LTV system (not saved).
    info : dict
        Diagnostics of the solver (not saved); ``"note"`` says when a file
        of an older format was converted on loading.
    """

    def __init__(self, timepts, S, dS, K, dK, Q, R, Qf, *, ddS=None, ddK=None,
                 state_labels=None,
                 input_labels=None, params=None, method="magnus",
                 extrapolate="error", interpolation=None,
                 plant=None, reference=None, info=None, coordinates="full",
                 tabulate_reference=False):
        self.timepts = _checks.time_grid(timepts, "timepts")
        N = len(self.timepts)
        self.S_table = _checks.real_array(S, "S", ndim=3)
        n = self.S_table.shape[-1]
        self.K_table = _checks.real_array(K, "K", ndim=3)
        m = self.K_table.shape[1]
        self.dS_table = _checks.real_array(dS, "dS", shape=(N, n, n))
        self.dK_table = _checks.real_array(dK, "dK", shape=(N, m, n))
        _checks.real_array(S, "S", shape=(N, n, n))
        _checks.real_array(K, "K", shape=(N, m, n))
        self.Q = _checks.real_array(Q, "Q", shape=(n, n))
        self.R = _checks.real_array(R, "R", shape=(m, m))
        self.Qf = _checks.real_array(Qf, "Qf", shape=(n, n))
        self.ddS_table, self.ddK_table, interpolation = _second_derivatives(
            ddS, ddK, interpolation, (N, n, n), (N, m, n))
        self.extrapolate = _checks.choice(extrapolate, "extrapolate",
                                          files.EXTRAPOLATE)
        self.coordinates = _checks.choice(coordinates, "coordinates",
                                          files.COORDINATES)
        self.state_labels = _labels(state_labels, n, "s", "state_labels")
        self.input_labels = _labels(input_labels, m, "u", "input_labels")
        self.params = dict(params or {})
        self.method = method
        self.interpolation = interpolation
        self.plant = plant
        self._reference = reference
        self._tabulate_reference = bool(tabulate_reference)
        self.info = dict(info or {})
        tp = self.timepts
        self._Ssp = hermite(tp, self.S_table, self.dS_table, self.ddS_table)
        self._Ksp = hermite(tp, self.K_table, self.dK_table, self.ddK_table)

    @property
    def reference(self):
        """The reference the gains track (kept from the LTV system, not saved).

        With ``finite_horizon_lqr(tabulate=True)`` a smooth reference is
        replaced, on first use, by its checked table
        (:meth:`Reference.tabulate`, relative error 1e-12), which the
        controller and :func:`~ltvgeo.simulate` evaluate in microseconds.
        """
        ref = self._reference
        if self._tabulate_reference:
            self._tabulate_reference = False
            if getattr(ref, "table", True) is None \
                    and getattr(ref, "breakpoints", 0) is None \
                    and callable(getattr(ref, "tabulate", None)):
                self._reference = ref = ref.tabulate()
        return ref

    @reference.setter
    def reference(self, value):
        self._reference, self._tabulate_reference = value, False

    # ------------------------------------------------------------------
    @property
    def nstates(self) -> int:
        """Number n of error states."""
        return self.S_table.shape[-1]

    @property
    def ninputs(self) -> int:
        """Number m of inputs."""
        return self.K_table.shape[1]

    @property
    def t_span(self) -> tuple[float, float]:
        """Horizon ``(timepts[0], timepts[-1])``."""
        return float(self.timepts[0]), float(self.timepts[-1])

    def _t(self, t) -> NDArray:
        t = _checks.real_array(t, "t", ndim=(0, 1))
        t0, t1 = self.t_span
        if self.extrapolate == "error":
            tol = _checks.span_tol(t0, t1)
            if t.size and (t.min() < t0 - tol or t.max() > t1 + tol):
                raise ValueError(
                    f"t = {t.min():g}..{t.max():g} outside the LQR horizon "
                    f"[{t0:g}, {t1:g}] (extrapolate='error'; use "
                    "extrapolate='hold' to hold the end gains)")
        return np.clip(t, t0, t1)

    def S(self, t: ArrayLike) -> NDArray:
        """Riccati solution ``S(t)``, interpolated from the table.

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Time(s) in the horizon (see ``extrapolate`` beyond it).

        Returns
        -------
        ndarray, shape (n, n) or (N, n, n)
            Symmetric positive semidefinite.
        """
        t = self._t(t)
        n = self.nstates
        S = self._Ssp(t).reshape(t.shape + (n, n))
        return 0.5 * (S + np.swapaxes(S, -1, -2))

    def K(self, t: ArrayLike) -> NDArray:
        """Gain ``K(t) = R⁻¹ B(t)ᵀ S(t)`` (law ``u = u_d - K s``), interpolated.

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Time(s) in the horizon (see ``extrapolate`` beyond it).

        Returns
        -------
        ndarray, shape (m, n) or (N, m, n)
        """
        t = self._t(t)
        return self._Ksp(t).reshape(t.shape + (self.ninputs, self.nstates))

    def cost_to_go(self, t: ArrayLike, s: ArrayLike) -> NDArray:
        """Cost to go ``sᵀ S(t) s`` from error state ``s`` at time ``t``.

        Parameters
        ----------
        t : float or array_like, shape (N,)
        s : array_like, shape (n,) or (N, n)
            Error state(s), one per time.

        Returns
        -------
        float or ndarray, shape (N,)
        """
        S = self.S(t)
        s = _checks.real_array(s, "s", shape=S.shape[:-1])
        return np.einsum("...i,...ij,...j->...", s, S, s)

    # ------------------------------------------------------------------
    def __repr__(self) -> str:
        t0, t1 = self.t_span
        return (f"FiniteHorizonLQR(nstates={self.nstates}, ninputs={self.ninputs}"
                f", t_span=({t0:g}, {t1:g}), nodes={len(self.timepts)}, "
                f"method={self.method!r})")

    def __str__(self) -> str:
        t0, t1 = self.t_span
        ev = np.linalg.eigvalsh(self.S_table)
        kn = np.linalg.norm(self.K_table, 2, axis=(1, 2))
        lines = [
            f"FiniteHorizonLQR: {self.nstates} states, {self.ninputs} inputs, "
            f"horizon [{t0:g}, {t1:g}]",
            f"  method {self.method}, {len(self.timepts)} nodes, "
            f"interpolation {self.interpolation}, extrapolate {self.extrapolate!r}"
            f", coordinates {self.coordinates}",
            f"  eig S in [{ev.min():.4g}, {ev.max():.4g}], "
            f"|K(t)|_2 in [{kn.min():.4g}, {kn.max():.4g}]; u = u_d - K s",
            f"  states {', '.join(self.state_labels)}",
            f"  inputs {', '.join(self.input_labels)}",
        ]
        if self.params:
            lines.append(f"  plant parameters {', '.join(sorted(self.params))}")
        if "note" in self.info:
            lines.append(f"  note: {self.info['note']}")
        return "\n".join(lines)

    # ------------------------------------------------------------------
    def save(self, path) -> str:
        """Write the table to ``path``: ``.json`` → JSON, otherwise ``.npz``.

        The file records the time grid, S, K and their derivatives at the
        nodes, the weights, the interpolation rule, the state and input names
        and the plant's parameters (format ``ltvgeo.FiniteHorizonLQR/3``, see
        :mod:`ltvgeo.lqr.files`). ``.npz`` files hold no pickled objects;
        JSON stores floats in round-trip ``repr`` form, so both reproduce
        ``K(t)`` bit for bit. A name without ``.npz`` or ``.json`` gets
        ``.npz`` appended, and :meth:`load` resolves names the same way.

        Parameters
        ----------
        path : str or os.PathLike
            File name.

        Returns
        -------
        str
            The name of the file written.
        """
        record = {"interpolation": self.interpolation,
                  "extrapolate": self.extrapolate, "method": self.method,
                  "state_labels": self.state_labels,
                  "input_labels": self.input_labels, "params": self.params,
                  "coordinates": self.coordinates,
                  "gain_sign": "u = u_d - K s"}
        names = files.ARRAYS + (files.SECOND if self.ddS_table is not None
                                else ())
        return files.write(path, record, {k: getattr(self, k) for k in names})

    @classmethod
    def load(cls, path) -> FiniteHorizonLQR:
        """Read a table written by :meth:`save` (``.npz`` or ``.json``).

        Files of format ``ltvgeo.FiniteHorizonLQR/2`` (cubic Hermite tables)
        load as they are; files of format ``/1`` (gains with the old sign,
        ``u = u_d + K s``) are converted to the current sign with a warning;
        ``info["note"]`` records the conversion.

        Parameters
        ----------
        path : str or os.PathLike
            File written by :meth:`save` (a name without ``.npz``/``.json``
            means ``path + ".npz"``, as in :meth:`save`).

        Returns
        -------
        FiniteHorizonLQR
            The table (without the LTV model; gains need none).

        Raises
        ------
        GainFileError
            The file is not a readable gain table (the message names the
            file and what is wrong). Nothing in it is ever unpickled.
        FileNotFoundError
            No such file.
        """
        rec, arr, sign = files.read(path)
        info = {}
        if sign != 1.0:
            name = files.resolve(path)[0]
            info["note"] = (f"converted from {rec['format']} (gains with the "
                            "old sign, u = u_d + K s): K negated")
            warnings.warn(f"{name}: written with the old gain sign (format "
                          f"{rec['format']}, u = u_d + K s); K was negated to "
                          "the current convention u = u_d - K s. Save it again "
                          "to update the file", UserWarning, stacklevel=2)
        return cls(arr["timepts"], arr["S_table"], arr["dS_table"],
                   sign * arr["K_table"], sign * arr["dK_table"], arr["Q"],
                   arr["R"], arr["Qf"], ddS=arr.get("ddS_table"),
                   ddK=None if "ddK_table" not in arr else sign * arr["ddK_table"],
                   state_labels=rec["state_labels"],
                   input_labels=rec["input_labels"], params=rec["params"],
                   method=rec["method"], extrapolate=rec["extrapolate"],
                   interpolation=rec["interpolation"],
                   coordinates=rec.get("coordinates", "full"), info=info)

    def export(self, path, rate: float, *, format: str | None = None,
               interpolation: str = "linear", ctype: str = "double",
               prefix: str = "ltvgeo_gain") -> GainExport:
        """Write the gain schedule sampled at a fixed rate, for a table look-up.

        The samples are ``K(t0 + k/rate)`` up to the end of the horizon (T is
        the last sample). ``format="csv"`` writes one row per sample (``t``,
        then ``K[input][state]`` row-major, and ``dK`` for Hermite);
        ``format="c"`` a self-contained C99 header with the time grid, the
        table and ``static inline int <prefix>(double t, <prefix>_real
        K[m][n])`` (``<prefix>_real`` is ``ctype``; it returns 0 inside the
        horizon, 1 outside it, where the end gains are held, and -1 for a NaN
        t). The law on the target is ``u = u_d(t) - K(t) s``.

        Interpolation between the samples (h = 1/rate): ``"linear"``, error
        ≤ h²/8 max|K̈| (computed and returned as ``error_bound``), or
        ``"hermite"`` (cubic, with the slopes dK/dt also stored), error
        ~ h⁴/384 max|K⁗|. The measured error is ``max_error``. Memory on
        the target: ``(1 + m n) N`` numbers for linear and ``(1 + 2 m n) N``
        for Hermite, N = rate x horizon + 1 samples (the time grid is always
        double).

        Parameters
        ----------
        path : str or os.PathLike
            File to write.
        rate : float
            Samples per second (> 0).
        format : {"csv", "c"}, optional
            Default from the suffix: ``.csv`` → CSV, ``.h`` → C header.
        interpolation : {"linear", "hermite"}, optional
            Interpolation rule of the C function (and the columns of the CSV).
        ctype : {"double", "float"}, optional
            C type of the gains (``"float"`` halves the table).
        prefix : str, optional
            Name of the C function; the arrays are ``<prefix>_time``,
            ``<prefix>_K`` (and ``<prefix>_dK``), the include guard
            ``<PREFIX>_H``.

        Returns
        -------
        GainExport
            The file, the sample times, the table's size in bytes and the
            interpolation error (measured, and the bound for linear).

        Examples
        --------
        >>> import os, tempfile
        >>> import numpy as np
        >>> from ltvgeo import finite_horizon_lqr, ltvsys
        >>> sys = ltvsys([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]],
        ...              t_span=(0.0, 2.0))
        >>> lqr = finite_horizon_lqr(sys, np.eye(2), np.eye(1), np.eye(2),
        ...                          rtol=1e-6)
        >>> out = lqr.export(os.path.join(tempfile.mkdtemp(), "gains.h"),
        ...                  rate=100.0)
        >>> len(out.timepts), out.nbytes, bool(out.max_error <= out.error_bound)
        (201, 4824, True)
        """
        return _export(self, path, rate, format, interpolation, ctype, prefix)

    # ------------------------------------------------------------------
    def controller(self, plant=None, reference=None, *, name: str | None = None):
        """Tracking law ``u = u_d(t) - K(t) e(x, x_d(t))`` as an I/O system.

        Parameters
        ----------
        plant, reference : optional
            Default: the ones of the linearized system the gains were computed
            for. ``plant`` needs ``space.error(x, x_d)``, ``state_labels`` and
            ``input_labels``; ``reference`` needs ``state(t)`` and ``input(t)``.
        name : str, optional
            Name of the I/O system (default ``"tvlqr"``).

        Returns
        -------
        control.NonlinearIOSystem
            No states; inputs named as the plant's states, outputs as its
            inputs. Gains beyond the horizon follow ``self.extrapolate``.
            The table is its attribute ``lqr``.

        Raises
        ------
        ValueError
            No plant or reference, or a plant that does not match the table
            (sizes or labels, both sides named).
        """
        import control

        plant = self.plant if plant is None else plant
        reference = self.reference if reference is None else reference
        if plant is None or reference is None:
            raise ValueError(
                "controller() needs a plant and a reference (the LTV system "
                "was not a linearization; pass plant= and reference=)")
        check_plant(plant, self)
        _check_reference(reference, plant, self.t_span[0])
        _checks.text(name, "name", allow_none=True)
        space, lqr = plant.space, self
        # ltvgeo's spaces: the unchecked fast path (python-control evaluates
        # static outputs at zero inputs first); duck-typed spaces as they are
        error = functools.partial(space.error, check=False) if isinstance(
            space, BatchMaps) else space.error

        def outfcn(t, x, u, params):
            if callable(getattr(reference, "sample", None)):
                xd, ud = (np.asarray(v, dtype=float) for v in reference.sample(t))
            else:
                xd = np.asarray(reference.state(t), dtype=float)
                ud = np.asarray(reference.input(t), dtype=float)
            s = np.asarray(error(np.asarray(u, dtype=float), xd))
            return ud - lqr.K(t) @ s

        sys = control.nlsys(None, outfcn, inputs=list(plant.state_labels),
                            outputs=list(plant.input_labels),
                            name=name or "tvlqr", dt=0)
        sys.lqr = self
        return sys


def _second_derivatives(ddS, ddK, interpolation, shape_S, shape_K):
    """``(ddS, ddK, interpolation)`` checked: both tables or neither, and an
    ``interpolation`` that agrees with them."""
    if (ddS is None) != (ddK is None):
        raise ValueError("ddS and ddK must be given together (quintic Hermite "
                         "table) or not at all (cubic Hermite table)")
    want = files.INTERPOLATIONS[ddS is None]
    if interpolation is None:
        interpolation = want
    _checks.choice(interpolation, "interpolation", files.INTERPOLATIONS)
    if interpolation != want:
        raise ValueError(
            f"interpolation={interpolation!r} needs "
            f"{'ddS and ddK' if ddS is None else 'no ddS and ddK'}; "
            f"with{'out' if ddS is None else ''} them the table is {want!r}")
    if ddS is None:
        return None, None, interpolation
    return (_checks.real_array(ddS, "ddS", shape=shape_S),
            _checks.real_array(ddK, "ddK", shape=shape_K), interpolation)


def _check_reference(reference, plant, t0: float) -> None:
    """TypeError unless ``reference`` has ``state(t)``/``input(t)``; ValueError
    unless their sizes (and a Reference's state names) are the plant's."""
    from ..reference import Reference
    from ..reference.core import check_plant as check_reference_plant

    for attr in ("state", "input"):
        if not callable(getattr(reference, attr, None)):
            raise TypeError(f"reference must have state(t) and input(t), got "
                            f"{_checks._show(reference)}")
    if isinstance(reference, Reference):
        check_reference_plant(reference, plant)
        return
    pname = getattr(plant, "name", None) or type(plant).__name__
    for what, value, n in (("states", reference.state(t0), plant.nstates),
                           ("inputs", reference.input(t0), plant.ninputs)):
        if np.shape(value) != (n,):
            raise ValueError(f"reference has {what} of shape {np.shape(value)} at "
                             f"t = {t0:g}, but plant {pname!r} has {n} {what}")


def _labels(spec, k: int, prefix: str, name: str) -> list[str]:
    if spec is None:
        return [f"{prefix}[{i}]" for i in range(k)]
    labels = list(spec) if not isinstance(spec, str) else [spec]
    if len(labels) != k or not all(isinstance(s, str) for s in labels):
        raise ValueError(f"{name} must be {k} strings, got {_checks._show(spec)}")
    return labels


def _plant_sizes(plant) -> tuple[int | None, list[str] | None, list[str]]:
    space = getattr(plant, "space", None)
    n = getattr(space, "nerror", None)
    labels = getattr(space, "error_labels", None)
    return n, (list(labels) if labels is not None else None), list(
        getattr(plant, "input_labels", []))


def check_plant(plant, lqr: FiniteHorizonLQR) -> None:
    """ValueError unless ``plant`` matches the table: its error size and
    labels and its inputs (the table's input labels are the plant's, or
    the linearization's ``d<input>``), naming both sides."""
    if not hasattr(plant, "space") or not hasattr(plant, "input_labels"):
        raise TypeError(f"plant must be a ManifoldSystem (with space and "
                        f"input_labels), got {_checks._show(plant)}")
    pname = getattr(plant, "name", None) or type(plant).__name__
    n, slabels, ulabels = _plant_sizes(plant)
    side = f"the gain table has {lqr.nstates} states {lqr.state_labels} and " \
           f"{lqr.ninputs} inputs {lqr.input_labels}"
    if (n is not None and n != lqr.nstates) or len(ulabels) != lqr.ninputs:
        raise ValueError(f"plant {pname!r} has {n} error states and "
                         f"{len(ulabels)} inputs {ulabels}, but {side}")
    default_s = [f"s[{i}]" for i in range(lqr.nstates)]
    if slabels is not None and lqr.state_labels not in (slabels, default_s):
        raise ValueError(f"plant {pname!r} has the error states {slabels}, but "
                         f"{side}")
    default_u = [f"u[{i}]" for i in range(lqr.ninputs)]
    if lqr.input_labels not in (ulabels, ["d" + u for u in ulabels], default_u):
        raise ValueError(f"plant {pname!r} has the inputs {ulabels}, but {side}")


def _export(lqr, path, rate, fmt, interpolation, ctype, prefix) -> GainExport:
    rate = _checks.positive(rate, "rate")
    interpolation = _checks.choice(interpolation, "interpolation",
                                   ("linear", "hermite"))
    ctype = _checks.choice(ctype, "ctype", ("double", "float"))
    if not (isinstance(prefix, str) and prefix.isidentifier()):
        raise ValueError(f"prefix must be a C identifier, got {prefix!r}")
    name = _export_name(path)
    if fmt is None:
        suffix = name.lower().rsplit(".", 1)[-1] if "." in name else ""
        if suffix not in ("csv", "h"):
            raise ValueError(f"cannot tell the export format from {name!r}: use "
                             "a .csv or .h suffix or pass format='csv' or 'c'")
        fmt = "csv" if suffix == "csv" else "c"
    fmt = _checks.choice(fmt, "format", ("csv", "c"))
    tp = files.export_grid(*lqr.t_span, rate)
    K = lqr.K(tp)
    dK = lqr._Ksp(tp, 1).reshape(K.shape) if interpolation == "hermite" else None
    if ctype == "float":  # what the target computes with
        K = K.astype(np.float32).astype(float)
        dK = None if dK is None else dK.astype(np.float32).astype(float)
    Kdd = lqr._Ksp.derivative(2)
    err, where, bound = files.export_errors(
        lqr.K, lambda t: Kdd(t).reshape(t.shape + K.shape[1:]), lqr.timepts,
        tp, K, dK)
    size = 8 if ctype == "double" else 4
    mn = lqr.ninputs * lqr.nstates * (2 if dK is not None else 1)
    out = GainExport(name, fmt, interpolation, rate, tp,
                     len(tp) * (8 + size * mn), float(err.max()), where, err, bound)
    if fmt == "csv":
        files.write_csv(name, lqr, tp, K, dK)
    else:
        from .. import __version__
        files.write_c_header(name, lqr, out, K, dK, ctype=ctype, prefix=prefix,
                             version=__version__)
    return out


def _export_name(path) -> str:
    import os

    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or os.PathLike, got "
                        f"{type(path).__name__}")
    return os.fsdecode(os.fspath(path))


def json_params(params) -> dict[str, Any]:
    """A plant's parameters as JSON-compatible values (arrays as lists,
    other objects by their repr)."""
    import json

    out = {}
    for k, v in dict(params or {}).items():
        if isinstance(v, np.ndarray):
            v = v.tolist()
        elif isinstance(v, np.generic):
            v = v.item()
        try:
            json.dumps(v, allow_nan=False)
        except (TypeError, ValueError):
            v = repr(v)
        out[str(k)] = v
    return out
