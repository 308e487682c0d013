"""Bad trajectory files: each class of problem gets a clear message (file, column, line) and exit status 2.

The files are the shipped trajectory cut to a few strides, then broken on purpose.  Tests go through the command
line (typer's runner, no subprocess) so that the wiring from error to exit status is covered too.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _support import ABLE, short_trajectory_text
from typer.testing import CliRunner

from fesgait.cli.app import app
from fesgait.config.settings import Settings
from fesgait.errors import ExitCode
from fesgait.io.trajectory_csv import read_trajectory_csv
from fesgait.signals.prepare import prepare_trajectory

runner = CliRunner()


def rows(text: str) -> tuple[list[str], list[str], list[str]]:
    lines = text.splitlines()
    comments = [ln for ln in lines if ln.startswith("#")]
    body = [ln for ln in lines if not ln.startswith("#")]
    return comments, body[0].split(","), body[1:]


def assemble(comments: list[str], header: list[str], data: list[str]) -> str:
    return "\n".join([*comments, ",".join(header), *data]) + "\n"


def edit_column(text: str, column: str, func) -> str:  # type: ignore[no-untyped-def]
    comments, header, data = rows(text)
    j = header.index(column)
    out = []
    for i, line in enumerate(data):
        f = line.split(",")
        f[j] = func(i, f[j])
        out.append(",".join(f))
    return assemble(comments, header, out)


def run(tmp_path: Path, text: str, *extra: str) -> tuple[int, str, Path]:
    traj = tmp_path / "t.csv"
    traj.write_text(text)
    out = tmp_path / "out.h5"
    res = runner.invoke(app, ["simulate", str(ABLE), str(traj), "-o", str(out), "--no-progress", *extra])
    return res.exit_code, res.output, out


def expect_bad(tmp_path: Path, text: str, *needles: str) -> str:
    code, output, out = run(tmp_path, text)
    assert code == ExitCode.BAD_INPUT, output
    assert "Traceback" not in output
    assert str(tmp_path / "t.csv") in output
    for needle in needles:
        assert needle in output, (needle, output)
    assert not out.exists()
    assert not list(tmp_path.glob("*.partial"))
    return output


def test_good_file_runs(tmp_path: Path) -> None:
    code, output, out = run(tmp_path, short_trajectory_text())
    assert code == ExitCode.OK, output
    assert out.exists()


def test_missing_required_column(tmp_path: Path) -> None:
    comments, header, data = rows(short_trajectory_text())
    j = header.index("knee_angle_deg")
    text = assemble(comments, header[:j] + header[j + 1:],
                    [",".join(f for i, f in enumerate(ln.split(",")) if i != j) for ln in data])
    expect_bad(tmp_path, text, "missing required column knee_angle_deg")


def test_unknown_column_is_named(tmp_path: Path) -> None:
    text = short_trajectory_text().replace("cop_x_m", "cop_m", 1)
    expect_bad(tmp_path, text, "unknown column 'cop_m'")


def test_duplicated_time(tmp_path: Path) -> None:
    comments, header, data = rows(short_trajectory_text())
    data[100] = data[99]
    line = len(comments) + 1 + 101
    expect_bad(tmp_path, assemble(comments, header, data), "time_s", "duplicated time", f"line {line}")


def test_time_going_backwards(tmp_path: Path) -> None:
    text = edit_column(short_trajectory_text(), "time_s", lambda i, v: "0.1000" if i == 200 else v)
    expect_bad(tmp_path, text, "time decreases")


def test_radians_in_a_degree_column(tmp_path: Path) -> None:
    text = edit_column(short_trajectory_text(), "knee_angle_deg", lambda i, v: f"{np.deg2rad(float(v)):.5f}")
    expect_bad(tmp_path, text, "knee_angle_deg", "radians")


def test_degrees_in_a_radian_column(tmp_path: Path) -> None:
    text = short_trajectory_text().replace("hip_angle_deg", "hip_angle_rad", 1)
    expect_bad(tmp_path, text, "hip_angle_rad", "degrees")


def test_implausible_value_names_its_line(tmp_path: Path) -> None:
    comments, _, _ = rows(short_trajectory_text())
    text = edit_column(short_trajectory_text(), "grf_y_n", lambda i, v: "90000" if i == 50 else v)
    expect_bad(tmp_path, text, "grf_y_n", f"line {len(comments) + 2 + 50}")


def test_not_a_number(tmp_path: Path) -> None:
    text = edit_column(short_trajectory_text(), "trunk_angle_deg", lambda i, v: "upright" if i == 7 else v)
    expect_bad(tmp_path, text, "trunk_angle_deg", "'upright' is not a number")


def test_both_hip_motion_forms_missing(tmp_path: Path) -> None:
    comments, header, data = rows(short_trajectory_text())
    keep = [i for i, h in enumerate(header) if h not in ("hip_x_m", "hip_y_m")]
    text = assemble(comments, [header[i] for i in keep],
                    [",".join(ln.split(",")[i] for i in keep) for ln in data])
    expect_bad(tmp_path, text, "hip_acc_x_m_s2", "hip_x_m")


def test_uneven_sampling_is_resampled_and_said(tmp_path: Path) -> None:
    jitter = np.random.default_rng(0).uniform(-0.002, 0.002, 10_000)
    text = edit_column(short_trajectory_text(), "time_s", lambda i, v: f"{float(v) + jitter[i]:.5f}")
    code, output, _ = run(tmp_path, text)
    assert code == ExitCode.OK, output
    assert "resampled to the solver step of 10 ms" in output and "uneven sampling" in output


def test_short_gap_filled_long_gap_drops_its_stride(tmp_path: Path) -> None:
    base = short_trajectory_text(650)
    text = edit_column(base, "knee_angle_deg", lambda i, v: "" if 150 <= i < 153 or 400 <= i < 440 else v)
    path = tmp_path / "g.csv"
    path.write_text(text)
    full = prepare_trajectory(read_trajectory_csv(_write(tmp_path / "f.csv", base)), Settings())
    prep = prepare_trajectory(read_trajectory_csv(path), Settings())
    assert any("knee_rad: filled 1 gap" in n for n in prep.notes)
    assert any("40 missing sample(s)" in n and "not filled" in n for n in prep.notes)
    assert len(prep.strides) == len(full.strides) - 1
    gap_time = prep.time_s[400]
    assert all(not (prep.time_s[s.start] <= gap_time <= prep.time_s[s.stop]) for s in prep.strides)
    assert any("touches missing data" in r for _, r in prep.dropped)


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_no_complete_stride(tmp_path: Path) -> None:
    expect_bad(tmp_path, short_trajectory_text(80), "fewer than two heel strikes")


def test_cop_requested_without_cop_column(tmp_path: Path) -> None:
    comments, header, data = rows(short_trajectory_text())
    j = header.index("cop_x_m")
    text = assemble(comments, header[:j] + header[j + 1:],
                    [",".join(f for i, f in enumerate(ln.split(",")) if i != j) for ln in data])
    code, output, out = run(tmp_path, text, "--grf-point", "cop")
    assert code == ExitCode.BAD_INPUT and "cop_x_m" in output and not out.exists()
    code, output, out = run(tmp_path, text)  # auto: falls back to the shank's end and says so
    assert code == ExitCode.OK and "shank's end" in output


@pytest.mark.parametrize("bad", ["", "# only a comment\n"])
def test_empty_file(tmp_path: Path, bad: str) -> None:
    expect_bad(tmp_path, bad, "no header line")


def test_subject_and_trajectory_problems_reported_together(tmp_path: Path) -> None:
    subject = tmp_path / "s.yaml"
    subject.write_text(ABLE.read_text().replace("mass_kg: 4.5", "mass_kg: -4.5"))
    traj = tmp_path / "t.csv"
    traj.write_text(short_trajectory_text().replace("cop_x_m", "cop_m", 1))
    res = runner.invoke(app, ["simulate", str(subject), str(traj), "-o", str(tmp_path / "o.h5")])
    assert res.exit_code == ExitCode.BAD_INPUT
    assert "shank.mass_kg" in res.output and "cop_m" in res.output
