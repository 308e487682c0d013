"""The paper's sensitivity analysis, run by fesgait and set against each of the paper's statements.

Runs ``configs/paper-sensitivity.yaml`` (the able-bodied subject on the shipped 230-stride trajectory) twice:
with fesgait's defaults (exact per-step minimiser, ground reaction at the centre of pressure) and with the paper's
controller as printed (solve-then-clip, force at the shank's end, as ``configs/paper-clip.yaml``).  Each time it
also bisects every selector's limits, once with the tracking criterion of the settings (stable and mean errors
within ``sensitivity.limit_max_*_error_rad``) and once with stability alone.  Prints, as markdown: the table of
every variation, the limits, and the paper's statements each marked ``agrees``, ``partly`` or ``does not agree``
by the rule written next to it.  Nothing is tuned; the rules were fixed before the runs.

Usage: python benchmarks/paper_sensitivity.py [--strides N]   (N: only the first N strides, for a quick look)
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from fesgait.analysis.sensitivity.limits import Limit, LimitCriterion, judge
from fesgait.analysis.sensitivity.sweep import (
    distinct_selectors,
    find_limits,
    run_sensitivity,
    sweep_setup,
)
from fesgait.analysis.sensitivity.table import TABLE_COLUMNS
from fesgait.cli.sensitivity import variations_from_settings
from fesgait.config.settings import Settings, load_settings
from fesgait.jobs import load_inputs
from fesgait.model.params import CHANNELS

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "paper-sensitivity.yaml"
SUBJECT = ROOT / "subjects" / "able-bodied.yaml"
TRAJECTORY = ROOT / "trajectories" / "treadmill-230.csv"
#: The two controllers compared: fesgait's defaults, and the paper's as printed (configs/paper-clip.yaml).
CONFIGURATIONS = {
    "fesgait defaults (exact, force at the centre of pressure)": {},
    "paper's controller (clip, force at the shank's end)": {"solver.method": "clip",
                                                            "solver.grf_point": "shank-end"},
}
BODY_LABELS = ("body", "shank.", "thigh.")


@dataclass
class Run:
    """One configuration's figures per variation (by label) and, when searched, its limits."""

    rows: dict[str, dict[str, float]]
    n_strides: int
    criterion: LimitCriterion
    tracking_limits: list[Limit] = field(default_factory=list)
    stability_limits: list[Limit] = field(default_factory=list)
    seconds: float = math.nan

    @classmethod
    def from_summary(cls, doc: dict[str, Any], criterion: LimitCriterion) -> Run:
        """From the ``--summary-json`` document of ``fesgait sensitivity`` (undefined figures are null)."""
        rows = {v["label"]: {k: math.nan if x is None else float(x) for k, x in v.items()
                             if k not in ("label", "changes")} for v in doc["variations"]}
        return cls(rows, int(doc["strides"]), criterion)

    def value(self, column: str, label: str) -> float:
        return self.rows[label][column]

    def channels(self, prefix: str, label: str) -> np.ndarray:
        return np.array([self.value(f"{prefix}_{c}", label) for c in CHANNELS])

    def passes(self, label: str) -> str | None:
        return judge(int(self.value("strides_unstable", label)), self.value("knee_error_mean_rad", label),
                     self.value("hip_error_mean_rad", label), self.criterion)

    def limit(self, limits: list[Limit], selector: str, direction: str) -> Limit | None:
        return next((x for x in limits if x.selector == selector and x.direction == direction), None)


def run(overrides: dict[str, str], n_strides: int | None = None, limits: bool = True) -> Run:
    """Run the config with these settings overrides (and, with ``limits``, both limit searches)."""
    settings = load_settings(CONFIG, overrides)
    inputs = load_inputs(SUBJECT, TRAJECTORY, settings)
    prep = inputs.prepared
    if n_strides is not None:
        prep = replace(prep, strides=prep.strides[:n_strides])
    variations = variations_from_settings(settings, CONFIG, False)
    t0 = time.perf_counter()
    result = run_sensitivity(inputs.subject, prep, settings, variations, find_limit=limits)
    s = settings.sensitivity
    rows = {v.label(): {name: float(result.table[name][i]) for name, _ in TABLE_COLUMNS}
            for i, v in enumerate(result.variations)}
    out = Run(rows, len(prep.strides), LimitCriterion(s.limit_max_knee_error_rad, s.limit_max_hip_error_rad),
              result.limits)
    if limits:
        stability = settings.model_copy(update={"sensitivity": s.model_copy(
            update={"limit_max_knee_error_rad": None, "limit_max_hip_error_rad": None})})
        setup, _ = sweep_setup(inputs.subject, prep, stability)
        out.stability_limits = find_limits(setup, distinct_selectors(variations), stability)
    out.seconds = time.perf_counter() - t0
    return out


# --- the paper's statements, each with the rule that decides it -------------------------------------------------

Verdict = tuple[str, str]  # (evidence, "agrees" / "partly" / "does not agree")


