"""Missing samples: fill the short gaps, report the long ones."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fesgait.model.params import FloatArray
from fesgait.signals.filtering import finite_runs


@dataclass(frozen=True)
class Gap:
    """A run of missing samples ``[start, stop)`` (sample indices) and whether it was filled."""

    start: int
    stop: int
    filled: bool


def fill_short_gaps(x: FloatArray, time_s: FloatArray, max_gap_s: float,
                    allowed_missing: np.ndarray | None = None) -> tuple[FloatArray, list[Gap]]:
    """Linearly interpolate runs of NaN no longer than ``max_gap_s``; leave longer runs as NaN.

    The length of a gap is the time between the last sample before it and the first after it, minus one sample
    interval (i.e. the time span the missing samples cover).  Gaps at either end of the record cannot be
    interpolated and are never filled.

    Parameters
    ----------
    x
        Signal with NaN where missing.
    time_s
        Sample times [s].
    max_gap_s
        Longest gap to fill [s].
    allowed_missing
        Optional mask of samples where a missing value is expected and is not a gap (for example the centre of
        pressure while the foot is off the ground).  A short gap between such samples and valid ones (the
        centre of pressure while the foot is only lightly loaded) is filled by holding the valid neighbour.

    Returns
    -------
    filled, gaps
        The signal with short gaps filled, and every gap found.
    """
    x = np.array(x, dtype=float, copy=True)
    missing = ~np.isfinite(x)
    if allowed_missing is not None:
        missing &= ~allowed_missing
    gaps: list[Gap] = []
    n = x.size
    for a, b in finite_runs(missing):
        left_ok = a > 0 and np.isfinite(x[a - 1])
        right_ok = b < n and np.isfinite(x[b])
        span = time_s[min(b, n - 1)] - time_s[a] if b - a > 1 else 0.0
        short = span <= max_gap_s + 1e-9
        if left_ok and right_ok and short:
            x[a:b] = np.interp(time_s[a:b], [time_s[a - 1], time_s[b]], [x[a - 1], x[b]])
            gaps.append(Gap(a, b, True))
        elif allowed_missing is not None and short and (left_ok or right_ok) and (
                (a > 0 and allowed_missing[a - 1]) or (b < n and allowed_missing[b])):
            x[a:b] = x[a - 1] if left_ok else x[b]
            gaps.append(Gap(a, b, True))
        else:
            gaps.append(Gap(a, b, False))
    return x, gaps
