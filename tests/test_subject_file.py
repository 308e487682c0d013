"""Subject files: the shipped subjects hold the paper's values exactly, and bad files are refused clearly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from _support import ABLE, SCI
from typer.testing import CliRunner

from fesgait.cli.app import app
from fesgait.config.subject import load_subject, parse_subject
from fesgait.errors import ExitCode, InputError

# Tables I-III of Popovic et al. (1999), typed in from the paper; rows c_i0..c_i4 and d_i1..d_i6.
TABLE_II_C = [[61.6, 1.54, -9.24, 0.06, 1.2], [56.45, 368.67, -128.77, 0.04, 1.5],
              [206, 76, -54, 0.05, 1.2], [158.4, 114.84, -52.8, 0.04, 1.5]]
TABLE_II_D = [[9, 0.5, 0.002, 5.02, 50.61, -29.32], [10, 0.6, 0.84, 2.5, 0.05, -14.99]]
TABLE_III_C = [[28, 0.7, -4.2, 0.1, 1.4], [43.2, 282.15, -98.55, 0.3, 1.2],
               [167.37, 61.75, -43.87, 0.05, 1.4], [108, 78.3, -36, 0.06, 1.2]]
TABLE_III_D = [[17, 0.6, 0.005, 5.048, 98.57, -28.56], [16, 0.7, 1.67, 2.51, 0.1, -15.04]]
# Table I: J_c [kg m^2], L [m], d [m], m [kg] for shank and thigh.
TABLE_I = {"able": {"shank": (0.23, 0.51, 0.24, 4.5), "thigh": (0.19, 0.42, 0.18, 8.1)},
           "sci": {"shank": (0.21, 0.54, 0.26, 3.2), "thigh": (0.18, 0.44, 0.19, 7.2)}}


@pytest.mark.parametrize(("path", "key", "c", "d"), [(ABLE, "able", TABLE_II_C, TABLE_II_D),
                                                     (SCI, "sci", TABLE_III_C, TABLE_III_D)])
def test_shipped_subjects_hold_the_papers_values(path: Path, key: str, c: list, d: list) -> None:
    p = load_subject(path).to_leg_params()
    np.testing.assert_array_equal(p.c, np.array(c, float))
    np.testing.assert_array_equal(p.d_knee, np.array(d[0], float))
    np.testing.assert_array_equal(p.d_hip, np.array(d[1], float))
    js, ls, ds, ms = TABLE_I[key]["shank"]
    jt, lt, dt, mt = TABLE_I[key]["thigh"]
    assert (p.shank_inertia_kg_m2, p.shank_length_m, p.shank_com_m, p.shank_mass_kg) == (js, ls, ds, ms)
    assert (p.thigh_inertia_kg_m2, p.thigh_length_m, p.thigh_com_m, p.thigh_mass_kg) == (jt, lt, dt, mt)
    # Neutral angles: phi_K0 = 0.5, phi_H0 = 0 (Results; assumed the same for the SCI subject).
    assert (p.knee_neutral_rad, p.hip_neutral_rad) == (0.5, 0.0)
    # Ranges of motion of the Methods: knee 0..pi/2, hip -pi/4..3pi/8.
    np.testing.assert_allclose([p.knee_min_rad, p.knee_max_rad, p.hip_min_rad, p.hip_max_rad],
                               [0, np.pi / 2, -np.pi / 4, 3 * np.pi / 8])


def _data() -> dict:
    return yaml.safe_load(ABLE.read_text())


def _problems(data: dict) -> list[str]:
    with pytest.raises(InputError) as info:
        parse_subject(data, "subject.yaml")
    return info.value.problems


def test_unknown_key_is_an_error_with_its_path() -> None:
    data = _data()
    data["shank"]["mas_kg"] = 4.5
    problems = _problems(data)
    assert any(p.startswith("shank.mas_kg: unknown key") for p in problems), problems


def test_every_problem_is_reported_at_once() -> None:
    data = _data()
    data["thigh"]["mass_kg"] = 0
    data["shank"]["inertia_kg_m2"] = -0.1
    del data["muscles"]["hip_flexor"]["c_32"]
    data["muscles"]["knee_flexor"]["c_14"] = "high"
    problems = _problems(data)
    paths = {p.split(":")[0] for p in problems}
    assert {"thigh.mass_kg", "shank.inertia_kg_m2", "muscles.hip_flexor.c_32",
            "muscles.knee_flexor.c_14"} <= paths, problems


def test_centre_of_mass_beyond_the_segment_is_rejected() -> None:
    data = _data()
    data["thigh"]["com_from_hip_m"] = 0.5  # length 0.42 m
    problems = _problems(data)
    assert any(p.startswith("thigh:") and "beyond the segment" in p for p in problems), problems


def test_range_of_motion_with_min_not_below_max_is_rejected() -> None:
    data = _data()
    data["range_of_motion"]["hip"] = {"min_deg": 30, "max_deg": 30}
    problems = _problems(data)
    assert any(p.startswith("range_of_motion.hip") and "min_deg" in p for p in problems), problems


def test_coefficient_of_another_muscle_is_an_unknown_key() -> None:
    data = _data()
    data["muscles"]["knee_flexor"]["c_24"] = data["muscles"]["knee_flexor"].pop("c_14")
    problems = _problems(data)
    assert any(p.startswith("muscles.knee_flexor.c_24: unknown key") for p in problems)
    assert any(p.startswith("muscles.knee_flexor.c_14: required key is missing") for p in problems)


def test_duplicate_yaml_key_is_refused(tmp_path: Path) -> None:
    text = ABLE.read_text().replace("  mass_kg: 4.5\n", "  mass_kg: 4.5\n  mass_kg: 5.5\n", 1)
    bad = tmp_path / "dup.yaml"
    bad.write_text(text)
    with pytest.raises(InputError, match="appears twice"):
        load_subject(bad)


def test_validate_command_exit_codes(tmp_path: Path) -> None:
    runner = CliRunner()
    ok = runner.invoke(app, ["validate", str(ABLE), str(SCI)])
    assert ok.exit_code == ExitCode.OK, ok.output
    assert "ok" in ok.output
    data = _data()
    data["thigh"]["mass_kg"] = -8.1
    data["extra"] = 1
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(data))
    res = runner.invoke(app, ["validate", str(bad)])
    assert res.exit_code == ExitCode.BAD_INPUT
    out = res.output
    assert "thigh.mass_kg" in out and "extra: unknown key" in out and "Traceback" not in out


def test_optional_activation_dynamics_and_recruitment_curves() -> None:
    data = _data()
    data["activation_dynamics"] = {"activation_time_constant_s": 0.04, "deactivation_time_constant_s": 0.08}
    curve = {"threshold_pulse_width_us": 60, "saturation_pulse_width_us": 300, "max_current_ma": 80}
    data["stimulation"] = {c: dict(curve) for c in ("knee_flexor", "knee_extensor", "hip_flexor", "hip_extensor")}
    s = parse_subject(data, "subject.yaml")
    assert s.activation_dynamics is not None and s.activation_dynamics.deactivation_time_constant_s == 0.08
    assert s.stimulation is not None and s.stimulation.hip_flexor.saturation_pulse_width_us == 300
    data["stimulation"]["knee_flexor"]["threshold_pulse_width_us"] = 400
    data["activation_dynamics"]["activation_time_constant_s"] = 0
    problems = _problems(data)
    assert any(p.startswith("stimulation.knee_flexor:") and "threshold" in p for p in problems), problems
    assert any(p.startswith("activation_dynamics.activation_time_constant_s") for p in problems), problems
