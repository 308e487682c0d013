"""A walking session with fatigue for the one-step controllers: the fitness carried inside the time loop.

Each stride's fitness follows its activations sample by sample inside the rollout
(:class:`fesgait.control.loop.CarriedFitnessInputs`), so within a stride the fitness a step sees and the fitness the
activations before it produce are the same by construction.  What couples the strides is only each stride's
fitness at its first sample, ``m_k``: the fitness at the end of stride ``k - 1``, ``e_{k-1}``, carried through the
rest between them (activation 0, exact: ``m_k = A_k e_{k-1} + B_k``, F2).  All strides are solved as one batch, each
from its ``m_k``; the strides from the session's start up to the first whose ``m_k`` differs from what the stride
before it produced by more than ``tolerance`` are settled.  The next guess of every later ``m_k`` is one Newton step
on that recurrence, with each stride's end fitness linear in its start fitness,

    e_k(m) = e_j + D_j (m - m_j)                                                                       (C1)

from the solved stride ``j`` of the same inputs whose start ``m_j`` is nearest (the stride's own last solve, or a
repetition's), ``D_j`` its slope (:mod:`fesgait.control.fatigue_guess`: its secant, else the tangent (C2)); a guess
within half the tolerance of a solved start is moved onto it (0.9 of the tolerance after a stride whose end is so
known exactly), whose end is then known without extrapolating.  The first stride not settled has the exact start
(its predecessor is settled), so each solve settles at least one more stride, and the strides whose start moved less
than the tolerance keep their solve.  The first solve starts every stride fresh (``m_k = 1``; the first stride from
the session's initial fitness) and again from halfway down to its floor (:data:`PROBE`), which gives each stride a
secant from the first guess on; it is no fresh reference: what fresh muscles would do is solved afterwards for the
strides that need it (:func:`fesgait.session.session_outcome`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from fesgait.control.dp.problem import subset_params
from fesgait.control.fatigue_guess import SECANT_MIN_STEP, StrideSamples, stride_tangent
from fesgait.control.fatigue_session import (
    Runner,
    SessionNotConverged,
    SessionResult,
    results_with_columns,
    scatter_activation,
)
from fesgait.control.loop import (
    RESULT_ARRAYS,
    CarriedFatigue,
    ControllerSettings,
    TrackingProblem,
    TrackingResult,
    problem_columns,
    settings_columns,
)
from fesgait.model.fatigue import FatigueParams, channel_params, fitness_transition, integrate_channels
from fesgait.model.fatigue_reserve import drive_of, integrate_reserve, reserve_step, reserve_transition
from fesgait.model.params import FloatArray, LegParams


def _rest_maps(starts: np.ndarray, n_steps: np.ndarray, dt_s: FloatArray, p: FatigueParams
               ) -> tuple[FloatArray, FloatArray]:
    """``(A, B)`` ``(4, n)``: stride k's start fitness from stride k-1's end, ``m_k = A_k e_{k-1} + B_k``, over the
    rest between them (grid samples ``starts[k-1] + n_steps[k-1]`` to ``starts[k]``; the first column unused)."""
    n = starts.size
    rows = 8 if p.has_reserve else 4
    a, b = np.ones((rows, n)), np.zeros((rows, n))
    if n < 2:
        return a, b
    cum = np.concatenate([[0.0], np.cumsum(dt_s)])
    ends = np.minimum(starts[:-1] + n_steps[:-1], cum.size - 1)
    rest = np.maximum(cum[starts[1:]] - cum[ends], 0.0)
    alpha, beta = fitness_transition(np.zeros((4, n - 1)), rest[None, :], channel_params(p))
    a[:4, 1:], b[:4, 1:] = alpha, beta
    if p.has_reserve:
        a[4:, 1:], b[4:, 1:] = reserve_transition(np.zeros((4, n - 1)), rest[None, :], channel_params(p))
    return a, b


def _stride_ends(result: TrackingResult, n_steps: np.ndarray) -> FloatArray:
    """``(4, n_batch)`` each stride's carried fitness at its last state sample."""
    assert result.fitness is not None
    cols = np.arange(n_steps.size)
    ends = result.fitness[n_steps, :, cols].T
    if result.depletion is None:
        return ends
    return np.vstack([ends, result.depletion[n_steps, :, cols].T])


