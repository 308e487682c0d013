"""A stimulation session: what a host sends a stimulator over one stride, frame by frame, for each channel.

A stride starts at a trigger (heel strike).  It is cut into frames of ``frame_ms`` from the trigger; the last one
ends at the mean stride time.  In each frame every channel holds one level [0-1] and one pulse width [us]; the
current and pulse frequency of a channel are constant.  A host sends an update when a frame differs from the one
before.

- **From a program** (``patterns --program``): a channel's level in a frame is the level of the window in force at
  the frame's midpoint on the program's mean stride (delays from heel strike and from the mean toe-off; a window
  that runs through heel strike is on from its onset to the stride's end and from the heel strike to its offset),
  0 outside every window.  The midpoint rule moves an onset or offset by at most half a frame.
- **From a pattern** (a simulate result): the mean of the stride-normalised mean pattern over the frame
  (:func:`fesgait.report.stimulator.frame_levels`), off at or below the threshold.
- **Ramps** (host-side update steps): with ``ramp_up_ms`` a channel rises from 0 to a window's level in steps of
  ``frame_ms / ramp_up_ms`` of that level per frame from the window's onset; with ``ramp_down_ms`` it falls to 0
  in the same way so as to reach 0 at the window's offset.  Ramps stay inside the windows: a level is never above
  the program's and never on where the program is off.  Without ramps (the default) each window steps on and
  off, as the simulation assumed.
- **Pulse width**: through the channel's linear recruitment curve,
  ``threshold_us + level * (saturation_us - threshold_us)`` rounded to whole microseconds, for a level above the
  threshold; 0 (off) otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fesgait.model.muscleset import PAPER_LEG
from fesgait.model.params import FloatArray

#: Short channel labels of the paper's leg (each muscle's is :func:`fesgait.model.muscleset.label_of` its name).
LABELS = dict(zip(PAPER_LEG.names, PAPER_LEG.labels, strict=True))
#: Rounding allowance of a switching time that falls on a frame's midpoint [ms].
TIME_TOLERANCE_MS = 1e-6


@dataclass(frozen=True)
class Curve:
    """A channel's recruitment curve: pulse width at activation 0 and at full activation [us], the current
    [mA], and whether it was measured (False: the starting curve of ``subject new``)."""

    threshold_us: float
    saturation_us: float
    current_ma: float
    measured: bool


def frame_count(stride_ms: float, frame_ms: float) -> int:
    """Frames of a stride: ``ceil(stride / frame)``, the last one cut short at the next heel strike."""
    return max(1, math.ceil(stride_ms / frame_ms - 1e-9))


def frame_bounds_ms(stride_ms: float, frame_ms: float) -> FloatArray:
    """``(F + 1,)`` frame boundaries from the trigger [ms], the last at ``stride_ms``."""
    n = frame_count(stride_ms, frame_ms)
    edges: FloatArray = np.arange(n + 1, dtype=np.float64) * frame_ms
    edges[-1] = stride_ms
    return edges


@dataclass(frozen=True)
class WindowMs:
    """A program window on the mean stride: on and off [ms after heel strike], off past the stride for one that
    runs through heel strike; its level [0-1]."""

    on_ms: float
    off_ms: float
    level: float


def levels_from_windows(windows: dict[str, list[WindowMs]], stride_ms: float, frame_ms: float) -> FloatArray:
    """``(F, c)`` frame levels [0-1] of program windows (module docstring), one column per channel of ``windows``
    (in its order)."""
    edges = frame_bounds_ms(stride_ms, frame_ms)
    mid = 0.5 * (edges[:-1] + edges[1:])
    out = np.zeros((mid.size, len(windows)))
    for k, c in enumerate(windows):
        for w in windows[c]:
            if w.off_ms > stride_ms:
                active = (mid >= w.on_ms - TIME_TOLERANCE_MS) | (mid < w.off_ms - stride_ms - TIME_TOLERANCE_MS)
            else:
                active = (mid >= w.on_ms - TIME_TOLERANCE_MS) & (mid < w.off_ms - TIME_TOLERANCE_MS)
            out[active, k] = np.maximum(out[active, k], w.level)
    return out


def apply_ramps(levels: FloatArray, frame_ms: float, ramp_up_ms: float, ramp_down_ms: float) -> FloatArray:
    """Ramped ``(F, c)`` levels of a cyclic stride (module docstring); zero ramps return the levels unchanged."""
    if ramp_up_ms <= 0.0 and ramp_down_ms <= 0.0:
        return np.array(levels, dtype=np.float64)
    up = 1.0 if ramp_up_ms <= 0.0 else min(1.0, frame_ms / ramp_up_ms)
    down = 1.0 if ramp_down_ms <= 0.0 else min(1.0, frame_ms / ramp_down_ms)
    n = levels.shape[0]
    cyc = np.concatenate([levels, levels, levels], axis=0)
    fwd = np.zeros_like(cyc)
    bwd = np.zeros_like(cyc)
    prev = np.zeros(cyc.shape[1])
    for i in range(cyc.shape[0]):
        prev = np.minimum(cyc[i], prev + up * cyc[i])
        fwd[i] = prev
    nxt = np.zeros(cyc.shape[1])
    for i in range(cyc.shape[0] - 1, -1, -1):
        nxt = np.minimum(cyc[i], nxt + down * cyc[i])
        bwd[i] = nxt
    return np.asarray(np.minimum(fwd, bwd)[n:2 * n], dtype=np.float64)


def pulse_widths(levels: FloatArray, curves: list[Curve], active_above: float) -> FloatArray:
    """``(F, c)`` pulse widths [us], whole microseconds: 0 at or below ``active_above``, else through the curve."""
    thr = np.array([c.threshold_us for c in curves])
    sat = np.array([c.saturation_us for c in curves])
    a = np.clip(np.nan_to_num(levels, nan=0.0), 0.0, 1.0)
    return np.where(a > active_above, np.rint(thr + a * (sat - thr)), 0.0)


@dataclass(frozen=True)
class SessionChannel:
    """One stimulation channel of a session.

    Attributes
    ----------
    muscle, label
        Channel name (a muscle of the program's set) and short label (:func:`~fesgait.model.muscleset.label_of`).
    device_channel
        The stimulator's channel number (from 1) the muscle's electrodes are plugged into.
    curve
        Its recruitment curve and current.
    period_ms
        Pulse period [ms] (1000 / frequency).
    electrode_area_cm2
        Area of the smaller electrode [cm^2], or None when not given (the current density is then not checked).
    """

    muscle: str
    label: str
    device_channel: int
    curve: Curve
    period_ms: float
    electrode_area_cm2: float | None


@dataclass(frozen=True)
class Session:
    """A session for one device: channels in the program's order and the frames of one stride.

    Attributes
    ----------
    device
        Device key (:data:`fesgait.device.limits.DEVICE_NAMES`).
    channels
        The channels (one per muscle of the program).
    frame_ms, stride_ms, toe_off_pct
        Frame length and mean stride [ms], mean toe-off [% of the stride].
    levels, pulse_width_us
        ``(F, c)`` level [0-1] and pulse width [us] of each frame and channel.
    threshold
        Levels at or below it are off [0-1].
    ramp_up_ms, ramp_down_ms
        Host-side ramps [ms] (0: none).
    """

    device: str
    channels: tuple[SessionChannel, ...]
    frame_ms: float
    stride_ms: float
    toe_off_pct: float
    levels: FloatArray
    pulse_width_us: FloatArray
    threshold: float
    ramp_up_ms: float
    ramp_down_ms: float

    @property
    def frame_edges_ms(self) -> FloatArray:
        return frame_bounds_ms(self.stride_ms, self.frame_ms)
