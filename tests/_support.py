"""Shared test helpers: where the reference data live, and small files built from the shipped ones."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data"
CSU_TRIAL = SHARED_DATA / "real" / "csuhmc-treadmill-2d" / "rawdata.txt"
CSU_REFERENCE = SHARED_DATA / "real" / "csuhmc-treadmill-2d" / "refresults.mat"
CSU_LONG_GRF = SHARED_DATA / "real" / "csuhmc-vertical-grf" / "example_vertical_grf.csv"
SUBJECTS = ROOT / "subjects"
ABLE = SUBJECTS / "able-bodied.yaml"
SCI = SUBJECTS / "sci-t10.yaml"
SHIPPED_TRAJECTORY = ROOT / "trajectories" / "treadmill-230.csv"


def need(path: Path) -> Path:
    """Skip the calling test, saying why, when a reference file is absent."""
    if not path.exists():
        pytest.skip(f"reference data not found: {path} (the shared data folder sits beside the project)")
    return path


def short_trajectory_text(n_data_rows: int = 500) -> str:
    """The shipped trajectory cut to its comments, header and first ``n_data_rows`` rows (a few strides)."""
    lines = SHIPPED_TRAJECTORY.read_text().splitlines()
    comments = [ln for ln in lines if ln.startswith("#")]
    body = [ln for ln in lines if not ln.startswith("#")]
    return "\n".join(comments + body[: n_data_rows + 1]) + "\n"
