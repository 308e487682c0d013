"""Tests of the synthetic trajectory generator (:mod:`fesgait.synth`) and of its fit to the CSU treadmill trial.

Tests marked ``needs_data`` read the real trial from the shared data folder beside the repository and are skipped
when it is absent; the others use only the shipped coefficients and trajectory.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from fesgait.config.settings import load_settings
from fesgait.io.hashing import file_sha256
from fesgait.io.marker_table import read_marker_table
from fesgait.io.trajectory_csv import read_trajectory_csv
from fesgait.signals.prepare import prepare_trajectory
from fesgait.synth import generate, harmonics
from fesgait.synth.fit import KINEMATIC_SIGNALS, coefficients_sha256, fit_coefficients, segment_strides

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / ".." / "shared" / "data"
TRIAL = DATA / "real" / "csuhmc-treadmill-2d" / "rawdata.txt"
SHIPPED_JSON = REPO / "fesgait" / "synth" / generate.SHIPPED_COEFFICIENTS
SHIPPED_CSV = REPO / "trajectories" / "treadmill-230.csv"
needs_data = pytest.mark.skipif(not DATA.is_dir() or not TRIAL.is_file(), reason="shared data folder absent")

#: Bounds on the RMS difference [deg] between the mean generated stride and the mean of the two trial strides.
#: Measured: trunk 0.08, hip 0.30, knee 0.57 deg, almost all of it the truncation of the 6-harmonic series (the
#: series itself differs from the trial mean by the same amounts; 230 generated strides add under 0.1 deg).  The
#: bounds are 1.5 times the truncation plus 0.1 deg for the sampling of the generator; the two trial strides differ
#: from each other by 0.54, 0.78 and 1.22 deg, and a phase error of 1 % of a stride alone costs the knee 1.8 deg.
MEAN_STRIDE_RMS_BOUND_DEG = {"trunk_rad": 0.2, "hip_rad": 0.55, "knee_rad": 0.95}
#: Range of the stride-time CV measured from the heel-strike samples of 230 strides: the drawn 2.5 % +-4 standard
#: errors of a CV estimate from 230 strides (0.12 %); the rounding of heel strikes to 10 ms adds only 0.3 % in
#: quadrature.
STRIDE_CV_RANGE = (0.020, 0.030)


@functools.cache
def shipped() -> dict[str, Any]:
    return generate.load_shipped_coefficients()


@functools.cache
def generated(n_strides: int = 230, seed: int = 1):
    return generate.generate_recording(shipped(), n_strides, seed)


def numeric_leaves(tree: Any, prefix: str = "") -> dict[str, Any]:
    """Flatten a JSON tree to {dotted path: leaf}."""
    if isinstance(tree, dict):
        out: dict[str, Any] = {}
        for k, v in tree.items():
            out.update(numeric_leaves(v, f"{prefix}{k}."))
        return out
    if isinstance(tree, list):
        return {f"{prefix}{i}": v for i, v in enumerate(tree)}
    return {prefix.rstrip("."): tree}


def stride_curves(x: np.ndarray, heel: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Each stride between heel-strike samples, resampled at gait phases ``grid``."""
    return np.array([np.interp(grid, (np.arange(a, b + 1) - a) / (b - a), x[a:b + 1])
                     for a, b in itertools.pairwise(heel)])


@needs_data
def test_refit_reproduces_shipped_coefficients():
    fitted = fit_coefficients(read_marker_table(TRIAL))
    ship = shipped()
    got, want = numeric_leaves(fitted), numeric_leaves(ship)
    assert set(got) == set(want)
    for key, value in want.items():
        if key == "provenance.fitted_with":
            continue  # names the fesgait version
        if isinstance(value, float):
            assert math.isclose(got[key], value, rel_tol=1e-9, abs_tol=1e-12), key
        else:
            assert got[key] == value, key
    assert ship["provenance"]["source_sha256"] == file_sha256(TRIAL)
    assert coefficients_sha256(ship) == file_sha256(SHIPPED_JSON)


