"""The page of ``subject fit --report DIR``: ``index.html`` with every test's figures, the fatigue fit included,
each parameter measured or kept with its interval and source, each test's adequacy with its threshold and margin,
and the cross-check of kept muscle strengths against the measured ones.

It opens, like every report page, with a summary (the verdict, the tests, the strengths and the most important
warnings); its data come from :mod:`fesgait.report.fit_page_data` alone.
"""

from __future__ import annotations

import html
from typing import TYPE_CHECKING, Any

from fesgait.analysis.strength import KEPT_OVER_MEASURED
from fesgait.identify.result import KEPT
from fesgait.report.fit_page_data import FitPageData, FitParameter
from fesgait.report.html import PageFigure, figure_html, page, table
from fesgait.report.parameter_table import parameter_rows_html
from fesgait.report.subject_parameters import ParameterStatus
from fesgait.report.summary import summary_parameters

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from fesgait.fitting import FitOutcome

STRENGTH_FIGURE = "strength.png"
#: Files the page writes besides the test figures (checked before any fit).
PAGE_FILES = ("index.html", STRENGTH_FIGURE)


def _esc(x: object) -> str:
    return html.escape(str(x))


def fit_figures(outcome: FitOutcome) -> dict[str, list[tuple[str, Figure]]]:
    """Per test, its figures ``(file name, figure)``: the measured against the fitted data."""
    from fesgait.report.identification import FIGURES, fatigue_figures

    out: dict[str, list[tuple[str, Figure]]] = {}
    for step in outcome.steps:
        test = step.group.test
        if step.fit is not None and test in FIGURES:
            out[test] = FIGURES[test](step.fit)
        elif test == "fatigue" and step.curves:
            out[test] = fatigue_figures(step.curves)
        else:
            out[test] = []
    return out


def _verdict(d: FitPageData) -> tuple[str, str]:
    bad = [t for t in d.tests if t.adequacy.fits is False]
    measured = sum(p.measured for p in d.parameters)
    fitted = sum(not p.measured and p.status != KEPT for p in d.parameters)
    text = (f"{measured} of {len(d.parameters)} parameters the tests touched are measured"
            + (f" ({fitted} more fitted without an interval)" if fitted else "")
            + f"; {len(d.kept)} others kept from the template")
    if bad:
        return "bad", (f"The model does not fit the {', '.join(t.test for t in bad)} test"
                       f"{'s' if len(bad) > 1 else ''}: " + "; ".join(t.adequacy.verdict() for t in bad)
                       + f". {text}.")
    if d.strength_flags:
        return "warn", f"Every test fits; {text}, but {d.strength_flags[0].line()}."
    return "ok", f"Every test fits; {text}."


def _summary(d: FitPageData, strength: PageFigure) -> str:
    level, verdict = _verdict(d)
    rows = "".join(f'<tr><td class="fact">{_esc(t.test)}</td><td>{_esc(t.adequacy.verdict())}</td></tr>'
                   for t in d.tests)
    warnings = [f.line() for f in d.strength_flags]
    warnings += [f"{t.test}: {t.adequacy.verdict()}" for t in d.tests if t.adequacy.fits is False]
    warnings += [f"{p.label.text} {p.label.code}: not identified ({p.reason})" for p in d.parameters
                 if not p.measured and p.reason][:3]
    warn = ("<h3>Most important warnings</h3><ol>" + "".join(f"<li>{_esc(w)}</li>" for w in warnings[:3])
            + "</ol>" + (f'<p class="small">{len(warnings) - 3} more below</p>' if len(warnings) > 3 else "")
            if warnings else "<h3>Warnings</h3><p class=\"small\">None.</p>")
    facts = (f'<table class="facts"><tr><th colspan="2">Patient</th></tr><tr><td class="fact">subject</td>'
             f"<td>{_esc(d.name)}, fitted from {_esc(d.template_file)} into {_esc(d.fitted_file)}</td></tr>"
             f'<tr><th colspan="2">Tests: does the model fit?</th></tr>{rows}</table>')
    statuses = [ParameterStatus(p.label, p.estimate, p.measured, p.interval, p.source, p.test,
                                fitted=not p.measured and p.status != KEPT)
                for p in d.parameters] + d.kept
    params = ("<h3>Subject parameters: measured against kept</h3>"
              + summary_parameters(statuses).replace("subject-parameter table below", "tables below"))
    return (f'<section class="summary" id="summary"><h2>Summary</h2><p class="verdict {level}" id="verdict">'
            f'{_esc(verdict)}</p><div class="summary-cols"><div>{facts}{warn}</div>'
            f"<div>{figure_html(strength)}</div></div>{params}</section>")


def _interval(p: FitParameter) -> str:
    return "" if p.interval is None else f"{p.shown(p.interval[0])} .. {p.shown(p.interval[1])}"


