"""``fesgait simulate``: activations that make a subject's leg track a trajectory."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import typer

from fesgait.cli.common import console, err_console, handle_errors
from fesgait.cli.fatigue_options import (
    CostOption,
    InitialFitnessOption,
    NoFatigueOption,
    RepeatOption,
    RestOption,
    fatigue_overrides,
)
from fesgait.cli.options import (
    ArmSupportOption,
    CutoffOption,
    GrfPointOption,
    Lambda1Option,
    Lambda2Option,
    MethodOption,
    NoProgressOption,
    StepOption,
    StimPeriodOption,
    TrackingUnitOption,
    solver_overrides,
    support_overrides,
)

if TYPE_CHECKING:  # imported where used: slow to import, not needed at start-up
    from fesgait.analysis.uncertainty.draws import Draws
    from fesgait.analysis.uncertainty.run import UncertaintyResult
    from fesgait.config.settings import Settings
    from fesgait.config.subject import Subject
    from fesgait.signals.prepare import PreparedTrajectory
    from fesgait.simulation import SimulationResult


@handle_errors
def simulate(
    subject: Path = typer.Argument(..., help="Subject YAML file."),
    trajectory: Path = typer.Argument(..., help="Trajectory CSV file."),
    output: Path | None = typer.Option(None, "-o", "--output",
                                       help="HDF5 result (default: <trajectory>.<subject>.h5 here)."),
    method: MethodOption = None,
    config: Path | None = typer.Option(None, "--config", help="Settings YAML; flags override it."),
    summary_json: Path | None = typer.Option(None, "--summary-json", help="Also write the summary as JSON."),
    grf_point: GrfPointOption = None,
    tracking_unit: TrackingUnitOption = None,
    lambda_1: Lambda1Option = None,
    lambda_2: Lambda2Option = None,
    step_s: StepOption = None,
    cutoff_freq_hz: CutoffOption = None,
    stim_period_ms: StimPeriodOption = None,
    arm_support: ArmSupportOption = None,
    repeat: RepeatOption = None,
    initial_fitness: InitialFitnessOption = None,
    rest_s: RestOption = None,
    cost: CostOption = None,
    no_fatigue: NoFatigueOption = False,
    stimulation_policy: Path | None = typer.Option(
        None, "--stimulation-policy",
        help="Stimulation policy YAML/JSON (docs/stimulation-policy.md): its levels per gait phase, not the "
             "optimum's activations, drive the fatigue session's fitness (needs a subject with fatigue)."),
    force: bool = typer.Option(False, "--force", help="Overwrite existing output files."),
    no_progress: NoProgressOption = False,
    all_strides: bool = typer.Option(False, "--all-strides", help="List every stride in the table."),
    uncertainty: int | None = typer.Option(
        None, "--uncertainty", help="Also run N parameter sets drawn from the subject's identification section "
                                    "(or --spread) and store their bands in /uncertainty."),
    seed: int | None = typer.Option(None, "--seed", help="Seed of the draws (default: a fresh one, recorded)."),
    spread: Path | None = typer.Option(
        None, "--spread", help="YAML 'selector: sd' lines (e.g. 'c_2j: 15%', 'd_12: 0.1') overriding the "
                               "identification section for those parameters."),
) -> None:
    """Compute the activation of each muscle of SUBJECT's set (the paper's four: knee and hip, flexor and extensor)
    that tracks TRAJECTORY."""
    from fesgait.cli.tables import feasibility_lines, stride_table, summary_table, trial_table, uncertainty_lines
    from fesgait.config.settings import load_settings
    from fesgait.errors import InputError
    from fesgait.io.atomic import check_outputs, staged_outputs
    from fesgait.io.results_h5 import uncertainty_provenance
    from fesgait.jobs import default_output_path, load_inputs, run_simulation, write_outputs

    settings = load_settings(config, solver_overrides(method, grf_point, tracking_unit, lambda_1, lambda_2, step_s,
                                                      cutoff_freq_hz, stim_period_ms)
                             | fatigue_overrides(repeat, initial_fitness, rest_s, cost, no_fatigue)
                             | support_overrides(arm_support))
    if uncertainty is None and (seed is not None or spread is not None):
        raise InputError("--seed/--spread", ["only mean something with --uncertainty N"])
    out = output or default_output_path(subject, trajectory)
    check_outputs({"-o": out, "--summary-json": summary_json},
                  {"SUBJECT": subject, "TRAJECTORY": trajectory, "--config": config, "--spread": spread,
                   "--stimulation-policy": stimulation_policy}, force)
    inputs = load_inputs(subject, trajectory, settings, stimulation_policy)
    if stimulation_policy is not None:
        from fesgait.simulation import check_policy_run

        check_policy_run(inputs.subject, settings)
        if uncertainty is not None:
            raise InputError("--stimulation-policy", ["the uncertainty bands are not computed under a policy"])
    check_result_room(out, inputs.subject, inputs.prepared, settings)
    draws = None
    if uncertainty is not None:
        from fesgait.analysis.uncertainty.run import check_uncertainty_cost

        check_uncertainty_cost(uncertainty, inputs.prepared, settings, inputs.subject.muscle_set())
        check_uncertainty_session(inputs.subject, settings)
        draws = prepare_draws(inputs.subject, subject, uncertainty, seed, spread)
    for note in inputs.prepared.notes:
        err_console.print(f"note: {note}", soft_wrap=True, markup=False)
    for line in inputs.warnings:
        err_console.print(f"warning: {line}", soft_wrap=True, markup=False)

    from fesgait.cli.progress import progress

    unit = "time steps" if stimulation_policy is not None else progress_unit(inputs.subject, settings)
    with progress("simulate", unit, quiet=no_progress) as report:
        result, attrs = run_simulation(inputs, settings, report)
    for note in result.notes[len(inputs.prepared.notes):]:
        err_console.print(f"note: {note}", soft_wrap=True, markup=False)

    table, hidden = stride_table(result, max_rows=10**9 if all_strides else 40)
    console.print(table)
    if hidden:
        console.print(f"({hidden} strides not listed; --all-strides lists them, the HDF5 file has them all)")
    for line in feasibility_lines(result):
        console.print(f"feasibility: {line}", soft_wrap=True, markup=False)
    console.print(summary_table(result))
    per_trial = trial_table(result)
    if per_trial is not None:
        console.print(per_trial)
    if result.fatigue is not None:
        from fesgait.analysis.endurance import endurance_line

        if "stimulation_policy" in result.summary:
            from fesgait.analysis.policy_fatigue import policy_line

            console.print(f"fatigue (driven by the stimulation policy): {result.fatigue.line()}", soft_wrap=True,
                          markup=False)
            console.print(policy_line(result.summary["stimulation_policy"], result.summary["endurance"]),
                          soft_wrap=True, markup=False)
        else:
            console.print(f"fatigue: {result.fatigue.line()} (fixed point: {result.fatigue.fixed_point_passes} "
                          f"solves, residual {result.fatigue.fixed_point_residual:.1e})", soft_wrap=True,
                          markup=False)
        console.print(endurance_line(result.summary["endurance"]), soft_wrap=True, markup=False)
    unc = None
    if draws is not None:
        unc = run_draws(result, inputs.prepared, settings, draws[0], no_progress)
        attrs |= uncertainty_provenance(unc, None if spread is None else str(spread), draws[1])
        for line in unc.notes:
            err_console.print(f"note: {line}", soft_wrap=True, markup=False)
        for line in uncertainty_lines(unc):
            console.print(line, soft_wrap=True, markup=False)
    with staged_outputs():  # the result and its summary, both or neither
        write_outputs(result, attrs, out, summary_json, unc)
    console.print(f"wrote {out}" + (f" and {summary_json}" if summary_json else ""))


def check_result_room(out: Path, subject: Subject, prep: PreparedTrajectory, settings: Settings) -> None:
    """Refuse, before any work, a run whose result the file system of ``out`` has no room for (a long fatigue
    session's result grows with ``--repeat``): the estimate of :func:`fesgait.io.results_h5.expected_result_bytes`."""
    from fesgait.errors import InputError
    from fesgait.io.atomic import check_free_space
    from fesgait.io.results_h5 import expected_result_bytes
    from fesgait.session import session_size

    n_samples, n_strides = session_size(subject, prep, settings)
    try:
        check_free_space(out, expected_result_bytes(n_samples, n_strides, len(prep.emg),
                                                    n_muscles=subject.muscle_set().n))
    except InputError as exc:
        raise InputError(exc.source, [f"{p} (the result of {n_strides:,} strides, {n_samples:,} samples, estimated "
                                      "before any work; nothing was solved)" for p in exc.problems]) from None


def check_uncertainty_session(subject: Subject, settings: Settings) -> None:
    """Refuse ``--uncertainty`` for a fatigue session before anything is solved: the draws are solved as one batch
    of independent strides, which does not carry fitness across a session."""
    from fesgait.errors import InputError

    if subject.fatigue is not None and settings.fatigue.enabled:
        raise InputError("--uncertainty", [
            f"subject {subject.name!r} has a fatigue section: the uncertainty bands are not computed for a fatigue "
            "session (each drawn parameter set would need its own session). Run the session without "
            "--uncertainty, or the bands without fatigue with --no-fatigue"])


def prepare_draws(subject: Subject, subject_path: Path, n_draws: int, seed: int | None, spread: Path | None
                  ) -> tuple[Draws, str | None]:
    """The draws of ``--uncertainty`` (checked before anything runs) and the spread file's SHA-256."""
    from fesgait.analysis.uncertainty.draws import MIN_DRAWS, draw_parameters, random_seed
    from fesgait.analysis.uncertainty.spread import build_spread
    from fesgait.config.spread import load_spread
    from fesgait.errors import InputError
    from fesgait.io.hashing import file_sha256

    if n_draws < MIN_DRAWS:
        raise InputError("--uncertainty", [f"{n_draws}: a band needs at least {MIN_DRAWS} draws"])
    lines = load_spread(spread) if spread is not None else None
    parameter_spread = build_spread(subject, lines, str(subject_path),
                                    spread_source=None if spread is None else str(spread))
    for note in parameter_spread.notes:
        err_console.print(f"note: {note}", soft_wrap=True, markup=False)
    draws = draw_parameters(subject, parameter_spread, n_draws, random_seed() if seed is None else seed)
    return draws, None if spread is None else file_sha256(spread)


def progress_unit(subject: Subject, settings: Settings) -> str:
    """What the simulation's progress counts: a session's settled strides, dp's iterations, else time steps."""
    if subject.fatigue is not None and settings.fatigue.enabled:
        return "strides settled"
    return "iterations" if settings.solver.method == "dp" else "time steps"


def run_draws(result: SimulationResult, prep: PreparedTrajectory, settings: Settings, draws: Draws,
              quiet: bool) -> UncertaintyResult:
    """Every draw on every stride, with its progress (:mod:`fesgait.cli.progress`)."""
    from fesgait.analysis.uncertainty.run import run_uncertainty
    from fesgait.cli.progress import progress

    with progress("uncertainty", "stride-runs", quiet=quiet) as report:
        return run_uncertainty(result, prep, settings, draws, report)