@needs_data
def test_fit_describes_the_trial():
    """Two strides of about 1.2 s, stance about 65 %, and residuals near the measurement noise."""
    c = shipped()
    assert c["provenance"]["n_strides"] == 2
    assert 1.15 < c["stride_time_s"] < 1.25
    assert 0.6 < c["stance_fraction"] < 0.7
    res = {k: v["value"] for k, v in c["fit_rms_residual"].items()}
    assert res["knee_rad"] < np.deg2rad(1.0) and res["hip_rad"] < np.deg2rad(0.6)
    assert res["trunk_rad"] < np.deg2rad(0.4)
    assert res["hip_x_m"] < 0.01 and res["hip_y_m"] < 0.002 and res["cop_x_m"] < 0.015
    assert res["grf_y_n"] < 20.0 and res["grf_x_n"] < 10.0
    rec = read_marker_table(TRIAL)
    tr = segment_strides(rec)
    assert tr.index.size == c["fit_rms_residual"]["knee_rad"]["n_samples"]
    # The vertical force of the representation equals the recorded mid-stance force within the residual.
    mid = np.abs(tr.phase - 0.3) < 0.01
    model = harmonics.stance_force_eval(c["ground_reaction"]["grf_y_n"], tr.phase[mid], c["stance_fraction"])
    assert np.max(np.abs(model - tr.signals["grf_y_n"][mid])) < 3 * res["grf_y_n"]


@needs_data
def test_generated_mean_stride_matches_trial():
    tr = segment_strides(read_marker_table(TRIAL))
    grid = (np.arange(100) + 0.5) / 100
    rec = generated()
    heel = np.flatnonzero(rec.heel_strike)
    for name, bound in MEAN_STRIDE_RMS_BOUND_DEG.items():
        trial = np.mean([np.interp(grid, tr.phase[tr.stride == k], tr.signals[name][tr.stride == k])
                         for k in range(tr.stride_times_s.size)], axis=0)
        synth = stride_curves(getattr(rec, name), heel, grid).mean(axis=0)
        rms_deg = np.rad2deg(np.sqrt(np.mean((synth - trial) ** 2)))
        assert rms_deg < bound, f"{name}: mean stride differs from the trial by {rms_deg:.2f} deg RMS"


def test_same_seed_same_output_other_seed_differs():
    a = generate.generate_recording(shipped(), 8, seed=7)
    b = generate.generate_recording(shipped(), 8, seed=7)
    c = generate.generate_recording(shipped(), 8, seed=8)
    for name, x in a.signals().items():
        np.testing.assert_array_equal(x, b.signals()[name], err_msg=name)
    np.testing.assert_array_equal(a.heel_strike, b.heel_strike)
    assert a.header == b.header
    n = min(a.n_samples, c.n_samples)
    assert a.n_samples != c.n_samples or not np.array_equal(a.heel_strike, c.heel_strike)
    for name in KINEMATIC_SIGNALS:
        assert np.max(np.abs(getattr(a, name)[:n] - getattr(c, name)[:n])) > 1e-4, name


def test_prepare_finds_every_stride_and_both_partial_ones():
    settings = load_settings()
    for n_strides in (1, 12, 230):
        rec = generated(n_strides, 3)
        prep = prepare_trajectory(rec, settings)
        assert len(prep.strides) == n_strides and not prep.dropped
        assert any(n.startswith("partial stride at the start") for n in prep.notes)
        assert any(n.startswith("partial stride at the end") for n in prep.notes)
        assert all(s.toe_off > 0 for s in prep.strides)
    # Without the heel_strike column the force finds the same heel strikes: the sample the force passes 20 N is at
    # most 2 samples after the marked one (the representation's force is 0 at heel strike, about 40 N a sample on).
    prep = prepare_trajectory(dataclasses.replace(rec, heel_strike=None), settings)
    lag = prep.heel_strikes - np.flatnonzero(rec.heel_strike)
    assert lag.min() >= 0 and lag.max() <= 2


