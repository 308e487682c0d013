"""Bringing signals sampled faster than the output onto its grid.

Each output sample is the mean of the input samples within half an output interval of it: a boxcar as long as
the output interval, which removes what the coarser grid could not represent; on the default 10 ms grid it
changes the content below 5 Hz, where fesgait filters, by less than 0.5 %.  An output sample whose window holds a
missing input sample is missing.
"""

from __future__ import annotations

import numpy as np

from fesgait.model.params import FloatArray


def even_grid(start_s: float, stop_s: float, step_s: float) -> FloatArray:
    """Times ``start_s + k step_s`` up to ``stop_s`` [s]."""
    n = int(np.floor((stop_s - start_s) / step_s + 1e-9)) + 1
    return start_s + step_s * np.arange(n, dtype=float)


def average_onto(time_s: FloatArray, values: FloatArray, grid_s: FloatArray, window_s: float) -> FloatArray:
    """Mean of ``values`` (n, ...) over ``[t - window/2, t + window/2)`` around each grid time ``t``.

    Parameters
    ----------
    time_s
        Input times (n,) [s], increasing.
    values
        Input samples, first axis along time; NaN where missing.
    grid_s
        Output times [s].
    window_s
        Window length [s]; at least one input interval.
    """
    values = np.asarray(values, float)
    flat = values.reshape(values.shape[0], -1)
    missing = ~np.isfinite(flat)
    csum = np.vstack([np.zeros((1, flat.shape[1])), np.cumsum(np.where(missing, 0.0, flat), axis=0)])
    cmiss = np.vstack([np.zeros((1, flat.shape[1])), np.cumsum(missing, axis=0)])
    lo = np.searchsorted(time_s, grid_s - window_s / 2, side="left")
    hi = np.searchsorted(time_s, grid_s + window_s / 2, side="left")
    hi = np.maximum(hi, np.minimum(lo + 1, time_s.size))
    count = (hi - lo)[:, None]
    with np.errstate(invalid="ignore", divide="ignore"):
        out = (csum[hi] - csum[lo]) / count
    out[(cmiss[hi] - cmiss[lo]) > 0] = np.nan
    out[(count[:, 0] == 0) | (grid_s < time_s[0]) | (grid_s > time_s[-1])] = np.nan
    return out.reshape((grid_s.size, *values.shape[1:]))
