"""Iterative learning control of the feedforward, stride to stride, on top of ``feedback`` (``replay --learn ilc``).

A learning neuroprosthesis (Seel et al. 2016; Müller et al. 2020) corrects its feedforward between strides from
the errors of the stride before, on gait phase, so a stride that lasts longer or shorter is harmless.  Here, per
batch element and per phase bin of the design, a net joint torque correction ``c_j(p)`` [N m] (knee, hip; flexion
positive) is kept.  During a stride the policy records each frame's measured angle deviation ``e_j`` [deg]
(measured minus the phase-mean desired angle) at the phase of the measured state.  At the next detected heel
strike, with ``L`` the gain [N m per deg]:

    e_j(p)  = the stride's deviations on the bins (periodic linear interpolation), clipped to +-clip_deg,
              smoothed by a zero-phase periodic Gaussian of ``smooth_bins`` bins
    c_j(p) <- clip( c_j(p) - L e_j(p + lead), -guard_extensor(p), guard_flexor(p) )

with each guard the smaller of ``max_fraction`` of the muscle's phase-mean capacity and the headroom its
feedforward leaves below full stimulation (a correction the muscle cannot give would only wind up).

The lead (default :data:`DEFAULT_LEAD_MS`) lets a correction act where the stimulation first shows in the angle.
The correction becomes levels through the design's phase-mean capacities: a flexing torque on the pair's
flexor, an extending one on its extensor.  Those levels are added to the feedforward *and* to the activation
reference, so that the feedback and its predictor follow the learned stimulation instead of fighting it.  Stance
stays stabilised by the feedback; the learning only moves what the feedforward asks for.

Measured (docs/controllers.md): gains of 0.05-0.1 N m per deg; 0.3 is worse and 1.0 diverges.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fesgait.control.closedloop._feedback_phase import PhaseWeights, phase_weights
from fesgait.control.closedloop.feedback import FeedbackDesign, FeedbackPolicy
from fesgait.control.closedloop.policy import FloatArray, Measurement

#: Learning gain [N m per deg of angle error].
DEFAULT_GAIN_NM_PER_DEG = 0.075
#: Lead of the correction over the error [ms]: about the sensor delay plus the muscle's first response.
DEFAULT_LEAD_MS = 40.0
#: Width of the zero-phase smoother [phase bins] (sd of the periodic Gaussian).
DEFAULT_SMOOTH_BINS = 1.5
#: Errors beyond this are clipped before they are learned from [deg] (a lost stride teaches, but not wildly).
DEFAULT_CLIP_DEG = 10.0
#: Largest correction as a share of the muscle's phase-mean capacity [-] (the saturation guard).
DEFAULT_MAX_FRACTION = 0.5
#: Frames recorded per stride at most (a stride of up to 64 frames: 2.6 s at 40 ms frames).
MAX_FRAMES = 256


@dataclass(frozen=True)
class LearningOptions:
    """The learning law's constants (module docstring)."""

    gain_nm_per_deg: float = DEFAULT_GAIN_NM_PER_DEG
    lead_ms: float = DEFAULT_LEAD_MS
    smooth_bins: float = DEFAULT_SMOOTH_BINS
    clip_deg: float = DEFAULT_CLIP_DEG
    max_fraction: float = DEFAULT_MAX_FRACTION

    def __post_init__(self) -> None:
        for name, value, lo, hi in (("gain_nm_per_deg", self.gain_nm_per_deg, 0.0, 5.0),
                                    ("lead_ms", self.lead_ms, 0.0, 500.0),
                                    ("smooth_bins", self.smooth_bins, 0.0, 20.0),
                                    ("clip_deg", self.clip_deg, 0.1, 90.0),
                                    ("max_fraction", self.max_fraction, 0.0, 1.0)):
            if not (np.isfinite(value) and lo <= value <= hi):
                raise ValueError(f"learning {name} must be in [{lo:g}, {hi:g}], got {value!r}")

    def record(self) -> dict[str, float | str]:
        return {"kind": "ilc", "gain_nm_per_deg": self.gain_nm_per_deg, "lead_ms": self.lead_ms,
                "smooth_bins": self.smooth_bins, "clip_deg": self.clip_deg, "max_fraction": self.max_fraction}


def smoother(n_bins: int, sd_bins: float) -> FloatArray:
    """``(n_bins, n_bins)`` a periodic, symmetric (zero-phase) Gaussian smoothing matrix, rows summing to 1."""
    if sd_bins <= 0:
        return np.eye(n_bins)
    k = np.arange(n_bins)
    dist = np.minimum(np.abs(k[:, None] - k[None, :]), n_bins - np.abs(k[:, None] - k[None, :]))
    w = np.exp(-0.5 * (dist / sd_bins) ** 2)
    return np.asarray(w / w.sum(axis=1, keepdims=True))


