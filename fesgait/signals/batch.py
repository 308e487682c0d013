"""Strides of a prepared trajectory stacked along the batch axis of the controller."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np

from fesgait.control.loop import TrackingProblem
from fesgait.model.dynamics import ExternalInputs
from fesgait.model.params import FloatArray, LegParams
from fesgait.signals.prepare import PreparedTrajectory, Stride

GrfPoint = Literal["cop", "shank-end"]


def _windows(x: FloatArray, starts: np.ndarray, length: int, pad: str) -> FloatArray:
    """Time-major ``(length, n_batch)`` windows of ``x`` starting at ``starts``; past the end: edge or NaN."""
    idx = starts[None, :] + np.arange(length)[:, None]
    beyond = idx >= x.size
    out = x[np.minimum(idx, x.size - 1)]
    if pad == "nan":
        out = np.where(beyond, np.nan, out)
    return out


def build_tracking_problem(prep: PreparedTrajectory, strides: Sequence[Stride], params: LegParams,
                           grf_point: GrfPoint, floor_y_m: float = 0.0,
                           repeat: int = 1) -> TrackingProblem:
    """Stack strides (optionally each ``repeat`` times, stride-minor) into a :class:`TrackingProblem`.

    Parameters
    ----------
    prep
        Prepared trajectory.
    strides
        Strides to simulate.
    params
        Leg parameters, batch shape ``()`` or ``(len(strides) * repeat,)``; the shank and thigh lengths place the
        ground reaction at the shank's end while the foot is unloaded.
    grf_point
        ``"cop"`` (needs the centre of pressure and the hip position) or ``"shank-end"``.
    floor_y_m
        Floor height in the trajectory's frame [m], the vertical position of the centre of pressure.
    repeat
        Number of copies of the stride set along the batch (element ``k * len(strides) + i`` is stride i).
    """
    starts = np.tile(np.array([s.start for s in strides], dtype=np.int64), repeat)
    n_steps = np.tile(np.array([s.n_samples for s in strides], dtype=np.int64), repeat)
    length = int(n_steps.max()) + 2
    z1_full, z3_full = prep.desired_segment_angles()
    sig = prep.signals

    def win(name: str) -> FloatArray:
        return _windows(sig[name], starts, length, "edge")

    z1 = _windows(z1_full, starts, length, "nan")
    z3 = _windows(z3_full, starts, length, "nan")
    cop_x = cop_y = None
    if grf_point == "cop":
        hip_x, hip_y = win("hip_x_m"), win("hip_y_m")
        cop = win("cop_x_m")
        # While the foot is unloaded the centre of pressure is undefined; the (near-zero) force is then applied at
        # the desired shank end, the paper's point G.
        lt, ls = np.asarray(params.thigh_length_m), np.asarray(params.shank_length_m)
        z1e, z3e = _windows(z1_full, starts, length, "edge"), _windows(z3_full, starts, length, "edge")
        end_x = lt * np.cos(z3e) + ls * np.cos(z1e)
        end_y = lt * np.sin(z3e) + ls * np.sin(z1e)
        loaded = np.isfinite(cop)
        cop_x = np.where(loaded, cop - hip_x, end_x)
        cop_y = np.where(loaded, floor_y_m - hip_y, end_y)
    inputs = ExternalInputs(
        trunk_rad=win("trunk_rad"), trunk_vel_rad_s=win("trunk_vel_rad_s"),
        hip_acc_x_m_s2=win("hip_acc_x_m_s2"), hip_acc_y_m_s2=win("hip_acc_y_m_s2"),
        grf_x_n=win("grf_x_n"), grf_y_n=win("grf_y_n"), cop_rel_x_m=cop_x, cop_rel_y_m=cop_y,
    )
    return TrackingProblem(z1=z1, z3=z3, inputs=inputs, n_steps=n_steps, step_s=prep.step_s)
