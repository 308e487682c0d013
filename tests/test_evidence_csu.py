"""Evidence on the real CSU treadmill trial (../shared/data/real/csuhmc-treadmill-2d).

Targets are the paper's able-bodied results (mean absolute errors over the walking sequence, Results section):
knee 0.0124 rad, hip 0.083 rad.  Nothing here was tuned to meet them: the subject files hold Tables I-III and the
settings are the defaults.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from _support import ABLE, CSU_TRIAL, SCI, need

from fesgait.config.settings import load_settings
from fesgait.config.subject import load_subject
from fesgait.io.marker_table import read_marker_table
from fesgait.signals.prepare import prepare_trajectory
from fesgait.simulation import SimulationResult, simulate

PAPER_KNEE_MEAN_RAD = 0.0124  # Results, able-bodied, 230 strides
PAPER_HIP_MEAN_RAD = 0.083


@cache
def run(subject: str, grf_point: str, method: str = "exact") -> SimulationResult:
    settings = load_settings(None, {"solver.grf_point": grf_point, "solver.method": method})
    prep = prepare_trajectory(read_marker_table(need(CSU_TRIAL)), settings)
    return simulate(load_subject(ABLE if subject == "able" else SCI), prep, settings)


@pytest.mark.parametrize("grf_point", ["shank-end", "cop"])
def test_able_bodied_errors_below_the_papers(grf_point: str) -> None:
    r = run("able", grf_point)
    assert r.grf_point == grf_point
    assert r.summary["strides_total"] == 2 and r.summary["strides_unstable"] == 0
    assert r.summary["knee_error_mean_rad"] < PAPER_KNEE_MEAN_RAD
    assert r.summary["hip_error_mean_rad"] < PAPER_HIP_MEAN_RAD
    # The paper: "activations do not saturate" for the able-bodied subject.
    assert max(r.summary["saturation_fraction"].values()) == 0.0


@pytest.mark.parametrize("grf_point", ["shank-end", "cop"])
def test_sci_subject_tracks_worse_than_able_bodied(grf_point: str) -> None:
    able, sci = run("able", grf_point), run("sci", grf_point)
    assert sci.summary["knee_error_mean_rad"] > able.summary["knee_error_mean_rad"]
    assert sci.summary["hip_error_mean_rad"] > able.summary["hip_error_mean_rad"]
    # Weaker muscles need more of their capacity for the same motion.
    assert np.nanmean(sci.activation) > np.nanmean(able.activation)


@pytest.mark.parametrize(("subject", "grf_point"), [("able", "shank-end"), ("able", "cop"), ("sci", "cop")])
def test_exact_is_no_worse_than_clip(subject: str, grf_point: str) -> None:
    exact, clip = run(subject, grf_point, "exact"), run(subject, grf_point, "clip")
    for key in ("cost", "knee_error_mean_rad", "hip_error_mean_rad"):
        assert np.all(exact.errors[key] <= clip.errors[key]), key


def test_centre_of_pressure_lowers_the_knee_demand() -> None:
    # notes/model.md: with the force at the COP the able-bodied knee error fell and activations dropped several-fold.
    g, cop = run("able", "shank-end"), run("able", "cop")
    assert cop.summary["knee_error_mean_rad"] < g.summary["knee_error_mean_rad"]
    assert np.nanmean(cop.activation[:, 1]) < 0.5 * np.nanmean(g.activation[:, 1])  # knee extensor


def test_sci_shank_end_reports_why_a_stride_fails() -> None:
    r = run("sci", "shank-end")
    # The one-step controller loses the SCI subject on one stride (the paper: weak muscles make it unstable);
    # the feasibility report must show where the hip torque demand exceeds the muscles' capacity.
    assert r.summary["strides_unstable"] >= 1
    assert any(s.startswith("unstable: ") and "% of the stride" in s for s in r.status)
    hip = r.feasibility["hip_torque"]
    assert np.all(hip.fraction > 0) and np.all(hip.worst > 0) and np.all((hip.worst_percent >= 0)
                                                                         & (hip.worst_percent <= 100))
