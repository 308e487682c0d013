"""Heel strikes and toe-offs from markers, for strides that no force plate saw.

Method of Zeni, Richards and Higginson (2008, Gait & Posture 27:710-714): along the walking direction, a heel
strike is a maximum of the heel marker's position relative to the pelvis, a toe-off a minimum of the toe
marker's position relative to the pelvis.  It works overground and on a treadmill and needs no force; its
reported accuracy is about 1-2 frames at 120 Hz for heel strikes and somewhat worse for toe-offs, but its
events are systematically early or late by an amount that depends on the walker and the markers (on the trials
here the heel strike comes 22-50 ms before the plate's contact).  Where a foot stands fully on a force plate the
importer takes both events from the plate's contact (more exact), and it moves every other event by the offset
between the two methods measured on the trial's own plate stances (:func:`calibrate`), so that every event of a
trial is on the plate's time line and a stride between a plate event and a marker event has its true length.

Only what lies between two detected events is known: before the first and after the last event the foot's
phase is unknown, and so is its force.
"""

from __future__ import annotations

import itertools
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from fesgait.model.params import FloatArray
from fesgait.signals.filtering import finite_runs

#: Smallest height of a peak above its surroundings [m]; the heel moves about 0.3-0.5 m relative to the pelvis.
MIN_PROMINENCE_M = 0.05
#: Shortest time between two heel strikes (or two toe-offs) of one foot [s].
MIN_SEPARATION_S = 0.5
#: A peak closer than this to the start or end of a run of recorded samples is not trusted [s].
EDGE_S = 0.02


@dataclass(frozen=True)
class Phase:
    """A stance or swing of one foot, from one event to the next: ``[start_s, stop_s]``."""

    kind: str
    start_s: float
    stop_s: float


def _peaks(time_s: FloatArray, x: FloatArray) -> list[float]:
    """Times of the maxima of ``x``, each run of finite samples on its own."""
    from scipy.signal import find_peaks
    dt = float(np.median(np.diff(time_s)))
    out: list[float] = []
    for a, b in finite_runs(np.isfinite(x)):
        if b - a < 5:
            continue
        idx, _ = find_peaks(x[a:b], prominence=MIN_PROMINENCE_M, distance=max(1, round(MIN_SEPARATION_S / dt)))
        edge = round(EDGE_S / dt)
        out += [float(time_s[a + i]) for i in idx if edge <= i < b - a - edge]
    return out


def foot_events(time_s: FloatArray, heel_fwd_m: FloatArray, toe_fwd_m: FloatArray,
                pelvis_fwd_m: FloatArray) -> tuple[list[float], list[float]]:
    """Heel-strike and toe-off times [s] of one foot.

    Parameters
    ----------
    time_s
        Frame times [s].
    heel_fwd_m, toe_fwd_m, pelvis_fwd_m
        Positions along the walking direction [m], NaN where missing.
    """
    return _peaks(time_s, heel_fwd_m - pelvis_fwd_m), _peaks(time_s, pelvis_fwd_m - toe_fwd_m)


def phases(heel_strikes_s: list[float], toe_offs_s: list[float]) -> list[Phase]:
    """Stances (heel strike to toe-off) and swings (toe-off to heel strike) between consecutive events.

    Two events of the same kind in a row (one was missed) leave the time between them unknown.
    """
    events = sorted([(t, "hs") for t in heel_strikes_s] + [(t, "to") for t in toe_offs_s])
    out = []
    for (t0, k0), (t1, k1) in itertools.pairwise(events):
        if k0 == "hs" and k1 == "to":
            out.append(Phase("stance", t0, t1))
        elif k0 == "to" and k1 == "hs":
            out.append(Phase("swing", t0, t1))
    return out


@dataclass(frozen=True)
class MarkerCalibration:
    """What to add to the markers' events to bring them onto the force plates' time line.

    Attributes
    ----------
    heel_strike_s, toe_off_s
        Plate contact onset minus the markers' heel strike, and plate release minus the markers' toe-off [s]:
        the median over the trial's stances fully on a plate; 0 when there is none (``stances`` empty).
    stances
        One description per stance measured (foot, times, plate, both offsets).
    """

    heel_strike_s: float = 0.0
    toe_off_s: float = 0.0
    stances: list[str] = field(default_factory=list)

    @property
    def calibrated(self) -> bool:
        return bool(self.stances)

    def describe(self) -> str:
        """One line for the import's notes."""
        if not self.calibrated:
            return ("marker events not calibrated: no stance of either foot lies fully on a force plate, so every "
                    "gait event is the markers' own (Zeni et al. 2008), with its unknown offset from the true "
                    "contact; stride durations are unaffected since all events share it")
        return (f"marker events calibrated on the plate: heel strike {1000 * self.heel_strike_s:+.0f} ms, toe-off "
                f"{1000 * self.toe_off_s:+.0f} ms (plate minus markers, median over {len(self.stances)} "
                f"stance{'s' if len(self.stances) > 1 else ''}: {'; '.join(self.stances)}); every event no plate "
                "saw is moved by that")


def calibrate(measured: list[tuple[str, Phase, tuple[float, float], int]]) -> MarkerCalibration:
    """The offsets of :class:`MarkerCalibration` from the stances seen by a plate.

    Parameters
    ----------
    measured
        Per stance fully on a plate: the foot (``right``/``left``), the stance from the markers, the plate's
        loaded interval ``(on_s, off_s)`` [s] and the plate's number.
    """
    if not measured:
        return MarkerCalibration()
    d_hs = [c[0] - st.start_s for _, st, c, _ in measured]
    d_to = [c[1] - st.stop_s for _, st, c, _ in measured]
    text = [f"{foot} {st.start_s:.3f}-{st.stop_s:.3f} s on plate {n}: {1000 * a:+.0f} / {1000 * b:+.0f} ms"
            for (foot, st, _, n), a, b in zip(measured, d_hs, d_to, strict=True)]
    return MarkerCalibration(float(np.median(d_hs)), float(np.median(d_to)), text)


def count_sources(sources: list[str]) -> str:
    """``2 force plate 2, 1 markers +22 ms (calibrated)``: how many heel strikes came from each source, in the
    order first seen."""
    return ", ".join(f"{n} {src}" for src, n in Counter(sources).items())
