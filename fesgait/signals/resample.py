"""Sampling checks and resampling onto the solver grid."""

from __future__ import annotations

import numpy as np

from fesgait.model.params import FloatArray


def needs_resampling(time_s: FloatArray, step_s: float, tolerance: float) -> tuple[bool, str]:
    """Whether a record must be resampled to reach an even grid of ``step_s``, and why.

    Parameters
    ----------
    time_s
        Sample times [s].
    step_s
        Solver step [s].
    tolerance
        Largest relative deviation of any sample interval from ``step_s`` that is accepted as even.
    """
    dt = np.diff(time_s)
    worst = float(np.max(np.abs(dt - step_s)))
    if worst <= tolerance * step_s:
        return False, ""
    median = float(np.median(dt))
    if abs(median - step_s) > tolerance * step_s:
        return True, f"sampled every {median * 1000:.4g} ms, solver step is {step_s * 1000:.4g} ms"
    return True, (f"uneven sampling: intervals from {dt.min() * 1000:.4g} to {dt.max() * 1000:.4g} ms "
                  f"(more than {tolerance:.0%} off {step_s * 1000:.4g} ms)")


def solver_grid(time_s: FloatArray, step_s: float) -> FloatArray:
    """Even grid of ``step_s`` from the first sample time, not past the last one."""
    n = int(np.floor((time_s[-1] - time_s[0]) / step_s + 1e-9)) + 1
    return time_s[0] + step_s * np.arange(n)


def resample_linear(time_s: FloatArray, x: FloatArray, grid_s: FloatArray) -> FloatArray:
    """Linear interpolation onto ``grid_s``; a grid point next to a missing sample becomes missing."""
    finite = np.isfinite(x)
    out = np.interp(grid_s, time_s, np.where(finite, x, 0.0))
    if not finite.all():
        # A grid point is valid only if both neighbouring samples are.
        right = np.clip(np.searchsorted(time_s, grid_s, side="left"), 0, time_s.size - 1)
        left = np.clip(right - 1, 0, time_s.size - 1)
        exact = np.isclose(time_s[right], grid_s, rtol=0, atol=1e-12)
        ok = np.where(exact, finite[right], finite[left] & finite[right])
        out[~ok] = np.nan
    return out


def resample_events(time_s: FloatArray, events: np.ndarray, grid_s: FloatArray) -> np.ndarray:
    """Move boolean event markers to the nearest grid sample."""
    out = np.zeros(grid_s.size, bool)
    t = time_s[np.asarray(events, bool)]
    idx = np.clip(np.rint((t - grid_s[0]) / (grid_s[1] - grid_s[0])).astype(int), 0, grid_s.size - 1)
    out[idx] = True
    return out
