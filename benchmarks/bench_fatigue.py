"""Speed of a session with fatigue against the same strides without, and what a fatigue-aware dp pattern buys.

Prints, in one run, on the shipped 230 strides (default settings, one core):

1. ``simulate`` (solve and analysis, files read once before) of the able-bodied and the SCI subject without a
   fatigue section and with their shipped fatigue sections, method ``exact``, the two alternated: median times,
   the ratio (target: at most 5x) and the number of fixed-point solves;
2. ``--method dp`` against ``--method dp --cost fatigue`` on the SCI subject with paralysed-muscle defaults: strides
   sustained before fatigue limits tracking, and the mean knee and hip errors;
3. long sessions without rest, 600, 2,000 and 5,000 strides (the recording walked again and again, cut to that
   many strides), for both shipped fatigue subjects, on the shipped trajectory and on the real trials of
   ``../shared/data`` (the CSU treadmill trial and the OpenSim overground trial walking5, imported as a user
   would, and the overground trial scaled to the SCI subject with ``fesgait scale``): whether the session
   converged, its solves, largest residual, time and outcome, and, for the SCI subject at 600 strides, the
   time of the same strides without fatigue in the same run (target: at most 5x),
   wall-clock and CPU time of this process, medians of ``--repeats`` runs (the runs with and without fatigue
   alternated); with ``--compare``, the same sessions solved by the fixed point of
   single-stride solves (:func:`fesgait.control.fatigue_session.solve_session`, the solver before fitness was
   carried inside the time loop) in the same run;
4. with ``--memory``, the peak resident memory of ``simulate`` on a 5,000-stride SCI session of the shipped
   trajectory, each in a fresh process (target: within 2 GB).

Usage: python benchmarks/bench_fatigue.py [--repeats N] [--lengths 600,2000,5000] [--skip-short] [--compare]
       [--memory]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse
import math
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from fesgait.config.settings import Settings, load_settings
from fesgait.config.subject import Subject, load_subject
from fesgait.errors import InputError
from fesgait.io.trajectory_csv import read_trajectory_csv
from fesgait.signals.prepare import PreparedTrajectory, prepare_trajectory
from fesgait.signals.session import repeat_session
from fesgait.simulation import SimulationResult, simulate

ROOT = Path(__file__).resolve().parents[1]
TRAJECTORY = ROOT / "trajectories" / "treadmill-230.csv"
SUBJECTS = ROOT / "subjects"
SHARED = Path(os.environ.get("FESGAIT_SHARED_DATA", ROOT.parent / "shared" / "data"))  # where the real trials are
REAL_TRIALS = {  # name: (file, import arguments)
    "csu-treadmill": (SHARED / "real" / "csuhmc-treadmill-2d" / "rawdata.txt", ["--side", "right"]),
    "opensim-overground": (SHARED / "real" / "opensim-c3d" / "walking5.c3d", ["--side", "right"]),
}


def real_trials(folder: Path) -> dict[str, Path]:
    """The real trials imported as a user would (``fesgait import``); those whose file is absent are left out."""
    out = {}
    for name, (source, args) in REAL_TRIALS.items():
        if not source.exists():
            print(f"   ({name}: {source} not found, left out)")
            continue
        path = folder / f"{name}.csv"
        run = subprocess.run([sys.executable, "-m", "fesgait", "import", str(source), *args, "-o", str(path)],
                             capture_output=True, text=True, cwd=ROOT)
        if run.returncode:
            print(f"   ({name}: import failed, left out: {run.stderr.strip().splitlines()[-1:]})")
            continue
        out[name] = path
    # The overground trial scaled to the SCI subject's body, as a user would (``fesgait scale``).
    if "opensim-overground" in out:
        scaled = folder / "opensim-overground-scaled.csv"
        run = subprocess.run([sys.executable, "-m", "fesgait", "scale", str(out["opensim-overground"]), "--subject",
                              str(SUBJECTS / "sci-t10-fatigue.yaml"), "-o", str(scaled)],
                             capture_output=True, text=True, cwd=ROOT)
        if run.returncode:
            print(f"   (opensim-overground-scaled: scale failed, left out: {run.stderr.strip().splitlines()[-1:]})")
        else:
            out["opensim-overground-scaled"] = scaled
    return out


def long_session(prep: PreparedTrajectory, n_strides: int) -> PreparedTrajectory:
    """``prep`` walked again and again without rest, cut to its first ``n_strides`` strides."""
    walks = math.ceil(n_strides / len(prep.strides))
    session = repeat_session(prep, walks, 0.0)
    last = session.strides[n_strides - 1]
    keep = last.stop + 2
    cut = replace(session, time_s=session.time_s[:keep], signals={k: v[:keep] for k, v in session.signals.items()},
                  valid=session.valid[:keep], strides=session.strides[:n_strides],
                  heel_strikes=session.heel_strikes[session.heel_strikes < keep],
                  toe_offs=session.toe_offs[session.toe_offs < keep],
                  dropped=[(s, w) for s, w in session.dropped if s.stop < keep],
                  emg={k: v[:keep] for k, v in session.emg.items()},
                  trial=None if session.trial is None else session.trial[:keep])
    return cut


def long_sessions(lengths: list[int], compare: bool, repeats: int = 1) -> None:
    """Section 3 of the module docstring: each session ``repeats`` times, the median wall-clock and CPU times (for
    the SCI subject's first length, the runs without fatigue alternated with the carried solver's)."""
    import fesgait.session
    from fesgait.control.fatigue_carried import solve_carried_session
    from fesgait.control.fatigue_session import solve_session

    settings = Settings()
    with tempfile.TemporaryDirectory() as tmp:
        sources = {"shipped-230": TRAJECTORY, **real_trials(Path(tmp))}
        preps = {name: prepare_trajectory(read_trajectory_csv(path), settings) for name, path in sources.items()}
    print(f"{'trajectory':>26} {'subject':>20} {'solver':>12} {'strides':>8} {'converged':>10} {'solves':>7} "
          f"{'residual':>9} {'time [s]':>9} {'no fatigue [s]':>15} {'ratio':>6} {'cpu ratio':>10} "
          f"{'sustained':>10} {'walking [min]':>14}")
    solvers = {"carried": solve_carried_session, **({"fixed point": solve_session} if compare else {})}

    def run(subject: Subject, session: PreparedTrajectory) -> tuple[float, float, SimulationResult | None, str]:
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            res, why = simulate(subject, session, settings), ""
        except InputError as exc:
            res, why = None, exc.format().splitlines()[-1]
        return time.perf_counter() - t0, time.process_time() - c0, res, why

    for name, prep in preps.items():
        for fat, base in (("sci-t10-fatigue.yaml", "sci-t10.yaml"), ("able-bodied-fatigue.yaml", "able-bodied.yaml")):
            subject = load_subject(SUBJECTS / fat)
            for n in lengths:
                session = long_session(prep, n)
                with_plain = fat.startswith("sci") and n == lengths[0]
                plain_wall: list[float] = []
                plain_cpu: list[float] = []
                for label, solver in solvers.items():
                    fesgait.session.solve_carried_session = solver  # type: ignore[assignment]
                    wall, cpu = [], []
                    for _ in range(repeats):
                        took, used, res, why = run(subject, session)
                        wall.append(took)
                        cpu.append(used)
                        if with_plain and label == "carried":
                            took, used, _, _ = run(load_subject(SUBJECTS / base), session)
                            plain_wall.append(took)
                            plain_cpu.append(used)
                    took, used = statistics.median(wall), statistics.median(cpu)
                    plain = ratio = cpu_ratio = ""
                    if plain_wall:
                        t_plain, c_plain = statistics.median(plain_wall), statistics.median(plain_cpu)
                        plain, ratio, cpu_ratio = f"{t_plain:.2f}", f"{took / t_plain:.2f}", f"{used / c_plain:.2f}"
                    f = None if res is None else res.fatigue
                    print(f"{name:>26} {fat.removesuffix('.yaml'):>20} {label:>12} {n:>8} "
                          f"{'yes' if res is not None else 'NO':>10} {f.fixed_point_passes if f else '-':>7} "
                          f"{f'{f.fixed_point_residual:.1e}' if f else '-':>9} {took:>9.2f} {plain:>15} {ratio:>6} "
                          f"{cpu_ratio:>10} {f.sustained_strides if f else '-':>10} "
                          f"{f'{f.walking_s / 60:.1f}' if f else '-':>14}", flush=True)
                    if res is None:
                        print(f"   refused: {why}")
    fesgait.session.solve_carried_session = solve_carried_session  # type: ignore[assignment]


#: Peak memory target of a 5,000-stride session [GB].
MEMORY_TARGET_GB = 2.0
_MEMORY_CHILD = """
import resource, sys
sys.path.insert(0, {bench!r})
from bench_fatigue import TRAJECTORY, long_session
from fesgait.config.settings import Settings
from fesgait.config.subject import Subject, load_subject
from fesgait.io.trajectory_csv import read_trajectory_csv
from fesgait.signals.prepare import prepare_trajectory
from fesgait.simulation import simulate
prep = long_session(prepare_trajectory(read_trajectory_csv(TRAJECTORY), Settings()), {n})
res = simulate(load_subject({subject!r}), prep, Settings())
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6, res.fatigue.sustained_strides if res.fatigue else "-",
      res.fatigue.fixed_point_passes if res.fatigue else "-")
