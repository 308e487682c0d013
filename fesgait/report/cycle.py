"""The normalised gait cycle: 0 % at a stride's heel strike, 100 % at the next one.

A stride ``[start, stop)`` of ``L`` samples puts sample ``start + i`` at ``100 i / L`` % of the cycle.  Each
sample's value holds until the next sample (the controller's zero-order hold: the activation chosen at a step acts
for the whole step), so a stride resampled onto the fine grid of :func:`cycle_grid_pct` is a step function with
exactly the stride's values.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from fesgait.model.params import FloatArray

#: Points of the normalised cycle (0.1 % apart): fine enough that resampling adds no visible error.
GRID_POINTS = 1000


def cycle_grid_pct(n_points: int = GRID_POINTS) -> FloatArray:
    """Grid of the normalised cycle [% of the gait cycle], ``(n_points,)``, from 0 up to (not including) 100."""
    return 100.0 * np.arange(n_points) / n_points


def normalise_strides(signal: FloatArray, start: NDArray[np.int64], stop: NDArray[np.int64],
                      n_points: int = GRID_POINTS) -> FloatArray:
    """Resample every stride of ``signal`` onto the normalised cycle (zero-order hold).

    Parameters
    ----------
    signal
        ``(n,)`` or ``(n, k)`` samples on the solver grid [any unit].
    start, stop
        ``(s,)`` sample indices of the strides, ``[start, stop)``.
    n_points
        Grid points per cycle.

    Returns
    -------
    ``(s, n_points)`` or ``(s, n_points, k)``: grid point ``j`` of stride ``i`` holds the sample
    ``start[i] + floor(j L_i / n_points)``, ``L_i = stop[i] - start[i]``.
    """
    start = np.asarray(start, np.int64)
    length = np.asarray(stop, np.int64) - start
    j = np.arange(n_points)
    index = start[:, None] + (j[None, :] * length[:, None]) // n_points
    return np.asarray(signal, float)[index]


def toe_off_pct(start: NDArray[np.int64], stop: NDArray[np.int64], toe_off: NDArray[np.int64]) -> FloatArray:
    """Toe-off of each stride [% of the gait cycle], NaN where none was found (``toe_off == -1``)."""
    start = np.asarray(start, float)
    pct = 100.0 * (np.asarray(toe_off, float) - start) / (np.asarray(stop, float) - start)
    return np.where(np.asarray(toe_off) >= 0, pct, np.nan)


def stride_time_s(start: NDArray[np.int64], stop: NDArray[np.int64], step_s: float) -> FloatArray:
    """Duration of each stride [s], heel strike to heel strike."""
    return (np.asarray(stop, float) - np.asarray(start, float)) * step_s


def mean_sd(values: FloatArray, axis: int = 0) -> tuple[FloatArray, FloatArray]:
    """Mean and standard deviation (population, ddof 0) over ``axis``, ignoring NaN; NaN where nothing is left."""
    v = np.asarray(values, float)
    count = np.sum(np.isfinite(v), axis=axis)
    total = np.nansum(v, axis=axis)
    mean = np.divide(total, count, out=np.full(np.shape(total), np.nan), where=count > 0)
    dev = np.where(np.isfinite(v), v - np.expand_dims(mean, axis), 0.0)
    var = np.divide(np.sum(dev**2, axis=axis), count, out=np.full(np.shape(total), np.nan), where=count > 0)
    return mean, np.sqrt(var)
