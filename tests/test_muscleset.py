"""The muscles as data: the paper's leg as a :class:`MuscleSet` equals every table the code held before it, its
arithmetic is bit for bit that of the equations written out, and a set without pairs is refused where pairs are
needed."""

from __future__ import annotations

import numpy as np
import pytest

from fesgait.model.muscleset import (
    JOINTS,
    PAPER_LEG,
    Muscle,
    MuscleSet,
    muscle_set_from,
)

# The tables the code held before the muscles were data (written out here as they were).
CHANNELS = ("knee_flexor", "knee_extensor", "hip_flexor", "hip_extensor")
SHORT = {"knee_flexor": "KF", "knee_extensor": "KE", "hip_flexor": "HF", "hip_extensor": "HE"}
LABELS = {"knee_flexor": "knee flexor", "knee_extensor": "knee extensor", "hip_flexor": "hip flexor",
          "hip_extensor": "hip extensor"}
MUSCLE_SIGN = (1.0, -1.0, 1.0, -1.0)
SIGN_OF_MUSCLE = np.array([1.0, -1.0, 1.0, -1.0])
JOINT_OF_MUSCLE = np.array([0, 0, 1, 1])
MUSCLE_FIELDS = {"1": "knee_flexor", "2": "knee_extensor", "3": "hip_flexor", "4": "hip_extensor"}
ANTAGONIST = {"KF": "KE", "KE": "KF", "HF": "HE", "HE": "HF"}


def test_the_paper_leg_equals_every_table_it_replaces() -> None:
    leg = PAPER_LEG
    assert leg.n == 4 and leg.names == CHANNELS
    assert dict(zip(leg.names, leg.labels, strict=True)) == SHORT
    assert dict(zip(leg.names, leg.titles, strict=True)) == LABELS
    assert leg.signs == MUSCLE_SIGN
    assert np.array_equal(np.asarray(leg.signs), SIGN_OF_MUSCLE)
    assert np.array_equal(np.asarray(leg.drives), JOINT_OF_MUSCLE)
    assert {str(i + 1): n for i, n in enumerate(leg.names)} == MUSCLE_FIELDS
    (kf, ke), (hf, he) = leg.pairs()  # type: ignore[misc]
    lab = leg.labels
    assert {lab[kf]: lab[ke], lab[ke]: lab[kf], lab[hf]: lab[he], lab[he]: lab[hf]} == ANTAGONIST
    # The joint rules: muscles 0-1 act on the knee, 2-3 on the hip ("j < 2"), the cost's lambda groups
    # lambda_1 (u_1^2 + u_2^2) + lambda_2 (u_3^2 + u_4^2).
    assert [i for i, _ in leg.spans("knee")] == [0, 1] and [i for i, _ in leg.spans("hip")] == [2, 3]
    assert leg.cost_groups() == (("knee", (0, 1)), ("hip", (2, 3)))
    assert leg.joints == JOINTS == ("knee", "hip")
    assert muscle_set_from(leg.describe()) == leg


def _random(shape: tuple[int, ...], rng: np.random.Generator) -> np.ndarray:
    x = rng.normal(size=shape) * 50.0
    x.flat[::7] = 0.0
    x.flat[3::11] = -0.0
    return x


