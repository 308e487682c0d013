"""How far an activation pattern moved: stride-normalised mean patterns, their RMS difference, onset and offset.

The pattern of a run is the activation of each channel against the gait cycle, 0 % at the heel strike that starts
a stride to 100 % at the next, averaged over the strides.  The Discussion of the paper separates what such a
pattern tells a rule-based controller into the timing of onset and offset and the level of activity; the figures
here measure both against the baseline:

- RMS difference per channel of the mean patterns [activation, 0-1];
- onset and offset shift per channel [% of the gait cycle]: a channel's *burst* is the run of the cycle where its
  mean pattern is at or above ``threshold`` times its own peak (so the timing does not depend on the level), its
  onset and offset where the pattern crosses that level (linear between the points); the burst compared is the
  one around the baseline's peak, or the one nearest to it; the cycle wraps around, and a shift is given in
  [-50, 50) %.  NaN when a pattern never rises above zero or is active over the whole cycle.
"""

from __future__ import annotations

import numpy as np

from fesgait.model.params import FloatArray

#: Points per gait cycle of a stride-normalised pattern: 0, 1, ..., 99 % (1 % resolution).
GAIT_CYCLE_POINTS = 100
#: Extent of the gait cycle [%].
CYCLE_PCT = 100.0


def stride_patterns(activation: FloatArray, n_steps: np.ndarray, points: int = GAIT_CYCLE_POINTS) -> FloatArray:
    """Each run's activations resampled to ``points`` equal steps of its gait cycle.

    Parameters
    ----------
    activation
        Time-major ``(n_rows, 4, n_runs)`` activations [0-1] (:class:`fesgait.control.loop.TrackingResult`).
    n_steps
        Samples of each run's stride, ``(n_runs,)``; sample k lies at ``100 k / n_steps`` % of the cycle.

    Returns
    -------
    ``(points, 4, n_runs)`` activations [0-1], linear between samples; NaN where a run had failed.
    """
    pos = np.arange(points)[:, None] / points * n_steps.astype(float)[None, :]  # (points, n_runs) sample index
    i0 = np.floor(pos).astype(np.int64)
    i1 = np.minimum(i0 + 1, n_steps[None, :] - 1)
    w = pos - i0
    cols = np.arange(n_steps.size)[None, :]
    out = np.empty((points, activation.shape[1], n_steps.size))
    for c in range(activation.shape[1]):
        a = activation[:, c, :]
        out[:, c] = a[i0, cols] * (1.0 - w) + a[i1, cols] * w
    return out


def rms_difference(pattern: FloatArray, baseline: FloatArray) -> FloatArray:
    """RMS over the gait cycle of ``pattern - baseline`` per channel [activation]; inputs ``(..., points, 4)``."""
    return np.sqrt(np.mean((pattern - baseline) ** 2, axis=-2))


def _burst(pattern: FloatArray, level: float, reference: int) -> tuple[float, float] | None:
    """Onset and offset [points, fractional] of the cyclic burst of ``pattern >= level`` at or nearest to
    ``reference``; each edge is placed where the pattern crosses ``level``, linear between points.

    None when nothing or everything is active.
    """
    n = pattern.size
    active = pattern >= level
    if not active.any() or active.all():
        return None
    idx = np.flatnonzero(active)
    dist = np.minimum((idx - reference) % n, (reference - idx) % n)
    first = last = int(idx[np.argmin(dist)])
    while active[(first - 1) % n]:
        first = (first - 1) % n
    while active[(last + 1) % n]:
        last = (last + 1) % n
    before, after = pattern[(first - 1) % n], pattern[(last + 1) % n]
    onset = first - (pattern[first] - level) / (pattern[first] - before)
    offset = last + (pattern[last] - level) / (pattern[last] - after)
    return float(onset), float(offset)


def _wrapped(delta_points: float, points: int) -> float:
    """A cyclic difference of positions [points] as [% of the gait cycle], in [-50, 50)."""
    pct = delta_points * CYCLE_PCT / points
    return float((pct + CYCLE_PCT / 2) % CYCLE_PCT - CYCLE_PCT / 2)


def timing_shift(pattern: FloatArray, baseline: FloatArray, threshold: float) -> tuple[FloatArray, FloatArray]:
    """Onset and offset shift of each channel's burst against the baseline [% of the gait cycle].

    Parameters
    ----------
    pattern, baseline
        ``(points, 4)`` stride-normalised mean patterns [0-1].
    threshold
        Active where the pattern is at or above this fraction of its own peak [-].

    Returns
    -------
    onset_shift, offset_shift
        ``(4,)`` each; positive = later than the baseline; NaN where undefined (see the module docstring).
    """
    points, n_channels = baseline.shape
    onset = np.full(n_channels, np.nan)
    offset = np.full(n_channels, np.nan)
    for c in range(n_channels):
        b, p = baseline[:, c], pattern[:, c]
        if not (np.all(np.isfinite(b)) and np.all(np.isfinite(p))) or b.max() <= 0 or p.max() <= 0:
            continue
        peak = int(np.argmax(b))
        ref = _burst(b, threshold * b.max(), peak)
        got = _burst(p, threshold * p.max(), peak)
        if ref is None or got is None:
            continue
        onset[c] = _wrapped(got[0] - ref[0], points)
        offset[c] = _wrapped(got[1] - ref[1], points)
    return onset, offset