def test_csv_round_trip(tmp_path):
    path = tmp_path / "synthetic.csv"
    rec = generate.generate_trajectory_file(path, 5, seed=11)
    back = read_trajectory_csv(path)
    assert back.header == rec.header
    np.testing.assert_allclose(back.time_s, rec.time_s, atol=5e-5)
    for name in ("trunk_rad", "hip_rad", "knee_rad"):  # written in degrees with 3 decimals
        np.testing.assert_allclose(back.signals()[name], rec.signals()[name], atol=np.deg2rad(5.1e-4), rtol=0)
    for name, atol in (("grf_x_n", 5.1e-3), ("grf_y_n", 5.1e-3), ("hip_x_m", 5.1e-6), ("hip_y_m", 5.1e-6),
                       ("cop_x_m", 5.1e-5)):
        np.testing.assert_allclose(back.signals()[name], rec.signals()[name], atol=atol, rtol=0, err_msg=name)
    np.testing.assert_array_equal(np.isnan(back.cop_x_m), np.isnan(rec.cop_x_m))
    np.testing.assert_array_equal(back.heel_strike, rec.heel_strike)


def test_shipped_trajectory_is_reproduced(tmp_path):
    path = tmp_path / "again.csv"
    generate.generate_trajectory_file(path, 230, seed=1)

    def rows(p: Path) -> list[str]:
        return [line for line in p.read_text(encoding="utf-8").splitlines() if not line.startswith("#")]

    assert rows(path) == rows(SHIPPED_CSV)
    header = read_trajectory_csv(SHIPPED_CSV).header
    assert any("seed 1, n_strides 230 " in h for h in header)
    assert any(f"coefficients sha256 {file_sha256(SHIPPED_JSON)}" in h for h in header)


def test_ground_reaction_zero_in_swing_and_cop_missing_there():
    rec = generated()
    fy, fx, cop = rec.grf_y_n, rec.grf_x_n, rec.cop_x_m
    swing = fy == 0.0
    np.testing.assert_array_equal(np.isnan(cop), swing)
    assert np.all(fx[swing] == 0.0) and np.all(fy[~swing] > 0.0)
    heel = np.flatnonzero(rec.heel_strike)
    stance_fraction = shipped()["stance_fraction"]
    for a, b in itertools.pairwise(heel):
        z = swing[a + 1:b].astype(int)
        assert np.all(np.diff(z) >= 0), f"stride at sample {a}: swing is not one block at the end"
        # +-3 samples: heel strikes rounded to the sample, and the stride frequency varies within the stride.
        assert abs(z.sum() - (1 - stance_fraction) * (b - a)) <= 3
    # The real trial's vertical force peaks at about 1.1 body weights (67.2 kg); a stance without force, or a
    # force in swing, would show here.
    peaks = [fy[a:b].max() for a, b in itertools.pairwise(heel)]
    assert 650 < np.mean(peaks) < 800 and 0.01 < np.std(peaks) / np.mean(peaks) < 0.05


