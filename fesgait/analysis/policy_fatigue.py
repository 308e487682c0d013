"""Endurance under a stimulation policy: the stimulator's levels, not the optimum's activations, tire the muscles.

With ``simulate --stimulation-policy`` (:mod:`fesgait.model.stimulation_policy`, docs/stimulation-policy.md):

- **Fitness** of each muscle follows (F1), or the reserve model (R1)-(R2), driven by its channel's level alone, over
  the whole session (walks, and rests between them, at level 0).  Why the level alone and not ``max(level, the
  optimum's activation)``: a paralysed muscle is activated by the stimulator and nothing else, so the stimulation it
  receives is what tires it; where the walk needs more of it than the level delivers, the stride is counted as not
  trackable below (the optimum's larger activation is not something the stimulator gives), so the maximum would
  differ only on strides that fail anyway, and by the part of the tolerance.
- **Trackable**: a stride whose optimum (solved once, with fresh muscles) is stable, and where at every sample what
  the walk needs of each muscle (the active torque of the desired motion by inverse dynamics, eqs. 1-11: the fresh
  optimum's torque where it tracks) is within what the stimulated, fatigued muscle gives, ``u mu F`` (plus the
  reflex's ``u_reflex r F`` for the muscles the reflex recruits), by at most ``fatigue.shortfall_tolerance_n_m``
  (:func:`fesgait.analysis.fatigue.fatigue_outcome` with that share as the capacity factor).
- **Torque delivered beyond the need** (a quadriceps near maximal through the stance while the knee needs less) is
  assumed absorbed: by the knee's extension stop where the knee rests on it, else by antagonists, the passive
  tissues and the walker.  It is not simulated; the motion is the optimum's.
- **The margin** of each muscle is the smallest, over the samples of the strides walked where the walk needs it, of
  the share its policy delivers at the plateau (each fitness and the reflex's strength at their lowest over the last
  :data:`fesgait.analysis.endurance.PLATEAU_SHARE` of the walking time) less the share the walk needs,
  ``(demand - tolerance) / F``; the most loaded muscle has the smallest.  Indefinite in this model: no run of failed
  strides, fitness and reflex settled, positive margin.
- **Fatigue's endurance** (``endurance.fatigue_limited``): the same count of strides, with each stride's shortfall
  taken only over the samples that the policy's fresh muscles (fitness 1, reflex unhabituated) deliver within the
  tolerance.  Where the policy misses the walk's need even fresh (a channel off where the walk needs its muscle),
  the strict endurance ends at stride 1 whatever the fatigue; this figure says how long the stimulated muscles
  last where the policy does suffice, and ``fresh_short_share`` how much of the stride the policy misses fresh.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from fesgait.analysis.endurance import PLATEAU_SHARE, PLATEAU_TOLERANCE, endurance, failure_run_start
from fesgait.analysis.fatigue import FatigueOutcome, fatigue_outcome, stride_minimum, walking_and_rest
from fesgait.analysis.feasibility import torque_excess
from fesgait.analysis.kinematics import BatchMotion, batch_motion
from fesgait.control.fatigue_session import stride_fitness
from fesgait.control.loop import TrackingProblem, TrackingResult
from fesgait.errors import InputError
from fesgait.model.fatigue import FatigueParams, integrate_channels
from fesgait.model.fatigue_reserve import integrate_reserve
from fesgait.model.inverse import muscle_demand
from fesgait.model.params import FloatArray, LegParams
from fesgait.model.segments import segment_coefficients
from fesgait.model.stimulation_policy import (
    REFLEX,
    StimulationPolicy,
    delivered_capacity,
    policy_levels,
    reflex_strength,
)


@dataclass(frozen=True)
class PolicySession:
    """A session's figures under a policy: the fatigue outcome, the endurance entry, the policy's summary entry,
    and on the session grid the levels ``(n + 1, n_grid)`` (the muscles', then the reflex's), the fitness
    ``(n, n_grid)``, the reflex's strength ``(n_grid,)`` and the delivered share ``(n, n_grid)``."""

    outcome: FatigueOutcome
    endurance: dict[str, Any]
    summary: dict[str, Any]
    levels: FloatArray
    fitness: FloatArray
    strength: FloatArray
    delivered: FloatArray


