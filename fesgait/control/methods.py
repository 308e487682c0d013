"""One entry point for every controller, so that the commands do not care which method runs.

``exact`` and ``clip`` are the one-step controllers of :mod:`fesgait.control.loop`; ``dp`` is the whole-stride
controller of :mod:`fesgait.control.dp`.
"""

from __future__ import annotations

from collections.abc import Callable

from fesgait.control.dp import DPOptions, track_dp
from fesgait.control.loop import ControllerSettings, TrackingProblem, TrackingResult, track
from fesgait.model.params import LegParams

METHODS = ("exact", "clip", "dp")


def run_controller(params: LegParams, problem: TrackingProblem, settings: ControllerSettings,
                   progress: Callable[[int, int], None] | None = None) -> TrackingResult:
    """Run the controller named by ``settings.method`` over a batch (see :class:`TrackingResult` for the axes)."""
    if settings.method not in METHODS:
        raise ValueError(f"unknown method {settings.method!r}; expected one of {', '.join(METHODS)}")
    if settings.method == "dp":
        options = DPOptions(max_iterations=settings.dp_max_iterations, tolerance=settings.dp_tolerance,
                            stim_period_steps=settings.stim_period_steps,
                            activation_dynamics=settings.activation_dynamics)
        return track_dp(params, problem, settings, options, progress)
    if settings.stim_period_steps != 1 or settings.activation_dynamics is not None:
        raise ValueError("stimulator frames and activation dynamics need method dp")
    return track(params, problem, settings, progress)
