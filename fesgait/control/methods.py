"""One entry point for every controller, so that the commands do not care which method runs.

``exact`` and ``clip`` are the one-step controllers of :mod:`fesgait.control.loop`.
"""

from __future__ import annotations

from collections.abc import Callable

from fesgait.control.loop import ControllerSettings, TrackingProblem, TrackingResult, track
from fesgait.model.params import LegParams

METHODS = ("exact", "clip")


def run_controller(params: LegParams, problem: TrackingProblem, settings: ControllerSettings,
                   progress: Callable[[int, int], None] | None = None) -> TrackingResult:
    """Run the controller named by ``settings.method`` over a batch (see :class:`TrackingResult` for the axes)."""
    if settings.method not in METHODS:
        raise ValueError(f"unknown method {settings.method!r}; expected one of {', '.join(METHODS)}")
    return track(params, problem, settings, progress)
