"""``feedback``: phase-scheduled feedforward plus a periodic time-varying LQR on the measured joints.

What the stimulator runs, every frame of ``F`` samples (``F h = frame_ms``), for the current gait phase ``p``:

    u = clip( u_ff(p + (F - 1) dp / 2) + K(p) [dx_hat; a_hat - a_ref(p)], 0, 1 )

* Levels below 0 cannot be stimulated: where the linear law asks for a negative level, the pair's net joint
  torque is handed to the antagonist (:func:`allocate`) before clipping to [0, 1].  With plain clipping instead,
  the design (observer off) kept 159 (able-bodied) and 184 (SCI T10) of the shipped walk's 230 strides at 40 ms,
  against 228 and 230 with the allocation.
* ``u_ff`` is the phase-mean *excitation* consistent with the activation dynamics: the phase-mean optimal
  activation ``a_ref`` pushed through the inverse of the first-order dynamics, ``u = a + tau da/dt`` (``tau`` the
  rise constant where ``a_ref`` rises, the decay constant where it falls), clipped to [0, 1]; read at the middle
  of the held frame.
* ``dx_hat`` is the predicted *current* deviation of knee angle [deg], knee rate [deg/s], hip angle [deg] and
  hip rate [deg/s] from the phase-mean desired motion.  The sensors report the state ``D`` samples late
  (``D h = delay_ms``); the predictor starts from that measurement and runs the phase-mean linearised leg model
  over the ``D`` samples since, driven by the activation the controller itself caused: ``a_hat`` follows the
  controller's own past outputs through the first-order activation dynamics (A-dyn, the subject's or the stated
  defaults).  The current phase is the measured one plus the delay, ``p = p_meas + D dp`` (``dp = 100 h / T``,
  ``T`` the design stride time).
* With ``measurement_weight`` m < 1 the measured angles are first blended with the model's own prediction of
  them from the previous frame, ``dphi <- m dphi_meas + (1 - m) dphi_prior`` (a fixed-gain observer; the rates
  likewise with ``rate_measurement_weight``, default 1: as measured).  It trusts the model.  Through the
  stimulator's default ramps (10 /s up, 20 /s down) level noise is costly: a fast fall is recovered only slowly.
  In the product closed loop (80 / 120 ms activation, 40 ms delay and frames, 1 deg angle and 1 deg/s rate noise)
  the shipped walk's able-bodied strides stayed on track at 61 % with m = 0.7 and at 94 % with the default
  m = 0.4, while the SCI T10 subject, the CSU trial and the strength mismatch changed by at most a few strides
  (docs/controllers.md, table of the observer).
* The phase clock restarts at each detected heel strike; at each detected toe-off it is re-anchored to the mean
  toe-off phase of the design strides, so that it drifts only over swing (on the shipped walk, able-bodied,
  40 ms: 100 % instead of 99.6 % on track, 91.6 % instead of 90.0 % with a +-20 % strength mismatch).
* ``K(p)`` is the gain of a periodic LQR on the whole stride at the frame rate: the state is the leg plus each
  channel's activation (4 + c rows, eight for the paper's leg), the input is held over the frame, the model is the
  project's discrete model (:func:`fesgait.control.discrete_model.jacobians`, explicit Euler with activation
  dynamics) linearised along every stride's optimum and averaged over the strides by gait phase, so that there is
  one schedule for every stride.  The cost per frame is
  ``h sum_{i<F} (q_a (dphi_K^2 + dphi_H^2) + q_r (dphi_K'^2 + dphi_H'^2)) + F h r |du|^2`` with the angles in
  degrees (with ``q_a = 1 / deg^2``, ``q_r = 0`` and ``r = 1`` it would be the optimum's own cost (A5) with
  lambda = 1).  The defaults are much softer, ``q_a = 0.003 / deg^2``,
  ``q_r = 1e-4 / (deg/s)^2``, ``r = 1``: close to the least-effort law that still stabilises stance.  The schedule
  is one for all strides and the predictor's model is their phase mean; stiffer gains amplify the differences
  (shipped walk, able-bodied, 230 strides, observer off, on track at 40 ms / with 1 deg sensor noise / at 80 ms:
  ``q_a = 0.1, q_r = 1e-4``: 225 / 156 / 9; ``0.1, 1e-3``: 229 / 208 / 105; ``0.01, 1e-3``: 229 / 222 / 156;
  the defaults: 228 / 220 / 223).  The price is tracking: mean knee / hip errors of 4.1 / 1.6 deg at 40 ms
  against 3.3 / 1.7 deg at ``q_a = 0.1, q_r = 1e-4``.  The
  Riccati recursion runs backward around the cycle until the gains repeat
  (periodic), for a frame starting at every sample of a reference stride, and is then read at the phase bins.

Assumptions (stored with the design): the sensor delay and frame it was designed for; the activation time
constants; that the plant sees the held level through first-order activation dynamics; the phase is estimated
from the foot switch as the rollout reports it.  The predictor and the gains use the phase-mean linear model:
strides that differ from the mean, a subject who differs from the model, sensor noise and saturation are not in
the design, only in the closed-loop tests.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from fesgait.control.closedloop._feedback_phase import (
    DEG,
    PhaseWeights,
    bin_centres_pct,
    check_design_inputs,
    desired_joint_motion,
    interp_at,
    loaded,
    periodic_interp,
    phase_samples,
    phase_weights,
    stride_means,
)
from fesgait.control.closedloop.fitness_follow import FitnessEstimate, FitnessModel
from fesgait.control.closedloop.phase_estimate import (
    PHASE_SOURCES,
    PhaseTemplates,
    estimate_phase,
    measured_signals,
    phase_templates,
)
from fesgait.control.closedloop.plant import DEFAULT_ACTIVATION as PLANT_DEFAULT_ACTIVATION
from fesgait.control.closedloop.policy import FloatArray, Measurement
from fesgait.control.discrete_model import ActivationTimeConstants, jacobians
from fesgait.control.dp.problem import tile_params
from fesgait.control.loop import TrackingProblem, TrackingResult
from fesgait.model.muscleset import PAPER_LEG, MuscleSet, muscle_set_from
from fesgait.model.params import LegParams
from fesgait.model.records import map_arrays
from fesgait.model.segments import segment_coefficients

KIND = "feedback"

#: The policy keeps its levels to the stimulator's ramps (``design(ramp_rise_per_s=..., ramp_fall_per_s=...)``).
MODELS_RAMPS = True
#: Activation dynamics for a subject without its own [s]: the closed-loop plant's default (one constant for the
#: design and the plant, :data:`fesgait.control.closedloop.plant.DEFAULT_ACTIVATION`).
DEFAULT_ACTIVATION = PLANT_DEFAULT_ACTIVATION
#: Weight on the knee and hip angle errors [1/deg^2] (per second of walking).
DEFAULT_ANGLE_WEIGHT_PER_DEG2 = 0.003
#: Weight on the knee and hip rate errors [1/(deg/s)^2].
DEFAULT_RATE_WEIGHT_PER_DEG2_S2 = 1e-4
#: Weight on each channel's level deviation from the feedforward [1/level^2] (lambda of (A5)).
DEFAULT_LEVEL_WEIGHT = 1.0
#: Weight of a new angle measurement against the model's prediction of it [-] (1: no observer).
DEFAULT_MEASUREMENT_WEIGHT = 0.4
#: Weight of a new rate measurement against the model's prediction of it [-] (1: no observer on the rates).
DEFAULT_RATE_MEASUREMENT_WEIGHT = 1.0
#: Angle noise [deg] whose scaled IMU and insole noise the phase estimate allows for by default (the noise of
#: the scoring's noisy condition, :data:`fesgait.replay.design_choice.SCORE_NOISE_DEG`).
DEFAULT_PHASE_NOISE_DEG = 1.0
#: Sweeps of the periodic Riccati recursion around the cycle at most, and the relative change of the gains below
#: which it has converged.
MAX_SWEEPS = 60
SWEEP_TOLERANCE = 1e-9

#: Rows of the design state that measure the joints [deg, deg/s]; one activation row per channel follows.
JOINT_ROWS = ("knee_deg", "knee_rate_deg_s", "hip_deg", "hip_rate_deg_s")
JOINT_UNITS = ("deg", "deg/s", "deg", "deg/s")
#: Joint rows of the design state.
N_JOINT_ROWS = len(JOINT_ROWS)


def state_rows(labels: tuple[str, ...]) -> tuple[str, ...]:
    """Rows of the design state: measured joints [deg, deg/s] then the activations [0-1] of the channels
    ``labels``."""
    return (*JOINT_ROWS, *(f"activation_{c}" for c in labels))


def state_units(n_channels: int) -> tuple[str, ...]:
    """Units of :func:`state_rows`."""
    return (*JOINT_UNITS, *("level",) * n_channels)


#: :func:`state_rows` and :func:`state_units` of the paper's leg.
STATE_ROWS = state_rows(PAPER_LEG.labels)
STATE_UNITS = state_units(PAPER_LEG.n)


def seg_to_joint(n_channels: int) -> FloatArray:
    """Segment state (phi_S, phi_S', phi_T, phi_T') [rad, rad/s] to joint state [deg, deg/s], the activations
    unchanged, for deviations at a given trunk angle (the trunk is prescribed, so it does not deviate):
    knee = phi_T - phi_S, hip = phi_T - ..."""
    out = np.eye(N_JOINT_ROWS + n_channels)
    out[:4, :4] = DEG * np.array([[-1.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 1.0],
                                  [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
    return out


def consistent_excitation(a: FloatArray, step_s: float, act: ActivationTimeConstants) -> FloatArray:
    """The excitation ``u_n = a_n + tau (a_{n+1} - a_n) / h`` under which the first-order dynamics give ``a_{n+1}``
    from ``a_n`` (``tau`` the rise constant where a rises, else the decay constant), clipped to [0, 1].

    ``a`` is ``(T + 1, ...)``; the result ``(T, ...)``.
    """
    da = a[1:] - a[:-1]
    tau = np.where(da > 0, float(np.mean(act.activation_s)), float(np.mean(act.deactivation_s)))
    return np.asarray(np.clip(a[:-1] + tau * da / step_s, 0.0, 1.0))


def allocate(w: FloatArray, capacity: FloatArray, muscles: MuscleSet = PAPER_LEG) -> FloatArray:
    """Levels in [0, 1] that keep each joint's net torque of the unconstrained levels ``w`` ``(n, B)``.

    Where a pair (flexor f, extensor e) has a negative level, its net torque ``tau = F_f w_f - F_e w_e`` is given to
    the muscle that produces it alone (``u_f = max(tau, 0) / F_f``, ``u_e = max(-tau, 0) / F_e``), instead of
    throwing the negative share away; then every level is clipped to [0, 1].  ``capacity`` ``(n, B)``: the muscles'
    torques at full activation [N m] (only their ratio within a pair matters).

    A set without pairs (:meth:`~fesgait.model.muscleset.MuscleSet.pairs`; the six-muscle leg) whose joints each keep
    one single-joint flexor and extensor (:meth:`~fesgait.model.muscleset.MuscleSet.single_joint_pairs`) first
    hands the torque of a negative level of a muscle of two joints, ``F_k w_k r_kj`` at each joint j it spans
    (``r_kj`` its moment-arm factor of :attr:`~fesgait.model.muscleset.Muscle.arm`, the ratio at joints 0), to that
    joint's single-joint pair (to its flexor when it flexes, else its extensor) and sets the level to 0; then each
    pair as above.  Any other set has no antagonist to hand a level to: its levels are clipped.
    """
    u = np.array(w, float)
    pairs = muscles.pairs()
    if pairs is None and (single := muscles.single_joint_pairs()) is not None:
        pairs = single
        for k, arm in _spanning_two(muscles):
            neg = u[k] < 0.0
            if not neg.any():
                continue
            torque_k = np.where(neg, np.maximum(capacity[k], 0.0) * u[k], 0.0)
            for j, factor in arm:
                f, e = single[j]
                tau = factor * torque_k
                u[f] = u[f] + np.maximum(tau, 0.0) / np.maximum(capacity[f], 1e-9)
                u[e] = u[e] + np.maximum(-tau, 0.0) / np.maximum(capacity[e], 1e-9)
            u[k] = np.where(neg, 0.0, u[k])
    for f, e in pairs or ():
        neg = (u[f] < 0.0) | (u[e] < 0.0)
        if neg.any():
            cf, ce = np.maximum(capacity[f], 1e-9), np.maximum(capacity[e], 1e-9)
            tau = cf * u[f] - ce * u[e]
            u[f] = np.where(neg, np.maximum(tau, 0.0) / cf, u[f])
            u[e] = np.where(neg, np.maximum(-tau, 0.0) / ce, u[e])
    return np.asarray(np.clip(u, 0.0, 1.0))


@lru_cache(maxsize=8)
def _spanning_two(muscles: MuscleSet) -> tuple[tuple[int, tuple[tuple[int, float], ...]], ...]:
    """The muscles of more than one joint: ``(index, ((joint index, moment-arm factor), ...))``."""
    return tuple((i, tuple((muscles.joints.index(j), a) for j, a in m.arm)) for i, m in enumerate(muscles.muscles)
                 if len(m.arm) > 1)


def _frame_blocks(a_ref: FloatArray, b_ref: FloatArray, frame: int, q: FloatArray, r: float,
                  step_s: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Per reference sample j: the frame map ``x_{j+F} = Phi x_j + Gam u`` and the frame cost's blocks.

    ``a_ref`` ``(N, m, m)``, ``b_ref`` ``(N, m, c)`` per sample (periodic; m = 4 + c states, c channels).  The
    frame cost is ``sum_{i<F} h x_{j+i}' Q x_{j+i} + F h r |u|^2`` with ``x_{j+i} = Phi_i x_j + Gam_i u``.
    """
    n_ref, m, c = b_ref.shape
    phi = np.broadcast_to(np.eye(m), (n_ref, m, m)).copy()
    gam = np.zeros((n_ref, m, c))
    qxx = np.zeros((n_ref, m, m))
    qxu = np.zeros((n_ref, m, c))
    quu = np.broadcast_to(frame * step_s * r * np.eye(c), (n_ref, c, c)).copy()
    j = np.arange(n_ref)
    for i in range(frame):
        qphi = q @ phi
        qxx += step_s * np.transpose(phi, (0, 2, 1)) @ qphi
        qxu += step_s * np.transpose(qphi, (0, 2, 1)) @ gam
        quu += step_s * np.transpose(gam, (0, 2, 1)) @ q @ gam
        ai, bi = a_ref[(j + i) % n_ref], b_ref[(j + i) % n_ref]
        phi, gam = ai @ phi, ai @ gam + bi
    return phi, gam, qxx, qxu, quu


