"""The next guess of a session's start fitness per stride (:mod:`fesgait.control.fatigue_carried`): each stride's
end fitness as a function of its start, from what the solves so far found.

A stride's end fitness ``e_k`` answers its start ``m_k`` through the fitness recurrence (F2) over its steps and
through its activations, which answer the fitness the steps see.  Three estimates of the slope ``d e_k / d m_k``
are used, the best available first:

1. the secant of the stride's last two solves from different starts, for a stride that tracked without
   saturating in both (its activations answer the fitness smoothly);
2. else the tangent with each activation strictly between 0 and 1 answering the fitness as a held torque needs
   (``a mu`` held over the step, ``d a / d mu = -a / mu``) and a saturated or resting one held,

       D_k = prod_n (alpha_n + g_n d a_n / d mu_n),
       g_n = h (lambda_f (mu_min - mu_n) / T_fat - (1 - mu_n) / T_rec),                         (C2)

   the derivative of (F2) through its activation over one step of length h (Euler in the activation's effect);
   exact for a stride whose activations are all saturated or at rest, whose fitness path is then known for any
   start without solving it again.

And for strides with the same inputs (a recording walked again, :func:`fesgait.control.fatigue_carried.
repeated_strides`) every solve of any of them is a sample of the same map: a stride's end is predicted from the
sample of its inputs whose start is nearest to its guess (the largest difference over the muscles), linear from
there with that sample's slope, which follows the branch a walk takes where the leg's tracking answers the fitness
abruptly (a stride whose tracking switches between two ways of failing as its start crosses a threshold).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Iterable

import numpy as np

from fesgait.control.loop import TrackingResult
from fesgait.model.fatigue import FatigueParams
from fesgait.model.fatigue_reserve import drive_of
from fesgait.model.params import FloatArray

#: An activation within this of 0 or 1 is saturated (or at rest): held when the fitness changes [-].
SATURATED = 1e-9
#: Smallest change of a stride's start between two solves that gives it a secant [-].
SECANT_MIN_STEP = 1e-5
#: Groups of solved strides with at most this many samples are searched in full; larger ones in a band of the
#: start of the muscle where that band holds the fewest samples [-].
FULL_SEARCH = 64
#: Candidates up to this many are compared one by one rather than as an array (the cost of small arrays) [-].
SMALL_SEARCH = 8


def stride_tangent(result: TrackingResult, n_steps: np.ndarray, step_s: float, p: FatigueParams) -> FloatArray:
    """``D_k`` of (C2) ``(4, n_batch)``: how each stride's end fitness answers its start, with its unsaturated
    activations answering the fitness as a held torque needs and the saturated ones held (rest where it failed or
    beyond its steps)."""
    assert result.fitness is not None
    n_act = result.activation.shape[0]
    outside = np.broadcast_to(~(np.arange(n_act)[:, None] < n_steps[None, :])[:, None, :], result.activation.shape)
    act = np.nan_to_num(result.activation, nan=0.0)  # (n_act, 4, n_batch), a copy
    np.putmask(act, outside, 0.0)
    lam = (p.frequency_factor / p.fatigue_time_constant_s)[None, :, None]
    rec = (1.0 / p.recovery_time_constant_s)[None, :, None]
    fat: FloatArray = lam
    if result.depletion is not None:
        fat = lam * drive_of(result.depletion[:-1][:n_act], result.depletion[1:][:n_act])
    # log alpha_n of (F2): -h (fat a + rec (1 - a)), 0 (alpha 1) beyond the stride's steps.
    log_alpha = (fat - rec) * act
    log_alpha += rec
    log_alpha *= -step_s
    np.putmask(log_alpha, outside, 0.0)
    # g_n d a_n / d mu_n of (C2) for the free activations (0 at rest, and held where saturated):
    # -h (fat (mu_min - mu) - rec (1 - mu)) a / mu.
    mu = result.fitness[:n_act]
    term = (rec - fat) * mu
    term += fat * p.min_fitness[None, :, None] - rec
    term *= act
    term /= np.maximum(mu, 1e-9)
    term *= -step_s
    np.putmask(term, act >= 1.0 - SATURATED, 0.0)
    term += np.exp(log_alpha, out=log_alpha)
    # A muscle near zero fitness drives (C2) beyond the range a stride's slope has: kept within 0-1.
    return np.clip(np.prod(term, axis=0), 0.0, 1.0)


class _Group:
    """The samples of one label, in the order they were added: the starts ``(s, rows)`` and where each sample's
    end, slope and cross are kept (:class:`StrideSamples`), a sample whose start equals one before it left out (of
    samples equally near a guess the first added is taken); for a search in bands, per row the samples sorted by
    that row's start (its values, their positions and their starts), brought up to the samples added when
    searched.  No Python object is kept per sample (a long session's samples would burden the garbage collector)."""

    __slots__ = ("array", "column", "index", "indexed", "last", "part", "pending", "values")

    def __init__(self, rows: int):
        self.part: list[int] = []  # the add that recorded each sample
        self.column: list[int] = []  # its column there
        self.pending: list[FloatArray] = []  # the starts added since the last search
        self.array = np.empty((0, rows))
        self.index: list[tuple[FloatArray, np.ndarray, FloatArray]] = []
        self.values: list[list[float]] = []  # each row's sorted values (bisected)
        self.indexed = 0
        self.last = 0  # the position of the sample last found nearest to a guess

    def arrayed(self) -> FloatArray:
        """The starts ``(s, rows)``."""
        if self.pending:
            self.array = np.concatenate([self.array, *self.pending])
            self.pending = []
        return self.array

    def reindex(self) -> None:
        """Each row's sorted index brought up to every sample."""
        starts = self.arrayed()
        size = starts.shape[0]
        if self.indexed == size:
            return
        new = starts[self.indexed:]
        at_new = np.arange(self.indexed, size)
        if not self.index:
            self.index = [(new[o, r], at_new[o], new[o]) for r in range(new.shape[1])
                          for o in [np.argsort(new[:, r], kind="stable")]]
        else:
            merged = []
            for r, (vals, pos, by_row) in enumerate(self.index):
                o = np.argsort(new[:, r], kind="stable")
                cut = np.searchsorted(vals, new[o, r], side="right")
                merged.append((np.insert(vals, cut, new[o, r]), np.insert(pos, cut, at_new[o]),
                               np.insert(by_row, cut, new[o], axis=0)))
            self.index = merged
        self.values = [vals.tolist() for vals, _, _ in self.index]
        self.indexed = size


def _chebyshev(a: list[float], b: list[float]) -> float:
    """The largest difference of two starts over their rows."""
    return max([abs(x - y) for x, y in zip(a, b, strict=True)])


def _first_nearest(rows: list[list[float]], among: Iterable[int], guess: list[float]) -> int:
    """Of the starts ``rows`` at positions ``among``, the position of the one nearest to ``guess``; of those equally
    near, the one whose first row is lowest, then the lowest position."""
    best, best_at, best_first = math.inf, -1, math.inf
    for i, row in zip(among, rows, strict=True):
        d = _chebyshev(row, guess)
        if d < best or (d == best and (row[0] < best_first or (row[0] == best_first and i < best_at))):
            best, best_at, best_first = d, i, row[0]
    return best_at


class StrideSamples:
    """Every stride solved so far: its inputs' label, start, end, slope and (reserve model) the slope of its end
    fitness in its start depletion, searched for the sample of the same inputs nearest to a guess (the largest
    difference over the rows; of samples equally near, the one whose first row is lowest, then the first added).

    Parameters
    ----------
    rows
        Rows of a start: 4 (fitness) or 8 (fitness and the reserve's depletion).
    """

    def __init__(self, rows: int):
        self.rows = rows
        self._groups: dict[int, _Group] = {}
        self._seen: set[bytes] = set()  # label and start of every sample kept
        self._parts: list[tuple[FloatArray, FloatArray, FloatArray]] = []  # end, slope, cross (m, rows) per add

    def add(self, labels: np.ndarray, start: FloatArray, end: FloatArray, slope: FloatArray,
            cross: FloatArray | None) -> None:
        """Record solved strides: ``labels`` ``(m,)``, ``start``, ``end`` and ``slope`` ``(rows, m)``, ``cross``
        ``(4, m)`` or None."""
        c = np.zeros((4, labels.size)) if cross is None else cross
        part = len(self._parts)
        self._parts.append(tuple(np.ascontiguousarray(a.T) for a in (end, slope, c)))  # type: ignore[arg-type]
        starts = np.ascontiguousarray(start.T)
        keys = np.hstack([labels.astype(np.int64)[:, None].view(np.float64), starts])  # label and start, bit by bit
        seen = self._seen
        kept: dict[int, list[int]] = {}
        for i, (label, key) in enumerate(zip(labels.tolist(), keys, strict=True)):
            b = key.tobytes()
            if b not in seen:
                seen.add(b)
                kept.setdefault(label, []).append(i)
        for label, cols in kept.items():
            group = self._groups.get(label)
            if group is None:
                group = self._groups[label] = _Group(self.rows)
            group.pending.append(starts[cols])
            group.part.extend([part] * len(cols))
            group.column.extend(cols)

    def end(self, label: int, guess: FloatArray, snap: float, hint: FloatArray | None = None
            ) -> tuple[FloatArray, FloatArray, bool]:
        """The start and end ``(rows,)`` of a stride of inputs ``label`` guessed to start at ``guess``: the end
        linear from the sample of those inputs whose start is nearest, or, where that start is within ``snap`` of
        the guess, that sample's start and end themselves (then True).  ``hint``: the start of a sample of those
        inputs likely near the guess (the stride's own last solve), which bounds the search."""
        at, out, snapped = self.end_of(label, guess.tolist(), snap, None if hint is None else hint.tolist())
        return (np.array(at) if snapped else guess), np.array(out), snapped

    def end_of(self, label: int, guess: list[float], snap: float, hint: list[float] | None = None
               ) -> tuple[list[float], list[float], bool]:
        """:meth:`end` on lists of floats (``rows`` each), as a loop over strides calls it: the same arithmetic
        element by element, without the cost of small arrays."""
        group = self._groups[label]
        j = self._nearest(group, guess, hint)
        start = group.array[j].tolist()
        ends, slopes, crosses = self._parts[group.part[j]]
        at = group.column[j]
        if _chebyshev(start, guess) <= snap:
            return start, ends[at].tolist(), True
        out = [e + d * (g - m) for e, d, g, m in zip(ends[at].tolist(), slopes[at].tolist(), guess, start,
                                                      strict=True)]
        if self.rows > 4:
            out[:4] = [o + x * (g - m) for o, x, g, m in zip(out[:4], crosses[at].tolist(), guess[4:], start[4:],
                                                             strict=True)]
        return guess, out, False

    @staticmethod
    def _nearest(group: _Group, guess: list[float], hint: list[float] | None) -> int:
        """The position in ``group`` of the sample nearest to ``guess``."""
        size = len(group.part)
        if size <= SMALL_SEARCH:
            return _first_nearest(group.arrayed().tolist(), range(size), guess)
        if size <= FULL_SEARCH:
            starts, pos = group.arrayed(), None
        else:
            # Any sample nearer than one at distance r lies within r of the guess on every row: the distance to
            # the hint or to the sample nearest to the group's last guess (the stride before, on a walk's chain of
            # guesses) bounds the search to a band of the row where that band holds the fewest samples.
            group.reindex()
            reach = _chebyshev(group.array[group.last].tolist(), guess)
            if hint is not None:
                reach = min(reach, _chebyshev(hint, guess))
            reach = reach * (1.0 + 1e-12) + 1e-15  # a sample at that distance stays within the band
            r, lo, hi = 0, 0, size
            for row, vals in enumerate(group.values):
                a = bisect.bisect_left(vals, guess[row] - reach)
                b = bisect.bisect_right(vals, guess[row] + reach)
                if b - a < hi - lo:
                    r, lo, hi = row, a, b
            _, pos, by_row = group.index[r]
            if hi - lo <= SMALL_SEARCH:
                group.last = _first_nearest(by_row[lo:hi].tolist(), pos[lo:hi].tolist(), guess)
                return group.last
            starts, pos = by_row[lo:hi], pos[lo:hi]
        dist = np.abs(starts - np.array(guess)).max(axis=1)
        k = int(dist.argmin())
        at_k = k if pos is None else int(pos[k])
        if np.count_nonzero(dist == dist[k]) > 1:  # the one whose first row is lowest, then the first added
            ties = np.flatnonzero(dist == dist[k])
            cand = ties if pos is None else pos[ties]
            at_k = int(cand[np.lexsort((cand, group.array[cand, 0]))[0]])
        group.last = at_k
        return at_k
