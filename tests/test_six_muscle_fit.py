"""``subject fit`` of the six-muscle leg: isometric and isokinetic rows carry both joint angles, the torque a row
measures is the stimulated muscle's |r_d| F of both angles (fesgait.model.biarticular) plus the relaxed torque,
and tables made from a known six-muscle subject (fesgait.synth.two_angle_tables) give its parameters back; then the
fitted subject walks."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from _support import SUBJECTS, short_trajectory_text
from typer.testing import CliRunner

from fesgait.cli.app import app
from fesgait.config.subject import load_subject
from fesgait.errors import ExitCode
from fesgait.model.muscles import muscle_capacities
from fesgait.model.muscleset import SIX_MUSCLE_LEG
from fesgait.synth.two_angle_tables import ISOKINETIC, ISOMETRIC, SCALE, known_coefficients, two_angle_table

runner = CliRunner()
SIX = SUBJECTS / "six-muscle-sci-t10.yaml"
NOISE_N_M = 0.2


def _known_c() -> np.ndarray:
    return known_coefficients(load_subject(SIX).to_leg_params().c)


def _table(path: Path, postures: list[tuple[float, float, float]], levels: tuple[float, ...], seed: int) -> int:
    """A table of the known subject (:func:`fesgait.synth.two_angle_tables.two_angle_table`) written to ``path``
    with noise of seed ``seed``; returns its rows."""
    text = two_angle_table(_known_c(), postures, levels, NOISE_N_M, np.random.default_rng(seed))
    path.write_text(text)
    return len(text.splitlines()) - 1


def _capacity(c: np.ndarray, m: int, postures: list[tuple[float, float, float]]) -> np.ndarray:
    knee, hip = (np.deg2rad([p[i] for p in postures]) for i in (0, 1))
    return np.asarray(muscle_capacities(c, knee, np.zeros(knee.size), hip, np.zeros(knee.size), SIX_MUSCLE_LEG)[m])


def test_isometric_and_isokinetic_tables_of_a_known_six_muscle_subject_give_it_back_and_it_walks(
        tmp_path: Path) -> None:
    iso, kin = tmp_path / "isometric.csv", tmp_path / "isokinetic.csv"
    assert _table(iso, ISOMETRIC, (0.0, 0.5, 1.0), seed=1) > 150
    _table(kin, ISOKINETIC, (0.0, 1.0), seed=2)
    fitted = tmp_path / "fitted.yaml"
    res = runner.invoke(app, ["subject", "fit", str(SIX), "--isometric", str(iso), "--isokinetic", str(kin),
                              "-o", str(fitted), "--summary-json", str(tmp_path / "fit.json"), "--no-progress"])
    assert res.exit_code == ExitCode.OK, res.output
    fit = json.loads((tmp_path / "fit.json").read_text())
    status = {p["name"]: p["status"] for p in fit["parameters"]}
    assert all(f["model_fits"] for f in fit["fits"]), fit["fits"]
    for name in ("c_50", "c_52", "c_53", "c_60", "c_61", "c_62", "c_63"):
        assert status[name] == "identified", (name, status[name])
    subject = load_subject(fitted)
    assert subject.muscle_set() == SIX_MUSCLE_LEG
    c_fit, c_template, c_known = subject.muscles.matrix(), load_subject(SIX).muscles.matrix(), _known_c()
    # Each muscle's isometric capacity over the measured postures: the fitted over the template's is the scale
    # factor the table was made with, within 2 % (noise 0.2 N m; the knee flexor, the weakest, peaks near 8 N m).
    grid = [(k, h, 0.0) for k in (10.0, 30.0, 50.0, 70.0) for h in (-10.0, 10.0)]
    for m, name in enumerate(SIX_MUSCLE_LEG.names):
        known = _capacity(c_known, m, grid)
        ok = known > 0.0
        ratio = np.median(_capacity(c_fit, m, grid)[ok] / _capacity(c_template, m, grid)[ok])
        assert ratio == pytest.approx(SCALE[m], rel=0.02), name
    # The strength at angle 0 of the biarticular muscles, and their torque-velocity slopes, within 5 %.
    for name in ("hamstrings", "rectus_femoris"):
        m = SIX_MUSCLE_LEG.index(name)
        assert c_fit[m, 0] == pytest.approx(c_known[m, 0], rel=0.05), name
        assert c_fit[m, 3] == pytest.approx(c_known[m, 3], rel=0.05), name
    # What the rows cannot identify is kept from the template and says so: the plateau c_54 of the hamstrings,
    # whose rows never lengthen fast enough to reach it.
    assert status["c_54"] != "identified" and c_fit[SIX_MUSCLE_LEG.index("hamstrings"), 4] == c_template[4, 4]
    # The fitted subject walks a few strides of the shipped walk with dp, six channels.
    walk = tmp_path / "walk.csv"
    walk.write_text(short_trajectory_text(500))
    res = runner.invoke(app, ["simulate", str(fitted), str(walk), "--method", "dp", "-o", str(tmp_path / "w.h5"),
                              "--no-progress"])
    assert res.exit_code == ExitCode.OK, res.output
    assert "HAM" in res.output and "RF" in res.output


def test_a_table_without_the_second_joint_angle_is_refused_for_a_biarticular_set(tmp_path: Path) -> None:
    iso = tmp_path / "isometric.csv"
    _table(iso, ISOMETRIC, (0.0, 1.0), seed=3)
    text = iso.read_text().splitlines()
    header = text[0].split(",")
    drop = header.index("hip_angle_deg")
    iso.write_text("\n".join(",".join(f for i, f in enumerate(line.split(",")) if i != drop) for line in text) + "\n")
    out = tmp_path / "fitted.yaml"
    res = runner.invoke(app, ["subject", "fit", str(SIX), "--isometric", str(iso), "-o", str(out), "--no-progress"])
    assert res.exit_code == ExitCode.BAD_INPUT, res.output
    flat = " ".join(res.output.split())
    assert str(iso) in flat.replace(" ", "") or iso.name in flat
    assert "missing column hip_angle_deg" in flat and "hamstrings, rectus_femoris" in flat
    assert not out.exists()


def test_the_template_of_the_fit_keeps_its_muscle_set_in_the_written_file(tmp_path: Path) -> None:
    iso = tmp_path / "isometric.csv"
    _table(iso, ISOMETRIC, (0.0, 0.5, 1.0), seed=4)
    out = tmp_path / "fitted.yaml"
    res = runner.invoke(app, ["subject", "fit", str(SIX), "--isometric", str(iso), "-o", str(out), "--no-progress"])
    assert res.exit_code == ExitCode.OK, res.output
    data = yaml.safe_load(out.read_text())
    assert data["muscle_set"] == SIX_MUSCLE_LEG.name
    assert set(data["muscles"]) == set(SIX_MUSCLE_LEG.names)
