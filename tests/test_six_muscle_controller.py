"""``fesgait controller`` and the closed-loop ``fesgait replay controller.json`` with six channels: the file's
channel lists, tables, recruitment and schema are the six-muscle set's, the replay drives the six muscles, a damaged
six-channel file is refused naming the field, and a controller of one set is refused on a subject of another; on
the shipped walk (cut to a few strides) and on a real recording."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import jsonschema
import numpy as np
import pytest
from _support import ABLE, CSU_TRIAL, need, short_trajectory_text
from typer.testing import CliRunner

from fesgait.cli.app import app
from fesgait.config.controller_fields import controller_problems
from fesgait.errors import ExitCode
from fesgait.model.muscleset import PAPER_LEG, SIX_MUSCLE_LEG
from fesgait.replay.controller_file import controller_schema

runner = CliRunner()
LABELS = list(SIX_MUSCLE_LEG.labels)


def _ok(argv: list[str]) -> str:
    res = runner.invoke(app, argv)
    assert res.exit_code == ExitCode.OK, res.output
    return res.output


def _six_subject(tmp_path: Path, template: str) -> Path:
    """A six-muscle subject with a stimulation section (recruitment per channel), from ``template``."""
    out = tmp_path / "six.yaml"
    _ok(["subject", "new", "-o", str(out), "--height-m", "1.75", "--mass-kg", "72", "--sex", "male", "--template",
         template])
    return out


def _design(tmp_path: Path, subject: Path, walk: Path, *extra: str) -> Path:
    t = str(tmp_path)
    _ok(["simulate", str(subject), str(walk), "--method", "dp", "-o", f"{t}/six.h5", "--no-progress"])
    _ok(["controller", f"{t}/six.h5", "-o", f"{t}/controller.json", *extra])
    return tmp_path / "controller.json"


def _check_six_channel_file(path: Path) -> dict[str, object]:
    doc = json.loads(path.read_text())
    d = doc["design"]
    assert d["muscle_set"] == SIX_MUSCLE_LEG.describe()
    for name in ("activation_reference", "feedforward", "gains", "capacity"):
        assert d[name]["channels"] == LABELS
    gains = np.asarray(d["gains"]["values"])
    assert gains.shape[1:] == (6, 10)  # per bin: one row per channel, one column per state (4 joint + 6 activations)
    assert d["predictor_model"]["columns"][4:] == [f"activation_{c}" for c in LABELS]
    assert np.asarray(d["predictor_model"]["values"]).shape[1:] == (4, 10)
    # The columns of the biarticular muscles carry gains (the LQR designs on their input columns).
    assert np.abs(gains[:, 4:, :4]).max() > 1e-4
    # The six-muscle schema takes it; the paper leg's refuses it.
    jsonschema.validate(doc, controller_schema(SIX_MUSCLE_LEG))
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(doc, controller_schema(PAPER_LEG))
    assert controller_problems(doc)[1] == []
    return doc  # type: ignore[no-any-return]


def test_a_six_muscle_feedback_controller_is_designed_replayed_and_reported_on_the_shipped_walk(
        tmp_path: Path) -> None:
    walk = tmp_path / "walk.csv"
    walk.write_text(short_trajectory_text(450))
    subject = _six_subject(tmp_path, "six-muscle-able-bodied")
    controller = _design(tmp_path, subject, walk)
    doc = _check_six_channel_file(controller)
    recruitment = doc["stimulator"]["recruitment"]  # type: ignore[index]
    assert list(recruitment) == LABELS and recruitment["HAM"]["saturation_us"] > recruitment["HAM"]["threshold_us"]
    t = str(tmp_path)
    out = _ok(["replay", str(controller), str(subject), str(walk), "--method", "dp", "-o", f"{t}/loop.h5",
               "--summary-json", f"{t}/loop.json"])
    assert "closed loop (feedback" in out
    with h5py.File(tmp_path / "loop.h5") as f:
        sent, act = f["excitation"][()], f["activation"][()]
    assert sent.shape[1] == 6 and act.shape[1] == 6
    assert np.nanmax(sent[:, 4]) > 0.05  # the hamstrings are stimulated in closed loop
    # The stimulator's ramps hold on every channel: no level rises faster than 10 /s (0.4 per 40 ms frame).
    frames = sent[::4]
    assert np.nanmax(np.diff(frames, axis=0)) <= 0.4 + 1e-9
    summary = json.loads((tmp_path / "loop.json").read_text())
    assert 0.0 <= summary["on_track_fraction"] <= 1.0
    # The charge sent, per channel, from each channel's recruitment curve.
    charge = summary["charge_per_stride_uc"]
    assert list(charge) == list(SIX_MUSCLE_LEG.names) and charge["hamstrings"] > 0
    # The report draws the controller figure with a panel per channel.
    _ok(["report", f"{t}/loop.h5", "-o", f"{t}/report"])
    assert (tmp_path / "report" / "controller.png").exists()


def test_a_six_muscle_pd_controller_runs_and_rules_are_refused_for_want_of_pairs(tmp_path: Path) -> None:
    walk = tmp_path / "walk.csv"
    walk.write_text(short_trajectory_text(300))
    subject = _six_subject(tmp_path, "six-muscle-able-bodied")
    t = str(tmp_path)
    _ok(["simulate", str(subject), str(walk), "--method", "dp", "-o", f"{t}/six.h5", "--no-progress"])
    res = runner.invoke(app, ["controller", f"{t}/six.h5", "--kind", "rules", "-o", f"{t}/rules.json"])
    assert res.exit_code == ExitCode.BAD_INPUT
    assert "controller kind rules needs one flexor and one extensor per joint" in res.output
    assert "hamstrings, rectus_femoris span two joints" in res.output and "--kind feedback" in res.output
    assert not (tmp_path / "rules.json").exists()
    _ok(["controller", f"{t}/six.h5", "--kind", "pd", "-o", f"{t}/pd.json"])
    pd = json.loads((tmp_path / "pd.json").read_text())
    assert list(pd["design"]["channels"]) == LABELS and pd["design"]["muscle_set"] == SIX_MUSCLE_LEG.describe()
    # Hamstrings: a knee flexor (gain -kp on the knee angle) and a hip extensor (+kp on the hip angle).
    kp = pd["design"]["kp_per_rad"]
    assert pd["design"]["channels"]["HAM"]["gains"]["knee_rad"]["values"][0] == pytest.approx(-kp)
    assert pd["design"]["channels"]["HAM"]["gains"]["hip_rad"]["values"][0] == pytest.approx(kp)
    jsonschema.validate(pd, controller_schema(SIX_MUSCLE_LEG))
    _ok(["replay", f"{t}/pd.json", str(subject), str(walk), "--method", "dp", "-o", f"{t}/loop.h5"])
    with h5py.File(tmp_path / "loop.h5") as f:
        assert f["excitation"].shape[1] == 6


@pytest.fixture(scope="module")
def six_controller(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path]:
    tmp = tmp_path_factory.mktemp("six-controller")
    walk = tmp / "walk.csv"
    walk.write_text(short_trajectory_text(300))
    subject = _six_subject(tmp, "six-muscle-able-bodied")
    return _design(tmp, subject, walk, "--no-choose"), subject, walk


def _damaged(tmp_path: Path, source: Path, edit: object) -> Path:
    doc = json.loads(source.read_text())
    edit(doc)  # type: ignore[operator]
    out = tmp_path / "damaged.json"
    out.write_text(json.dumps(doc))
    return out


@pytest.mark.parametrize(("edit", "field"), [
    (lambda d: d["design"]["gains"]["values"][3][5].pop(), "design.gains.values[3][5]"),
    (lambda d: d["design"]["feedforward"]["values"][2].pop(), "design.feedforward.values[2]"),
    (lambda d: d["design"]["capacity"]["channels"].__setitem__(5, "XX"), "design.capacity.channels"),
    (lambda d: d["stimulator"]["recruitment"].pop("RF"), "stimulator.recruitment.RF"),
    (lambda d: d["design"]["predictor_model"]["columns"].pop(), "design.predictor_model.columns"),
    # A relabelled muscle: the recruitment's keys are checked against the set the file records.
    (lambda d: d["design"]["muscle_set"]["muscles"][4].__setitem__("label", "H"),
     "stimulator.recruitment.HAM: unknown key"),
    (lambda d: d["design"]["muscle_set"].__setitem__("muscles", "six"), "design.muscle_set"),
])
def test_a_damaged_six_channel_controller_file_is_refused_naming_the_field(
        tmp_path: Path, six_controller: tuple[Path, Path, Path], edit: object, field: str) -> None:
    controller, subject, walk = six_controller
    damaged = _damaged(tmp_path, controller, edit)
    res = runner.invoke(app, ["replay", str(damaged), str(subject), str(walk), "--method", "dp", "-o",
                              str(tmp_path / "loop.h5")])
    assert res.exit_code == ExitCode.BAD_INPUT, res.output
    assert field in res.output and str(damaged) in res.output
    assert not (tmp_path / "loop.h5").exists()


def test_a_controller_of_one_muscle_set_is_refused_on_a_subject_of_another(
        tmp_path: Path, six_controller: tuple[Path, Path, Path]) -> None:
    controller, _, walk = six_controller
    res = runner.invoke(app, ["replay", str(controller), str(ABLE), str(walk), "-o", str(tmp_path / "loop.h5")])
    assert res.exit_code == ExitCode.BAD_INPUT
    assert "muscle set paper-leg (channels KF, KE, HF, HE)" in res.output
    assert "designed for six-muscle-leg (channels KF, KE, HF, HE, HAM, RF" in res.output
    assert not (tmp_path / "loop.h5").exists()
    # And the paper leg's controller on a six-muscle subject.
    t = str(tmp_path)
    _ok(["simulate", str(ABLE), str(walk), "-o", f"{t}/four.h5", "--no-progress"])
    _ok(["controller", f"{t}/four.h5", "--no-choose", "-o", f"{t}/four.json"])
    res = runner.invoke(app, ["replay", f"{t}/four.json", str(six_controller[1]), str(walk), "--method", "dp", "-o",
                              f"{t}/loop.h5"])
    assert res.exit_code == ExitCode.BAD_INPUT
    assert "muscle set six-muscle-leg" in res.output and "designed for paper-leg" in res.output
    assert not (tmp_path / "loop.h5").exists()


def test_a_six_muscle_controller_on_a_real_recording(tmp_path: Path) -> None:
    trial = tmp_path / "csu.csv"
    _ok(["import", str(need(CSU_TRIAL)), "--side", "right", "-o", str(trial)])
    subject = _six_subject(tmp_path, "six-muscle-sci-t10")
    controller = _design(tmp_path, subject, trial, "--no-choose")
    _check_six_channel_file(controller)
    t = str(tmp_path)
    _ok(["replay", str(controller), str(subject), str(trial), "--method", "dp", "-o", f"{t}/loop.h5",
         "--summary-json", f"{t}/loop.json"])
    with h5py.File(tmp_path / "loop.h5") as f:
        sent = f["excitation"][()]
    assert sent.shape[1] == 6 and np.nanmax(sent[:, 4:]) > 0.01
    assert json.loads((tmp_path / "loop.json").read_text())["strides_total"] >= 2


def _joint_torques(u: np.ndarray, capacity: np.ndarray) -> np.ndarray:
    """``(2, B)`` knee and hip torques of levels ``u`` ``(6, B)`` with the six-muscle set's constant arm factors."""
    return np.stack([sum(m.moment_arm(j) * capacity[k] * u[k] for k, m in enumerate(SIX_MUSCLE_LEG.muscles))
                     for j in SIX_MUSCLE_LEG.joints])


