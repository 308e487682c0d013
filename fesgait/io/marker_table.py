"""Sagittal marker tables with a force plate in columns (for example the CSU treadmill trial).

The table is whitespace- or tab-separated with one header line (a leading ``%`` or ``#`` is allowed) naming the
columns ``<MARKER>.PosX``/``<MARKER>.PosY`` [m] and the force-plate columns.  Angles come from the markers:

* trunk: the shoulder-to-hip line against +X (90 deg upright);
* thigh: hip to knee, shank: knee to ankle, both against +X;
* hip flexion ``phi_T - phi_TR - pi`` and knee flexion ``phi_T - phi_S`` (``docs/conventions.md``).

The centre of pressure along the plate is ``x = M_z / F_y`` while the foot is loaded (the plate's moment about its
origin at floor level) and missing otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fesgait.errors import InputError
from fesgait.io.recording import Recording
from fesgait.model.params import FloatArray


@dataclass(frozen=True)
class MarkerMapping:
    """Which table columns hold what.

    Attributes
    ----------
    time, shoulder, hip, knee, ankle
        Time column and marker name prefixes (``<name>.PosX``, ``<name>.PosY``).
    force_x, force_y, moment_z
        Force-plate columns: force of the ground on the foot [N] and moment about the plate origin [N m].
    loaded_threshold_n
        Vertical force above which the centre of pressure is computed [N].
    """

    time: str = "TimeStamp"
    shoulder: str = "RSHO"
    hip: str = "RGTRO"
    knee: str = "RLEK"
    ankle: str = "RLM"
    force_x: str = "FP2.ForX"
    force_y: str = "FP2.ForY"
    moment_z: str = "FP2.MomZ"
    loaded_threshold_n: float = 20.0


def segment_angle(proximal_x: FloatArray, proximal_y: FloatArray, distal_x: FloatArray,
                  distal_y: FloatArray) -> FloatArray:
    """Angle of the line from a proximal to a distal point against +X, unwrapped to [0, 2 pi) [rad]."""
    return np.mod(np.arctan2(distal_y - proximal_y, distal_x - proximal_x), 2 * np.pi)


def read_marker_table(path: str | Path, mapping: MarkerMapping | None = None) -> Recording:
    """Read a marker table into a :class:`Recording` (angles from markers, force and COP from the plate)."""
    mapping = mapping or MarkerMapping()
    path = Path(path)
    source = str(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        raise InputError(source, ["file not found"]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(source, [f"cannot be read as text: {exc}"]) from None
    if not lines:
        raise InputError(source, ["empty file"])
    names = lines[0].lstrip("%#").split()
    needed = [mapping.time, mapping.force_x, mapping.force_y, mapping.moment_z]
    for label in (mapping.shoulder, mapping.hip, mapping.knee, mapping.ankle):
        needed += [f"{label}.PosX", f"{label}.PosY"]
    missing = [n for n in needed if n not in names]
    if missing:
        raise InputError(source, [f"missing column {n!r} (header has: {', '.join(names)})" for n in missing])
    try:
        data = np.array([[float(v) for v in line.split()] for line in lines[1:] if line.strip()], dtype=float)
    except ValueError as exc:
        raise InputError(source, [f"a data row is not numeric: {exc}"]) from None
    if data.ndim != 2 or data.shape[1] != len(names):
        raise InputError(source, [f"rows do not all have {len(names)} values"])
    col = {n: data[:, i] for i, n in enumerate(names)}

    def marker(name: str) -> tuple[FloatArray, FloatArray]:
        return col[f"{name}.PosX"], col[f"{name}.PosY"]

    sx, sy = marker(mapping.shoulder)
    hx, hy = marker(mapping.hip)
    kx, ky = marker(mapping.knee)
    ax, ay = marker(mapping.ankle)
    trunk = segment_angle(hx, hy, sx, sy)
    thigh = segment_angle(hx, hy, kx, ky)
    shank = segment_angle(kx, ky, ax, ay)
    fy = col[mapping.force_y]
    with np.errstate(divide="ignore", invalid="ignore"):
        cop = np.where(fy > mapping.loaded_threshold_n, col[mapping.moment_z] / fy, np.nan)
    return Recording(
        source=source, time_s=col[mapping.time],
        trunk_rad=trunk, hip_rad=thigh - trunk - np.pi, knee_rad=thigh - shank,
        grf_x_n=col[mapping.force_x], grf_y_n=fy,
        hip_x_m=hx, hip_y_m=hy, cop_x_m=cop,
        line_numbers=np.arange(2, data.shape[0] + 2),
        header=[f"imported from {path.name} (marker table)"],
    )
