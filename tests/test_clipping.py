"""Reference tests of the joint-space state clipping that replaces (A11)-(A13).

Expected behaviour, from the notes ("State clipping in joint space"): clip the hip angle phi_H = phi_T - phi_TR - pi
(with the trunk angle of the sample), then the knee angle phi_K = phi_T - phi_S, to the subject's ranges of motion;
stop only the joint-velocity component that pushes past a bound; record every sample where a bound was hit.
The expected state is built in the test in joint coordinates and mapped back to segment angles.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest

from fesgait.config.subject import load_subject
from fesgait.control.clipping import clip_to_range_of_motion
from fesgait.model.params import LegParams

SUBJECTS_DIR = Path(__file__).resolve().parents[1] / "subjects"
SUBJECTS = ["able-bodied", "sci-t10"]


@functools.cache
def leg_params(name: str) -> LegParams:
    return load_subject(SUBJECTS_DIR / f"{name}.yaml").to_leg_params()


def bounds(p: LegParams):
    return float(p.knee_min_rad), float(p.knee_max_rad), float(p.hip_min_rad), float(p.hip_max_rad)


def random_state(rng: np.random.Generator, n: int, knee_range, hip_range):
    trunk = rng.uniform(0.4 * np.pi, 0.6 * np.pi, n)  # the paper's trunk range 2pi/5..3pi/5
    trunk_vel = rng.uniform(-1, 1, n)
    knee, hip = rng.uniform(*knee_range, n), rng.uniform(*hip_range, n)
    knee_vel, hip_vel = rng.uniform(-8, 8, n), rng.uniform(-8, 8, n)
    x3 = hip + trunk + np.pi
    x1 = x3 - knee
    x4 = hip_vel + trunk_vel
    x2 = x4 - knee_vel
    return (x1, x2, x3, x4, trunk, trunk_vel), (knee, knee_vel, hip, hip_vel)


def _clip(p: LegParams, state):
    return clip_to_range_of_motion(*state, *bounds(p))


def test_subject_bounds_are_the_paper_ranges() -> None:
    # Paper, Methods: 0 <= phi_K <= pi/2, -pi/4 <= phi_H <= 3 pi/8 (both subject files use these).
    for name in SUBJECTS:
        np.testing.assert_allclose(bounds(leg_params(name)), [0.0, np.pi / 2, -np.pi / 4, 3 * np.pi / 8],
                                   rtol=0, atol=1e-15)


@pytest.mark.parametrize("subject", SUBJECTS)
def test_clipped_state_within_bounds_and_as_specified(subject: str) -> None:
    p = leg_params(subject)
    k_lo, k_hi, h_lo, h_hi = bounds(p)
    rng = np.random.default_rng(42 + SUBJECTS.index(subject))
    # Well beyond both ends of both joints.
    state, (knee, knee_vel, hip, hip_vel) = random_state(rng, 4000, (-1.0, 2.6), (-1.8, 2.2))
    trunk, trunk_vel = state[4], state[5]
    x1, x2, x3, x4, knee_hit, hip_hit = _clip(p, state)

    new_knee, new_hip = x3 - x1, x3 - trunk - np.pi
    assert np.all((new_knee >= k_lo - 1e-12) & (new_knee <= k_hi + 1e-12))
    assert np.all((new_hip >= h_lo - 1e-12) & (new_hip <= h_hi + 1e-12))

    # Expected, in joint coordinates: angles clipped, a joint velocity zeroed only if it points out of the range
    # at a bound that was passed.
    knee_lo, knee_hi_, hip_lo, hip_hi_ = knee < k_lo, knee > k_hi, hip < h_lo, hip > h_hi
    want_knee, want_hip = np.clip(knee, k_lo, k_hi), np.clip(hip, h_lo, h_hi)
    want_knee_vel = np.where((knee_lo & (knee_vel < 0)) | (knee_hi_ & (knee_vel > 0)), 0.0, knee_vel)
    want_hip_vel = np.where((hip_lo & (hip_vel < 0)) | (hip_hi_ & (hip_vel > 0)), 0.0, hip_vel)
    np.testing.assert_allclose(new_knee, want_knee, rtol=0, atol=1e-12)
    np.testing.assert_allclose(new_hip, want_hip, rtol=0, atol=1e-12)
    np.testing.assert_allclose(x4 - x2, want_knee_vel, rtol=0, atol=1e-12)
    np.testing.assert_allclose(x4 - trunk_vel, want_hip_vel, rtol=0, atol=1e-12)
    # Hits are recorded exactly where the incoming joint angle was out of range.
    np.testing.assert_array_equal(knee_hit, knee_lo | knee_hi_)
    np.testing.assert_array_equal(hip_hit, hip_lo | hip_hi_)
    # All the interesting combinations occurred.
    for mask in (knee_lo, knee_hi_, hip_lo, hip_hi_, knee_lo & hip_hi_, knee_hi_ & hip_lo, ~(knee_hit | hip_hit)):
        assert mask.sum() > 20


@pytest.mark.parametrize("subject", SUBJECTS)
def test_in_range_states_untouched(subject: str) -> None:
    p = leg_params(subject)
    k_lo, k_hi, h_lo, h_hi = bounds(p)
    rng = np.random.default_rng(7)
    state, _ = random_state(rng, 2000, (k_lo + 1e-9, k_hi - 1e-9), (h_lo + 1e-9, h_hi - 1e-9))
    out = _clip(p, state)
    for got, want in zip(out[:4], state[:4], strict=True):
        np.testing.assert_array_equal(got, want)  # bit for bit
    assert not out[4].any() and not out[5].any()


@pytest.mark.parametrize("subject", SUBJECTS)
def test_only_the_pushing_component_is_stopped(subject: str) -> None:
    # Hand-made cases (knee at 1.8 rad > pi/2, or hip at -1.0 rad < -pi/4), each with the joint moving outward or
    # back inward.  Expected joint velocities follow from the rule directly.
    p = leg_params(subject)
    trunk = np.full(4, np.pi / 2)
    trunk_vel = np.array([0.3, 0.3, -0.2, -0.2])
    knee = np.array([1.8, 1.8, 0.5, 0.5])
    hip = np.array([0.2, 0.2, -1.0, -1.0])
    knee_vel = np.array([2.0, -2.0, 3.0, -3.0])  # cases 0 (out) / 1 (back in) at the knee's upper bound
    hip_vel = np.array([1.0, -1.0, -4.0, 4.0])  # cases 2 (out) / 3 (back in) at the hip's lower bound
    x3 = hip + trunk + np.pi
    x1 = x3 - knee
    x4 = hip_vel + trunk_vel
    x2 = x4 - knee_vel
    c1, c2, c3, c4, k_hit, h_hit = _clip(p, (x1, x2, x3, x4, trunk, trunk_vel))
    np.testing.assert_allclose(c4 - c2, [0.0, -2.0, 3.0, -3.0], atol=1e-12)  # knee velocity
    np.testing.assert_allclose(c4 - trunk_vel, [1.0, -1.0, 0.0, 4.0], atol=1e-12)  # hip velocity
    np.testing.assert_allclose(c3 - c1, [np.pi / 2, np.pi / 2, 0.5, 0.5], atol=1e-12)
    np.testing.assert_allclose(c3 - trunk - np.pi, [0.2, 0.2, -np.pi / 4, -np.pi / 4], atol=1e-12)
    # A knee stop moves the shank only; the thigh keeps its angle and rate.
    np.testing.assert_array_equal(c3[:2], x3[:2])
    np.testing.assert_array_equal(c4[:2], x4[:2])
    np.testing.assert_array_equal(k_hit, [True, True, False, False])
    np.testing.assert_array_equal(h_hit, [False, False, True, True])


def test_per_element_bounds_broadcast() -> None:
    # Bounds may differ per batch element (stacked subjects); element i uses bound i.
    rng = np.random.default_rng(3)
    state, (knee, _, hip, _) = random_state(rng, 500, (-0.5, 2.2), (-1.2, 1.6))
    k_hi = rng.uniform(1.0, 1.6, 500)
    h_lo = rng.uniform(-0.9, -0.3, 500)
    x1, _, x3, _, k_hit, h_hit = clip_to_range_of_motion(*state, 0.0, k_hi, h_lo, 3 * np.pi / 8)
    np.testing.assert_allclose(x3 - x1, np.clip(knee, 0.0, k_hi), atol=1e-12)
    np.testing.assert_allclose(x3 - state[4] - np.pi, np.clip(hip, h_lo, 3 * np.pi / 8), atol=1e-12)
    np.testing.assert_array_equal(k_hit, (knee < 0) | (knee > k_hi))
    np.testing.assert_array_equal(h_hit, (hip < h_lo) | (hip > 3 * np.pi / 8))
