"""The carried session's guesses (``fesgait/control/fatigue_guess.py``): the tangent (C2), the nearest solved stride
of the same inputs, and the session they solve against the fixed point of single-stride solves, on the shipped walk
and on a real trial that fails from its first stride even with fresh muscles."""

from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from _support import SHIPPED_TRAJECTORY, SUBJECTS, short_trajectory_text
from typer.testing import CliRunner

import fesgait.session
from fesgait.cli.app import app
from fesgait.config.settings import Settings
from fesgait.config.subject import load_subject
from fesgait.control.fatigue_carried import solve_carried_session
from fesgait.control.fatigue_guess import FULL_SEARCH, StrideSamples, stride_tangent
from fesgait.control.fatigue_session import solve_session
from fesgait.control.loop import CarriedFatigue, ControllerSettings
from fesgait.control.methods import run_controller
from fesgait.io.trajectory_csv import read_trajectory_csv
from fesgait.model.fatigue import channel_params, fitness_transition
from fesgait.signals.batch import build_tracking_problem
from fesgait.signals.prepare import PreparedTrajectory, prepare_trajectory
from fesgait.signals.session import repeat_session
from fesgait.simulation import SimulationResult, simulate

runner = CliRunner()
SCI_FATIGUE = SUBJECTS / "sci-t10-fatigue.yaml"
OVERGROUND = Path("../shared/data/real/opensim-c3d/walking5.c3d")
#: Two solutions of one session, each with every stride's start within the solver's tolerance (1e-4) of what the
#: stride before it produced, differ by how those residuals propagate through the session: 1e-3 (as in
#: tests/test_fatigue.py against the sequential session).
FITNESS_ATOL = 1e-3


def _held_torque_end(activation: np.ndarray, fitness: np.ndarray, start: np.ndarray, n: int, step_s: float,
                     fp) -> np.ndarray:  # type: ignore[no-untyped-def]
    """A stride's end fitness from ``start`` with each activation strictly between 0 and 1 answering the fitness
    as a held torque needs (``a mu`` of the solve held) and the others held: the map whose derivative (C2) is."""
    mu = start.copy()
    cols = channel_params(fp)
    for j in range(n):
        a = activation[j]
        free = (a > 1e-9) & (a < 1.0 - 1e-9)
        a_new = np.where(free, a * fitness[j] / mu, a)
        alpha, beta = fitness_transition(a_new[:, None], np.asarray(step_s), cols)
        mu = alpha[:, 0] * mu + beta[:, 0]
    return mu


def test_the_tangent_is_the_derivative_of_the_stride_with_held_torques_and_exact_when_saturated() -> None:
    prep = prepare_trajectory(read_trajectory_csv(SHIPPED_TRAJECTORY), Settings())
    prep = replace(prep, strides=prep.strides[:4])
    subject = load_subject(SCI_FATIGUE)
    params = subject.to_leg_params()
    assert subject.fatigue is not None
    fp = subject.fatigue.to_params()
    problem = build_tracking_problem(prep, prep.strides, params, "cop")
    start = np.array([[0.9, 0.5, 0.3, 0.25], [0.95, 0.6, 0.35, 0.3], [0.9, 0.55, 0.4, 0.3], [0.99, 0.8, 0.5, 0.4]])
    res = run_controller(params, replace(problem, fatigue=CarriedFatigue(fp, start)), ControllerSettings())
    assert res.fitness is not None
    n_steps = np.asarray(problem.n_steps)
    tangent = stride_tangent(res, n_steps, problem.step_s, fp)
    act = np.nan_to_num(res.activation, nan=0.0)
    for b in range(4):
        n = int(n_steps[b])
        eps = 1e-6
        for c in range(4):
            hi, lo = start[:, b].copy(), start[:, b].copy()
            hi[c] += eps
            lo[c] -= eps
            d = (_held_torque_end(act[:, :, b], res.fitness[:, :, b], hi, n, problem.step_s, fp)
                 - _held_torque_end(act[:, :, b], res.fitness[:, :, b], lo, n, problem.step_s, fp)) / (2 * eps)
            # (C2) is diagonal (each muscle's activation answers its own fitness) and first order in the step in
            # the activation's effect over a step (measured: at most 1.1e-6 from the central difference of the
            # stride it linearises, over 0.96-0.99): 1e-5.
            assert tangent[c, b] == pytest.approx(d[c], abs=1e-5)
    # A muscle saturated (or at rest) at every step of a stride: the fixed-activation decay, exact.
    sat = replace(res, activation=np.where(np.isnan(res.activation), np.nan, np.round(res.activation)))
    decay = np.prod(fitness_transition(np.nan_to_num(sat.activation, nan=0.0)[:int(n_steps[0]), :, 0],
                                       np.asarray(problem.step_s), fp)[0], axis=0)
    np.testing.assert_allclose(stride_tangent(sat, n_steps, problem.step_s, fp)[:, 0], decay, rtol=1e-12)