def periodic_lqr(phi: FloatArray, gam: FloatArray, qxx: FloatArray, qxu: FloatArray, quu: FloatArray,
                 frame: int) -> tuple[FloatArray, int]:
    """Gains ``(N, c, m)`` ``u = K x`` of a frame starting at each sample of a periodic cycle, and the sweeps used.

    The value of a frame starting at j is ``V_j = min_u [cost_j + x_{j+F}' V_{j+F} x_{j+F}]`` (indices modulo N);
    the recursion sweeps backward around the cycle until the gains change by less than :data:`SWEEP_TOLERANCE`
    (relative) from one sweep to the next.
    """
    n_ref, m, c = gam.shape
    v = np.zeros((n_ref, m, m))
    k = np.zeros((n_ref, c, m))
    sweeps = 0
    for sweeps in range(1, MAX_SWEEPS + 1):
        k_old = k.copy()
        for j in range(n_ref - 1, -1, -1):
            vn = v[(j + frame) % n_ref]
            p, g = phi[j], gam[j]
            vg = vn @ g
            huu = quu[j] + g.T @ vg
            hux = qxu[j].T + vg.T @ p
            kj = -np.linalg.solve(0.5 * (huu + huu.T), hux)
            vj = qxx[j] + p.T @ vn @ p + hux.T @ kj
            v[j] = 0.5 * (vj + vj.T)
            k[j] = kj
        change = np.max(np.abs(k - k_old)) / max(float(np.max(np.abs(k))), 1e-300)
        if sweeps > 1 and change < SWEEP_TOLERANCE:
            break
    return k, sweeps


