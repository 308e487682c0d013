"""``fesgait import`` of marker tables: the CSU treadmill trial against the lab's own inverse-dynamics angles.

``refresults.mat`` (../shared/data/real/csuhmc-treadmill-2d/SOURCE.md) holds the lab's 2-D inverse dynamics
(``leg2d.m``, 6 Hz low-pass) on this trial; its sign conventions are not documented, so the first test settles
them from the data before the comparison: its hip column is hip flexion relative to the trunk line (not the thigh
against the vertical) and its knee column is knee flexion, both positive in flexion like fesgait's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _support import ABLE, CSU_REFERENCE, CSU_TRIAL, ROOT, need
from typer.testing import CliRunner

from fesgait.cli.app import app
from fesgait.config.mapping import BUILT_IN, load_mapping
from fesgait.errors import ExitCode, InputError
from fesgait.importing.checks import plausibility_problems
from fesgait.io.marker_table import import_marker_table, read_marker_table
from fesgait.io.trajectory_csv import read_trajectory_csv
from fesgait.signals.filtering import lowpass_zero_lag
from fesgait.signals.gaps import fill_short_gaps

runner = CliRunner()
REFERENCE_CUTOFF_HZ = 6.0  # leg2d.m's low-pass (SOURCE.md)


def _import_csu(tmp_path: Path) -> Path:
    out = tmp_path / "csu.csv"
    res = runner.invoke(app, ["import", str(need(CSU_TRIAL)), "--side", "right", "-o", str(out)])
    assert res.exit_code == ExitCode.OK, res.output
    return out


def _as_reference(rec_time: np.ndarray, angle_rad: np.ndarray) -> np.ndarray:
    """Our angle processed like the reference: short gaps filled, zero-lag 6 Hz low-pass at 100 Hz."""
    filled, _ = fill_short_gaps(angle_rad, rec_time, 0.05)
    return lowpass_zero_lag(filled, 100.0, REFERENCE_CUTOFF_HZ)


def _rms_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.rad2deg(a - b) ** 2)))


@pytest.fixture(scope="module")
def csu(tmp_path_factory: pytest.TempPathFactory) -> tuple[object, np.ndarray]:
    from scipy.io import loadmat
    rec = read_trajectory_csv(_import_csu(tmp_path_factory.mktemp("csu")))
    return rec, loadmat(need(CSU_REFERENCE))["refresults"]


def test_refresults_conventions_from_the_data(csu: tuple) -> None:
    rec, ref = csu
    hip, knee = _as_reference(rec.time_s, rec.hip_rad), _as_reference(rec.time_s, rec.knee_rad)
    thigh_vs_vertical = _as_reference(rec.time_s, rec.hip_rad + rec.trunk_rad - np.pi / 2)
    # Measured: hip 0.12 deg with fesgait's sign, 30.2 deg with the opposite sign, 2.23 deg if the reference
    # were the thigh against the vertical; knee 0.30 deg against 62.2 deg with the opposite sign.
    assert _rms_deg(hip, ref[:, 0]) < 0.5 < 20 < _rms_deg(-hip, ref[:, 0])
    assert _rms_deg(hip, ref[:, 0]) < 0.5 < 1.5 < _rms_deg(thigh_vs_vertical, ref[:, 0])
    assert _rms_deg(knee, ref[:, 1]) < 0.5 < 20 < _rms_deg(-knee, ref[:, 1])


def test_angles_agree_with_refresults_within_one_degree_rms(csu: tuple) -> None:
    rec, ref = csu
    # Processed like the reference (6 Hz): measured RMS hip 0.115 deg, knee 0.302 deg over all 301 samples.
    assert _rms_deg(_as_reference(rec.time_s, rec.hip_rad), ref[:, 0]) < 1.0
    assert _rms_deg(_as_reference(rec.time_s, rec.knee_rad), ref[:, 1]) < 1.0
    # As imported (no filter, gaps left out): measured 0.32 and 0.77 deg; the difference is the 6 Hz filter.
    ok = np.isfinite(rec.knee_rad) & np.isfinite(rec.hip_rad)
    assert _rms_deg(rec.hip_rad[ok], ref[ok, 0]) < 1.0
    assert _rms_deg(rec.knee_rad[ok], ref[ok, 1]) < 1.0


def test_imported_trial_equals_the_reader_and_simulates(tmp_path: Path) -> None:
    out = _import_csu(tmp_path)
    rec, direct = read_trajectory_csv(out), read_marker_table(CSU_TRIAL)
    assert np.allclose(rec.knee_rad, direct.knee_rad, atol=1e-5, equal_nan=True)  # CSV keeps 0.001 deg
    assert np.allclose(rec.cop_x_m, direct.cop_x_m, atol=1e-4, equal_nan=True)
    text = out.read_text()
    assert "# format: markers" in text and "sha256" in text and "built-in csu-markers" in text
    res = runner.invoke(app, ["simulate", str(ABLE), str(out), "-o", str(tmp_path / "r.h5"),
                              "--summary-json", str(tmp_path / "s.json")])
    assert res.exit_code == ExitCode.OK, res.output
    assert '"strides_total": 2' in (tmp_path / "s.json").read_text()  # the trial's two complete right strides


def test_a_table_walking_towards_minus_x_is_mirrored(tmp_path: Path) -> None:
    lines = need(CSU_TRIAL).read_text().splitlines()
    names = lines[0].lstrip("%").split()
    flip = [n.endswith(".PosX") or n in ("FP2.ForX", "FP2.MomZ") for n in names]
    rows = ["\t".join(f"{-float(v) if f else float(v)!r}" for v, f in zip(ln.split(), flip, strict=True))
            for ln in lines[1:]]
    mirrored = tmp_path / "mirrored.txt"
    mirrored.write_text("\n".join([lines[0], *rows]) + "\n")
    mapping = BUILT_IN["csu-markers"].model_copy(update={"forward": "-X"})
    a = import_marker_table(CSU_TRIAL, "right", BUILT_IN["csu-markers"]).recording
    b = import_marker_table(mirrored, "right", mapping).recording
    for name in ("trunk_rad", "hip_rad", "knee_rad", "grf_x_n", "cop_x_m", "hip_x_m"):
        assert np.allclose(getattr(a, name), getattr(b, name), atol=1e-9, equal_nan=True), name
    # Read the wrong way round, the knee flexes negative and the import is refused.
    wrong = import_marker_table(mirrored, "right", BUILT_IN["csu-markers"]).recording
    assert any("knee angle: mostly negative" in p for p in plausibility_problems(wrong))


def test_side_without_columns_and_missing_columns_exit_2(tmp_path: Path) -> None:
    out = tmp_path / "o.csv"
    res = runner.invoke(app, ["import", str(need(CSU_TRIAL)), "--side", "left", "-o", str(out)])
    assert res.exit_code == ExitCode.BAD_INPUT and "no left side" in res.output
    cut = tmp_path / "cut.txt"
    cut.write_text("\n".join("\t".join(ln.split("\t")[:5]) for ln in CSU_TRIAL.read_text().splitlines()))
    res = runner.invoke(app, ["import", str(cut), "--side", "right", "-o", str(out)])
    assert res.exit_code == ExitCode.BAD_INPUT and "missing columns FP2.ForX" in res.output
    assert "Traceback" not in res.output and not out.exists()


@pytest.mark.parametrize("name", sorted(BUILT_IN))
def test_shipped_mapping_files_equal_the_built_in_ones(name: str) -> None:
    assert load_mapping(ROOT / "configs" / "mappings" / f"{name}.yaml") == BUILT_IN[name]


def test_mapping_files_are_checked_field_by_field(tmp_path: Path) -> None:
    bad = tmp_path / "m.yaml"
    bad.write_text("format: markers\ntime: t\nright: {shoulder: S, hip: H, knee: K}\nextra_key: 1\n")
    with pytest.raises(InputError) as err:
        load_mapping(bad)
    text = err.value.format()
    assert "extra_key: unknown key" in text and "right.ankle: required key is missing" in text
