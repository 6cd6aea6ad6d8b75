"""Gain files: the formats of :meth:`FiniteHorizonLQR.save`/``load``/``export``.

``save`` writes format ``ltvgeo.FiniteHorizonLQR/3`` as ``.npz`` (numpy
arrays, no pickled objects) or ``.json`` (floats in round-trip ``repr``
form): the time grid, S, K and their first (and, for a quintic table,
second) derivatives at the nodes, the weights, the interpolation rule, the
signal names and the plant's parameters. Gains use python-control's sign,
``u = u_d - K s``; format ``/2`` files (cubic tables) load unchanged, and
format ``/1`` files (written before the sign change, ``u = u_d + K s``)
load with K negated and a warning. Every problem with a file raises
:class:`GainFileError`, naming the file and what is wrong; nothing is ever
unpickled.

``export`` samples K(t) at a fixed rate for a table look-up on an embedded
target (paper Remark 8): a CSV file, or a self-contained C99 header with
the table, its time grid and one function ``ltvgeo_gain(t, K)`` that
interpolates linearly (error ≤ h²/8 max|K̈|, h = 1/rate) or by cubic
Hermite with the stored slopes (error ~ h⁴/384 max|K⁗|).
"""

from __future__ import annotations

import csv
import json
import math
import os
import zipfile
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import _checks

__all__ = ["GainFileError", "GainExport"]

FORMAT = "ltvgeo.FiniteHorizonLQR/3"
#: earlier formats and the sign of their K relative to the current one
OLD_FORMATS = {"ltvgeo.FiniteHorizonLQR/2": 1.0,
               "ltvgeo.FiniteHorizonLQR/1": -1.0}
#: the table's rules: with second derivatives, and with slopes only
INTERPOLATIONS = ("quintic_hermite", "cubic_hermite")
EXTRAPOLATE = ("error", "hold")
COORDINATES = ("full", "reduced")
ARRAYS = ("timepts", "S_table", "dS_table", "K_table", "dK_table", "Q", "R", "Qf")
#: the arrays of a quintic table only
SECOND = ("ddS_table", "ddK_table")
_NPY_MAGIC = b"\x93NUMPY"
_ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")
_MAX_EXPORT_SAMPLES = 10_000_000


class GainFileError(ValueError):
    """A gain file that cannot be read as a :class:`FiniteHorizonLQR` table.

    Raised by :meth:`FiniteHorizonLQR.load` for every problem with the
    file's content (not a gain table, damaged or truncated, missing or
    malformed entries, non-finite or unsorted time grid, inconsistent
    shapes). The message names the file and what is wrong.

    Parameters
    ----------
    path : str
        The file.
    problem : str
        What is wrong with it.

    Attributes
    ----------
    path : str
    problem : str
    """

    def __init__(self, path: str, problem: str):
        super().__init__(f"gain file {path!r}: {problem}")
        self.path, self.problem = path, problem


def resolve(path) -> tuple[str, str]:
    """File name and kind (``"json"`` or ``"npz"``) for ``save`` and ``load``
    alike: ``.json`` is JSON, ``.npz`` is npz, any other name gets ``.npz``
    appended (as :func:`numpy.savez` does)."""
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or os.PathLike, got "
                        f"{type(path).__name__}")
    p = os.fspath(path)
    if isinstance(p, bytes):
        p = os.fsdecode(p)
    low = p.lower()
    if low.endswith(".json"):
        return p, "json"
    return (p if low.endswith(".npz") else p + ".npz"), "npz"


# ----------------------------------------------------------------------
# save
# ----------------------------------------------------------------------
def write(path, record: dict, arrays: dict[str, NDArray]) -> str:
    """Write a table; returns the file name (see :func:`resolve`)."""
    name, kind = resolve(path)
    record = dict(record, format=FORMAT)
    if kind == "json":
        doc = dict(record)
        for k in arrays:
            doc[k] = np.asarray(arrays[k]).tolist()
        with open(name, "w", encoding="utf-8") as f:
            json.dump(doc, f, allow_nan=False)
    else:
        with open(name, "wb") as f:  # a file object: numpy adds no suffix
            np.savez(f, meta=np.array(json.dumps(record)),
                     **{k: np.asarray(v) for k, v in arrays.items()})
    return name


