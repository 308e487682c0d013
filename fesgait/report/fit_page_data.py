"""What the subject-fit page shows, read from a ``subject fit`` outcome: the one place the page reaches into the fit.

Per test: its files, method, residual against the adequacy rule (threshold and margin) and its notes; per
parameter a test touched: template, estimate, 95 % interval (the fit's own Student t), measured or kept and why;
the parameters no test touched, kept from the template; and the strengths of the four muscles, measured or kept,
cross-checked (:mod:`fesgait.analysis.strength`).

The adequacy rule is the fit's own (``adequate``, ``adequacy_threshold``), said in words from the rules of
:mod:`fesgait.identify.pendulum` (a residual above 3 deg RMS) and :mod:`fesgait.identify.adequacy` (a table's
residual above 3 times its noise).  A parameter's
status is the parameter row's (:data:`fesgait.identify.result.STATUSES`): measured when identified (with its
interval); a value fitted but not identified, or absent as fitted, is the test's (its source names the test's
files) but not measured; kept when it is the template's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from fesgait.analysis.strength import Strength, StrengthFlag, peak_strengths, strength_flags
from fesgait.identify.result import IDENTIFIED, KEPT
from fesgait.report.labels import ParameterLabel, parameter_label
from fesgait.report.subject_parameters import ParameterStatus, parameter_statuses

if TYPE_CHECKING:
    from fesgait.fitting import FitOutcome, StepOutcome


@dataclass(frozen=True)
class Adequacy:
    """Whether the model fits a test, by which rule.

    Attributes
    ----------
    fits
        True or False by the fit's rule; None when the test has no rule (the residual is only reported).
    residual, unit
        The fit's residual RMS and its unit.
    noise
        The noise estimated from the record [unit], or None.
    threshold
        The largest residual that still fits [unit], or None.
    rule
        The rule in words.
    """

    fits: bool | None
    residual: float
    unit: str
    noise: float | None
    threshold: float | None
    rule: str

    @property
    def margin(self) -> float | None:
        """Threshold minus residual [unit]: positive inside the rule, negative beyond it."""
        return None if self.threshold is None else self.threshold - self.residual

    def verdict(self) -> str:
        """``fits: residual 0.295 deg RMS, limit 3 deg (margin 2.7 deg)`` or the like."""
        res = f"residual {self.residual:.3g} {self.unit} RMS"
        noise = "" if self.noise is None else f", noise {self.noise:.3g} {self.unit} RMS"
        word = "fits" if self.fits else "does NOT fit"
        if self.threshold is None:
            return f"{res}{noise}; {self.rule}" if self.fits is None else f"the model {word}: {res}; {self.rule}"
        return (f"the model {word}: {res}{noise}; limit {self.threshold:.3g} {self.unit} ({self.rule}), margin "
                f"{self.margin:+.3g} {self.unit}")


@dataclass(frozen=True)
class TestSummary:
    """One test of the fit."""

    test: str
    files: list[str]
    method: str
    n_samples: int
    adequacy: Adequacy
    notes: list[str]


@dataclass(frozen=True)
class FitParameter:
    """One parameter a test touched."""

    test: str
    label: ParameterLabel
    template: float
    estimate: float
    interval: tuple[float, float] | None
    measured: bool
    source: str
    reason: str
    status: str = IDENTIFIED

    def shown(self, value: float) -> str:
        """A value in the shown unit (angles in degrees), four significant digits; ``-`` for none."""
        return "-" if not math.isfinite(value) else f"{value * self.label.factor:.4g}"


@dataclass(frozen=True)
class FitPageData:
    """Everything the subject-fit page shows (module docstring)."""

    name: str
    template_file: str
    fitted_file: str
    tests: list[TestSummary]
    parameters: list[FitParameter]
    kept: list[ParameterStatus]
    strengths: list[tuple[Strength, bool]]
    strength_flags: list[StrengthFlag]
    notes: list[str] = field(default_factory=list)


def _adequacy(step: StepOutcome) -> Adequacy:
    g, fit = step.group, step.fit
    if fit is None:  # a fit without curves of its own (the fatigue test): its verdict in words, if it has one
        rule = step.adequacy or "no adequacy rule for this test"
        return Adequacy(step.adequate, g.residual_rms, g.residual_unit, None, None, rule)
    threshold = fit.adequacy_threshold
    if fit.test == "pendulum":
        from fesgait.identify.pendulum import MAX_RESIDUAL_DEG

        threshold = MAX_RESIDUAL_DEG if threshold is None else threshold
        rule = f"a pendulum fit above {MAX_RESIDUAL_DEG:g} deg RMS does not fit"
    elif fit.test in ("isometric", "isokinetic") and fit.noise_rms is not None:
        from fesgait.identify.adequacy import NOISE_MULTIPLE

        threshold = NOISE_MULTIPLE * fit.noise_rms if threshold is None else threshold
        rule = f"{NOISE_MULTIPLE:g} times the noise estimated from the rows"
    elif threshold is None:
        rule = "no adequacy rule for this test" if fit.adequate else fit.adequacy
    else:
        rule = "the fit's adequacy rule"
    return Adequacy(bool(fit.adequate) if threshold is not None or not fit.adequate else None, fit.residual_rms,
                    fit.residual_unit, fit.noise_rms, threshold, rule)


def _source(test: str, files: list[str]) -> str:
    return f"{test} test ({', '.join(files)})"


def fit_page_data(outcome: FitOutcome, template_file: str | Path, fitted_file: str | Path) -> FitPageData:
    """The page's data from a fit (module docstring)."""
    from fesgait.fitting import parameter_rows

    tests = []
    files: dict[str, list[str]] = {}
    for step in outcome.steps:
        names = [Path(f.path).name for f in step.group.files]
        files[step.group.test] = names
        notes = list(step.fit.notes) if step.fit is not None else []
        tests.append(TestSummary(step.group.test, names, step.group.method, step.group.n_samples, _adequacy(step),
                                 notes))
    params = []
    muscle_set = outcome.subject.muscle_set()
    for r in parameter_rows(outcome):
        status = r.status or (IDENTIFIED if r.identified else KEPT)
        measured = status == IDENTIFIED  # a value fitted without an interval is the test's, but not measured
        source = (_source(r.test, files.get(r.test, [])) if status != KEPT
                  else f"kept from the template ({r.test} test did not identify it)")
        params.append(FitParameter(r.test, parameter_label(r.name, muscle_set), r.template, r.estimate,
                                   (r.ci95[0], r.ci95[1]) if r.identified else None, measured, source, r.reason,
                                   status))
    touched = {p.label.code for p in params}
    statuses = parameter_statuses(outcome.subject)
    kept = [s for s in statuses if s.label.code not in touched]
    by = {p.label.code: p.measured for p in params}
    muscles = outcome.subject.muscle_set()
    measured_muscle = [by.get(f"c_{i}0", False) for i in range(1, muscles.n + 1)]
    rom = outcome.subject.range_of_motion
    strengths = peak_strengths(outcome.subject.muscles.matrix(),
                               (math.radians(rom.knee.min_deg), math.radians(rom.knee.max_deg)),
                               (math.radians(rom.hip.min_deg), math.radians(rom.hip.max_deg)), muscles)
    notes = [f"the earlier identification group {name} is replaced by this fit" for name in outcome.dropped_groups]
    return FitPageData(outcome.subject.name, str(template_file), str(fitted_file), tests, params, kept,
                       list(zip(strengths, measured_muscle, strict=True)),
                       strength_flags(strengths, measured_muscle), notes)
