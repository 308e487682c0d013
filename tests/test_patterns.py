"""fesgait patterns: onsets and offsets on signals with known switching times, stimulator frames and pulse widths,
soft-state phases, EMG comparison, the JSON schema and CSV tables, sensitivity results, and bad input files."""

from __future__ import annotations

import csv
import itertools
import json
from pathlib import Path

import h5py
import jsonschema
import numpy as np
import pytest
from _support import ABLE, SCI, SHIPPED_TRAJECTORY
from report_fixtures import short_trajectory, simulate, write_sensitivity
from typer.testing import CliRunner

from fesgait.cli.app import app
from fesgait.errors import ExitCode
from fesgait.io.hashing import file_sha256
from fesgait.io.result_reader import read_result
from fesgait.report.cycle import normalise_strides
from fesgait.report.emg import compare_emg, emg_channel, parse_emg_map
from fesgait.report.export import schema
from fesgait.report.onsets import bursts_pct, switching_indices
from fesgait.report.patterns import PatternOptions, StrideEvents, pattern_set
from fesgait.report.phases import PHASE_NAMES, phase_bounds_pct, phase_levels
from fesgait.report.stimulator import frame_edges_pct, frame_levels, pulse_width_us

runner = CliRunner()


def test_normalised_strides_hold_each_sample_for_its_step() -> None:
    x = np.arange(30.0)
    cycles = normalise_strides(x, np.array([0, 10]), np.array([10, 30]), 40)
    np.testing.assert_array_equal(cycles[0, :8], [0, 0, 0, 0, 1, 1, 1, 1])
    np.testing.assert_array_equal(cycles[1, :4], [10, 10, 11, 11])
    assert cycles[1, -1] == 29


# --- onsets and offsets --------------------------------------------------------------------------------------

def test_switching_indices_pair_runs_circularly() -> None:
    on = np.zeros(20, bool)
    on[3:7] = on[15:] = on[:2] = True  # the last run goes through the end into the start
    np.testing.assert_array_equal(switching_indices(on), [[3, 7], [15, 22]])
    np.testing.assert_array_equal(switching_indices(np.ones(5, bool)), [[0, 5]])
    assert switching_indices(np.zeros(5, bool)).shape == (0, 2)


def test_bursts_on_a_signal_with_known_switching_times() -> None:
    # 120 samples: on at 30-53 (25-45 %), on from 100 through heel strike to 9 (83.3-108.3 %); noise below the
    # threshold elsewhere; a one-sample dip (0.8 % < 2 %) inside the first burst; a one-sample blip (dropped).
    x = np.full(120, 0.02)
    x[30:54] = 0.4
    x[41] = 0.01
    x[100:] = x[:10] = 0.3
    x[75] = 0.9
    got = bursts_pct(x, 0.05)
    np.testing.assert_allclose(got, [[25.0, 45.0], [100 * 100 / 120, 100 * 130 / 120]])
    # Without gap bridging the dip splits the burst; without the minimum length the blip stays.
    assert bursts_pct(x, 0.05, min_gap_pct=0.0).shape[0] == 3
    assert bursts_pct(x, 0.05, min_burst_pct=0.0).shape[0] == 3
    np.testing.assert_allclose(bursts_pct(np.full(50, 0.5), 0.05), [[0.0, 100.0]])


def _record(lengths: list[int], bursts: list[list[tuple[float, float]]], level: float = 0.5):
    """Strides of the given lengths, active in the given [onset, offset) fractions of each (wrapping allowed)."""
    act = np.zeros((sum(lengths), 4))
    start = np.cumsum([0, *lengths[:-1]])
    for s, n, bs in zip(start, lengths, bursts, strict=True):
        for on, off in bs:
            idx = np.arange(round(on * n), round(off * n)) % n
            act[s + idx, 1] = level
    return act, start.astype(np.int64), (start + np.array(lengths)).astype(np.int64)


