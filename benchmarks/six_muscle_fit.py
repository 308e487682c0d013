"""``subject fit`` of the six-muscle leg from tables made of a known subject: how well the rows with both joint
angles give the biarticular muscles back.

The tables are :mod:`fesgait.synth.two_angle_tables`'s: the known subject is ``subjects/six-muscle-sci-t10.yaml``
with each muscle's ``c_i0..c_i2`` scaled by ``SCALE`` and the hamstrings' and rectus femoris's ``c_i3`` by
``VELOCITY_SCALE``.  The isometric table has rows of every muscle at knee 10-70 deg and hip -10-30 deg, the
isokinetic one at knee 20 and 50 deg, hip 0 and 20 deg and -120..120 deg/s, relaxed and stimulated (Gaussian noise
``--noise`` N m, seed ``--seed``; postures where a muscle cannot pull are left out).  The template is the unscaled
subject.  Printed per muscle: the scale of its isometric capacity the fit finds (median over the measured postures of
fitted over template capacity) against the one the table was made with, and the fitted ``c_i3`` against the known,
with each parameter's status.

Usage: python benchmarks/six_muscle_fit.py [--noise 0.2] [--seed 1] [--work DIR]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from fesgait.config.subject import load_subject
from fesgait.model.muscles import muscle_capacities
from fesgait.model.muscleset import SIX_MUSCLE_LEG
from fesgait.synth.two_angle_tables import ISOKINETIC, ISOMETRIC, SCALE, known_coefficients, two_angle_table

ROOT = Path(__file__).resolve().parents[1]
SIX = ROOT / "subjects" / "six-muscle-sci-t10.yaml"


def known_c() -> np.ndarray:
    """``(6, 5)`` coefficients of the known subject."""
    return known_coefficients(load_subject(SIX).to_leg_params().c)


def capacity(c: np.ndarray, m: int, knee_deg: np.ndarray, hip_deg: np.ndarray) -> np.ndarray:
    """Isometric capacity of muscle ``m`` at the postures [N m]."""
    z = np.zeros(np.size(knee_deg))
    return np.asarray(muscle_capacities(c, np.deg2rad(knee_deg), z, np.deg2rad(hip_deg), z, SIX_MUSCLE_LEG)[m])


def write_table(path: Path, postures: list[tuple[float, float, float]], levels: tuple[float, ...], noise_n_m: float,
                rng: np.random.Generator) -> None:
    """Rows of every muscle of the known subject at ``postures`` (knee, hip [deg], velocity [deg/s])."""
    path.write_text(two_angle_table(known_c(), postures, levels, noise_n_m, rng))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--noise", type=float, default=0.2, help="torque noise [N m]")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--work", type=Path, default=None, help="folder for the tables and the fitted subject")
    args = ap.parse_args()
    work = args.work or Path(tempfile.mkdtemp(prefix="six-fit-"))
    work.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    iso, kin, fitted, summary = work / "isometric.csv", work / "isokinetic.csv", work / "fitted.yaml", work / "fit.json"
    write_table(iso, ISOMETRIC, (0.0, 0.5, 1.0), args.noise, rng)
    write_table(kin, ISOKINETIC, (0.0, 1.0), args.noise, rng)
    done = subprocess.run([sys.executable, "-m", "fesgait", "subject", "fit", str(SIX), "--isometric", str(iso),
                           "--isokinetic", str(kin), "-o", str(fitted), "--summary-json", str(summary), "--force",
                           "--no-progress"], capture_output=True, text=True)
    if done.returncode != 0:
        print(done.stdout + done.stderr)
        return 1
    status = {p["name"]: p["status"] for p in json.loads(summary.read_text())["parameters"]}
    c_fit, c_tpl, c_known = load_subject(fitted).muscles.matrix(), load_subject(SIX).muscles.matrix(), known_c()
    knee = np.array([p[0] for p in ISOMETRIC])
    hip = np.array([p[1] for p in ISOMETRIC])
    print(f"noise {args.noise:g} N m, seed {args.seed}; tables and fitted subject in {work}")
    print("| muscle | capacity scale: made / fitted | c_i3 known / fitted [s/rad] | status of c_i0, c_i1, c_i2, c_i3, "
          "c_i4 |")
    print("| --- | --- | --- | --- |")
    for m, name in enumerate(SIX_MUSCLE_LEG.names):
        ok = capacity(c_known, m, knee, hip) > 0.0
        scale = float(np.median(capacity(c_fit, m, knee, hip)[ok] / capacity(c_tpl, m, knee, hip)[ok]))
        states = ", ".join(status[f"c_{m + 1}{j}"] for j in range(5))
        print(f"| {name} | {SCALE[m]:.2f} / {scale:.4f} | {c_known[m, 3]:.4f} / {c_fit[m, 3]:.4f} | {states} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
