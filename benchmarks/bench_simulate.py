"""Speed and memory of the controllers (`exact`, `clip`, and `dp` up to 230 strides) against a naive scipy loop.

Prints stride-steps per second (median of repeated runs) at batch sizes 1, 230 and 10,000 strides, the ratios that
the targets are stated in (measured in this same run, so machine noise cancels), and the peak memory of a
10,000-stride run (in a fresh process).  Everything runs on one core.

The strides are those of the shipped trajectory (trajectories/treadmill-230.csv), repeated to fill the batch,
with the able-bodied subject and the default settings.

Usage: python benchmarks/bench_simulate.py [--repeats N] [--naive-strides N]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from fesgait.config.settings import Settings
from fesgait.config.subject import load_subject
from fesgait.control.loop import ControllerSettings, TrackingProblem, initial_state
from fesgait.control.methods import run_controller
from fesgait.control.onestep import step_cost, step_problem
from fesgait.io.trajectory_csv import read_trajectory_csv
from fesgait.model.dynamics import ExternalInputs, dynamics_terms
from fesgait.model.segments import segment_coefficients
from fesgait.signals.batch import build_tracking_problem
from fesgait.signals.prepare import prepare_trajectory

ROOT = Path(__file__).resolve().parents[1]
TRAJECTORY = ROOT / "trajectories" / "treadmill-230.csv"
SUBJECT = ROOT / "subjects" / "able-bodied.yaml"


def make_problem(n_batch: int) -> tuple[object, TrackingProblem]:
    settings = Settings()
    prep = prepare_trajectory(read_trajectory_csv(TRAJECTORY), settings)
    params = load_subject(SUBJECT).to_leg_params()
    strides = [prep.strides[i % len(prep.strides)] for i in range(n_batch)]
    grf = "cop" if prep.has_cop else "shank-end"
    return params, build_tracking_problem(prep, strides, params, grf)


def rate(params: object, prob: TrackingProblem, method: str, repeats: int) -> float:
    """Median stride-steps per second over ``repeats`` runs."""
    steps = int(prob.n_steps.sum())
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run_controller(params, prob, ControllerSettings(method=method))  # type: ignore[arg-type]
        times.append(time.perf_counter() - t0)
    return steps / statistics.median(times)


def naive_rate(params: object, prob: TrackingProblem, n_strides: int) -> float:
    """What a user would otherwise write: a Python loop over strides and samples, scipy.optimize at each step.

    Same model, same cost (A7), same bounds; the optimiser is L-BFGS-B from the previous step's activations.
    """
    coef = segment_coefficients(params)  # type: ignore[arg-type]
    h = prob.step_s
    inp = prob.inputs
    steps = 0
    t0 = time.perf_counter()
    for b in range(n_strides):
        x1, x2, x3, x4 = (float(v[b]) for v in initial_state(prob.z1, prob.z3, h))
        u = np.zeros(4)
        for n in range(int(prob.n_steps[b])):
            if not np.isfinite(prob.z1[n + 2, b]):
                break
            ext = ExternalInputs(*(float(getattr(inp, f)[n, b]) for f in (
                "trunk_rad", "trunk_vel_rad_s", "hip_acc_x_m_s2", "hip_acc_y_m_s2", "grf_x_n", "grf_y_n")),
                cop_rel_x_m=None if inp.cop_rel_x_m is None else float(inp.cop_rel_x_m[n, b]),
                cop_rel_y_m=None if inp.cop_rel_y_m is None else float(inp.cop_rel_y_m[n, b]))
            terms = dynamics_terms(params, coef, x1, x2, x3, x4, ext)  # type: ignore[arg-type]
            sp = step_problem(terms, x1, x2, x3, x4, prob.z1[n + 2, b], prob.z3[n + 2, b], h, 1.0, 1.0,
                              180 / np.pi)
            u = minimize(lambda v, sp=sp: float(step_cost(sp, v)), u, method="L-BFGS-B",
                         bounds=[(0.0, 1.0)] * 4).x
            f1, f2, f3, f4 = terms.capacity
            tk, th = f1 * u[0] - f2 * u[1], f3 * u[2] - f4 * u[3]
            a2 = terms.p2 + terms.w11 * tk + terms.w12 * th
            a4 = terms.p4 + terms.w21 * tk + terms.w22 * th
            x1, x2, x3, x4 = x1 + h * x2, x2 + h * a2, x3 + h * x4, x4 + h * a4
            steps += 1
    return steps / (time.perf_counter() - t0)


def peak_memory_mib(n_batch: int) -> tuple[float, float]:
    """Memory of an `exact` run on n_batch strides, in a fresh process [MiB].

    Returns the peak of the solver's own allocations (tracemalloc, which numpy reports to) and the peak resident
    size of the whole process (inputs, interpreter and libraries included).
    """
    code = (
        "import resource, sys, tracemalloc; sys.path.insert(0, {root!r}); "
        "from benchmarks.bench_simulate import make_problem; "
        "from fesgait.control.loop import ControllerSettings, track; "
        "p, prob = make_problem({n}); tracemalloc.start(); track(p, prob, ControllerSettings()); "
        "print(tracemalloc.get_traced_memory()[1] / 2**20, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)"
    )
    res = subprocess.run([sys.executable, "-c", code.format(root=str(ROOT), n=n_batch)],
                         capture_output=True, text=True, check=True, env={**os.environ})
    solver, rss = (float(v) for v in res.stdout.strip().splitlines()[-1].split())
    return solver, rss


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="runs per figure (median reported)")
    ap.add_argument("--naive-strides", type=int, default=3, help="strides for the naive scipy loop")
    ap.add_argument("--json", type=Path, help="also write the figures as JSON")
    args = ap.parse_args()

    figures: dict[str, float] = {}
    print(f"{'batch':>7} {'method':>6} {'stride-steps/s':>16}")
    for n_batch in (1, 230, 10_000):
        params, prob = make_problem(n_batch)
        reps = args.repeats if n_batch < 10_000 else max(3, args.repeats // 2)
        for method in ("exact", "clip", "dp"):
            if method == "dp" and n_batch > 230:
                continue  # dp's figures at this size would take minutes; bench_dp.py covers dp in depth
            r = rate(params, prob, method, reps if method != "dp" else 3)
            figures[f"{method}_{n_batch}"] = r
            print(f"{n_batch:>7} {method:>6} {r:>16,.0f}")
    params, prob = make_problem(args.naive_strides)
    naive = statistics.median(naive_rate(params, prob, args.naive_strides) for _ in range(3))
    figures["naive"] = naive
    print(f"{'naive':>7} {'scipy':>6} {naive:>16,.0f}   (L-BFGS-B per sample, {args.naive_strides} strides)")
    solver_mib, rss_mib = peak_memory_mib(10_000)
    figures["solver_peak_mib_10000"], figures["process_peak_mib_10000"] = solver_mib, rss_mib
    print()
    print(f"exact at 10,000 strides:           {figures['exact_10000']:,.0f} stride-steps/s (target >= 1,000,000)")
    print(f"clip / exact time ratio at 10,000: {figures['clip_10000'] / figures['exact_10000']:.2f}"
          " (target: exact within 2x of clip, i.e. <= 2)")
    print(f"exact / naive at 230 strides:      {figures['exact_230'] / naive:,.0f}x (target >= 100x)")
    print(f"peak memory, 10,000 strides:       {solver_mib:,.0f} MiB allocated by the solver, "
          f"{rss_mib:,.0f} MiB peak resident for the whole process")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")


if __name__ == "__main__":
    main()
