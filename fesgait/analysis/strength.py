"""How strong each muscle of a subject is, and whether a strength kept from a template fits the measured ones.

A muscle's *strength* here is the peak of its torque-angle polynomial (eqs. 4-7, ``c_i0 + c_i1 phi + c_i2 phi^2``,
clipped at 0) over its joint's range of motion, at zero velocity and full activation [N m].  For a muscle whose law
reads its length (:mod:`fesgait.model.biarticular`: a muscle of two joints, or one with moment arms that vary), it
is the peak of its capacity, its torque on the joint it drives, over both joints' ranges of motion.  After a dynamometer
test some muscles are measured and others keep the template's values; a kept muscle far stronger than a measured
one of the same leg (an untested hip flexor kept at 325 N m beside a measured 58 N m quadriceps) means the
template describes another body, and a pattern that leans on the kept muscle is not to be trusted.  The model has
one leg, so every muscle is of the same leg.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fesgait.model.biarticular import capacity_nm
from fesgait.model.muscleset import PAPER_LEG, MuscleSet
from fesgait.model.params import FloatArray

#: A kept muscle more than this many times as strong as a measured one is flagged [-].
KEPT_OVER_MEASURED = 2.0
#: Angles tried over a joint's range of motion to find the polynomial's peak.
N_ANGLES = 181
#: Angles tried over each joint's range for a muscle whose law reads its length (a grid of both joints).
N_ANGLES_GRID = 61


@dataclass(frozen=True)
class Strength:
    """One muscle's peak torque [N m] and the joint angle where it is reached [rad]."""

    muscle: str
    peak_n_m: float
    at_rad: float


@dataclass(frozen=True)
class StrengthFlag:
    """A kept muscle more than :data:`KEPT_OVER_MEASURED` times as strong as a measured one."""

    kept: Strength
    measured: Strength

    @property
    def ratio(self) -> float:
        """Kept over measured peak torque [-]."""
        return self.kept.peak_n_m / self.measured.peak_n_m

    def line(self) -> str:
        """The flag in words, naming both muscles."""
        k, m = self.kept, self.measured
        return (f"the {k.muscle.replace('_', ' ')} is kept from the template at {k.peak_n_m:.0f} N m, "
                f"{self.ratio:.1f} times the measured {m.muscle.replace('_', ' ')} ({m.peak_n_m:.0f} N m): "
                f"the template's {k.muscle.replace('_', ' ')} may be far stronger than this patient's; test it "
                "or scale it (subject new --strength)")


def peak_strengths(c: FloatArray, knee_range_rad: tuple[float, float], hip_range_rad: tuple[float, float],
                   muscles: MuscleSet = PAPER_LEG) -> list[Strength]:
    """Each muscle's strength (module docstring) from the ``(n, 5)`` coefficients ``c_i0..c_i4`` of the set
    ``muscles`` (rows in its order); ``at_rad`` is the angle of the joint it drives where the peak is reached."""
    ranges = {"knee": knee_range_rad, "hip": hip_range_rad}
    out = []
    for i, muscle in enumerate(muscles.muscles):
        if muscle.reads_length:
            knee, hip = np.meshgrid(np.linspace(*knee_range_rad, N_ANGLES_GRID),
                                    np.linspace(*hip_range_rad, N_ANGLES_GRID), indexing="ij")
            zero = np.zeros_like(knee)
            torque = capacity_nm(np.asarray(c, float), i, muscle, knee, zero, hip, zero).ravel()
            phi = (knee if muscle.drives == "knee" else hip).ravel()
        else:
            phi = np.linspace(*ranges[muscle.drives], N_ANGLES)
            torque = np.maximum(c[i, 0] + c[i, 1] * phi + c[i, 2] * phi**2, 0.0)
        k = int(np.argmax(torque))
        out.append(Strength(muscle.name, float(torque[k]), float(phi[k])))
    return out


def strength_flags(strengths: list[Strength], measured: list[bool],
                   ratio: float = KEPT_OVER_MEASURED) -> list[StrengthFlag]:
    """Every pair of a kept muscle and a measured one where the kept one is more than ``ratio`` times as strong
    (a measured muscle of 0 N m is compared with nothing)."""
    flags = []
    for k, kept in enumerate(strengths):
        if measured[k]:
            continue
        for m, meas in enumerate(strengths):
            if measured[m] and meas.peak_n_m > 0 and kept.peak_n_m > ratio * meas.peak_n_m:
                flags.append(StrengthFlag(kept, meas))
    return flags
