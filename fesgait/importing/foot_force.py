"""Which stances of a foot a force plate saw completely, and that foot's ground reaction with the unknown missing.

A stance counts as seen by plate P when, at mid-stance, the heel and toe markers both lie on P's surface (within
``margin_m`` of its outline), P's contact starts and ends within ``event_tolerance_s`` of the stance found from
the markers, and the other foot is not on P meanwhile.  Everything else the foot does is written as follows:

* swing (toe-off to the next heel strike, from the markers): zero, a known force;
* a stance seen by a plate: the plate's force and centre of pressure;
* any other stance: missing (a force unknown is not a force of zero); the heel-strike and toe-off rows
  themselves are zero, the force at the instant of contact and release;
* before the first and after the last gait event: missing.

``fesgait simulate`` leaves out every stride that touches a missing force, and says why.
"""

from __future__ import annotations

import itertools
import warnings
from dataclasses import dataclass, replace

import numpy as np

from fesgait.config.mapping import C3dPlates
from fesgait.importing.force_plates import ForcePlate, distance_outside
from fesgait.importing.gait_events import MarkerCalibration, Phase
from fesgait.importing.sagittal import SagittalFrame
from fesgait.model.params import FloatArray

#: A marker lower than this above the floor may be touching it (other-foot check, phase unknown) [m].
ON_FLOOR_M = 0.1
#: The other foot counts as on a plate when a heel or toe marker lies within this of its outline (the shoe
#: reaches a few centimetres beyond the markers) [m].
OTHER_FOOT_REACH_M = 0.05
#: The plate's samples are used this long before and after its contact (the force is about zero there) [s].
PAD_S = 0.05


@dataclass(frozen=True)
class Foot:
    """Heel and toe marker positions of one foot (n, 3) [m] in the lab frame, at ``time_s``."""

    time_s: FloatArray
    heel_m: FloatArray
    toe_m: FloatArray

    def footprint(self, t0: float, t1: float) -> FloatArray:
        """Median heel and toe positions (2, 3) over the middle third of ``[t0, t1]``."""
        third = (t1 - t0) / 3
        sel = (self.time_s >= t0 + third) & (self.time_s <= t1 - third)
        if not sel.any():
            sel = np.abs(self.time_s - (t0 + t1) / 2) == np.min(np.abs(self.time_s - (t0 + t1) / 2))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # a marker missing throughout: NaN, judged later
            return np.stack([np.nanmedian(self.heel_m[sel], axis=0), np.nanmedian(self.toe_m[sel], axis=0)])


@dataclass(frozen=True)
class StanceVerdict:
    """A stance from the markers and what the plates say about it.

    ``plate`` and ``contact`` (the plate's loaded interval [s]) are set when the stance was fully on one plate;
    ``reason`` says otherwise why not.
    """

    stance: Phase
    plate: int | None
    contact: tuple[float, float] | None
    reason: str


def _other_foot_on(plate: ForcePlate, other: Foot, other_phases: list[Phase], frame: SagittalFrame,
                   t0: float, t1: float) -> bool:
    """Whether the other foot stands on ``plate`` at some time in ``[t0, t1]``.

    During the other foot's known stances its footprint decides; where its phase is unknown, any heel or toe
    sample over the plate and near the floor counts.  Its known swings do not (a swinging foot may pass low over
    a plate without touching it).
    """
    for ph in other_phases:
        if ph.kind == "stance" and min(ph.stop_s, t1) > max(ph.start_s, t0):
            prints = other.footprint(max(ph.start_s, t0), min(ph.stop_s, t1))
            ok = np.all(np.isfinite(prints), axis=1)
            if np.any(distance_outside(plate, prints[ok], frame.up) <= OTHER_FOOT_REACH_M):
                return True
    known = np.zeros(other.time_s.size, bool)
    for ph in other_phases:
        known |= (other.time_s >= ph.start_s) & (other.time_s <= ph.stop_s)
    sel = (other.time_s >= t0) & (other.time_s <= t1) & ~known
    for pts in (other.heel_m[sel], other.toe_m[sel]):
        ok = np.all(np.isfinite(pts), axis=1)
        if ok.any():
            low = frame.project(pts[ok])[1] < ON_FLOOR_M
            if np.any(low & (distance_outside(plate, pts[ok], frame.up) <= OTHER_FOOT_REACH_M)):
                return True
    return False


