"""The four-muscle leg (the paper's) against the six-muscle leg (with the biarticular hamstrings and rectus
femoris, ``docs/muscles.md``), method dp, on the same walks.

Walks: the shipped trajectory (its first ``--strides`` strides) and the real CSU treadmill trial imported from
``../shared/data`` (its two strides), force at the centre of pressure.  Subjects: each paper subject and its
six-muscle template (``six-muscle-able-bodied``, ``six-muscle-sci-t10``), split from it.  For each:

* mean knee and hip tracking errors [deg];
* the optimum's cost J (A5) per stride, each leg with its own activation weights (lambda 1, errors in degrees);
* the total squared activation per stride, ``h sum_n sum_i u_i^2`` [s];
* where the biarticular muscles work: the gait-cycle position [%] of the peak of each one's mean activation over
  the strides, and the share of the cycle [%] over which that mean exceeds 0.05;
* dp's time per stride, the whole batch at once, one core: the four-muscle leg on the general box-QP path (the
  path every set without pairs takes, ``DPOptions(net_torque_path=False)``) and on its exact net-torque path, and
  the six-muscle leg (general path), with the iterations each took (backward and forward passes of the batch) and
  the time per iteration; and, as a check of the general path, the four-muscle leg's cost on it over
  its cost on the net-torque path.

Usage: python benchmarks/bench_muscle_sets.py [--strides 20] [--repeats 1]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.dp_walks import csu_walk, dp_problem, leg_params, shipped_walk
from fesgait.analysis.tracking_errors import mean_angle_errors
from fesgait.config.settings import load_settings
from fesgait.control.dp import DPOptions, track_dp
from fesgait.control.dp.problem import trajectory_cost
from fesgait.control.loop import ControllerSettings, TrackingProblem, TrackingResult
from fesgait.model.params import LegParams
from fesgait.signals.batch import build_tracking_problem

#: A mean activation above this counts as the muscle working [-].
WORKING = 0.05
#: Points of the gait cycle the strides are resampled on.
CYCLE = np.linspace(0.0, 100.0, 101)


def run(params: LegParams, prob: TrackingProblem, options: DPOptions, repeats: int
        ) -> tuple[TrackingResult, float, int]:
    """dp's result, the median wall time [s] over ``repeats`` runs and its iterations (backward and forward
    passes of the batch)."""
    times, result, passes = [], None, [0]
    for _ in range(repeats):
        passes[0] = 0
        t0 = time.perf_counter()
        result = track_dp(params, prob, ControllerSettings(method="dp"), options,
                          lambda i, n: passes.__setitem__(0, passes[0] + 1))
        times.append(time.perf_counter() - t0)
    assert result is not None
    return result, statistics.median(times), passes[0]


def cost(params: LegParams, prob: TrackingProblem, result: TrackingResult) -> np.ndarray:
    """J (A5) per stride with the set's own weights (lambda 1)."""
    return np.asarray(trajectory_cost(dp_problem(params, prob), result.states, np.nan_to_num(result.activation)))


def squared_activation_s(prob: TrackingProblem, result: TrackingResult) -> np.ndarray:
    """``h sum_n sum_i u_i^2`` per stride [s]."""
    u = np.nan_to_num(result.activation)
    out = np.zeros(prob.n_batch)
    for b, n in enumerate(prob.n_steps):
        out[b] = prob.step_s * float((u[:n, :, b] ** 2).sum())
    return out


def cycle_profile(prob: TrackingProblem, result: TrackingResult, channel: int) -> np.ndarray:
    """Mean activation of one channel over the strides on :data:`CYCLE` [-]."""
    rows = []
    for b, n in enumerate(prob.n_steps):
        u = np.nan_to_num(result.activation[:n, channel, b])
        rows.append(np.interp(CYCLE, np.linspace(0.0, 100.0, n), u))
    return np.mean(rows, axis=0)


def where_used(prob: TrackingProblem, result: TrackingResult, channel: int) -> str:
    """``peak at P % (mean u M), working W % of the cycle``."""
    prof = cycle_profile(prob, result, channel)
    peak = int(np.argmax(prof))
    return f"peak {CYCLE[peak]:.0f} % ({prof[peak]:.2f}), > {WORKING} over {100 * np.mean(prof > WORKING):.0f} %"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--strides", type=int, default=20, help="strides of the shipped walk")
    ap.add_argument("--repeats", type=int, default=1, help="timed runs per case (median reported)")
    args = ap.parse_args()
    settings = load_settings()
    shipped = shipped_walk(settings)
    walks = [(f"shipped ({args.strides})", shipped, shipped.strides[:args.strides])]
    if (csu := csu_walk(settings)) is not None:
        walks.append((f"CSU ({len(csu.strides)})", csu, csu.strides))
    print("| walk | subject | leg | knee / hip error [deg] | J per stride | sum u^2 h per stride [s] | "
          "ms per stride (iterations): general / net-torque path | hamstrings | rectus femoris |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for label, prep, strides in walks:
        for subject in ("able-bodied", "sci-t10"):
            four, six = leg_params(subject), leg_params(f"six-muscle-{subject}")
            prob = build_tracking_problem(prep, strides, four, "cop")
            n = prob.n_batch
            r4g, t4g, i4g = run(four, prob, DPOptions(net_torque_path=False), args.repeats)
            r4f, t4f, i4f = run(four, prob, DPOptions(), args.repeats)
            r6, t6, i6 = run(six, prob, DPOptions(), args.repeats)
            for leg, params, res, times in (("4", four, r4g, f"{1000 * t4g / n:.0f} ({i4g}) / {1000 * t4f / n:.0f} "
                                                               f"({i4f})"),
                                            ("6", six, r6, f"{1000 * t6 / n:.0f} ({i6}) / -")):
                k, h = mean_angle_errors(prob, res)
                use = (f"{where_used(prob, res, 4)} | {where_used(prob, res, 5)}" if params.muscles.n == 6
                       else "- | -")
                print(f"| {label} | {subject} | {leg} | {np.rad2deg(k):.3f} / {np.rad2deg(h):.3f} | "
                      f"{np.mean(cost(params, prob, res)):.2f} | {np.mean(squared_activation_s(prob, res)):.4f} | "
                      f"{times} | {use} |")
            same = np.mean(cost(four, prob, r4g)) / np.mean(cost(four, prob, r4f))
            per_iteration = (t6 / i6) / (t4g / i4g)
            print(f"| {label} | {subject} | 6 / 4 | time {t6 / t4g:.2f}x the general path ({per_iteration:.2f}x per "
                  f"iteration), {t6 / t4f:.2f}x the net-torque path | (4 muscles: J general / net-torque path "
                  f"{same:.4f}) | | | | |", flush=True)


if __name__ == "__main__":
    main()
