"""``fesgait import`` of C3D files: the OpenSim test trials walking2.c3d and walking5.c3d, and the pieces behind it.

The two files (../shared/data/real/opensim-c3d/SOURCE.md) are overground trials in a lab whose Z axis points up;
the subject walks towards +X in walking2 and towards -X in walking5.  Joint centres exist for about 1.7 s of each
trial.  What the plates saw was checked by hand against the markers: in walking2 the left heel lands 0.16 m
behind plate 2 and the right heel marker sits 0.016 m behind plate 1's edge (both stances only partly on a
plate); in walking5 the right foot stands fully on plate 2 (heel 0.1 m, toe 0.28 m inside it) and the left foot
on no plate.  So one stride of the four legs has a complete force record: walking5 right, 2.37-3.36 s.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _support import ABLE, SHARED_DATA, need
from typer.testing import CliRunner

from fesgait.cli.app import app
from fesgait.config.mapping import C3dPlates
from fesgait.errors import ExitCode
from fesgait.importing.foot_force import Foot, StanceVerdict, assemble, judge_stance
from fesgait.importing.force_plates import ForcePlate, distance_outside
from fesgait.importing.gait_events import Phase
from fesgait.importing.sagittal import SagittalFrame
from fesgait.io.trajectory_csv import read_trajectory_csv

pytest.importorskip("ezc3d", reason="reading C3D files needs the ezc3d package")
runner = CliRunner()
C3D = SHARED_DATA / "real" / "opensim-c3d"
UP, FWD = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def imported(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, str], Path]:
    out = {}
    folder = tmp_path_factory.mktemp("c3d")
    for trial in ("walking2", "walking5"):
        for side in ("right", "left"):
            path = folder / f"{trial}-{side}.csv"
            res = runner.invoke(app, ["import", str(need(C3D / f"{trial}.c3d")), "--side", side, "-o", str(path)])
            assert res.exit_code == ExitCode.OK, res.output
            out[trial, side] = path
    return out


def _header(path: Path) -> str:
    return "\n".join(ln for ln in path.read_text().splitlines() if ln.startswith("#"))


def test_axes_are_found_from_the_data_and_recorded(imported: dict) -> None:
    for side in ("right", "left"):
        h2, h5 = _header(imported["walking2", side]), _header(imported["walking5", side])
        # Measured: walking2 travels 2.74 m along +X (1.1 deg off the axis), walking5 2.90 m along -X (2.5 deg).
        assert "walking direction (X) +X (1.1 deg off the axis)" in h2
        assert "walking direction (X) -X (2.5 deg off the axis)" in h5
        assert "vertical (Y) +Z" in h2 and "vertical (Y) +Z" in h5
        assert "# format: c3d" in h2 and f"# side: {side}" in h2 and "sha256 " in h2
        assert "positions in mm (converted to m)" in h2 and "mapping: built-in c3d-default" in h2


def test_every_value_lies_within_plausible_walking_ranges(imported: dict) -> None:
    for path in imported.values():
        rec = read_trajectory_csv(path)  # the trajectory reader's own range and unit checks pass
        deg = {k: np.rad2deg(getattr(rec, f"{k}_rad")) for k in ("trunk", "hip", "knee")}
        # Measured over the four legs: trunk 87.8-90.6, hip -20.1 to 31.9, knee -2.8 to 75.3 deg.
        assert 80 < np.nanmin(deg["trunk"]) and np.nanmax(deg["trunk"]) < 100
        assert -30 < np.nanmin(deg["hip"]) < -10 and 25 < np.nanmax(deg["hip"]) < 40
        assert -10 < np.nanmin(deg["knee"]) < 10 and 60 < np.nanmax(deg["knee"]) < 80
        assert 0.85 < np.nanmin(rec.hip_y_m) and np.nanmax(rec.hip_y_m) < 1.0  # hip height above the plates [m]
        assert np.nanmin(rec.grf_y_n) > -5 and np.nanmax(rec.grf_y_n) < 1200
        assert 1.5 < rec.time_s[-1] - rec.time_s[0] < 1.9 and np.allclose(np.diff(rec.time_s), 0.01)


def test_strides_off_the_plates_are_flagged(imported: dict) -> None:
    w2r, w2l, w5r, w5l = (imported[k] for k in [("walking2", "right"), ("walking2", "left"),
                                                 ("walking5", "right"), ("walking5", "left")])
    assert "partly off force plate 1 (the heel marker lies 0.016 m outside its edge" in _header(w2r)
    assert "partly off force plate 2 (the heel marker lies 0.157 m outside its edge" in _header(w2l)
    assert "strides: 1, 0 with a complete force record, 1 flagged" in _header(w2l)
    assert "right stance 2.35-2.99 s: on force plate 2" in _header(w5r)
    assert "strides: 1, 1 with a complete force record, 0 flagged" in _header(w5r)
    assert "left stance 2.84-3.49 s: not on a force plate" in _header(w5l)
    rec = read_trajectory_csv(w2l)
    hs = np.flatnonzero(rec.heel_strike)
    stance = slice(hs[0] + 1, hs[0] + 50)  # the first 0.5 s after the left heel strike at 2.15 s
    assert rec.time_s[hs[0]] == pytest.approx(2.152) and np.isnan(rec.grf_y_n[stance]).all()
    assert rec.grf_y_n[hs[0]] == 0.0 and np.isnan(rec.cop_x_m[stance]).all()


def test_the_plate_stance_has_ground_on_foot_signs(imported: dict) -> None:
    rec = read_trajectory_csv(imported["walking5", "right"])
    hs = np.flatnonzero(rec.heel_strike)
    # The plate's onset (2.374 s), then the markers' heel strike (3.340 s) moved by the 22 ms the markers lead the
    # plate on the plate's stance, each on the 10 ms grid.
    assert rec.time_s[hs].tolist() == pytest.approx([2.372, 3.362])
    loaded = np.flatnonzero(rec.grf_y_n > 100)
    first, second = loaded[: loaded.size // 2], loaded[loaded.size // 2:]
    # Braking then propulsion along the walking direction (-X of the lab), measured -165 N and +135 N peaks.
    assert rec.grf_x_n[first].min() < -100 and rec.grf_x_n[second].max() > 100
    assert 850 < np.nanmax(rec.grf_y_n) < 1000  # measured 925 N
    cop = rec.cop_x_m[loaded]
    assert np.all(np.diff(cop) > -0.005) and 0.2 < cop[-1] - cop[0] < 0.3  # heel to toe, measured 0.25 m
    assert np.all(rec.grf_y_n[hs[1] + 1:] != 0) and np.isnan(rec.grf_y_n[-1])  # next stance: off every plate


def test_imports_run_through_simulate_where_a_stride_has_its_force(imported: dict, tmp_path: Path) -> None:
    res = runner.invoke(app, ["simulate", str(ABLE), str(imported["walking5", "right"]), "-o",
                              str(tmp_path / "w5r.h5"), "--summary-json", str(tmp_path / "s.json")])
    assert res.exit_code == ExitCode.OK, res.output
    assert '"strides_total": 1' in (tmp_path / "s.json").read_text()
    # walking2 left: its one stride is flagged, so simulate refuses it and says why (a missing force).
    res = runner.invoke(app, ["simulate", str(ABLE), str(imported["walking2", "left"]), "-o",
                              str(tmp_path / "w2l.h5")])
    assert res.exit_code == ExitCode.BAD_INPUT and "a missing force is unknown, not zero" in res.output
    for key in (("walking2", "right"), ("walking5", "left")):  # one heel strike inside the joint-centre span
        res = runner.invoke(app, ["simulate", str(ABLE), str(imported[key]), "-o", str(tmp_path / "x.h5")])
        assert res.exit_code == ExitCode.BAD_INPUT and "fewer than two heel strikes" in res.output


def test_bad_c3d_files_exit_2_without_output(tmp_path: Path) -> None:
    data = need(C3D / "walking5.c3d").read_bytes()
    cases = {"truncated.c3d": data[: len(data) // 2], "random.c3d": np.random.default_rng(1).bytes(5000),
             "table.c3d": b"time_s,trunk_angle_deg\n0,90\n", "header-only.c3d": data[:2000]}
    expected = {"truncated.c3d": "truncated: the header announces 1103 frames", "random.c3d": "not a C3D file",
                "table.c3d": "not a C3D file", "header-only.c3d": "truncated"}
    for name, content in cases.items():
        src, out = tmp_path / name, tmp_path / f"{name}.csv"
        src.write_bytes(content)
        res = runner.invoke(app, ["import", str(src), "--side", "right", "--format", "c3d", "-o", str(out)])
        assert res.exit_code == ExitCode.BAD_INPUT, (name, res.output)
        assert expected[name] in res.output and "Traceback" not in res.output and not out.exists()


# --- the pieces, on made-up geometry -------------------------------------------------------------------------

def _plate(x0: float, x1: float) -> ForcePlate:
    corners = np.array([[x0, 0, 0], [x0, 0.5, 0], [x1, 0.5, 0], [x1, 0, 0]], float)
    t = np.arange(0, 2, 0.01)
    return ForcePlate(1, corners, t, np.zeros((t.size, 3)), np.zeros((t.size, 3)))


def test_distance_outside_a_plate() -> None:
    plate = _plate(0.0, 0.6)
    d = distance_outside(plate, np.array([[0.3, 0.25, 0], [-0.05, 0.25, 0.1], [0.3, 0.6, 0]]), UP)
    assert d == pytest.approx([-0.25, 0.05, 0.1])  # centre, 5 cm behind, 10 cm beside (height ignored)


def test_a_stance_counts_only_fully_on_one_plate_and_alone() -> None:
    t = np.arange(0, 2, 0.01)
    frame, rules = SagittalFrame(FWD, UP), C3dPlates()
    stance, contact = Phase("stance", 0.5, 1.1), {1: [(0.52, 1.08)]}

    def foot(heel_x: float) -> Foot:
        return Foot(t, np.tile([heel_x, 0.25, 0.05], (t.size, 1)), np.tile([heel_x + 0.2, 0.25, 0.05], (t.size, 1)))

    away = Foot(t, np.tile([2.0, 0.25, 0.05], (t.size, 1)), np.tile([2.2, 0.25, 0.05], (t.size, 1)))
    ok = judge_stance(stance, foot(0.1), away, [], [_plate(0, 0.6)], contact, frame, rules)
    assert ok.plate == 1 and ok.contact == (0.52, 1.08)
    off = judge_stance(stance, foot(-0.03), away, [], [_plate(0, 0.6)], contact, frame, rules)
    assert off.plate is None and "heel marker lies 0.030 m outside" in off.reason
    late = judge_stance(stance, foot(0.1), away, [], [_plate(0, 0.6)], {1: [(0.7, 1.08)]}, frame, rules)
    assert late.plate is None and "is loaded 0.70-1.08 s" in late.reason
    shared = judge_stance(stance, foot(0.1), foot(0.35), [Phase("stance", 0.9, 1.5)], [_plate(0, 0.6)], contact,
                          frame, rules)
    assert shared.plate is None and "other foot" in shared.reason


def test_force_is_zero_in_swing_plate_on_the_plate_and_missing_elsewhere() -> None:
    grid = np.round(np.arange(0, 3, 0.01), 10)
    phases = [Phase("stance", 0.2, 0.8), Phase("swing", 0.8, 1.2), Phase("stance", 1.2, 1.8),
              Phase("swing", 1.8, 2.2)]
    on_plate = StanceVerdict(phases[0], 1, (0.22, 0.78), "")
    off_plate = StanceVerdict(phases[2], None, None, "not on a force plate")
    plate = (np.full(grid.size, 5.0), np.full(grid.size, 600.0), np.full(grid.size, 0.1))
    f = assemble(grid, [0.2, 1.2, 2.2], phases, [on_plate, off_plate], {1: plate})
    assert np.flatnonzero(f.heel_strike).tolist() == [22, 120, 220]  # plate onset, then the markers' strikes
    # The plate's samples from 50 ms before its stance to 50 ms after (a real plate reads about 0 there).
    assert (f.grf_y_n[15:86] == 600).all() and (f.grf_y_n[86:121] == 0).all()
    # Off the plates: missing between the heel strike and the toe-off, zero at those two instants.
    assert np.isnan(f.grf_y_n[121:180]).all() and (f.grf_y_n[180:221] == 0).all()
    assert np.isnan(f.grf_y_n[:15]).all() and np.isnan(f.grf_y_n[221:]).all()  # phase unknown
    assert np.isnan(f.cop_x_m[86:]).all()


def test_centre_of_pressure_agrees_with_ezc3d(imported: dict) -> None:
    import ezc3d
    rec = read_trajectory_csv(imported["walking5", "right"])
    c3d = ezc3d.c3d(str(C3D / "walking5.c3d"), extract_forceplat_data=True)
    labels = c3d["parameters"]["POINT"]["LABELS"]["value"]
    pts = c3d["data"]["points"]
    pelvis = (pts[:2, labels.index("RHJC")] + pts[:2, labels.index("LHJC")]) / 2
    ok = np.flatnonzero(np.isfinite(pelvis[0]))
    fwd = (pelvis[:, ok[-1]] - pelvis[:, ok[0]]) / np.linalg.norm(pelvis[:, ok[-1]] - pelvis[:, ok[0]])
    plate = c3d["data"]["platform"][1]
    t = np.arange(plate["force"].shape[1]) / 2000.0
    theirs = np.interp(rec.time_s, t, fwd @ plate["center_of_pressure"][:2] / 1000)  # [mm] to [m]
    loaded = rec.grf_y_n > 400
    # ezc3d's point lacks only the removal of the plate's zero offset and the 10 ms averaging: measured median
    # 1.9 mm, largest 6.2 mm at the first loaded sample, where the point moves fastest.
    diff = np.abs(rec.cop_x_m[loaded] - theirs[loaded])
    assert loaded.sum() > 20 and np.median(diff) < 0.003 and np.max(diff) < 0.01


def test_a_c3d_without_force_plates_imports_with_the_force_unknown(tmp_path: Path) -> None:
    import ezc3d
    c3d = ezc3d.c3d(str(need(C3D / "walking5.c3d")))
    del c3d["parameters"]["FORCE_PLATFORM"]
    c3d["data"]["analogs"] = np.zeros((1, 0, c3d["data"]["analogs"].shape[2]))
    c3d["parameters"]["ANALOG"]["USED"]["value"] = np.array([0])
    for key in ("LABELS", "DESCRIPTIONS", "UNITS"):
        c3d["parameters"]["ANALOG"][key]["value"] = []
    for key in ("SCALE", "OFFSET", "GAIN"):
        c3d["parameters"]["ANALOG"][key]["value"] = np.array([])
    c3d.write(str(tmp_path / "no-plates.c3d"))
    out = tmp_path / "o.csv"
    res = runner.invoke(app, ["import", str(tmp_path / "no-plates.c3d"), "--side", "right", "-o", str(out)])
    assert res.exit_code == ExitCode.OK, res.output
    rec = read_trajectory_csv(out)
    assert "no force plate in the file" in out.read_text() and np.nanmax(rec.grf_y_n) == 0  # swing zeros only
    assert np.isnan(rec.grf_y_n).sum() > 50  # the stance 2.35-2.99 s and the unknown phases