def _stride_decay(result: TrackingResult, n_steps: np.ndarray, step_s: float, p: FatigueParams) -> FloatArray:
    """The fixed-activation slope of each stride's end in its start ``(4, n_batch)`` (rows 4-7 too with the reserve
    model): the product over the stride's steps of F2's ``alpha`` with its activations (rest where it failed or
    beyond its steps)."""
    act = np.nan_to_num(result.activation, nan=0.0)  # (n_act, 4, n_batch)
    within = np.arange(act.shape[0])[:, None] < n_steps[None, :]
    act = np.where(within[:, None, :], act, 0.0)
    lam = (p.frequency_factor / p.fatigue_time_constant_s)[None, :, None]
    rec = (1.0 / p.recovery_time_constant_s)[None, :, None]
    drive: float | FloatArray = 1.0
    if result.depletion is not None:
        drive = drive_of(result.depletion[:-1][:act.shape[0]], result.depletion[1:][:act.shape[0]])
    rate = lam * act * drive + rec * (1.0 - act)
    rate = np.where(within[:, None, :], rate, 0.0)
    decay = np.exp(-step_s * rate.sum(axis=0))
    if result.depletion is None:
        return decay
    assert p.reserve_time_constant_s is not None and p.reserve_recovery_time_constant_s is not None
    drain = (p.frequency_factor / p.reserve_time_constant_s)[None, :, None]
    back = (1.0 / p.reserve_recovery_time_constant_s)[None, :, None]
    rate_d = np.where(within[:, None, :], drain * act + back * (1.0 - act), 0.0)
    return np.vstack([decay, np.exp(-step_s * rate_d.sum(axis=0))])


#: A stride whose guessed start lies within this fraction of the tolerance of a solved stride of the same inputs
#: is started where that one was: its end is then known exactly, not extrapolated [-].
SNAP_FRACTION = 0.5
#: The same after a stride whose end is known exactly (the first stride not settled, or one so moved): its start
#: is then exact, and only the move counts against the tolerance [-].
SNAP_EXACT = 0.9
#: The first solve also solves every stride from this fraction of the way from fresh down to its floor, so that
#: each stride has a secant over the fitness a session walks through from the first guess on [-].
PROBE = 0.5


#: A stride whose knee or hip leaves its desired angle by more than this is not tracked: its activations answer
#: the fitness abruptly, and its secant is not used [rad] (the default of ``stability.max_error_rad``).
TRACKED_MAX_ERROR_RAD = 0.5


def _smooth_strides(result: TrackingResult, z1: FloatArray, z3: FloatArray, n_steps: np.ndarray) -> np.ndarray:
    """``(n_batch,)`` True where a stride was tracked (:func:`_tracked`) with no muscle saturated: there its
    activations answer the fitness smoothly."""
    act = result.activation
    within = np.arange(act.shape[0])[:, None] < n_steps[None, :]
    saturated = (((act >= 1.0 - 1e-9) | np.isnan(act)) & within[:, None, :]).any(axis=(0, 1))  # NaN: failed
    return _tracked(result, z1, z3, n_steps) & ~saturated


def _tracked(result: TrackingResult, z1: FloatArray, z3: FloatArray, n_steps: np.ndarray) -> np.ndarray:
    """``(n_batch,)`` True where a stride stayed finite and within :data:`TRACKED_MAX_ERROR_RAD` of its desired
    knee and hip angles over its samples."""
    rows = result.states.shape[0]
    x1, x3 = result.states[:, 0], result.states[:, 2]
    z1, z3 = z1[:rows], z3[:rows]
    with np.errstate(invalid="ignore"):
        err = np.maximum(np.abs((x3 - x1) - (z3 - z1)), np.abs(x3 - z3))
    within = np.arange(rows)[:, None] <= n_steps[None, :]
    err = np.where(within, np.nan_to_num(err, nan=np.inf), 0.0)
    return (np.asarray(result.failed_step) < 0) & (err.max(axis=0) <= TRACKED_MAX_ERROR_RAD)


