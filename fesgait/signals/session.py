"""A walking session on one time line: the recording walked ``repeat`` times in a row, with rest in between.

A session with fatigue carries each muscle's fitness from stride to stride in their recorded order; to model a
session longer than the recording, the recording is walked again (its strides repeated, times shifted), after a
rest of ``rest_s`` without stimulation. A walk of the recording is its strides, from the first stride's heel strike
to the last stride's closing heel strike and the sample after it (which a stride's solve reads; a recording that
ends at that heel strike, as an FES walk made by ``scale --fes-walk`` does, has it held from its last sample, one
step later, and not taken from the next walk's first sample): the partial strides at the recording's ends are not
part of the walk (the walker does not stop there), so they are neither walked again nor counted as rest between
walks; only the first walk keeps the samples before its first stride, and only the last those after its last
stride. The next walk starts ``rest_s`` after the step that follows those two samples, so a seam between walks
rests the muscles for ``rest_s`` plus two solver steps (the closing heel strike's sample and the one after it
belong to no stride).

A seam joins a walk's closing heel strike to the next walk's first, so every walk's strides last what the
recording's do only when those two were found by one method (or on one time line): a stride cut from a force
plate's contact to a marker-detected heel strike carries the two methods' offset into every walk. The C3D import
puts all of a trial's events on the plate's time line (``docs/import.md``); the other formats take every heel
strike from one force signal.

The session's grid is the recording's grid walked again; the time from one sample to the next
(:func:`sample_intervals`) is the solver step, plus the rest where one walk ends and the next begins.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from fesgait.model.params import FloatArray
from fesgait.signals.prepare import PreparedTrajectory, Stride


def _walk_indices(n: int, first: int, stop: int, repeat: int) -> tuple[np.ndarray, list[int]]:
    """Original sample index of every session sample, and where each walk starts on the session.

    ``first``: the first stride's start; ``stop``: one past the last sample of a walk in the recording.
    """
    parts = [np.arange(0, first)]
    starts = []
    for _ in range(repeat):
        starts.append(sum(p.size for p in parts))
        parts.append(np.arange(first, stop))
    parts.append(np.arange(stop, n))
    return np.concatenate(parts).astype(np.int64), starts


def _walk_bounds(prep: PreparedTrajectory) -> tuple[int, int, int]:
    """The first stride's start, the last stride's stop, and one past the last sample of a walk (the sample after
    the last stride's stop included: it may be one past the recording's end, see :func:`_held_times`)."""
    first = min(s.start for s in prep.strides)
    last = max(s.stop for s in prep.strides)
    return first, last, last + 2


def _held_times(prep: PreparedTrajectory, idx: np.ndarray) -> FloatArray:
    """The times of recording samples ``idx``, where an index past the recording's end is its last sample held
    one solver step later per index beyond it [s]."""
    end = prep.time_s.size - 1
    return prep.time_s[np.minimum(idx, end)] + np.maximum(idx - end, 0) * prep.step_s


def session_samples(prep: PreparedTrajectory, repeat: int) -> int:
    """Grid samples of ``prep`` walked ``repeat`` times (:func:`repeat_session`), known before building it."""
    if repeat == 1 or not prep.strides:
        return prep.time_s.size
    first, _, stop = _walk_bounds(prep)
    return first + repeat * (stop - first) + max(prep.time_s.size - stop, 0)


def repeat_session(prep: PreparedTrajectory, repeat: int, rest_s: float) -> PreparedTrajectory:
    """``prep`` walked ``repeat`` times in a row, ``rest_s`` [s] apart (``prep`` itself when ``repeat`` is 1).

    See the module docstring for what a walk is; the result's strides are the recording's, walk after walk.
    """
    if repeat == 1 or not prep.strides:
        return prep
    n = prep.time_s.size
    first, last, stop = _walk_bounds(prep)
    idx, walk_start = _walk_indices(n, first, stop, repeat)
    period = float(_held_times(prep, np.array([stop - 1]))[0] - prep.time_s[first]) + prep.step_s + rest_s
    offset = np.zeros(idx.size)
    for r, start in enumerate(walk_start):
        offset[start:] = r * period
    time_s = _held_times(prep, idx) + offset
    idx = np.minimum(idx, n - 1)  # the sample after a recording that ends at its last heel strike: held

    def where(e: int, r: int) -> int | None:
        """Session index of recording sample ``e`` in walk ``r`` (None: not part of that walk)."""
        if first <= e < stop or (e >= stop and r == repeat - 1):
            return walk_start[r] + e - first
        return e if e < first and r == 0 else None

    def events(x: np.ndarray) -> np.ndarray:
        out = {k for r in range(repeat) for e in x.tolist() if (k := where(int(e), r)) is not None}
        return np.array(sorted(out), dtype=x.dtype)

    def stride(s: Stride, r: int) -> Stride | None:
        start = where(s.start, r)
        if start is None or (s.stop > last and r < repeat - 1):
            return None
        return Stride(start, start + s.n_samples, start + s.toe_off - s.start if s.toe_off >= 0 else -1)

    strides = [st for r in range(repeat) for s in prep.strides if (st := stride(s, r)) is not None]
    dropped = [(st, why) for r in range(repeat) for s, why in prep.dropped if (st := stride(s, r)) is not None]
    note = (f"session: the recording walked {repeat} times in a row ({len(strides)} strides), each walk from its "
            "first stride's heel strike to its last stride's (the partial strides at the recording's ends are not "
            f"walked again, nor counted as rest), {rest_s:g} s of rest between walks (plus {2 * prep.step_s:g} s: "
            "the two samples after a walk's last stride)")
    return replace(prep, time_s=time_s, signals={k: v[idx] for k, v in prep.signals.items()},
                   valid=prep.valid[idx], heel_strikes=events(prep.heel_strikes), toe_offs=events(prep.toe_offs),
                   strides=strides, dropped=dropped, notes=[*prep.notes, note],
                   emg={k: v[idx] for k, v in prep.emg.items()},
                   trial=None if prep.trial is None else prep.trial[idx])


def sample_intervals(prep: PreparedTrajectory) -> FloatArray:
    """Time from each sample of the session grid to the next [s], ``(n_samples - 1,)``."""
    return np.diff(prep.time_s)


def repeat_strides(prep: PreparedTrajectory, repeat: int, rest_s: float = 0.0) -> PreparedTrajectory:
    """The recording's strides walked ``repeat`` times in a row (``replay --repeat``): a longer walk of them.

    The samples from the first stride's heel strike to the last stride's end are laid down ``repeat`` times.
    With ``rest_s`` 0 each copy begins at the sample where the one before ends, so the last stride's end is the
    first stride's next heel strike and a continuous replay walks on through the seam (the recorded signals jump
    there by as much as one stride differs from another).  With a rest, one held sample separates the copies and
    the times jump by ``rest_s`` [s]: the walk stops, and the next copy is a new walk after the rest.  Partial
    strides before the first and after the last stride are not walked, and not counted as rest.
    """
    if repeat == 1 and rest_s == 0.0:
        return prep
    if not prep.strides:
        return prep
    a, b = prep.strides[0].start, prep.strides[-1].stop
    span = b - a
    gap = 1 if rest_s > 0 else 0
    period = span + gap
    one = np.arange(a, b + gap)
    if gap:  # the held sample that separates two walks repeats the last sample of the walk before it
        one[-1] = b - 1
    idx = np.tile(one, repeat)
    n = idx.size
    # Copy r starts r * (period samples + rest) after the first heel strike.
    time_s = float(prep.time_s[a]) + prep.step_s * np.arange(n) + np.repeat(np.arange(repeat), period) * rest_s

    def shift(s: Stride, r: int) -> Stride:
        off = r * period - a
        return Stride(s.start + off, s.stop + off, s.toe_off + off if s.toe_off >= 0 else -1)

    strides = [shift(s, r) for r in range(repeat) for s in prep.strides]
    dropped = [(shift(s, r), why) for r in range(repeat) for s, why in prep.dropped if a <= s.start and s.stop <= b]

    def events(ev: np.ndarray) -> np.ndarray:
        inside = ev[(ev >= a) & (ev < b)]
        return np.concatenate([inside - a + r * period for r in range(repeat)]).astype(ev.dtype)

    walked = "walked on without a break" if rest_s == 0 else f"with {rest_s:g} s of rest between walks"
    note = (f"the recording's {len(prep.strides)} strides walked {repeat} times in a row ({len(strides)} strides), "
            f"{walked}")
    return replace(prep, time_s=time_s, signals={k: v[idx] for k, v in prep.signals.items()}, valid=prep.valid[idx],
                   heel_strikes=events(prep.heel_strikes), toe_offs=events(prep.toe_offs), strides=strides,
                   dropped=dropped, notes=[*prep.notes, note], emg={k: v[idx] for k, v in prep.emg.items()},
                   trial=None if prep.trial is None else prep.trial[idx])
