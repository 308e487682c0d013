"""Which simulated strides went wrong, and why.

A stride is unstable when its state became non-finite, when a knee or hip error grew past
``max_error_rad``, or when a joint stayed at a range-of-motion bound for longer than ``max_pinned_s`` while the
desired angle was inside the range.  The other strides of the batch are not affected.
"""

from __future__ import annotations

import numpy as np

from fesgait.analysis.kinematics import BatchMotion
from fesgait.analysis.tracking_errors import angle_errors
from fesgait.control.loop import TrackingResult
from fesgait.model.dynamics import joint_angles
from fesgait.model.params import LegParams


def longest_runs(flags: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Length and start index of the longest run of True in each column of a ``(n_samples, n_batch)`` array.

    Columns without a True value get length 0 and start -1.  One pass over the samples, vectorised over columns.
    """
    run = np.zeros(flags.shape[1], np.int64)
    best = np.zeros(flags.shape[1], np.int64)
    best_end = np.full(flags.shape[1], -1, np.int64)
    for i, row in enumerate(flags):
        run = np.where(row, run + 1, 0)
        longer = run > best
        best = np.where(longer, run, best)
        best_end = np.where(longer, i, best_end)
    return best, np.where(best > 0, best_end - best + 1, -1)


def stride_status(params: LegParams, motion: BatchMotion, result: TrackingResult, step_s: float,
                  max_error_rad: float, max_pinned_s: float) -> list[str]:
    """``"ok"`` or ``"unstable: <reason>"`` for each element of the batch, with where in the gait cycle."""
    knee_err, hip_err = angle_errors(motion)
    n_rows = motion.mask.shape[0]
    d = motion.desired
    knee_d, hip_d = joint_angles(d[0], d[2], motion.inputs.trunk_rad)
    knee_inside = (knee_d > params.knee_min_rad) & (knee_d < params.knee_max_rad)
    hip_inside = (hip_d > params.hip_min_rad) & (hip_d < params.hip_max_rad)
    pinned_k = result.knee_bound_hit[:n_rows] & knee_inside & motion.mask
    pinned_h = result.hip_bound_hit[:n_rows] & hip_inside & motion.mask
    max_pinned = int(np.floor(max_pinned_s / step_s))
    run_k, start_k = longest_runs(pinned_k)
    run_h, start_h = longest_runs(pinned_h)
    statuses = []
    for b in range(motion.mask.shape[1]):
        n = int(motion.mask[:, b].sum())

        def pct(i: int, n: int = n) -> str:
            return f"{100.0 * i / max(n, 1):.0f}% of the stride"

        if result.failed_step[b] >= 0:
            statuses.append(f"unstable: state became non-finite at {pct(int(result.failed_step[b]))}")
            continue
        reason = ""
        for joint, err in (("knee", knee_err[:n, b]), ("hip", hip_err[:n, b])):
            over = np.flatnonzero(err > max_error_rad)
            if over.size:
                reason = (f"{joint} error {err.max():.3f} rad exceeds {max_error_rad:g} rad "
                          f"(first at {pct(int(over[0]))})")
                break
        if not reason:
            for joint, length, start in (("knee", run_k[b], start_k[b]), ("hip", run_h[b], start_h[b])):
                if length > max_pinned:
                    reason = (f"{joint} held at its range-of-motion bound for {length * step_s:.2f} s from "
                              f"{pct(start)} while the desired angle is inside the range")
                    break
        statuses.append(f"unstable: {reason}" if reason else "ok")
    return statuses