#: A solve that settles fewer strides than this is crawling: the next solves take a window of strides [-].
CRAWL_STRIDES = 8
#: Strides of the first window when crawling [-].
CRAWL_WINDOW = 64


#: Step of the start depletion in the finite difference of :func:`_cross_slope` [-].
CROSS_STEP = 1e-4


def _cross_slope(result: TrackingResult, n_steps: np.ndarray, step_s: float, p: FatigueParams,
                 used: FloatArray) -> FloatArray:
    """``d e_mu / d d_0`` ``(4, n_batch)``: how a stride's end fitness answers its start depletion (the reserve
    model), with its activations held (rest beyond its steps or after a failure), by a central difference of
    (R1)-(R2) stepped over the stride."""
    act = np.nan_to_num(result.activation, nan=0.0)
    within = np.arange(act.shape[0])[:, None] < n_steps[None, :]
    act = np.where(within[:, None, :], act, 0.0)
    cols = channel_params(p)
    ends = []
    for sign in (-1.0, 1.0):
        mu = used[:4].copy()
        d = np.clip(used[4:] + sign * CROSS_STEP, 0.0, 1.0)
        for k in range(act.shape[0]):
            mu, d = reserve_step(mu, d, act[k], step_s, cols)
        ends.append(mu)
    lo = np.clip(used[4:] - CROSS_STEP, 0.0, 1.0)
    hi = np.clip(used[4:] + CROSS_STEP, 0.0, 1.0)
    return (ends[1] - ends[0]) / np.maximum(hi - lo, 1e-12)


def repeated_strides(problem: TrackingProblem) -> np.ndarray:
    """``(n_batch,)`` a label per stride, equal for strides with the same inputs (a recording walked again and
    again, ``--repeat``): the same desired angles, ground reaction and hip motion over the same number of steps."""
    import hashlib

    labels: dict[bytes, int] = {}
    out = np.empty(problem.n_batch, np.int64)
    inp = problem.inputs
    for b in range(problem.n_batch):
        m = int(problem.n_steps[b]) + 2
        digest = hashlib.blake2b(digest_size=16)
        digest.update(int(problem.n_steps[b]).to_bytes(8, "little"))
        for arr in (problem.z1, problem.z3, inp.grf_x_n, inp.grf_y_n, inp.hip_acc_x_m_s2, inp.hip_acc_y_m_s2,
                    inp.trunk_rad, inp.cop_rel_x_m):
            if arr is not None:
                digest.update(np.ascontiguousarray(arr[:m, b]).tobytes())
        out[b] = labels.setdefault(digest.digest(), len(labels))
    return out


def take_columns(result: TrackingResult, idx: np.ndarray) -> TrackingResult:
    """The batch columns ``idx`` of a result (repeated where ``idx`` repeats)."""
    return TrackingResult(**{name: None if getattr(result, name) is None else getattr(result, name)[..., idx]
                             for name in RESULT_ARRAYS})  # type: ignore[arg-type]


def solve_once(params: LegParams, problem: TrackingProblem, settings: ControllerSettings, run: Runner,
               idx: np.ndarray, start: FloatArray | None, groups: np.ndarray,
               fatigue: FatigueParams | None) -> TrackingResult:
    """The strides ``idx`` solved, each from its start fitness ``start`` ``(4, idx.size)`` carried inside the loop
    (None: fresh muscles, no fitness), strides with the same inputs (``groups``) and the same start solved once:
    their answers are the same (every controller of a session solves each column by itself)."""
    part, inverse = solve_distinct(params, problem, settings, run, idx, start, groups, fatigue)
    return part if inverse is None else take_columns(part, inverse)


