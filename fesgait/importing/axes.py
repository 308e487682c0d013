"""The lab's vertical and walking direction, found from the data (or given by the mapping).

* Vertical: the lab axis closest to the mean direction from the ankles up to the thorax.  Labs align one axis
  with gravity, so the vertical is snapped to that axis (the thorax leans, the lab does not).
* Walking direction: the horizontal direction of the pelvis's travel from its first to its last recorded
  position when it moved at least :data:`MIN_TRAVEL_M` (overground walking); else the direction the feet point
  (heel marker to toe marker, mean over the record; treadmill walking).  It is kept as found, not snapped: a
  subject who walks a little across the lab is seen from their own right.
"""

from __future__ import annotations

import numpy as np

from fesgait.errors import InputError
from fesgait.model.params import FloatArray

AXES = {"+X": (1.0, 0.0, 0.0), "-X": (-1.0, 0.0, 0.0), "+Y": (0.0, 1.0, 0.0), "-Y": (0.0, -1.0, 0.0),
        "+Z": (0.0, 0.0, 1.0), "-Z": (0.0, 0.0, -1.0)}
#: Pelvis travel below which the walking direction comes from the feet instead [m].
MIN_TRAVEL_M = 0.5
#: Largest angle between the data's up direction and the nearest lab axis accepted as vertical [deg].
MAX_VERTICAL_TILT_DEG = 30.0


def axis_vector(name: str) -> FloatArray:
    """Unit vector of a signed lab axis such as ``"+Z"``."""
    return np.array(AXES[name])


def nearest_axis(v: FloatArray) -> tuple[str, float]:
    """Signed lab axis nearest to ``v`` and the angle between them [deg]."""
    u = np.asarray(v, float) / np.linalg.norm(v)
    name = max(AXES, key=lambda k: float(np.dot(AXES[k], u)))
    return name, float(np.degrees(np.arccos(np.clip(np.dot(AXES[name], u), -1.0, 1.0))))


def describe(v: FloatArray) -> str:
    """``+X`` for a lab axis, else ``+X (3.1 deg off the axis)``."""
    name, off = nearest_axis(v)
    return name if off < 0.05 else f"{name} ({off:.1f} deg off the axis)"


def horizontal(v: FloatArray, up: FloatArray) -> FloatArray:
    """Component of vectors ``v`` (shape (..., 3)) perpendicular to ``up``."""
    return v - np.multiply.outer(np.asarray(v) @ up, up)


def find_vertical(up_vectors: FloatArray, source: str) -> tuple[FloatArray, str]:
    """Lab axis pointing up, from vectors (n, 3) that point roughly up (for example thorax minus ankle).

    Returns
    -------
    up, how
        Unit vector of the lab axis, and how it was found (for the notes).
    """
    finite = np.all(np.isfinite(up_vectors), axis=1)
    if not finite.any():
        raise InputError(source, ["cannot find the vertical: no frame has both the thorax and an ankle"])
    mean = np.mean(up_vectors[finite], axis=0)
    name, off = nearest_axis(mean)
    if off > MAX_VERTICAL_TILT_DEG:
        raise InputError(source, [f"cannot find the vertical: the ankle-to-thorax direction lies {off:.0f} deg "
                                  "from every lab axis; give axes.vertical in the mapping"])
    return axis_vector(name), f"{name}: the axis closest to ankle-to-thorax ({off:.1f} deg off it)"


def find_forward(pelvis: FloatArray, heel: FloatArray, toe: FloatArray, up: FloatArray,
                 source: str) -> tuple[FloatArray, str]:
    """Horizontal unit vector of the walking direction (see the module docstring).

    Parameters
    ----------
    pelvis, heel, toe
        Positions (n, 3) [m]; NaN where missing.  ``heel`` and ``toe`` may stack both feet.
    up
        Unit vertical.
    """
    ok = np.flatnonzero(np.all(np.isfinite(pelvis), axis=1))
    if ok.size >= 2:
        travel = horizontal(pelvis[ok[-1]] - pelvis[ok[0]], up)
        dist = float(np.linalg.norm(travel))
        if dist >= MIN_TRAVEL_M:
            return travel / dist, f"{describe(travel)}: the pelvis travelled {dist:.2f} m that way"
    else:
        dist = 0.0
    foot = horizontal(toe - heel, up)
    foot = foot[np.all(np.isfinite(foot), axis=1)]
    if foot.size:
        mean = np.mean(foot, axis=0)
        if np.linalg.norm(mean) > 0.05:
            fwd = mean / np.linalg.norm(mean)
            return fwd, (f"{describe(fwd)}: the way the feet point (heel to toe marker); the pelvis travelled "
                         f"only {dist:.2f} m")
    raise InputError(source, ["cannot find the walking direction (the pelvis hardly moves and the feet have no "
                              "heel and toe markers); give axes.forward in the mapping"])
