"""What the dp benchmarks share (``bench_dp.py``, ``bench_muscle_sets.py``): the walks, the subjects and dp's
problem with the cost J of (A5).

The walks are the shipped 230-stride trajectory and the real CSU treadmill trial (``../shared/data``), each prepared
on the solver grid with the given settings.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fesgait.config.settings import Settings
from fesgait.config.subject import load_subject
from fesgait.control.dp.problem import DPOptions, DPProblem
from fesgait.control.loop import TrackingProblem, initial_state
from fesgait.io.marker_table import read_marker_table
from fesgait.io.trajectory_csv import read_trajectory_csv
from fesgait.model.params import LegParams
from fesgait.signals.prepare import PreparedTrajectory, prepare_trajectory

ROOT = Path(__file__).resolve().parents[1]
CSU = ROOT.parent / "shared" / "data" / "real" / "csuhmc-treadmill-2d" / "rawdata.txt"
SHIPPED = ROOT / "trajectories" / "treadmill-230.csv"
SUBJECTS = ROOT / "subjects"


def shipped_walk(settings: Settings) -> PreparedTrajectory:
    """The shipped trajectory, prepared."""
    return prepare_trajectory(read_trajectory_csv(SHIPPED), settings)


def csu_walk(settings: Settings) -> PreparedTrajectory | None:
    """The CSU treadmill trial, prepared; None when ``../shared/data`` does not hold it."""
    return prepare_trajectory(read_marker_table(CSU), settings) if CSU.exists() else None


def leg_params(subject: str) -> LegParams:
    """The leg of ``subjects/SUBJECT.yaml``."""
    return load_subject(SUBJECTS / f"{subject}.yaml").to_leg_params()


def dp_problem(params: LegParams, prob: TrackingProblem) -> DPProblem:
    """dp's problem of ``prob`` from its first state, with the cost J (A5) of the set's own activation weights at
    lambda 1 and the errors in degrees (for :func:`fesgait.control.dp.problem.trajectory_cost`)."""
    x0 = np.stack(initial_state(prob.z1, prob.z3, prob.step_s))
    lam = params.muscles.weights(1.0, 1.0, prob.n_batch)
    return DPProblem.build(params, prob, lam, (180 / np.pi) ** 2, DPOptions(), x0)
