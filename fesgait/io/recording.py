"""A walking recording as read from a file, in SI units and the fesgait sign conventions.

This is where every reader ends (trajectory CSV, marker tables, generated trajectories) and where
:mod:`fesgait.signals` starts.  Units: angles [rad], forces [N], positions [m], accelerations [m/s^2].
Signs: ``docs/conventions.md`` (flexion positive; trunk against the forward horizontal; ground on foot, X forward,
Y up).  Nothing here is filtered or resampled.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from fesgait.model.params import FloatArray


@dataclass
class Recording:
    """One recorded (or generated) walking trial.

    Attributes
    ----------
    source
        File the data came from (for messages and provenance).
    time_s
        Sample times [s], strictly increasing; with ``trial``, strictly increasing within each trial, and a trial
        may start its clock again (its first time at or before the previous trial's end), as the file gives them.
    trunk_rad, hip_rad, knee_rad
        Trunk angle against the forward horizontal (pi/2 upright), hip and knee flexion [rad].
    grf_x_n, grf_y_n
        Ground reaction force, ground on foot [N].
    hip_acc_x_m_s2, hip_acc_y_m_s2
        Hip acceleration [m/s^2], or None when it is to be derived from the hip position.
    hip_x_m, hip_y_m
        Hip joint position [m] (same frame as the centre of pressure), or None.
    cop_x_m
        Centre of pressure along the floor [m], NaN where the foot is unloaded, or None.
    arm_force_y_n
        Vertical force the arms carry on a walker or crutches (the handles on the body, both hands together, up
        positive) [N], or None (``docs/support.md``).
    heel_strike
        Boolean heel-strike markers, or None to detect heel strikes from the vertical force.
    emg
        EMG envelopes by muscle name (the part after ``emg_``), arbitrary units.
    line_numbers
        File line of each sample (1-based), for messages.
    header
        Comment lines of the file (without the leading ``#``), kept for provenance.
    trial
        Trial number of each sample (1, 2, ...: several trials of one person written one after another), or None
        for a single trial.  Strides never span two trials.
    """

    source: str
    time_s: FloatArray
    trunk_rad: FloatArray
    hip_rad: FloatArray
    knee_rad: FloatArray
    grf_x_n: FloatArray
    grf_y_n: FloatArray
    hip_acc_x_m_s2: FloatArray | None = None
    hip_acc_y_m_s2: FloatArray | None = None
    hip_x_m: FloatArray | None = None
    hip_y_m: FloatArray | None = None
    cop_x_m: FloatArray | None = None
    arm_force_y_n: FloatArray | None = None
    heel_strike: np.ndarray | None = None
    emg: dict[str, FloatArray] = field(default_factory=dict)
    line_numbers: np.ndarray | None = None
    header: list[str] = field(default_factory=list)
    trial: np.ndarray | None = None

    @property
    def n_samples(self) -> int:
        return int(self.time_s.shape[0])

    def line_of(self, index: int) -> int:
        """File line of sample ``index`` (1-based), or the sample number + 1 when the lines are unknown."""
        if self.line_numbers is None:
            return index + 1
        return int(self.line_numbers[index])

    def signals(self) -> dict[str, FloatArray]:
        """All float signals present, by attribute name (EMG as ``emg_<name>``)."""
        out = {}
        for name in ("trunk_rad", "hip_rad", "knee_rad", "grf_x_n", "grf_y_n", "hip_acc_x_m_s2",
                     "hip_acc_y_m_s2", "hip_x_m", "hip_y_m", "cop_x_m", "arm_force_y_n"):
            value = getattr(self, name)
            if value is not None:
                out[name] = value
        out.update({f"emg_{k}": v for k, v in self.emg.items()})
        return out


#: Start of the header line that records the body of the person who walks a trajectory (``# `` before it in the
#: file): ``walker body: mass_kg M, leg_length_m L (hip to sole); <where the figures came from>``, each figure a
#: number or ``unknown``.  ``fesgait generate``, ``import`` and ``scale`` write it; ``scale`` reads it as the
#: default reference body.
BODY_HEADER_PREFIX = "walker body:"
_BODY_LINE = re.compile(r"^walker body: mass_kg (?P<mass>\S+), leg_length_m (?P<leg>\S+) \(hip to sole\)"
                        r"(?:; (?P<source>.*))?$")


@dataclass(frozen=True)
class WalkerBody:
    """The body recorded in a trajectory's header: body mass [kg] and leg length, hip to sole [m] (None where
    unknown), and where the figures came from."""

    mass_kg: float | None
    leg_length_m: float | None
    source: str

    def header_line(self) -> str:
        """The header line (without the leading ``# ``)."""
        return (f"{BODY_HEADER_PREFIX} mass_kg {_figure_text(self.mass_kg, 2)}, "
                f"leg_length_m {_figure_text(self.leg_length_m, 4)} (hip to sole); {self.source}")


def _figure_text(value: float | None, digits: int) -> str:
    """A header line's figure: ``value`` with ``digits`` decimals, or ``unknown`` for None."""
    return "unknown" if value is None else f"{value:.{digits}f}"


def _figure_value(line: str, text: str) -> float | None:
    """The figure ``text`` of header line ``line``: None for ``unknown``, else a positive finite number (ValueError
    naming the line otherwise)."""
    if text == "unknown":
        return None
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"header line {line!r}: {text!r} is not a positive number or 'unknown'")
    return value


def walker_body(header: list[str]) -> WalkerBody | None:
    """The body line of a trajectory's header (comment lines without the ``#``), or None when it has none.

    Only a line of the file's own header counts: the lines a derived file copies from its source (prefixed, such
    as ``reference: ``) are not matched.

    Raises
    ------
    ValueError
        A body line whose figures are neither positive finite numbers nor ``unknown``.
    """
    for line in header:
        line = line.strip()
        if not line.startswith(BODY_HEADER_PREFIX):
            continue
        m = _BODY_LINE.match(line)
        if m is None:
            raise ValueError(f"header line {line!r} is not 'walker body: mass_kg M, leg_length_m L (hip to sole); "
                             "source'")
        mass_kg, leg_length_m = (_figure_value(line, m.group(key)) for key in ("mass", "leg"))
        return WalkerBody(mass_kg, leg_length_m, m.group("source") or "no source given")
    return None


#: Start of the header line that records a trajectory's walking speed: ``walk speed: V m/s; <how it is known>``
#: (``V`` a number or ``unknown``).  ``generate``, ``import`` and ``scale`` write it where they know the speed; the
#: summary of ``simulate`` reports it (:mod:`fesgait.analysis.walk`).
SPEED_HEADER_PREFIX = "walk speed:"
_SPEED_LINE = re.compile(r"^walk speed: (?P<speed>\S+) m/s(?:; (?P<source>.*))?$")


@dataclass(frozen=True)
class WalkSpeed:
    """A trajectory's walking speed [m/s] (None where unknown) and how it is known."""

    speed_m_s: float | None
    source: str

    def header_line(self) -> str:
        """The header line (without the leading ``# ``)."""
        return f"{SPEED_HEADER_PREFIX} {_figure_text(self.speed_m_s, 4)} m/s; {self.source}"


def walk_speed(header: list[str]) -> WalkSpeed | None:
    """The walking-speed line of a trajectory's own header, or None.

    Raises
    ------
    ValueError
        A speed line whose figure is neither a positive finite number nor ``unknown``.
    """
    for line in header:
        line = line.strip()
        if not line.startswith(SPEED_HEADER_PREFIX):
            continue
        m = _SPEED_LINE.match(line)
        if m is None:
            raise ValueError(f"header line {line!r} is not 'walk speed: V m/s; source'")
        return WalkSpeed(_figure_value(line, m.group("speed")), m.group("source") or "no source given")
    return None
