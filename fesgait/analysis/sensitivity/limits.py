"""``--find-limit``: how far each selector may be changed, either way, before tracking is lost.

The paper's "range in which the algorithm generates the patterns of activation and ensures tracking" (Results):
a change *passes* when every stride stays stable and the mean knee and hip errors stay within the thresholds
(:class:`LimitCriterion`); an impossible subject (a centre of mass beyond its segment) does not pass.  For each
selector and direction a bisection between 0 (the baseline, which must pass) and the end of the searched range
narrows the boundary down to the tolerance.  Every round evaluates all open searches together, in one batch.
Bisection assumes that a change passes up to one boundary and fails beyond it; the reported limit is the largest
change found to pass, the reason says why the smallest failing change found fails.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

from fesgait.analysis.sensitivity.selectors import Selector, Variation

Direction = Literal["decrease", "increase"]
DIRECTIONS: tuple[Direction, Direction] = ("decrease", "increase")
#: Evaluate variations; for each, None when it passes, else the reason it fails.
Evaluate = Callable[[list[Variation]], list[str | None]]


@dataclass(frozen=True)
class LimitCriterion:
    """When a variation still tracks: no unstable stride and mean errors within these [rad] (None: no limit)."""

    max_knee_error_rad: float | None
    max_hip_error_rad: float | None

    def describe(self) -> str:
        """The criterion in words, for table titles."""
        parts = ["every stride stable"]
        for joint, limit in (("knee", self.max_knee_error_rad), ("hip", self.max_hip_error_rad)):
            if limit is not None:
                parts.append(f"mean {joint} error <= {limit:g} rad")
        return ", ".join(parts)


@dataclass(frozen=True)
class SearchRange:
    """How far the search goes [%]: decreases of parameters, increases, and time shifts either way."""

    max_decrease_pct: float
    max_increase_pct: float
    max_shift_pct: float

    def end(self, selector: Selector, direction: Direction) -> float:
        """Signed end of the search for one selector and direction [%]."""
        if selector.kind == "shift":
            size = self.max_shift_pct
        else:
            size = self.max_decrease_pct if direction == "decrease" else self.max_increase_pct
        return -size if direction == "decrease" else size


@dataclass(frozen=True)
class Limit:
    """The boundary found for one selector and direction.

    Attributes
    ----------
    selector, direction
        What was searched.
    limit_pct
        Largest change (signed) found to pass [%]; NaN when the baseline itself does not pass.
    beyond
        True when the end of the searched range still passes (the limit lies further out).
    failed_pct
        Smallest change (signed) found to fail [%]; NaN when none failed.
    reason
        Why ``failed_pct`` fails (or why the baseline does), empty when nothing failed.
    """

    selector: str
    direction: Direction
    limit_pct: float
    beyond: bool
    failed_pct: float
    reason: str


def judge(unstable: int, knee_mean_rad: float, hip_mean_rad: float, criterion: LimitCriterion) -> str | None:
    """None when a run passes the criterion, else the reason it does not."""
    if unstable:
        return f"{unstable} unstable stride(s)"
    for joint, value, limit in (("knee", knee_mean_rad, criterion.max_knee_error_rad),
                                ("hip", hip_mean_rad, criterion.max_hip_error_rad)):
        if limit is not None and not value <= limit:
            return f"mean {joint} error {value:.4f} rad > {limit:g} rad"
    return None


def bisect_limits(selectors: Sequence[Selector], evaluate: Evaluate, search: SearchRange,
                  tolerance_pct: float) -> list[Limit]:
    """Limits of every selector, decrease then increase, each to within ``tolerance_pct`` [%].

    Round 0 evaluates the baseline and the end of every search; each further round evaluates the midpoints of
    all searches still open, in a single call of ``evaluate``.
    """
    keys = [(sel, d) for sel in selectors for d in DIRECTIONS]
    ends = [search.end(sel, d) for sel, d in keys]
    first = evaluate([Variation(), *(Variation(((sel, e),)) for (sel, _), e in zip(keys, ends, strict=True))])
    if first[0] is not None:
        return [Limit(sel.text, d, math.nan, False, math.nan, f"the baseline itself does not pass: {first[0]}")
                for sel, d in keys]
    passed = [0.0] * len(keys)
    # Smallest change known to fail; NaN while none is known (the end of the range passed).
    failed = [math.nan if r is None else e for r, e in zip(first[1:], ends, strict=True)]
    reasons = [r or "" for r in first[1:]]
    while True:
        open_ = [k for k, f in enumerate(failed) if abs(f - passed[k]) > tolerance_pct]  # NaN compares False
        if not open_:
            break
        mids = {k: 0.5 * (passed[k] + failed[k]) for k in open_}
        verdicts = evaluate([Variation(((keys[k][0], mids[k]),)) for k in open_])
        for k, verdict in zip(open_, verdicts, strict=True):
            if verdict is None:
                passed[k] = mids[k]
            else:
                failed[k], reasons[k] = mids[k], verdict
    return [Limit(sel.text, d, ends[k] if math.isnan(failed[k]) else passed[k], math.isnan(failed[k]),
                  failed[k], reasons[k]) for k, (sel, d) in enumerate(keys)]
