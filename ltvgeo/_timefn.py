"""Vectorized evaluation of user callables of time."""

from __future__ import annotations

import numpy as np

# Times may exceed a span by this relative amount (round-off in grids).
SPAN_RTOL = 1e-12


def check_times(t, t_span, what: str = "t_span", *, clip: bool = False):
    """Return ``t`` as a float array, or raise unless finite and inside ``t_span``.

    Parameters
    ----------
    t : float or array_like
    t_span : (float, float)
        May be unbounded (``±inf``).
    what : str
        Name of the span in the message (e.g. "the reference's t_span").
    clip : bool
        Clip times within the round-off tolerance back onto the span.
    """
    t = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(t)):
        raise ValueError("t must be finite")
    t0, t1 = t_span
    bounded = np.isfinite(t0) and np.isfinite(t1)
    tol = SPAN_RTOL * max(1.0, abs(t0), abs(t1)) if bounded else 0.0
    if np.any(t < t0 - tol) or np.any(t > t1 + tol):
        raise ValueError(
            f"t must lie in {what} = [{t0:g}, {t1:g}], got "
            f"[{np.min(t):g}, {np.max(t):g}]"
        )
    return np.clip(t, t0, t1) if clip else t


class TimeFunction:
    """An array-valued function of time, vectorized over a leading time axis.

    Wraps ``fun(t)``: called with a 1-D array of N times it may return
    (N, *shape) or (*shape, N); a callable that fails on arrays (or returns
    another shape) is called once per time point instead. A scalar ``t``
    gives ``shape``.
    """

    def __init__(self, fun, shape, name):
        self.fun = fun
        self.shape = tuple(shape)
        self.name = name

    def __call__(self, t):
        t_arr = np.asarray(t)
        scalar = t_arr.ndim == 0
        tt = np.atleast_1d(t_arr)
        if tt.ndim != 1:
            raise ValueError(
                f"t must be a scalar or a 1-D array, got shape {t_arr.shape}"
            )
        N = len(tt)
        if (N,) + self.shape == self.shape + (N,):
            # (N, *shape) and (*shape, N) layouts coincide: evaluate one more
            # point so the time axis can be told apart, then drop it.
            return self(np.append(tt, tt[-1]))[:N] if not scalar else self(tt)[0]
        try:
            out = np.asarray(self.fun(tt))
        except (TypeError, ValueError):  # not vectorized: use the loop below
            out = np.empty(0)
        if out.shape == (N,) + self.shape:
            pass
        elif N == 1 and out.shape == self.shape:
            out = out[None]
        elif out.shape == self.shape + (N,):
            out = np.moveaxis(out, -1, 0)
        else:
            # fall back to one call per time point (slow, but general)
            rows = []
            for ti in tt:
                yi = np.asarray(self.fun(ti))
                if yi.shape != self.shape:
                    raise ValueError(
                        f"{self.name}(t) must return shape {self.shape}, "
                        f"got {yi.shape} at t = {float(ti):.6g}"
                    )
                rows.append(yi)
            out = np.array(rows)
        return out[0] if scalar else out