def test_the_arithmetic_is_bit_for_bit_the_equations_written_out() -> None:
    rng = np.random.default_rng(3)
    f = [np.abs(_random((257,), rng)) for _ in range(4)]
    f[2][5] = np.nan  # a NaN of the hip stays at the hip
    a = np.clip(rng.uniform(-0.2, 1.2, (4, 257)), 0.0, 1.0)
    tau_k, tau_h = PAPER_LEG.net_torques(f, a)
    with np.errstate(invalid="ignore"):
        assert np.array_equal(tau_k, f[0] * a[0] - f[1] * a[1])
        assert np.array_equal(tau_h, f[2] * a[2] - f[3] * a[3], equal_nan=True)
    assert np.all(np.isfinite(tau_k))
    # Signed zeros survive (a sum started at 0.0 would turn -0.0 into +0.0).
    zk, _ = PAPER_LEG.net_torques([np.array([0.0]), np.array([0.0]), np.array([1.0]), np.array([1.0])],
                                  np.array([[-0.0], [0.0], [0.0], [0.0]]))
    assert np.signbit(zk[0]) == np.signbit(0.0 * -0.0 - 0.0 * 0.0)
    l1, l2 = rng.uniform(0.1, 3.0, 257), 0.7
    cost = PAPER_LEG.activation_cost(a, l1, l2)
    assert np.array_equal(cost, l1 * (a[0] ** 2 + a[1] ** 2) + l2 * (a[2] ** 2 + a[3] ** 2))
    w = [[_random((257,), rng) for _ in range(2)] for _ in range(2)]
    cols = PAPER_LEG.rate_columns(w, f, 0.01)
    sign = (1.0, -1.0, 1.0, -1.0)
    want = np.transpose(np.stack([np.stack([0.01 * w[0][j // 2] * sign[j] * f[j], 0.01 * w[1][j // 2] * sign[j] * f[j]])
                                  for j in range(4)]), (2, 1, 0))
    assert np.array_equal(cols, want, equal_nan=True)
    lam = PAPER_LEG.weights(l1, l2, 257)
    assert np.array_equal(lam[:2], np.stack([l1, l1])) and np.array_equal(lam[2:], np.full((2, 257), 0.7))
    tk, th = _random((257,), rng), _random((257,), rng)
    g = [np.abs(x) for x in f]
    g[1][:10] = 0.0
    u = PAPER_LEG.allocate(tk, th, g)
    with np.errstate(divide="ignore", invalid="ignore"):
        want_u = np.clip(np.stack([np.where(g[0] > 1e-9, np.maximum(tk, 0.0) / g[0], 0.0),
                                   np.where(g[1] > 1e-9, np.maximum(-tk, 0.0) / g[1], 0.0),
                                   np.where(g[2] > 1e-9, np.maximum(th, 0.0) / g[2], 0.0),
                                   np.where(g[3] > 1e-9, np.maximum(-th, 0.0) / g[3], 0.0)]), 0.0, 1.0)
    assert np.array_equal(u, want_u, equal_nan=True)
    # Each joint's demand by its sign: what the endurance and the stimulation policy's margins wrote out.
    tk[3], th[4] = -0.0, np.nan
    demand = PAPER_LEG.demand_by_sign(tk, th)
    want_d = (np.maximum(tk, 0.0), np.maximum(-tk, 0.0), np.maximum(th, 0.0), np.maximum(-th, 0.0))
    assert len(demand) == 4
    for got, want in zip(demand, want_d, strict=True):
        assert np.array_equal(got, want, equal_nan=True) and np.array_equal(np.signbit(got), np.signbit(want))


HAMSTRINGS = Muscle("hamstrings", "HAM", (("hip", -1.0), ("knee", 1.0)), "knee", "knee")


def test_a_set_with_a_biarticular_muscle_has_no_pairs_and_says_why() -> None:
    leg = MuscleSet((*PAPER_LEG.muscles, HAMSTRINGS), "five")
    assert leg.pairs() is None and not leg.has_pairs
    # Its single-joint muscles keep a pair on each joint; without the knee extensor the knee has none.
    assert leg.single_joint_pairs() == ((0, 1), (2, 3))
    assert MuscleSet((*PAPER_LEG.muscles[::2], PAPER_LEG.muscles[3], HAMSTRINGS), "no-ke").single_joint_pairs() is None
    (msg,) = leg.problems_without_pairs("method exact")
    assert "hamstrings spans two joints" in msg and "use method dp" in msg
    with pytest.raises(ValueError, match="hamstrings spans two joints"):
        leg.allocate(np.zeros(3), np.zeros(3), [np.ones(3)] * 5)
    with pytest.raises(ValueError, match=r"hamstrings spans two joints.*least activation"):
        leg.demand_by_sign(np.zeros(3), np.zeros(3))
    # Its torque reaches both joints, in its own direction at each.
    f = [np.full(2, 10.0)] * 5
    a = np.array([[0.0, 0.0]] * 4 + [[1.0, 0.5]])
    tau_k, tau_h = leg.net_torques(f, a)
    assert np.array_equal(tau_k, [10.0, 5.0]) and np.array_equal(tau_h, [-10.0, -5.0])
    assert [i for i, _ in leg.spans("knee")] == [0, 1, 4] and [i for i, _ in leg.spans("hip")] == [2, 3, 4]


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"name": "Knee"}, "lower-case identifier"),
    ({"arm": (("ankle", 1.0),), "drives": "ankle"}, "not one of knee, hip"),
    ({"arm": (("knee", 0.0),)}, "finite non-zero"),
    ({"drives": "hip"}, "does not span"),
    ({"cost_group": "trunk"}, "cost group"),
])
def test_a_muscle_with_bad_data_is_refused_saying_what(kwargs: dict[str, object], message: str) -> None:
    data: dict[str, object] = {"name": "m", "label": "M", "arm": (("knee", 1.0),), "drives": "knee",
                               "cost_group": "knee", **kwargs}
    with pytest.raises(ValueError, match=message):
        Muscle(**data)  # type: ignore[arg-type]


