"""The dp iteration: start, then backward and forward passes until every element has converged."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from fesgait.control.discrete_model import ActivationTimeConstants
from fesgait.control.dp.backward import backward
from fesgait.control.dp.forward import Policy, Rollout, frame_inputs, rollout
from fesgait.control.dp.linearise import linearise
from fesgait.control.dp.nominal import desired_states, excitation_for, inverse_dynamics_inputs, one_step_inputs
from fesgait.control.dp.problem import DPOptions, DPProblem
from fesgait.control.loop import ControllerSettings, TrackingProblem, TrackingResult, initial_state
from fesgait.model.params import FloatArray, LegParams

#: Line-search step lengths of the forward pass.
LINE_SEARCH = (1.0, 0.6, 0.3, 0.1, 0.03)
#: Levenberg-Marquardt regularisation of the input Hessian: start, floor, cap, growth on a failed iteration.
MU_START, MU_MIN, MU_MAX, MU_GROWTH = 1e-6, 1e-9, 1e2, 10.0
#: After a failed line search mu jumps to at least this, where the input QP starts to feel it.
MU_RETRY = 1e-2


def _start(dp: DPProblem, settings: ControllerSettings, params: LegParams) -> Rollout:
    """The better, per element, of (a) time-varying LQR about the desired motion and (b) the one-step run."""
    per, dyn, h = dp.options.stim_period_steps, dp.options.activation_dynamics, dp.problem.step_s
    x_des = desired_states(dp.problem)
    u_id = inverse_dynamics_inputs(dp, x_des)
    u_one = one_step_inputs(params, dp.problem, settings)
    if dyn is not None:
        # The activations wanted are these; the inputs are the excitations that make the dynamics follow them.
        x_des = np.concatenate([x_des, np.concatenate([u_id, u_id[-1:]])], axis=1)
        u_id, u_one = excitation_for(u_id, h, dyn), excitation_for(u_one, h, dyn)
    lin = linearise(dp, x_des, u_id)
    frames = frame_inputs(u_id, per)
    k_ff, k_fb = backward(dp, x_des, frames, lin, np.full(dp.n_batch, MU_START))
    lqr = rollout(dp, frames, Policy(x_des, frames, k_ff, k_fb), alpha=1.0)
    one = rollout(dp, frame_inputs(u_one, per))
    take = one.cost < lqr.cost
    return Rollout(xs=np.where(take[None, None], one.xs, lqr.xs), us=np.where(take[None, None], one.us, lqr.us),
                   cost=np.where(take, one.cost, lqr.cost))


def _iterate(dp: DPProblem, run: Rollout, mu: FloatArray, stacked: DPProblem
             ) -> tuple[Rollout, FloatArray, np.ndarray]:
    """One backward pass and a forward pass at every line-search step length at once (``stacked`` holds one copy
    of the batch per step length); each element takes its best.  Returns the new run, mu and which are done."""
    per, n_batch, reps = dp.options.stim_period_steps, dp.n_batch, len(LINE_SEARCH)
    frames = frame_inputs(run.us, per)
    k_ff, k_fb = backward(dp, run.xs, frames, linearise(dp, run.xs, run.us), mu)
    policy = Policy(np.tile(run.xs, (1, 1, reps)), np.tile(frames, (1, 1, reps)), np.tile(k_ff, (1, 1, reps)),
                    np.tile(k_fb, (1, reps, 1, 1)))
    trial = rollout(stacked, policy.u_nom, policy, np.repeat(np.array(LINE_SEARCH), n_batch))
    costs = trial.cost.reshape(reps, n_batch)
    pick = np.argmin(costs, axis=0)
    best_cost = costs[pick, np.arange(n_batch)]
    improved = best_cost < run.cost
    cols = np.where(improved, pick * n_batch + np.arange(n_batch), -1)
    xs = np.where(improved[None, None], trial.xs[:, :, np.maximum(cols, 0)], run.xs)
    us = np.where(improved[None, None], trial.us[:, :, np.maximum(cols, 0)], run.us)
    gain = np.where(improved, (run.cost - best_cost) / np.maximum(np.abs(run.cost), 1e-300), 0.0)
    # No step length lowered the cost, even with the regularisation at its cap: a local optimum.
    done = (improved & (gain < dp.options.tolerance)) | (~improved & (mu >= MU_MAX))
    mu = np.where(improved, np.maximum(mu / MU_GROWTH, MU_MIN), np.maximum(mu * MU_GROWTH, MU_RETRY))
    return Rollout(xs, us, np.where(improved, best_cost, run.cost)), mu, done


def _converge(dp: DPProblem, run: Rollout, max_iterations: int,
              progress: Callable[[int, int], None] | None) -> Rollout:
    """Iterate until every element has converged (converged elements leave the batch)."""
    n_batch = dp.n_batch
    mu = np.full(n_batch, MU_START)
    live = np.arange(n_batch)
    sub, stacked = dp, dp.stacked(len(LINE_SEARCH))
    for it in range(max_iterations):
        part = Rollout(run.xs[:, :, live], run.us[:, :, live], run.cost[live])
        part, mu_live, done = _iterate(sub, part, mu[live], stacked)
        run.xs[:, :, live], run.us[:, :, live], run.cost[live] = part.xs, part.us, part.cost
        mu[live] = mu_live
        if done.any():
            live = live[~done]
            sub = dp.subset(live)
            stacked = sub.stacked(len(LINE_SEARCH))
        if progress is not None:
            progress(it + 1, max_iterations)
        if live.size == 0:
            break
    return run


def _dynamics_stages(dyn: ActivationTimeConstants, step_s: float) -> list[ActivationTimeConstants]:
    """Time constants for a continuation from a one-step delay to the subject's activation dynamics.

    With slow activation dynamics the start trajectories are poor and the iteration stalls far from the optimum.
    With both time constants equal to the step the dynamics are an exact one-sample delay (``a_{n+1} = u_n``), so
    the one-step controller's activations, shifted by a sample, reproduce its run; from there the time constants
    grow geometrically (about doubling per stage) to the subject's, each stage starting from the last one's answer.
    """
    act, deact = np.asarray(dyn.activation_s, float), np.asarray(dyn.deactivation_s, float)
    slowest = float(np.max(np.maximum(act, deact)))
    n_stages = max(1, int(np.ceil(np.log2(max(slowest / step_s, 1.0)))))
    stages = []
    for k in range(n_stages + 1):
        s = k / n_stages
        stages.append(ActivationTimeConstants(step_s ** (1 - s) * act**s, step_s ** (1 - s) * deact**s))
    return stages


def track_dp(params: LegParams, problem: TrackingProblem, settings: ControllerSettings, options: DPOptions,
             progress: Callable[[int, int], None] | None = None) -> TrackingResult:
    """Run the ``dp`` controller over a batch (see :mod:`fesgait.control.dp`).

    The result has the axes of :class:`fesgait.control.loop.TrackingResult`; with activation dynamics,
    ``activation`` holds the muscles' activations and ``excitation`` the optimised inputs.
    """
    n_batch = problem.n_batch
    lam = np.empty((4, n_batch))
    lam[:2] = np.asarray(settings.lambda_1, float)
    lam[2:] = np.asarray(settings.lambda_2, float)
    x0 = np.stack([np.broadcast_to(r, (n_batch,)) for r in initial_state(problem.z1, problem.z3, problem.step_s)])
    dyn = options.activation_dynamics
    if dyn is not None:
        # The muscles' activations at heel strike are those the one-step controller needs there.
        x0 = np.concatenate([x0, one_step_inputs(params, problem, settings)[0]])
    stages = [None] if dyn is None else _dynamics_stages(dyn, problem.step_s)
    run = None
    for stage in stages:
        dp = DPProblem.build(params, problem, lam, settings.tracking_scale**2,
                             replace(options, activation_dynamics=stage), x0.astype(float))
        if run is None:
            run = _start(dp, settings, params)
        else:  # continue from the previous stage's inputs
            run = rollout(dp, frame_inputs(run.us, options.stim_period_steps))
        run = _converge(dp, run, options.max_iterations, progress)
    assert run is not None
    final = rollout(dp, frame_inputs(run.us, options.stim_period_steps), record=True)
    rec = final.outputs
    assert rec is not None
    failed = np.full(n_batch, -1, np.int64)
    bad = np.asarray(~np.isfinite(final.xs).all(axis=1))
    for b in np.flatnonzero(bad.any(axis=0)):
        failed[b] = max(int(np.argmax(bad[:, b])) - 1, 0)
    activation = final.us if dyn is None else final.xs[:-1, 4:8]
    return TrackingResult(
        states=final.xs[:, :4], activation=activation, active_torque=rec["active"], passive_torque=rec["passive"],
        capacity=rec["capacity"], acceleration=rec["accel"], knee_bound_hit=rec["knee_hit"].astype(bool),
        hip_bound_hit=rec["hip_hit"].astype(bool), failed_step=failed, excitation=None if dyn is None else final.us,
    )
