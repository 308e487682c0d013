"""The stimulator-ready table: one level per channel per stimulator frame, and pulse widths from recruitment curves.

A stimulator changes its output only once per frame (every 40-50 ms at 20-25 Hz, the paper's Discussion).
Frames start at heel strike and last ``1 / rate`` each; the cycle of mean duration ``T`` holds
``ceil(T rate)`` frames, the last one cut short at the next heel strike.  A frame's level is the mean of the
stride-normalised mean activation over the frame, held for the whole frame.

Pulse width (a linear recruitment curve per channel, ``stimulation`` section of the subject file): an active frame
(level above the activity threshold) gets
``threshold_pulse_width_us + level * (saturation_pulse_width_us - threshold_pulse_width_us)``, with the level
clipped to [0, 1], so the pulse width stays within [threshold, saturation]; an inactive frame gets 0 us: no
stimulation (activation 0 means the channel is off, not held at its threshold).  The current of each channel is its
``max_current_ma``, constant.
"""

from __future__ import annotations

import math

import numpy as np

from fesgait.model.params import FloatArray


def frame_edges_pct(cycle_time_s: float, rate_hz: float) -> FloatArray:
    """Frame boundaries [% of the gait cycle], ``(f + 1,)`` from 0 to 100.

    Parameters
    ----------
    cycle_time_s
        Mean stride time [s].
    rate_hz
        Stimulator update rate [Hz].
    """
    frames = max(1, math.ceil(cycle_time_s * rate_hz - 1e-9))
    edges: FloatArray = np.arange(frames + 1, dtype=np.float64) * (100.0 / (cycle_time_s * rate_hz))
    edges[-1] = 100.0
    return edges


def frame_levels(mean_cycle: FloatArray, edges_pct: FloatArray) -> FloatArray:
    """Mean level of each frame.

    Parameters
    ----------
    mean_cycle
        ``(M, c)`` stride-normalised mean level on :func:`fesgait.report.cycle.cycle_grid_pct` [0-1].
    edges_pct
        ``(f + 1,)`` frame boundaries from :func:`frame_edges_pct` [%].

    Returns
    -------
    ``(f, c)`` level of each frame [0-1].
    """
    m = mean_cycle.shape[0]
    grid = 100.0 * np.arange(m) / m
    frame = np.clip(np.searchsorted(edges_pct, grid, side="right") - 1, 0, edges_pct.size - 2)
    counts = np.bincount(frame, minlength=edges_pct.size - 1)[:, None]
    sums = np.stack([np.bincount(frame, weights=np.nan_to_num(mean_cycle[:, c]), minlength=edges_pct.size - 1)
                     for c in range(mean_cycle.shape[1])], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, sums / counts, np.nan)


def pulse_width_us(level: FloatArray, threshold_us: FloatArray, saturation_us: FloatArray,
                   active_above: float) -> FloatArray:
    """Pulse width of each frame through a linear recruitment curve.

    Parameters
    ----------
    level
        ``(f, c)`` frame levels [0-1].
    threshold_us, saturation_us
        ``(c,)`` pulse width at which each channel's muscle starts to contract and at which it is fully
        activated [us].
    active_above
        Levels at or below this are off (0 us) [0-1].

    Returns
    -------
    ``(f, c)`` pulse widths [us]: 0 when off, else within [threshold_us, saturation_us].
    """
    a = np.clip(np.nan_to_num(level, nan=0.0), 0.0, 1.0)
    thr, sat = np.asarray(threshold_us, float), np.asarray(saturation_us, float)
    return np.where(a > active_above, thr + a * (sat - thr), 0.0)
