"""Endurance as a clinician reads it: how long and how far the patient walks before tracking fails for good, what
limits it, and by how much; or that the model's fitness settles where it can go on.

From a session's fatigue outcome (:mod:`fesgait.analysis.fatigue`) and the walk's speed
(:mod:`fesgait.analysis.walk`):

- **Endurance** ends at the first stride that starts a run of ``failed_strides`` untrackable strides in a row (an
  isolated stride that misses, and the walk goes on, is not the end of the walk); the walking time and, where the
  speed is known, the distance up to it; the limiting muscle of that stride with its fitness, and how far short it
  is (the largest demand beyond that muscle's fatigued capacity [N m], and the share of the stride's samples where
  a demand exceeds its capacity).
- **The margin**: each muscle's *need* is the largest fraction of its fresh capacity the walk asks of it beyond
  the shortfall tolerance, ``(demand - tolerance) / capacity``, at any sample of the strides walked (inverse
  dynamics of the desired motion, eqs. 1-11): the fitness it must keep for them to stay trackable; its *plateau* is
  its lowest
  fitness over the last :data:`PLATEAU_SHARE` of the session's walking time; the margin is plateau minus need, and
  the most loaded muscle the one with the smallest margin.  In a set without flexor/extensor pairs (a muscle of
  two joints) no muscle alone must give a joint's torque: the need is then the share of its fresh capacity the
  muscle gives in the least-activation split of the demands over the muscles at their plateau fitness
  (:mod:`fesgait.analysis.muscle_split`), so that the margin is what it keeps beyond what that split asks of it.
- **Indefinite in this model**: no run of failures in the session, every fitness settled (over the last
  :data:`PLATEAU_SHARE` of the walking time it moves by less than :data:`PLATEAU_TOLERANCE`) and a positive margin:
  the muscles can go on giving what the walk needs for as long as the model's fitness stays there.  Otherwise a
  session that never fails is "at least" its length.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from fesgait.analysis.fatigue import FatigueOutcome, walking_and_rest
from fesgait.analysis.feasibility import UNMET_TOLERANCE_NM
from fesgait.analysis.kinematics import BatchMotion
from fesgait.analysis.muscle_split import split_demand
from fesgait.model.inverse import muscle_demand
from fesgait.model.params import FloatArray, LegParams
from fesgait.model.segments import segment_coefficients

#: Share of the session's walking time, at its end, over which the plateau fitness is taken [-].
PLATEAU_SHARE = 0.2
#: A fitness that moves by less than this over that share has settled [-].
PLATEAU_TOLERANCE = 0.005


def muscle_needs(params: LegParams, motion: BatchMotion, tolerance_n_m: float = 0.0) -> FloatArray:
    """``(n_strides, n)`` per stride and muscle the largest demand beyond the shortfall tolerance over its fresh
    capacity, ``(demand - tolerance) / capacity`` [-]: the fitness the muscle must keep for the stride to stay
    trackable (0 where its demand never exceeds the tolerance; inf where it must give torque it has none of).

    A set without flexor/extensor pairs: no muscle alone must give a joint's torque, so the need is that of the
    split of the demands less the tolerance over the muscles at the session's plateau fitness (:func:`endurance`):
    the share of its fresh capacity the muscle gives there, its activation in the split times that fitness
    (:func:`_split_needs`)."""
    if not params.muscles.has_pairs:
        return _split_needs(params, motion, tolerance_n_m, np.ones(params.muscles.n))
    inputs = replace(motion.inputs, capacity_factor=None)
    need_k, need_h, cap = muscle_demand(params, segment_coefficients(params), *motion.desired, inputs,
                                        joint_torque=motion.desired_joint_torques(params))
    demand = params.muscles.demand_by_sign(need_k, need_h)
    out = np.zeros((motion.mask.shape[1], len(demand)))
    with np.errstate(divide="ignore", invalid="ignore"):
        for i in range(len(demand)):
            c = np.broadcast_to(np.asarray(cap[i]), need_k.shape)
            over = demand[i] - tolerance_n_m
            ratio = np.where(over > 0.0, over / c, 0.0)
            ratio = np.where(motion.mask & np.isfinite(need_k) & np.isfinite(need_h), np.nan_to_num(
                ratio, nan=np.inf, posinf=np.inf), 0.0)
            out[:, i] = ratio.max(axis=0)
    return out


def _split_needs(params: LegParams, motion: BatchMotion, tolerance_n_m: float, fitness: FloatArray) -> FloatArray:
    """``(n_strides, n)`` per stride and muscle of a set without pairs the largest share of its fresh capacity it
    gives in the split of the demands less the tolerance over the muscles at ``fitness`` ``(n,)``
    (:func:`fesgait.analysis.muscle_split.split_demand`): its activation there times its fitness [-].  Where the
    split leaves torque unmet with the muscle at full activation, the activation it would need to make up the
    joint's shortfall alone is added (the largest over the joints it spans: unmet torque over its torque per unit
    activation there; inf where it has none)."""
    split = split_demand(params, motion, tolerance_n_m, fitness=fitness)
    mu = np.asarray(fitness, dtype=np.float64)[:, None, None]
    extra = np.zeros(split.activation.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        for j, unmet in enumerate((split.unmet_knee_n_m, split.unmet_hip_n_m)):
            for i, _ in params.muscles.spans(("knee", "hip")[j]):
                short = (split.activation[i] >= 1.0 - 1e-9) & (unmet > UNMET_TOLERANCE_NM)
                per_unit = np.abs(split.torque_matrix[..., j, i])
                extra[i] = np.maximum(extra[i], np.where(short, np.where(per_unit > 0.0, unmet / per_unit, np.inf),
                                                         0.0))
    need = (split.activation + extra) * mu
    return need.max(axis=1).T if need.shape[1] else np.zeros((motion.mask.shape[1], params.muscles.n))


def failure_run_start(trackable: np.ndarray, failed_strides: int) -> int | None:
    """Index of the first stride that starts ``failed_strides`` untrackable strides in a row (a run cut short by
    the session's end counts when it reaches the end), or None."""
    bad = ~np.asarray(trackable, bool)
    n = bad.size
    run = 0
    for k in range(n):
        run = run + 1 if bad[k] else 0
        if run == failed_strides:
            return k - failed_strides + 1
    return n - run if run else None


def shortfall(params: LegParams, motion: BatchMotion, stride: int, muscle: int) -> tuple[float, float]:
    """How far short stride ``stride`` is: the largest demand beyond muscle ``muscle``'s fatigued capacity [N m]
    (0 when within it) and the share of its samples where any demand exceeds its muscle's capacity [-].

    A set without flexor/extensor pairs: the largest torque the split of the demands over the fatigued muscles
    leaves unmet at a joint muscle ``muscle`` spans (:func:`fesgait.analysis.muscle_split.split_demand`), and the
    share of the samples where it leaves any unmet."""
    if not params.muscles.has_pairs:
        split = split_demand(params, motion)
        m = motion.mask[:, stride]
        joints = params.muscles.muscles[muscle].joints
        unmet = [split.unmet_knee_n_m[m, stride] if "knee" in joints else np.zeros(0),
                 split.unmet_hip_n_m[m, stride] if "hip" in joints else np.zeros(0)]
        worst = max(float(np.max(u, initial=0.0)) for u in unmet)
        share = float((split.unmet_n_m[m, stride] > UNMET_TOLERANCE_NM).mean()) if m.any() else 0.0
        return worst, share
    need_k, need_h, cap = muscle_demand(params, segment_coefficients(params), *motion.desired, motion.inputs,
                                        joint_torque=motion.desired_joint_torques(params))
    m = motion.mask[:, stride]
    k, h = need_k[m, stride], need_h[m, stride]
    c = [np.broadcast_to(np.asarray(x), need_k.shape)[m, stride] for x in cap]
    demand = (np.maximum(k, 0.0), np.maximum(-k, 0.0), np.maximum(h, 0.0), np.maximum(-h, 0.0))
    excess = [demand[i] - c[i] for i in range(4)]
    over = np.zeros(k.size, bool)
    for i in range(4):
        over |= (demand[i] > 0.0) & (excess[i] > 0.0)
    return float(max(np.max(excess[muscle], initial=0.0), 0.0)), float(over.mean()) if over.size else 0.0


def endurance(outcome: FatigueOutcome, params: LegParams, motion: BatchMotion, starts: np.ndarray,
              stops: np.ndarray, time_s: FloatArray, speed_m_s: float | None, failed_strides: int,
              tolerance_n_m: float = 0.0) -> dict[str, Any]:
    """The ``endurance`` entry of the summary (module docstring); ``tolerance_n_m`` is the shortfall a trackable
    stride may have (``fatigue.shortfall_tolerance_n_m``) [N m]."""
    n = outcome.trackable.size
    end = failure_run_start(outcome.trackable, failed_strides)
    walked = n if end is None else end
    walking_s, rest_s = walking_and_rest(np.asarray(time_s, float), np.asarray(starts), np.asarray(stops), walked)
    pairs = params.muscles.has_pairs
    needs = muscle_needs(params, motion, tolerance_n_m) if pairs else np.zeros(0)
    # The plateau: the lowest fitness of each muscle over the last share of the walking time of the session.
    t_start = np.asarray(time_s)[np.minimum(starts, time_s.size - 1)]
    durations = np.asarray(time_s)[np.minimum(stops, time_s.size - 1)] - t_start
    cum = np.cumsum(durations)
    tail = np.flatnonzero(cum >= (1.0 - PLATEAU_SHARE) * cum[-1]) if n else np.array([], int)
    fit = outcome.stride_min_fitness
    plateau = fit[tail].min(axis=0) if tail.size else np.ones(params.muscles.n)
    settled = bool(tail.size) and bool(np.all(fit[tail].max(axis=0) - fit[tail].min(axis=0) < PLATEAU_TOLERANCE))
    if not pairs:  # the split of the demands over the muscles at their plateau (muscle_needs)
        needs = _split_needs(params, motion, tolerance_n_m, plateau)
    need = needs[:max(walked, 1)].max(axis=0)
    margin = plateau - need
    channels = params.muscles.names
    most = int(np.argmin(margin))
    out: dict[str, Any] = {
        "failed_strides_in_a_row": failed_strides,
        "ends_at_stride": None if end is None else end + 1,
        "strides": walked, "walking_s": walking_s, "rest_s": rest_s,
        "distance_m": None if speed_m_s is None else speed_m_s * walking_s,
        "need": {c: float(need[i]) for i, c in enumerate(channels)},
        "plateau_fitness": {c: float(plateau[i]) for i, c in enumerate(channels)},
        "fitness_settled": settled,
        "most_loaded_muscle": channels[most], "margin": float(margin[most]),
        "indefinite_in_this_model": end is None and settled and bool(margin[most] > 0.0),
        "limiting_muscle": None, "limiting_fitness": None, "short_by_nm": None, "short_share_of_stride": None,
    }
    if end is not None:
        muscle = outcome.limiting_muscle if end == outcome.first_failure else None
        i = channels.index(muscle) if muscle is not None else int(np.argmax(needs[end] / np.maximum(
            outcome.stride_min_fitness[end], 1e-9)))
        short_nm, share = shortfall(params, motion, end, i)
        out.update(limiting_muscle=channels[i], limiting_fitness=float(outcome.stride_min_fitness[end, i]),
                   short_by_nm=short_nm, short_share_of_stride=share)
    return out


def endurance_line(e: dict[str, Any]) -> str:
    """The endurance in a clinician's words, one line."""
    minutes = f"{e['walking_s'] / 60.0:.1f} min"
    far = "" if e["distance_m"] is None else f", {e['distance_m']:.0f} m"
    margin = ("no muscle needed beyond the tolerance" if e["most_loaded_muscle"] is None else
              f"{e['most_loaded_muscle']} most loaded: needs {e['need'][e['most_loaded_muscle']]:.2f} of its fresh "
              f"capacity, settles at fitness {e['plateau_fitness'][e['most_loaded_muscle']]:.2f} (margin "
              f"{e['margin']:+.2f})")
    if "margin_kind" in e and e["most_loaded_muscle"] is not None:  # under a stimulation policy
        most = e["most_loaded_muscle"]
        margin = (f"{most} most loaded under the policy: margin {e['margin']:+.2f} (share of its fresh capacity "
                  f"delivered at the plateau, fitness {e['plateau_fitness'][most]:.2f}, less the share needed, at "
                  "the tightest sample)")
    if e["ends_at_stride"] is not None:
        return (f"endurance: {e['strides']} strides ({minutes}{far}) before tracking fails for "
                f"{e['failed_strides_in_a_row']} strides in a row from stride {e['ends_at_stride']}: "
                f"{e['limiting_muscle']} at fitness {e['limiting_fitness']:.2f} is short by {e['short_by_nm']:.1f} "
                f"N m on {100 * e['short_share_of_stride']:.0f} % of the stride; {margin}")
    if e["indefinite_in_this_model"]:
        return f"endurance: indefinite in this model (the fitness settled; {margin}); the session walked {minutes}{far}"
    still = "the fitness settled" if e["fitness_settled"] else "the fitness was still falling"
    return f"endurance: at least the session, {e['strides']} strides ({minutes}{far}; {still}; {margin})"
