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

import io
from pathlib import Path

import numpy as np
import pytest
from _support import CSU_TRIAL, SHARED_DATA, need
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


def _plate_onset(path: Path, plate: int, after_s: float) -> float:
    """First time [s] after ``after_s`` at which plate ``plate``'s vertical force, less its unloaded median, exceeds
    20 N (the default contact threshold), read with ezc3d."""
    import ezc3d
    c3d = ezc3d.c3d(str(path), extract_forceplat_data=True)
    fz = c3d["data"]["platform"][plate - 1]["force"][2]
    rate = float(c3d["header"]["analogs"]["frame_rate"])
    t = np.arange(fz.size) / rate + float(c3d["header"]["points"]["first_frame"]) / float(
        c3d["parameters"]["POINT"]["RATE"]["value"][0])
    fz = fz - np.median(fz[np.abs(fz) < 50])  # the unloaded reading (-14 to -20 N in these files)
    fz = fz if fz.max() > -fz.min() else -fz  # loading positive, whichever sign the plate reports
    return float(t[np.flatnonzero((fz > 20) & (t > after_s))[0]])


def test_the_offset_is_measured_on_the_plate_stance_and_each_source_recorded(tmp_path: Path) -> None:
    src = need(C3D / "walking5.c3d")
    out = tmp_path / "w5r.csv"
    res = runner.invoke(app, ["import", str(src), "--side", "right", "-o", str(out)])
    assert res.exit_code == ExitCode.OK, res.output
    # The import summary counts the heel strikes by source.
    assert "2 heel strikes (1 force plate 2, 1 markers +22 ms (calibrated))" in " ".join(res.stdout.split())
    header = out.read_text()
    assert "right heel strikes (row, source): 2.372 s force plate 2; 3.362 s markers +22 ms (calibrated)" in header
    assert "heel strike +22 ms, toe-off -5 ms (plate minus markers, median over 1 stance: right 2.352-2.988 s" in header
    # The same offset from the raw file: plate 2's onset minus the markers' heel strike (within a marker frame).
    lead = _plate_onset(src, 2, 2.2) - _marker_heel_strikes(src, "RCAL")[0]
    assert lead == pytest.approx(0.022, abs=0.004)


def test_the_other_foot_shares_the_calibration(tmp_path: Path) -> None:
    out = tmp_path / "w5l.csv"
    res = runner.invoke(app, ["import", str(need(C3D / "walking5.c3d")), "--side", "left", "-o", str(out)])
    assert res.exit_code == ExitCode.OK, res.output
    rec = read_trajectory_csv(out)
    # The left heel strike the markers put at 2.836 s, moved by the right foot's +22 ms: the 2.862 s row.
    assert rec.time_s[np.flatnonzero(rec.heel_strike)].tolist() == pytest.approx([2.862])
    assert "left heel strikes (row, source): 2.862 s markers +22 ms (calibrated)" in out.read_text()


def test_without_a_plate_stance_every_event_is_the_markers_own(tmp_path: Path) -> None:
    """walking2: neither foot stands fully on a plate (the right heel marker 0.016 m behind plate 1, the left
    heel 0.157 m behind plate 2), so nothing calibrates the markers and none of their events is moved."""
    src = need(C3D / "walking2.c3d")
    for side, expected in (("right", [2.632]), ("left", [2.152, 3.112])):
        out = tmp_path / f"w2{side}.csv"
        res = runner.invoke(app, ["import", str(src), "--side", side, "-o", str(out)])
        assert res.exit_code == ExitCode.OK, res.output
        rec = read_trajectory_csv(out)
        assert rec.time_s[np.flatnonzero(rec.heel_strike)].tolist() == pytest.approx(expected)
        assert "marker events not calibrated: no stance of either foot lies fully on a force plate" in out.read_text()
        assert f"{len(expected)} markers (uncalibrated)" in " ".join(res.stdout.split())
    # The plates' onsets are no heel strikes there: plate 1 loads 40 ms after the right heel strike of the
    # markers, plate 2 95 ms after the left one (the heel landed behind it, the forefoot loads it).
    assert _plate_onset(src, 1, 2.5) - 2.632 == pytest.approx(0.040, abs=0.004)
    assert _plate_onset(src, 2, 2.0) - 2.152 == pytest.approx(0.095, abs=0.004)


def test_the_calibration_moves_only_what_no_plate_saw() -> None:
    from fesgait.importing.foot_force import StanceVerdict, on_plate_time_line
    from fesgait.importing.gait_events import Phase, calibrate
    s1, s2 = Phase("stance", 1.00, 1.60), Phase("stance", 2.10, 2.70)
    cal = calibrate([("right", s1, (1.02, 1.59), 2), ("left", Phase("stance", 1.50, 2.10), (1.54, 2.12), 1),
                     ("left", Phase("stance", 2.6, 3.2), (2.63, 3.2), 1)])
    assert (cal.heel_strike_s, cal.toe_off_s) == pytest.approx((0.03, 0.0))  # medians of 20/40/30 and -10/20/0 ms
    verdicts = [StanceVerdict(s1, 2, (1.02, 1.59), ""), StanceVerdict(s2, None, None, "not on a force plate")]
    phases = [s1, Phase("swing", 1.60, 2.10), s2]
    strikes, moved, judged = on_plate_time_line([1.00, 2.10, 3.10], phases, verdicts, cal)
    assert strikes == [(1.02, "force plate 2"), (pytest.approx(2.13), "markers +30 ms (calibrated)"),
                       (pytest.approx(3.13), "markers +30 ms (calibrated)")]
    times = [t for p in moved for t in (p.start_s, p.stop_s)]
    assert times == pytest.approx([1.02, 1.59, 1.59, 2.13, 2.13, 2.70])  # toe-offs: the plate's, else +0 ms
    assert judged[0].stance == moved[0] and judged[1].stance == moved[2]
    # Without a stance on a plate nothing is moved, and the events say so.
    plain = calibrate([])
    strikes, moved, _ = on_plate_time_line([2.10], [s2], [verdicts[1]], plain)
    assert strikes == [(2.10, "markers (uncalibrated)")] and moved == [s2]
    assert "not calibrated" in plain.describe()


def test_on_the_csu_treadmill_the_markers_lead_the_plate_by_50_ms() -> None:
    """The CSU trial (a plate under the right belt sees every stance) has both: the markers' heel strike (heel
    ahead of the trochanter, the table's only pelvis marker) comes 50 ms before the plate's, at each of the three
    (100 Hz rows).  Its import takes every heel strike from the plate, so no stride mixes the two."""
    from fesgait.importing.gait_events import foot_events
    from fesgait.io.marker_table import read_marker_table
    from fesgait.signals.events import contact_events
    text = need(CSU_TRIAL).read_text().lstrip("%").lstrip()
    d = np.genfromtxt(io.StringIO(text), names=True, deletechars="")
    t = d["TimeStamp"]
    hs, _ = foot_events(t, d["RHEE.PosX"], d["RMT5.PosX"], d["RGTRO.PosX"])
    on, _ = contact_events(d["FP2.ForY"], 20.0, 10.0, 5)
    assert t[on] - np.array(hs) == pytest.approx([0.05, 0.05, 0.05], abs=1e-6)
    rec = read_marker_table(CSU_TRIAL)
    assert rec.heel_strike is None  # simulate cuts its strides at the plate's loading