# ----------------------------------------------------------------------
# load
# ----------------------------------------------------------------------
def read(path) -> tuple[dict, dict[str, NDArray], float]:
    """Read and validate a table: ``(record, arrays, sign)`` with ``sign``
    the factor that converts its K to the current convention."""
    name, kind = resolve(path)
    if not os.path.exists(name):
        raise FileNotFoundError(
            f"no gain file {name!r}" + ("" if name == os.fspath(path) else
                                        f" (the name save({os.fspath(path)!r}) "
                                        "writes)"))
    with open(name, "rb") as f:
        head = f.read(8)
    if not head:
        raise GainFileError(name, "the file is empty")
    if kind == "json":
        record, raw = _read_json(name)
    else:
        record, raw = _read_npz(name, head)
    sign = _check_record(name, record)
    arrays = _check_arrays(name, raw, record)
    return record, arrays, sign


def _read_json(name: str) -> tuple[dict, dict]:
    try:
        with open(name, encoding="utf-8") as f:
            doc = json.load(f)
    except UnicodeDecodeError:
        raise GainFileError(name, "not UTF-8 text (a .json gain file is JSON)"
                            ) from None
    except json.JSONDecodeError as exc:
        raise GainFileError(name, f"not valid JSON ({exc.msg} at line "
                                  f"{exc.lineno}, column {exc.colno}; is the "
                                  "file truncated?)") from None
    except RecursionError:
        raise GainFileError(name, "JSON nested too deeply to be a gain table"
                            ) from None
    if not isinstance(doc, dict):
        raise GainFileError(name, f"the JSON document is a "
                                  f"{type(doc).__name__}, not an object with "
                                  f"the keys {', '.join(ARRAYS)}, ...")
    return doc, {k: doc[k] for k in ARRAYS + SECOND if k in doc}


def _read_npz(name: str, head: bytes) -> tuple[dict, dict]:
    if head.startswith(_NPY_MAGIC):
        raise GainFileError(name, "a single .npy array (numpy.save), not a gain "
                                  "table (an .npz archive written by "
                                  "FiniteHorizonLQR.save)")
    if not head.startswith(_ZIP_MAGIC):
        raise GainFileError(name, "not an .npz archive (no zip header); gain "
                                  "tables are written by FiniteHorizonLQR.save")
    try:
        # our own file object: closed even when the archive is damaged
        with open(name, "rb") as f, np.load(f, allow_pickle=False) as z:
            files = set(z.files)
            if "meta" not in files:
                raise GainFileError(name, "no 'meta' entry: not a gain table")
            raw = {k: z[k] for k in ARRAYS + SECOND if k in files}
            meta = z["meta"]
    except GainFileError:
        raise
    except ValueError:  # object arrays: numpy refuses them without pickle
        raise GainFileError(name, "it holds Python objects (pickled data), "
                                  "which a gain table never contains and "
                                  "ltvgeo never loads") from None
    except (zipfile.BadZipFile, OSError, EOFError, KeyError) as exc:
        raise GainFileError(name, f"damaged or truncated .npz archive "
                                  f"({type(exc).__name__}: {exc})") from None
    if meta.dtype.kind != "U" or meta.ndim != 0:
        raise GainFileError(name, "'meta' must be a JSON string")
    try:
        record = json.loads(str(meta))
    except (json.JSONDecodeError, RecursionError):
        raise GainFileError(name, "'meta' is not valid JSON") from None
    if not isinstance(record, dict):
        raise GainFileError(name, "'meta' must be a JSON object")
    return record, raw


