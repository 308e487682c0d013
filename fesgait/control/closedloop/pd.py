"""Design ``pd``: joint-angle PD on the mean pattern, indexed by the gait phase (the baseline of issue 19).

The design is a *gain schedule* over ``n_phase_bins`` equal bins of the gait cycle: per bin the feedforward
levels of each channel (the mean optimal pattern of all strides of a result, on each stride's normalised
cycle), the reference of each sensor signal (the mean desired knee and hip angle and rate) and the gain of each
channel on each signal::

    level_c = ff_c(bin(phase + lookahead)) + sum_s K_cs (y_s - ref_s(bin(phase)))

The reference is looked up at the measured phase (the sensors and the foot switch are equally late, so the
measured angles are the leg's at that phase); the feedforward is looked ahead by the sensor delay plus the
muscles' rise time constant (a first-order lag delays by about one time constant).  The PD gains are constant
over the cycle: the flexor of a joint gets ``-kp (y - ref) - kd (y' - ref')``, its extensor the opposite
(flexion is positive), so that a joint more flexed than desired gets more extensor and less flexor.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from fesgait.control.closedloop.feedback import design_muscle_set, muscle_set_entry
from fesgait.control.closedloop.policy import FloatArray, Measurement
from fesgait.control.discrete_model import ActivationTimeConstants
from fesgait.control.loop import TrackingProblem, TrackingResult
from fesgait.model.muscleset import PAPER_LEG, MuscleSet
from fesgait.model.params import LegParams

KIND = "pd"
#: The sensor signals of a gain schedule, with their units.
SIGNALS = (("knee_rad", "rad"), ("knee_rate_rad_s", "rad/s"), ("hip_rad", "rad"), ("hip_rate_rad_s", "rad/s"))
#: Default PD gains: level per rad of angle error and level per rad/s of rate error.  Chosen on the shipped
#: walk (able-bodied, force at the centre of pressure, 80 / 120 ms activation dynamics, no delay, 10 ms frames)
#: from kp in {0.3, 1, 2} /rad x kd in {0, 0.05, 0.1} s/rad: kp 1, kd 0.1 tracked best (47 % of the strides on
#: track, against none with kd 0); at 40 ms delay and 40 ms frames no pair kept a stride (benchmarks/
#: bench_closed_loop.py).
DEFAULT_KP_PER_RAD = 1.0
DEFAULT_KD_S_PER_RAD = 0.1


def phase_bin(phase_pct: FloatArray, n_bins: int) -> np.ndarray:
    """Index of the phase bin of each phase [%] (phases past 100 % stay in the last bin, before 0 in the first)."""
    return np.clip(np.floor(np.asarray(phase_pct) * n_bins / 100.0), 0, n_bins - 1).astype(np.int64)


def stride_means(problem: TrackingProblem, result: TrackingResult, n_bins: int) -> tuple[FloatArray, FloatArray]:
    """Per phase bin, the mean stimulation levels ``(n_bins, c)`` and sensor references ``(n_bins, 4)`` (knee,
    knee rate, hip, hip rate) over all strides, each on its own normalised cycle (sample n of N at 100 n / N %).

    The levels are the result's stimulation (its excitation, with activation dynamics) or else its activations.
    """
    h = problem.step_s
    levels_all = result.activation if result.excitation is None else result.excitation
    knee = problem.z3 - problem.z1
    hip = problem.z3 - problem.inputs.trunk_rad - np.pi
    sums_u, sums_y = np.zeros((n_bins, levels_all.shape[1])), np.zeros((n_bins, len(SIGNALS)))
    counts = np.zeros(n_bins)
    for b in range(problem.n_batch):
        n = int(problem.n_steps[b])
        k = np.arange(n)
        bins = phase_bin(100.0 * k / n, n_bins)
        u = levels_all[:n, :, b]
        y = np.stack([knee[:n, b], (knee[1:n + 1, b] - knee[:n, b]) / h, hip[:n, b],
                      (hip[1:n + 1, b] - hip[:n, b]) / h], axis=1)
        ok = np.isfinite(u).all(axis=1) & np.isfinite(y).all(axis=1)
        np.add.at(sums_u, bins[ok], u[ok])
        np.add.at(sums_y, bins[ok], y[ok])
        np.add.at(counts, bins[ok], 1.0)
    if np.any(counts == 0):
        raise ValueError(f"{int(np.sum(counts == 0))} of {n_bins} phase bins hold no sample; use fewer bins")
    return sums_u / counts[:, None], sums_y / counts[:, None]


class SchedulePolicy:
    """A runnable gain schedule (see the module docstring); stateless between frames."""

    def __init__(self, feedforward: FloatArray, reference: FloatArray, gains: FloatArray, lookahead_pct: float):
        self.ff, self.ref, self.gains, self.lookahead_pct = feedforward, reference, gains, lookahead_pct
        self.n_bins = feedforward.shape[0]

    def reset(self, n_batch: int) -> None:
        return None

    def __call__(self, m: Measurement) -> FloatArray:
        b = phase_bin(m.phase_pct, self.n_bins)
        bf = phase_bin(m.phase_pct + self.lookahead_pct, self.n_bins)
        y = np.stack([m.knee_rad, m.knee_rate_rad_s, m.hip_rad, m.hip_rate_rad_s], axis=1)  # (B, 4)
        err = y - self.ref[b]
        out = self.ff[bf] + np.einsum("bcs,bs->bc", self.gains[b], err)
        return np.clip(out, 0.0, 1.0)


@dataclass(frozen=True)
class PDDesign:
    """A ``pd`` controller: the gain schedule and what it was designed for.

    Attributes
    ----------
    phase_edges_pct
        ``(n_bins + 1,)`` bin edges [%].
    feedforward
        ``(n_bins, c)`` levels [0-1] of the c channels of ``muscles``.
    reference
        ``(n_bins, 4)`` references of :data:`SIGNALS` [rad, rad/s].
    gains
        ``(n_bins, c, 4)`` gain of channel c on signal s [1/rad, s/rad].
    lookahead_ms
        How far ahead of the measured phase the feedforward is read [ms].
    design_stride_s
        Mean stride time of the design strides [s].
    kp_per_rad, kd_s_per_rad
        The PD gains [1/rad, s/rad].
    muscles
        The muscle set of the channels: recorded in the document unless it is the paper's leg.
    """

    phase_edges_pct: FloatArray
    feedforward: FloatArray
    reference: FloatArray
    gains: FloatArray
    lookahead_ms: float
    design_stride_s: float
    kp_per_rad: float
    kd_s_per_rad: float
    muscles: MuscleSet = PAPER_LEG

    def policy(self) -> SchedulePolicy:
        return SchedulePolicy(self.feedforward, self.reference, self.gains,
                              100.0 * self.lookahead_ms / (1000.0 * self.design_stride_s))

    def to_dict(self) -> dict[str, Any]:
        units = dict(SIGNALS)
        gain_units = {"rad": "1/rad", "rad/s": "s/rad"}
        return {
            "kind": KIND,
            "phase_bins_pct": [round(float(e), 6) for e in self.phase_edges_pct],
            "design_stride_s": float(self.design_stride_s),
            "lookahead_ms": float(self.lookahead_ms),
            "law": "level_c = feedforward_c(phase + lookahead) + sum_s gain_cs (y_s - reference_s(phase))",
            "kp_per_rad": float(self.kp_per_rad), "kd_s_per_rad": float(self.kd_s_per_rad),
            "reference": {s: {"unit": u, "values": [float(v) for v in self.reference[:, i]]}
                          for i, (s, u) in enumerate(SIGNALS)},
            "channels": {c: {"feedforward": [float(v) for v in self.feedforward[:, k]],
                             "gains": {s: {"unit": gain_units[units[s]],
                                           "values": [float(v) for v in self.gains[:, k, i]]}
                                       for i, (s, _) in enumerate(SIGNALS)}}
                         for k, c in enumerate(self.muscles.labels)},
            "rules": [],
            **muscle_set_entry(self.muscles),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PDDesign:
        names = [s for s, _ in SIGNALS]
        muscles = design_muscle_set(d)
        labels = muscles.labels
        ff = np.array([d["channels"][c]["feedforward"] for c in labels], float).T
        ref = np.array([d["reference"][s]["values"] for s in names], float).T
        gains = np.array([[d["channels"][c]["gains"][s]["values"] for s in names] for c in labels], float)
        return cls(phase_edges_pct=np.asarray(d["phase_bins_pct"], float), feedforward=ff, reference=ref,
                   gains=np.transpose(gains, (2, 0, 1)), lookahead_ms=float(d["lookahead_ms"]),
                   design_stride_s=float(d["design_stride_s"]), kp_per_rad=float(d["kp_per_rad"]),
                   kd_s_per_rad=float(d["kd_s_per_rad"]), muscles=muscles)

    def describe(self) -> list[tuple[str, str]]:
        peak = self.feedforward.max(axis=0)
        return [
            ("law", "mean pattern + joint-angle PD, phase-indexed"),
            ("phase bins", f"{self.feedforward.shape[0]} over the cycle ({self.design_stride_s:.3f} s stride)"),
            ("PD gains", f"kp {self.kp_per_rad:g} /rad ({self.kp_per_rad * np.pi / 180:.3f} /deg), "
                         f"kd {self.kd_s_per_rad:g} s/rad"),
            ("feedforward look-ahead", f"{self.lookahead_ms:g} ms"),
            ("peak feedforward", ", ".join(f"{c} {p:.2f}" for c, p in zip(self.muscles.labels, peak, strict=True))),
        ]


def design(problem: TrackingProblem, result: TrackingResult, params: LegParams, *, delay_ms: float,
           frame_ms: float, activation: ActivationTimeConstants, n_phase_bins: int = 50,
           kp_per_rad: float = DEFAULT_KP_PER_RAD, kd_s_per_rad: float = DEFAULT_KD_S_PER_RAD,
           **options: Any) -> PDDesign:
    """The ``pd`` design from a ``simulate`` run of all strides (see the module docstring).

    Parameters
    ----------
    problem, result
        The run (time-major, all strides on the batch axis).
    params
        The subject's leg parameters: their muscle set gives each channel the sign of its gains (a channel that
        flexes a joint is lowered when that joint is flexed past its reference, one that extends it raised).
    delay_ms, frame_ms
        Sensor delay and stimulator frame [ms] the controller is for.
    activation
        The muscles' activation dynamics [s]; the feedforward is read ahead by the rise time constant.
    n_phase_bins
        Bins of the gait cycle.
    kp_per_rad, kd_s_per_rad
        PD gains [1/rad, s/rad], the same for the knee and the hip.
    """
    if options:
        raise ValueError(f"design pd takes no option {', '.join(sorted(options))}")
    ff, ref = stride_means(problem, result, n_phase_bins)
    sign = gain_signs(params.muscles)
    gains = np.tile(sign * np.array([kp_per_rad, kd_s_per_rad, kp_per_rad, kd_s_per_rad]), (n_phase_bins, 1, 1))
    rise_ms = 1000.0 * float(np.max(np.asarray(activation.activation_s)))
    return PDDesign(phase_edges_pct=np.linspace(0.0, 100.0, n_phase_bins + 1), feedforward=ff, reference=ref,
                    gains=gains, lookahead_ms=float(delay_ms) + rise_ms,
                    design_stride_s=float(np.mean(problem.n_steps)) * problem.step_s, kp_per_rad=kp_per_rad,
                    kd_s_per_rad=kd_s_per_rad, muscles=params.muscles)


def gain_signs(muscles: MuscleSet) -> FloatArray:
    """``(c, 4)`` sign of each channel's gain on :data:`SIGNALS` (angle and rate of knee, then hip): minus the
    sign of its moment arm on that joint, 0 where it does not span it."""
    out = np.zeros((muscles.n, len(SIGNALS)))
    for k, m in enumerate(muscles.muscles):
        for j, joint in enumerate(muscles.joints):
            arm = m.moment_arm(joint)
            if arm != 0.0:
                out[k, 2 * j:2 * j + 2] = -1.0 if arm > 0 else 1.0
    return out
