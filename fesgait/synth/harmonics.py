"""The stride representations of :mod:`fesgait.synth`, evaluated with numpy (no I/O, no fitting).

Every signal is a function of the gait phase ``s`` in [0, 1), from one heel strike (``s = 0``) to the next.

* Kinematics (trunk, hip and knee angles [rad], hip position [m]): a Fourier series
  ``a0 + sum_j a_j cos(2 pi j s) + b_j sin(2 pi j s)``, ``j = 1..H``.  Coefficient vectors are ordered
  ``[a0, a_1..a_H, b_1..b_H]``.
* Ground reaction force [N]: exactly 0 in swing (``s > stance_fraction``); in stance a sine series
  ``sum_j c_j sin(j pi u)``, ``j = 1..K``, in the normalised stance phase ``u = s / stance_fraction`` in [0, 1],
  so the force is 0 at heel strike and at toe-off (the force is continuous, its slope is not: loading starts
  with a finite rate, as in the measured trial).
* Centre of pressure along the floor [m]: NaN in swing; in stance a Legendre series ``sum_j d_j P_j(2u - 1)``,
  ``j = 0..D`` (Legendre rather than powers of ``u`` so that the least-squares fit is well conditioned).

Each evaluator takes one coefficient vector (shape ``(n_coef,)``) or one per sample (shape ``(n, n_coef)``),
which is how :mod:`fesgait.synth.generate` blends the coefficients of neighbouring strides.
"""

from __future__ import annotations

import numpy as np
from numpy.polynomial import legendre

from fesgait.model.params import FloatArray


def fourier_design(s: FloatArray, n_harmonics: int) -> FloatArray:
    """Fourier basis at gait phases ``s`` [-], columns ``[1, cos 2 pi j s (j=1..H), sin 2 pi j s (j=1..H)]``."""
    s = np.asarray(s, dtype=float)
    j = np.arange(1, n_harmonics + 1)
    arg = 2.0 * np.pi * s[..., None] * j
    return np.concatenate([np.ones_like(s)[..., None], np.cos(arg), np.sin(arg)], axis=-1)


def fourier_eval(coefficients: FloatArray, s: FloatArray) -> FloatArray:
    """Evaluate a Fourier series (``[a0, a_1..a_H, b_1..b_H]``, signal units) at gait phases ``s`` [-]."""
    c = np.asarray(coefficients, dtype=float)
    n_harmonics = (c.shape[-1] - 1) // 2
    if c.shape[-1] != 2 * n_harmonics + 1:
        raise ValueError(f"a Fourier coefficient vector has an odd length 2H+1, got {c.shape[-1]}")
    return np.sum(fourier_design(s, n_harmonics) * c, axis=-1)


def fourier_derivative(coefficients: FloatArray, s: FloatArray) -> FloatArray:
    """Derivative of a Fourier series with respect to the gait phase [signal unit per stride]."""
    c = np.asarray(coefficients, dtype=float)
    n_harmonics = (c.shape[-1] - 1) // 2
    j = 2.0 * np.pi * np.arange(1, n_harmonics + 1)
    a, b = c[..., 1:n_harmonics + 1], c[..., n_harmonics + 1:]
    d = np.concatenate([np.zeros_like(c[..., :1]), b * j, -a * j], axis=-1)
    return fourier_eval(d, s)


def stance_phase(s: FloatArray, stance_fraction: float) -> tuple[FloatArray, np.ndarray]:
    """Normalised stance phase ``u = s / stance_fraction`` [-] and the stance mask (``0 <= s <= stance_fraction``)."""
    s = np.asarray(s, dtype=float)
    if not 0.0 < stance_fraction < 1.0:
        raise ValueError(f"stance_fraction must lie in (0, 1), got {stance_fraction}")
    return s / stance_fraction, (s >= 0.0) & (s <= stance_fraction)


def sine_design(u: FloatArray, n_terms: int) -> FloatArray:
    """Sine basis ``sin(j pi u)``, ``j = 1..K``, at normalised stance phases ``u`` [-]."""
    u = np.asarray(u, dtype=float)
    return np.sin(np.pi * u[..., None] * np.arange(1, n_terms + 1))


def stance_force_eval(coefficients: FloatArray, s: FloatArray, stance_fraction: float) -> FloatArray:
    """Ground reaction force [N] at gait phases ``s`` [-]: the sine series in stance, exactly 0 in swing."""
    c = np.asarray(coefficients, dtype=float)
    u, stance = stance_phase(s, stance_fraction)
    value = np.sum(sine_design(np.clip(u, 0.0, 1.0), c.shape[-1]) * c, axis=-1)
    return np.where(stance, value, 0.0)


def legendre_design(u: FloatArray, degree: int) -> FloatArray:
    """Legendre basis ``P_j(2u - 1)``, ``j = 0..D``, at normalised stance phases ``u`` [-]."""
    return np.asarray(legendre.legvander(2.0 * np.asarray(u, dtype=float) - 1.0, degree), dtype=np.float64)


def stance_cop_eval(coefficients: FloatArray, s: FloatArray, stance_fraction: float) -> FloatArray:
    """Centre of pressure [m] at gait phases ``s`` [-]: the Legendre series in stance, NaN in swing."""
    c = np.asarray(coefficients, dtype=float)
    u, stance = stance_phase(s, stance_fraction)
    value = np.sum(legendre_design(np.clip(u, 0.0, 1.0), c.shape[-1] - 1) * c, axis=-1)
    return np.where(stance, value, np.nan)


def smootherstep(u: FloatArray) -> FloatArray:
    """Blending weight ``6u^5 - 15u^4 + 10u^3`` on [0, 1] [-]: 0 to 1 with zero first and second derivatives at
    both ends, so that blended coefficients and their first two derivatives are continuous at stride boundaries.
    """
    u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
    return u * u * u * (u * (6.0 * u - 15.0) + 10.0)