def _yes(ok: bool) -> str:
    return "agrees" if ok else "does not agree"


def _passes(r: Run, label: str) -> Verdict:
    why = r.passes(label) or "stable, errors within the thresholds"
    return (f"{label}: {why}; knee {r.value('knee_error_mean_rad', label):.4f}, "
            f"hip {r.value('hip_error_mean_rad', label):.4f} rad", _yes(r.passes(label) is None))


def _lower_activation(r: Run, label: str) -> Verdict:
    lower = r.channels("activation_mean", label) < r.channels("activation_mean", "baseline")
    return (f"{label}: mean activation {'/'.join(f'{x:.3f}' for x in r.channels('activation_mean', label))} "
            f"against {'/'.join(f'{x:.3f}' for x in r.channels('activation_mean', 'baseline'))}",
            "agrees" if lower.all() else "partly" if lower.any() else "does not agree")


def _more_saturation(r: Run, label: str) -> Verdict:
    sat, base = r.channels("saturation", label), r.channels("saturation", "baseline")
    return (f"{label}: saturated {'/'.join(f'{x:.1%}' for x in sat)} against {'/'.join(f'{x:.1%}' for x in base)}",
            _yes(bool((sat > base).any())))


def _rms(r: Run, label: str) -> float:
    return float(r.channels("pattern_rms", label).max())


def _little(r: Run) -> Verdict:
    others = ("c_i0-2 -30%", "c_i4 -50%", "d_ij +80%")
    mine = _rms(r, "c_i3 -90%")
    return (f"largest RMS pattern change {mine:.3f}, against " + ", ".join(f"{o} {_rms(r, o):.3f}" for o in others),
            _yes(all(mine < _rms(r, o) for o in others)))


def _stable(r: Run, labels: list[str]) -> Verdict:
    unstable = {lab: int(r.value("strides_unstable", lab)) for lab in labels}
    bad = {k: v for k, v in unstable.items() if v}
    text = (f"no unstable stride in {labels[0]}" if len(labels) == 1 else
            f"no unstable stride in any of the {len(labels)} variations") if not bad else \
        "unstable strides: " + ", ".join(f"{k} {v}" for k, v in bad.items())
    return text, _yes(not bad)


def _limit_beyond(r: Run, selector: str, direction: str, pct: float) -> Verdict:
    x = r.limit(r.stability_limits, selector, direction)
    if x is None:
        return "not searched", "not tested"
    beyond = "beyond " if x.beyond else ""
    failed = f" ({x.reason} at {x.failed_pct:+.1f}%)" if x.reason else ""
    return (f"stability limit of {selector}: {beyond}{x.limit_pct:+.1f}%{failed}",
            _yes(abs(x.limit_pct) > pct or x.beyond))


def _patterns_change(r: Run) -> Verdict:
    yardstick = _rms(r, "c_i3 -90%")
    body = max(_rms(r, "body -20%"), _rms(r, "body +20%"))
    return (f"largest RMS pattern change of body -20%/+20% {body:.3f}, against {yardstick:.3f} for c_i3 -90%",
            _yes(body > yardstick))


def _unstable_both(r: Run, selector: str, pct: int) -> Verdict:
    counts = [int(r.value("strides_unstable", f"{selector} {s}{pct}%")) for s in "-+"]
    text = f"unstable strides at -{pct}% / +{pct}%: {counts[0]} / {counts[1]} of {r.n_strides}"
    found = [r.limit(r.stability_limits, selector, d) for d in ("decrease", "increase")]
    if all(x is not None for x in found):
        text += "; stability limits " + " and ".join(_lim(x) for x in found if x is not None)
    return text, "agrees" if all(counts) else "partly" if any(counts) else "does not agree"


def _all_body_labels(r: Run) -> list[str]:
    return [label for label in r.rows if label.startswith(BODY_LABELS)]