def _check_record(name: str, rec: dict) -> float:
    fmt = rec.get("format")
    if not isinstance(fmt, str) or (fmt != FORMAT and fmt not in OLD_FORMATS):
        known = ", ".join([FORMAT, *OLD_FORMATS])
        raise GainFileError(name, f"format {fmt!r} is not a gain-table format "
                                  f"this version reads ({known})")
    need = ("state_labels", "input_labels", "params", "method", "extrapolate",
            "interpolation")
    missing = [k for k in need if k not in rec]
    if missing:
        raise GainFileError(name, f"missing entries {', '.join(missing)}")
    for key in ("state_labels", "input_labels"):
        v = rec[key]
        if not (isinstance(v, list) and all(isinstance(s, str) for s in v)):
            raise GainFileError(name, f"{key} must be a list of strings, got "
                                      f"{_checks._show(v)}")
    if not isinstance(rec["params"], dict):
        raise GainFileError(name, f"params must be a JSON object (the plant's "
                                  f"parameters), got a {type(rec['params']).__name__}")
    if not isinstance(rec["method"], str):
        raise GainFileError(name, "method must be a string")
    for key, options in (("extrapolate", EXTRAPOLATE),
                         ("interpolation", INTERPOLATIONS),
                         ("coordinates", COORDINATES)):
        v = rec.get(key, "full")
        if not (isinstance(v, str) and v in options):
            raise GainFileError(name, f"{key} must be one of {options}, got "
                                      f"{_checks._show(v)}")
    return OLD_FORMATS.get(fmt, 1.0)


def _as_real(name: str, key: str, value: Any) -> NDArray:
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):
        raise GainFileError(name, f"{key} is not a rectangular array of "
                                  "numbers") from None
    if arr.dtype.kind not in "iuf" or arr.size == 0:
        what = {"c": "complex numbers", "b": "booleans", "U": "strings",
                "S": "bytes", "O": "mixed or ragged entries"}.get(
            arr.dtype.kind, f"dtype {arr.dtype}")
        if arr.size == 0:
            what = "nothing"
        raise GainFileError(name, f"{key} must hold real numbers, it holds "
                                  f"{what}")
    arr = arr.astype(float)
    if not np.isfinite(arr).all():
        idx = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise GainFileError(name, f"{key} is not finite ({arr[idx]} at index "
                                  f"{idx})")
    return arr


def _check_arrays(name: str, raw: dict, rec: dict) -> dict[str, NDArray]:
    quintic = rec["interpolation"] == INTERPOLATIONS[0]
    need = ARRAYS + (SECOND if quintic else ())
    missing = [k for k in need if k not in raw]
    if missing:
        raise GainFileError(name, f"missing arrays {', '.join(missing)}"
                            + (" (a quintic_hermite table)" if quintic else ""))
    arr = {k: _as_real(name, k, raw[k]) for k in need}
    tp = arr["timepts"]
    if tp.ndim != 1 or len(tp) < 2:
        raise GainFileError(name, f"timepts must be a 1-D grid of at least 2 "
                                  f"times, got shape {tp.shape}")
    if np.any(np.diff(tp) <= 0):
        k = int(np.flatnonzero(np.diff(tp) <= 0)[0])
        raise GainFileError(name, f"timepts must be strictly increasing, got "
                                  f"timepts[{k}] = {tp[k]:g} >= timepts[{k + 1}]"
                                  f" = {tp[k + 1]:g}")
    N, n, m = len(tp), len(rec["state_labels"]), len(rec["input_labels"])
    want = {"S_table": (N, n, n), "dS_table": (N, n, n), "K_table": (N, m, n),
            "dK_table": (N, m, n), "Q": (n, n), "R": (m, m), "Qf": (n, n)}
    if quintic:
        want.update(ddS_table=(N, n, n), ddK_table=(N, m, n))
    for k, shape in want.items():
        if arr[k].shape != shape:
            raise GainFileError(name, f"{k} must have shape {shape} ({N} "
                                      f"nodes, {n} states, {m} inputs), got "
                                      f"{arr[k].shape}")
    for k, definite in (("Q", False), ("R", True), ("Qf", False)):
        try:
            _checks.weight(arr[k], k, arr[k].shape[0], definite=definite,
                           allow_indefinite=not definite)
        except (TypeError, ValueError) as exc:
            raise GainFileError(name, str(exc)) from None
    return arr


