"""Stability bookkeeping: the longest run of flagged samples per stride."""

from __future__ import annotations

import numpy as np

from fesgait.analysis.stability import longest_runs


def _reference(column: np.ndarray) -> tuple[int, int]:
    best, best_start, run, start = 0, -1, 0, 0
    for i, v in enumerate(column):
        if v:
            start = i if run == 0 else start
            run += 1
            if run > best:
                best, best_start = run, start
        else:
            run = 0
    return best, best_start


def test_longest_runs_match_a_plain_loop() -> None:
    flags = np.random.default_rng(1).random((60, 300)) < 0.6
    lengths, starts = longest_runs(flags)
    for b in range(flags.shape[1]):
        assert (lengths[b], starts[b]) == _reference(flags[:, b])


def test_longest_runs_edge_cases() -> None:
    flags = np.zeros((5, 3), bool)
    flags[:, 1] = True
    flags[4, 2] = True
    lengths, starts = longest_runs(flags)
    assert list(lengths) == [0, 5, 1] and list(starts) == [-1, 0, 4]