def judge_stance(stance: Phase, foot: Foot, other: Foot, other_phases: list[Phase], plates: list[ForcePlate],
                 plate_contacts: dict[int, list[tuple[float, float]]], frame: SagittalFrame,
                 rules: C3dPlates) -> StanceVerdict:
    """Decide whether one stance was fully on one force plate (module docstring)."""
    hs, to = stance.start_s, stance.stop_s
    prints = foot.footprint(hs, to)
    if not np.all(np.isfinite(prints)):
        return StanceVerdict(stance, None, None, "heel or toe marker missing at mid-stance")
    if not plates:
        return StanceVerdict(stance, None, None, "no force plate in the file")
    outside = [distance_outside(p, prints, frame.up) for p in plates]
    best = int(np.argmin([np.max(d) for d in outside]))
    plate, d = plates[best], outside[best]
    overlap = [(min(off, to) - max(on, hs), on, off) for on, off in plate_contacts.get(plate.number, [])]
    overlap = [o for o in overlap if o[0] > 0]
    if np.max(d) > rules.margin_m:
        if not overlap or np.min(d) > rules.margin_m:
            return StanceVerdict(stance, None, None, "not on a force plate")
        which = "heel" if d[0] >= d[1] else "toe"
        return StanceVerdict(stance, None, None, f"partly off force plate {plate.number} (the {which} marker "
                                                 f"lies {np.max(d):.3f} m outside its edge at mid-stance)")
    if not overlap:
        return StanceVerdict(stance, None, None, f"over force plate {plate.number}, which records no contact")
    _, on, off = max(overlap)
    if abs(on - hs) > rules.event_tolerance_s or abs(off - to) > rules.event_tolerance_s:
        return StanceVerdict(stance, None, None, f"force plate {plate.number} is loaded {on:.2f}-{off:.2f} s, the "
                                                 f"stance found from the markers is {hs:.2f}-{to:.2f} s")
    if _other_foot_on(plate, other, other_phases, frame, on, off):
        return StanceVerdict(stance, None, None, f"the other foot is on force plate {plate.number} at the same "
                                                 "time")
    return StanceVerdict(stance, plate.number, (on, off), "")


def on_plate_time_line(heel_strikes_s: list[float], foot_phases: list[Phase], verdicts: list[StanceVerdict],
                        cal: MarkerCalibration) -> tuple[list[tuple[float, str]], list[Phase], list[StanceVerdict]]:
    """The foot's events on the plates' time line: the plate's contact where a plate saw the stance, the markers'
    event moved by ``cal`` elsewhere.

    Parameters
    ----------
    heel_strikes_s, foot_phases, verdicts
        The foot's heel strikes [s] and phases from the markers, and the verdicts on its stances.
    cal
        The trial's calibration of the markers against the plates.

    Returns
    -------
    strikes
        Each heel strike [s] with its source (``force plate 2``, ``markers +22 ms (calibrated)``, ``markers
        (uncalibrated)``).
    phases, verdicts
        The phases and verdicts with the moved event times.
    """
    seen = [v for v in verdicts if v.contact is not None]
    by_start = {v.stance.start_s: v for v in seen}
    by_stop = {v.stance.stop_s: v for v in seen}
    markers = (f"markers {1000 * cal.heel_strike_s:+.0f} ms (calibrated)" if cal.calibrated else
               "markers (uncalibrated)")

    def strike(t: float) -> tuple[float, str]:
        v = by_start.get(t)
        if v is not None and v.contact is not None:
            return v.contact[0], f"force plate {v.plate}"
        return t + cal.heel_strike_s, markers

    def release(t: float) -> float:
        v = by_stop.get(t)
        return v.contact[1] if v is not None and v.contact is not None else t + cal.toe_off_s

    def moved(ph: Phase) -> Phase:
        if ph.kind == "stance":
            return Phase(ph.kind, strike(ph.start_s)[0], release(ph.stop_s))
        return Phase(ph.kind, release(ph.start_s), strike(ph.stop_s)[0])

    return ([strike(t) for t in heel_strikes_s], [moved(ph) for ph in foot_phases],
            [replace(v, stance=moved(v.stance)) for v in verdicts])