# ----------------------------------------------------------------------
# export for embedded targets
# ----------------------------------------------------------------------
@dataclass(frozen=True)
class GainExport:
    """What :meth:`FiniteHorizonLQR.export` wrote.

    Attributes
    ----------
    path : str
        The file written.
    format : str
        ``"csv"`` or ``"c"``.
    interpolation : str
        ``"linear"`` or ``"hermite"``.
    rate : float
        Samples per second.
    timepts : ndarray
        The sample times (uniform at ``1/rate`` from ``t0``; ``T`` is the
        last sample).
    nbytes : int
        Size of the table in memory on the target (time grid, gains and,
        for Hermite, slopes, at the chosen C type).
    max_error : float
        Largest ``|K_exported(t) - lqr.K(t)|`` (entrywise, absolute) found
        at 15 points inside each sample interval and at the table's nodes.
    max_error_time : float
        Where it was found (usually in the fast transient at the end of
        the horizon, which no fixed rate resolves).
    interval_errors : ndarray
        The largest error found in each sample interval (``timepts[k]`` to
        ``timepts[k+1]``): the accuracy away from the end.
    error_bound : float or None
        Linear interpolation: ``max_k h_k²/8 max|K̈|`` over each sample
        interval (a bound for the interpolant of the gain table); None for
        Hermite.
    """

    path: str
    format: str
    interpolation: str
    rate: float
    timepts: NDArray
    nbytes: int
    max_error: float
    max_error_time: float
    interval_errors: NDArray
    error_bound: float | None


def export_grid(t0: float, t1: float, rate: float) -> NDArray:
    """Sample times t0 + k/rate up to T, with T as the last sample."""
    L = t1 - t0
    nsamp = math.floor(L * rate * (1.0 + 1e-12)) + 1
    if nsamp > _MAX_EXPORT_SAMPLES:
        raise ValueError(f"rate = {rate:g} gives {nsamp} samples over the "
                         f"horizon of {L:g} s, more than "
                         f"{_MAX_EXPORT_SAMPLES}; choose a lower rate")
    t = t0 + np.arange(nsamp) / rate
    if t1 - t[-1] <= 1e-9 / rate:
        t[-1] = t1
    else:
        t = np.append(t, t1)
    return t


def interpolate(t: NDArray, tp: NDArray, K: NDArray, dK: NDArray | None):
    """The exported interpolation rule (what the C function computes)."""
    k = np.clip(np.searchsorted(tp, t, side="right") - 1, 0, len(tp) - 2)
    h = (tp[k + 1] - tp[k])[:, None, None]
    f = ((t - tp[k]) / (tp[k + 1] - tp[k]))[:, None, None]
    if dK is None:
        return K[k] + f * (K[k + 1] - K[k])
    return ((1 + 2 * f) * (1 - f) ** 2 * K[k] + f * (1 - f) ** 2 * h * dK[k]
            + f * f * (3 - 2 * f) * K[k + 1] + f * f * (f - 1) * h * dK[k + 1])


