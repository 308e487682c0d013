"""The discrete model linearised about a trajectory: ``dx_{n+1} = A_n dx_n + B_n du_n``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fesgait.control.discrete_model import activation_update
from fesgait.control.dp.problem import DPProblem, inputs_at, tile_inputs
from fesgait.model.dynamics import DynamicsTerms, dynamics_terms
from fesgait.model.params import FloatArray

#: Relative state perturbation of the finite differences [-].
FD_EPS = 1e-6
#: Sign of each muscle's torque on its joint (flexors +, extensors -), channel order.
MUSCLE_SIGN = (1.0, -1.0, 1.0, -1.0)


def torque_columns(t: DynamicsTerms, step_s: float) -> FloatArray:
    """``h d(phi'') / d(activation)``: ``(n_batch, 2, 4)``, rows shank and thigh rate, columns the muscles."""
    cols = []
    for j in range(4):
        ws, wt = (t.w11, t.w21) if j < 2 else (t.w12, t.w22)
        cols.append(np.stack([step_s * ws * MUSCLE_SIGN[j] * t.capacity[j],
                              step_s * wt * MUSCLE_SIGN[j] * t.capacity[j]]))
    return np.transpose(np.stack(cols), (2, 1, 0))


def _first_block(t: DynamicsTerms, n_batch: int) -> DynamicsTerms:
    """The unperturbed block of terms evaluated on five stacked copies of the batch."""
    def f(v: FloatArray) -> FloatArray:
        return np.asarray(v)[:n_batch]

    return DynamicsTerms(
        knee_rad=f(t.knee_rad), knee_vel_rad_s=f(t.knee_vel_rad_s), hip_rad=f(t.hip_rad),
        hip_vel_rad_s=f(t.hip_vel_rad_s), passive_knee_nm=f(t.passive_knee_nm), passive_hip_nm=f(t.passive_hip_nm),
        capacity=(f(t.capacity[0]), f(t.capacity[1]), f(t.capacity[2]), f(t.capacity[3])),
        p2=f(t.p2), p4=f(t.p4), w11=f(t.w11), w12=f(t.w12), w21=f(t.w21), w22=f(t.w22))


@dataclass(frozen=True)
class Linearisation:
    """``dx_{n+1} = A_n dx_n + B_n du_n`` about a trajectory.

    Attributes
    ----------
    a, b
        ``(T, n_batch, n_state, n_state)`` and ``(T, n_batch, n_state, 4)``.
    hw
        ``(T, n_batch, 2, 2)``: ``h W`` of :mod:`fesgait.model.dynamics` (rate change per unit net joint torque).
    capacity
        ``(T, 4, n_batch)``: muscle torques at full activation [N m].
    """

    a: FloatArray
    b: FloatArray
    hw: FloatArray
    capacity: FloatArray


def linearise(dp: DPProblem, xs: FloatArray, us: FloatArray) -> Linearisation:
    """State and input Jacobians of every step (:class:`Linearisation`).

    Derivatives with respect to the leg state by forward differences (one stacked model evaluation per step);
    those with respect to activations and inputs exactly (the step is affine in them).  Clipping is not part of
    the linear model.

    Parameters
    ----------
    xs
        ``(T+1, n_state, n_batch)`` states about which to linearise.
    us
        ``(T, 4, n_batch)`` inputs held at each step.
    """
    prob, h = dp.problem, dp.problem.step_s
    dyn = dp.options.activation_dynamics
    n_ctrl, nx, n_batch = dp.n_ctrl, xs.shape[1], dp.n_batch
    a_mat = np.zeros((n_ctrl, n_batch, nx, nx))
    b_mat = np.zeros((n_ctrl, n_batch, nx, 4))
    a_mat[:, :, range(nx), range(nx)] = 1.0
    a_mat[:, :, 0, 1] = h
    a_mat[:, :, 2, 3] = h
    hw = np.zeros((n_ctrl, n_batch, 2, 2))
    capacity = np.zeros((n_ctrl, 4, n_batch))
    for n in range(n_ctrl):
        x, u = xs[n], us[n]
        act = u if dyn is None else x[4:8]
        eps = FD_EPS * np.maximum(1.0, np.abs(x[:4]))
        pert = np.tile(x[:4], 5)
        for i in range(4):
            pert[i, (i + 1) * n_batch:(i + 2) * n_batch] += eps[i]
        t = dynamics_terms(dp.params5, dp.coef5, pert[0], pert[1], pert[2], pert[3],
                           tile_inputs(inputs_at(prob.inputs, n), 5))
        a5 = np.tile(act, 5)
        f = t.capacity
        tk = f[0] * a5[0] - f[1] * a5[1]
        th = f[2] * a5[2] - f[3] * a5[3]
        acc = np.stack([t.p2 + t.w11 * tk + t.w12 * th, t.p4 + t.w21 * tk + t.w22 * th]).reshape(2, 5, n_batch)
        d_acc = (acc[:, 1:] - acc[:, :1]) / eps[None]  # (2, 4, B): d acc_r / d x_i
        a_mat[n, :, 1, :4] += h * d_acc[0].T
        a_mat[n, :, 3, :4] += h * d_acc[1].T
        t0 = _first_block(t, n_batch)
        cols = torque_columns(t0, h)
        hw[n] = h * np.stack([np.stack([t0.w11, t0.w12], -1), np.stack([t0.w21, t0.w22], -1)], 1)
        capacity[n] = t0.capacity
        if dyn is None:
            b_mat[n, :, 1, :] = cols[:, 0]
            b_mat[n, :, 3, :] = cols[:, 1]
        else:
            a_mat[n, :, 1, 4:] = cols[:, 0]
            a_mat[n, :, 3, 4:] = cols[:, 1]
            _, gain = activation_update(x[4:8], u, h, dyn)
            for j in range(4):
                a_mat[n, :, 4 + j, 4 + j] = 1.0 - gain[j]
                b_mat[n, :, 4 + j, j] = gain[j]
    return Linearisation(a=a_mat, b=b_mat, hw=hw, capacity=capacity)
