"""Reference tests of the per-step problem (A2)-(A10) and its two solvers.

Expected answers come from
* two explicit Euler steps (A1) with the model terms frozen at step n, for the prediction (A2)-(A3),
* the cost (A7) written out in the test with the columns G_.j of eq. (12),
* a general-purpose bounded optimiser (scipy L-BFGS-B, several starts) and the KKT conditions of the convex
  problem over [0, 1]^4, for the exact minimiser,
* the stationarity conditions (A9), checked by central finite differences and by a direct 4x4 linear solve, for the
  paper's solve-then-clip rule (A10).
Problems have realistic magnitudes: G and the capacities come from ``dynamics_terms`` at random states of the
subjects with h = 10 ms (the paper's sample interval), the predicted errors e1, e3 are drawn at random.
"""

from __future__ import annotations

import functools
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import minimize

from fesgait.config.subject import load_subject
from fesgait.control.onestep import (
    StepProblem,
    activations_from_torques,
    solve_clip,
    solve_exact,
    step_cost,
    step_problem,
)
from fesgait.model.dynamics import ExternalInputs, dynamics_terms
from fesgait.model.params import LegParams
from fesgait.model.segments import segment_coefficients

SUBJECTS_DIR = Path(__file__).resolve().parents[1] / "subjects"
SUBJECTS = ["able-bodied", "sci-t10"]
H_S = 0.01  # the paper's 10 ms sample interval
DEG = 180.0 / np.pi  # tracking unit degrees, the default (notes: "Units of the cost")


@functools.cache
def leg_params(name: str) -> LegParams:
    return load_subject(SUBJECTS_DIR / f"{name}.yaml").to_leg_params()


def random_terms(p: LegParams, rng: np.random.Generator, n: int):
    """Model terms at random states within the ranges of motion, with walking-sized inputs."""
    trunk = rng.uniform(0.45 * np.pi, 0.55 * np.pi, n)
    hip = rng.uniform(-np.pi / 4, 3 * np.pi / 8, n)
    knee = rng.uniform(0.0, np.pi / 2, n)
    x3 = hip + trunk + np.pi
    x1 = x3 - knee
    x2, x4 = rng.uniform(-6, 6, n), rng.uniform(-4, 4, n)
    ext = ExternalInputs(trunk_rad=trunk, trunk_vel_rad_s=rng.uniform(-0.5, 0.5, n),
                         hip_acc_x_m_s2=rng.uniform(-4, 4, n), hip_acc_y_m_s2=rng.uniform(-4, 4, n),
                         grf_x_n=rng.uniform(-100, 100, n), grf_y_n=rng.uniform(0, 700, n))
    terms = dynamics_terms(p, segment_coefficients(p), x1, x2, x3, x4, ext)
    return terms, (x1, x2, x3, x4)