def export_errors(Kfun, Kdd, nodes, tp, K, dK) -> tuple[NDArray, float,
                                                         float | None]:
    """Measured interpolation error of the exported samples against the
    table ``Kfun`` (15 points per sample interval and the table's
    ``nodes``) and, for linear interpolation, the bound h²/8 max|K̈|.

    Returns the largest error per sample interval, where the error is
    largest and the bound (None for Hermite).
    ``Kdd``: the table's K̈, linear on each piece between its nodes, so its
    largest value on a sample interval is at the interval's ends or at a
    node inside (both one-sided limits are probed)."""
    frac = np.arange(1, 16) / 16.0
    inner = (tp[:-1, None] + frac * np.diff(tp)[:, None]).ravel()
    nodes = nodes[(nodes > tp[0]) & (nodes < tp[-1])]
    te = np.concatenate([inner, nodes])
    dev = np.abs(interpolate(te, tp, K, dK) - Kfun(te)).max(axis=(1, 2))
    err = np.zeros(len(tp) - 1)
    np.maximum.at(err, np.clip(np.searchsorted(tp, te, side="right") - 1, 0,
                               len(err) - 1), dev)
    where = float(te[int(np.argmax(dev))])
    if dK is not None:
        return err, where, None
    h = np.diff(tp)
    eps = 1e-6 * h.min()

    def size(t):
        return np.abs(Kdd(t)).max(axis=(1, 2))

    worst = np.maximum(size(tp[:-1] + eps), size(tp[1:] - eps))
    probe = np.concatenate([nodes - eps, nodes + eps])
    k = np.clip(np.searchsorted(tp, probe, side="right") - 1, 0, len(h) - 1)
    np.maximum.at(worst, k, size(probe))
    return err, where, float((h ** 2 / 8.0 * worst).max())


