"""Force platforms: zero offsets, sign, contacts, centre of pressure and whether a foot lies on a plate.

A plate's force and moment arrive in the lab frame (the C3D reader applies the plate's orientation), the moment
about the centre of the plate's surface.  With ``u`` the unit vertical, the centre of pressure relative to that
centre is ``u x M / (F . u)`` (the moment of the force about the surface centre is ``p x F``, plus a free moment
along ``u`` that the cross product removes).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from fesgait.model.params import FloatArray
from fesgait.signals.events import contact_events

#: Readings within this of zero are candidates for the plate's unloaded level when finding its offset [N].
OFFSET_SEARCH_N = 50.0
#: The unloaded part must last at least this long for the offset to be estimated [s].
MIN_UNLOADED_S = 0.2
#: Samples this close to a contact are not used for the offset (the force is still rising or falling) [s].
CONTACT_GUARD_S = 0.05


@dataclass(frozen=True)
class ForcePlate:
    """One force platform in the lab frame, SI units.

    Attributes
    ----------
    number
        Plate number in the file (1-based).
    corners_m
        The four corners of the surface (4, 3) [m], in order around the outline.
    time_s
        Sample times (n,) [s].
    force_n
        Force (n, 3) [N]; after :func:`remove_zero_offset`, the force of the ground on the foot.
    moment_nm
        Moment about the surface centre (n, 3) [N m].
    """

    number: int
    corners_m: FloatArray
    time_s: FloatArray
    force_n: FloatArray
    moment_nm: FloatArray

    @property
    def centre_m(self) -> FloatArray:
        return np.mean(self.corners_m, axis=0)


def remove_zero_offset(plate: ForcePlate, up: FloatArray, threshold_n: float) -> tuple[ForcePlate, str]:
    """Subtract the unloaded reading (median over the samples away from any contact) and fix the sign.

    The sign is taken from the data: the vertical force of the ground on the foot is positive, so a plate whose
    contacts read negative reports the force on the plate and is reversed (force and moment).

    Returns
    -------
    plate, note
    """
    v = plate.force_n @ up
    rate = 1.0 / float(np.median(np.diff(plate.time_s)))
    quiet = np.abs(v) < OFFSET_SEARCH_N
    if quiet.sum() < MIN_UNLOADED_S * rate:
        return plate, f"force plate {plate.number}: no unloaded period to estimate its zero offset; used as read"
    level = float(np.median(v[quiet]))
    loaded = np.abs(v - level) > threshold_n
    guard = max(1, round(CONTACT_GUARD_S * rate))
    near = np.convolve(loaded.astype(float), np.ones(2 * guard + 1), mode="same") > 0
    unloaded = ~near
    if unloaded.sum() < MIN_UNLOADED_S * rate:
        return plate, f"force plate {plate.number}: no unloaded period to estimate its zero offset; used as read"
    f0 = np.median(plate.force_n[unloaded], axis=0)
    m0 = np.median(plate.moment_nm[unloaded], axis=0)
    force, moment = plate.force_n - f0, plate.moment_nm - m0
    vc = force @ up
    note = (f"force plate {plate.number}: zero offset removed (vertical {float(f0 @ up):+.1f} N; median of "
            f"{unloaded.sum() / rate:.1f} s without contact)")
    if vc.size and vc[int(np.argmax(np.abs(vc)))] < 0:
        force, moment = -force, -moment
        note += "; it reports the force on the plate, reversed to the force of the ground on the foot"
    return replace(plate, force_n=force, moment_nm=moment), note


def contacts(time_s: FloatArray, vertical_n: FloatArray, threshold_n: float) -> list[tuple[float, float]]:
    """Loaded intervals ``(on_s, off_s)`` of a plate (hysteresis: on above the threshold, off below half)."""
    rate = 1.0 / float(np.median(np.diff(time_s)))
    on, off = contact_events(vertical_n, threshold_n, threshold_n / 2, max(1, round(0.05 * rate)))
    out = []
    for a in on:
        later = off[off > a]
        if later.size:
            out.append((float(time_s[a]), float(time_s[later[0]])))
    return out


def centre_of_pressure(force_n: FloatArray, moment_nm: FloatArray, centre_m: FloatArray, up: FloatArray,
                       threshold_n: float) -> FloatArray:
    """Centre of pressure (n, 3) [m] in the lab frame; NaN where the vertical force is below the threshold."""
    fv = force_n @ up
    with np.errstate(divide="ignore", invalid="ignore"):
        p = centre_m + np.cross(up, moment_nm) / fv[:, None]
    p[~(fv > threshold_n)] = np.nan
    return p


def distance_outside(plate: ForcePlate, points_m: FloatArray, up: FloatArray) -> FloatArray:
    """How far each point (k, 3) lies outside the plate's outline, seen from above [m] (negative: inside)."""
    e1 = plate.corners_m[1] - plate.corners_m[0]
    e1 = e1 - (e1 @ up) * up
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(up, e1)

    def flat(p: FloatArray) -> FloatArray:
        return np.stack([p @ e1, p @ e2], axis=-1)

    poly, pts = flat(plate.corners_m), flat(np.atleast_2d(points_m))
    edges = np.roll(poly, -1, axis=0) - poly
    area2 = float(np.sum(poly[:, 0] * np.roll(poly, -1, axis=0)[:, 1] - np.roll(poly, -1, axis=0)[:, 0]
                         * poly[:, 1]))
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1) * np.sign(area2)  # outward for either orientation
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    d = np.einsum("kj,ej->ke", pts, normals) - np.einsum("ej,ej->e", poly, normals)
    return np.max(d, axis=1)