STATEMENTS: list[tuple[str, str, Callable[[Run], Verdict]]] = [
    ("The maximum torques versus joint angle could be decreased by 30%",
     "c_i0-2 -30% passes the tracking criterion", lambda r: _passes(r, "c_i0-2 -30%")),
    ("Increasing the maximum torques ... reducing the levels of activation",
     "c_i0-2 +30% lowers the mean activation of every channel", lambda r: _lower_activation(r, "c_i0-2 +30%")),
    ("The coefficients c_i4 can be decreased up to 50%",
     "c_i4 -50% passes the tracking criterion", lambda r: _passes(r, "c_i4 -50%")),
    ("... which results in increased duration of muscle activations being saturated",
     "c_i4 -50% saturates some channel for longer than the baseline", lambda r: _more_saturation(r, "c_i4 -50%")),
    ("The coefficients c_i3 ... can be reduced up to 90%",
     "c_i3 -90% passes the tracking criterion", lambda r: _passes(r, "c_i3 -90%")),
    ("The coefficients c_i3 affect the simulation very little",
     "c_i3 -90% moves the pattern less than c_i0-2 -30%, c_i4 -50% and d_ij +80%", _little),
    ("The increase of the coefficients c_ij, j = 3, 4 ... decreasing the levels of activations",
     "c_i3-4 +50% lowers the mean activation of every channel", lambda r: _lower_activation(r, "c_i3-4 +50%")),
    ("d_ij can be increased by 80%, and the algorithm will generate the output",
     "d_ij +80%: no unstable stride", lambda r: _stable(r, ["d_ij +80%"])),
    ("d_ij can be increased by more than 80% before the simulation becomes unstable",
     "stability-only limit of d_ij upwards beyond +80%", lambda r: _limit_beyond(r, "d_ij", "increase", 80.0)),
    ("The body parameters can be varied by 20% without causing instability",
     "no unstable stride with body -20%/+20% or any one segment parameter -20%/+20%",
     lambda r: _stable(r, _all_body_labels(r))),
    ("... but the patterns of activation will change",
     "body -20%/+20% moves the pattern more than c_i3 -90% (which the paper says changes little)",
     _patterns_change),
    ("If the ground reaction forces are asynchronous ... by 5%, the simulation becomes unstable",
     "grf_shift -5% and +5% each make strides unstable", lambda r: _unstable_both(r, "grf_shift", 5)),
    ("the trunk angle must be synchronous ... to within 10%",
     "trunk_shift -10% and +10% each make strides unstable", lambda r: _unstable_both(r, "trunk_shift", 10)),
]


# --- printing ---------------------------------------------------------------------------------------------------

def _f(x: float, fmt: str = ".4f") -> str:
    return "-" if not math.isfinite(x) else format(x, fmt)


def variations_table(r: Run) -> list[str]:
    lines = ["| variation | knee mean / max [rad] | hip mean / max [rad] | unstable | most saturated | "
             "mean activation KF/KE/HF/HE | largest RMS change |", "|---|---|---|---|---|---|---|"]
    for lab in r.rows:
        lines.append(
            f"| {lab} | {_f(r.value('knee_error_mean_rad', lab))} / {_f(r.value('knee_error_max_rad', lab))} | "
            f"{_f(r.value('hip_error_mean_rad', lab))} / {_f(r.value('hip_error_max_rad', lab))} | "
            f"{int(r.value('strides_unstable', lab))} | {r.channels('saturation', lab).max():.1%} | "
            f"{'/'.join(f'{x:.3f}' for x in r.channels('activation_mean', lab))} | {_rms(r, lab):.3f} |")
    return lines


def _lim(x: Limit) -> str:
    if math.isnan(x.limit_pct):
        return "- (baseline fails)"
    return f"beyond {x.limit_pct:+.0f}%" if x.beyond else f"{x.limit_pct:+.1f}%"


def limits_table(r: Run) -> list[str]:
    lines = ["| selector | tracking: decrease | tracking: increase | stable: decrease | stable: increase |",
             "|---|---|---|---|---|"]
    for sel in dict.fromkeys(x.selector for x in r.tracking_limits):
        cells = [_lim(x) if (x := r.limit(lims, sel, d)) is not None else "-"
                 for lims in (r.tracking_limits, r.stability_limits) for d in ("decrease", "increase")]
        lines.append(f"| {sel} | " + " | ".join(cells) + " |")
    return lines


def statements_table(runs: dict[str, Run]) -> list[str]:
    names = list(runs)
    lines = ["| paper (Results) | test | " + " | ".join(names) + " |", "|---|---|" + "---|" * len(names)]
    for quote, rule, check in STATEMENTS:
        cells = []
        for name in names:
            evidence, verdict = check(runs[name])
            cells.append(f"**{verdict}**: {evidence}")
        lines.append(f"| \"{quote}\" | {rule} | " + " | ".join(cells) + " |")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--strides", type=int, help="only the first N strides (default: all 230)")
    args = ap.parse_args()
    settings: Settings = load_settings(CONFIG)
    runs = {name: run(ov, args.strides) for name, ov in CONFIGURATIONS.items()}
    s = settings.sensitivity
    print(f"# Sensitivity of the able-bodied subject on the shipped trajectory "
          f"({next(iter(runs.values())).n_strides} strides)\n")
    print(f"Tracking criterion: every stride stable, mean knee error <= {s.limit_max_knee_error_rad} rad, mean hip "
          f"error <= {s.limit_max_hip_error_rad} rad (the paper's able-bodied errors); bisection to "
          f"{s.limit_tolerance_pct:g}%; searched -{s.limit_max_decrease_pct:g}% .. +{s.limit_max_increase_pct:g}% "
          f"(shifts +-{s.limit_max_shift_pct:g}% of the mean stride).\n")
    for name, r in runs.items():
        print(f"## {name}\n")
        print("\n".join(variations_table(r)) + "\n")
        print("\n".join(limits_table(r)) + "\n")
        print(f"({r.seconds:.1f} s for the sweep and both limit searches)\n")
    print("## The paper's statements\n")
    print("\n".join(statements_table(runs)))


if __name__ == "__main__":
    main()
