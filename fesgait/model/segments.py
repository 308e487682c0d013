"""Inertial coefficients A_1..A_5, B_1..B_5 of the equations of motion (1)-(2)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fesgait.model.params import FloatArray, LegParams

#: Gravitational acceleration [m/s^2].
GRAVITY_M_S2 = 9.81


@dataclass(frozen=True)
class SegmentCoefficients:
    """Coefficients of eqs. (1)-(2), each broadcastable over the batch axis.

    Attributes
    ----------
    a1, b1
        Shank and thigh inertia terms [kg m^2]: A_1 = J_CS + m_S d_S^2, B_1 = J_CT + m_S L_T^2 + m_T d_T^2.
    a2
        Coupling A_2 = B_2 = m_S d_S L_T [kg m^2] (A_3 = -A_2, B_3 = B_2).
    a4, b4
        First moments A_4 = m_S d_S, B_4 = m_S L_T + m_T d_T [kg m] (A_5 = -A_4, B_5 = -B_4).
    """

    a1: FloatArray
    a2: FloatArray
    a4: FloatArray
    b1: FloatArray
    b4: FloatArray


def segment_coefficients(p: LegParams) -> SegmentCoefficients:
    """Coefficients of eqs. (1)-(2) from the segment parameters (Table I)."""
    ms, ds, js = (np.asarray(v, float) for v in (p.shank_mass_kg, p.shank_com_m, p.shank_inertia_kg_m2))
    mt, lt, dt, jt = (np.asarray(v, float) for v in (
        p.thigh_mass_kg, p.thigh_length_m, p.thigh_com_m, p.thigh_inertia_kg_m2))
    return SegmentCoefficients(
        a1=js + ms * ds**2,
        a2=ms * ds * lt,
        a4=ms * ds,
        b1=jt + ms * lt**2 + mt * dt**2,
        b4=ms * lt + mt * dt,
    )