@dataclass(frozen=True)
class FeedbackDesign:
    """A phase-scheduled feedforward and linear feedback (see the module docstring).

    Attributes
    ----------
    phase_centres_pct
        ``(n_bins,)`` phase bin centres [%]; tables below are per bin, read by periodic interpolation.
    reference
        ``(n_bins, 4)`` phase-mean desired knee [deg], knee rate [deg/s], hip [deg], hip rate [deg/s].
    activation_ref
        ``(n_bins, c)`` phase-mean optimal activation [0-1] of the c channels of ``muscles``.
    feedforward
        ``(n_bins, c)`` feedforward excitation [0-1] (consistent with the activation dynamics).
    gain
        ``(n_bins, c, 4 + c)`` level per unit of each row of :func:`state_rows` (per deg, per deg/s, per level).
    capacity_nm
        ``(n_bins, c)`` phase-mean muscle torques at full activation along the optimum [N m]: the ratio within a
        pair by which a negative level is handed to its antagonist (:func:`allocate`).
    model_leg
        ``(n_bins, 4, 4 + c)`` the predictor's phase-mean model: the joint rows of ``dx_{n+1} = A dx_n`` in the
        units of :func:`state_rows` (one sample of ``step_s``).
    step_s, stride_s
        Model sample step and design stride time (mean over the strides) [s].
    delay_ms, frame_ms
        Sensor delay and stimulator frame designed for [ms].
    activation_s, deactivation_s
        First-order activation time constants used [s].
    angle_weight_per_deg2, rate_weight_per_deg2_s2, level_weight
        LQR weights.
    n_strides
        Strides of the result designed on; ``riccati_sweeps`` sweeps of the periodic recursion it took.
    measurement_weight
        Weight of each new angle measurement against the model's prediction of it (a fixed-gain observer on the
        angles; 1: the measurement as it is) [-].
    toe_off_pct
        Mean toe-off phase of the design strides [%], to which the policy re-anchors its phase at each detected
        toe-off; 0: no re-anchoring.
    ramp_rise_per_s, ramp_fall_per_s
        The stimulator's ramps [1/s] (:class:`fesgait.control.closedloop.stimulator.Stimulator`): the policy limits
        its own levels to them, so that its activation estimate follows the levels the stimulator sends
        (``inf``: no ramp).
    rate_measurement_weight
        The same observer's weight on each new rate measurement [-] (1: the rates as measured).
    stride_average
        Strides over which the policy averages the foot switch's stride times for its phase clock [-] (1: the
        last stride alone, as the sensors report the phase).
    max_age_ms
        0: the predictor runs over the design delay ``delay_ms``.  Otherwise the sensors time-stamp each
        measurement (:attr:`Measurement.age_s`, the delay from the sensor to the stimulus, e.g. synchronised
        clocks plus the stimulator's calibrated latency) and the predictor runs over each measurement's own age,
        up to this many ms (an older measurement is treated as this old).
    phase_templates
        The gait phase read from a pelvis IMU and an instrumented insole around the foot switch's clock
        (:mod:`.phase_estimate`), or None: the foot switch's clock alone.
    muscles
        The muscle set of the channels (the result's).  Its document lists its channels by label and records the
        set (``muscle_set``) unless it is the paper's leg.
    follow_fitness
        The fitness model the policy assumes to follow the muscles' fitness (:mod:`.fitness_follow`: it
        estimates each muscle's fitness from the levels it sent and divides its fresh-muscle levels by it), or
        None: levels for fresh muscle throughout.
    """

    phase_centres_pct: FloatArray
    reference: FloatArray
    activation_ref: FloatArray
    feedforward: FloatArray
    gain: FloatArray
    model_leg: FloatArray
    capacity_nm: FloatArray
    step_s: float
    stride_s: float
    delay_ms: float
    frame_ms: float
    activation_s: float
    deactivation_s: float
    angle_weight_per_deg2: float
    rate_weight_per_deg2_s2: float
    level_weight: float
    n_strides: int
    riccati_sweeps: int
    measurement_weight: float = 1.0
    toe_off_pct: float = 0.0
    ramp_rise_per_s: float = float("inf")
    ramp_fall_per_s: float = float("inf")
    rate_measurement_weight: float = 1.0
    stride_average: int = 1
    max_age_ms: float = 0.0
    phase_templates: PhaseTemplates | None = None
    muscles: MuscleSet = PAPER_LEG
    follow_fitness: FitnessModel | None = None

    @property
    def delay_samples(self) -> int:
        return round(self.delay_ms / (1000.0 * self.step_s))

    @property
    def history_samples(self) -> int:
        """Samples of its own past activations the policy keeps: the longest delay its predictor covers."""
        return max(self.delay_samples, round(self.max_age_ms / (1000.0 * self.step_s)))

    def policy(self) -> FeedbackPolicy:
        """A fresh runnable policy."""
        return FeedbackPolicy(self)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready contents: phase bins, feedforward per channel, gains per sensor signal with units."""
        labels, rows, units = list(self.muscles.labels), state_rows(self.muscles.labels), state_units(self.muscles.n)
        return {
            "kind": KIND,
            "phase_centres_pct": self.phase_centres_pct.tolist(),
            "reference": {"rows": list(JOINT_ROWS), "units": list(JOINT_UNITS),
                          "values": self.reference.tolist()},
            "activation_reference": {"channels": labels, "values": self.activation_ref.tolist()},
            "feedforward": {"channels": labels, "unit": "level [0-1] (excitation)",
                            "values": self.feedforward.tolist()},
            "gains": {"channels": labels, "signals": list(rows),
                      "units": [f"level per {u}" for u in units], "values": self.gain.tolist()},
            "capacity": {"channels": labels, "unit": "N m", "values": self.capacity_nm.tolist()},
            "predictor_model": {"rows": list(JOINT_ROWS), "columns": list(rows),
                                "values": self.model_leg.tolist()},
            "assumptions": {
                "step_s": self.step_s, "stride_s": self.stride_s, "delay_ms": self.delay_ms,
                "frame_ms": self.frame_ms, "activation_time_constant_s": self.activation_s,
                "deactivation_time_constant_s": self.deactivation_s,
                "sensors": ["knee angle and rate", "hip angle and rate", "foot switch (gait phase)"],
                "feedforward": "phase-mean excitation consistent with the activation dynamics",
            },
            "weights": {"angle_per_deg2": self.angle_weight_per_deg2,
                        "rate_per_deg2_s2": self.rate_weight_per_deg2_s2, "level": self.level_weight},
            "n_strides": self.n_strides, "riccati_sweeps": self.riccati_sweeps,
            "measurement_weight": self.measurement_weight, "toe_off_pct": self.toe_off_pct,
            "rate_measurement_weight": self.rate_measurement_weight, "stride_average": self.stride_average,
            "max_age_ms": self.max_age_ms,
            **({} if self.phase_templates is None else {"phase_estimate": self.phase_templates.to_dict()}),
            "ramps": {"unit": "level per s", "rise": _finite_or_none(self.ramp_rise_per_s),
                      "fall": _finite_or_none(self.ramp_fall_per_s)},
            **muscle_set_entry(self.muscles),
            **({} if self.follow_fitness is None else
               {"follow_fitness": self.follow_fitness.to_dict(self.muscles.labels)}),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> FeedbackDesign:
        """The design of :meth:`to_dict`'s contents; ValueError naming the field when one does not fit."""
        try:
            if d.get("kind") != KIND:
                raise ValueError(f"kind is {d.get('kind')!r}, expected {KIND!r}")
            a = d["assumptions"]
            w = d["weights"]
            design = cls(
                phase_centres_pct=np.asarray(d["phase_centres_pct"], float),
                reference=np.asarray(d["reference"]["values"], float),
                activation_ref=np.asarray(d["activation_reference"]["values"], float),
                feedforward=np.asarray(d["feedforward"]["values"], float),
                gain=np.asarray(d["gains"]["values"], float),
                model_leg=np.asarray(d["predictor_model"]["values"], float),
                capacity_nm=np.asarray(d["capacity"]["values"], float),
                step_s=float(a["step_s"]), stride_s=float(a["stride_s"]), delay_ms=float(a["delay_ms"]),
                frame_ms=float(a["frame_ms"]), activation_s=float(a["activation_time_constant_s"]),
                deactivation_s=float(a["deactivation_time_constant_s"]),
                angle_weight_per_deg2=float(w["angle_per_deg2"]), rate_weight_per_deg2_s2=float(w["rate_per_deg2_s2"]),
                level_weight=float(w["level"]), n_strides=int(d["n_strides"]),
                riccati_sweeps=int(d["riccati_sweeps"]), measurement_weight=float(d["measurement_weight"]),
                toe_off_pct=float(d["toe_off_pct"]),
                ramp_rise_per_s=_none_is_inf(d.get("ramps", {}).get("rise")),
                ramp_fall_per_s=_none_is_inf(d.get("ramps", {}).get("fall")),
                rate_measurement_weight=float(d.get("rate_measurement_weight", 1.0)),
                stride_average=int(d.get("stride_average", 1)), max_age_ms=float(d.get("max_age_ms", 0.0)),
                phase_templates=None if d.get("phase_estimate") is None else
                PhaseTemplates.from_dict(d["phase_estimate"], len(d["phase_centres_pct"])),
                muscles=design_muscle_set(d),
                follow_fitness=None if d.get("follow_fitness") is None else
                FitnessModel.from_dict(d["follow_fitness"]))
        except (KeyError, TypeError) as exc:
            raise ValueError(f"feedback design: missing or malformed field {exc}") from None
        nb, c = design.phase_centres_pct.shape[0], design.muscles.n
        m = N_JOINT_ROWS + c
        expected = {"reference": (nb, N_JOINT_ROWS), "activation_reference": (nb, c), "feedforward": (nb, c),
                    "gains": (nb, c, m), "predictor_model": (nb, N_JOINT_ROWS, m), "capacity": (nb, c)}
        arrays = {"reference": design.reference, "activation_reference": design.activation_ref,
                  "feedforward": design.feedforward, "gains": design.gain, "predictor_model": design.model_leg,
                  "capacity": design.capacity_nm}
        for name, shape in expected.items():
            if arrays[name].shape != shape:
                raise ValueError(f"feedback design: {name} has shape {arrays[name].shape}, expected {shape}")
            if not np.isfinite(arrays[name]).all():
                raise ValueError(f"feedback design: {name} has non-finite values")
        if ((design.feedforward < 0) | (design.feedforward > 1)).any():
            raise ValueError("feedback design: feedforward levels outside [0, 1]")
        return design

    def describe(self) -> list[tuple[str, str]]:
        """Rows for the printed table."""
        g = self.gain
        rows = [("design", "feedforward + periodic LQR with a model predictor over the delay"),
                ("designed for", f"delay {self.delay_ms:g} ms, frame {self.frame_ms:g} ms, step "
                                 f"{1000 * self.step_s:g} ms, {self.n_strides} strides"),
                ("activation dynamics",
                 f"rise {1000 * self.activation_s:g} ms, decay {1000 * self.deactivation_s:g} ms"),
                ("weights", f"angle {self.angle_weight_per_deg2:g} /deg^2, rate {self.rate_weight_per_deg2_s2:g} "
                            f"/(deg/s)^2, level {self.level_weight:g}"),
                ("phase bins", f"{self.phase_centres_pct.shape[0]}"),
                ("observer", "off" if min(self.measurement_weight, self.rate_measurement_weight) >= 1.0 else
                 f"measurement weight {self.measurement_weight:g} (angles), {self.rate_measurement_weight:g} "
                 f"(rates) against the model's prediction"),
                ("predictor", f"over the design delay {self.delay_ms:g} ms" if self.max_age_ms <= 0 else
                 f"over each time-stamped measurement's own age, up to {self.max_age_ms:g} ms"),
                ("phase estimate", "the foot switch's clock" if self.phase_templates is None else
                 f"from a pelvis IMU and an insole ({', '.join(self.phase_templates.names)}) around the foot "
                 "switch's clock"),
                ("phase clock", "time since heel strike over the last stride" if self.stride_average <= 1 else
                 f"time since heel strike over the mean of the last {self.stride_average} strides"),
                ("phase anchor", "off" if self.toe_off_pct <= 0.0 else
                 f"re-anchored to {self.toe_off_pct:.1f} % at each detected toe-off"),
                ("fitness", "fresh muscle assumed throughout" if self.follow_fitness is None else
                 "followed: levels / estimated fitness (" + fitness_text(self.follow_fitness) + ")")]
        for c, name in enumerate(self.muscles.labels):
            ff = self.feedforward[:, c]
            rows.append((f"{name} feedforward", f"mean {ff.mean():.3f}, max {ff.max():.3f}"))
            rows.append((f"{name} gains (max |.|)",
                         f"knee {np.abs(g[:, c, 0]).max():.3g}/deg, {np.abs(g[:, c, 1]).max():.3g}/(deg/s); "
                         f"hip {np.abs(g[:, c, 2]).max():.3g}/deg, {np.abs(g[:, c, 3]).max():.3g}/(deg/s)"))
        return rows


