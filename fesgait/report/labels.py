"""How a stored figure reads on a page: one table of labels and units for summary keys and subject parameters.

A result's summary (``--summary-json``, the root attribute ``summary``) and a subject's parameters are stored
under codes (``knee_error_mean_rad``, ``charge_per_stride_uc``, ``d_11``), in SI units with angles in radians.
Pages and printed tables show a human label with the code beside it and the unit in a column of its own, angles
in degrees and fractions in percent.  A key of the summary that has no entry in :data:`SUMMARY_KEYS` is still
shown, labelled from its name: the unit from its suffix (:data:`UNIT_SUFFIXES`, ``_ms`` -> ms, ``_fraction`` ->
%, ``_rad`` -> deg), the rest of the name as words; a new key that needs a better label is one more line in
:data:`SUMMARY_KEYS`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from fesgait.model.muscleset import MuscleSet, title_of
from fesgait.model.params import CHANNELS

DEG_PER_RAD = 180.0 / math.pi


@dataclass(frozen=True)
class Label:
    """How one stored figure is shown.

    Attributes
    ----------
    text
        Human label (``knee angle error, mean over all samples``).
    unit
        Unit as shown (``deg``; empty for a count or a word).
    factor
        Multiplies the stored value into the shown unit (``180 / pi`` for radians shown in degrees).
    digits
        Decimals shown.
    """

    text: str
    unit: str = ""
    factor: float = 1.0
    digits: int = 3


#: Muscle and channel names as words.
MUSCLE_WORDS = {"knee_flexor": "knee flexor", "knee_extensor": "knee extensor", "hip_flexor": "hip flexor",
                "hip_extensor": "hip extensor"}

#: Summary keys -> label.  Angles stored in rad are shown in degrees, fractions in percent.
SUMMARY_KEYS: dict[str, Label] = {
    "strides_total": Label("strides simulated", "", 1.0, 0),
    "strides_unstable": Label("strides unstable", "", 1.0, 0),
    **{f"{j}_error_{s}_rad": Label(f"{j} angle error, {w} over all samples", "deg", DEG_PER_RAD, 2)
       for j in ("knee", "hip") for s, w in (("mean", "mean"), ("sd", "sd"), ("max", "maximum"))},
    "hip_force_error_mean_n": Label("hip joint force error, mean of the stable strides", "N", 1.0, 1),
    "hip_torque_error_mean_nm": Label("hip joint torque error, mean of the stable strides", "N m", 1.0, 1),
    "hip_force_error_strides": Label("stable strides in the hip force and torque errors", "", 1.0, 0),
    "on_track_fraction": Label("strides on track (never diverged, peak errors within the track limit)", "%", 100.0,
                               1),
    "track_within_deg": Label("track limit: peak knee and hip error of a stride on track", "deg", 1.0, 1),
    **{f"within_{d}_deg_fraction": Label(f"strides whose peak knee and hip errors stay within {d} deg", "%",
                                         100.0, 1) for d in (5, 10, 20)},
    "on_track_fraction_after_10_strides": Label("strides on track after each walk's first 10", "%", 100.0, 1),
    "diverged_fraction": Label("strides that diverge", "%", 100.0, 1),
    "first_lost_stride": Label("first stride off track", "", 1.0, 0),
    "continuous": Label("one continuous walk (the state carried from stride to stride)"),
    "walks": Label("walks replayed", "", 1.0, 0),
    "design_holds_delay_ms": Label("sensor delays the design keeps on track (its own scan)", "ms", 1.0, 0),
    "holds_delay_ms": Label("sensor delays this replay keeps on track (its scan)", "ms", 1.0, 0),
    "delay_scan_range_ms": Label("sensor delays scanned", "ms", 1.0, 0),
    "holds_fraction": Label("share of strides on track that counts as holding", "%", 100.0, 0),
    "sensor_delay_ms": Label("sensor delay", "ms", 1.0, 0),
    "frame_ms": Label("stimulator frame", "ms", 1.0, 0),
    "sensor_noise_deg": Label("sensor noise on the angles (sd)", "deg", 1.0, 2),
    "sensor_rate_noise_deg_s": Label("sensor noise on the angular rates (sd)", "deg/s", 1.0, 2),
    "sensor_noise_seed": Label("seed of the sensor noise", "", 1.0, 0),
    "stimulation_frequency_hz": Label("stimulation frequency", "Hz", 1.0, 1),
    "ramp_rise_per_s": Label("stimulator ramp, rise", "level/s", 1.0, 1),
    "ramp_fall_per_s": Label("stimulator ramp, fall", "level/s", 1.0, 1),
    "activation_time_constants_s": Label("activation rise and decay time constants", "s", 1.0, 3),
    "charge_per_stride_uc": Label("stimulation charge per stride", "µC", 1.0, 1),
    "fatigue_sustained_strides": Label("strides sustained before the first that cannot be tracked", "", 1.0, 0),
    "fatigue_sustains_whole_session": Label("the whole session is sustained", ""),
    "fatigue_walking_s": Label("walking time sustained", "s", 1.0, 1),
    "fatigue_rest_s": Label("rest time within the sustained part", "s", 1.0, 1),
    "fatigue_first_failing_stride": Label("first stride that cannot be tracked", "", 1.0, 0),
    "fatigue_failure_reason": Label("why it cannot be tracked"),
    "fatigue_fails_with_fresh_muscles": Label("it fails with fresh muscles too"),
    "fatigue_limiting_muscle": Label("muscle whose fatigue limits it"),
    "fatigue_limiting_fitness": Label("that muscle's lowest fitness in that stride", "0-1", 1.0, 2),
    "fatigue_fixed_point_residual": Label("session fixed point, residual", "0-1", 1.0, 6),
    "fatigue_fixed_point_passes": Label("session fixed point, solves", "", 1.0, 0),
    "uncertainty_on_track_fraction": Label("strides on track over all drawn patients", "%", 100.0, 1),
    "uncertainty_draws": Label("drawn patients", "", 1.0, 0),
    "tracking_fraction": Label("drawn patients that walk (track within the paper's errors)", "%", 100.0, 1),
    "saturation_fraction": Label("saturated samples", "%", 100.0, 1),
}

#: Words for coded values of the summary: key -> (label, value -> words).
CHOICES: dict[str, tuple[str, dict[str, str]]] = {
    "grf_point": ("ground reaction applied at", {"cop": "the centre of pressure",
                                                 "shank-end": "the shank's end (point G)"}),
}

#: Unit suffixes of stored names, longest first: suffix -> (unit shown, factor from the stored unit).
UNIT_SUFFIXES: tuple[tuple[str, str, float], ...] = (
    ("_rad_s", "deg/s", DEG_PER_RAD), ("_deg_s", "deg/s", 1.0), ("_per_s", "1/s", 1.0), ("_fraction", "%", 100.0),
    ("_rad", "deg", DEG_PER_RAD), ("_deg", "deg", 1.0), ("_pct", "%", 1.0), ("_ms", "ms", 1.0), ("_hz", "Hz", 1.0),
    ("_nm", "N m", 1.0), ("_n_m", "N m", 1.0), ("_uc", "µC", 1.0), ("_us", "µs", 1.0), ("_ma", "mA", 1.0),
    ("_kg", "kg", 1.0), ("_m", "m", 1.0), ("_s", "s", 1.0), ("_n", "N", 1.0),
)


def summary_label(key: str) -> Label:
    """The label of a summary key: from :data:`SUMMARY_KEYS`, else from its name and unit suffix."""
    if key in SUMMARY_KEYS:
        return SUMMARY_KEYS[key]
    for suffix, unit, factor in UNIT_SUFFIXES:
        if key.endswith(suffix) and len(key) > len(suffix):
            return Label(key[: -len(suffix)].replace("_", " "), unit, factor, 3 if unit != "%" else 1)
    return Label(key.replace("_", " "))


#: Fields of a muscle's torque law, eqs. (4)-(9): index j of c_ij -> (what it is, unit).
_C_FIELDS = {0: ("strength at angle 0", "N m"), 1: ("torque-angle slope", "N m/rad"),
             2: ("torque-angle curvature", "N m/rad²"), 3: ("torque-velocity slope", "s/rad"),
             4: ("torque-velocity plateau", "-")}
#: Fields of a joint's passive torque, eqs. (10)-(11): index j of d_ij -> (what it is, unit).
_D_FIELDS = {1: ("passive stiffness", "N m/rad"), 2: ("passive damping", "N m s/rad"),
             3: ("flexion end-range gain", "N m"), 4: ("flexion end-range steepness", "1/rad"),
             5: ("extension end-range gain", "N m"), 6: ("extension end-range steepness", "1/rad")}
_D_JOINT = {1: "knee", 3: "hip"}
#: Dotted subject-file fields -> (what it is, unit as shown, factor).
_FIELDS = {"neutral_angle_rad": ("neutral angle", "deg", DEG_PER_RAD),
           "threshold_pulse_width_us": ("threshold pulse width", "µs", 1.0),
           "saturation_pulse_width_us": ("saturation pulse width", "µs", 1.0),
           "max_current_ma": ("current", "mA", 1.0),
           "min_fitness": ("fatigue floor (lowest fitness)", "0-1", 1.0),
           "fatigue_time_constant_s": ("fatigue time constant", "s", 1.0),
           "recovery_time_constant_s": ("recovery time constant", "s", 1.0),
           "frequency_factor": ("fatigue frequency factor", "-", 1.0),
           "mass_kg": ("mass", "kg", 1.0), "length_m": ("length", "m", 1.0),
           "com_from_knee_m": ("centre of mass from the knee", "m", 1.0),
           "com_from_hip_m": ("centre of mass from the hip", "m", 1.0),
           "inertia_kg_m2": ("moment of inertia about the centre of mass", "kg m²", 1.0)}


@dataclass(frozen=True)
class ParameterLabel:
    """A subject parameter as shown: ``text`` with its ``code`` beside it, the unit, and the factor that turns the
    stored value into that unit (angles in degrees)."""

    text: str
    code: str
    unit: str
    factor: float = 1.0

    def heading(self) -> str:
        """``knee passive stiffness d_11 [N m/rad]``."""
        return f"{self.text} {self.code}" + (f" [{self.unit}]" if self.unit and self.unit != "-" else "")


def parameter_label(name: str, muscles: MuscleSet | None = None) -> ParameterLabel:
    """The label of a parameter name (``c_20``, ``d_11``, ``passive.knee.neutral_angle_rad``,
    ``fatigue.knee_extensor.min_fitness``, ``shank.mass_kg``); an unknown name is shown as itself.  ``muscles``
    names the muscles of ``c_5j`` and beyond (a set with more than the paper's four)."""
    m = re.fullmatch(r"c_([1-4])([0-4])", name)
    if m:
        what, unit = _C_FIELDS[int(m.group(2))]
        return ParameterLabel(f"{MUSCLE_WORDS[CHANNELS[int(m.group(1)) - 1]]} {what}", name, unit)
    m = re.fullmatch(r"c_([5-9])([0-4])", name)
    if m and muscles is not None and int(m.group(1)) <= muscles.n:  # a muscle beyond the paper's four
        what, unit = _C_FIELDS[int(m.group(2))]
        return ParameterLabel(f"{title_of(muscles.names[int(m.group(1)) - 1])} {what}", name, unit)
    m = re.fullmatch(r"d_([13])([1-6])", name)
    if m:
        what, unit = _D_FIELDS[int(m.group(2))]
        return ParameterLabel(f"{_D_JOINT[int(m.group(1))]} {what}", name, unit)
    parts = name.split(".")
    field = parts[-1]
    if field in _FIELDS:
        what, unit, factor = _FIELDS[field]
        owner = " ".join(MUSCLE_WORDS.get(p, title_of(p)) for p in parts[:-1] if p not in ("passive", "stimulation",
                                                                                    "fatigue"))
        return ParameterLabel(f"{owner} {what}".strip(), name, unit, factor)
    return ParameterLabel(name.replace("_", " "), name, "")


def strength_code(muscle: str) -> str:
    """``c_i0`` of a muscle (its torque at full activation at angle 0)."""
    return f"c_{CHANNELS.index(muscle) + 1}0"


_RAD = re.compile(r"(?<![\w.])(-?\d+(?:\.\d+)?(?:e-?\d+)?) rad\b(?![/^²\w])")


def in_degrees(text: str) -> str:
    """``text`` with every angle written in radians (``0.600 rad``) rewritten in degrees (``34.4 deg``); rates
    (``rad/s``) and units of coefficients (``N m/rad``) are left alone.  For lines stored in radians (a stride's
    status, a divergence reason) shown on a page or screen."""

    def deg(m: re.Match[str]) -> str:
        value = float(m.group(1)) * DEG_PER_RAD
        return f"{value:.{2 if abs(value) < 1.0 else 1}f} deg"

    return _RAD.sub(deg, text)