def test_timing_over_strides_with_known_switching_times() -> None:
    rng = np.random.default_rng(3)
    lengths = [int(n) for n in rng.integers(110, 131, size=12)]
    onsets = rng.uniform(0.18, 0.22, size=12)
    # Knee extensor: early stance from the onset to 45 %, and a burst from 90 % through heel strike to 105 %.
    bursts = [[(o, 0.45), (0.90, 1.05)] for o in onsets]
    act, start, stop = _record(lengths, bursts)
    toe_idx = start + np.round(0.62 * np.array(lengths)).astype(np.int64)
    time = np.arange(act.shape[0]) * 0.01
    events = StrideEvents(time[start], time[toe_idx], (stop - start) * 0.01, 100.0 * (toe_idx - start) / (stop - start),
                          ["ok"] * 12, [""] * 12)
    p = pattern_set(act, events, start, stop, PatternOptions(threshold=0.05))
    ke = p.timing["knee_extensor"]
    assert len(ke.bursts) == 2 and all(b.n_strides == 12 for b in ke.bursts)
    n = np.array(lengths)
    expected_on = 100 * np.round(onsets * n) / n
    early, late = ke.bursts
    np.testing.assert_allclose(early.onset_pct.mean, expected_on.mean(), atol=1e-9)
    np.testing.assert_allclose(early.onset_pct.sd, expected_on.std(), atol=1e-9)
    np.testing.assert_allclose(early.offset_pct.mean, np.mean(100 * np.round(0.45 * n) / n), atol=1e-9)
    np.testing.assert_allclose(early.onset_from_toe_off_pct.mean, np.mean(expected_on - events.toe_off_pct),
                               atol=1e-9)
    np.testing.assert_allclose(late.onset_pct.mean, np.mean(100 * np.round(0.90 * n) / n), atol=1e-9)
    np.testing.assert_allclose(late.offset_pct.mean, np.mean(100 * np.round(1.05 * n) / n), atol=1e-9)
    assert late.offset_pct.mean > 100  # ends 5 % into the next cycle
    assert early.peak_level.mean == pytest.approx(0.5) and ke.peak_level.mean == pytest.approx(0.5)
    assert p.timing["knee_flexor"].bursts == ()


def test_a_burst_whose_onset_wanders_across_heel_strike_averages_near_zero() -> None:
    # Onset alternates between 99 % (of the same stride's end) and 1 %; offset at 20 %.
    bursts = [[(-0.01 if k % 2 else 0.01, 0.20)] for k in range(10)]
    act, start, stop = _record([100] * 10, bursts)
    events = StrideEvents(start * 0.01, (start + 60) * 0.01, np.full(10, 1.0), np.full(10, 60.0), ["ok"] * 10,
                          [""] * 10)
    (b,) = pattern_set(act, events, start, stop, PatternOptions()).timing["knee_extensor"].bursts
    mean = b.onset_pct.mean if b.onset_pct.mean < 50 else b.onset_pct.mean - 100
    assert mean == pytest.approx(0.0, abs=1e-9) and b.onset_pct.sd == pytest.approx(1.0)
    assert b.duration_pct.mean == pytest.approx(20.0)


# --- stimulator frames, pulse widths, phases -----------------------------------------------------------------

def test_frames_hold_the_mean_level_and_pulse_widths_follow_the_recruitment_curve() -> None:
    edges = frame_edges_pct(1.2, 25.0)
    assert edges.size == 31 and edges[1] == pytest.approx(100 * 0.04 / 1.2) and edges[-1] == 100
    grid = np.arange(1000) / 10
    mean = np.zeros((1000, 4))
    mean[grid < 50, 0] = 0.5       # knee flexor 0.5 in the first half
    mean[:, 1] = grid / 100        # knee extensor ramps 0 -> 1
    mean[:, 3] = 0.03              # hip extensor below the threshold
    levels = frame_levels(mean, edges)
    assert levels[0, 0] == pytest.approx(0.5) and levels[-1, 0] == 0
    centres = np.array([grid[(grid >= a) & (grid < b)].mean() for a, b in itertools.pairwise(edges)])
    np.testing.assert_allclose(levels[:, 1], centres / 100, atol=1e-12)
    pw = pulse_width_us(levels, np.array([20, 30, 40, 50.0]), np.array([220, 330, 440, 550.0]), active_above=0.05)
    assert pw[0, 0] == pytest.approx(20 + 0.5 * 200)
    assert np.all(pw[:, 3] == 0)                    # below the threshold: no stimulation, not threshold width
    on = pw[:, 1] > 0
    assert np.all((pw[on, 1] >= 30) & (pw[on, 1] <= 330)) and not on[0]
    assert pulse_width_us(np.array([[1.7]]), np.array([20.0]), np.array([220.0]), 0.05)[0, 0] == 220