def test_a_set_naming_a_muscle_twice_is_refused() -> None:
    with pytest.raises(ValueError, match="name knee_flexor used twice"):
        MuscleSet((PAPER_LEG.muscles[0], PAPER_LEG.muscles[0]), "twice")


def test_the_model_terms_are_those_of_the_equations_written_out() -> None:
    # The paper's leg through the set against eqs. (4)-(9) and (12)'s columns as the code held them: capacities
    # of the knee muscles from the knee, of the hip muscles from the hip; G's columns +-F_i W[:, joint].
    from _support import ABLE

    from fesgait.config.subject import load_subject
    from fesgait.control.discrete_model import torque_columns
    from fesgait.model.dynamics import ExternalInputs, dynamics_terms
    from fesgait.model.muscles import extensor_velocity_factor, flexor_velocity_factor, torque_angle
    from fesgait.model.segments import segment_coefficients

    params = load_subject(ABLE).to_leg_params()
    rng = np.random.default_rng(5)
    n = 64
    x1, x3 = rng.uniform(3.6, 4.6, n), rng.uniform(4.2, 5.2, n)
    x2, x4 = rng.normal(0, 3, n), rng.normal(0, 3, n)
    ext = ExternalInputs(trunk_rad=np.full(n, np.pi / 2), trunk_vel_rad_s=np.zeros(n), hip_acc_x_m_s2=np.zeros(n),
                         hip_acc_y_m_s2=np.zeros(n), grf_x_n=rng.normal(0, 50, n), grf_y_n=rng.uniform(0, 500, n))
    t = dynamics_terms(params, segment_coefficients(params), x1, x2, x3, x4, ext)
    c = params.c
    knee, hip, kv, hv = t.knee_rad, t.hip_rad, t.knee_vel_rad_s, t.hip_vel_rad_s
    want = (torque_angle(c, 0, knee) * flexor_velocity_factor(c[0, 3], c[0, 4], kv),
            torque_angle(c, 1, knee) * extensor_velocity_factor(c[1, 3], c[1, 4], kv),
            torque_angle(c, 2, hip) * flexor_velocity_factor(c[2, 3], c[2, 4], hv),
            torque_angle(c, 3, hip) * extensor_velocity_factor(c[3, 3], c[3, 4], hv))
    for got, ref in zip(t.capacity, want, strict=True):
        assert np.array_equal(got, ref)
    cols = torque_columns(t, 0.01)
    sign = (1.0, -1.0, 1.0, -1.0)
    for j in range(4):
        ws, wt = (t.w11, t.w21) if j < 2 else (t.w12, t.w22)
        assert np.array_equal(cols[:, 0, j], 0.01 * ws * sign[j] * t.capacity[j])
        assert np.array_equal(cols[:, 1, j], 0.01 * wt * sign[j] * t.capacity[j])


def test_methods_that_need_pairs_refuse_a_set_without_them_and_dp_does_not() -> None:
    from fesgait.control import methods

    five = MuscleSet((*PAPER_LEG.muscles, HAMSTRINGS), "five")
    assert methods.muscle_set_problems("dp", five) == []
    for name in ("exact", "clip"):
        (msg,) = methods.muscle_set_problems(name, five)
        assert msg.startswith(f"method {name} needs one flexor and one extensor per joint")
        assert methods.muscle_set_problems(name, PAPER_LEG) == []
