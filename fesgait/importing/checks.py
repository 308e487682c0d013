"""Plausibility checks on an imported recording, with the same limits the trajectory reader applies.

An import that fails them writes nothing: a wrong axis, a wrong knee sign or a unit slip shows here, naming the
signal, instead of as a strange simulation later.
"""

from __future__ import annotations

import numpy as np

from fesgait.io.recording import Recording
from fesgait.io.trajectory_csv import PLAUSIBLE_DEG, PLAUSIBLE_OTHER


def knee_flexes_positive(knee_rad: np.ndarray) -> bool:
    """Walking knees flex 0-70 deg and barely hyperextend: the median must be positive."""
    finite = knee_rad[np.isfinite(knee_rad)]
    return bool(finite.size) and float(np.median(finite)) > 0


def plausibility_problems(rec: Recording) -> list[str]:
    """One line per signal outside the plausible walking range (``fesgait/io/trajectory_csv.py``)."""
    problems = []
    for kind, (lo, hi) in PLAUSIBLE_DEG.items():
        deg = np.rad2deg(getattr(rec, f"{kind}_rad"))
        finite = deg[np.isfinite(deg)]
        if finite.size == 0:
            problems.append(f"{kind} angle: no value could be computed")
        elif finite.min() < lo or finite.max() > hi:
            problems.append(f"{kind} angle: {finite.min():.1f} to {finite.max():.1f} deg, outside the plausible "
                            f"{lo:g}..{hi:g} deg (wrong axes or markers?)")
    for name, (lo, hi) in PLAUSIBLE_OTHER.items():
        value = getattr(rec, name, None)
        if value is None:
            continue
        finite = value[np.isfinite(value)]
        if finite.size and (finite.min() < lo or finite.max() > hi):
            problems.append(f"{name}: {finite.min():g} to {finite.max():g}, outside the plausible {lo:g}..{hi:g}")
    if not knee_flexes_positive(rec.knee_rad):
        problems.append("knee angle: mostly negative, so the knee flexes the wrong way (walking direction or knee "
                        "sign reversed)")
    return problems
