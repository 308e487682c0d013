"""The whole-stride problem of ``--method dp`` solved by CasADi + IPOPT, as a reference for its cost and speed.

An independent transcription (CasADi expressions, not fesgait's numpy functions) of the same discretised problem:
explicit Euler (A1) of eqs. (1)-(12) with the ground reaction at the shank's end or at the centre of pressure,
the cost (A5)-(A6) with the two terminal terms of :mod:`fesgait.control.dp`, 0 <= u <= 1, and the knee and hip
ranges of motion as inequality constraints (fesgait clips the state to them instead; the two agree wherever the
bounds are not reached).  Multiple shooting: states and activations are the unknowns, the Euler steps equality
constraints; exact Hessians by automatic differentiation.

CasADi is a benchmark dependency only (``pip install casadi``), not a runtime one.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from fesgait.control.loop import TrackingProblem
from fesgait.model.params import LegParams
from fesgait.model.segments import GRAVITY_M_S2


@dataclass(frozen=True)
class IpoptSolution:
    """States ``(N+1, 4)``, activations ``(N, 4)``, the cost (A5)-(A6), solver status, wall time [s] and the
    largest violation of the Euler steps by the returned point [rad or rad/s]."""

    states: np.ndarray
    activation: np.ndarray
    cost: float
    status: str
    seconds: float
    dynamics_residual: float


def _scalar(p: LegParams, name: str, b: int) -> float:
    v = np.asarray(getattr(p, name), float)
    return float(v if v.ndim == 0 else v[b])


def _model(params: LegParams, problem: TrackingProblem, b: int):  # type: ignore[no-untyped-def]
    """CasADi function ``accel(x, u, n) -> (phi_S'', phi_T'')`` for batch element b."""
    import casadi as ca

    inp = problem.inputs
    ms, ls, ds, js = (_scalar(params, k, b) for k in (
        "shank_mass_kg", "shank_length_m", "shank_com_m", "shank_inertia_kg_m2"))
    mt, lt, dt, jt = (_scalar(params, k, b) for k in (
        "thigh_mass_kg", "thigh_length_m", "thigh_com_m", "thigh_inertia_kg_m2"))
    c = np.asarray(params.c, float)
    c = c if c.ndim == 2 else c[b]
    dk = np.asarray(params.d_knee, float)
    dk = dk if dk.ndim == 1 else dk[b]
    dh = np.asarray(params.d_hip, float)
    dh = dh if dh.ndim == 1 else dh[b]
    k0, h0 = _scalar(params, "knee_neutral_rad", b), _scalar(params, "hip_neutral_rad", b)
    a1, a2, a4 = js + ms * ds**2, ms * ds * lt, ms * ds
    b1, b4 = jt + ms * lt**2 + mt * dt**2, ms * lt + mt * dt

    def accel(x: ca.MX, u: ca.MX, n: int) -> tuple[ca.MX, ca.MX]:
        x1, x2, x3, x4 = x[0], x[1], x[2], x[3]
        trunk, trunk_v = float(inp.trunk_rad[n, b]), float(inp.trunk_vel_rad_s[n, b])
        knee, knee_v = x3 - x1, x4 - x2
        hip, hip_v = x3 - trunk - np.pi, x4 - trunk_v

        def passive(d: np.ndarray, q: ca.MX, qv: ca.MX, q0: float) -> ca.MX:
            return d[0] * (q - q0) + d[1] * qv + d[2] * ca.exp(d[3] * q) - d[4] * ca.exp(d[5] * q)

        def angle_part(i: int, q: ca.MX) -> ca.MX:
            return ca.fmax(c[i, 2] * q**2 + c[i, 1] * q + c[i, 0], 0.0)

        f1 = angle_part(0, knee) * ca.fmin(ca.fmax(1 - c[0, 3] * knee_v, 0.0), c[0, 4])
        f2 = angle_part(1, knee) * ca.fmin(ca.fmax(1 + c[1, 3] * knee_v, 0.0), c[1, 4])
        f3 = angle_part(2, hip) * ca.fmin(ca.fmax(1 - c[2, 3] * hip_v, 0.0), c[2, 4])
        f4 = angle_part(3, hip) * ca.fmin(ca.fmax(1 + c[3, 3] * hip_v, 0.0), c[3, 4])
        tau_k = f1 * u[0] - f2 * u[1]
        tau_h = f3 * u[2] - f4 * u[3]
        mkr = passive(dk, knee, knee_v, k0)
        mhr = passive(dh, hip, hip_v, h0)
        fx, fy = float(inp.grf_x_n[n, b]), float(inp.grf_y_n[n, b])
        ax, ay = float(inp.hip_acc_x_m_s2[n, b]), float(inp.hip_acc_y_m_s2[n, b]) + GRAVITY_M_S2
        kx, ky = lt * ca.cos(x3), lt * ca.sin(x3)
        if inp.cop_rel_x_m is None or inp.cop_rel_y_m is None:
            q_s = ls * (ca.cos(x1) * fy - ca.sin(x1) * fx)
        else:
            q_s = (float(inp.cop_rel_x_m[n, b]) - kx) * fy - (float(inp.cop_rel_y_m[n, b]) - ky) * fx
        q_t = kx * fy - ky * fx
        sk = ca.sin(x3 - x1)
        c_s = -a2 * x4**2 * sk - a4 * ax * ca.sin(x1) + a4 * ay * ca.cos(x1)
        c_t = a2 * x2**2 * sk - b4 * ax * ca.sin(x3) + b4 * ay * ca.cos(x3)
        r_s = mkr + q_s - c_s - tau_k
        r_t = -mkr - mhr + q_t - c_t + tau_k + tau_h
        m12 = a2 * ca.cos(x3 - x1)
        det = a1 * b1 - m12**2
        return (b1 * r_s - m12 * r_t) / det, (a1 * r_t - m12 * r_s) / det

    return accel


def solve_stride(params: LegParams, problem: TrackingProblem, b: int, lambda_1: float, lambda_2: float,
                 tracking_scale: float, x_guess: np.ndarray, u_guess: np.ndarray,
                 print_level: int = 0, max_iterations: int = 3000) -> IpoptSolution:
    """Solve batch element ``b`` of ``problem`` with IPOPT from the initial guess (states ``(N+1, 4)``, inputs
    ``(N, 4)``)."""
    import casadi as ca

    n_steps = int(problem.n_steps[b])
    h = problem.step_s
    s2 = tracking_scale**2
    inp = problem.inputs
    z1, z3 = problem.z1[:, b], problem.z3[:, b]
    accel = _model(params, problem, b)

    opti = ca.Opti()
    x = opti.variable(4, n_steps + 1)
    u = opti.variable(4, n_steps)
    x0 = x_guess[0]
    opti.subject_to(x[:, 0] == x0)
    cost = 0
    lam = np.array([lambda_1, lambda_1, lambda_2, lambda_2])
    for n in range(n_steps):
        acc2, acc4 = accel(x[:, n], u[:, n], n)
        nxt = ca.vertcat(x[0, n] + h * x[1, n], x[1, n] + h * acc2, x[2, n] + h * x[3, n], x[3, n] + h * acc4)
        opti.subject_to(x[:, n + 1] == nxt)
        cost += h * (s2 * ((x[0, n] - z1[n]) ** 2 + (x[2, n] - z3[n]) ** 2) + ca.sum1(lam * u[:, n] ** 2))
    xn = x[:, n_steps]
    cost += h * s2 * ((xn[0] - z1[n_steps]) ** 2 + (xn[2] - z3[n_steps]) ** 2)
    if np.isfinite(z1[n_steps + 1]) and np.isfinite(z3[n_steps + 1]):
        cost += h * s2 * ((xn[0] + h * xn[1] - z1[n_steps + 1]) ** 2 + (xn[2] + h * xn[3] - z3[n_steps + 1]) ** 2)
    opti.subject_to(opti.bounded(0.0, u, 1.0))
    trunk = inp.trunk_rad[: n_steps + 1, b]
    knee = x[2, 1:] - x[0, 1:]
    hip = x[2, 1:] - trunk[1:].reshape(1, -1) - np.pi
    opti.subject_to(opti.bounded(_scalar(params, "knee_min_rad", b), knee, _scalar(params, "knee_max_rad", b)))
    opti.subject_to(opti.bounded(_scalar(params, "hip_min_rad", b), hip, _scalar(params, "hip_max_rad", b)))
    opti.minimize(cost)
    opti.set_initial(x, x_guess.T)
    opti.set_initial(u, u_guess.T)
    opti.solver("ipopt", {"print_time": False}, {"print_level": print_level, "max_iter": max_iterations, "tol": 1e-8,
                                                 "mu_strategy": "adaptive"})
    t0 = time.perf_counter()
    try:
        sol = opti.solve()
        status = "solved"
        xs, us = sol.value(x).T, sol.value(u).T
        value = float(sol.value(cost))
    except RuntimeError as exc:  # IPOPT did not converge: report its last iterate
        status = f"not solved ({exc})"
        xs, us = opti.debug.value(x).T, opti.debug.value(u).T
        value = float(opti.debug.value(cost))
    seconds = time.perf_counter() - t0
    residual = 0.0
    for n in range(n_steps):
        a2, a4 = accel(xs[n], us[n], n)
        step = np.array([xs[n, 1], float(a2), xs[n, 3], float(a4)])
        residual = max(residual, float(np.max(np.abs(xs[n + 1] - xs[n] - h * step))))
    return IpoptSolution(states=xs, activation=us, cost=value, status=status, seconds=seconds,
                         dynamics_residual=residual)


def model_mismatch(params: LegParams, problem: TrackingProblem, b: int, states: np.ndarray,
                   activation: np.ndarray, accelerations: np.ndarray) -> float:
    """Largest difference [rad/s^2] between this transcription's accelerations and fesgait's along a trajectory."""
    accel = _model(params, problem, b)
    worst = 0.0
    for n in range(int(problem.n_steps[b])):
        a2, a4 = accel(np.asarray(states[n], float), np.asarray(activation[n], float), n)
        worst = max(worst, abs(float(a2) - accelerations[n, 0]), abs(float(a4) - accelerations[n, 1]))
    return worst
