"""configs/paper-sensitivity.yaml: the paper's sensitivity sweeps, run by the command on the shipped trajectory.

The verdicts are those of ``benchmarks/paper_sensitivity.py`` (the same rules, imported from it), which prints the
README's table from the same 230 strides; if a change to fesgait moves a verdict, this test fails and the README
has to be brought up to date.  The sweeps use all 230 strides; the one statement that needs a limit search
(d_ij before instability) is checked on the first 20 strides to keep the test short (the README's figure comes
from all 230).
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from types import ModuleType

import pytest
from _support import ABLE, ROOT, SHIPPED_TRAJECTORY
from typer.testing import CliRunner

from fesgait.analysis.sensitivity import parse_selector
from fesgait.analysis.sensitivity.limits import LimitCriterion
from fesgait.analysis.sensitivity.sweep import find_limits, sweep_setup
from fesgait.cli.app import app
from fesgait.config.settings import load_settings
from fesgait.config.subject import load_subject
from fesgait.errors import ExitCode
from fesgait.io.trajectory_csv import read_trajectory_csv
from fesgait.signals.prepare import prepare_trajectory

CONFIG = ROOT / "configs" / "paper-sensitivity.yaml"
runner = CliRunner()

AGREES, PARTLY, NO = "agrees", "partly", "does not agree"
#: Verdicts per statement, in the order of benchmarks/paper_sensitivity.py STATEMENTS (the limit statement, 9th,
#: is tested separately below), from its full 230-stride run.
EXPECTED = {
    "defaults": [AGREES, AGREES, AGREES, NO, AGREES, AGREES, PARTLY, AGREES, None, AGREES, AGREES, NO, NO],
    "paper controller": [NO, AGREES, NO, AGREES, NO, AGREES, PARTLY, AGREES, None, NO, AGREES, PARTLY, NO],
}
LABELS = ["baseline", "c_i0-2 -30%", "c_i0-2 +30%", "c_i4 -50%", "c_i3 -90%", "c_i3-4 +50%", "d_ij +80%",
          "body -20%", "body +20%",
          *(f"{seg}.{p} {c}" for seg, ps in (("shank", ("mass_kg", "length_m", "com_from_knee_m", "inertia_kg_m2")),
                                             ("thigh", ("mass_kg", "length_m", "com_from_hip_m", "inertia_kg_m2")))
            for p in ps for c in ("-20%", "+20%")),
          "grf_shift -5%", "grf_shift +5%", "trunk_shift -10%", "trunk_shift +10%"]


@pytest.fixture(scope="module")
def paper() -> ModuleType:
    spec = importlib.util.spec_from_file_location("paper_sensitivity", ROOT / "benchmarks" / "paper_sensitivity.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["paper_sensitivity"] = module
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize(("name", "flags"), [("defaults", []),
                                             ("paper controller", ["--method", "clip", "--grf-point", "shank-end"])])
def test_paper_config_runs_and_gives_the_readme_verdicts(paper: ModuleType, tmp_path: Path, name: str,
                                                         flags: list[str]) -> None:
    out, summ = tmp_path / "p.h5", tmp_path / "p.json"
    res = runner.invoke(app, ["sensitivity", str(ABLE), str(SHIPPED_TRAJECTORY), "--config", str(CONFIG), "-o",
                              str(out), "--summary-json", str(summ), *flags])
    assert res.exit_code == ExitCode.OK, res.output
    assert "29 variation(s) including the baseline x 230 strides = 6,670 stride-runs" in res.output
    doc = json.loads(summ.read_text())
    assert [v["label"] for v in doc["variations"]] == LABELS
    s = load_settings(CONFIG).sensitivity
    run = paper.Run.from_summary(doc, LimitCriterion(s.limit_max_knee_error_rad, s.limit_max_hip_error_rad))
    verdicts = [None if quote.startswith("d_ij can be increased by more") else check(run)[1]
                for quote, _, check in paper.STATEMENTS]
    assert verdicts == EXPECTED[name]


def test_passive_coefficients_can_rise_past_80_percent_before_instability() -> None:
    """The paper: d_ij "can be increased by more than 80% before the simulation becomes unstable"."""
    base = load_settings(CONFIG)
    settings = base.model_copy(update={"sensitivity": base.sensitivity.model_copy(
        update={"limit_max_knee_error_rad": None, "limit_max_hip_error_rad": None})})  # stability alone
    prep = prepare_trajectory(read_trajectory_csv(SHIPPED_TRAJECTORY), settings)
    prep.strides = prep.strides[:20]
    setup, _ = sweep_setup(load_subject(ABLE), prep, settings)
    up = next(x for x in find_limits(setup, [parse_selector("d_ij")], settings) if x.direction == "increase")
    assert up.limit_pct > 80.0 and "unstable" in up.reason
