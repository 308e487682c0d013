"""The batch axis: strides advance together but do not affect each other."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from _support import ABLE, SHIPPED_TRAJECTORY

from fesgait.config.settings import Settings
from fesgait.config.subject import load_subject
from fesgait.control.loop import ControllerSettings, TrackingProblem, track
from fesgait.io.trajectory_csv import read_trajectory_csv
from fesgait.model.params import stack_leg_params
from fesgait.signals.batch import build_tracking_problem
from fesgait.signals.prepare import prepare_trajectory


def _problem(n: int) -> tuple[object, TrackingProblem]:
    prep = prepare_trajectory(read_trajectory_csv(SHIPPED_TRAJECTORY), Settings())
    params = load_subject(ABLE).to_leg_params()
    return params, build_tracking_problem(prep, prep.strides[:n], params, "cop")


def _element(prob: TrackingProblem, b: int) -> TrackingProblem:
    """Element b alone, as a batch of one."""
    sl = slice(b, b + 1)
    inp = prob.inputs
    cut = {f: getattr(inp, f)[:, sl] for f in ("trunk_rad", "trunk_vel_rad_s", "hip_acc_x_m_s2", "hip_acc_y_m_s2",
                                               "grf_x_n", "grf_y_n", "cop_rel_x_m", "cop_rel_y_m")}
    return TrackingProblem(z1=prob.z1[:, sl], z3=prob.z3[:, sl], inputs=replace(inp, **cut),
                           n_steps=prob.n_steps[sl], step_s=prob.step_s)


def test_batched_equals_one_by_one() -> None:
    params, prob = _problem(6)
    together = track(params, prob, ControllerSettings())  # type: ignore[arg-type]
    for b in range(6):
        alone = track(params, _element(prob, b), ControllerSettings())  # type: ignore[arg-type]
        n = int(prob.n_steps[b])
        np.testing.assert_allclose(together.states[:n, :, b], alone.states[:n, :, 0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(together.activation[:n, :, b], alone.activation[:n, :, 0], rtol=0, atol=1e-12)


def test_a_failing_element_does_not_disturb_the_others() -> None:
    params, prob = _problem(4)
    good = track(params, prob, ControllerSettings())  # type: ignore[arg-type]
    grf = prob.inputs.grf_y_n.copy()
    grf[30:, 2] = np.inf  # element 2 receives an impossible force from step 30 on
    broken = replace(prob, inputs=replace(prob.inputs, grf_y_n=grf))
    bad = track(params, broken, ControllerSettings())  # type: ignore[arg-type]
    assert bad.failed_step[2] >= 30 and np.all(bad.failed_step[[0, 1, 3]] == -1)
    assert np.all(np.isnan(bad.activation[bad.failed_step[2]:, :, 2]))
    for b in (0, 1, 3):
        np.testing.assert_array_equal(bad.states[:, :, b], good.states[:, :, b])


def test_per_element_parameters_on_the_batch_axis() -> None:
    """Two subjects side by side on the batch axis give what each gives alone."""
    able = load_subject(ABLE).to_leg_params()
    _, prob = _problem(1)
    weak = replace(able, c=able.c * np.array([[0.5], [0.5], [0.5], [0.5]]))
    both = stack_leg_params([able, weak])
    two = TrackingProblem(z1=np.repeat(prob.z1, 2, 1), z3=np.repeat(prob.z3, 2, 1),
                          inputs=replace(prob.inputs, **{f: np.repeat(getattr(prob.inputs, f), 2, 1) for f in (
                              "trunk_rad", "trunk_vel_rad_s", "hip_acc_x_m_s2", "hip_acc_y_m_s2", "grf_x_n",
                              "grf_y_n", "cop_rel_x_m", "cop_rel_y_m")}),
                          n_steps=np.repeat(prob.n_steps, 2), step_s=prob.step_s)
    res = track(both, two, ControllerSettings())
    for b, p in enumerate((able, weak)):
        alone = track(p, prob, ControllerSettings())
        np.testing.assert_allclose(res.activation[:, :, b], alone.activation[:, :, 0], rtol=0, atol=1e-12)
    # Half the muscle strength needs more activation for (nearly) the same motion.
    assert np.nanmean(res.activation[:, :, 1]) > 1.5 * np.nanmean(res.activation[:, :, 0])
