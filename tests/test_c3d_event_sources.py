"""Gait events of an imported C3D trial come from one method, so a recording walked again keeps its stride.

walking5 (../shared/data/real/opensim-c3d) has one right stride in its joint-centre span: it starts where the
right foot lands on force plate 2 and ends at the next right heel strike, which no plate saw.  The markers'
heel strike (Zeni et al. 2008) comes before the plate's contact on the same stance (measured 22 ms), so a stride
cut from the plate's contact to the markers' next heel strike is that much too short, and walking the
recording again repeats the error at every seam.  The importer therefore moves every heel strike no plate saw by
the offset measured on the trial's own plate stances, and says where each came from.

The reference below is read straight from the file with ezc3d: the right heel marker's largest lead on the
pelvis along the walking direction, the markers' method alone on both heel strikes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _support import SHARED_DATA, need
from typer.testing import CliRunner

from fesgait.cli.app import app
from fesgait.config.settings import Settings
from fesgait.errors import ExitCode
from fesgait.io.trajectory_csv import read_trajectory_csv
from fesgait.signals.prepare import prepare_trajectory
from fesgait.signals.session import repeat_session, repeat_strides

pytest.importorskip("ezc3d", reason="reading C3D files needs the ezc3d package")
runner = CliRunner()
C3D = SHARED_DATA / "real" / "opensim-c3d"


def _marker_heel_strikes(path: Path, heel: str) -> np.ndarray:
    """Times [s] of the heel marker's peaks ahead of the pelvis centre (mean of the hip centres) along the
    walking direction, from the file alone (numpy and scipy, not the importer)."""
    import ezc3d
    from scipy.signal import find_peaks
    c3d = ezc3d.c3d(str(path))
    labels = c3d["parameters"]["POINT"]["LABELS"]["value"]
    rate = float(c3d["parameters"]["POINT"]["RATE"]["value"][0])
    pts = c3d["data"]["points"][:3] / 1000.0
    pelvis = (pts[:, labels.index("RHJC")] + pts[:, labels.index("LHJC")]) / 2
    ok = np.flatnonzero(np.isfinite(pelvis[0]))
    travel = pelvis[:2, ok[-1]] - pelvis[:2, ok[0]]
    fwd = travel / np.linalg.norm(travel)
    lead = fwd @ (pts[:2, labels.index(heel)] - pelvis[:2])
    inside = lead[ok[0]:ok[-1] + 1]
    idx, _ = find_peaks(np.nan_to_num(inside, nan=-np.inf), prominence=0.05, distance=int(0.5 * rate))
    return (ok[0] + idx) / rate + float(c3d["header"]["points"]["first_frame"]) / rate


@pytest.fixture(scope="module")
def walking5_right(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("c3d-events") / "w5r.csv"
    res = runner.invoke(app, ["import", str(need(C3D / "walking5.c3d")), "--side", "right", "-o", str(out)])
    assert res.exit_code == ExitCode.OK, res.output
    return out


def test_the_reference_stride_from_the_markers_alone() -> None:
    hs = _marker_heel_strikes(need(C3D / "walking5.c3d"), "RCAL")
    assert hs.size == 2 and np.diff(hs)[0] == pytest.approx(0.988, abs=0.002)  # 250 Hz frames: 2.352, 3.340 s


def test_every_walked_stride_lasts_the_recorded_stride(walking5_right: Path) -> None:
    reference = float(np.diff(_marker_heel_strikes(need(C3D / "walking5.c3d"), "RCAL"))[0])
    prep = prepare_trajectory(read_trajectory_csv(walking5_right), Settings())
    step = prep.step_s
    assert len(prep.strides) == 1
    for session in (repeat_session(prep, 4, 30.0), repeat_strides(prep, 4), repeat_strides(prep, 4, 5.0)):
        durations = [s.n_samples * step for s in session.strides]
        assert len(durations) == 4
        # Within one sample of the stride the markers give on their own (the plate's contact and a calibrated
        # heel strike from the markers: each on the 10 ms grid).
        assert np.max(np.abs(np.array(durations) - reference)) <= step + 1e-9, durations
    # The continuous walk: one heel strike every stride, none doubled or lost at the seams.
    walk = repeat_strides(prep, 4)
    assert np.diff(walk.heel_strikes).tolist() == [prep.strides[0].n_samples] * 3
