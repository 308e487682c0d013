"""A controller that follows the muscles' fitness (``fesgait controller --follow-fitness SUBJECT.yaml``): its
estimate against the plant's own fitness, what it buys in a fatigue session, and the checks on its file fields."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import pytest
from _support import SCI, SHIPPED_TRAJECTORY, SUBJECTS, short_trajectory_text
from typer.testing import CliRunner

from fesgait.cli.app import app
from fesgait.config.settings import load_settings
from fesgait.control.closedloop import feedback
from fesgait.control.closedloop.fitness_follow import FitnessEstimate, FitnessModel
from fesgait.control.closedloop.plant import DEFAULT_ACTIVATION, run_closed_loop
from fesgait.control.closedloop.policy import Measurement
from fesgait.control.closedloop.sensors import SensorModel
from fesgait.control.closedloop.stimulator import Stimulator
from fesgait.control.loop import TrackingProblem, TrackingResult
from fesgait.control.methods import run_controller
from fesgait.errors import ExitCode
from fesgait.jobs import load_inputs
from fesgait.model.fatigue import FatigueParams
from fesgait.replay.closedloop import previous_strides_s, stance_mask, verdicts
from fesgait.replay.closedloop_runs import run_fatigue_session
from fesgait.replay.controller_file import controller_schema
from fesgait.signals.batch import build_tracking_problem
from fesgait.signals.prepare import PreparedTrajectory
from fesgait.simulation import controller_settings

runner = CliRunner()
SCI_FATIGUE = SUBJECTS / "sci-t10-fatigue.yaml"
#: The paralysed-muscle model of subjects/sci-t10-fatigue.yaml.
PARALYSED = FatigueParams(np.full(4, 0.2), np.full(4, 23.0), np.full(4, 127.0), np.ones(4))


class Levels:
    """A policy that sends a fixed sequence of levels, one row per frame (channels x batch)."""

    def __init__(self, rows: np.ndarray) -> None:
        self.rows, self.k = rows, 0

    def reset(self, n_batch: int) -> None:
        self.k = 0

    def __call__(self, m: Measurement) -> np.ndarray:
        row = self.rows[min(self.k, len(self.rows) - 1)]
        self.k += 1
        return np.asarray(row.T)


@pytest.fixture(scope="module")
def sci_strides():
    settings = load_settings(None, {})
    inputs = load_inputs(SCI, SHIPPED_TRAJECTORY, settings)
    params = inputs.subject.to_leg_params()
    return settings, inputs.prepared, params


def test_the_estimate_is_the_plants_fitness_on_a_known_level_sequence(sci_strides) -> None:
    """The levels the stimulator sent over three strides (random levels, its ramps applied), run through the
    controller's estimate (FF1) with the plant's model: the estimated fitness equals the plant's own fitness at
    every frame within 1e-9 (the same recurrence, F2 on the same activations; only the rounding differs)."""
    settings, prep, params = sci_strides
    problem = build_tracking_problem(prep, prep.strides[:3], params, "cop", settings.solver.floor_y_m)
    frame = 4
    n_frames = -(-(problem.z1.shape[0] - 2) // frame)
    rng = np.random.default_rng(3)
    rows = rng.uniform(0.0, 1.0, (n_frames, 4, problem.n_batch))
    stance = stance_mask(prep, problem.z1.shape[0])[:, :3]
    run = run_closed_loop(params, problem, Levels(rows), stance, 1.2, SensorModel(0.0, 10.0 * frame), Stimulator(),
                          DEFAULT_ACTIVATION, fatigue=PARALYSED, initial_fitness=0.9)
    assert run.fitness is not None
    est = FitnessEstimate(FitnessModel(PARALYSED, 0.9), 0.08, 0.12, 0.01, run.levels[0], np.full((4, 3), 0.9))
    n_ok = int(problem.n_steps.min()) // frame
    for m in range(n_ok):
        np.testing.assert_allclose(est.fitness, run.fitness[m * frame], rtol=0, atol=1e-9)
        est.advance(run.levels[m], frame)
    # Over the stride (1.2 s at random levels) the fitness fell by about 0.02, far beyond the tolerance.
    assert float(run.fitness[n_ok * frame].max()) < 0.89


def test_the_levels_sent_are_the_fresh_levels_over_the_estimated_fitness() -> None:
    """(FF2): a fresh-muscle level over the estimated fitness, clipped to [0, 1]; a floor of 0 does not divide by
    0."""
    model = FitnessModel(FatigueParams(np.zeros(4), np.full(4, 20.0), np.full(4, 100.0), np.ones(4)))
    est = FitnessEstimate(model, 0.08, 0.12, 0.01, np.zeros((4, 1)), np.array([[0.5], [0.8], [1.0], [0.0]]))
    np.testing.assert_allclose(est.levels(np.full((4, 1), 0.4)).ravel(), [0.8, 0.5, 0.4, 1.0])
    # The delivered fresh-muscle activation mu a: at a held level of 1 it tends to the fitness, not to 1.
    out = est.advance(np.ones((4, 1)), 200)
    assert np.all(out[-1].ravel() <= est.fitness.ravel() + 1e-12)


@dataclass(frozen=True)
class Designed:
    """The first strides of the SCI T10 walk, their fresh-muscle optimum and the feedback controller designed from
    it (40 ms delay and frames, the stimulator's ramps)."""

    prep: PreparedTrajectory
    problem: TrackingProblem
    result: TrackingResult
    stim: Stimulator
    design: feedback.FeedbackDesign


@pytest.fixture(scope="module")
def designed(sci_strides) -> Callable[[int], Designed]:
    """:class:`Designed` of the first ``n_strides`` strides (made once per count)."""
    settings, prep0, params = sci_strides
    subject = load_inputs(SCI, SHIPPED_TRAJECTORY, settings).subject
    made: dict[int, Designed] = {}

    def make(n_strides: int) -> Designed:
        if n_strides not in made:
            prep = replace(prep0, strides=prep0.strides[:n_strides])
            problem = build_tracking_problem(prep, prep.strides, params, "cop", settings.solver.floor_y_m)
            result = run_controller(params, problem, controller_settings(settings, subject))
            stim = Stimulator()
            design = feedback.design(problem, result, params, delay_ms=40.0, frame_ms=40.0,
                                     activation=DEFAULT_ACTIVATION, ramp_rise_per_s=stim.rise_per_s,
                                     ramp_fall_per_s=stim.fall_per_s)
            made[n_strides] = Designed(prep, problem, result, stim, design)
        return made[n_strides]

    return make


def _session(sci_strides, designed: Callable[[int], Designed], n_strides: int, follow: bool) -> int:
    """Strides on track in a closed-loop SCI T10 session whose muscles start it tired (fitness 0.7 at a floor of
    0.7, so the fitness stays at 0.7 while stimulated): feedback at 40 ms delay and frames, the stimulator's ramps,
    designed from the fresh-muscle optimum of the same strides; with or without following the fitness."""
    settings, _, params = sci_strides
    d = designed(n_strides)
    prep, problem, result, stim, design = d.prep, d.problem, d.result, d.stim, d.design
    tired = replace(PARALYSED, min_fitness=np.full(4, 0.7))
    if follow:
        design = replace(design, follow_fitness=FitnessModel(tired, 0.7))
    runs = run_fatigue_session(params, prep, problem, "cop", settings.solver.floor_y_m, design.policy,
                               design.stride_s, SensorModel(40.0, 40.0), stim, DEFAULT_ACTIVATION, tired, 0.7,
                               np.clip(result.activation[0], 0.0, 1.0),
                               previous_strides_s(prep, problem, design.stride_s),
                               stance_mask(prep, problem.z1.shape[0]), continuous=True)
    assert runs.fitness is not None and abs(float(np.nanmin(runs.fitness)) - 0.7) < 1e-9
    return int(verdicts(params, problem, runs.result, settings).within(15.0).sum())


def test_following_the_fitness_holds_more_strides_of_a_tired_session(sci_strides, designed) -> None:
    """Measured: 0 of 20 strides on track without following, 6 with it.  Without the scaling both runs would be
    the same; inverted (levels times the fitness) the muscles would give 0.49 of the fresh torque instead of
    0.7, fewer strides than without."""
    without = _session(sci_strides, designed, 20, follow=False)
    with_following = _session(sci_strides, designed, 20, follow=True)
    assert with_following >= without + 3, (without, with_following)


@pytest.fixture(scope="module")
def made(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """simulate --no-fatigue of three strides of the SCI T10 fatigue subject, and a feedback controller that
    follows its fitness."""
    d = tmp_path_factory.mktemp("follow")
    traj = d / "t.csv"
    traj.write_text(short_trajectory_text(400))
    res = runner.invoke(app, ["simulate", str(SCI_FATIGUE), str(traj), "--no-fatigue", "-o", str(d / "s.h5"),
                              "--no-progress"])
    assert res.exit_code == ExitCode.OK, res.output
    ctl = d / "c.json"
    res = runner.invoke(app, ["controller", str(d / "s.h5"), "-o", str(ctl), "--no-choose", "--follow-fitness",
                              str(SCI_FATIGUE)])
    assert res.exit_code == ExitCode.OK, res.output
    return {"dir": d, "traj": traj, "h5": d / "s.h5", "ctl": ctl}


def test_the_file_records_the_fatigue_model_it_follows(made: dict[str, Path]) -> None:
    doc = json.loads(made["ctl"].read_text())
    ff = doc["design"]["follow_fitness"]
    assert ff["channels"] == ["KF", "KE", "HF", "HE"]
    assert ff["min_fitness"] == [0.2] * 4 and ff["fatigue_time_constant_s"] == [23.0] * 4
    assert ff["recovery_time_constant_s"] == [127.0] * 4 and ff["initial_fitness"] == 1.0
    assert len(doc["provenance"]["follow_fitness_subject_sha256"]) == 64
    jsonschema.validate(doc, controller_schema())
    back = feedback.FeedbackDesign.from_dict(doc["design"])
    assert back.follow_fitness is not None
    np.testing.assert_array_equal(back.follow_fitness.params.fatigue_time_constant_s, np.full(4, 23.0))
    # Without --follow-fitness: levels for fresh muscle; with a subject that has no fatigue section, with another
    # design than feedback, or from a result that ran a fatigue session (its levels already rise as the muscles
    # tire): refused, nothing written.
    plain = made["dir"] / "plain.json"
    res = runner.invoke(app, ["controller", str(made["h5"]), "-o", str(plain), "--no-choose"])
    assert res.exit_code == ExitCode.OK, res.output
    assert "follow_fitness" not in json.loads(plain.read_text())["design"]
    res = runner.invoke(app, ["controller", str(made["h5"]), "-o", str(made["dir"] / "x.json"), "--no-choose",
                              "--follow-fitness", str(SCI)])
    assert res.exit_code == ExitCode.BAD_INPUT and "no fatigue section" in " ".join(res.output.split())
    assert not (made["dir"] / "x.json").exists()
    res = runner.invoke(app, ["controller", str(made["h5"]), "-o", str(made["dir"] / "x.json"), "--kind", "pd",
                              "--follow-fitness", str(SCI_FATIGUE)])
    assert res.exit_code == ExitCode.BAD_INPUT and "feedback design" in " ".join(res.output.split())
    tired = made["dir"] / "tired.h5"
    res = runner.invoke(app, ["simulate", str(SCI_FATIGUE), str(made["traj"]), "-o", str(tired), "--no-progress"])
    assert res.exit_code == ExitCode.OK, res.output
    res = runner.invoke(app, ["controller", str(tired), "-o", str(made["dir"] / "x.json"), "--no-choose",
                              "--follow-fitness", str(SCI_FATIGUE)])
    text = " ".join(res.output.split())
    assert res.exit_code == ExitCode.BAD_INPUT and "fatigue session" in text and "--no-fatigue" in text, text
    assert not (made["dir"] / "x.json").exists()


def _set(doc: dict[str, Any], key: str, value: Any) -> None:
    doc["design"]["follow_fitness"][key] = value


CASES = {
    "floor 1": ("min_fitness", [1.0, 0.2, 0.2, 0.2], "design.follow_fitness.min_fitness[0]", "less than 1"),
    "negative T_fat": ("fatigue_time_constant_s", [23.0, -1.0, 23.0, 23.0],
                       "design.follow_fitness.fatigue_time_constant_s[1]", "greater than 0"),
    "NaN T_rec": ("recovery_time_constant_s", [127.0, 127.0, float("nan"), 127.0],
                  "design.follow_fitness.recovery_time_constant_s[2]", "finite"),
    "three floors": ("min_fitness", [0.2, 0.2, 0.2], "design.follow_fitness.min_fitness", "at least 4"),
    "initial fitness 2": ("initial_fitness", 2.0, "design.follow_fitness.initial_fitness", "less than or equal"),
    "channels swapped": ("channels", ["KE", "KF", "HF", "HE"], "design.follow_fitness.channels", "expected"),
    "text frequency factor": ("frequency_factor", ["1", 1.0, 1.0, 1.0],
                              "design.follow_fitness.frequency_factor[0]", "number"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_bad_follow_fitness_field_is_refused_naming_it(made: dict[str, Path], tmp_path: Path, case: str) -> None:
    key, value, field, says = CASES[case]
    doc = json.loads(made["ctl"].read_text())
    _set(doc, key, value)
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(doc))
    summary = tmp_path / "summary.json"
    res = runner.invoke(app, ["replay", str(path), str(SCI_FATIGUE), str(made["traj"]), "--summary-json",
                              str(summary)])
    text = " ".join(res.output.split())
    assert res.exit_code == ExitCode.BAD_INPUT, res.output
    assert "Traceback" not in res.output and str(path) in text and field in text and says in text, text
    assert not summary.exists()


def test_a_replay_on_other_fatigue_parameters_warns(made: dict[str, Path], tmp_path: Path) -> None:
    """The controller's model is the file's, not the replay subject's: a subject whose muscles tire otherwise is
    replayed (the question of a wrong model), with a warning naming what differs."""
    doc = json.loads(made["ctl"].read_text())
    _set(doc, "fatigue_time_constant_s", [16.1] * 4)
    path = tmp_path / "short-tfat.json"
    path.write_text(json.dumps(doc))
    res = runner.invoke(app, ["replay", str(path), str(SCI_FATIGUE), str(made["traj"]), "--summary-json",
                              str(tmp_path / "s.json")])
    assert res.exit_code == ExitCode.OK, res.output
    text = " ".join(res.output.split())
    assert "fatigue_time_constant_s" in text and "drifts" in text, text
    assert "follows the muscles' fitness" in text and "T_fat 16.1 s" in text, text
    mismatch = json.loads((tmp_path / "s.json").read_text())["design_mismatch"]
    assert any("follow_fitness" in w for w in mismatch)


def test_a_restarted_session_hands_on_the_estimate_where_each_stride_ended(sci_strides, designed) -> None:
    """Restarted strides, each its own run: the estimate handed to the next stride is the policy's at the stride's
    last sample, not after the last frame, which runs up to a frame past it.  Measured: within 0.0017-0.009 of the
    plant's fitness over strides 2-6 (the estimate starts each stride from the design's activation, the plant from
    the optimum's), against 0.005-0.024 when the last frame's estimate was handed on; T_fat 5 s, so that the
    fitness falls by more than 0.1 in six strides."""
    settings, _, params = sci_strides
    d = designed(6)
    prep, problem, result, stim, design = d.prep, d.problem, d.result, d.stim, d.design
    fast = replace(PARALYSED, fatigue_time_constant_s=np.full(4, 5.0))
    design = replace(design, follow_fitness=FitnessModel(fast, 1.0))
    made: list[feedback.FeedbackPolicy] = []

    def make() -> feedback.FeedbackPolicy:
        made.append(design.policy())
        return made[-1]

    runs = run_fatigue_session(params, prep, problem, "cop", settings.solver.floor_y_m, make, design.stride_s,
                               SensorModel(40.0, 40.0), stim, DEFAULT_ACTIVATION, fast, 1.0,
                               np.clip(result.activation[0], 0.0, 1.0),
                               previous_strides_s(prep, problem, design.stride_s),
                               stance_mask(prep, problem.z1.shape[0]), continuous=False)
    assert runs.fitness is not None and len(made) == 6
    for b in range(1, 6):
        handed = np.asarray(made[b].start_fitness, float).ravel()
        np.testing.assert_allclose(handed, runs.fitness[0, :, b], rtol=0, atol=0.012)
    assert float(runs.fitness[0, :, 5].min()) < 0.9
