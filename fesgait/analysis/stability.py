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


def _longest_run(flags: np.ndarray) -> tuple[int, int]:
    """Length and start index of the longest run of True in a 1-D array."""
    best, best_start, run, start = 0, -1, 0, 0
    for i, f in enumerate(flags):
        if f:
            if run == 0:
                start = i
            run += 1
            if run > best:
                best, best_start = run, start
        else:
            run = 0
    return best, best_start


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
            for joint, pinned in (("knee", pinned_k[:n, b]), ("hip", pinned_h[:n, b])):
                length, start = _longest_run(pinned)
                if length > max_pinned:
                    reason = (f"{joint} held at its range-of-motion bound for {length * step_s:.2f} s from "
                              f"{pct(start)} while the desired angle is inside the range")
                    break
        statuses.append(f"unstable: {reason}" if reason else "ok")
    return statuses