class FeedbackPolicy:
    """The runnable form of a :class:`FeedbackDesign` (one call per stimulator frame, vectorised over a batch)."""

    def __init__(self, design: FeedbackDesign) -> None:
        self.design = design
        self._d = design.history_samples
        self._dp = 100.0 * design.step_s / design.stride_s
        act = ActivationTimeConstants(design.activation_s, design.deactivation_s)
        #: ``1 / tau`` of a rising and of a falling activation [1/s] (the mean of per-stride constants)
        self._rates = (1.0 / float(np.mean(act.activation_s)), 1.0 / float(np.mean(act.deactivation_s)))
        self._hist: FloatArray | None = None  # (D + 1, c, B): activation estimates at samples n-D .. n
        self._prior: FloatArray | None = None  # (4, B): the model's prediction of the next measured deviation
        self._was_stance: np.ndarray | None = None  # foot switch at the last frame, for the toe-off anchor
        self._last_phase: FloatArray = np.zeros(0)
        self._offset: FloatArray = np.zeros(0)
        self._n_batch = 0
        self._strides: FloatArray | None = None  # (stride_average, B) the last stride times [s]
        self._since: FloatArray | None = None  # time since the heel strike at the last frame [s]
        self._fitness: FitnessEstimate | None = None  # the muscles' estimated activation and fitness now
        #: ``(c,)`` or ``(c, B)`` fitness the estimate starts a walk from (None: the design's initial fitness); a
        #: session of several walks hands the last walk's estimate on, recovered over the rest between them.
        self.start_fitness: FloatArray | None = None

    @property
    def reads_inputs(self) -> bool:
        """Whether the policy reads a pelvis IMU and an insole (:attr:`Measurement.inputs`)."""
        return self.design.phase_templates is not None

    def reset(self, n_batch: int) -> None:
        self._n_batch = int(n_batch)
        self._hist = None
        self._prior = None
        self._was_stance = None
        self._last_u: FloatArray | None = None
        self._strides = None
        self._since = None
        self._fitness = None
        self._fitness_frames: list[FloatArray] = []

    @property
    def fitness_estimate(self) -> FitnessEstimate | None:
        """The running fitness estimate (None before the first frame, or without following)."""
        return self._fitness

    def fitness_at(self, n: int, frame: int) -> FloatArray | None:
        """``(c, B)`` the estimated fitness at sample ``n`` of this run, between the frame starts of ``frame``
        samples each (the last one the policy ran when ``n`` is beyond it; None without following): where a walk
        ended, when the batch ran on past it."""
        f = self._fitness_frames
        if not f:
            return None
        pos = min(max(n / max(int(frame), 1), 0.0), len(f) - 1.0)
        lo = int(np.floor(pos))
        hi = min(lo + 1, len(f) - 1)
        w = pos - lo
        return np.asarray((1.0 - w) * f[lo] + w * f[hi])

    def _phase(self, m: Measurement) -> FloatArray:
        """The measured phase [%]: the sensors' (time since heel strike over the last stride), or, with
        :attr:`FeedbackDesign.stride_average` > 1, the time since heel strike over the mean of the last strides
        the foot switch timed (the first ones known: the stride before the run)."""
        k = self.design.stride_average
        if k <= 1 or m.since_heel_strike_s is None or m.last_stride_s is None:
            return np.asarray(m.phase_pct, float)
        since, last = np.asarray(m.since_heel_strike_s, float), np.asarray(m.last_stride_s, float)
        if self._strides is None or self._strides.shape[1] != since.size:
            self._strides = np.repeat(last[None], k, axis=0)
        elif self._since is not None:
            struck = since < self._since - 1e-9  # a heel strike since the last frame: one more stride timed
            if struck.any():
                rolled = np.concatenate([self._strides[1:], last[None]])
                self._strides = np.where(struck[None], rolled, self._strides)
        self._since = since
        return np.asarray(100.0 * since / self._strides.mean(axis=0))

    def _activation_step(self, a: FloatArray, u: FloatArray, frame: int) -> FloatArray:
        """``(frame, c, B)`` the design model's activations over the next ``frame`` samples from ``a`` under the
        held levels ``u`` (first-order dynamics, the rise constant where ``u > a``, else the decay constant)."""
        h = self.design.step_s
        up, down = self._rates
        out = np.empty((frame, *np.shape(a)))
        for i in range(frame):
            a = a + h * np.where(u > a, up, down) * (u - a)
            out[i] = a
        return out

    def _anchored_phase(self, p_meas: FloatArray, stance: np.ndarray) -> FloatArray:
        """The measured phase, re-anchored at each detected toe-off to the design's toe-off phase until the next
        heel strike (a drop of the measured phase by more than half a cycle), when :attr:`FeedbackDesign.toe_off_pct`
        is set: the clock since heel strike then drifts only over swing, not over the whole stride."""
        dsg = self.design
        if dsg.toe_off_pct <= 0.0:
            return p_meas
        if self._was_stance is None or self._was_stance.shape != stance.shape:
            self._was_stance, self._last_phase = stance, p_meas
            self._offset = np.zeros_like(p_meas)
            return p_meas
        self._offset = np.where(self._was_stance & ~stance, dsg.toe_off_pct - p_meas, self._offset)
        self._offset = np.where(p_meas < self._last_phase - 50.0, 0.0, self._offset)
        self._was_stance, self._last_phase = stance, p_meas
        return np.asarray(p_meas + self._offset)

    def _correction(self, phases: FloatArray, at: PhaseWeights | None = None) -> FloatArray | None:
        """Levels ``(n, B, c)`` added to the feedforward and the activation reference at the phases ``(n, B)``
        [%] (a learning policy's; None: none); ``at``: where the phases (raveled) fall in the design's tables,
        when known (:func:`~._feedback_phase.phase_weights`)."""
        return None

    def _learn(self, m: Measurement, p_meas: FloatArray, dx_meas: FloatArray) -> None:
        """See each frame's measured deviation ``(4, B)`` at its phase (a learning policy's hook)."""

    def _ages(self, m: Measurement, n_batch: int) -> np.ndarray | None:
        """``(B,)`` each measurement's age in samples (at most the history), or None to use the design delay."""
        dsg = self.design
        if dsg.max_age_ms <= 0.0 or m.age_s is None:
            return None
        age = np.rint(np.asarray(m.age_s, float) / dsg.step_s).astype(np.int64)
        return np.asarray(np.clip(np.broadcast_to(age, (n_batch,)), 0, self._d))

    def _ahead(self, p_start: FloatArray, n: int) -> tuple[FloatArray, FloatArray]:
        """The activation reference ``(n, B, c)`` (with the learned correction) and the linear model
        ``(n, B, 4, 4 + c)`` at the ``n`` samples from phase ``p_start`` ``(B,)`` [%] on (sample i: the same
        whatever ``n``, so one reading serves every run of the model from that phase)."""
        dsg, dp = self.design, self._dp
        n_batch = p_start.shape[0]
        phases = (p_start[None, :] + np.arange(n)[:, None] * dp).ravel()
        at = phase_weights(phases, dsg.activation_ref.shape[0])
        a_ref = interp_at(dsg.activation_ref, at).reshape(n, n_batch, dsg.muscles.n)
        shift = self._correction(phases.reshape(n, n_batch), at)
        if shift is not None:
            a_ref = a_ref + shift
        if dsg.model_leg.shape[0] != at.n_bins:
            at = phase_weights(phases, dsg.model_leg.shape[0])
        model = interp_at(dsg.model_leg, at).reshape(n, n_batch, *dsg.model_leg.shape[1:])
        return a_ref, model

    def _propagate(self, dx: FloatArray, p_start: FloatArray, acts: FloatArray, n: int,
                   start: np.ndarray | None = None,
                   ahead: tuple[FloatArray, FloatArray] | None = None) -> FloatArray:
        """The joint deviation ``(4, B)`` ``n`` samples on through the phase-mean linear model, the activations
        ``acts[i]`` ``(c, B)`` acting at sample i (the tables are read for all n samples at once, or given as
        ``ahead``: :meth:`_ahead` of ``p_start`` for at least n samples).  With ``start`` ``(B,)``, element b
        begins at sample ``start[b]`` (it stays put before)."""
        if n <= 0:
            return dx
        n_batch = dx.shape[1]
        a_ref, model = self._ahead(p_start, n) if ahead is None else (ahead[0][:n], ahead[1][:n])
        # The deviations of every sample's activations at once; the state deviation then step by step through
        # one buffer z = (dx, da) (the same products as concatenating them at each sample).
        da_all = acts[:n] - a_ref.transpose(0, 2, 1)
        z = np.empty((dx.shape[0] + da_all.shape[1], n_batch))
        n_dx = dx.shape[0]
        for i in range(n):
            z[:n_dx] = dx
            z[n_dx:] = da_all[i]
            nxt = np.einsum("bij,jb->ib", model[i], z)
            dx = nxt if start is None else np.where((i >= start)[None, :], nxt, dx)
        return dx

    def __call__(self, measurement: Measurement) -> FloatArray:
        d, dsg, dp = self._d, self.design, self._dp
        frame = max(round(measurement.frame_s / dsg.step_s), 1)
        templates = dsg.phase_templates
        if templates is not None:
            if measurement.inputs is None:
                raise ValueError("this feedback design reads its gait phase from a pelvis IMU and an instrumented "
                                 "insole (Measurement.inputs), which these sensors do not give")
            p_meas = estimate_phase(templates, self._phase(measurement),
                                    measured_signals(templates.names, measurement))
        else:
            p_meas = self._anchored_phase(self._phase(measurement), np.asarray(measurement.stance, bool))
        y = DEG * np.stack([measurement.knee_rad, measurement.knee_rate_rad_s, measurement.hip_rad,
                            measurement.hip_rate_rad_s])  # (4, B)
        if self._hist is None or self._hist.shape[2] != y.shape[1]:
            a0 = periodic_interp(dsg.activation_ref, p_meas + dsg.delay_samples * dp).T  # (c, B): now
            self._hist = np.repeat(a0[None], d + 1, axis=0)
            self._prior = None
            model = dsg.follow_fitness
            if model is not None:
                mu0 = model.initial_fitness if self.start_fitness is None else np.asarray(self.start_fitness, float)
                mu0 = np.broadcast_to(np.asarray(mu0, float).reshape(-1, 1) if np.ndim(mu0) == 1 else mu0, a0.shape)
                # The muscles deliver mu a of fresh muscle: start the estimate's own activation there.
                self._fitness = FitnessEstimate(model, dsg.activation_s, dsg.deactivation_s, dsg.step_s,
                                                a0 / np.maximum(mu0, 1e-3), mu0)
                self._fitness.activation = np.clip(self._fitness.activation, 0.0, 1.0)
        hist = self._hist
        dx_meas = np.nan_to_num(y - periodic_interp(dsg.reference, p_meas).T)
        self._learn(measurement, p_meas, dx_meas)
        observe = dsg.measurement_weight < 1.0 or dsg.rate_measurement_weight < 1.0
        if self._prior is not None and observe:
            # Fixed-gain observer: blend the measurement with the model's own prediction of it.
            wgt, wgt_r = dsg.measurement_weight, dsg.rate_measurement_weight
            dx_meas[[0, 2]] = wgt * dx_meas[[0, 2]] + (1.0 - wgt) * self._prior[[0, 2]]
            dx_meas[[1, 3]] = wgt_r * dx_meas[[1, 3]] + (1.0 - wgt_r) * self._prior[[1, 3]]
        age = self._ages(measurement, y.shape[1])
        # The predictor over the delay and the observer's prediction over the frame start from the same phase:
        # the tables are read once for both.
        n_ahead = max(d, frame if observe else 0)
        ahead = self._ahead(p_meas, n_ahead) if age is None and n_ahead > 0 else None
        if age is None:
            dx = self._propagate(dx_meas, p_meas, hist, d, ahead=ahead)  # predictor over the delay
            p_now = p_meas + d * dp
        else:  # each measurement over its own age: start the propagation that much later in the history
            dx = self._propagate(dx_meas, p_meas - (d - age) * dp, hist, d, start=d - age)
            p_now = p_meas + age * dp
        now = phase_weights(p_now, dsg.activation_ref.shape[0])
        a_now = interp_at(dsg.activation_ref, now).T
        p_ff = p_now + 0.5 * (frame - 1) * dp
        ff = periodic_interp(dsg.feedforward, p_ff).T
        shift = self._correction(np.stack([p_now, p_ff]))
        if shift is not None:  # learned: the feedforward and the activation reference move together
            a_now = a_now + shift[0].T
            ff = ff + shift[1].T
        da_now = hist[d] - a_now
        k = interp_at(dsg.gain, now) if dsg.gain.shape[0] == now.n_bins else periodic_interp(dsg.gain, p_now)
        w = ff + np.einsum("bij,jb->ib", k, np.concatenate([dx, da_now]))  # (B, c, 4 + c) gains
        cap = (interp_at(dsg.capacity_nm, now) if dsg.capacity_nm.shape[0] == now.n_bins
               else periodic_interp(dsg.capacity_nm, p_now))
        u = allocate(w, cap.T, dsg.muscles)
        if self._fitness is not None:  # (FF2): the levels that give a fresh muscle's torque
            self._fitness_frames.append(self._fitness.fitness.copy())
            u = self._fitness.levels(u)
        if self._last_u is not None and self._last_u.shape == u.shape:
            # The stimulator's ramps (the same limit it applies): the estimate below then follows what is sent.
            frame_s = frame * dsg.step_s
            u = np.clip(u, self._last_u - dsg.ramp_fall_per_s * frame_s, self._last_u + dsg.ramp_rise_per_s * frame_s)
        self._last_u = u
        if self._fitness is not None:  # (FF1): what the muscles deliver, in fresh-muscle activation
            new_acts = self._fitness.advance(u, frame)
        else:
            new_acts = self._activation_step(hist[d], u, frame)
        acts = np.concatenate([hist, new_acts])
        self._hist = acts[-(d + 1):]
        if observe:
            if age is not None:  # from each element's own measured sample on
                rows = (d - age)[None, :] + np.arange(frame)[:, None]
                acts = acts[rows, :, np.arange(acts.shape[2])[None, :]].transpose(0, 2, 1)
            # at the next frame's measurement
            self._prior = self._propagate(dx_meas, p_meas, acts, frame, ahead=ahead if age is None else None)
        return np.asarray(u.T)