def test_phases_follow_perry_for_a_60_percent_stance_and_levels_are_phase_means() -> None:
    bounds = phase_bounds_pct(np.array([60.0, 65.0]))
    np.testing.assert_allclose(bounds[0, :, 0], [0, 10, 30, 50, 60, 60 + 40 / 3, 60 + 80 / 3])
    np.testing.assert_allclose(bounds[0, -1, 1], 100)
    assert bounds[1, 3, 1] == 65.0 and len(PHASE_NAMES) == 7
    grid = np.arange(1000) / 10
    cycles = np.zeros((2, 1000, 4))
    cycles[:, (grid >= 30) & (grid < 50), 2] = 0.4          # hip flexor on in terminal stance of stride 1
    level, active = phase_levels(cycles, bounds, 0.05)
    assert level[0, 2, 2] == pytest.approx(0.4) and active[0, 2, 2] == pytest.approx(1.0)
    assert level[0, 1, 2] == 0 and level[0, 3, 2] == 0


def test_emg_names_and_a_delayed_envelope() -> None:
    assert emg_channel("Quadriceps") == "knee_extensor" and emg_channel("biceps_femoris") == "knee_flexor"
    assert emg_channel("tibialis") is None and emg_channel("tibialis", {"tibialis": "hip_flexor"}) == "hip_flexor"
    assert parse_emg_map(["TA=hip_flexor"]) == {"ta": "hip_flexor"}
    with pytest.raises(Exception, match="expected NAME=CHANNEL"):
        parse_emg_map(["ta:knee"])
    grid = np.arange(1000) / 10
    act = np.where((grid >= 10) & (grid < 35), 0.3, 0.0)[None].repeat(5, 0)
    emg = 40.0 * np.roll(act, 30, axis=1) + 2.0   # 3 % later, other unit, a baseline
    cmp = compare_emg("quadriceps", "knee_extensor", act, emg, threshold=0.05)
    assert cmp.correlation > 0.7 and np.nanmax(cmp.emg_mean) == pytest.approx(1.0)
    (pair,) = cmp.pairs
    assert pair.onset_difference_pct == pytest.approx(-3.0) and pair.offset_difference_pct == pytest.approx(-3.0)


# --- the command ---------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def short_result(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("pat")
    return simulate(short_trajectory(d), d / "r.h5")


def test_json_output_validates_and_carries_provenance(short_result: Path, tmp_path: Path) -> None:
    out = tmp_path / "p.json"
    res = runner.invoke(app, ["patterns", str(short_result), "-o", str(out), "--rate-hz", "20"])
    assert res.exit_code == ExitCode.OK, res.output
    doc = json.loads(out.read_text())
    jsonschema.validate(doc, schema())
    prov = doc["provenance"]
    with h5py.File(short_result) as f:
        assert prov["result_provenance"]["trajectory_sha256"] == f.attrs["trajectory_sha256"]
    assert prov["result_sha256"] == file_sha256(short_result) and prov["options"]["rate_hz"] == 20
    (p,) = doc["pattern_sets"]
    assert p["strides"]["used"] == p["strides"]["total"] >= 3
    assert p["stimulator"]["frame_period_s"] == pytest.approx(0.05)
    assert len(p["stimulator"]["frames"]) == int(np.ceil(p["stimulator"]["cycle_time_s"] * 20 - 1e-9))
    assert p["stimulator"]["recruitment"] is None and p["stimulator"]["frames"][0]["pulse_width_us"] is None
    assert [s["phase"] for s in p["soft_states"]] == list(PHASE_NAMES)
    # The schema is not a rubber stamp: a level above 1 fails it.
    p["stimulator"]["frames"][0]["level"]["knee_flexor"] = 1.5
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(doc, schema())
    res = runner.invoke(app, ["patterns", str(short_result), "-o", str(out)])
    assert res.exit_code == ExitCode.BAD_INPUT and "--force" in res.output


