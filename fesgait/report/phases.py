"""Gait phases for "soft" states: each channel's level in each phase, the table of a rule-based controller.

The paper (Discussion) proposes "soft" states: for each state of a finite-state controller, a continuous level
of stimulation for each muscle instead of on/off.  fesgait defines the states as the seven phases of Perry's gait
cycle, placed on each stride from its own two events, heel strike (0 %) and toe-off:

============================  ===========================================  ======================
phase                         bounds                                       normal gait (toe-off 60 %)
============================  ===========================================  ======================
``loading_response``          heel strike to 1/6 of stance                 0-10 %
``mid_stance``                1/6 to 1/2 of stance                         10-30 %
``terminal_stance``           1/2 to 5/6 of stance                         30-50 %
``pre_swing``                 5/6 of stance to toe-off                     50-60 %
``initial_swing``             toe-off to 1/3 of swing                      60-73 %
``mid_swing``                 1/3 to 2/3 of swing                          73-87 %
``terminal_swing``            2/3 of swing to the next heel strike         87-100 %
============================  ===========================================  ======================

The fractions are Perry's boundaries for normal walking, scaled to the stride's stance (heel strike to toe-off)
and swing (toe-off to the next heel strike), since a one-leg record has no events of the other leg.
"""

from __future__ import annotations

import numpy as np

from fesgait.model.params import FloatArray

#: Phase name, the part of the stride it belongs to, and its bounds as fractions of that part.
PHASES: tuple[tuple[str, str, float, float], ...] = (
    ("loading_response", "stance", 0.0, 1 / 6),
    ("mid_stance", "stance", 1 / 6, 1 / 2),
    ("terminal_stance", "stance", 1 / 2, 5 / 6),
    ("pre_swing", "stance", 5 / 6, 1.0),
    ("initial_swing", "swing", 0.0, 1 / 3),
    ("mid_swing", "swing", 1 / 3, 2 / 3),
    ("terminal_swing", "swing", 2 / 3, 1.0),
)
PHASE_NAMES: tuple[str, ...] = tuple(p[0] for p in PHASES)


def phase_bounds_pct(toe_off_pct: FloatArray) -> FloatArray:
    """Start and end of every phase in every stride.

    Parameters
    ----------
    toe_off_pct
        ``(s,)`` toe-off of each stride [% of the gait cycle].

    Returns
    -------
    ``(s, 7, 2)`` start and end of each phase of :data:`PHASES` [% of the gait cycle].
    """
    toe = np.asarray(toe_off_pct, float)[:, None]
    out = np.empty((toe.shape[0], len(PHASES), 2))
    for k, (_, part, a, b) in enumerate(PHASES):
        if part == "stance":
            out[:, k, 0], out[:, k, 1] = (a * toe)[:, 0], (b * toe)[:, 0]
        else:
            out[:, k, 0], out[:, k, 1] = (toe + a * (100 - toe))[:, 0], (toe + b * (100 - toe))[:, 0]
    return out


def phase_levels(cycles: FloatArray, bounds_pct: FloatArray, threshold: float) -> tuple[FloatArray, FloatArray]:
    """Mean level and active fraction of every channel in every phase of every stride.

    Parameters
    ----------
    cycles
        ``(s, M, c)`` stride-normalised levels on :func:`fesgait.report.cycle.cycle_grid_pct` [0-1].
    bounds_pct
        ``(s, p, 2)`` phase bounds from :func:`phase_bounds_pct` [%].
    threshold
        Level above which a channel counts as active [0-1].

    Returns
    -------
    ``(s, p, c)`` mean level [0-1] and ``(s, p, c)`` fraction of the phase with the level above ``threshold``;
    NaN for a phase that holds no grid point.
    """
    m = cycles.shape[1]
    grid = 100.0 * np.arange(m) / m
    inside = (grid[None, None, :] >= bounds_pct[..., :1]) & (grid[None, None, :] < bounds_pct[..., 1:])  # (s, p, M)
    count = inside.sum(axis=2)[..., None]
    x = np.nan_to_num(cycles, nan=0.0)
    level = np.einsum("spm,smc->spc", inside.astype(float), x)
    active = np.einsum("spm,smc->spc", inside.astype(float), (x > threshold).astype(float))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, level / count, np.nan), np.where(count > 0, active / count, np.nan)