@dataclass
class FootForce:
    """The foot's ground reaction on the output grid, with heel strikes.

    ``grf_x_n``, ``grf_y_n`` [N] and ``cop_x_m`` [m] are NaN where unknown (the centre of pressure also where the
    foot is unloaded); ``heel_strike`` marks heel-strike rows.
    """

    grf_x_n: FloatArray
    grf_y_n: FloatArray
    cop_x_m: FloatArray
    heel_strike: np.ndarray


def row_on_grid(grid_s: FloatArray, t: float) -> int | None:
    """The row of an even grid ``grid_s`` [s] nearest to time ``t`` [s]; None where ``t`` lies more than half a step
    outside the grid (an event there is not the grid's first or last row)."""
    step = float(grid_s[1] - grid_s[0])
    if not grid_s[0] - step / 2 <= t <= grid_s[-1] + step / 2:
        return None
    return int(np.clip(np.rint((t - grid_s[0]) / step), 0, grid_s.size - 1))


def assemble(grid_s: FloatArray, heel_strikes_s: list[float], phases: list[Phase], verdicts: list[StanceVerdict],
             plate_signals: dict[int, tuple[FloatArray, FloatArray, FloatArray]]) -> FootForce:
    """Write the foot's force on the grid (module docstring).

    Parameters
    ----------
    grid_s
        Output times [s], evenly spaced.
    heel_strikes_s
        Every heel strike of the foot [s] (the importer's: on the plates' time line, see
        :func:`fesgait.importing.gait_events.calibrate`); one outside the grid is not marked.
    phases, verdicts
        The foot's phases and the verdicts on its stances, with the same event times.
    plate_signals
        By plate number: sagittal force along X and Y [N] and centre of pressure along X [m] on the grid.
    """
    n, step = grid_s.size, float(grid_s[1] - grid_s[0])

    def row(t: float) -> int:
        return int(np.clip(np.rint((t - grid_s[0]) / step), 0, n - 1))

    fx, fy, cop = np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)
    for ph in phases:
        if ph.kind == "swing":
            fx[row(ph.start_s):row(ph.stop_s) + 1] = 0.0
            fy[row(ph.start_s):row(ph.stop_s) + 1] = 0.0
    heel = set()
    starts = {v.stance.start_s: v for v in verdicts}
    for t in heel_strikes_s:
        v = starts.get(t)
        k = row_on_grid(grid_s, v.contact[0] if v is not None and v.contact is not None else t)
        if k is not None:
            heel.add(k)
    for v in verdicts:
        a, b = row(v.stance.start_s), row(v.stance.stop_s)
        if v.plate is None or v.contact is None:
            fx[a + 1:b], fy[a + 1:b] = np.nan, np.nan
            fx[[a, b]], fy[[a, b]] = 0.0, 0.0
            continue
        sx, sy, sc = plate_signals[v.plate]
        lo = row(min(v.contact[0], v.stance.start_s) - PAD_S)
        hi = row(max(v.contact[1], v.stance.stop_s) + PAD_S) + 1
        fx[lo:hi], fy[lo:hi], cop[lo:hi] = sx[lo:hi], sy[lo:hi], sc[lo:hi]
    hs = np.zeros(n, bool)
    hs[sorted(heel)] = True
    return FootForce(fx, fy, cop, hs)


def stride_counts(heel_strike: np.ndarray, known: np.ndarray) -> tuple[int, int]:
    """Strides between consecutive heel strikes, and how many of them have every sample ``known``."""
    idx = np.flatnonzero(heel_strike)
    complete = sum(bool(known[a:b + 1].all()) for a, b in itertools.pairwise(idx))
    return max(idx.size - 1, 0), complete