"""


def peak_memory(n_strides: int) -> None:
    """Section 4 of the module docstring: peak resident memory [GB] of ``simulate`` in a fresh process."""
    print(f"\n4. peak resident memory of simulate, {n_strides} strides of the shipped trajectory without rest, a "
          "fresh process each (ru_maxrss)")
    print(f"{'subject':>20} {'peak [GB]':>10} {'target':>7} {'solves':>7} {'sustained':>10}")
    for fat in ("sci-t10-fatigue.yaml", "sci-t10.yaml"):
        code = _MEMORY_CHILD.format(bench=str(Path(__file__).parent), n=n_strides, subject=str(SUBJECTS / fat))
        run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=False)
        if run.returncode:
            print(f"{fat.removesuffix('.yaml'):>20} failed: {run.stderr.strip().splitlines()[-1:]}")
            continue
        peak, sustained, solves = run.stdout.split()
        print(f"{fat.removesuffix('.yaml'):>20} {float(peak):>10.2f} {MEMORY_TARGET_GB:>7.1f} {solves:>7} "
              f"{sustained:>10}", flush=True)


def timed(subject: str, settings: Settings, repeats: int) -> tuple[float, SimulationResult]:
    s = load_subject(SUBJECTS / subject)
    prep = prepare_trajectory(read_trajectory_csv(TRAJECTORY), settings)
    times, res = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = simulate(s, prep, settings)
        times.append(time.perf_counter() - t0)
    assert res is not None
    return statistics.median(times), res


def timed_pair(base: str, fat: str, settings: Settings, repeats: int
               ) -> tuple[tuple[float, float], tuple[float, float], SimulationResult]:
    """Median wall-clock and CPU times [s] of ``simulate`` without and with fatigue, the two runs alternated (after
    one warm-up run each) so that a change of the machine's load during the benchmark falls on both alike; the CPU
    time of this process is the less disturbed figure on a shared machine."""
    prep = prepare_trajectory(read_trajectory_csv(TRAJECTORY), settings)
    subjects = (load_subject(SUBJECTS / base), load_subject(SUBJECTS / fat))
    wall: tuple[list[float], list[float]] = ([], [])
    cpu: tuple[list[float], list[float]] = ([], [])
    res = simulate(subjects[1], prep, settings)
    simulate(subjects[0], prep, settings)
    for _ in range(repeats):
        for i, s in enumerate(subjects):
            t0, c0 = time.perf_counter(), time.process_time()
            out = simulate(s, prep, settings)
            wall[i].append(time.perf_counter() - t0)
            cpu[i].append(time.process_time() - c0)
            if i:
                res = out
    return ((statistics.median(wall[0]), statistics.median(wall[1])),
            (statistics.median(cpu[0]), statistics.median(cpu[1])), res)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="runs per figure (median reported)")
    ap.add_argument("--lengths", default="600,2000,5000", help="session lengths of section 3 [strides]")
    ap.add_argument("--skip-short", action="store_true", help="only sections 3 and 4")
    ap.add_argument("--compare", action="store_true", help="section 3 also with the fixed point of single-stride "
                                                           "solves, in the same run")
    ap.add_argument("--memory", action="store_true", help="section 4: peak memory of a 5,000-stride session")
    args = ap.parse_args()
    lengths = [int(x) for x in args.lengths.split(",")]
    if not args.skip_short:
        short_sessions(args.repeats)
    print(f"\n3. long sessions without rest, method exact (machine load "
          f"{', '.join(f'{x:.1f}' for x in os.getloadavg())})")
    long_sessions(lengths, args.compare, args.repeats)
    if args.memory:
        peak_memory(5000)


def short_sessions(repeats: int) -> None:
    """Sections 1 and 2 of the module docstring."""
    plain = Settings()
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"1. exact, 230 strides: simulate without and with fatigue (same run, alternated; machine load {load} "
          f"over 1, 5, 15 min on {os.cpu_count()} cores)")
    print(f"{'subject':>14} {'no fatigue [s]':>15} {'fatigue [s]':>12} {'ratio':>6} {'cpu ratio':>10} {'solves':>7} "
          f"{'residual':>9} {'sustained':>10}")
    for base, fat in (("able-bodied.yaml", "able-bodied-fatigue.yaml"), ("sci-t10.yaml", "sci-t10-fatigue.yaml")):
        (t_plain, t_fat), (c_plain, c_fat), res = timed_pair(base, fat, plain, repeats)
        f = res.fatigue
        assert f is not None
        print(f"{base.removesuffix('.yaml'):>14} {t_plain:>15.3f} {t_fat:>12.3f} {t_fat / t_plain:>6.2f} "
              f"{c_fat / c_plain:>10.2f} {f.fixed_point_passes:>7} {f.fixed_point_residual:>9.1e} "
              f"{f.sustained_strides:>10}")
    print("\n2. SCI subject, paralysed-muscle defaults, 230 strides: plain dp against fatigue-aware dp")
    print(f"{'cost':>9} {'sustained strides':>18} {'minutes':>8} {'limiting muscle':>16} {'knee mean [rad]':>16} "
          f"{'hip mean [rad]':>15} {'solves':>7}")
    for cost in ("standard", "fatigue"):
        settings = load_settings(None, {"solver.method": "dp", "fatigue.cost": cost})
        _, res = timed("sci-t10-fatigue.yaml", settings, 1)
        f = res.fatigue
        assert f is not None
        s = res.summary
        print(f"{cost:>9} {f.sustained_strides:>18} {f.sustained_s / 60:>8.2f} {f.limiting_muscle!s:>16} "
              f"{s['knee_error_mean_rad']:>16.5f} {s['hip_error_mean_rad']:>15.5f} {f.fixed_point_passes:>7}")


if __name__ == "__main__":
    main()