class LearningPolicy(FeedbackPolicy):
    """:class:`FeedbackPolicy` whose feedforward is learned stride to stride (module docstring)."""

    def __init__(self, design: FeedbackDesign, options: LearningOptions | None = None) -> None:
        super().__init__(design)
        self.options = options or LearningOptions()
        nb = design.phase_centres_pct.shape[0]
        self._smooth = smoother(nb, self.options.smooth_bins)
        self._lead_pct = 100.0 * self.options.lead_ms / 1000.0 / design.stride_s
        self.corrections: FloatArray = np.zeros((0, nb, 2))  # (B, n_bins, joint) [N m]
        self.updates = np.zeros(0, np.int64)

    def reset(self, n_batch: int) -> None:
        super().reset(n_batch)
        nb = self.design.phase_centres_pct.shape[0]
        self.corrections = np.zeros((n_batch, nb, 2))
        self.updates = np.zeros(n_batch, np.int64)
        self._rec_phase = np.zeros((MAX_FRAMES, n_batch))
        self._rec_err = np.zeros((MAX_FRAMES, 2, n_batch))
        self._count = np.zeros(n_batch, np.int64)
        self._levels = np.zeros((n_batch, nb, self.design.muscles.n))
        self._since_learn: FloatArray | None = None

    def _levels_of(self, corr: FloatArray) -> FloatArray:
        """``(B, n_bins, c)`` levels of net joint torque corrections ``(B, n_bins, 2)``: each joint's to its
        flexor/extensor pair; in a set without pairs, to its single-joint pair
        (:meth:`~fesgait.model.muscleset.MuscleSet.single_joint_pairs`; a set without those learns no correction)."""
        cap = np.maximum(self.design.capacity_nm, 1e-9)  # (n_bins, c)
        muscles = self.design.muscles
        out = np.zeros((*corr.shape[:2], muscles.n))
        for j, (f, e) in enumerate(muscles.pairs() or muscles.single_joint_pairs() or ()):
            out[..., f] = np.maximum(corr[..., j], 0.0) / cap[None, :, f]
            out[..., e] = np.maximum(-corr[..., j], 0.0) / cap[None, :, e]
        return out

    def _correction(self, phases: FloatArray, at: PhaseWeights | None = None) -> FloatArray | None:
        if not self.updates.any():
            return None
        table = self._levels  # (B, n_bins, c)
        nb = table.shape[1]
        if at is None or at.n_bins != nb:
            at = phase_weights(np.ravel(phases), nb)
        shape = np.shape(phases)
        w, w0 = at.w.reshape(shape)[..., None], at.w0.reshape(shape)[..., None]
        i0, i1 = at.i0.reshape(shape), at.i1.reshape(shape)
        b = np.arange(table.shape[0])[None, :]
        return np.asarray(table[b, i0] * w0 + table[b, i1] * w)

    def _learn(self, m: Measurement, p_meas: FloatArray, dx_meas: FloatArray) -> None:
        n_batch = p_meas.size
        if self.corrections.shape[0] != n_batch:
            self.reset(n_batch)
        since = np.asarray(m.since_heel_strike_s if m.since_heel_strike_s is not None else m.phase_pct, float)
        if self._since_learn is not None:
            struck = np.flatnonzero(since < self._since_learn - 1e-9)
            for b in struck:
                self._update(int(b))
        self._since_learn = since
        c = np.minimum(self._count, MAX_FRAMES - 1)
        cols = np.arange(n_batch)
        self._rec_phase[c, cols] = np.mod(p_meas, 100.0)
        self._rec_err[c, 0, cols] = dx_meas[0]
        self._rec_err[c, 1, cols] = dx_meas[2]
        self._count = np.minimum(self._count + 1, MAX_FRAMES)

    def _update(self, b: int) -> None:
        """Learn from element b's stride that has just ended, and start recording the next."""
        n = int(self._count[b])
        self._count[b] = 0
        if n < 4:
            return
        o = self.options
        centres = self.design.phase_centres_pct
        phase = self._rec_phase[:n, b]
        order = np.argsort(phase, kind="stable")
        corr = self.corrections[b]
        cap = self.design.capacity_nm
        ff = self.design.feedforward
        for j, (f, e) in enumerate(((0, 1), (2, 3))):
            err = np.clip(self._rec_err[:n, j, b][order], -o.clip_deg, o.clip_deg)
            on_bins = np.interp(np.mod(centres + self._lead_pct, 100.0), phase[order], err, period=100.0)
            smooth = self._smooth @ on_bins
            # Saturation guards: at most max_fraction of the muscle's capacity, and no more than the headroom its
            # feedforward leaves below full stimulation (a correction the muscle cannot give would only wind up).
            up = np.minimum(o.max_fraction, np.maximum(1.0 - ff[:, f], 0.0)) * cap[:, f]
            down = np.minimum(o.max_fraction, np.maximum(1.0 - ff[:, e], 0.0)) * cap[:, e]
            corr[:, j] = np.clip(corr[:, j] - o.gain_nm_per_deg * smooth, -down, up)
        self._levels[b] = self._levels_of(corr[None])[0]
        self.updates[b] += 1


def learning_policy(design: FeedbackDesign, options: LearningOptions | None = None) -> LearningPolicy:
    """A fresh learning policy of ``design``."""
    return LearningPolicy(design, options)