def test_the_nearest_sample_of_the_same_inputs_gives_the_end_and_a_guess_within_snap_takes_its_start() -> None:
    rng = np.random.default_rng(3)
    samples = StrideSamples(4)
    count = 3 * FULL_SEARCH  # beyond a full search: the band of the first row is searched
    starts = rng.uniform(0.3, 1.0, (4, count))
    ends = starts - 0.01
    slopes = rng.uniform(0.9, 1.0, (4, count))
    labels = np.where(np.arange(count) % 3 == 0, 1, 0)
    samples.add(labels, starts, ends, slopes, None)
    for _ in range(50):
        guess = rng.uniform(0.3, 1.0, 4)
        mine = np.flatnonzero(labels == 0)
        j = mine[np.argmin(np.abs(starts[:, mine] - guess[:, None]).max(axis=0))]
        hint = starts[:, rng.choice(mine)]  # any sample's start bounds the search, as the stride's own does
        for at, end, snapped in (samples.end(0, guess, 0.0), samples.end(0, guess, 0.0, hint)):
            assert not snapped
            np.testing.assert_array_equal(at, guess)
            np.testing.assert_allclose(end, ends[:, j] + slopes[:, j] * (guess - starts[:, j]), rtol=0, atol=1e-15)
    # The nearest sample at the band's edge: above the guess on the first row by exactly its distance, with a
    # sample between them on the first row that is far on the others, and others far away (a band search).
    edge = StrideSamples(4)
    far = np.vstack([np.linspace(0.9, 1.0, FULL_SEARCH + 1), np.full((3, FULL_SEARCH + 1), 0.9)])
    near = np.array([[0.5, 0.4995], [0.5, 0.9], [0.5, 0.9], [0.5, 0.9]])
    both = np.hstack([near, far])
    slope = 0.5 + 0.4 * both  # each sample its own end and slope, so that the one taken shows
    edge.add(np.zeros(both.shape[1], np.int64), both, 0.9 * both, slope, None)
    guess = np.array([0.499, 0.5, 0.5, 0.5])
    for hint in (None, near[:, 0]):
        _, end, _ = edge.end(0, guess, 0.0, hint)
        np.testing.assert_allclose(end, 0.9 * near[:, 0] + slope[:, 0] * (guess - near[:, 0]), rtol=0, atol=1e-15)
    # Within the snap distance: the sample's own start and end.
    guess = starts[:, 4] + 2e-5
    at, end, snapped = samples.end(int(labels[4]), guess, 5e-5)
    assert snapped
    np.testing.assert_array_equal(at, starts[:, 4])
    np.testing.assert_array_equal(end, ends[:, 4])