def test_csv_tables_with_pulse_widths_from_a_stimulation_section(short_result: Path, tmp_path: Path) -> None:
    subject = tmp_path / "with-stim.yaml"
    curves = {c: {"threshold_pulse_width_us": 40 + 10 * i, "saturation_pulse_width_us": 300, "max_current_ma": 60}
              for i, c in enumerate(("knee_flexor", "knee_extensor", "hip_flexor", "hip_extensor"))}
    subject.write_text(ABLE.read_text() + "stimulation: " + json.dumps(curves) + "\n")
    res = runner.invoke(app, ["patterns", str(short_result), "--format", "csv", "-o", str(tmp_path / "p.csv"),
                              "--stimulation", str(subject), "--threshold", "0.05"])
    assert res.exit_code == ExitCode.OK, res.output
    files = {t: tmp_path / f"p.{t}.csv" for t in ("stimulator", "timing", "soft-states", "events")}
    for path in files.values():
        text = path.read_text()
        assert f"sha256 {file_sha256(short_result)}" in text.splitlines()[0]
    assert "knee_extensor 50-300 us at 60 mA" in files["stimulator"].read_text()
    rows = list(csv.DictReader(ln for ln in files["stimulator"].open() if not ln.startswith("#")))
    for i, c in enumerate(("knee_flexor", "knee_extensor", "hip_flexor", "hip_extensor")):
        level = np.array([float(r[f"level_{c}"]) for r in rows])
        pw = np.array([float(r[f"pulse_width_{c}_us"]) for r in rows])
        assert np.all(pw[level <= 0.05] == 0)
        # Levels are printed to 4 decimals: 0.5e-4 of the 250-260 us span.
        np.testing.assert_allclose(pw[level > 0.05], (40 + 10 * i) + level[level > 0.05] * (300 - 40 - 10 * i),
                                   atol=0.014)
    timing = list(csv.DictReader(ln for ln in files["timing"].open() if not ln.startswith("#")))
    assert {r["channel"] for r in timing} == {"knee_flexor", "knee_extensor", "hip_flexor", "hip_extensor"}
    ke = [r for r in timing if r["channel"] == "knee_extensor"]
    assert float(ke[0]["onset_pct_mean"]) < 15 and float(ke[0]["offset_pct_mean"]) < 40  # early-stance extensor


def test_sensitivity_result_one_set_per_variation(short_result: Path, tmp_path: Path) -> None:
    sens = write_sensitivity(tmp_path / "s.h5", short_result)
    out = tmp_path / "s.json"
    res = runner.invoke(app, ["patterns", str(sens), "-o", str(out)])
    assert res.exit_code == ExitCode.OK, res.output
    doc = json.loads(out.read_text())
    jsonschema.validate(doc, schema())
    assert [p["variation"] for p in doc["pattern_sets"]] == [0, 1]
    assert doc["variations_left_out"][0]["variation"] == 2 and "unstable" in doc["variations_left_out"][0]["reason"]
    base, weak = (p["timing"]["knee_extensor"]["peak_level"]["mean"] for p in doc["pattern_sets"])
    assert weak == pytest.approx(0.8 * base, rel=1e-3)
    assert doc["pattern_sets"][1]["changes"] == {"muscles.knee_extensor.c_20": 45.16}
    res = runner.invoke(app, ["patterns", str(sens), "-o", str(tmp_path / "one.json"), "--variation", "1"])
    assert res.exit_code == ExitCode.OK, res.output
    assert [p["variation"] for p in json.loads((tmp_path / "one.json").read_text())["pattern_sets"]] == [1]
    res = runner.invoke(app, ["patterns", str(sens), "-o", str(tmp_path / "x.json"), "--variation", "7"])
    assert res.exit_code == ExitCode.BAD_INPUT and "0-2" in res.output


def test_patterns_follow_the_stimulation_when_activation_dynamics_were_modelled(short_result: Path,
                                                                               tmp_path: Path) -> None:
    with_dynamics = tmp_path / "dyn.h5"
    with_dynamics.write_bytes(short_result.read_bytes())
    with h5py.File(with_dynamics, "a") as f:
        ds = f.create_dataset("excitation", data=0.5 * f["activation"][()])
        ds.attrs["channels"] = f["activation"].attrs["channels"]
        ds.attrs["units"] = "1 (stimulation level driving the activation dynamics)"
    peaks = {}
    for signal in ("auto", "activation"):
        out = tmp_path / f"{signal}.json"
        res = runner.invoke(app, ["patterns", str(with_dynamics), "-o", str(out), "--signal", signal])
        assert res.exit_code == ExitCode.OK, res.output
        (p,) = json.loads(out.read_text())["pattern_sets"]
        peaks[p["signal"]] = p["timing"]["knee_extensor"]["peak_level"]["mean"]
    assert peaks["excitation"] == pytest.approx(0.5 * peaks["activation"], abs=1e-4)
    res = runner.invoke(app, ["patterns", str(short_result), "-o", str(tmp_path / "x.json"), "--signal", "excitation"])
    assert res.exit_code == ExitCode.BAD_INPUT and "no /excitation" in res.output


