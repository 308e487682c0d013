"""Which of a subject's parameters were measured and which kept, with their 95 % intervals and where they came from.

Read from the subject alone (its ``identification`` section, :mod:`fesgait.config.identification`), so a
simulate result's page can say it as well as the subject-fit page: a parameter is *measured* when a group lists
it as identified; its interval is ``estimate +- 1.96 se`` from the group's covariance (the normal quantile: the
section does not store the fit's Student t, which ``subject fit`` prints and whose intervals are slightly wider).
Every other parameter is *kept*: from the template the subject was made from, with the population prior that
``simulate --uncertainty`` draws it from as its interval (:mod:`fesgait.analysis.uncertainty.priors`).  The
muscle strengths are cross-checked: a kept muscle more than twice as strong as a measured one is flagged
(:mod:`fesgait.analysis.strength`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fesgait.analysis.strength import StrengthFlag, peak_strengths, strength_flags
from fesgait.config.identification import parameter_value
from fesgait.config.subject import Subject
from fesgait.identify.result import KEPT
from fesgait.model.params import CHANNELS
from fesgait.report.labels import ParameterLabel, parameter_label

#: Normal quantile of a two-sided 95 % interval [-].
Z95 = 1.959963984540054


@dataclass(frozen=True)
class ParameterStatus:
    """One parameter of the subject as the page shows it.

    Attributes
    ----------
    label
        Human label, code and shown unit (:func:`fesgait.report.labels.parameter_label`).
    value
        The subject's value [stored unit].
    measured
        True when a clinical test identified it.
    interval
        ``(low, high)`` 95 % interval [stored unit]: measured, from the test's covariance; kept, the population
        prior's; None when there is neither.
    source
        Where the value comes from, in words (``isometric test (isometric.csv)``, ``template sci-t10``).
    test
        The test that measured or tried it, or ''.
    fitted
        True when a test's fitted model gives the value but did not identify it (``fitted, not identified``,
        ``absent, as fitted``): the test's value, with no interval, not measured.
    """

    label: ParameterLabel
    value: float
    measured: bool
    interval: tuple[float, float] | None
    source: str
    test: str = ""
    fitted: bool = False

    @property
    def word(self) -> str:
        """``measured``, ``fitted`` (no interval) or ``kept``, as the tables say it."""
        return "measured" if self.measured else ("fitted" if self.fitted else "kept")

    def shown(self, value: float) -> str:
        """A value in the shown unit (angles in degrees), four significant digits."""
        return "-" if not math.isfinite(value) else f"{value * self.label.factor:.4g}"

    def interval_text(self) -> str:
        """``low .. high`` in the shown unit, or ''."""
        if self.interval is None:
            return ""
        return f"{self.shown(self.interval[0])} .. {self.shown(self.interval[1])}"


def parameter_names(subject: Subject) -> list[str]:
    """The subject's parameters, in the order of the subject file: muscles, passive joints, neutral angles,
    stimulation and fatigue (when it has those sections)."""
    muscles = subject.muscle_set().names
    names = [f"c_{i}{j}" for i in range(1, len(muscles) + 1) for j in range(5)]
    names += [f"d_{i}{j}" for i in (1, 3) for j in range(1, 7)]
    names += ["passive.knee.neutral_angle_rad", "passive.hip.neutral_angle_rad"]
    if subject.stimulation is not None:
        names += [f"stimulation.{m}.{f}" for m in muscles
                  for f in ("threshold_pulse_width_us", "saturation_pulse_width_us")]
    if subject.fatigue is not None:
        names += [f"fatigue.{m}.{f}" for m in muscles
                  for f in ("min_fitness", "fatigue_time_constant_s", "recovery_time_constant_s")]
    return names


def _kept_source(subject: Subject) -> str:
    p = subject.provenance
    if p is None:
        return f"kept: the subject file's value ({subject.name})"
    return f"kept from the template {p.template.name}, scaled to the body ({p.scaling.torque_factor:.3g}x)"


def _prior(name: str, value: float) -> tuple[float, float] | None:
    from fesgait.analysis.uncertainty.priors import prior_of

    try:
        sd = prior_of(name).absolute_sd(value)
    except KeyError:
        return None
    return value - Z95 * sd, value + Z95 * sd


def parameter_statuses(subject: Subject) -> list[ParameterStatus]:
    """Every parameter of :func:`parameter_names`, measured or kept (module docstring)."""
    measured: dict[str, tuple[float, float, str, str]] = {}
    fitted: dict[str, tuple[str, str, str]] = {}
    tried: dict[str, str] = {}
    for g in subject.identification.groups if subject.identification is not None else []:
        se = np.sqrt(np.maximum(np.diag(g.covariance_matrix()), 0.0))
        files = ", ".join(Path(f.path).name for f in g.files)
        for k, name in enumerate(g.parameters):
            status = g.status[k] if g.status is not None else ("identified" if g.identified[k] else KEPT)
            if g.identified[k]:
                est = float(g.estimate[k])
                measured[name] = (est - Z95 * float(se[k]), est + Z95 * float(se[k]), g.test, files)
            elif status != KEPT:  # the fitted model's value (or its absent term), not identified
                fitted[name] = (g.test, files, status)
            else:
                tried[name] = g.test
    kept = _kept_source(subject)
    muscle_set = subject.muscle_set()
    out = []
    for name in parameter_names(subject):
        try:
            value = parameter_value(subject, name)
        except KeyError:
            continue
        if name in measured:
            lo, hi, test, files = measured[name]
            out.append(ParameterStatus(parameter_label(name, muscle_set), value, True, (lo, hi),
                                       f"{test} test ({files})", test))
        elif name in fitted:
            test, files, status = fitted[name]
            out.append(ParameterStatus(parameter_label(name, muscle_set), value, False, None,
                                       f"{test} test ({files}): {status}, the fitted model's value, no interval",
                                       test, fitted=True))
        else:
            why = (f"kept: the {tried[name]} test did not identify it; " + kept.removeprefix("kept").lstrip(": ")
                   if name in tried else kept)
            out.append(ParameterStatus(parameter_label(name, muscle_set), value, False, _prior(name, value), why,
                                       tried.get(name, "")))
    return out


def measured_muscles(statuses: list[ParameterStatus], n_muscles: int = len(CHANNELS)) -> list[bool]:
    """Per muscle of a set of ``n_muscles`` (in its order): whether its strength ``c_i0`` was measured."""
    by = {s.label.code: s.measured for s in statuses}
    return [bool(by.get(f"c_{i + 1}0", False)) for i in range(n_muscles)]


def strength_check(subject: Subject, statuses: list[ParameterStatus] | None = None) -> list[StrengthFlag]:
    """Kept muscles more than twice as strong as a measured one (:mod:`fesgait.analysis.strength`)."""
    rom = subject.range_of_motion
    knee = (math.radians(rom.knee.min_deg), math.radians(rom.knee.max_deg))
    muscles = subject.muscle_set()
    strengths = peak_strengths(subject.muscles.matrix(), knee, (math.radians(rom.hip.min_deg),
                                                                math.radians(rom.hip.max_deg)), muscles)
    return strength_flags(strengths, measured_muscles(statuses or parameter_statuses(subject), muscles.n))


def fatigue_measured(subject: Subject, muscle: str) -> bool:
    """Whether a fatigue test identified this muscle's fatigue (its floor or either time constant)."""
    names = {f"fatigue.{muscle}.{f}" for f in ("min_fitness", "fatigue_time_constant_s", "recovery_time_constant_s")}
    for g in subject.identification.groups if subject.identification is not None else []:
        if any(ok and name in names for name, ok in zip(g.parameters, g.identified, strict=True)):
            return True
    return False