@pytest.mark.parametrize("rows", [4, 8])
def test_the_nearest_sample_is_the_first_of_the_equally_near_over_adds_duplicates_and_every_search(rows: int) -> None:
    # Against the definition by brute force: the sample of the label whose start is nearest (the largest difference
    # over the rows); of those equally near, the one whose first row is lowest, then the first added.  Starts on a
    # coarse grid make ties and duplicates common; groups small and large take each search.
    rng = np.random.default_rng(7)
    samples = StrideSamples(rows)
    labels = np.zeros(0, np.int64)
    starts, ends, slopes, crosses = (np.zeros((r, 0)) for r in (rows, rows, rows, 4))
    for size in (3, 5, 2 * FULL_SEARCH, 4 * FULL_SEARCH, 7):
        lab = rng.integers(0, 2, size) if size > 8 else np.full(size, 2)
        new = np.round(rng.uniform(0.3, 1.0, (rows, size)), 1)
        new[:, :2] = 1.0
        parts = (new, rng.uniform(0.3, 1.0, (rows, size)), rng.uniform(0.5, 1.0, (rows, size)),
                 rng.uniform(-0.1, 0.1, (4, size)))
        samples.add(lab, *parts[:3], parts[3] if rows > 4 else None)
        labels = np.concatenate([labels, lab])
        starts, ends, slopes, crosses = (np.hstack([a, b]) for a, b in zip((starts, ends, slopes, crosses), parts,
                                                                           strict=True))
        for _ in range(60):
            label = int(rng.choice(np.unique(labels)))
            mine = np.flatnonzero(labels == label)
            guess = np.round(rng.uniform(0.3, 1.0, rows), int(rng.integers(1, 3)))
            dist = np.abs(starts[:, mine] - guess[:, None]).max(axis=0)
            near = mine[dist == dist.min()]
            j = near[np.lexsort((near, starts[0, near]))[0]]
            want = ends[:, j] + slopes[:, j] * (guess - starts[:, j])
            if rows > 4:
                want[:4] += crosses[:, j] * (guess[4:] - starts[4:, j])
            hint = starts[:, rng.choice(mine)]
            for at, end, snapped in (samples.end(label, guess, 0.0), samples.end(label, guess, 0.0, hint)):
                assert snapped == (dist.min() == 0.0)
                np.testing.assert_array_equal(end, ends[:, j] if snapped else want)
                np.testing.assert_array_equal(at, starts[:, j] if snapped else guess)


def _long(prep: PreparedTrajectory, n_strides: int) -> PreparedTrajectory:
    """``prep`` walked again and again without rest, cut to its first ``n_strides`` strides."""
    session = repeat_session(prep, math.ceil(n_strides / len(prep.strides)), 0.0)
    keep = session.strides[n_strides - 1].stop + 2
    return replace(session, time_s=session.time_s[:keep], signals={k: v[:keep] for k, v in session.signals.items()},
                   valid=session.valid[:keep], strides=session.strides[:n_strides],
                   heel_strikes=session.heel_strikes[session.heel_strikes < keep],
                   toe_offs=session.toe_offs[session.toe_offs < keep],
                   dropped=[(s, w) for s, w in session.dropped if s.stop < keep],
                   emg={k: v[:keep] for k, v in session.emg.items()},
                   trial=None if session.trial is None else session.trial[:keep])


def _both(prep: PreparedTrajectory) -> tuple[SimulationResult, SimulationResult]:
    """The session solved by the carried solver and by the fixed point of single-stride solves."""
    subject = load_subject(SCI_FATIGUE)
    carried = simulate(subject, prep, Settings())
    try:
        fesgait.session.solve_carried_session = solve_session  # type: ignore[assignment]
        fixed = simulate(subject, prep, Settings())
    finally:
        fesgait.session.solve_carried_session = solve_carried_session  # type: ignore[assignment]
    return carried, fixed


