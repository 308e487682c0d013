"""Tracking on the real CSU treadmill trial and on the shipped trajectory, both subjects, both methods, both
points of application of the ground reaction: the table the README quotes next to the paper's figures.
Errors in rad; F_H err and M_H err are the mean hip joint force [N] and torque [N m] errors.

The same runs are asserted in tests/test_evidence_csu.py; this script prints them all.
Usage: python benchmarks/evidence_csu.py
"""

from __future__ import annotations

from pathlib import Path

from fesgait.config.settings import load_settings
from fesgait.config.subject import load_subject
from fesgait.io.marker_table import read_marker_table
from fesgait.io.trajectory_csv import read_trajectory_csv
from fesgait.signals.prepare import prepare_trajectory
from fesgait.simulation import simulate

ROOT = Path(__file__).resolve().parents[1]
CSU = ROOT.parent / "shared" / "data" / "real" / "csuhmc-treadmill-2d" / "rawdata.txt"
SHIPPED = ROOT / "trajectories" / "treadmill-230.csv"


def main() -> None:
    print(f"{'trajectory':<12} {'subject':<12} {'force at':<10} {'method':<6} {'strides':>7} {'unstable':>8} "
          f"{'knee mean':>10} {'knee max':>9} {'hip mean':>9} {'hip max':>8} {'max sat':>8} {'F_H err':>8} "
          f"{'M_H err':>8}")
    recordings = [("CSU trial", read_marker_table(CSU)), ("shipped 230", read_trajectory_csv(SHIPPED))]
    for label, rec in recordings:
        for subject in ("able-bodied", "sci-t10"):
            for grf in ("shank-end", "cop"):
                for method in ("exact", "clip"):
                    settings = load_settings(None, {"solver.grf_point": grf, "solver.method": method})
                    prep = prepare_trajectory(rec, settings)
                    s = simulate(load_subject(ROOT / "subjects" / f"{subject}.yaml"), prep, settings).summary
                    print(f"{label:<12} {subject:<12} {grf:<10} {method:<6} {s['strides_total']:>7} "
                          f"{s['strides_unstable']:>8} {s['knee_error_mean_rad']:>10.4f} "
                          f"{s['knee_error_max_rad']:>9.4f} {s['hip_error_mean_rad']:>9.4f} "
                          f"{s['hip_error_max_rad']:>8.4f} {max(s['saturation_fraction'].values()):>8.1%} "
                          f"{s['hip_force_error_mean_n']:>8.2f} {s['hip_torque_error_mean_nm']:>8.2f}")


if __name__ == "__main__":
    main()
