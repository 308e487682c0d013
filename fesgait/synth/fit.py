"""Fit the :mod:`fesgait.synth.harmonics` representations to the complete strides of a recorded trial.

The fit is linear least squares on the raw (unfiltered) signals, after the short gaps are interpolated as in step 1
of :func:`fesgait.signals.prepare.prepare_trajectory`.  Strides run from heel strike to heel strike, a heel strike
being the vertical force rising through the heel-strike threshold (20 N by default): the sample found by
:func:`fesgait.signals.events.contact_events` is refined to the crossing time by linear interpolation between the
two samples around it, so that stride times and phases are not quantised to the sample interval.  Stance ends where
the force falls back through the same threshold (the interval where the centre of pressure ``M_z / F_y`` is
defined).  Gait phase within stride ``k``: ``s = (t - t_k) / (t_{k+1} - t_k)``; normalised stance phase
``u = (t - t_k) / (t_k^off - t_k)``.

The shipped ``csu_treadmill_fit.json`` is made by ``python -m fesgait.synth.fit <rawdata.txt> <out.json>``.
"""

from __future__ import annotations

import hashlib
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import fesgait
from fesgait.config.settings import Settings, load_settings
from fesgait.errors import InputError
from fesgait.io.atomic import atomic_output
from fesgait.io.hashing import file_sha256
from fesgait.io.recording import Recording
from fesgait.model.params import FloatArray
from fesgait.signals.events import contact_events
from fesgait.signals.gaps import fill_short_gaps
from fesgait.synth import harmonics

#: Identifies the layout of the coefficients dictionary.
COEFFICIENTS_FORMAT = "fesgait.synth.coefficients/1"
#: Harmonics of the kinematic Fourier series.  The 6th harmonic of a 1.2 s stride lies at 5 Hz, the kinematic
#: low-pass cut-off of the paper and of ``SignalSettings.cutoff_freq_hz``: higher harmonics are filtered out
#: downstream, and on the CSU trial they lower the knee residual by under 0.2 deg while fitting two strides' noise.
N_HARMONICS = 6
#: Sine terms of the stance ground reaction force.  ``sin(K pi u)`` over a 0.78 s stance has K / 1.56 Hz, so
#: K = 8 reaches 5 Hz, the ground-reaction cut-off downstream (same as the kinematic one by default).
N_FORCE_TERMS = 8
#: Degree of the stance centre-of-pressure Legendre series; the residual stops falling at degree 2 (about 10 mm,
#: the noise of ``M_z / F_y`` at low force), degree 3 allows the heel-to-forefoot S-shape.
COP_DEGREE = 3
KINEMATIC_SIGNALS = ("trunk_rad", "hip_rad", "knee_rad", "hip_x_m", "hip_y_m")
FORCE_SIGNALS = ("grf_x_n", "grf_y_n")
SIGNAL_UNITS = {"trunk_rad": "rad", "hip_rad": "rad", "knee_rad": "rad", "hip_x_m": "m", "hip_y_m": "m",
                "grf_x_n": "N", "grf_y_n": "N", "cop_x_m": "m"}


@dataclass
class TrialStrides:
    """The complete strides of a trial, with the phase of every sample in them.

    Attributes
    ----------
    start_s, stop_s
        Heel-strike times [s] at the start and end of each stride (interpolated threshold crossings).
    stance_end_s
        Time the vertical force falls back through the threshold in each stride [s].
    index
        Sample indices of the recording that lie in a complete stride.
    stride
        Stride number (0-based) of each of those samples.
    phase
        Gait phase ``s`` in [0, 1) of each of those samples [-].
    stance_phase
        Normalised stance phase ``u`` of each of those samples [-] (above 1 in swing).
    signals
        Gap-filled raw signals at those samples, by :class:`Recording` attribute name (SI units).
    """

    start_s: FloatArray
    stop_s: FloatArray
    stance_end_s: FloatArray
    index: np.ndarray
    stride: np.ndarray
    phase: FloatArray
    stance_phase: FloatArray
    signals: dict[str, FloatArray]

    @property
    def stride_times_s(self) -> FloatArray:
        return self.stop_s - self.start_s

    @property
    def stance_fractions(self) -> FloatArray:
        return (self.stance_end_s - self.start_s) / self.stride_times_s


def _rising_crossing(t: FloatArray, f: FloatArray, i: int, threshold: float) -> float:
    """Time the force rises through ``threshold`` at or before sample ``i`` (linear between samples) [s]."""
    while i > 0 and f[i - 1] > threshold:
        i -= 1
    if i == 0:
        return float(t[0])
    return float(t[i - 1] + (threshold - f[i - 1]) / (f[i] - f[i - 1]) * (t[i] - t[i - 1]))