def design(problem: TrackingProblem, result: TrackingResult, params: LegParams, *, delay_ms: float,
           frame_ms: float, activation: ActivationTimeConstants, n_phase_bins: int = 50,
           angle_weight_per_deg2: float = DEFAULT_ANGLE_WEIGHT_PER_DEG2,
           rate_weight_per_deg2_s2: float = DEFAULT_RATE_WEIGHT_PER_DEG2_S2,
           level_weight: float = DEFAULT_LEVEL_WEIGHT,
           measurement_weight: float = DEFAULT_MEASUREMENT_WEIGHT,
           anchor_at_toe_off: bool = True, ramp_rise_per_s: float = float("inf"),
           ramp_fall_per_s: float = float("inf"),
           rate_measurement_weight: float = DEFAULT_RATE_MEASUREMENT_WEIGHT,
           stride_average: int = 1, max_age_ms: float = 0.0, phase_source: str = "foot_switch",
           phase_noise_deg: float = DEFAULT_PHASE_NOISE_DEG) -> FeedbackDesign:
    """Design the ``feedback`` controller on every usable stride of a result (module docstring).

    Parameters
    ----------
    problem, result
        A ``simulate`` run (all strides; :class:`fesgait.control.loop.TrackingProblem` / ``TrackingResult``).
    params
        The subject's leg parameters (batch shape ``()`` or per stride).
    delay_ms, frame_ms
        Sensor delay and stimulator frame [ms], whole numbers of the result's step.
    activation
        Activation time constants [s] of the design model (scalars; the mean is taken of per-stride values).
    n_phase_bins
        Bins of the gait cycle of the stored tables.
    angle_weight_per_deg2, rate_weight_per_deg2_s2, level_weight
        LQR weights (module docstring).
    measurement_weight, rate_measurement_weight
        Weight of each new angle / rate measurement in the policy's fixed-gain observer (1: none).
    anchor_at_toe_off
        Re-anchor the policy's phase at each detected toe-off to the mean toe-off phase of the design strides.
    ramp_rise_per_s, ramp_fall_per_s
        The stimulator's ramps [1/s] the policy's levels keep to (``inf``: none).
    stride_average
        Strides whose timed durations the policy's phase clock averages (1: the last stride).
    max_age_ms
        With time-stamped sensors, the longest measurement age the predictor covers [ms] (0: the design delay).
    phase_source
        ``"foot_switch"``: the foot switch's clock (re-anchored at toe-off with ``anchor_at_toe_off``);
        ``"sensors"``: the phase read from a pelvis IMU and an instrumented insole around that clock
        (:mod:`.phase_estimate`; then not re-anchored).
    phase_noise_deg
        The angle noise [deg] whose scaled IMU and insole noise the phase estimate's spreads allow for.
    """
    if not 1 <= int(stride_average) <= 20:
        raise ValueError(f"stride_average must be 1-20 strides, got {stride_average!r}")
    if phase_source not in PHASE_SOURCES:
        raise ValueError(f"phase_source must be one of {', '.join(PHASE_SOURCES)}, got {phase_source!r}")
    if not (np.isfinite(phase_noise_deg) and 0.0 <= phase_noise_deg <= 45.0):
        raise ValueError(f"phase_noise_deg must be in [0, 45] deg, got {phase_noise_deg!r}")
    d_samples, frame, use = check_design_inputs(problem, result, delay_ms, frame_ms, n_phase_bins)
    del d_samples  # the delay enters through the predictor, not the gains
    for name, value in (("angle_weight_per_deg2", angle_weight_per_deg2),
                        ("rate_weight_per_deg2_s2", rate_weight_per_deg2_s2)):
        if not np.isfinite(value) or value < 0:
            raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
    for name, value in (("measurement_weight", measurement_weight),
                        ("rate_measurement_weight", rate_measurement_weight)):
        if not (0.0 < value <= 1.0):
            raise ValueError(f"{name} must be in (0, 1], got {value!r}")
    if not np.isfinite(level_weight) or level_weight <= 0:
        raise ValueError(f"level_weight must be finite and > 0, got {level_weight!r}")
    act = ActivationTimeConstants(float(np.mean(activation.activation_s)), float(np.mean(activation.deactivation_s)))
    h = float(problem.step_s)
    n_ctrl = problem.z1.shape[0] - 2
    n_steps = problem.n_steps

    # Nominal of every stride: the optimum's states and activations, and the excitation that gives them.
    a_opt = result.activation
    a_rows = np.concatenate([a_opt, a_opt[-1:]], axis=0)  # (T + 1, c, B)
    xs = np.concatenate([result.states, a_rows], axis=1)
    us = consistent_excitation(a_rows, h, act) if result.excitation is None else result.excitation
    xs = np.nan_to_num(xs)
    us = np.nan_to_num(us)
    p5 = tile_params(params, 5)
    inputs = map_arrays(problem.inputs, lambda v: np.nan_to_num(v))
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        lin = jacobians(p5, segment_coefficients(p5), inputs, xs, us, h, act)

    # Reference stride of N samples; each stride's Jacobians averaged at the same phase.
    n_ref = round(float(np.mean(n_steps[use])))
    ref_phase = 100.0 * np.arange(n_ref) / n_ref
    cols = np.flatnonzero(use)
    idx = phase_samples(n_steps, ref_phase)[:, use]  # (N, n_used)
    a_mean = lin.a[idx, cols[None, :]].mean(axis=1)  # (N, 4 + c, 4 + c)
    b_mean = lin.b[idx, cols[None, :]].mean(axis=1)
    n_ch = params.muscles.n
    to_joint = seg_to_joint(n_ch)
    a_ref = to_joint @ a_mean @ np.linalg.inv(to_joint)
    b_ref = to_joint @ b_mean
    q = np.diag([angle_weight_per_deg2, rate_weight_per_deg2_s2, angle_weight_per_deg2, rate_weight_per_deg2_s2,
                 *(0.0,) * n_ch])
    blocks = _frame_blocks(a_ref, b_ref, frame, q, level_weight, h)
    k_ref, sweeps = periodic_lqr(*blocks, frame=frame)

    centres = bin_centres_pct(int(n_phase_bins))
    # Per-sample sequences of the reference stride read at the bin centres (periodic interpolation on its grid).
    k_bins = _resample(k_ref, centres)
    model_bins = _resample(a_ref[:, :N_JOINT_ROWS, :], centres)
    reference = stride_means(desired_joint_motion(problem)[:n_ctrl], n_steps, centres, use)
    n_fine = 4 * n_ref
    a_fine = stride_means(a_opt, n_steps, 100.0 * np.arange(n_fine) / n_fine, use)  # phase-mean activation
    a_ref_bins = _resample(a_fine, centres)
    cyclic = np.concatenate([a_fine, a_fine[:1]])
    u_fine = consistent_excitation(cyclic, result_stride_s(problem, use) / n_fine, act)
    ff_bins = np.clip(_resample(u_fine, centres), 0.0, 1.0)
    templates = None
    if phase_source != "foot_switch":
        templates = phase_templates(problem, loaded(problem), use, centres, phase_source, phase_noise_deg)
        anchor_at_toe_off = False
    return FeedbackDesign(
        phase_centres_pct=centres, reference=reference, activation_ref=a_ref_bins, feedforward=ff_bins, gain=k_bins,
        model_leg=model_bins, capacity_nm=stride_means(np.nan_to_num(result.capacity), n_steps, centres, use),
        step_s=h, stride_s=result_stride_s(problem, use), delay_ms=float(delay_ms),
        frame_ms=float(frame_ms), activation_s=float(act.activation_s), deactivation_s=float(act.deactivation_s),
        angle_weight_per_deg2=float(angle_weight_per_deg2), rate_weight_per_deg2_s2=float(rate_weight_per_deg2_s2),
        level_weight=float(level_weight), n_strides=int(use.sum()), riccati_sweeps=sweeps,
        measurement_weight=float(measurement_weight),
        toe_off_pct=toe_off_phase_pct(problem, use) if anchor_at_toe_off else 0.0,
        ramp_rise_per_s=float(ramp_rise_per_s), ramp_fall_per_s=float(ramp_fall_per_s),
        rate_measurement_weight=float(rate_measurement_weight), stride_average=int(stride_average),
        max_age_ms=float(max_age_ms), phase_templates=templates,
        muscles=params.muscles)