def policy_fitness(levels: FloatArray, dt_s: FloatArray, initial: float, p: FatigueParams) -> FloatArray:
    """Fitness ``(n, n_grid)`` from the muscles' levels ``(n, n_grid)`` held from each sample to the next: (F1), or
    the reserve model (R1)-(R2) from a full reserve."""
    n = levels.shape[0]
    act = np.ascontiguousarray(levels[:, :-1])
    start = np.full(n, float(initial))
    if p.has_reserve:
        return integrate_reserve(act, dt_s, start, np.zeros(n), p)[0]
    return integrate_channels(act, dt_s, start, p)


def _with_capacity(problem: TrackingProblem, share: FloatArray, starts: np.ndarray) -> TrackingProblem:
    factor = stride_fitness(share, starts, problem.z1.shape[0])
    return replace(problem, inputs=replace(problem.inputs, capacity_factor=factor))


def muscle_margins(params: LegParams, motion: BatchMotion, delivered_plateau: FloatArray, walked: int,
                   tolerance_n_m: float) -> FloatArray:
    """Per muscle ``(n,)`` the margin of the module docstring [-] (NaN for a muscle the walk never needs beyond the
    tolerance, -inf where it is needed with no capacity); ``delivered_plateau`` ``(n_rows, n, n_batch)`` per stride
    sample."""
    inputs = replace(motion.inputs, capacity_factor=None)
    need_k, need_h, cap = muscle_demand(params, segment_coefficients(params), *motion.desired, inputs,
                                        joint_torque=motion.desired_joint_torques(params))
    demand = params.muscles.demand_by_sign(need_k, need_h)
    n_rows = need_k.shape[0]
    keep = motion.mask.copy()
    keep[:, walked:] = False
    out = np.full(len(demand), np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        for i, d in enumerate(demand):
            c = np.broadcast_to(np.asarray(cap[i]), need_k.shape)
            over = (d > tolerance_n_m) & keep & np.isfinite(d)
            if over.any():
                spare = delivered_plateau[:n_rows, i, :] - (d - tolerance_n_m) / c
                # A need where the muscle has no capacity (0 of eqs. 4-9) is an infinite share: margin -inf.
                out[i] = float(np.min(np.where(over, np.where(np.isnan(spare), -np.inf, spare), np.inf)))
    return out


def fatigue_limited(params: LegParams, motion: BatchMotion, fresh_motion: BatchMotion, outcome: FatigueOutcome,
                    starts: np.ndarray, stops: np.ndarray, time_s: FloatArray, speed_m_s: float | None,
                    failed_strides: int, tolerance_n_m: float) -> dict[str, Any]:
    """``endurance.fatigue_limited`` (module docstring): strides, time and distance until ``failed_strides`` in a
    row are short beyond ``tolerance_n_m`` at samples their fresh policy delivers, with the muscle that fails."""
    ek, eh, need_k, need_h = torque_excess(params, motion)
    fk, fh, _, _ = torque_excess(params, fresh_motion)
    with np.errstate(invalid="ignore"):
        fresh_ok_k = motion.mask & (fk <= tolerance_n_m)
        fresh_ok_h = motion.mask & (fh <= tolerance_n_m)
        short_k = np.where(fresh_ok_k & np.isfinite(ek), ek, -np.inf)
        short_h = np.where(fresh_ok_h & np.isfinite(eh), eh, -np.inf)
    worst = np.maximum(short_k.max(axis=0, initial=-np.inf), short_h.max(axis=0, initial=-np.inf))
    n_samples = np.maximum(motion.mask.sum(axis=0), 1)
    fresh_short = ((motion.mask & ~fresh_ok_k) | (motion.mask & ~fresh_ok_h)).sum(axis=0) / n_samples
    n = worst.size
    end = failure_run_start(worst <= tolerance_n_m, failed_strides)
    walked = n if end is None else end
    walking, rest = walking_and_rest(np.asarray(time_s, float), starts, stops, walked)
    out: dict[str, Any] = {
        "ends_at_stride": None if end is None else end + 1, "strides": walked, "walking_s": walking,
        "rest_s": rest, "distance_m": None if speed_m_s is None else speed_m_s * walking,
        "fresh_short_share": float(fresh_short.mean()) if n else 0.0,
        "muscle": None, "fitness": None, "short_by_nm": None, "short_share_of_stride": None,
        "at_percent_of_stride": None,
    }
    if end is not None:
        pairs = params.muscles.require_pairs()
        knee = bool(short_k[:, end].max() >= short_h[:, end].max())
        short, need = (short_k, need_k) if knee else (short_h, need_h)
        k = int(np.argmax(short[:, end]))
        i = pairs[0 if knee else 1][0 if need[k, end] >= 0 else 1]
        out.update(muscle=params.muscles.names[i], fitness=float(outcome.stride_min_fitness[end, i]),
                   short_by_nm=float(short[k, end]),
                   short_share_of_stride=float(np.mean((short[:, end] > tolerance_n_m)[motion.mask[:, end]])),
                   at_percent_of_stride=100.0 * k / max(int(motion.mask[:, end].sum()), 1))
    return out


def policy_session(params: LegParams, problem: TrackingProblem, result: TrackingResult, status: list[str],
                   time_s: FloatArray, starts: np.ndarray, toe_offs: np.ndarray, stops: np.ndarray,
                   fatigue: FatigueParams, policy: StimulationPolicy, initial_fitness: float, tolerance_n_m: float,
                   failed_strides: int, speed_m_s: float | None) -> PolicySession:
    """The session's fatigue and endurance under ``policy`` (module docstring).

    ``problem`` and ``result`` are every stride of the session solved once with fresh muscles; ``status`` their
    stability; ``time_s`` the session grid [s]; ``starts``, ``toe_offs``, ``stops`` each stride's events on it.
    """
    missing = np.flatnonzero(np.asarray(toe_offs) < 0)
    if missing.size:
        raise InputError("--stimulation-policy", [
            f"{missing.size} of {len(toe_offs)} strides have no toe-off (first: stride {missing[0] + 1}): a policy's "
            "stance and swing windows need it; use a trajectory whose vertical force shows the foot leaving"])
    channels = params.muscles.names
    n = len(channels)
    t = np.asarray(time_s, float)
    dt = np.diff(t)
    levels = policy_levels(policy, (*channels, REFLEX), t, starts, toe_offs, stops)
    fitness = policy_fitness(levels[:n], dt, initial_fitness, fatigue)
    strength = reflex_strength(levels[n], dt, policy.habituation)
    delivered = delivered_capacity(levels, fitness, channels, policy, strength)
    fresh = delivered_capacity(levels, np.ones_like(fitness), channels, policy, np.ones_like(strength))
    motion = batch_motion(_with_capacity(problem, delivered, starts), result)
    fresh_motion = batch_motion(_with_capacity(problem, fresh, starts), result)
    outcome = fatigue_outcome(params, motion, status, fresh_motion, status, np.ascontiguousarray(fitness.T), starts,
                              stops, t, 0.0, 1, tolerance_n_m)
    e = endurance(outcome, params, motion, starts, stops, t, speed_m_s, failed_strides, tolerance_n_m)
    walked = int(e["strides"])
    # The plateau of the reflex's strength, as the endurance takes each fitness's: over the last share of walking.
    durations = t[np.minimum(stops, t.size - 1)] - t[np.minimum(starts, t.size - 1)]
    cum = np.cumsum(durations)
    tail = np.flatnonzero(cum >= (1.0 - PLATEAU_SHARE) * cum[-1]) if cum.size else np.array([], int)
    r_stride = stride_minimum(strength[:, None], starts, stops)[:, 0]
    r_plateau = float(r_stride[tail].min()) if tail.size else 1.0
    r_settled = bool(tail.size == 0 or np.ptp(r_stride[tail]) < PLATEAU_TOLERANCE)
    plateau = np.array([e["plateau_fitness"][c] for c in channels])
    at_plateau = delivered_capacity(levels, np.broadcast_to(plateau[:, None], fitness.shape).copy(), channels,
                                    policy, np.full_like(strength, r_plateau))
    margins = muscle_margins(params, motion, stride_fitness(at_plateau, starts, problem.z1.shape[0]),
                             max(walked, 1), tolerance_n_m)
    needed = np.flatnonzero(~np.isnan(margins))
    most = int(needed[np.argmin(margins[needed])]) if needed.size else None
    e.update(
        margin_kind="policy: share delivered at the plateau less share needed, at the tightest sample",
        muscle_margin={c: (None if np.isnan(margins[i]) else float(margins[i])) for i, c in enumerate(channels)},
        most_loaded_muscle=None if most is None else channels[most],
        margin=None if most is None else float(margins[most]),
        reflex_plateau_strength=r_plateau,
        fitness_settled=bool(e["fitness_settled"]) and r_settled,
    )
    e["indefinite_in_this_model"] = (e["ends_at_stride"] is None and e["fitness_settled"]
                                     and (most is None or bool(margins[most] > 0.0)))
    e["fatigue_limited"] = fatigue_limited(params, motion, fresh_motion, outcome, starts, stops, t, speed_m_s,
                                           failed_strides, tolerance_n_m)
    in_strides = np.zeros(t.size, bool)
    for a, b in zip(starts.tolist(), stops.tolist(), strict=True):
        in_strides[a:b] = True
    walk_s = float(np.sum(np.where(in_strides[:-1], dt, 0.0)))
    duty = {name: (float(np.sum(np.where(in_strides[:-1] & (levels[i, :-1] > 0.0), dt, 0.0))) / walk_s
                   if walk_s > 0 else 0.0) for i, name in enumerate((*channels, REFLEX))}
    mean = {name: (float(np.sum(np.where(in_strides[:-1], levels[i, :-1] * dt, 0.0))) / walk_s
                   if walk_s > 0 else 0.0) for i, name in enumerate((*channels, REFLEX))}
    h = policy.habituation
    summary = {
        "source": policy.source,
        "fatigue_driven_by": "policy level",
        "reflex_muscles": list(policy.reflex_muscles) if REFLEX in policy.channels else [],
        "reflex_habituation": None if h is None else {
            "min_strength": h.min_strength, "time_constant_s": h.time_constant_s,
            "recovery_time_constant_s": h.recovery_time_constant_s},
        "reflex_min_strength": float(strength.min()) if strength.size else 1.0,
        "duty_of_walking_time": duty,
        "mean_level_over_walking": mean,
    }
    return PolicySession(outcome, e, summary, levels, fitness, strength, delivered)


def policy_line(s: dict[str, Any], e: dict[str, Any]) -> str:
    """One line on the policy's session: duties and the reflex, for the console."""
    duty = ", ".join(f"{c} {100 * d:.0f} %" for c, d in s["duty_of_walking_time"].items() if d > 0.0)
    reflex = ""
    if s["reflex_muscles"]:
        reflex = (f"; swing flexion from the withdrawal reflex ({', '.join(s['reflex_muscles'])}), strength down to "
                  f"{s['reflex_min_strength']:.2f}")
    most = e["most_loaded_muscle"]
    margin = ("no muscle needed beyond the tolerance" if most is None else
              f"{most} most loaded: margin {e['margin']:+.2f} of its fresh capacity at the plateau")
    f = e["fatigue_limited"]
    far = "" if f["distance_m"] is None else f", {f['distance_m']:.0f} m"
    if f["ends_at_stride"] is None:
        lasts = f"fatigue fails no stride where the fresh policy suffices ({f['strides']} strides{far})"
    else:
        lasts = (f"where the fresh policy suffices, fatigue ends the walk after {f['strides']} strides "
                 f"({f['walking_s'] / 60:.1f} min{far}): {f['muscle']} at fitness {f['fitness']:.2f} short by "
                 f"{f['short_by_nm']:.1f} N m at {f['at_percent_of_stride']:.0f} % of the stride")
    return (f"stimulation policy: stimulated {duty or 'nothing'} of the walking time{reflex}; {margin}; the fresh "
            f"policy misses the walk's need on {100 * f['fresh_short_share']:.1f} % of the samples; {lasts}")