def _status(p: FitParameter) -> str:
    """Measured (identified), kept (the template's), or the fit's own status (fitted, not identified; absent)."""
    if p.measured:
        return "measured"
    return "kept" if p.status == KEPT else p.status


def _test_section(d: FitPageData, test: str, figures: list[PageFigure]) -> str:
    t = next(x for x in d.tests if x.test == test)
    params = [p for p in d.parameters if p.test == test]
    rows = "".join(
        f'<tr><td class="text">{_esc(p.label.text)} <code class="key">{_esc(p.label.code)}</code></td>'
        f'<td class="text">{_esc(p.label.unit)}</td><td>{_esc(p.shown(p.template))}</td>'
        f"<td>{_esc(p.shown(p.estimate))}</td><td>{_esc(_interval(p))}</td>"
        f'<td class="text">{_esc(_status(p))}</td><td class="text">{_esc(p.source)}</td>'
        f'<td class="text">{_esc(p.reason)}</td></tr>' for p in params)
    head = "".join(f'<th class="text">{h}</th>' if i not in (2, 3, 4) else f"<th>{h}</th>" for i, h in enumerate(
        ("parameter", "unit", "template", "fitted", "95 % interval", "status", "source", "note")))
    level = "warn" if t.adequacy.fits is False else ""
    notes = "".join(f"<li>{_esc(n)}</li>" for n in t.notes)
    return (f'<h2 id="test-{_esc(test)}">{_esc(test.capitalize())} test ({_esc(", ".join(t.files))})</h2>'
            f'<p class="{level}">Adequacy: {_esc(t.adequacy.verdict())}.</p>'
            f"<p>{t.n_samples} samples; method: {_esc(t.method)}</p>"
            + f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>"
            + (f"<ul>{notes}</ul>" if notes else "")
            + '<div class="figgrid">' + "".join(figure_html(f) for f in figures) + "</div>")


def _strength_section(d: FitPageData) -> str:
    rows = [[s.muscle.replace("_", " "), "measured" if m else "kept from the template", f"{s.peak_n_m:.0f}",
             f"{s.at_rad * 57.29577951308232:.0f}"] for s, m in d.strengths]
    flags = "".join(f'<p class="warn">{_esc(f.line())}</p>' for f in d.strength_flags) or (
        f"<p>No kept muscle is more than {KEPT_OVER_MEASURED:g} times as strong as a measured one.</p>")
    return ("<h2 id=\"strengths\">Kept muscle strengths against measured ones</h2>"
            "<p>Peak of each muscle's torque-angle curve over its joint's range of motion, at full activation and "
            "no velocity (a muscle whose law reads its length, such as one of two joints: its torque on the joint "
            "it drives, over both joints' ranges; the angle is that joint's). "
            f"A kept muscle more than {KEPT_OVER_MEASURED:g} times as strong as a measured muscle of the "
            "same leg is flagged.</p>" + flags
            + table(["muscle", "strength", "peak torque [N m]", "at angle [deg]"], rows, 2))


def _kept_section(d: FitPageData) -> str:
    if not d.kept:
        return ""
    head = "".join(f'<th class="text">{h}</th>' if i not in (1, 4) else f"<th>{h}</th>"
                   for i, h in enumerate(("parameter", "value", "unit", "status", "95 % interval", "source")))
    return ("<h2 id=\"kept\">Parameters no test touched</h2><p>Kept from the template; the interval is the "
            "population spread simulate --uncertainty draws them from (± 1.96 sd).</p>"
            f"<details open><summary>{len(d.kept)} kept</summary><table><thead><tr>{head}</tr></thead><tbody>"
            f"{parameter_rows_html(d.kept)}</tbody></table></details>")


def fit_page(d: FitPageData, figures: dict[str, list[tuple[str, Figure]]], provenance: dict[str, Any]
             ) -> tuple[str, list[PageFigure]]:
    """The page's HTML and every figure it embeds (also written beside it)."""
    from fesgait.report.figures import png_bytes
    from fesgait.report.identification import strength_figure

    strength = PageFigure(STRENGTH_FIGURE, "Muscle strengths, measured against kept from the template",
                          png_bytes(strength_figure(d.strengths, KEPT_OVER_MEASURED), provenance))
    rendered = {test: [PageFigure(name, f"{test}: measured against fitted", png_bytes(fig, provenance))
                       for name, fig in items] for test, items in figures.items()}
    sections = [_test_section(d, t.test, rendered.get(t.test, [])) for t in d.tests]
    sections += [_strength_section(d), _kept_section(d)]
    if d.notes:
        sections.append("<h2>Notes</h2><ul>" + "".join(f"<li>{_esc(n)}</li>" for n in d.notes) + "</ul>")
    all_figures = [strength, *(f for items in rendered.values() for f in items)]
    return (page(f"fesgait subject fit: {d.name}", provenance, sections, [], lead=[_summary(d, strength)]),
            all_figures)
