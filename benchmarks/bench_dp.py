"""Method dp against the one-step controller and against CasADi + IPOPT on the same discretised problem.

For the CSU treadmill trial and the shipped 230-stride trajectory, both subjects, the ground reaction at the
shank's end and at the centre of pressure:

* mean knee and hip errors of ``exact`` and ``dp`` over all strides and their ratio (targets: dp at most 1/10 of
  exact's for the able-bodied subject, at most 1/3 for the SCI subject);
* time per stride of ``exact`` and ``dp`` in the batch of all strides (one core);
* on the first ``--ipopt-strides`` strides, the whole-stride cost of dp against IPOPT's (started from the desired
  motion with inverse-dynamics activations, dp's own first trajectory) and IPOPT's time per stride (targets: dp's
  cost within 5 % of IPOPT's; dp's time per stride at most 1/100 of IPOPT's).

Needs CasADi (``pip install casadi``), a benchmark dependency only.
Usage: python benchmarks/bench_dp.py [--ipopt-strides N] [--repeats N]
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

from benchmarks.dp_walks import CSU, csu_walk, dp_problem, leg_params, shipped_walk
from benchmarks.ipopt_reference import solve_stride
from fesgait.analysis.tracking_errors import mean_angle_errors
from fesgait.config.settings import load_settings
from fesgait.control.dp.nominal import desired_states, inverse_dynamics_inputs
from fesgait.control.dp.problem import trajectory_cost
from fesgait.control.loop import ControllerSettings, TrackingProblem
from fesgait.control.methods import run_controller
from fesgait.signals.batch import build_tracking_problem


def timed(params: object, prob: TrackingProblem, method: str, repeats: int) -> tuple[object, float]:
    times, result = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = run_controller(params, prob, ControllerSettings(method=method))  # type: ignore[arg-type]
        times.append(time.perf_counter() - t0)
    return result, statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ipopt-strides", type=int, default=2, help="strides per case solved by IPOPT")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs per case (median reported)")
    args = ap.parse_args()
    settings = load_settings()
    csu = csu_walk(settings)
    if csu is None:
        sys.exit(f"bench_dp.py needs the CSU treadmill trial: {CSU} does not exist")
    walks = [("CSU trial", csu), ("shipped 230", shipped_walk(settings))]
    print(f"{'trajectory':<12} {'subject':<12} {'force at':<9} {'exact knee/hip':>16} {'dp knee/hip':>18} "
          f"{'ratio':>13} {'ms/stride exact/dp':>19} {'IPOPT s/stride':>15} {'dp/IPOPT time':>13} "
          f"{'J dp/IPOPT':>11}  IPOPT status")
    for label, prep in walks:
        for subject in ("able-bodied", "sci-t10"):
            params = leg_params(subject)
            for grf in ("shank-end", "cop"):
                prob = build_tracking_problem(prep, prep.strides, params, grf)
                exact, t_exact = timed(params, prob, "exact", args.repeats)
                dp, t_dp = timed(params, prob, "dp", args.repeats)
                ek, eh = mean_angle_errors(prob, exact)  # type: ignore[arg-type]
                dk, dh = mean_angle_errors(prob, dp)  # type: ignore[arg-type]
                n = prob.n_batch
                dpp = dp_problem(params, prob)
                j_dp = trajectory_cost(dpp, dp.states, dp.activation)  # type: ignore[attr-defined]
                x_des = desired_states(prob)
                u_id = inverse_dynamics_inputs(dpp, x_des)
                ipopt_t, ratios, statuses = [], [], []
                for b in range(min(args.ipopt_strides, n)):
                    m = int(prob.n_steps[b])
                    sol = solve_stride(params, prob, b, 1.0, 1.0, 180 / np.pi, x_des[:m + 1, :, b],  # type: ignore[arg-type]
                                       u_id[:m, :, b])
                    ipopt_t.append(sol.seconds)
                    ratios.append(j_dp[b] / sol.cost)
                    statuses.append(f"{sol.status.split(' (')[0]} (residual {sol.dynamics_residual:.0e})")
                if ipopt_t:  # --ipopt-strides 0: dp against exact only (CasADi need not be installed)
                    t_ipopt = statistics.median(ipopt_t)
                    ipopt = f"{t_ipopt:>15.2f} {t_dp / n / t_ipopt:>13.4f} {max(ratios):>11.4f}  {'; '.join(statuses)}"
                else:
                    ipopt = f"{'-':>15} {'-':>13} {'-':>11}  not run"
                print(f"{label:<12} {subject:<12} {grf:<9} {ek:>7.5f}/{eh:<8.5f} {dk:>8.6f}/{dh:<9.6f} "
                      f"{dk / ek:>6.3f}/{dh / eh:<6.3f} {1000 * t_exact / n:>8.2f}/{1000 * t_dp / n:<10.1f} {ipopt}")


if __name__ == "__main__":
    main()
