"""One explicit-Euler step of the leg (A1) with activations as inputs, optionally through activation dynamics.

The state is a ``(n_state, n_batch)`` array: rows ``phi_S, phi_S', phi_T, phi_T'`` [rad, rad/s], followed, when
activation dynamics are modelled, by the four muscle activations ``a`` [0-1].  The input ``u`` ``(4, n_batch)`` is
the activation itself (no dynamics) or the stimulation (excitation) that drives it::

    a_{n+1} = a_n + h (u_n - a_n) / tau,   tau = tau_act where u_n > a_n, else tau_deact

(the "low-pass filtered pulse" of the paper's Methods, first order; exact for a held input only in the limit
h << tau, which is why h must be well below the time constants).  The muscles then produce
``tau_K = F_1 a_1 - F_2 a_2`` and ``tau_H = F_3 a_3 - F_4 a_4`` (eqs. 3-9) at the current state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fesgait.control.clipping import clip_to_range_of_motion
from fesgait.model.dynamics import DynamicsTerms, ExternalInputs, dynamics_terms
from fesgait.model.params import BoolArray, FloatArray, LegParams
from fesgait.model.segments import SegmentCoefficients


@dataclass(frozen=True)
class ActivationTimeConstants:
    """First-order activation dynamics: rise and decay time constants [s], scalars or ``(n_batch,)``."""

    activation_s: FloatArray | float
    deactivation_s: FloatArray | float


@dataclass(frozen=True)
class StepOutput:
    """What one step produced, besides the next state.

    Attributes
    ----------
    terms
        Model terms at the step's start state.
    tau_k, tau_h
        Net active joint torques [N m].
    acc2, acc4
        Shank and thigh angular accelerations [rad/s^2].
    knee_hit, hip_hit
        Where the next state was clipped at a range-of-motion bound.
    """

    terms: DynamicsTerms
    tau_k: FloatArray
    tau_h: FloatArray
    acc2: FloatArray
    acc4: FloatArray
    knee_hit: BoolArray
    hip_hit: BoolArray


def activation_update(a: FloatArray, u: FloatArray, step_s: float,
                      dynamics: ActivationTimeConstants) -> tuple[FloatArray, FloatArray]:
    """Next activation and its derivative with respect to the input, ``d a_{n+1} / d u_n = h / tau``."""
    rate = np.where(u > a, 1.0 / np.asarray(dynamics.activation_s), 1.0 / np.asarray(dynamics.deactivation_s))
    return a + step_s * rate * (u - a), step_s * rate


def step(params: LegParams, coef: SegmentCoefficients, x: FloatArray, u: FloatArray, ext: ExternalInputs,
         trunk_next_rad: FloatArray, trunk_vel_next_rad_s: FloatArray, step_s: float,
         dynamics: ActivationTimeConstants | None, clip: bool = True) -> tuple[FloatArray, StepOutput]:
    """Advance the state by one sample.

    Parameters
    ----------
    x
        State ``(n_state, n_batch)`` at sample n.
    u
        Inputs ``(4, n_batch)`` in [0, 1]: activations, or excitations with ``dynamics``.
    ext
        Prescribed inputs at sample n.
    trunk_next_rad, trunk_vel_next_rad_s
        Trunk angle and rate at sample n+1 (for clipping the hip).
    dynamics
        Activation dynamics, or None when the input is the activation.
    clip
        Clip the next state to the ranges of motion (the model as simulated); off for linearisation.
    """
    x1, x2, x3, x4 = x[0], x[1], x[2], x[3]
    terms = dynamics_terms(params, coef, x1, x2, x3, x4, ext)
    a = u if dynamics is None else x[4:8]
    f1, f2, f3, f4 = terms.capacity
    tau_k = f1 * a[0] - f2 * a[1]
    tau_h = f3 * a[2] - f4 * a[3]
    acc2 = terms.p2 + terms.w11 * tau_k + terms.w12 * tau_h
    acc4 = terms.p4 + terms.w21 * tau_k + terms.w22 * tau_h
    n1, n2, n3, n4 = x1 + step_s * x2, x2 + step_s * acc2, x3 + step_s * x4, x4 + step_s * acc4
    if clip:
        n1, n2, n3, n4, k_hit, h_hit = clip_to_range_of_motion(
            n1, n2, n3, n4, trunk_next_rad, trunk_vel_next_rad_s,
            params.knee_min_rad, params.knee_max_rad, params.hip_min_rad, params.hip_max_rad)
    else:
        k_hit = h_hit = np.zeros(np.shape(n1), bool)
    rows = [n1, n2, n3, n4]
    if dynamics is not None:
        a_next, _ = activation_update(a, u, step_s, dynamics)
        rows += list(a_next)
    return np.stack(rows), StepOutput(terms, tau_k, tau_h, acc2, acc4, k_hit, h_hit)

