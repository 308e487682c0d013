"""Passive ('resistive') joint torques, eqs. (10)-(11)."""

from __future__ import annotations

import numpy as np

from fesgait.model.params import FloatArray


def resistive_torque(d: FloatArray, neutral_rad: FloatArray, angle_rad: FloatArray,
                     velocity_rad_s: FloatArray) -> FloatArray:
    """Resistive torque M^r of one joint [N m], positive when it resists flexion (eqs. 10-11).

    ``M^r = d_1 (phi - phi_0) + d_2 phi' + d_3 exp(d_4 phi) - d_5 exp(d_6 phi)``; it enters the joint torque with a
    minus sign (eq. 3).  The exponentials grow without bound outside the range of motion, which is why the
    controller clips the state (see :mod:`fesgait.control.clipping`).

    Parameters
    ----------
    d
        ``(..., 6)`` coefficients d_i1..d_i6.
    neutral_rad
        Neutral angle phi_0 [rad].
    angle_rad, velocity_rad_s
        Joint angle [rad] and angular velocity [rad/s].
    """
    with np.errstate(over="ignore"):
        return (d[..., 0] * (angle_rad - neutral_rad) + d[..., 1] * velocity_rad_s
                + d[..., 2] * np.exp(d[..., 3] * angle_rad) - d[..., 4] * np.exp(d[..., 5] * angle_rad))
