"""Manufactured solution: a trajectory the model produces with known activations must be tracked.

An open-loop run of chosen activations drifts away from any recorded trajectory within a stride (the leg is
unstable), so the pair (activations, trajectory) is made by a closed-loop run on the real CSU trial: its own
states are a trajectory that the model follows exactly with its own activations.  The one-step controller then has
to recover both from the trajectory alone.  Its activation penalty shrinks the answer by an amount proportional
to lambda, so recovery is tested at small lambda and the error must fall with lambda.
"""

from __future__ import annotations

from functools import cache

import numpy as np
from _support import ABLE, CSU_TRIAL, need

from fesgait.config.settings import Settings
from fesgait.config.subject import load_subject
from fesgait.control.loop import ControllerSettings, TrackingProblem, TrackingResult, track
from fesgait.io.marker_table import read_marker_table
from fesgait.model.dynamics import ExternalInputs, dynamics_terms
from fesgait.model.segments import segment_coefficients
from fesgait.signals.batch import build_tracking_problem
from fesgait.signals.prepare import prepare_trajectory


@cache
def problem() -> TrackingProblem:
    prep = prepare_trajectory(read_marker_table(need(CSU_TRIAL)), Settings())
    return build_tracking_problem(prep, prep.strides, load_subject(ABLE).to_leg_params(), "cop")


def manufactured(lam: float) -> tuple[TrackingProblem, TrackingResult]:
    params = load_subject(ABLE).to_leg_params()
    prob = problem()
    known = track(params, prob, ControllerSettings(lambda_1=lam, lambda_2=lam))
    assert not known.knee_bound_hit.any() and not known.hip_bound_hit.any()  # no clipping in the known run
    z1 = np.full_like(prob.z1, np.nan)
    z3 = np.full_like(prob.z3, np.nan)
    n = known.states.shape[0]
    z1[:n], z3[:n] = known.states[:, 0], known.states[:, 2]
    return TrackingProblem(z1=z1, z3=z3, inputs=prob.inputs, n_steps=prob.n_steps, step_s=prob.step_s), known


def recovery(lam: float) -> tuple[float, float]:
    """Largest angle error [rad] and largest activation difference [-] when tracking the manufactured run."""
    params = load_subject(ABLE).to_leg_params()
    man, known = manufactured(lam)
    got = track(params, man, ControllerSettings(lambda_1=lam, lambda_2=lam))
    err, du = 0.0, 0.0
    for b, n in enumerate(man.n_steps):
        knee = (got.states[:n, 2, b] - got.states[:n, 0, b]) - (man.z3[:n, b] - man.z1[:n, b])
        hip = got.states[:n, 2, b] - man.z3[:n, b]
        err = max(err, np.abs(knee).max(), np.abs(hip).max())
        du = max(du, np.abs(got.activation[:n - 1, :, b] - known.activation[:n - 1, :, b]).max())
    return err, du


def test_known_activations_recovered() -> None:
    err, du = recovery(0.01)
    assert err < 1e-3  # rad
    assert du < 0.02   # activation units; the activations themselves reach about 0.25


def test_recovery_improves_as_the_penalty_vanishes() -> None:
    errs = [recovery(lam)[0] for lam in (1.0, 0.1, 0.01)]
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 0.05 * errs[0]


def test_open_loop_replay_reproduces_and_perturbed_replay_drifts() -> None:
    """Replaying the known activations open loop reproduces the run; 5% more activation drifts within the stride."""
    params = load_subject(ABLE).to_leg_params()
    man, known = manufactured(0.01)
    coef = segment_coefficients(params)
    inp, h = man.inputs, man.step_s
    b, n = 0, int(man.n_steps[0])
    for scale, expect_close in ((1.0, True), (1.05, False)):
        x = known.states[0, :, b].copy()
        worst = 0.0
        for k in range(n - 1):
            ext = ExternalInputs(inp.trunk_rad[k, b], inp.trunk_vel_rad_s[k, b], inp.hip_acc_x_m_s2[k, b],
                                 inp.hip_acc_y_m_s2[k, b], inp.grf_x_n[k, b], inp.grf_y_n[k, b],
                                 inp.cop_rel_x_m[k, b], inp.cop_rel_y_m[k, b])
            t = dynamics_terms(params, coef, *x, ext)
            u = np.clip(known.activation[k, :, b] * scale, 0, 1)
            f1, f2, f3, f4 = t.capacity
            tk, th = f1 * u[0] - f2 * u[1], f3 * u[2] - f4 * u[3]
            a2 = t.p2 + t.w11 * tk + t.w12 * th
            a4 = t.p4 + t.w21 * tk + t.w22 * th
            x = np.array([x[0] + h * x[1], x[1] + h * a2, x[2] + h * x[3], x[3] + h * a4])
            knee_err = (x[2] - x[0]) - (man.z3[k + 1, b] - man.z1[k + 1, b])
            worst = max(worst, abs(x[2] - man.z3[k + 1, b]), abs(knee_err))
            if worst > 0.05:  # rad: the leg has fallen away
                break
        if expect_close:
            assert worst < 1e-9
        else:
            assert worst > 0.05
