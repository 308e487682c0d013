"""Sagittal projection and the segment and joint angles of the fesgait conventions (``docs/conventions.md``).

Points are projected onto the plane spanned by the walking direction (X) and the vertical (Y), seen from the
subject's right: X forward to the viewer's right, Y up, angles counter-clockwise from +X.  Both legs are projected
onto the same plane, so a left leg is seen from the right as well (the mirror image of a view from its own
side); its flexion comes out positive with the same formulas, and its CSV reads like a right leg's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fesgait.model.params import FloatArray


@dataclass(frozen=True)
class SagittalFrame:
    """Walking direction and vertical in the lab's frame, and the floor's height.

    Attributes
    ----------
    forward, up
        Unit vectors in lab coordinates (orthogonal).
    floor_m
        Height of the floor along ``up`` [m]; projected heights are measured from it.
    """

    forward: FloatArray
    up: FloatArray
    floor_m: float = 0.0

    def project(self, points: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Forward and height coordinates [m] of lab points (n, 3) [m]."""
        return points @ self.forward, points @ self.up - self.floor_m

    def project_vector(self, vectors: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Forward and vertical components of lab vectors (n, 3), e.g. forces [N]."""
        return vectors @ self.forward, vectors @ self.up


def segment_angle(proximal_x: FloatArray, proximal_y: FloatArray, distal_x: FloatArray,
                  distal_y: FloatArray) -> FloatArray:
    """Angle of the line from a proximal to a distal point against +X, in [0, 2 pi) [rad]."""
    return np.mod(np.arctan2(distal_y - proximal_y, distal_x - proximal_x), 2 * np.pi)


def wrap_pi(angle_rad: FloatArray) -> FloatArray:
    """Angle wrapped to (-pi, pi] [rad]."""
    return np.pi - np.mod(np.pi - angle_rad, 2 * np.pi)


def joint_angles(trunk_rad: FloatArray, thigh_rad: FloatArray, shank_rad: FloatArray
                 ) -> tuple[FloatArray, FloatArray]:
    """Hip ``phi_T - phi_TR - pi`` and knee ``phi_T - phi_S`` flexion [rad], wrapped to (-pi, pi]."""
    return wrap_pi(thigh_rad - trunk_rad - np.pi), wrap_pi(thigh_rad - shank_rad)
