"""Muscle strengths and the parameter table of a subject whose set has more than the paper's four muscles.

The six-muscle leg (``six-muscle-leg``, docs/muscles.md) adds the hamstrings and the rectus femoris, whose laws
read their length from both joint angles: their strength is the peak of their capacity over both joints' ranges
(:mod:`fesgait.analysis.strength`).  The expected peaks come from scipy's bounded optimiser over the same box,
an independent search of the same law, not from the grid the product uses.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from fesgait.analysis.strength import peak_strengths, strength_flags
from fesgait.config.subject import load_subject
from fesgait.model.biarticular import capacity_nm
from fesgait.model.muscleset import PAPER_LEG
from fesgait.report.subject_parameters import parameter_statuses

SUBJECTS = Path(__file__).resolve().parents[1] / "subjects"


def _ranges(subject):  # type: ignore[no-untyped-def]
    rom = subject.range_of_motion
    return ((math.radians(rom.knee.min_deg), math.radians(rom.knee.max_deg)),
            (math.radians(rom.hip.min_deg), math.radians(rom.hip.max_deg)))


def _optimised_peak(c: np.ndarray, row: int, muscle, knee, hip) -> float:  # type: ignore[no-untyped-def]
    """The largest capacity over the box by L-BFGS-B from a 5 x 5 lattice of starts [N m]."""
    def neg(q: np.ndarray) -> float:
        z = np.zeros(1)
        return -float(capacity_nm(c, row, muscle, np.array([q[0]]), z, np.array([q[1]]), z)[0])

    best = 0.0
    for k0 in np.linspace(*knee, 5):
        for h0 in np.linspace(*hip, 5):
            res = minimize(neg, np.array([k0, h0]), method="L-BFGS-B", bounds=[knee, hip])
            best = max(best, -float(res.fun))
    return best


def test_every_muscle_of_the_six_muscle_leg_has_its_strength() -> None:
    subject = load_subject(SUBJECTS / "six-muscle-sci-t10.yaml")
    muscles = subject.muscle_set()
    c = subject.muscles.matrix()
    knee, hip = _ranges(subject)
    strengths = peak_strengths(c, knee, hip, muscles)
    assert [s.muscle for s in strengths] == list(muscles.names)
    # The single-joint muscles: exactly what the paper's four-muscle law gives on their rows.
    four = peak_strengths(c[:4], knee, hip, PAPER_LEG)
    assert strengths[:4] == four
    for i, muscle in enumerate(muscles.muscles):
        if not muscle.reads_length:
            continue
        expected = _optimised_peak(c, i, muscle, knee, hip)
        # A grid of 61 x 61 angles can only miss the peak from below; within 1 % of the optimiser's.
        assert strengths[i].peak_n_m <= expected * (1 + 1e-9)
        assert strengths[i].peak_n_m >= 0.99 * expected, (muscle.name, strengths[i].peak_n_m, expected)
        assert expected > 0.0
        lo, hi = knee if muscle.drives == "knee" else hip
        assert lo <= strengths[i].at_rad <= hi


def test_a_kept_two_joint_muscle_is_compared_with_the_measured_ones() -> None:
    subject = load_subject(SUBJECTS / "six-muscle-sci-t10.yaml")
    muscles = subject.muscle_set()
    strengths = peak_strengths(subject.muscles.matrix(), *_ranges(subject), muscles)
    measured = [name == "knee_flexor" for name in muscles.names]
    flagged = {f.kept.muscle for f in strength_flags(strengths, measured)}
    weakest = strengths[muscles.index("knee_flexor")].peak_n_m
    expected = {s.muscle for s in strengths if s.muscle != "knee_flexor" and s.peak_n_m > 2 * weakest}
    assert flagged == expected
    assert "rectus_femoris" in flagged  # about 40 N m against a measured 8.5 N m knee flexor


def test_the_parameter_table_lists_every_muscle_of_the_set() -> None:
    subject = load_subject(SUBJECTS / "six-muscle-sci-t10-fatigue.yaml")
    rows = {s.label.code: s for s in parameter_statuses(subject)}
    muscles = subject.muscle_set()
    for i, name in enumerate(muscles.names, start=1):
        for j in range(5):
            assert f"c_{i}{j}" in rows
        assert rows[f"c_{i}0"].value == getattr(getattr(subject.muscles, name), f"c_{i}0")
        assert f"fatigue.{name}.min_fitness" in rows
    assert rows["c_50"].label.text == "hamstrings strength at angle 0"
    assert rows["fatigue.rectus_femoris.min_fitness"].label.text == "rectus femoris fatigue floor (lowest fitness)"
    # The paper's leg keeps its twenty muscle parameters.
    paper = {s.label.code for s in parameter_statuses(load_subject(SUBJECTS / "sci-t10.yaml"))}
    assert {f"c_{i}{j}" for i in range(1, 5) for j in range(5)} <= paper
    assert not any(code.startswith("c_5") for code in paper)