def test_bad_and_foreign_files_exit_2_naming_the_file(short_result: Path, tmp_path: Path) -> None:
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f.attrs["format"] = "someone-else"
        f["x"] = np.arange(3)
    text = tmp_path / "text.h5"
    text.write_text("not hdf5\n")
    broken = tmp_path / "broken.h5"
    with h5py.File(short_result) as src, h5py.File(broken, "w") as f:
        for k, v in src.attrs.items():
            f.attrs[k] = v
        f["time"] = src["time"][()]
        f["activation"] = src["activation"][()][:, :3]
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(short_result.read_bytes()[:4000])
    cases = {truncated: "not a readable HDF5 file", text: "not a readable HDF5 file",
             foreign: "expected 'fesgait-simulate' or 'fesgait-sensitivity'",
             tmp_path / "missing.h5": "file not found", broken: "dataset /strides/start is missing"}
    for path, message in cases.items():
        for command in ("patterns", "report"):
            res = runner.invoke(app, [command, str(path), "-o", str(tmp_path / f"o-{command}")])
            assert res.exit_code == ExitCode.BAD_INPUT, (command, path, res.output)
            assert str(path) in res.output and message in res.output and "Traceback" not in res.output
    with pytest.raises(Exception, match="has shape") as info:
        read_result(broken)
    assert "dataset /angles/knee_desired is missing" in str(info.value)


def test_bad_options_exit_2(short_result: Path, tmp_path: Path) -> None:
    for args, message in ((["--rate-hz", "500"], "--rate-hz"), (["--threshold", "1.5"], "--threshold"),
                          (["--toe-off-pct", "120"], "--toe-off-pct")):
        res = runner.invoke(app, ["patterns", str(short_result), "-o", str(tmp_path / "x.json"), *args])
        assert res.exit_code == ExitCode.BAD_INPUT and message in res.output, res.output
    assert not (tmp_path / "x.json").exists()


# --- the shipped trajectory, both subjects -------------------------------------------------------------------

def test_patterns_on_the_shipped_230_strides_for_both_subjects(tmp_path: Path) -> None:
    docs = {}
    for subject in (ABLE, SCI):
        result = simulate(SHIPPED_TRAJECTORY, tmp_path / f"{subject.stem}.h5", subject)
        out = tmp_path / f"{subject.stem}.json"
        res = runner.invoke(app, ["patterns", str(result), "-o", str(out)])
        assert res.exit_code == ExitCode.OK, res.output
        docs[subject.stem] = json.loads(out.read_text())
        jsonschema.validate(docs[subject.stem], schema())
        (p,) = docs[subject.stem]["pattern_sets"]
        assert p["strides"]["used"] == 230
        assert 64 < p["events"]["toe_off_pct"]["mean"] < 67 and len(p["stimulator"]["frames"]) == 30
        ke = p["timing"]["knee_extensor"]["bursts"][0]
        # Knee extensor in loading response and mid stance, off before terminal stance, the same in every stride.
        assert ke["strides"] == 230 and 3 < ke["onset_pct"]["mean"] < 10 and 25 < ke["offset_pct"]["mean"] < 36
        assert ke["onset_pct"]["sd"] < 2
        he = p["timing"]["hip_extensor"]["bursts"][0]
        assert he["onset_pct"]["mean"] < 5  # hip extensor right after heel strike
    able, sci = (d["pattern_sets"][0]["timing"] for d in docs.values())
    # The weaker SCI muscles need more activation for the same motion, on every channel.
    for c in ("knee_flexor", "knee_extensor", "hip_flexor"):
        assert sci[c]["peak_level"]["mean"] > 1.2 * able[c]["peak_level"]["mean"]
