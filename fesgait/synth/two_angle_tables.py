"""Manufactured isometric and isokinetic tables whose rows carry both joint angles, drawn from a known six-muscle
subject: what ``subject fit`` of a set with muscles of two joints must give back (``tests/test_six_muscle_fit.py``,
``benchmarks/six_muscle_fit.py``).

The known subject is a template's coefficients with each muscle's ``c_i0..c_i2`` scaled by :data:`SCALE` and
``c_i3`` by :data:`VELOCITY_SCALE` (:func:`known_coefficients`).  A row's torque is the stimulated muscle's
capacity at both joint angles (eqs. 4-9 with :mod:`fesgait.model.biarticular`) times the activation, plus a relaxed
torque in its joint's flexion direction (:func:`relaxed_torque_n_m`, which the fit eliminates), plus Gaussian noise.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fesgait.model.muscles import muscle_capacities
from fesgait.model.muscleset import SIX_MUSCLE_LEG, MuscleSet
from fesgait.model.params import FloatArray

#: Per muscle of the six-muscle leg, the factor on the template's ``c_i0..c_i2`` [-] (a weaker knee flexor and
#: hamstrings, a stronger rectus femoris...).
SCALE = np.array([0.8, 1.1, 0.9, 1.2, 0.7, 1.3])
#: Per muscle, the factor on the template's ``c_i3`` [-] (the hamstrings' and the rectus femoris's).
VELOCITY_SCALE = np.array([1.0, 1.0, 1.0, 1.0, 1.5, 0.6])
#: Postures of the isometric table: (knee [deg], hip [deg], velocity 0 [deg/s]).
ISOMETRIC = [(k, h, 0.0) for k in (10.0, 30.0, 50.0, 70.0) for h in (-10.0, 10.0, 30.0)]
#: Postures of the isokinetic table: (knee [deg], hip [deg], velocity [deg/s]).
ISOKINETIC = [(k, h, v) for k in (20.0, 50.0) for h in (0.0, 20.0) for v in (-120.0, -60.0, 60.0, 120.0)]


def known_coefficients(template_c: FloatArray) -> FloatArray:
    """``(6, 5)`` the known subject's coefficients: a copy of ``template_c`` scaled by :data:`SCALE` and
    :data:`VELOCITY_SCALE`."""
    c = np.array(template_c, dtype=np.float64)
    c[:, :3] *= SCALE[:, None]
    c[:, 3] *= VELOCITY_SCALE
    return c


def relaxed_torque_n_m(drives: str, knee_deg: float, hip_deg: float, vel_deg_s: float) -> float:
    """An arbitrary relaxed torque per posture, in the flexion direction of the joint ``drives`` [N m]."""
    if drives == "knee":
        return 2.0 + 0.05 * knee_deg - 0.03 * hip_deg + 0.01 * vel_deg_s
    return -1.0 + 0.04 * hip_deg + 0.01 * knee_deg - 0.005 * vel_deg_s


def two_angle_table(c: FloatArray, postures: Sequence[tuple[float, float, float]], levels: Sequence[float],
                    noise_n_m: float, rng: np.random.Generator, muscles: MuscleSet = SIX_MUSCLE_LEG) -> str:
    """The CSV text of a table with rows of every muscle at each posture ``(knee_deg, hip_deg, velocity_deg_s)``
    and activation of ``levels`` [0-1], torques of the coefficients ``c`` with noise of SD ``noise_n_m`` [N m]
    drawn from ``rng`` row by row; postures where a muscle cannot pull (its capacity clipped at 0) are left out.
    The velocity column is there when a posture moves (an isokinetic table)."""
    moving = any(v != 0.0 for _, _, v in postures)
    lines = ["muscle,knee_angle_deg,hip_angle_deg," + ("velocity_deg_s," if moving else "") + "activation,torque_n_m"]
    for m, muscle in enumerate(muscles.muscles):
        for knee, hip, vel in postures:
            w = np.deg2rad(vel)
            knee_w, hip_w = (w, 0.0) if muscle.drives == "knee" else (0.0, w)
            cap = float(muscle_capacities(c, np.array(np.deg2rad(knee)), np.array(knee_w), np.array(np.deg2rad(hip)),
                                          np.array(hip_w), muscles)[m])
            if cap <= 0.0:
                continue
            relaxed = relaxed_torque_n_m(muscle.drives, knee, hip, vel)
            for a in levels:
                tau = a * cap + muscle.sign * relaxed + rng.normal(0.0, noise_n_m)
                lines.append(f"{muscle.name},{knee:g},{hip:g}," + (f"{vel:g}," if moving else "") + f"{a:g},{tau:.4f}")
    return "\n".join(lines) + "\n"