def _falling_crossing(t: FloatArray, f: FloatArray, start: int, stop: int, threshold: float) -> float:
    """Time the force falls through ``threshold`` for the last time in samples ``[start, stop)`` [s]."""
    above = np.flatnonzero(f[start:stop] > threshold)
    m = start + int(above[-1])
    return float(t[m] + (f[m] - threshold) / (f[m] - f[m + 1]) * (t[m + 1] - t[m]))


def segment_strides(rec: Recording, settings: Settings | None = None) -> TrialStrides:
    """Cut a recording into its complete strides at heel strikes of the raw vertical force.

    Strides with a gap that cannot be filled (longer than ``signals.max_gap_fill_s``) are left out.

    Raises
    ------
    InputError
        When the recording has no hip position or no complete stride.
    """
    settings = settings or load_settings()
    st = settings.strides
    if rec.hip_x_m is None or rec.hip_y_m is None or rec.cop_x_m is None:
        raise InputError(rec.source, ["the fit needs the hip position and the centre of pressure"])
    t, fy = rec.time_s, rec.grf_y_n
    step = float(np.median(np.diff(t)))
    min_phase = max(1, round(st.min_phase_s / step))
    heel_idx, toe_idx = contact_events(fy, st.heel_strike_threshold_n, st.release_threshold_n, min_phase)
    thr = st.heel_strike_threshold_n
    heel = np.array([_rising_crossing(t, fy, int(i), thr) for i in heel_idx])
    filled = {}
    for name in (*KINEMATIC_SIGNALS, *FORCE_SIGNALS):
        filled[name], _ = fill_short_gaps(getattr(rec, name), t, settings.signals.max_gap_fill_s)
    filled["cop_x_m"] = rec.cop_x_m

    keep_heel: list[tuple[float, float]] = []
    stance_end: list[float] = []
    parts: list[np.ndarray] = []
    for k in range(heel.size - 1):
        a, b = int(heel_idx[k]), int(heel_idx[k + 1])
        toe = toe_idx[(toe_idx > a) & (toe_idx < b)]
        samples = np.flatnonzero((t >= heel[k]) & (t < heel[k + 1]))
        if toe.size == 0 or not all(np.isfinite(filled[n][samples]).all() for n in (*KINEMATIC_SIGNALS,
                                                                                     *FORCE_SIGNALS)):
            continue
        keep_heel.append((heel[k], heel[k + 1]))
        stance_end.append(_falling_crossing(t, fy, a, int(toe[0]), thr))
        parts.append(samples)
    if not parts:
        raise InputError(rec.source, ["no complete stride with a toe-off and without unfillable gaps to fit"])
    starts = np.array([h[0] for h in keep_heel])
    stops = np.array([h[1] for h in keep_heel])
    index = np.concatenate(parts)
    stride = np.concatenate([np.full(p.size, k) for k, p in enumerate(parts)])
    ends = np.array(stance_end)
    phase = (t[index] - starts[stride]) / (stops[stride] - starts[stride])
    u = (t[index] - starts[stride]) / (ends[stride] - starts[stride])
    return TrialStrides(starts, stops, ends, index, stride, phase, u, {n: v[index] for n, v in filled.items()})


def _lstsq(design: FloatArray, x: FloatArray) -> tuple[FloatArray, float]:
    coef = np.asarray(np.linalg.lstsq(design, x, rcond=None)[0], dtype=np.float64)
    return coef, float(np.sqrt(np.mean((x - design @ coef) ** 2)))


def _residual(name: str, rms: float, samples: str, n: int) -> dict[str, Any]:
    out: dict[str, Any] = {"value": rms, "unit": SIGNAL_UNITS[name], "samples": samples, "n_samples": n}
    if SIGNAL_UNITS[name] == "rad":
        out["value_deg"] = float(np.rad2deg(rms))
    return out


