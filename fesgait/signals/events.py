"""Gait events from the vertical ground reaction force, with hysteresis."""

from __future__ import annotations

import numpy as np

from fesgait.model.params import FloatArray

SWING, STANCE, UNKNOWN = 0, 1, -1


def contact_state(grf_y_n: FloatArray, on_threshold_n: float, off_threshold_n: float,
                  min_phase_samples: int = 1) -> np.ndarray:
    """Stance (1) / swing (0) / unknown (-1) per sample, from the vertical force with hysteresis.

    The foot enters stance when the force rises above ``on_threshold_n`` and leaves it when the force falls below
    ``off_threshold_n``; between the thresholds the state holds, as it does across missing samples.  Stances or
    swings shorter than ``min_phase_samples`` (noise spikes, brief unloading) are merged into the phase around
    them.  Samples before the first threshold crossing are unknown.
    """
    if not off_threshold_n < on_threshold_n:
        raise ValueError("off_threshold_n must be below on_threshold_n")
    f = np.asarray(grf_y_n, float)
    up = f > on_threshold_n
    down = f < off_threshold_n
    # Hysteresis: the state is set by the most recent sample that crossed either threshold.
    decided = np.where(up, STANCE, np.where(down, SWING, UNKNOWN))
    idx = np.where(decided != UNKNOWN, np.arange(f.size), -1)
    last = np.maximum.accumulate(idx)
    state = np.where(last >= 0, decided[np.maximum(last, 0)], UNKNOWN)
    if min_phase_samples > 1:
        state = _merge_short_runs(state, min_phase_samples)
    return state


def _merge_short_runs(state: np.ndarray, min_samples: int) -> np.ndarray:
    state = state.copy()
    change = np.flatnonzero(np.diff(state)) + 1
    starts = np.concatenate([[0], change])
    stops = np.concatenate([change, [state.size]])
    for a, b in zip(starts, stops, strict=True):
        if a > 0 and b < state.size and b - a < min_samples and state[a] != UNKNOWN:
            state[a:b] = state[a - 1]
    return state


def contact_events(grf_y_n: FloatArray, on_threshold_n: float, off_threshold_n: float,
                   min_phase_samples: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Heel strikes and toe-offs as sample indices, from :func:`contact_state`.

    A heel strike is a swing-to-stance change, a toe-off a stance-to-swing change; a contact already under way at
    the start of the record is not a heel strike.

    Parameters
    ----------
    grf_y_n
        Vertical ground reaction force [N].
    on_threshold_n, off_threshold_n
        Loading and unloading thresholds [N], ``off_threshold_n < on_threshold_n``.
    min_phase_samples
        Shortest accepted stance or swing, in samples.
    """
    state = contact_state(grf_y_n, on_threshold_n, off_threshold_n, min_phase_samples)
    prev, cur = state[:-1], state[1:]
    heel = np.flatnonzero((prev == SWING) & (cur == STANCE)) + 1
    toe = np.flatnonzero((prev == STANCE) & (cur == SWING)) + 1
    return heel.astype(np.int64), toe.astype(np.int64)
