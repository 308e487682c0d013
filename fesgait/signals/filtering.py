"""Zero-lag low-pass filtering of signals that may contain unfillable gaps."""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, sosfiltfilt

from fesgait.model.params import FloatArray

#: Order of the Butterworth filter run forward and backward (the zero-lag response is of twice this order).
FILTER_ORDER = 2


def finite_runs(valid: np.ndarray) -> list[tuple[int, int]]:
    """Half-open index ranges ``[start, stop)`` of consecutive True values."""
    v = np.concatenate([[False], np.asarray(valid, bool), [False]])
    edges = np.flatnonzero(np.diff(v.astype(np.int8)))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def lowpass_zero_lag(x: FloatArray, sample_rate_hz: float, cutoff_freq_hz: float) -> FloatArray:
    """Second-order Butterworth low-pass run forward and backward (no phase lag).

    The forward-backward pass squares the magnitude response: -6 dB at ``cutoff_freq_hz``, 4th-order roll-off.
    Each run of finite samples is filtered on its own; NaN samples stay NaN; runs too short to filter (fewer than
    4 samples) are left as they are.

    Parameters
    ----------
    x
        Signal, any unit.
    sample_rate_hz
        Sampling rate [Hz].
    cutoff_freq_hz
        Cut-off frequency [Hz]; must be below the Nyquist frequency.
    """
    nyquist = 0.5 * sample_rate_hz
    if not 0 < cutoff_freq_hz < nyquist:
        raise ValueError(f"cut-off {cutoff_freq_hz} Hz must lie between 0 and the Nyquist frequency {nyquist} Hz")
    sos = butter(FILTER_ORDER, cutoff_freq_hz / nyquist, output="sos")
    out = np.array(x, dtype=float, copy=True)
    for a, b in finite_runs(np.isfinite(out)):
        if b - a < 4:
            continue
        padlen = min(3 * (2 * sos.shape[0] + 1), b - a - 1)
        out[a:b] = sosfiltfilt(sos, out[a:b], padlen=padlen)
    return out