def fit_coefficients(rec: Recording, settings: Settings | None = None, n_harmonics: int = N_HARMONICS,
                     n_force_terms: int = N_FORCE_TERMS, cop_degree: int = COP_DEGREE) -> dict[str, Any]:
    """Fit the stride representations to the complete strides of a trial.

    Parameters
    ----------
    rec
        The trial (for example from :func:`fesgait.io.marker_table.read_marker_table`); ``rec.source`` must be the
        file it was read from (its SHA-256 goes into the provenance).  The centre of pressure is fitted where it
        is defined (not gap-filled); residuals of the ground reaction are over stance, ``swing_value`` is the RMS
        of the measured force in swing, where the representation is exactly 0.
    settings
        Heel-strike thresholds and gap filling; default :func:`fesgait.config.settings.load_settings`.
    n_harmonics, n_force_terms, cop_degree
        Sizes of the three series (see the module constants).

    Returns
    -------
    dict
        JSON-serialisable: ``stride_time_s`` [s], ``stance_fraction`` [-], ``kinematics`` (Fourier ``mean``,
        ``cos``, ``sin`` per signal, signal units), ``ground_reaction`` (sine coefficients [N]), ``cop_x_m``
        (Legendre coefficients [m]), ``fit_rms_residual`` per signal with its unit, and ``provenance``.
    """
    settings = settings or load_settings()
    tr = segment_strides(rec, settings)
    sig = tr.signals
    kin_design = harmonics.fourier_design(tr.phase, n_harmonics)
    kinematics, residuals = {}, {}
    for name in KINEMATIC_SIGNALS:
        c, rms = _lstsq(kin_design, sig[name])
        kinematics[name] = {"mean": float(c[0]), "cos": c[1:n_harmonics + 1].tolist(),
                            "sin": c[n_harmonics + 1:].tolist()}
        residuals[name] = _residual(name, rms, "all samples of the complete strides", tr.phase.size)
    stance = tr.stance_phase <= 1.0
    force_design = harmonics.sine_design(tr.stance_phase[stance], n_force_terms)
    ground = {}
    for name in FORCE_SIGNALS:
        c, rms = _lstsq(force_design, sig[name][stance])
        ground[name] = c.tolist()
        residuals[name] = _residual(name, rms, "stance (vertical force above the heel-strike threshold)",
                                    int(stance.sum()))
        swing = float(np.sqrt(np.mean(sig[name][~stance] ** 2)))
        residuals[name]["swing_value"] = swing  # the measured force where the representation is exactly 0
    has_cop = stance & np.isfinite(sig["cop_x_m"])
    cop, rms = _lstsq(harmonics.legendre_design(tr.stance_phase[has_cop], cop_degree), sig["cop_x_m"][has_cop])
    residuals["cop_x_m"] = _residual("cop_x_m", rms, "stance samples with a centre of pressure",
                                     int(has_cop.sum()))
    st = settings.strides
    return {
        "format": COEFFICIENTS_FORMAT,
        "n_harmonics": n_harmonics,
        "n_force_terms": n_force_terms,
        "cop_degree": cop_degree,
        "stride_time_s": float(np.mean(tr.stride_times_s)),
        "stance_fraction": float(np.mean(tr.stance_fractions)),
        "kinematics": kinematics,
        "ground_reaction": ground,
        "cop_x_m": cop.tolist(),
        "fit_rms_residual": residuals,
        "provenance": {
            "source_file": Path(rec.source).name,
            "source_sha256": file_sha256(rec.source),
            "fitted_with": f"fesgait {fesgait.__version__}, fesgait.synth.fit.fit_coefficients",
            "method": "linear least squares on the raw signals, short gaps linearly interpolated",
            "heel_strike_threshold_n": st.heel_strike_threshold_n,
            "release_threshold_n": st.release_threshold_n,
            "max_gap_fill_s": settings.signals.max_gap_fill_s,
            "n_strides": int(tr.stride_times_s.size),
            "stride_times_s": tr.stride_times_s.tolist(),
            "stance_fractions": tr.stance_fractions.tolist(),
        },
    }


def dumps_coefficients(coefficients: dict[str, Any]) -> str:
    """The canonical JSON text of a coefficients dictionary (sorted keys, 2-space indent, final newline)."""
    return json.dumps(coefficients, indent=2, sort_keys=True, allow_nan=False) + "\n"


def coefficients_sha256(coefficients: dict[str, Any]) -> str:
    """SHA-256 of :func:`dumps_coefficients` (equal to the file's SHA-256 when written by
    :func:`write_coefficients`)."""
    return hashlib.sha256(dumps_coefficients(coefficients).encode("utf-8")).hexdigest()


def write_coefficients(path: str | Path, coefficients: dict[str, Any]) -> None:
    """Write the canonical JSON of a coefficients dictionary, atomically."""
    with atomic_output(path) as tmp:
        tmp.write_text(dumps_coefficients(coefficients), encoding="utf-8")


if __name__ == "__main__":  # pragma: no cover - maintenance entry point
    from fesgait.io.marker_table import read_marker_table

    if len(sys.argv) != 3:
        sys.exit("usage: python -m fesgait.synth.fit <marker table> <output.json>")
    write_coefficients(sys.argv[2], fit_coefficients(read_marker_table(sys.argv[1])))