def fitness_text(model: FitnessModel) -> str:
    """The fitness model in words: one value where the channels share it, else one per channel."""
    def values(v: FloatArray) -> str:
        v = np.asarray(v, float)
        return f"{v[0]:g}" if np.all(v == v[0]) else "/".join(f"{x:g}" for x in v)

    p = model.params
    return (f"floor {values(p.min_fitness)}, T_fat {values(p.fatigue_time_constant_s)} s, T_rec "
            f"{values(p.recovery_time_constant_s)} s, from {model.initial_fitness:g}")


def muscle_set_entry(muscles: MuscleSet) -> dict[str, Any]:
    """What a design document records of its muscle set: nothing for the paper's leg (the set every document
    without the entry was made with), else ``{"muscle_set": <its description>}``."""
    return {} if muscles == PAPER_LEG else {"muscle_set": muscles.describe()}


def design_muscle_set(d: dict[str, Any]) -> MuscleSet:
    """The muscle set a design document records (:func:`muscle_set_entry`)."""
    entry = d.get("muscle_set")
    return PAPER_LEG if entry is None else muscle_set_from(entry)


def _finite_or_none(value: float) -> float | None:
    """JSON has no infinity: an unlimited ramp is written as null."""
    return float(value) if np.isfinite(value) else None


def _none_is_inf(value: float | None) -> float:
    return float("inf") if value is None else float(value)


def toe_off_phase_pct(problem: TrackingProblem, use: np.ndarray) -> float:
    """Mean toe-off phase of the strides ``use`` [%]: the loaded part of each stride (foot switch on), averaged."""
    on = loaded(problem)
    return float(np.mean(100.0 * on.sum(axis=0)[use] / problem.n_steps[use]))


def result_stride_s(problem: TrackingProblem, use: np.ndarray) -> float:
    """Mean duration of the strides ``use`` [s]."""
    return float(np.mean(problem.n_steps[use])) * float(problem.step_s)


def _resample(seq: FloatArray, centres_pct: FloatArray) -> FloatArray:
    """A periodic sequence ``(N, ...)`` on ``100 j / N`` read at ``centres_pct`` by linear interpolation."""
    n = seq.shape[0]
    pos = np.mod(centres_pct, 100.0) / 100.0 * n
    lo = np.floor(pos).astype(np.int64)
    w = (pos - lo).reshape((-1,) + (1,) * (seq.ndim - 1))
    return np.asarray(seq[lo % n] * (1.0 - w) + seq[(lo + 1) % n] * w)
