"""Speed and memory of ``fesgait sensitivity``: one batch against the same variations run one by one.

A 100-variation sweep (the baseline, then the torque-angle polynomials c_i0-2 at 11 changes from -45% to +45%
times the ground-reaction timing at 9 shifts from -5% to +5% of the mean stride) over the 230 strides of the
shipped trajectory with the able-bodied subject: 23,000 stride-runs.  Prints

- throughput of the batch (``run_variations``, activations to a no-op sink as the command writes them to disk)
  and of the same variations run one at a time through ``fesgait.simulation.simulate`` (varied subject, shifted
  trajectory, each a 230-stride batch), in stride-runs per second, medians of repeated runs measured in this same
  process, and their ratio;
- peak memory of each (tracemalloc, which numpy reports to, in a fresh process), the chunk-memory estimate
  that sizes the chunks against the measured peak, and the peak with a smaller budget (more chunks).

Everything runs on one core.  Usage: python benchmarks/bench_sensitivity.py [--repeats N] [--one-by-one N]
(--one-by-one: time only the first N variations one by one; the rate is per stride-run either way).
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
from typing import Any

from fesgait.analysis.sensitivity.apply import shift_trajectory
from fesgait.analysis.sensitivity.runner import (
    SweepSetup,
    bytes_per_run,
    chunk_overhead_bytes,
    plan_chunks,
    run_variations,
)
from fesgait.analysis.sensitivity.selectors import Variation, plan_variations
from fesgait.analysis.sensitivity.sweep import sweep_setup
from fesgait.config.settings import Settings
from fesgait.config.subject import Subject
from fesgait.jobs import load_inputs
from fesgait.model.params import CHANNELS
from fesgait.simulation import simulate

ROOT = Path(__file__).resolve().parents[1]
TRAJECTORY = ROOT / "trajectories" / "treadmill-230.csv"
SUBJECT = ROOT / "subjects" / "able-bodied.yaml"
SWEEP = [[("c_i0-2", "-45%:+45%:11"), ("grf_shift", "-5%:+5%:9")]]
#: A smaller memory budget, to show that the chunks keep the peak below it [GB].
SMALL_BUDGET_GB = 0.25


def prepare() -> tuple[Subject, Any, Settings, list[Variation], SweepSetup]:
    settings = Settings()
    inputs = load_inputs(SUBJECT, TRAJECTORY, settings)
    variations = plan_variations(SWEEP)[:100]
    setup, _ = sweep_setup(inputs.subject, inputs.prepared, settings)
    return inputs.subject, inputs.prepared, settings, variations, setup


def varied_subject(subject: Subject, variation: Variation) -> Subject:
    """The subject file a clinician would write for one variation (muscle coefficients only, as in SWEEP)."""
    data = subject.model_dump()
    for member, factor in variation.factors().items():
        i, j = int(member[2]), int(member[3])
        data["muscles"][CHANNELS[i - 1]][f"c_{i}{j}"] *= factor
    return Subject.model_validate(data)


def batch_seconds(setup: SweepSetup, variations: list[Variation]) -> tuple[float, float]:
    """Wall-clock and CPU time [s] of the whole sweep in one batch."""
    t0, c0 = time.perf_counter(), time.process_time()
    run_variations(setup, variations, sink=lambda v, a0, block: None)
    return time.perf_counter() - t0, time.process_time() - c0


def one_by_one_seconds(subject: Subject, prep: Any, settings: Settings, variations: list[Variation]
                       ) -> tuple[float, float]:
    """Wall-clock and CPU time [s] of the variations run one at a time through simulate."""
    t0, c0 = time.perf_counter(), time.process_time()
    for v in variations:
        simulate(varied_subject(subject, v), shift_trajectory(prep, v.shift_pct("grf_shift"), 0.0), settings)
    return time.perf_counter() - t0, time.process_time() - c0


def peak_mib(kind: str, n_one: int, budget_gb: float | None = None) -> float:
    """Peak traced memory [MiB] of the batch (optionally with another memory budget) or of the one-by-one loop,
    in a fresh process."""
    code = (
        "import sys, tracemalloc, dataclasses; sys.path.insert(0, {root!r}); "
        "import benchmarks.bench_sensitivity as b; subject, prep, settings, vs, setup = b.prepare(); "
        + ("" if budget_gb is None else "setup = dataclasses.replace(setup, max_memory_bytes={budget} * 1e9); ")
        + "tracemalloc.start(); base = tracemalloc.get_traced_memory()[0]; "
        + ("b.batch_seconds(setup, vs); " if kind == "batch" else
           "b.one_by_one_seconds(subject, prep, settings, vs[:{n}]); ")
        + "print((tracemalloc.get_traced_memory()[1] - base) / 2**20)"
    )
    res = subprocess.run([sys.executable, "-c", code.format(root=str(ROOT), n=n_one, budget=budget_gb)],
                         capture_output=True, text=True, check=True, env={**os.environ})
    return float(res.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="runs per figure (median reported)")
    ap.add_argument("--one-by-one", type=int, default=100, help="variations timed one by one (default all 100)")
    ap.add_argument("--json", type=Path, help="also write the figures as JSON")
    args = ap.parse_args()
    subject, prep, settings, variations, setup = prepare()
    n_strides = len(prep.strides)
    runs = len(variations) * n_strides
    n_one = min(args.one_by_one, len(variations))
    batch_runs = [batch_seconds(setup, variations) for _ in range(args.repeats)]
    one_runs = [one_by_one_seconds(subject, prep, settings, variations[:n_one])
                for _ in range(max(1, args.repeats // 2))]
    batch, batch_cpu = (statistics.median(t[k] for t in batch_runs) for k in (0, 1))
    one, one_cpu = (statistics.median(t[k] for t in one_runs) for k in (0, 1))
    n_one_runs = n_one * n_strides
    mem_batch, mem_one = peak_mib("batch", n_one), peak_mib("one", n_one)
    mem_small = peak_mib("batch", n_one, SMALL_BUDGET_GB)
    small_chunks = len(plan_chunks(len(variations), n_strides, bytes_per_run(setup.n_rows), chunk_overhead_bytes(
        prep.time_s.size, n_strides, setup.n_rows), SMALL_BUDGET_GB * 1e9))
    estimate_mib = (runs * bytes_per_run(setup.n_rows) + chunk_overhead_bytes(
        prep.time_s.size, n_strides, setup.n_rows)) / 2**20
    figures = {"variations": len(variations), "strides": n_strides, "stride_runs": runs,
               "batch_wall_s": batch, "batch_cpu_s": batch_cpu, "one_by_one_variations_timed": n_one,
               "one_by_one_wall_s": one, "one_by_one_cpu_s": one_cpu,
               "speed_ratio_wall": (runs / batch) / (n_one_runs / one),
               "speed_ratio_cpu": (runs / batch_cpu) / (n_one_runs / one_cpu),
               "batch_peak_mib": mem_batch, "one_by_one_peak_mib": mem_one, "chunk_estimate_mib": estimate_mib,
               "small_budget_gb": SMALL_BUDGET_GB, "small_budget_chunks": small_chunks,
               "small_budget_peak_mib": mem_small}
    print(f"{len(variations)} variations x {n_strides} strides = {runs:,} stride-runs (able-bodied, shipped "
          f"trajectory, default settings, one core; medians of {len(batch_runs)} batch runs and "
          f"{len(one_runs)} one-by-one runs)")
    print(f"{'':34} {'wall clock':>22} {'CPU time':>22}")
    print(f"{'batch (fesgait sensitivity):':34} {runs / batch:>10,.0f} stride-runs/s {runs / batch_cpu:>10,.0f} "
          f"stride-runs/s")
    print(f"{'one by one through simulate:':34} {n_one_runs / one:>10,.0f} stride-runs/s "
          f"{n_one_runs / one_cpu:>10,.0f} stride-runs/s   ({n_one} variations timed"
          f"{'' if n_one == len(variations) else ', a subset'})")
    print(f"{'speed ratio, per stride-run:':34} {figures['speed_ratio_wall']:>10.2f}x {'':13} "
          f"{figures['speed_ratio_cpu']:>10.2f}x")
    print(f"peak memory, batch:        {mem_batch:>6.0f} MiB traced (chunk estimate {estimate_mib:.0f} MiB; budget "
          f"{settings.sensitivity.max_memory_gb:g} GB)")
    print(f"peak memory, one by one:   {mem_one:>6.0f} MiB traced (one 230-stride simulate at a time)")
    print(f"peak memory, batch with a {SMALL_BUDGET_GB:g} GB budget: {mem_small:.0f} MiB traced "
          f"({small_chunks} chunks; {SMALL_BUDGET_GB * 1e9 / 2**20:.0f} MiB allowed)")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")


if __name__ == "__main__":
    main()