def random_problem(subject: str, case: str, n: int, seed: int) -> StepProblem:
    """A batch of per-step problems of one kind.

    case: "typical" (small errors), "saturating" (errors of tenths of a radian), "zero_capacity" (one or two
    muscles per element unable to act), "lambda0" (no activation penalty), "radians" (tracking in radians with
    per-element lambdas, some of them 0 on one pair).
    """
    rng = np.random.default_rng(seed)
    terms, _ = random_terms(leg_params(subject), rng, n)
    e_sd = {"typical": 0.003, "saturating": 0.3, "zero_capacity": 0.02, "lambda0": 0.02, "radians": 0.01}[case]
    capacity = tuple(np.array(f, float) for f in terms.capacity)
    if case == "zero_capacity":
        for f in capacity:
            f[rng.random(n) < 0.35] = 0.0
    lam1: np.ndarray | float = 1.0
    lam2: np.ndarray | float = 1.0
    scale = DEG
    if case == "lambda0":
        lam1 = lam2 = 0.0
    if case == "radians":
        scale = 1.0
        lam1 = 10 ** rng.uniform(-5, -2, n)
        lam2 = 10 ** rng.uniform(-5, -2, n)
        lam1[: n // 4] = 0.0
    return StepProblem(
        e1=rng.normal(0, e_sd, n), e3=rng.normal(0, e_sd, n),
        g11=H_S**2 * terms.w11, g12=H_S**2 * terms.w12, g21=H_S**2 * terms.w21, g22=H_S**2 * terms.w22,
        capacity=capacity, lambda_1=lam1, lambda_2=lam2, tracking_scale=scale,
    )


def element(prob: StepProblem, i) -> StepProblem:
    """Element (or slice) i of a batch problem."""
    def pick(v):
        v = np.asarray(v)
        return v[i] if v.ndim else v
    return StepProblem(
        e1=pick(prob.e1), e3=pick(prob.e3), g11=pick(prob.g11), g12=pick(prob.g12), g21=pick(prob.g21),
        g22=pick(prob.g22), capacity=tuple(pick(f) for f in prob.capacity),
        lambda_1=pick(prob.lambda_1), lambda_2=pick(prob.lambda_2), tracking_scale=prob.tracking_scale)


def a7_matrices(prob: StepProblem):
    """(A7) as ``u' L u + s^2 |e + G u|^2`` for a scalar problem: returns L (4,), G (2, 4), e (2,), s^2.

    Columns of G as in eq. (12) (already multiplied by h^2): G_.1 = F_1 W_.1, G_.2 = -F_2 W_.1, G_.3 = F_3 W_.2,
    G_.4 = -F_4 W_.2.
    """
    f1, f2, f3, f4 = (float(f) for f in prob.capacity)
    g11, g12, g21, g22 = (float(v) for v in (prob.g11, prob.g12, prob.g21, prob.g22))
    gmat = np.array([[f1 * g11, -f2 * g11, f3 * g12, -f4 * g12],
                     [f1 * g21, -f2 * g21, f3 * g22, -f4 * g22]])
    lam = np.array([prob.lambda_1, prob.lambda_1, prob.lambda_2, prob.lambda_2], float)
    return lam, gmat, np.array([float(prob.e1), float(prob.e3)]), prob.tracking_scale**2


def a7_cost_and_grad(prob: StepProblem):
    lam, gmat, e, s2 = a7_matrices(prob)

    def fun(u):
        r = e + gmat @ u
        return float(lam @ (u * u) + s2 * r @ r), 2.0 * lam * u + 2.0 * s2 * gmat.T @ r

    return fun


def net_torques(prob: StepProblem, u: np.ndarray):
    f1, f2, f3, f4 = prob.capacity
    return f1 * u[0] - f2 * u[1], f3 * u[2] - f4 * u[3]


def test_step_cost_is_a7() -> None:
    # step_cost against (A7) written out, at random u (also outside the box: it is a polynomial).
    prob = random_problem("able-bodied", "radians", 50, 5)
    u = np.random.default_rng(6).uniform(-1.5, 1.5, (4, 50))
    got = step_cost(prob, u)
    for i in range(50):
        want, _ = a7_cost_and_grad(element(prob, i))(u[:, i])
        assert got[i] == pytest.approx(want, rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("subject", SUBJECTS)
def test_step_problem_is_two_euler_steps(subject: str) -> None:
    # (A2)-(A3): the angles two explicit Euler steps (A1) ahead, with P and G frozen at step n, are
    # z_{n+2} + e + Gt tau for any net torques tau.
    p = leg_params(subject)
    rng = np.random.default_rng(21)
    terms, (x1, x2, x3, x4) = random_terms(p, rng, 200)
    z1, z3 = x1 + rng.normal(0, 0.05, 200), x3 + rng.normal(0, 0.05, 200)
    prob = step_problem(terms, x1, x2, x3, x4, z1, z3, H_S, 1.0, 1.0, DEG)
    tau_k, tau_h = rng.uniform(-100, 100, 200), rng.uniform(-100, 100, 200)
    a2 = terms.p2 + terms.w11 * tau_k + terms.w12 * tau_h
    a4 = terms.p4 + terms.w21 * tau_k + terms.w22 * tau_h
    s = [x1, x2, x3, x4]
    for _ in range(2):
        s = [s[0] + H_S * s[1], s[1] + H_S * a2, s[2] + H_S * s[3], s[3] + H_S * a4]
    np.testing.assert_allclose(z1 + prob.e1 + prob.g11 * tau_k + prob.g12 * tau_h, s[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(z3 + prob.e3 + prob.g21 * tau_k + prob.g22 * tau_h, s[2], rtol=0, atol=1e-12)
    assert prob.capacity == terms.capacity


CASES = ["typical", "saturating", "zero_capacity", "lambda0", "radians"]
N_PER_CASE = 40


def _exact_activations(prob: StepProblem) -> np.ndarray:
    tk, th = solve_exact(prob)
    return activations_from_torques(tk, th, prob.capacity)


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("subject", SUBJECTS)
def test_exact_is_box_minimiser(subject: str, case: str) -> None:
    prob = random_problem(subject, case, N_PER_CASE, 100 + CASES.index(case) + 10 * SUBJECTS.index(subject))
    u_exact = _exact_activations(prob)
    assert np.all((u_exact >= 0) & (u_exact <= 1))
    tk, th = solve_exact(prob)
    # The torques returned are those of the activations (nothing lost in the split).
    np.testing.assert_allclose(np.stack(net_torques(prob, u_exact)), np.stack([tk, th]), rtol=0, atol=1e-9)
    # Never co-contracts.
    assert np.all(np.minimum(u_exact[0], u_exact[1]) == 0) and np.all(np.minimum(u_exact[2], u_exact[3]) == 0)

    rng = np.random.default_rng(0)
    worst_cost, worst_u, worst_tau, worst_kkt = 0.0, 0.0, 0.0, 0.0
    for i in range(N_PER_CASE):
        pi = element(prob, i)
        f = np.array([float(v) for v in pi.capacity])
        if not f.any():  # no muscle can act: nothing to optimise
            assert np.all(u_exact[:, i] == 0)
            continue
        fun = a7_cost_and_grad(pi)
        c_exact, grad = fun(u_exact[:, i])
        # (1) Against L-BFGS-B from several starts, with the analytic gradient of the literal (A7).
        best = None
        for u0 in (np.zeros(4), np.full(4, 0.5), np.ones(4), rng.uniform(0, 1, 4)):
            res = minimize(fun, u0, jac=True, method="L-BFGS-B", bounds=[(0, 1)] * 4,
                           options=dict(ftol=1e-15, gtol=1e-13, maxiter=2000))
            if best is None or res.fun < best.fun:
                best = res
        # Cost scale: the cost of doing nothing (u = 0), s^2 |e|^2.  Measured gaps are ~1e-16 of it.
        scale = fun(np.zeros(4))[0]
        worst_cost = max(worst_cost, (c_exact - best.fun) / scale)
        assert c_exact <= best.fun + 1e-12 * scale, (i, c_exact, best.fun)
        # Torques are unique (the tracking term is strictly convex in tau: Gt is invertible); activations are
        # unique only when both lambdas are positive.
        tau_opt = np.array(net_torques(pi, best.x), float)
        tau_ex = np.array([float(tk[i]), float(th[i])])
        # Closeness is limited by the optimiser's convergence (measured: |du| <= 3e-9, |dtau| <= 2e-9 F_max).
        worst_tau = max(worst_tau, np.max(np.abs(tau_opt - tau_ex)) / f.max())
        assert np.allclose(tau_opt, tau_ex, rtol=0, atol=1e-6 * f.max()), (i, tau_opt, tau_ex)
        if float(pi.lambda_1) > 0 and float(pi.lambda_2) > 0:
            worst_u = max(worst_u, np.max(np.abs(best.x - u_exact[:, i])))
            np.testing.assert_allclose(u_exact[:, i], best.x, rtol=0, atol=1e-6)
        # (2) KKT conditions of the convex problem (sufficient for the global minimum): the gradient vanishes
        # on free coordinates, points into the box at active bounds.
        # Scale: the gradient at u = 0; measured violations are ~1e-15 of it (rounding).
        gscale = np.max(np.abs(fun(np.zeros(4))[1]))
        u = u_exact[:, i]
        viol = np.where(u <= 0, np.maximum(-grad, 0), np.where(u >= 1, np.maximum(grad, 0), np.abs(grad)))
        worst_kkt = max(worst_kkt, np.max(viol) / gscale)
        assert np.max(viol) <= 1e-11 * gscale, (i, u, grad)

    if case == "saturating":
        assert np.mean(np.any(u_exact >= 1.0, axis=0)) > 0.5  # the case does exercise the upper bound
    if case == "zero_capacity":
        for j, f in enumerate(prob.capacity):
            assert np.all(u_exact[j][f == 0] == 0)
    print(f"{subject}/{case}: exact-optimiser cost {worst_cost:.2e} (rel), |du| {worst_u:.2e}, "
          f"|dtau|/F {worst_tau:.2e}, KKT {worst_kkt:.2e}")


def _pair_parameter(tau, f_pos, f_neg):
    """t with (u_pos, u_neg) = (F_pos t, -F_neg t) from the clipped net torque; NaN where it cannot be told."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(tau > 0, tau / f_pos**2, np.where(tau < 0, tau / f_neg**2, np.nan))


def _unconstrained_clip_step(prob: StepProblem, k: float = 1e-6) -> np.ndarray:
    """Recover solve_clip's unconstrained step (A9) from its clipped output.

    The stationary point of (A7) is linear in e and, for each pair, u_flexor / F_flexor = -u_extensor / F_extensor
    (the pair's two columns of G are opposite), so a pair is (u_f, u_e) = (F_f t, -F_e t).  With e scaled down by
    k no activation reaches 1, and the clipped net torque is the positive member's share alone: F_f^2 t if t > 0,
    else F_e^2 t.  Where that member has no capacity the torque is 0; the problem with -k e then gives -t.
    """
    f1, f2, f3, f4 = prob.capacity
    ts = []
    for sign in (1.0, -1.0):
        small = replace(prob, e1=sign * k * np.asarray(prob.e1), e3=sign * k * np.asarray(prob.e3))
        tk, th = solve_clip(small)
        ts.append((sign * _pair_parameter(tk, f1, f2), sign * _pair_parameter(th, f3, f4)))
    t_k = np.where(np.isfinite(ts[0][0]), ts[0][0], ts[1][0])
    t_h = np.where(np.isfinite(ts[0][1]), ts[0][1], ts[1][1])
    t_k = np.where(np.isfinite(t_k), t_k, 0.0)  # both members without capacity: the pair does not exist
    t_h = np.where(np.isfinite(t_h), t_h, 0.0)
    u = np.stack([f1 * t_k, -f2 * t_k, f3 * t_h, -f4 * t_h])
    assert np.max(np.abs(u)) < 1  # the scaled-down step was not clipped at 1
    return u / k


@pytest.mark.parametrize("case", ["typical", "saturating", "radians"])
@pytest.mark.parametrize("subject", SUBJECTS)
def test_clip_solves_a9_and_is_never_better_than_exact(subject: str, case: str) -> None:
    prob = random_problem(subject, case, 200, 300 + CASES.index(case) + 10 * SUBJECTS.index(subject))
    if case == "radians":  # solve_clip needs lambda > 0
        prob = replace(prob, lambda_1=np.maximum(prob.lambda_1, 1e-5))

    # (A9) by central finite differences of step_cost at the recovered unconstrained step.
    u_star = _unconstrained_clip_step(prob)
    step = 1e-5
    grad_fd = np.empty_like(u_star)
    for j in range(4):
        du = np.zeros((4, 1))
        du[j] = step
        grad_fd[j] = (step_cost(prob, u_star + du) - step_cost(prob, u_star - du)) / (2 * step)
    gscale = np.max(np.abs([a7_cost_and_grad(element(prob, i))(np.zeros(4))[1] for i in range(200)]), axis=1)
    fd_rel = np.max(np.abs(grad_fd) / gscale)
    # Relative to the gradient at u = 0.  The cost is quadratic, so central differences are exact up to rounding,
    # eps * cost / step: measured <= 7e-10 of the scale (largest in the saturating case, where the cost is large).
    assert fd_rel < 1e-7, f"stationarity residual {fd_rel:.2e}"

    # The same stationary point from a direct solve of (A9): (L + s^2 G'G) u = -s^2 G'e; then (A10) clips it.
    clip_k, clip_h = solve_clip(prob)
    for i in range(200):
        lam, gmat, e, s2 = a7_matrices(element(prob, i))
        u_a9 = np.linalg.solve(np.diag(lam) + s2 * gmat.T @ gmat, -s2 * gmat.T @ e)
        np.testing.assert_allclose(u_star[:, i], u_a9, rtol=1e-7, atol=1e-9 * np.max(np.abs(u_a9)))
        want = net_torques(element(prob, i), np.clip(u_a9, 0, 1))
        np.testing.assert_allclose([clip_k[i], clip_h[i]], want, rtol=1e-9, atol=1e-9)

    # Exact is never worse than clip on the same cost, and clip is measurably worse on many problems
    # (it discards the antagonist's share of the unconstrained solution).
    u_clip = activations_from_torques(*solve_clip(prob), prob.capacity)
    c_clip, c_exact = step_cost(prob, u_clip), step_cost(prob, _exact_activations(prob))
    assert np.all(c_exact <= c_clip + 1e-12 * (1 + np.abs(c_clip)))
    assert np.mean(c_exact < c_clip * (1 - 1e-6)) > 0.5


@pytest.mark.parametrize("case", CASES)
def test_batch_equals_elementwise(case: str) -> None:
    prob = random_problem("able-bodied", case, 60, 500 + CASES.index(case))
    tk, th = solve_exact(prob)
    u = activations_from_torques(tk, th, prob.capacity)
    cost = step_cost(prob, u)
    clip_ok = case not in ("lambda0", "radians")
    if clip_ok:
        ck, ch = solve_clip(prob)
    for i in range(60):
        pi = element(prob, i)
        tki, thi = solve_exact(pi)
        np.testing.assert_allclose([tki, thi], [tk[i], th[i]], rtol=1e-12, atol=1e-12)
        ui = activations_from_torques(tki, thi, pi.capacity)
        np.testing.assert_allclose(ui, u[:, i], rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(step_cost(pi, ui), cost[i], rtol=1e-12, atol=1e-14)
        if clip_ok:
            np.testing.assert_allclose(solve_clip(pi), [ck[i], ch[i]], rtol=1e-12, atol=1e-12)

    # A 2-D batch (e.g. strides x parameter variations) gives the same as the flat one.
    def reshape(v):
        v = np.asarray(v)
        return v.reshape(6, 10) if v.ndim else v

    prob2 = StepProblem(
        e1=reshape(prob.e1), e3=reshape(prob.e3), g11=reshape(prob.g11), g12=reshape(prob.g12),
        g21=reshape(prob.g21), g22=reshape(prob.g22), capacity=tuple(reshape(f) for f in prob.capacity),
        lambda_1=reshape(prob.lambda_1), lambda_2=reshape(prob.lambda_2), tracking_scale=prob.tracking_scale)
    tk2, th2 = solve_exact(prob2)
    np.testing.assert_allclose(tk2.ravel(), tk, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(th2.ravel(), th, rtol=1e-12, atol=1e-12)


def _swap_pairs(prob: StepProblem) -> StepProblem:
    f1, f2, f3, f4 = prob.capacity
    return replace(prob, e1=-np.asarray(prob.e1), e3=-np.asarray(prob.e3), capacity=(f2, f1, f4, f3))


@pytest.mark.parametrize("case", CASES)
def test_exact_mirror_symmetry(case: str) -> None:
    # (A7) in net torques is unchanged by e -> -e, tau -> -tau with flexor and extensor capacities swapped, so the
    # minimiser of the mirrored problem is the negated one; and e = 0 needs no activation at all.
    prob = random_problem("sci-t10", case, 200, 700 + CASES.index(case))
    tk, th = solve_exact(prob)
    mk, mh = solve_exact(_swap_pairs(prob))
    f_max = np.max(np.stack(prob.capacity), axis=0)
    assert np.all(np.abs(mk + tk) <= 1e-9 * (1 + f_max)), np.max(np.abs(mk + tk) / (1 + f_max))
    assert np.all(np.abs(mh + th) <= 1e-9 * (1 + f_max)), np.max(np.abs(mh + th) / (1 + f_max))
    zk, zh = solve_exact(replace(prob, e1=np.zeros(200), e3=np.zeros(200)))
    assert np.all(zk == 0) and np.all(zh == 0)


@pytest.mark.parametrize("subject", SUBJECTS)
def test_exact_on_the_quadrant_boundary(subject: str) -> None:
    # Errors built so that the minimiser has tau_K = 0 exactly (the knee pair off) and tau_H = t* strictly inside:
    # with tau_K = 0 the 1-D optimum in tau_H is -q2 / (h22 + lambda_2 / F^2), and the slope in tau_K there,
    # 2 (q1 + h12 t*), is zero when q = (-h12 t*, -(h22 + lambda_2 / F^2) t*).  q = s^2 Gt' e gives e.
    base = random_problem(subject, "typical", 100, 900 + SUBJECTS.index(subject))
    rng = np.random.default_rng(901)
    f1, f2, f3, f4 = (np.asarray(f) for f in base.capacity)
    ok = (f1 > 1) & (f2 > 1) & (f3 > 1) & (f4 > 1)
    t_star = np.where(rng.random(100) < 0.5, 0.4 * f3, -0.4 * f4)
    s2 = base.tracking_scale**2
    h11 = s2 * (base.g11**2 + base.g21**2)
    h12 = s2 * (base.g11 * base.g12 + base.g21 * base.g22)
    h22 = s2 * (base.g12**2 + base.g22**2)
    pen = base.lambda_2 / np.where(t_star > 0, f3, f4) ** 2
    q1, q2 = -h12 * t_star, -(h22 + pen) * t_star
    det = base.g11 * base.g22 - base.g12 * base.g21  # e = Gt'^-1 q / s^2
    e1 = (base.g22 * q1 - base.g21 * q2) / det / s2
    e3 = (-base.g12 * q1 + base.g11 * q2) / det / s2
    prob = replace(base, e1=e1, e3=e3)
    tk, th = solve_exact(prob)
    assert np.all(h11 > 0)
    assert ok.sum() > 50
    assert np.all(np.abs(tk[ok]) <= 1e-8 * f1[ok]), np.max(np.abs(tk[ok]) / f1[ok])
    np.testing.assert_allclose(th[ok], t_star[ok], rtol=1e-8)