def test_the_feedback_allocation_of_six_channels_keeps_each_joints_torque_without_negative_levels() -> None:
    from fesgait.control.closedloop.feedback import allocate

    assert SIX_MUSCLE_LEG.single_joint_pairs() == ((0, 1), (2, 3)) and PAPER_LEG.single_joint_pairs() == ((0, 1),
                                                                                                         (2, 3))
    rng = np.random.default_rng(3)
    w = rng.uniform(-0.2, 0.2, (6, 200))
    capacity = rng.uniform(20.0, 80.0, (6, 200))
    u = allocate(w, capacity, SIX_MUSCLE_LEG)
    assert u.min() >= 0.0 and u.max() <= 1.0 and np.all(u[4:][w[4:] < 0] == 0.0)
    # Small levels: nothing reaches 1, so each joint's net torque is kept exactly (to rounding).
    np.testing.assert_allclose(_joint_torques(u, capacity), _joint_torques(w, capacity), rtol=1e-12, atol=1e-9)
    # Non-negative levels are left as they are (co-contraction kept).
    ok = np.abs(w)
    np.testing.assert_array_equal(allocate(ok, capacity, SIX_MUSCLE_LEG), ok)


def test_the_learning_correction_of_six_channels_goes_to_the_single_joint_pairs() -> None:
    from fesgait.control.closedloop.learning import LearningPolicy

    class _Design:
        muscles = SIX_MUSCLE_LEG
        capacity_nm = np.full((5, 6), 50.0)

    policy = LearningPolicy.__new__(LearningPolicy)
    policy.design = _Design()  # type: ignore[assignment]
    corr = np.zeros((1, 5, 2))
    corr[0, :, 0], corr[0, :, 1] = 5.0, -10.0  # knee flexion, hip extension [N m]
    levels = policy._levels_of(corr)
    np.testing.assert_allclose(levels[0, :, 0], 0.1)  # knee flexor
    np.testing.assert_allclose(levels[0, :, 3], 0.2)  # hip extensor
    assert not levels[0, :, [1, 2, 4, 5]].any()