def solve_distinct(params: LegParams, problem: TrackingProblem, settings: ControllerSettings, run: Runner,
                   idx: np.ndarray, start: FloatArray | None, groups: np.ndarray, fatigue: FatigueParams | None
                   ) -> tuple[TrackingResult, np.ndarray | None]:
    """:func:`solve_once` before its columns are repeated: the distinct strides' solve and, for each of ``idx``,
    its column there (None: every stride is distinct, the solve is in the order of ``idx``)."""
    key = groups[idx].astype(float)[None, :] if start is None else np.vstack([groups[idx][None, :], start])
    _, first, inverse = np.unique(key, axis=1, return_index=True, return_inverse=True)
    inverse = np.asarray(inverse).ravel()
    if first.size == idx.size:  # nothing repeats: solve them in their own order
        first = np.arange(idx.size)
    one = idx[first]
    cols = problem_columns(problem, one)
    if start is None:
        cols = replace(cols, fatigue=None, inputs=replace(cols.inputs, capacity_factor=None))
    else:
        assert fatigue is not None
        cols = replace(cols, fatigue=CarriedFatigue(fatigue, start[:4, first],
                                                    start[4:, first] if start.shape[0] > 4 else None))
    part = run(subset_params(params, one), cols, settings_columns(settings, one))
    return part, None if one.size == idx.size else inverse