def _same_outcome(carried: SimulationResult, fixed: SimulationResult, prep: PreparedTrajectory) -> None:
    a, b = carried.fatigue, fixed.fatigue
    assert a is not None and b is not None
    assert a.fixed_point_residual <= Settings().fatigue.tolerance
    assert (a.sustained_strides, a.first_failure, a.fails_fresh, a.limiting_muscle) == (
        b.sustained_strides, b.first_failure, b.fails_fresh, b.limiting_muscle)
    np.testing.assert_array_equal(a.trackable, b.trackable)
    starts = np.array([s.start for s in prep.strides])
    np.testing.assert_allclose(a.fitness[starts], b.fitness[starts], rtol=0, atol=FITNESS_ATOL)
    np.testing.assert_allclose(a.stride_min_fitness, b.stride_min_fitness, rtol=0, atol=FITNESS_ATOL)


def test_a_session_that_tires_past_its_limit_matches_the_fixed_point() -> None:
    """The shipped walk twice and a little more without rest: sustained until the knee flexor limits it, the
    strides after it solved to the end; the same outcome as the fixed point and every stride's start fitness
    within FITNESS_ATOL."""
    prep = _long(prepare_trajectory(read_trajectory_csv(SHIPPED_TRAJECTORY), Settings()), 300)
    carried, fixed = _both(prep)
    assert carried.fatigue is not None and carried.fatigue.sustained_strides == 286
    _same_outcome(carried, fixed, prep)


@pytest.mark.skipif(not OVERGROUND.exists(), reason="the OpenSim overground trial of ../shared/data is absent")
def test_a_session_that_fails_from_its_first_stride_matches_the_fixed_point(tmp_path: Path) -> None:
    """The OpenSim overground trial (one stride, imported as a user would) walked 120 times without rest: it
    fails at stride 1 even with fresh muscles and its muscles tire through the session; both solvers agree."""
    csv = tmp_path / "walk.csv"
    run = subprocess.run([sys.executable, "-m", "fesgait", "import", str(OVERGROUND), "--side", "right", "-o",
                          str(csv)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    prep = _long(prepare_trajectory(read_trajectory_csv(csv), Settings()), 120)
    carried, fixed = _both(prep)
    assert carried.fatigue is not None
    assert (carried.fatigue.sustained_strides, carried.fatigue.first_failure, carried.fatigue.fails_fresh) == (
        0, 0, True)
    _same_outcome(carried, fixed, prep)
    assert carried.fatigue.fitness[-1].min() < 0.75  # the session does tire its muscles


def test_sensitivity_honours_fatigue_enabled_false_in_a_settings_file(tmp_path: Path) -> None:
    """``fatigue.enabled: false`` in a settings file turns fatigue off in sensitivity as --no-fatigue does: the
    same figures as the subject without its fatigue section."""
    traj = tmp_path / "t.csv"
    traj.write_text(short_trajectory_text(300))
    cfg = tmp_path / "c.yaml"
    cfg.write_text("fatigue:\n  enabled: false\n")
    args = ["--vary", "c_2j", "-20%"]
    res = runner.invoke(app, ["sensitivity", str(SCI_FATIGUE), str(traj), *args, "--config", str(cfg), "-o",
                              str(tmp_path / "a.h5"), "--summary-json", str(tmp_path / "a.json")])
    assert res.exit_code == 0, res.output
    base = runner.invoke(app, ["sensitivity", str(SUBJECTS / "sci-t10.yaml"), str(traj), *args, "-o",
                               str(tmp_path / "b.h5"), "--summary-json", str(tmp_path / "b.json")])
    assert base.exit_code == 0, base.output
    import json

    a, b = json.loads((tmp_path / "a.json").read_text()), json.loads((tmp_path / "b.json").read_text())
    assert len(a["variations"]) == len(b["variations"]) == 2
    for va, vb in zip(a["variations"], b["variations"], strict=True):
        assert va["knee_error_mean_rad"] == pytest.approx(vb["knee_error_mean_rad"], rel=1e-12)
        assert va["hip_error_mean_rad"] == pytest.approx(vb["hip_error_mean_rad"], rel=1e-12)
