"""Forward pass: the nonlinear model driven by the current policy ``u = u_nom + alpha k + K (x - x_nom)``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fesgait.control.discrete_model import step
from fesgait.control.dp.problem import DPProblem, inputs_at, last_states, stage_cost, terminal_cost
from fesgait.model.params import FloatArray


@dataclass(frozen=True)
class Policy:
    """Feed-forward ``k`` ``(M, 4, B)`` and feedback ``K`` ``(M, B, 4, n_state)`` per stimulator frame, about the
    nominal states ``x_nom`` ``(T+1, n_state, B)`` and frame inputs ``u_nom`` ``(M, 4, B)``."""

    x_nom: FloatArray
    u_nom: FloatArray
    k_ff: FloatArray
    k_fb: FloatArray


@dataclass
class Rollout:
    """States ``(T+1, n_state, B)``, held inputs per step ``(T, 4, B)`` and the cost per element; with
    ``record``, the per-step outputs: ``active``, ``passive``, ``accel`` ``(T, 2, B)``, ``capacity`` ``(T, 4, B)``,
    ``knee_hit``, ``hip_hit`` ``(T+1, B)``."""

    xs: FloatArray
    us: FloatArray
    cost: FloatArray
    outputs: dict[str, FloatArray] | None = None


def rollout(dp: DPProblem, u_frames: FloatArray, policy: Policy | None = None, alpha: float | FloatArray = 0.0,
            record: bool = False) -> Rollout:
    """Run the nonlinear model (with range-of-motion clipping) from ``dp.x0``.

    Without a policy the frame inputs ``u_frames`` ``(M, 4, B)`` are applied open loop; with one, each frame's input
    is set at the frame's first sample from the state reached there, with the feed-forward scaled by ``alpha``
    (a scalar or one value per element).
    """
    prob, h, per = dp.problem, dp.problem.step_s, dp.options.stim_period_steps
    n_ctrl, n_batch, nx = dp.n_ctrl, dp.n_batch, dp.x0.shape[0]
    xs = np.empty((n_ctrl + 1, nx, n_batch))
    us = np.empty((n_ctrl, 4, n_batch))
    xs[0] = x = dp.x0
    u = u_frames[0]
    cost = np.zeros(n_batch)
    rec = None
    if record:
        rec = {k: np.zeros((n_ctrl, 2, n_batch)) for k in ("active", "passive", "accel")}
        rec["capacity"] = np.zeros((n_ctrl, 4, n_batch))
        rec["knee_hit"] = np.zeros((n_ctrl + 1, n_batch), bool)
        rec["hip_hit"] = np.zeros((n_ctrl + 1, n_batch), bool)
    inp = prob.inputs
    with np.errstate(invalid="ignore", over="ignore"):
        for n in range(n_ctrl):
            if n % per == 0:
                m = n // per
                if policy is None:
                    u = u_frames[m]
                else:
                    dx = x - policy.x_nom[n]
                    u = policy.u_nom[m] + alpha * policy.k_ff[m] + np.einsum("bij,jb->ib", policy.k_fb[m], dx)
                u = np.clip(u, 0.0, 1.0)
            cost += np.where(n < prob.n_steps, stage_cost(dp, x, u, n), 0.0)
            x, out = step(dp.params, dp.coef, x, u, inputs_at(inp, n), inp.trunk_rad[n + 1],
                          inp.trunk_vel_rad_s[n + 1], h, dp.options.activation_dynamics)
            xs[n + 1], us[n] = x, u
            if rec is not None:
                rec["active"][n] = (out.tau_k, out.tau_h)
                rec["passive"][n] = (out.terms.passive_knee_nm, out.terms.passive_hip_nm)
                rec["accel"][n] = (out.acc2, out.acc4)
                rec["capacity"][n] = out.terms.capacity
                rec["knee_hit"][n + 1], rec["hip_hit"][n + 1] = out.knee_hit, out.hip_hit
        cost += terminal_cost(dp, last_states(dp, xs))
    cost = np.where(np.isfinite(cost), cost, np.inf)
    return Rollout(xs=xs, us=us, cost=cost, outputs=rec)


def frame_inputs(us: FloatArray, per: int) -> FloatArray:
    """Inputs per frame ``(M, 4, B)`` from inputs held per step ``(T, 4, B)``."""
    return us[::per].copy()