def _learn(part: TrackingResult, inverse: np.ndarray | None, idx: np.ndarray, problem: TrackingProblem,
           fatigue: FatigueParams, used: FloatArray, ends: FloatArray, groups: np.ndarray, samples: StrideSamples,
           slope: FloatArray, smooth: np.ndarray, cross: FloatArray | None, seen_start: FloatArray,
           seen_end: FloatArray, seen_smooth: np.ndarray, has_secant: np.ndarray) -> None:
    """What the solve of strides ``idx`` tells of each stride's end as a function of its start, into the
    per-stride arrays (in place) and the samples: the tangent (C2) (the depletion rows: the fixed-activation slope
    of :func:`_stride_decay`), replaced by the secant of the stride's last two starts where it tracked smoothly in
    both.  ``part``: the solve of the distinct strides and ``inverse`` each of ``idx``'s column there
    (:func:`solve_distinct`; None: ``part`` is in the order of ``idx``), whose columns each give the same slopes to
    every stride solved there."""
    if inverse is None:
        one, col = idx, np.arange(idx.size)
    else:
        columns = np.unique(inverse)
        col = np.searchsorted(columns, inverse)
        if columns.size < part.activation.shape[-1]:
            part = take_columns(part, columns)
        one = np.zeros(columns.size, np.int64)
        one[col] = idx  # a stride of each column (the same inputs and start)
    steps = np.asarray(problem.n_steps)[one]
    decay = stride_tangent(part, steps, problem.step_s, fatigue)
    if cross is not None:
        decay = np.vstack([decay, _stride_decay(part, steps, problem.step_s, fatigue)[4:]])
    decay = decay[:, col]
    smooth[idx] = _smooth_strides(part, problem.z1[:, one], problem.z3[:, one], steps)[col]
    if cross is not None:
        cross[:, idx] = _cross_slope(part, steps, problem.step_s, fatigue, used[:, one])[:, col]
    step = used[:, idx] - seen_start[:, idx]
    ok = (np.abs(step) > SECANT_MIN_STEP) & (smooth[idx] & seen_smooth[idx])[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        secant = np.where(ok, (ends[:, idx] - seen_end[:, idx]) / np.where(ok, step, 1.0), 0.0)
    ok &= (secant > 0.0) & (secant <= 1.0)
    # A stride keeps its secant while its start does not move (solved again from the same start).
    keep = has_secant[:, idx] & (np.abs(step) <= SECANT_MIN_STEP)
    slope[:, idx] = np.where(ok, secant, np.where(keep, slope[:, idx], decay))
    has_secant[:, idx] = ok | keep
    moved = (np.abs(step) > SECANT_MIN_STEP).any(axis=0) | np.isnan(step).any(axis=0)
    at = idx[moved]
    seen_start[:, at], seen_end[:, at], seen_smooth[at] = used[:, at], ends[:, at], smooth[at]
    samples.add(groups[idx], used[:, idx], ends[:, idx], slope[:, idx], None if cross is None else cross[:, idx])


def _guess(first: int, stop: int, used: FloatArray, produced: FloatArray, groups: np.ndarray,
           samples: StrideSamples, rest_a: FloatArray, rest_b: FloatArray, snap: float, snap_exact: float
           ) -> FloatArray:
    """The next start of strides ``first`` to ``stop - 1`` (the others as used): one Newton step on the
    recurrence ``m_{k+1} = A_{k+1} e_k(m_k) + B_{k+1}`` from the first stride not settled (its start exact), each
    stride's end linear in its start from the nearest solve of the same inputs (:class:`StrideSamples`), or that
    solve's end itself where the start lies within ``snap`` of it (the start is then moved there)."""
    guess = used.copy()
    # One stride at a time on floats (the same arithmetic as on the columns, without the cost of small arrays).
    hints = np.ascontiguousarray(used[:, first:stop].T)
    rest = np.ascontiguousarray(np.vstack([rest_a[:, first + 1:stop], rest_b[:, first + 1:stop]]).T)
    rows = used.shape[0]
    labels = groups[first:stop].tolist()
    out = np.empty_like(hints)
    at: list[float] = produced[:, first].tolist()
    exact = True
    for k in range(stop - first - 1):
        at, end, exact = samples.end_of(labels[k], at, snap_exact if exact else snap, hints[k].tolist())
        out[k] = at
        ab = rest[k].tolist()
        at = [x * e + y for x, e, y in zip(ab[:rows], end, ab[rows:], strict=True)]
    out[-1] = at
    guess[:, first:stop] = out.T
    return guess


def solve_carried_session(params: LegParams, problem: TrackingProblem, settings: ControllerSettings, run: Runner,
                          starts: np.ndarray, dt_s: FloatArray, fatigue: FatigueParams,
                          initial_fitness: float | FloatArray, tolerance: float, max_solves: int,
                          progress: Callable[[int, int], None] | None = None) -> SessionResult:
    """Solve every stride of a session with the fitness carried inside the time loop (module docstring).

    Parameters are those of :func:`fesgait.control.fatigue_session.solve_session`; ``max_solves`` is the number of
    batch solves after which a session that has not settled is refused (:class:`SessionNotConverged`).  The
    result's ``fresh`` is None: fresh muscles are solved afterwards where the outcome needs them.  With the reserve
    model (:mod:`fesgait.model.fatigue_reserve`) each stride's start is its fitness and its reserve's depletion
    (rows 4-7 of the start arrays, a full reserve at the session's start), coupled alike.
    """
    n = starts.size
    n_steps = np.asarray(problem.n_steps)
    groups = repeated_strides(problem)
    reserve = fatigue.has_reserve
    rows = 8 if reserve else 4
    initial = np.broadcast_to(np.asarray(initial_fitness, float), (4,)).copy()
    rest_a, rest_b = _rest_maps(starts, n_steps, dt_s, fatigue)
    used = np.ones((rows, n))
    used[:4, 0] = initial
    if reserve:
        used[4:] = 0.0
    low = np.concatenate([fatigue.min_fitness, np.zeros(rows - 4)])[:, None]
    idx = np.arange(n)
    working: TrackingResult | None = None
    residuals: list[float] = []
    settled = 0
    worst = 0.0
    previous, width, growing = 0, n, False
    samples = StrideSamples(rows)
    # Per stride, from its last solve: the slope of its end in its start, whether it tracked smoothly, and the
    # start and end of the solve before it that had another start (for its secant).
    slope, smooth = np.ones((rows, n)), np.zeros(n, bool)
    cross = np.zeros((4, n)) if reserve else None
    seen_start, seen_end = np.full((rows, n), np.nan), np.full((rows, n), np.nan)
    seen_smooth, has_secant = np.zeros(n, bool), np.zeros((rows, n), bool)
    # Every solve settles at least the first stride not settled (its start is exact), so n solves always suffice;
    # max_solves more leave room for nothing but a guard.
    for _ in range(n + max_solves):
        if working is None:
            # The first solve: every stride fresh, and again from a lower start (PROBE of the way down to the
            # floor), which gives each stride its secant over the fitness a session walks through.
            probe = used.copy()
            probe[:4] = 1.0 - PROBE * (1.0 - low[:4])
            both, inverse = solve_distinct(params, problem, settings, run, np.concatenate([idx, idx]),
                                           np.hstack([used, probe]), np.concatenate([groups, groups]), fatigue)
            columns = np.arange(2 * n) if inverse is None else inverse
            # One expanded copy at a time (a long session's result is its largest array); where nothing repeats
            # the slopes are learnt from the expanded copies themselves.
            low_part = take_columns(both, columns[n:])
            _learn(low_part if inverse is None else both, None if inverse is None else columns[n:], idx, problem,
                   fatigue, probe, _stride_ends(low_part, n_steps), groups, samples, slope, smooth, cross,
                   seen_start, seen_end, seen_smooth, has_secant)
            del low_part
            working = take_columns(both, columns[:n])
            distinct, inverse = (working, None) if inverse is None else (both, columns[:n])
            del both
        else:
            distinct, inverse = solve_distinct(params, problem, settings, run, idx, used[:, idx], groups, fatigue)
            part = distinct if inverse is None else take_columns(distinct, inverse)
            results_with_columns(working, [(idx, part)], copy=False)
            del part
        ends = _stride_ends(working, n_steps)
        produced = used.copy()
        produced[:, 1:] = rest_a[:, 1:] * ends[:, :-1] + rest_b[:, 1:]
        gap = np.abs(produced - used).max(axis=0)
        gap[:settled + 1] = 0.0  # settled strides and the first one not settled have their exact start
        off = np.flatnonzero(gap > tolerance)
        first = n if off.size == 0 else int(off[0])
        worst = max(worst, float(gap[:first].max(initial=0.0)))
        residuals.append(float(gap.max(initial=0.0)))
        gained, previous, settled = first - previous, first, first
        if progress is not None:
            progress(settled, n)
        if settled == n:
            break
        _learn(distinct, inverse, idx, problem, fatigue, used, ends, groups, samples, slope, smooth, cross,
               seen_start, seen_end, seen_smooth, has_secant)
        del distinct
        # Crawling (a solve settled only a few strides: their tracking answers the fitness abruptly): solve only a
        # window after the first stride not settled, which costs a fraction of the whole batch; a window whose
        # strides settle at least half is followed by one twice as wide.  Once a whole solve crawled after the
        # first, the windows only grow (the solves of strides far beyond the settled ones were wasted there).
        growing = growing or (width >= n and gained < CRAWL_STRIDES and len(residuals) > 1)
        if width >= n:
            width = n if gained >= CRAWL_STRIDES else CRAWL_WINDOW
        elif growing:
            width = min(2 * width, n) if 2 * gained >= width else width
        else:
            width = n if gained >= CRAWL_STRIDES else min(2 * width, n) if gained >= width else width
        stop = min(first + width, n)
        guess = _guess(first, stop, used, produced, groups, samples, rest_a, rest_b, SNAP_FRACTION * tolerance,
                       SNAP_EXACT * tolerance)
        np.clip(guess, low, 1.0, out=guess)
        moved = np.abs(guess - used).max(axis=0) > tolerance
        moved[first] = True
        moved[stop:] = False
        idx = np.flatnonzero(moved)
        used[:, idx] = guess[:, idx]
    else:
        raise SessionNotConverged(residuals, tolerance, settled, n)
    assert working is not None and working.fitness is not None
    # The session's fitness on its grid: the activations of every stride (rest between and after a failure)
    # integrated from the initial fitness, within the tolerance of what each stride's solve carried.
    n_grid = dt_s.size + 1
    act = np.zeros((4, n_grid - 1))
    scatter_activation(act, working, starts, n_steps)
    if reserve:
        fitness, _ = integrate_reserve(act, dt_s, initial, np.zeros(4), fatigue)
    else:
        fitness = integrate_channels(act, dt_s, initial, fatigue)
    n_rows = problem.z1.shape[0]
    carried = np.concatenate([working.fitness, working.fitness[-1:]], axis=0)[:n_rows]
    sub = replace(problem, inputs=replace(problem.inputs, capacity_factor=carried))
    return SessionResult(result=working, problem=sub, fresh=None, fitness=np.ascontiguousarray(fitness.T),
                         residuals=residuals, solves=len(residuals), residual_max=worst, groups=groups)
