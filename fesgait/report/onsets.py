"""Onset and offset of activity within one gait cycle, treating the cycle as circular.

A channel is *active* where its level is above the threshold.  With the zero-order hold of
:mod:`fesgait.report.cycle`, activity switches on at the first active sample (onset = that sample's place in the
cycle) and off at the first inactive sample after it, so the times are exact on the sample grid.  The cycle is
circular: activity that runs through heel strike (active at the end of the stride and at its start) is one burst
whose onset lies late in the cycle and whose offset lies past 100 %.  Bursts are returned with the onset in
``[0, 100)`` % and ``offset = onset + duration``, so an offset above 100 % is that many per cent into the next
cycle.
"""

from __future__ import annotations

import numpy as np

from fesgait.model.params import FloatArray

#: Bursts shorter than this are dropped [% of the gait cycle] (about one frame of a 25 Hz stimulator is 3 %).
MIN_BURST_PCT = 2.0
#: Pauses shorter than this join the bursts around them [% of the gait cycle].
MIN_GAP_PCT = 2.0


def switching_indices(active: np.ndarray) -> np.ndarray:
    """Onset and offset sample indices of each run of ``True`` in a circular boolean sequence.

    Parameters
    ----------
    active
        ``(L,)`` True where the channel is active.

    Returns
    -------
    ``(k, 2)`` integer array ``[onset, offset)`` with ``0 <= onset < L`` and ``onset < offset <= onset + L``;
    a run through the end of the sequence continues past ``L``.  All active gives ``[[0, L]]``.
    """
    on = np.asarray(active, bool)
    n = on.size
    if on.all():
        return np.array([[0, n]], np.int64)
    prev = np.roll(on, 1)
    onsets = np.flatnonzero(on & ~prev)
    offsets = np.flatnonzero(~on & prev)
    if onsets.size == 0:
        return np.zeros((0, 2), np.int64)
    j = np.searchsorted(offsets, onsets)
    ends = np.where(j < offsets.size, offsets[np.minimum(j, offsets.size - 1)], offsets[0] + n)
    return np.column_stack([onsets, ends]).astype(np.int64)


def merge_and_drop(intervals_pct: FloatArray, min_gap_pct: float, min_burst_pct: float) -> FloatArray:
    """Join bursts separated by pauses shorter than ``min_gap_pct``, then drop bursts shorter than ``min_burst_pct``.

    Parameters
    ----------
    intervals_pct
        ``(k, 2)`` bursts ``[onset, offset)`` [% of the cycle] as from :func:`switching_indices`, not overlapping.
    min_gap_pct, min_burst_pct
        Shortest pause and shortest burst kept [% of the cycle].

    Returns
    -------
    ``(m, 2)`` bursts [%], onset in ``[0, 100)``, sorted by onset; a cycle whose every pause is shorter than
    ``min_gap_pct`` is one burst lasting 100 %.
    """
    iv = np.asarray(intervals_pct, float).reshape(-1, 2)
    if iv.shape[0] == 0:
        return iv
    iv = iv[np.argsort(iv[:, 0])]
    gaps = np.append(iv[1:, 0] - iv[:-1, 1], iv[0, 0] + 100.0 - iv[-1, 1])  # gap after each burst, circular
    if gaps.max() < min_gap_pct:
        merged = np.array([[iv[0, 0], iv[0, 0] + 100.0]])
    else:
        # Cut the circle at the widest pause, then merge along the line that remains.
        first = (int(np.argmax(gaps)) + 1) % iv.shape[0]
        order = np.roll(np.arange(iv.shape[0]), -first)
        line = iv[order].copy()
        line[line[:, 0] < line[0, 0]] += 100.0
        out = [line[0].copy()]
        for onset, offset in line[1:]:
            if onset - out[-1][1] < min_gap_pct:
                out[-1][1] = max(out[-1][1], offset)
            else:
                out.append(np.array([onset, offset]))
        merged = np.array(out)
    merged = merged[merged[:, 1] - merged[:, 0] >= min_burst_pct]
    shift = np.floor(merged[:, 0] / 100.0) * 100.0
    merged = merged - shift[:, None]
    return merged[np.argsort(merged[:, 0])]


def bursts_pct(level: FloatArray, threshold: float, min_gap_pct: float = MIN_GAP_PCT,
               min_burst_pct: float = MIN_BURST_PCT) -> FloatArray:
    """Bursts of activity of one cycle of samples.

    Parameters
    ----------
    level
        ``(L,)`` samples of one stride (or of a normalised cycle), heel strike first [0-1 or any unit].
    threshold
        Active where ``level > threshold`` (NaN counts as inactive).
    min_gap_pct, min_burst_pct
        See :func:`merge_and_drop`.

    Returns
    -------
    ``(m, 2)`` bursts ``[onset, offset)`` [% of the gait cycle], onset in ``[0, 100)``.
    """
    x = np.asarray(level, float)
    idx = switching_indices(np.nan_to_num(x, nan=-np.inf) > threshold)
    return merge_and_drop(100.0 * idx / x.size, min_gap_pct, min_burst_pct)


def burst_peaks(level: FloatArray, bursts: FloatArray) -> FloatArray:
    """Peak level within each burst and where it is.

    Parameters
    ----------
    level
        ``(L,)`` samples of one stride.
    bursts
        ``(m, 2)`` bursts [%] from :func:`bursts_pct` on the same samples.

    Returns
    -------
    ``(m, 2)``: peak level [unit of ``level``] and its place [% of the cycle, within ``[onset, offset)``, so it may
    exceed 100 for a burst through heel strike].
    """
    x = np.asarray(level, float)
    n = x.size
    out = np.full((bursts.shape[0], 2), np.nan)
    for k, (onset, offset) in enumerate(bursts):
        first = round(onset * n / 100.0)
        i = np.arange(first, max(round(offset * n / 100.0), first + 1))
        values = x[i % n]
        if np.all(np.isnan(values)):
            continue
        best = int(np.nanargmax(values))
        out[k] = values[best], 100.0 * i[best] / n
    return out