def test_signals_continuous_across_stride_boundaries():
    # At a 1 ms step with amplified variation, a jump in value or slope at a heel strike makes the second
    # difference there far larger than anywhere inside a stride (measured: a linear blend 1.8-7.7 times, switching
    # coefficients at the heel strike 1000 times; the smooth blend 0.3-1.0 times).
    rec = generate.generate_recording(shipped(), 20, seed=5, step_s=0.001, stride_time_cv=0.08,
                                      kinematic_amplitude_cv=0.3)
    heel = np.flatnonzero(rec.heel_strike)
    near = np.zeros(rec.n_samples - 2, bool)
    for i in heel:
        near[max(i - 4, 0):i + 3] = True
    for name in KINEMATIC_SIGNALS:
        d2 = np.abs(np.diff(getattr(rec, name), 2))
        assert d2[near].max() <= 1.5 * d2[~near].max(), name
    # At the default step no sample-to-sample change exceeds what the mean stride's steepest slope allows at the
    # shortest stride with every harmonic 5 standard deviations larger.
    rec = generated()
    heel = np.flatnonzero(rec.heel_strike)
    shortest_s = np.diff(rec.time_s[heel]).min() - 0.01
    s = np.linspace(0, 1, 2001)
    for name in KINEMATIC_SIGNALS:
        c = shipped()["kinematics"][name]
        slope = np.abs(harmonics.fourier_derivative(np.concatenate([[c["mean"]], c["cos"], c["sin"]]), s)).max()
        bound = slope * (1 + 5 * generate.KINEMATIC_AMPLITUDE_CV) / shortest_s * 0.01
        assert np.abs(np.diff(getattr(rec, name))).max() < bound, name
    assert np.abs(np.diff(rec.grf_y_n)).max() < 100.0  # the trial's largest change in 10 ms is 73 N


def test_stride_time_variation_of_shipped_file():
    rec = read_trajectory_csv(SHIPPED_CSV)
    heel = np.flatnonzero(rec.heel_strike)
    stride_s = np.diff(rec.time_s[heel])
    assert stride_s.size == 230
    cv = stride_s.std(ddof=1) / stride_s.mean()
    assert STRIDE_CV_RANGE[0] < cv < STRIDE_CV_RANGE[1]
    mean = shipped()["stride_time_s"]
    assert abs(stride_s.mean() - mean) < 3 * generate.STRIDE_TIME_CV * mean / math.sqrt(230) + 0.001
    # Without variation the strides differ only by the rounding of heel strikes to the sample.
    flat = generate.generate_recording(shipped(), 50, seed=1, stride_time_cv=0.0)
    assert np.ptp(np.diff(np.flatnonzero(flat.heel_strike))) <= 1


def test_harmonic_representations():
    rng = np.random.default_rng(0)
    s = rng.uniform(0, 1, 50)
    c = rng.normal(size=13)
    explicit = c[0] + sum(c[j] * np.cos(2 * np.pi * j * s) + c[6 + j] * np.sin(2 * np.pi * j * s) for j in range(1, 7))
    np.testing.assert_allclose(harmonics.fourier_eval(c, s), explicit, atol=1e-12)
    h = 1e-6
    numeric = (harmonics.fourier_eval(c, s + h) - harmonics.fourier_eval(c, s - h)) / (2 * h)
    np.testing.assert_allclose(harmonics.fourier_derivative(c, s), numeric, atol=1e-6)
    f = harmonics.stance_force_eval([100.0, 50.0, 20.0], np.array([0.0, 0.3, 0.6, 0.61, 0.9]), 0.6)
    assert f[0] == pytest.approx(0.0, abs=1e-12) and f[2] == pytest.approx(0.0, abs=1e-12)
    assert f[3] == 0.0 and f[4] == 0.0 and f[1] > 0
    cop = harmonics.stance_cop_eval([0.5, -0.2], np.array([0.0, 0.6, 0.7]), 0.6)
    np.testing.assert_allclose(cop[:2], [0.7, 0.3])
    assert np.isnan(cop[2])
    u = np.linspace(0, 1, 1001)
    w = harmonics.smootherstep(u)
    assert w[0] == 0.0 and w[-1] == 1.0 and np.all(np.diff(w) >= 0)
    assert np.gradient(w, u)[[0, -1]] == pytest.approx([0.0, 0.0], abs=1e-5)


def test_invalid_requests_are_refused():
    with pytest.raises(ValueError, match="n_strides"):
        generate.generate_recording(shipped(), 0, seed=1)
    with pytest.raises(ValueError, match="lead_in_fraction"):
        generate.generate_recording(shipped(), 3, seed=1, lead_in_fraction=0.0)
    with pytest.raises(ValueError, match="span at least one sample"):
        generate.generate_recording(shipped(), 3, seed=1, tail_fraction=0.001)
