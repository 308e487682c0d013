"""Method dp: the box QP, the whole-stride optimum, stimulator frames and activation dynamics."""

from __future__ import annotations

import itertools
from functools import cache

import numpy as np
import pytest
from _support import ABLE, CSU_TRIAL, SCI, need
from test_manufactured import manufactured

from fesgait.analysis.tracking_errors import mean_angle_errors
from fesgait.config.settings import load_settings
from fesgait.config.subject import load_subject
from fesgait.control.boxqp import solve_box_qp
from fesgait.control.discrete_model import ActivationTimeConstants
from fesgait.control.dp import DPOptions, track_dp
from fesgait.control.dp.forward import frame_inputs, rollout
from fesgait.control.dp.problem import DPProblem, trajectory_cost
from fesgait.control.loop import ControllerSettings, TrackingProblem, initial_state
from fesgait.control.methods import run_controller
from fesgait.io.marker_table import read_marker_table
from fesgait.signals.batch import build_tracking_problem
from fesgait.signals.prepare import prepare_trajectory


def _brute_force_box_qp(h: np.ndarray, g: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Every face of the box (each variable free, at lo or at hi): the feasible face minimiser of least value."""
    n = g.size
    best, best_v = None, np.inf
    for faces in itertools.product((0, 1, 2), repeat=n):
        fixed = {i: (lo[i] if f == 1 else hi[i]) for i, f in enumerate(faces) if f}
        free = [i for i in range(n) if i not in fixed]
        v = np.zeros(n)
        for i, val in fixed.items():
            v[i] = val
        if free:
            rhs = -(g[free] + h[np.ix_(free, list(fixed))] @ v[list(fixed)])
            v[free] = np.linalg.solve(h[np.ix_(free, free)], rhs)
        if np.all(v >= lo - 1e-12) and np.all(v <= hi + 1e-12):
            val = 0.5 * v @ h @ v + g @ v
            if val < best_v:
                best, best_v = v, val
    assert best is not None
    return best


def test_box_qp_is_exact_on_ill_conditioned_problems() -> None:
    rng = np.random.default_rng(3)
    n_batch = 60
    # Rank-2 tracking curvature plus a small diagonal: condition numbers like the controller's (about 1e7).
    g_mat = rng.normal(size=(n_batch, 2, 4)) * rng.uniform(1, 300, (n_batch, 1, 1))
    h = np.einsum("bki,bkj->bij", g_mat, g_mat) + 0.02 * np.eye(4)
    g = rng.normal(size=(n_batch, 4)) * 300
    lo = -rng.uniform(0, 1, (n_batch, 4))
    hi = lo + 1.0
    res = solve_box_qp(h, g, lo, hi, np.zeros((n_batch, 4)))
    assert res.converged.all()
    for b in range(n_batch):
        expect = _brute_force_box_qp(h[b], g[b], lo[b], hi[b])
        value = 0.5 * res.v[b] @ h[b] @ res.v[b] + g[b] @ res.v[b]
        best = 0.5 * expect @ h[b] @ expect + g[b] @ expect
        assert value <= best + 1e-9 * max(1.0, abs(best))
        np.testing.assert_allclose(res.v[b], expect, atol=1e-6)


@cache
def csu_problem(subject: str, grf_point: str) -> tuple[object, TrackingProblem]:
    prep = prepare_trajectory(read_marker_table(need(CSU_TRIAL)), load_settings())
    params = load_subject(ABLE if subject == "able" else SCI).to_leg_params()
    return params, build_tracking_problem(prep, prep.strides, params, grf_point)


@pytest.mark.parametrize(("subject", "grf_point", "bound"), [
    ("able", "shank-end", 0.1), ("able", "cop", 0.1), ("sci", "shank-end", 1 / 3), ("sci", "cop", 1 / 3)])
def test_dp_tracks_far_better_than_one_step(subject: str, grf_point: str, bound: float) -> None:
    """The evidence bound of the method: dp's mean errors at most 1/10 (able-bodied) or 1/3 (SCI) of exact's."""
    params, prob = csu_problem(subject, grf_point)
    exact = run_controller(params, prob, ControllerSettings(method="exact"))  # type: ignore[arg-type]
    dp = run_controller(params, prob, ControllerSettings(method="dp"))  # type: ignore[arg-type]
    ek, eh = mean_angle_errors(prob, exact)
    dk, dh = mean_angle_errors(prob, dp)
    assert dk <= bound * ek and dh <= bound * eh, (dk / ek, dh / eh)
    assert np.all((dp.activation >= 0) & (dp.activation <= 1))


def _dp_problem(params: object, prob: TrackingProblem, options: DPOptions) -> DPProblem:
    x0 = np.stack(initial_state(prob.z1, prob.z3, prob.step_s))
    return DPProblem.build(params, prob, np.ones((4, prob.n_batch)), (180 / np.pi) ** 2, options, x0)  # type: ignore[arg-type]


def test_dp_lowers_the_whole_stride_cost_below_the_one_step_controllers() -> None:
    params, prob = csu_problem("able", "cop")
    dp_problem = _dp_problem(params, prob, DPOptions())
    exact = run_controller(params, prob, ControllerSettings(method="exact"))  # type: ignore[arg-type]
    dp = run_controller(params, prob, ControllerSettings(method="dp"))  # type: ignore[arg-type]
    j_exact = trajectory_cost(dp_problem, exact.states, exact.activation)
    j_dp = trajectory_cost(dp_problem, dp.states, dp.activation)
    assert np.all(j_dp < 0.5 * j_exact)
    # The cost the iteration reports is the cost of the trajectory it returns.
    again = rollout(dp_problem, frame_inputs(dp.activation, 1))
    np.testing.assert_allclose(again.cost, j_dp, rtol=1e-12)


def test_manufactured_trajectory_recovered() -> None:
    """Activations known to produce a trajectory (see test_manufactured.py) are recovered by dp.

    As for the one-step controller the activation penalty pulls the answer off the exact pair in proportion to
    lambda; at lambda = 0.01 the tracking error must be below 1e-4 rad.
    """
    man, known = manufactured(0.01)
    params = load_subject(ABLE).to_leg_params()
    got = track_dp(params, man, ControllerSettings(lambda_1=0.01, lambda_2=0.01), DPOptions())
    for b, n in enumerate(man.n_steps):
        knee = (got.states[:n, 2, b] - got.states[:n, 0, b]) - (man.z3[:n, b] - man.z1[:n, b])
        hip = got.states[:n, 2, b] - man.z3[:n, b]
        assert max(np.abs(knee).max(), np.abs(hip).max()) < 1e-4
        assert np.abs(got.activation[:n - 1, :, b] - known.activation[:n - 1, :, b]).max() < 0.03


def test_batched_dp_equals_one_by_one() -> None:
    params, prob = csu_problem("sci", "cop")
    both = track_dp(params, prob, ControllerSettings(), DPOptions())  # type: ignore[arg-type]
    from test_batch_isolation import _element

    for b in range(prob.n_batch):
        alone = track_dp(params, _element(prob, b), ControllerSettings(), DPOptions())  # type: ignore[arg-type]
        n = int(prob.n_steps[b])
        np.testing.assert_allclose(both.activation[:n, :, b], alone.activation[:n, :, 0], atol=1e-9)


def test_stimulator_frames_hold_the_activations() -> None:
    params, prob = csu_problem("able", "cop")
    per = 4  # 40 ms frames at the 10 ms step
    got = run_controller(params, prob, ControllerSettings(method="dp", stim_period_steps=per))  # type: ignore[arg-type]
    for b, n in enumerate(prob.n_steps):
        u = got.activation[:n, :, b]
        for start in range(0, n, per):
            frame = u[start:start + per]
            np.testing.assert_array_equal(frame, np.broadcast_to(frame[0], frame.shape))
        assert np.any(np.abs(np.diff(u[::per], axis=0)) > 1e-3)  # and they do change between frames
    k, hh = mean_angle_errors(prob, got)
    assert k < 0.005 and hh < 0.005  # frames cost little tracking on this trial


def test_activation_dynamics_are_obeyed() -> None:
    params, prob = csu_problem("able", "cop")
    dyn = ActivationTimeConstants(activation_s=0.04, deactivation_s=0.08)
    got = run_controller(params, prob, ControllerSettings(method="dp", activation_dynamics=dyn))  # type: ignore[arg-type]
    assert got.excitation is not None
    h = prob.step_s
    for b, n in enumerate(prob.n_steps):
        a, u = got.activation[:n, :, b], got.excitation[:n, :, b]
        tau = np.where(u[:-1] > a[:-1], 0.04, 0.08)
        np.testing.assert_allclose(a[1:] - a[:-1], h * (u[:-1] - a[:-1]) / tau, atol=1e-12)
        # Continuous: no step larger than h / tau_act (the input moves within [0, 1]).
        assert np.max(np.abs(np.diff(a, axis=0))) <= h / 0.04 + 1e-12
        assert np.all((a >= 0) & (a <= 1))
    k, hh = mean_angle_errors(prob, got)
    assert k < 0.01 and hh < 0.01


def test_one_step_methods_refuse_dp_only_options() -> None:
    params, prob = csu_problem("able", "cop")
    with pytest.raises(ValueError, match="need method dp"):
        run_controller(params, prob, ControllerSettings(method="exact", stim_period_steps=4))  # type: ignore[arg-type]
