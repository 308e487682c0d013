"""``fesgait simulate``: activations that make a subject's leg track a trajectory."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path

import typer
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

from fesgait.cli.common import console, err_console, handle_errors
from fesgait.cli.tables import feasibility_lines, stride_table, summary_table
from fesgait.config.settings import load_settings
from fesgait.io.atomic import check_can_write
from fesgait.jobs import default_output_path, load_inputs, run_simulation, write_outputs


class MethodChoice(StrEnum):
    exact = "exact"
    clip = "clip"
    dp = "dp"


class GrfPointChoice(StrEnum):
    auto = "auto"
    cop = "cop"
    shank_end = "shank-end"


class UnitChoice(StrEnum):
    deg = "deg"
    rad = "rad"


#: Progress is shown when a run has at least this many stride-steps (shorter runs finish at once).
PROGRESS_MIN_STRIDE_STEPS = 200_000


@handle_errors
def simulate(
    subject: Path = typer.Argument(..., help="Subject YAML file."),
    trajectory: Path = typer.Argument(..., help="Trajectory CSV file."),
    output: Path | None = typer.Option(None, "-o", "--output",
                                       help="HDF5 result (default: <trajectory>.<subject>.h5 here)."),
    method: MethodChoice | None = typer.Option(
        None, help="exact (default): the per-step cost minimised exactly; clip: the paper's rule; dp: the whole "
                   "stride optimised."),
    config: Path | None = typer.Option(None, "--config", help="Settings YAML; flags override it."),
    summary_json: Path | None = typer.Option(None, "--summary-json", help="Also write the summary as JSON."),
    grf_point: GrfPointChoice | None = typer.Option(None, "--grf-point",
                                                    help="Where the ground reaction acts (default auto)."),
    tracking_unit: UnitChoice | None = typer.Option(None, "--tracking-unit",
                                                    help="Unit of the angle errors in the cost (default deg)."),
    lambda_1: float | None = typer.Option(None, "--lambda-1", help="Weight of the knee activations."),
    lambda_2: float | None = typer.Option(None, "--lambda-2", help="Weight of the hip activations."),
    step_s: float | None = typer.Option(None, "--step-s", help="Solver step [s] (default 0.01)."),
    cutoff_freq_hz: float | None = typer.Option(None, "--cutoff-hz", help="Low-pass cut-off [Hz]."),
    stim_period_ms: float | None = typer.Option(
        None, "--stim-period-ms", help="Stimulator frame [ms], e.g. 40: activations held over each frame (dp)."),
    force: bool = typer.Option(False, "--force", help="Overwrite existing output files."),
    no_progress: bool = typer.Option(False, "--no-progress", help="Do not show a progress bar."),
    all_strides: bool = typer.Option(False, "--all-strides", help="List every stride in the table."),
) -> None:
    """Compute the four activations (knee and hip, flexor and extensor) that track TRAJECTORY for SUBJECT."""
    settings = load_settings(config, {
        "solver.method": method.value if method else None,
        "solver.grf_point": grf_point.value if grf_point else None,
        "solver.tracking_unit": tracking_unit.value if tracking_unit else None,
        "solver.lambda_1": lambda_1, "solver.lambda_2": lambda_2, "solver.step_s": step_s,
        "signals.cutoff_freq_hz": cutoff_freq_hz, "solver.stim_period_ms": stim_period_ms,
    })
    out = output or default_output_path(subject, trajectory)
    check_can_write(out, force)
    if summary_json is not None:
        check_can_write(summary_json, force)
    inputs = load_inputs(subject, trajectory, settings)
    for note in inputs.prepared.notes:
        err_console.print(f"note: {note}", soft_wrap=True, markup=False)

    work = sum(s.n_samples for s in inputs.prepared.strides)
    show = not no_progress and console.is_terminal and work >= PROGRESS_MIN_STRIDE_STEPS
    if show:
        with Progress(TextColumn("simulating"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                      TimeRemainingColumn(), console=err_console, transient=True) as bar:
            task = bar.add_task("simulate", total=None)
            result, attrs = run_simulation(inputs, settings,
                                           lambda n, total: bar.update(task, completed=n, total=total))
    else:
        result, attrs = run_simulation(inputs, settings)
    err_console.print(f"note: {result.notes[-1]}", soft_wrap=True, markup=False)

    table, hidden = stride_table(result, max_rows=10**9 if all_strides else 40)
    console.print(table)
    if hidden:
        console.print(f"({hidden} strides not listed; --all-strides lists them, the HDF5 file has them all)")
    for line in feasibility_lines(result):
        console.print(f"feasibility: {line}", soft_wrap=True, markup=False)
    console.print(summary_table(result))
    write_outputs(result, attrs, out, summary_json)
    console.print(f"wrote {out}" + (f" and {summary_json}" if summary_json else ""))