def write_csv(name: str, lqr, tp, K, dK) -> None:
    """CSV: a header row (t, then K[input][state] row-major, then dK for
    Hermite), one row per sample, floats in round-trip form."""
    cols = ["t"] + [f"K[{u}][{s}]" for u in lqr.input_labels
                    for s in lqr.state_labels]
    if dK is not None:
        cols += [f"dK[{u}][{s}]" for u in lqr.input_labels
                 for s in lqr.state_labels]
    with open(name, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(cols)
        flat = [tp[:, None], K.reshape(len(tp), -1)]
        if dK is not None:
            flat.append(dK.reshape(len(tp), -1))
        for row in np.hstack(flat):
            w.writerow([repr(float(v)) for v in row])


def _c_array(values: NDArray, ctype: str) -> str:
    """A C initializer with one brace level per axis; one row (last axis)
    per line; floats in round-trip form (C reads them back bit for bit)."""
    suffix = "f" if ctype == "float" else ""

    def fmt(a, depth):
        if a.ndim == 1:
            return "{" + ", ".join(repr(float(v)) + suffix for v in a) + "}"
        sep = ",\n" + " " * (depth + 1)
        return "{" + sep.join(fmt(b, depth + 1) for b in a) + "}"

    values = np.asarray(values)
    if values.ndim == 1:  # a long vector: four per line
        rows = [", ".join(repr(float(v)) + suffix for v in values[i:i + 4])
                for i in range(0, len(values), 4)]
        return "{\n    " + ",\n    ".join(rows) + "\n}"
    return fmt(values, 0)


_C_BODY = """\
/* K(t) into K[{NI}][{NS}]: u = u_d(t) - K(t) s. Returns 0 inside the horizon,
 * 1 outside it (the end gains are held), -1 for a NaN t (K untouched). */
static inline int {fn}(double t, {fn}_real K[{NI}][{NS}])
{{
    long k;
    int i, j, status = 0;
    double h, f;
    if (t != t) return -1;
    if (t <= {fn}_time[0]) {{
        status = t < {fn}_time[0];
        t = {fn}_time[0];
    }} else if (t >= {fn}_time[{NT} - 1]) {{
        status = t > {fn}_time[{NT} - 1];
        t = {fn}_time[{NT} - 1];
    }}
    k = (long)((t - {fn}_time[0]) * {RATE});
    if (k > {NT} - 2) k = {NT} - 2;
    if (k < 0) k = 0;
    while (k > 0 && t < {fn}_time[k]) --k;
    while (k < {NT} - 2 && t >= {fn}_time[k + 1]) ++k;
    h = {fn}_time[k + 1] - {fn}_time[k];
    f = (t - {fn}_time[k]) / h;
{weights}    for (i = 0; i < {NI}; ++i)
        for (j = 0; j < {NS}; ++j)
            K[i][j] = ({fn}_real)({combine});
    return status;
}}
"""
_LINEAR = ("", "{fn}_K[k][i][j] + f * ({fn}_K[k + 1][i][j] - {fn}_K[k][i][j])")
_HERMITE = (
    "    double h00 = (1 + 2 * f) * (1 - f) * (1 - f), h10 = f * (1 - f) * (1 - f);\n"
    "    double h01 = f * f * (3 - 2 * f), h11 = f * f * (f - 1);\n",
    "h00 * {fn}_K[k][i][j] + h10 * h * {fn}_dK[k][i][j]"
    " + h01 * {fn}_K[k + 1][i][j] + h11 * h * {fn}_dK[k + 1][i][j]")


def write_c_header(name: str, lqr, exp: GainExport, K, dK, *, ctype: str,
                   prefix: str, version: str) -> None:
    """A self-contained C99 header: the time grid, the gains (and slopes),
    ``typedef <ctype> <prefix>_real`` and
    ``static inline int <prefix>(double t, <prefix>_real K[m][n])``."""
    tp, m, n, nt = exp.timepts, lqr.ninputs, lqr.nstates, len(exp.timepts)
    guard = prefix.upper() + "_H"
    bound = (f"<= {exp.error_bound:.3g} (h^2/8 max|K''|)" if exp.error_bound
             is not None else "~ h^4/384 max|K''''|")
    head = [
        f"/* {prefix}: finite-horizon LQR gain schedule, written by ltvgeo "
        f"{version} (FiniteHorizonLQR.export).",
        " *",
        " * Control law u = u_d(t) - K(t) s with s = error(x, x_d(t))",
        " * (python-control's and Drake's sign). K[i][j]: input i, error state j.",
        f" * inputs: {', '.join(lqr.input_labels)}",
        f" * states: {', '.join(lqr.state_labels)}",
        f" * horizon [{float(tp[0])!r}, {float(tp[-1])!r}] s, {exp.rate:g} "
        f"samples/s, {nt} samples, {exp.nbytes} bytes ({ctype}).",
        f" * interpolation {exp.interpolation}: error {bound};",
        f" * measured max |K - K_ltvgeo| = {exp.max_error:.3g} at t = "
        f"{exp.max_error_time:.6g} (max |K| = {np.abs(K).max():.3g}).",
        " */",
        f"#ifndef {guard}", f"#define {guard}", "",
        f"#define {prefix.upper()}_NINPUTS {m}",
        f"#define {prefix.upper()}_NSTATES {n}",
        f"#define {prefix.upper()}_NSAMPLES {nt}",
        f"typedef {ctype} {prefix}_real;  /* type of the gains */", "",
        f"static const double {prefix}_time[{nt}] = {_c_array(tp, 'double')};",
        f"static const {prefix}_real {prefix}_K[{nt}][{m}][{n}] = "
        f"{_c_array(K, ctype)};",
    ]
    if dK is not None:
        head.append(f"static const {prefix}_real {prefix}_dK[{nt}][{m}][{n}] = "
                    f"{_c_array(dK, ctype)};")
    weights, combine = _HERMITE if dK is not None else _LINEAR
    body = _C_BODY.format(fn=prefix, ctype=ctype, NI=m, NS=n, NT=nt,
                          RATE=repr(float(exp.rate)), weights=weights,
                          combine=combine.format(fn=prefix))
    with open(name, "w", encoding="utf-8") as f:
        f.write("\n".join(head) + "\n\n" + body + f"\n#endif /* {guard} */\n")
