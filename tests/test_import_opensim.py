"""``fesgait import`` of OpenSim storage files: the Moco 2-D walking example's coordinates and ground reaction.

The files (../shared/data/formats/opensim-moco-2d/SOURCE.md) are radians (``inDegrees=no``), a planar
gait10dof-style model whose knee angle is negative in flexion, half a gait cycle of a predictive simulation.
Expected numbers are the file's own first rows worked by hand: at t = 0, pelvis_tilt -0.263901172,
lumbar 0.167890235, hip_flexion_r 0.664226832, knee_angle_r -0.184426289 rad.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from _support import ABLE, SHARED_DATA, need
from typer.testing import CliRunner

from fesgait.cli.app import app
from fesgait.errors import ExitCode
from fesgait.io.opensim import short_name
from fesgait.io.trajectory_csv import read_trajectory_csv

runner = CliRunner()
MOCO = SHARED_DATA / "formats" / "opensim-moco-2d"
ANGLES = ("pelvis_tilt", "hip_flexion_l", "hip_flexion_r", "knee_angle_l", "knee_angle_r", "ankle_angle_l",
          "ankle_angle_r", "lumbar")


def _import(tmp_path: Path, kin: Path, grf: Path, *args: str, name: str = "out.csv") -> tuple[int, str, Path]:
    out = tmp_path / name
    res = runner.invoke(app, ["import", str(kin), str(grf), "-o", str(out), *args])
    return res.exit_code, res.output, out


def _rewrite(src: Path, dst: Path, change: dict[str, float], header: tuple[str, str] | None = None) -> Path:
    """Copy a storage file, multiplying the named columns by a factor (and replacing one header line)."""
    lines = src.read_text().splitlines()
    end = next(i for i, ln in enumerate(lines) if ln.strip() == "endheader")
    names = [short_name(c) for c in lines[end + 1].split("\t")]
    out = [header[1] if header and ln.strip() == header[0] else ln for ln in lines[:end + 2]]
    for ln in lines[end + 2:]:
        vals = ln.split("\t")
        out.append("\t".join(repr(float(v) * change.get(n, 1.0)) if v.strip() else v
                             for v, n in zip(vals, names, strict=False)))
    dst.write_text("\n".join(out) + "\n")
    return dst


@pytest.fixture(scope="module")
def files() -> tuple[Path, Path]:
    return need(MOCO / "referenceCoordinates.sto"), need(MOCO / "referenceGRF.sto")


def test_units_and_signs_of_the_moco_files(files: tuple[Path, Path], tmp_path: Path) -> None:
    code, output, out = _import(tmp_path, *files, "--side", "right")
    assert code == ExitCode.OK, output
    rec = read_trajectory_csv(out)
    deg = math.degrees
    # Trunk = torso (default): 90 + deg(tilt + lumbar) = 84.499; hip = deg(0.664226832 - 0.167890235) = 28.438;
    # knee flexion = -deg(-0.184426289) = 10.567 deg.
    assert np.rad2deg(rec.trunk_rad[0]) == pytest.approx(90 + deg(-0.263901172 + 0.167890235), abs=1e-3)
    assert np.rad2deg(rec.hip_rad[0]) == pytest.approx(deg(0.664226832 - 0.167890235), abs=1e-3)
    assert np.rad2deg(rec.knee_rad[0]) == pytest.approx(10.567, abs=1e-3)
    assert np.all(rec.knee_rad > 0)  # flexed throughout this half cycle (7.3-14.9 deg)
    # Ground reaction as in the file (ground on foot, N): second row vx -80.71, vy 58.18.
    assert rec.grf_x_n[1] == pytest.approx(-80.71, abs=0.01) and rec.grf_y_n[1] == pytest.approx(58.18, abs=0.01)
    # Hip = pelvis origin + R(tilt) (-0.0707, -0.0661): at t = 0, x = 0 + ... = -0.0855 m, y = 0.8383 m.
    c, s = math.cos(-0.263901172), math.sin(-0.263901172)
    assert rec.hip_x_m[0] == pytest.approx(c * -0.0707 - s * -0.0661, abs=1e-5)
    assert rec.hip_y_m[0] == pytest.approx(0.88365423 + s * -0.0707 + c * -0.0661, abs=1e-5)
    text = out.read_text()
    assert rec.cop_x_m is None and "ground_force_r_px is constant while the foot is loaded" in text
    assert "inDegrees=no" in text and "trunk segment: torso" in text and "built-in opensim-gait2392" in text
    assert text.count("sha256 ") == 2


def test_trunk_segment_pelvis_keeps_the_thigh_angle(files: tuple[Path, Path], tmp_path: Path) -> None:
    torso = read_trajectory_csv(_import(tmp_path, *files, "--side", "left", name="t.csv")[2])
    code, output, out = _import(tmp_path, *files, "--side", "left", "--trunk-segment", "pelvis", name="p.csv")
    assert code == ExitCode.OK, output
    pelvis = read_trajectory_csv(out)
    assert np.rad2deg(pelvis.trunk_rad[0]) == pytest.approx(90 + math.degrees(-0.263901172), abs=1e-3)
    assert np.rad2deg(pelvis.hip_rad[0]) == pytest.approx(math.degrees(0.016469227), abs=1e-3)  # hip_flexion_l
    thigh = (torso.hip_rad + torso.trunk_rad, pelvis.hip_rad + pelvis.trunk_rad)
    assert np.allclose(*thigh, atol=1e-4)  # the same phi_T either way (CSV rounding 0.001 deg)


def test_degrees_and_radians_give_the_same_file(files: tuple[Path, Path], tmp_path: Path) -> None:
    kin_deg = _rewrite(files[0], tmp_path / "deg.sto", {a: 180 / math.pi for a in ANGLES},
                       ("inDegrees=no", "inDegrees=yes"))
    a = read_trajectory_csv(_import(tmp_path, *files, "--side", "right", name="a.csv")[2])
    b = read_trajectory_csv(_import(tmp_path, kin_deg, files[1], "--side", "right", name="b.csv")[2])
    for name in ("trunk_rad", "hip_rad", "knee_rad", "hip_x_m", "grf_y_n"):
        assert np.allclose(getattr(a, name), getattr(b, name), atol=1e-6), name


def test_walking_towards_minus_x_is_mirrored(files: tuple[Path, Path], tmp_path: Path) -> None:
    kin = _rewrite(files[0], tmp_path / "k.sto", {"pelvis_tx": -1, "pelvis_tilt": -1})
    grf = _rewrite(files[1], tmp_path / "g.sto", {"ground_force_r_vx": -1, "ground_force_r_px": -1})
    a = read_trajectory_csv(_import(tmp_path, *files, "--side", "right", name="a.csv")[2])
    code, output, out = _import(tmp_path, kin, grf, "--side", "right", name="m.csv")
    assert code == ExitCode.OK and "towards -X" in out.read_text(), output
    b = read_trajectory_csv(out)
    for name in ("trunk_rad", "hip_rad", "knee_rad", "hip_x_m", "hip_y_m", "grf_x_n", "grf_y_n"):
        assert np.allclose(getattr(a, name), getattr(b, name), atol=1e-5), name


def test_a_wrong_knee_sign_is_refused_with_the_mapping_to_use(files: tuple[Path, Path], tmp_path: Path) -> None:
    mapping = Path(__file__).resolve().parents[1] / "configs" / "mappings" / "opensim-rajagopal.yaml"
    code, output, out = _import(tmp_path, *files, "--side", "right", "--mapping", str(mapping))
    assert code == ExitCode.BAD_INPUT and "opensim-gait2392.yaml" in output and not out.exists()


def test_half_a_gait_cycle_has_no_stride_for_simulate(files: tuple[Path, Path], tmp_path: Path) -> None:
    out = _import(tmp_path, *files, "--side", "right")[2]
    res = runner.invoke(app, ["simulate", str(ABLE), str(out), "-o", str(tmp_path / "r.h5")])
    # The right foot is in stance for the whole 0.47 s: no heel strike, so simulate says there is no stride.
    assert res.exit_code == ExitCode.BAD_INPUT and "fewer than two heel strikes" in res.output


def test_broken_storage_files_exit_2_without_output(files: tuple[Path, Path], tmp_path: Path) -> None:
    text = files[0].read_text()

    def without(key: str) -> str:  # the file's header lines carry trailing tabs
        return "\n".join(ln for ln in text.splitlines() if ln.strip() != key) + "\n"

    cases = {
        "no-endheader.sto": (without("endheader"), "no 'endheader' line"),
        "no-degrees.sto": (without("inDegrees=no"), "does not say inDegrees"),
        "truncated.sto": ("\n".join(text.splitlines()[:30]) + "\n", "nRows=50 but the table has 24 rows"),
        "ragged.sto": (text[: len(text) // 2], "values, expected 11"),
        "no-hip.sto": (text.replace("/jointset/hip_r/hip_flexion_r/value", "/jointset/hip_r/other/value"),
                       "no right hip flexion column (tried hip_flexion_r)"),
        "binary.sto": (None, "not an OpenSim storage file"),
    }
    for name, (content, message) in cases.items():
        src = tmp_path / name
        if content is None:
            src.write_bytes(np.random.default_rng(2).bytes(3000))
        else:
            src.write_text(content)
        code, output, out = _import(tmp_path, src, files[1], "--side", "right", name=f"{name}.csv")
        assert code == ExitCode.BAD_INPUT and message in output, (name, output)
        assert "Traceback" not in output and not out.exists()
    no_lumbar = tmp_path / "no-lumbar.sto"
    no_lumbar.write_text(text.replace("/jointset/lumbar/lumbar/value", "/jointset/lumbar/other/value"))
    code, output, _ = _import(tmp_path, no_lumbar, files[1], "--side", "right")
    assert code == ExitCode.BAD_INPUT and "--trunk-segment pelvis" in output
