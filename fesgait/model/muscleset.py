"""The muscles of the leg as data: a :class:`MuscleSet` of :class:`Muscle` s, and the arithmetic that depends on
nothing but which muscle acts on which joint.

Each muscle is a name (its subject-file key and its channel in every result), a short label, the joints it spans
with a signed moment-arm factor on each (flexion positive, ``docs/conventions.md``), the joint whose angle and rate
its capacity law reads, and the group of the cost whose weight (lambda) it carries.  The set derives from these its
size, names and labels, what acts on each joint, the flexor/extensor pair of each joint where there is one, and the
linear algebra every solver shares: the net joint torques of eq. (3), their split into activations, the torque
columns of the discrete model, the activation weights of the cost (A5)-(A7).  The capacity laws themselves
(eqs. 4-9) are in :mod:`fesgait.model.muscles`.

:data:`PAPER_LEG` is the paper's leg: four single-joint equivalent muscles, one flexor and one extensor per joint,
in the order of the rows of ``c`` and of every activation array.

Every sum here starts with its first term and adds the others in the set's order, and a moment-arm factor of
``+1`` or ``-1`` multiplies the capacity before the activation, so that ``(+1.0 * F) * a == F * a`` and
``(-1.0 * F) * a == -(F * a)`` exactly: for the paper's leg the arithmetic is bit for bit that of eq. (3) written
out (``F_1 a_1 - F_2 a_2``).  No matrix product is used where two terms are added: it could fuse the
multiply-adds and would let a NaN of one joint leak into the other through a zero entry.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
#: Per muscle, its torque factor on each joint of :data:`JOINTS` [-] (a float where constant, else an array).
ArmFactors = tuple[tuple[Any, ...], ...]

#: The joints of the planar leg, in the order of every per-joint array (net torques, ``W``'s columns).
JOINTS: tuple[str, ...] = ("knee", "hip")
#: The cost's activation groups, in the order of their weights: group ``"knee"`` carries lambda_1, ``"hip"``
#: lambda_2 (A7).
COST_GROUPS: tuple[str, ...] = ("knee", "hip")
#: Muscle capacity below which a muscle is treated as unable to act [N m].
MIN_CAPACITY_NM = 1e-9


@dataclass(frozen=True)
class Muscle:
    """One muscle (or equivalent muscle) of the leg.

    Attributes
    ----------
    name
        Subject-file key and channel name (``"knee_flexor"``), a Python identifier.
    label
        Short label for tables and controller files (``"KF"``).
    arm
        Signed moment-arm factor per joint it spans, as ``((joint, factor), ...)``: the joint torque per unit of
        the muscle's capacity [-], positive in flexion (``(("knee", 1.0),)`` for the knee flexor).
    drives
        The joint whose angle and rate its capacity law reads (eqs. 4-9).
    cost_group
        Which activation weight of the cost it carries (:data:`COST_GROUPS`).
    moment_arms_m
        For a muscle whose capacity law reads its length (:mod:`fesgait.model.biarticular`): per joint it spans,
        the signed moment arm as a polynomial in that joint's angle, ``((joint, (r_0, r_1, ...)), ...)`` with
        ``r(phi) = r_0 + r_1 phi + ...`` [m, m/rad, ...], flexion positive.  None (the paper's equivalent muscles):
        the constant factors of ``arm`` and the single-joint law of eqs. (4)-(9).
    """

    name: str
    label: str
    arm: tuple[tuple[str, float], ...]
    drives: str
    cost_group: str
    moment_arms_m: tuple[tuple[str, tuple[float, ...]], ...] | None = None

    def __post_init__(self) -> None:
        problems = muscle_problems(self.name, self.label, self.arm, self.drives, self.cost_group)
        problems += moment_arm_problems(self.arm, self.drives, self.moment_arms_m)
        if problems:
            raise ValueError(f"muscle {self.name!r}: " + "; ".join(problems))

    @property
    def reads_length(self) -> bool:
        """True when its capacity follows from its length and moment arms (:mod:`fesgait.model.biarticular`)."""
        return self.moment_arms_m is not None

    def moment_arm_polynomial(self, joint: str) -> tuple[float, ...]:
        """The coefficients of its moment arm on ``joint`` [m, m/rad, ...] (needs :attr:`moment_arms_m`)."""
        assert self.moment_arms_m is not None
        return dict(self.moment_arms_m)[joint]

    @property
    def joints(self) -> tuple[str, ...]:
        """The joints it spans, in the order of :attr:`arm`."""
        return tuple(j for j, _ in self.arm)

    def moment_arm(self, joint: str) -> float:
        """Its moment-arm factor on ``joint`` [-] (0 where it does not span it)."""
        return dict(self.arm).get(joint, 0.0)

    @property
    def sign(self) -> float:
        """+1 for a flexor of the joint it drives, -1 for an extensor: the sign of eqs. (8)-(9)."""
        return 1.0 if self.moment_arm(self.drives) > 0 else -1.0

    @property
    def title(self) -> str:
        """Its name in words (``"knee flexor"``), for figure titles and messages."""
        return title_of(self.name)

    def describe(self) -> dict[str, Any]:
        """A JSON-ready description (:meth:`MuscleSet.describe`)."""
        out: dict[str, Any] = {"name": self.name, "label": self.label, "arm": {j: a for j, a in self.arm},
                               "drives": self.drives, "cost_group": self.cost_group}
        if self.moment_arms_m is not None:
            out["moment_arms_m"] = {j: list(r) for j, r in self.moment_arms_m}
        return out


def title_of(name: str) -> str:
    """A channel's name in words (``"knee flexor"`` for ``knee_flexor``)."""
    return name.replace("_", " ")


def muscle_problems(name: Any, label: Any, arm: Any, drives: Any, cost_group: Any) -> list[str]:
    """What is wrong with a muscle's data (empty when nothing)."""
    out = []
    if not isinstance(name, str) or not name.isidentifier() or name != name.lower():
        out.append(f"name {name!r} is not a lower-case identifier (letters, digits, underscores)")
    if not isinstance(label, str) or not 1 <= len(label) <= 4:
        out.append(f"label {label!r} is not 1-4 characters")
    joints = [j for j, _ in arm] if isinstance(arm, tuple) else []
    if not joints:
        out.append("it spans no joint")
    for j, a in arm if isinstance(arm, tuple) else ():
        if j not in JOINTS:
            out.append(f"joint {j!r} is not one of {', '.join(JOINTS)}")
        if not (isinstance(a, float) and np.isfinite(a) and a != 0.0):
            out.append(f"moment-arm factor on the {j} {a!r} is not a finite non-zero number")
    if len(set(joints)) != len(joints):
        out.append("a joint is named twice")
    if drives not in joints:
        out.append(f"it drives the {drives}, which it does not span")
    if cost_group not in COST_GROUPS:
        out.append(f"cost group {cost_group!r} is not one of {', '.join(COST_GROUPS)}")
    return out


def moment_arm_problems(arm: Any, drives: Any, moment_arms_m: Any) -> list[str]:
    """What is wrong with a muscle's moment-arm polynomials (empty when nothing, or when it has none)."""
    if moment_arms_m is None:
        return []
    out = []
    arms = dict(arm) if isinstance(arm, tuple) else {}
    given = dict(moment_arms_m) if isinstance(moment_arms_m, tuple) else {}
    if set(given) != set(arms):
        out.append(f"moment_arms_m names the joints {', '.join(sorted(given)) or 'none'}; expected those it spans, "
                   f"{', '.join(sorted(arms))}")
    for j, coef in given.items():
        if not (isinstance(coef, tuple) and coef and all(isinstance(v, float) and np.isfinite(v) for v in coef)):
            out.append(f"moment_arms_m on the {j} {coef!r} is not a tuple of finite numbers [m, m/rad, ...]")
        elif j in arms and (coef[0] > 0) != (arms[j] > 0):
            out.append(f"moment_arms_m on the {j}: r_0 = {coef[0]} m has not the sign of its arm factor {arms[j]}")
    if drives in arms and arms[drives] not in (1.0, -1.0):
        out.append(f"its arm factor on the joint it drives ({drives}) is {arms[drives]}; a muscle that reads its "
                   "length has +1 or -1 there (its capacity is its torque at that joint)")
    return out


def muscle_from(description: Mapping[str, Any]) -> Muscle:
    """A :class:`Muscle` from :meth:`Muscle.describe`'s mapping."""
    arm = tuple((str(j), float(a)) for j, a in dict(description["arm"]).items())
    polys = description.get("moment_arms_m")
    moment_arms = None if polys is None else tuple(
        (str(j), tuple(float(v) for v in r)) for j, r in dict(polys).items())
    return Muscle(str(description["name"]), str(description["label"]), arm, str(description["drives"]),
                  str(description["cost_group"]), moment_arms)


@dataclass(frozen=True)
class MuscleSet:
    """The muscles of the leg, in data order (the rows of ``c``, the channels of every activation array).

    Attributes
    ----------
    muscles
        The muscles, in data order.
    name
        What the set is called in files and messages (``"paper-leg"``).
    """

    muscles: tuple[Muscle, ...]
    name: str
    _index: dict[str, int] = field(init=False, repr=False, compare=False, hash=False)
    #: Derived once (the solvers read them at every time step): spans per joint, pairs, cost groups.
    _spans: dict[str, tuple[tuple[int, float], ...]] = field(init=False, repr=False, compare=False, hash=False)
    _pairs: tuple[tuple[int, int], ...] | None = field(init=False, repr=False, compare=False, hash=False)
    _single_pairs: tuple[tuple[int, int], ...] | None = field(init=False, repr=False, compare=False, hash=False)
    _groups: tuple[tuple[str, tuple[int, ...]], ...] = field(init=False, repr=False, compare=False, hash=False)
    _drives: tuple[int, ...] = field(init=False, repr=False, compare=False, hash=False)
    _signs: tuple[float, ...] = field(init=False, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        if not self.muscles:
            raise ValueError(f"muscle set {self.name!r} has no muscles")
        for what in ("name", "label"):
            seen = [getattr(m, what) for m in self.muscles]
            twice = sorted({v for v in seen if seen.count(v) > 1})
            if twice:
                raise ValueError(f"muscle set {self.name!r}: {what} {', '.join(twice)} used twice")
        object.__setattr__(self, "_index", {m.name: i for i, m in enumerate(self.muscles)})
        object.__setattr__(self, "_spans", {j: tuple((i, m.moment_arm(j)) for i, m in enumerate(self.muscles)
                                                     if m.moment_arm(j) != 0.0) for j in JOINTS})
        object.__setattr__(self, "_pairs", self._find_pairs())
        object.__setattr__(self, "_single_pairs", self._find_single_joint_pairs())
        object.__setattr__(self, "_drives", tuple(JOINTS.index(m.drives) for m in self.muscles))
        object.__setattr__(self, "_signs", tuple(m.sign for m in self.muscles))
        object.__setattr__(self, "_groups", tuple(
            (g, members) for g in COST_GROUPS
            if (members := tuple(i for i, m in enumerate(self.muscles) if m.cost_group == g))))

    # -- what it holds ------------------------------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of muscles (channels)."""
        return len(self.muscles)

    @property
    def names(self) -> tuple[str, ...]:
        """Channel names in data order."""
        return tuple(m.name for m in self.muscles)

    @property
    def labels(self) -> tuple[str, ...]:
        """Short labels in data order."""
        return tuple(m.label for m in self.muscles)

    @property
    def titles(self) -> tuple[str, ...]:
        """Names in words in data order."""
        return tuple(m.title for m in self.muscles)

    @property
    def joints(self) -> tuple[str, ...]:
        """The leg's joints (:data:`JOINTS`)."""
        return JOINTS

    def index(self, name: str) -> int:
        """Data index of the muscle called ``name``; KeyError naming the set's muscles if there is none."""
        try:
            return self._index[name]
        except KeyError:
            raise KeyError(f"{name!r} is not a muscle of {self.name}; expected one of {', '.join(self.names)}"
                           ) from None

    def __contains__(self, name: object) -> bool:
        return name in self._index

    def spans(self, joint: str) -> tuple[tuple[int, float], ...]:
        """What acts on ``joint``: ``(muscle index, moment-arm factor)`` in data order."""
        return self._spans[joint]

    @property
    def drives(self) -> tuple[int, ...]:
        """Per muscle, the index in :data:`JOINTS` of the joint its capacity law reads."""
        return self._drives

    @property
    def signs(self) -> tuple[float, ...]:
        """Per muscle, +1 (flexor) or -1 (extensor) of the joint it drives."""
        return self._signs

    def pairs(self) -> tuple[tuple[int, int], ...] | None:
        """Per joint, the ``(flexor, extensor)`` data indices when each muscle spans one joint and each joint has
        exactly one flexor and one extensor (the paper's leg); None otherwise (a set with a biarticular muscle)."""
        return self._pairs

    def _find_pairs(self) -> tuple[tuple[int, int], ...] | None:
        # With every muscle on one joint, the muscles on a joint are those that span it alone.
        return None if any(len(m.arm) != 1 for m in self.muscles) else self._find_single_joint_pairs()

    def single_joint_pairs(self) -> tuple[tuple[int, int], ...] | None:
        """Per joint, the ``(flexor, extensor)`` data indices of the muscles that span that joint alone, when there is
        exactly one of each on every joint (the paper's leg, and the six-muscle leg's four equivalent muscles); None
        otherwise.  Where :meth:`pairs` has none, the pair that takes a joint's torque a muscle of two joints does
        not give (the closed loop's allocation and learning correction)."""
        return self._single_pairs

    def _find_single_joint_pairs(self) -> tuple[tuple[int, int], ...] | None:
        out = []
        for joint in JOINTS:
            alone = [(i, m.moment_arm(joint)) for i, m in enumerate(self.muscles) if m.joints == (joint,)]
            flex = [i for i, a in alone if a > 0]
            ext = [i for i, a in alone if a < 0]
            if len(flex) != 1 or len(ext) != 1:
                return None
            out.append((flex[0], ext[0]))
        return tuple(out)

    @property
    def reads_lengths(self) -> bool:
        """True when a muscle's capacity and moment arms depend on the joint angles (:mod:`fesgait.model.biarticular`):
        its net torques then need :meth:`arm_factors` at the state."""
        return any(m.reads_length for m in self.muscles)

    def arm_factors(self, knee_rad: Array, hip_rad: Array) -> ArmFactors | None:
        """Per muscle, its torque on each joint (:data:`JOINTS` order) per unit of its capacity [-] at these joint
        angles; None when every factor is a constant of ``arm`` (the paper's leg).

        A muscle that reads its length has ``r_j(phi_j) / |r_d(phi_d)|`` (d the joint it drives, where the factor
        is its sign exactly); any other muscle its constant factors.
        """
        if not self.reads_lengths:
            return None
        from fesgait.model.biarticular import arm_factors

        return tuple(arm_factors(m, knee_rad, hip_rad) if m.reads_length
                     else tuple(m.moment_arm(j) for j in JOINTS) for m in self.muscles)

    @property
    def has_pairs(self) -> bool:
        """True when :meth:`pairs` has one flexor/extensor pair per joint."""
        return self.pairs() is not None

    def cost_groups(self) -> tuple[tuple[str, tuple[int, ...]], ...]:
        """Per cost group that has muscles, in :data:`COST_GROUPS` order: ``(group, muscle indices)``."""
        return self._groups

    def problems_without_pairs(self, what: str, instead: str = "use method dp") -> list[str]:
        """The message for ``what`` (a method) that needs one flexor/extensor pair per joint, if this set has none,
        ending with what to do ``instead``."""
        if self.has_pairs:
            return []
        biart = [m.name for m in self.muscles if len(m.arm) > 1]
        why = (f"{', '.join(biart)} {'spans' if len(biart) == 1 else 'span'} two joints" if biart
               else "a joint has not exactly one flexor and one extensor")
        return [f"{what} needs one flexor and one extensor per joint, and muscle set {self.name} has none ({why}): "
                f"{instead}"]

    # -- the arithmetic ------------------------------------------------------------------------------------------
    def net_torques(self, capacity: Sequence[Array], activation: Array | Sequence[Array],
                    arms: ArmFactors | None = None) -> tuple[Array, Array]:
        """Net active joint torques ``(tau_K, tau_H)`` [N m], flexion positive (eq. 3).

        ``tau_j = sum_i (r_ij F_i) a_i`` over the muscles spanning joint j, in data order (for the paper's leg
        ``F_1 a_1 - F_2 a_2`` and ``F_3 a_3 - F_4 a_4``).

        Parameters
        ----------
        capacity
            Per muscle, what it can give [N m] (``F_i``, >= 0).
        activation
            ``(n, ...)`` activations [0-1], or one array per muscle.
        arms
            :meth:`arm_factors` at the state, needed when :attr:`reads_lengths` (else the constant factors).
        """
        if arms is None and self.reads_lengths:
            raise ValueError(f"muscle set {self.name}: net torques of muscles whose moment arms depend on the joint "
                             "angles need the arm factors at the state (MuscleSet.arm_factors)")
        out = []
        for j, joint in enumerate(JOINTS):
            span = self.spans(joint)
            if not span:
                out.append(np.zeros(np.shape(capacity[0])))
                continue
            if arms is None:
                out.append(sum_in_order([(arm * capacity[i]) * activation[i] for i, arm in span]))
            else:
                out.append(sum_in_order([(arms[i][j] * capacity[i]) * activation[i] for i, _ in span]))
        return out[0], out[1]

    def torque_matrix(self, capacity: Sequence[Array], arms: ArmFactors | None = None) -> Array:
        """``(..., 2, n)``: the joint torques [N m] per unit activation of each muscle (rows :data:`JOINTS`), so that
        the net torques are this times the activations (for the general box-QP solvers)."""
        shape = np.shape(capacity[0])
        out = np.zeros((*shape, len(JOINTS), self.n))
        for j, joint in enumerate(JOINTS):
            for i, arm in self.spans(joint):
                out[..., j, i] = (arm if arms is None else arms[i][j]) * capacity[i]
        return out

    def require_pairs(self) -> tuple[tuple[int, int], ...]:
        """:meth:`pairs`, or ValueError saying why there are none."""
        pairs = self.pairs()
        if pairs is None:
            raise ValueError("; ".join(self.problems_without_pairs("splitting net joint torques into activations")))
        return pairs

    def allocate(self, tau_k: Array, tau_h: Array, capacity: Sequence[Array]) -> Array:
        """Split net joint torques into non-co-contracting activations ``(n, ...)`` in data order [0-1].

        Each joint's torque goes to its flexor when positive and to its extensor when negative, as a fraction of
        that muscle's capacity; a muscle without capacity gets 0.  Needs :meth:`pairs`.
        """
        pairs = self.require_pairs()
        u: list[Array] = [np.zeros(())] * self.n
        with np.errstate(divide="ignore", invalid="ignore"):
            for tau, (flex, ext) in zip((tau_k, tau_h), pairs, strict=True):
                f, e = capacity[flex], capacity[ext]
                u[flex] = np.where(f > MIN_CAPACITY_NM, np.maximum(tau, 0.0) / f, 0.0)
                u[ext] = np.where(e > MIN_CAPACITY_NM, np.maximum(-tau, 0.0) / e, 0.0)
        return np.clip(np.stack(u), 0.0, 1.0)

    def demand_by_sign(self, tau_k: Array, tau_h: Array) -> tuple[Array, ...]:
        """Per muscle in data order, the part of its joint's net torque [N m] that must come from it (>= 0): a
        joint's torque ``tau`` is its flexor's where positive, ``max(tau, 0)``, and its extensor's where negative,
        ``max(-tau, 0)`` (for the paper's leg knee flexor, knee extensor, hip flexor, hip extensor).  Needs
        :meth:`pairs` (ValueError saying why otherwise): a set without pairs has no muscle that alone must give a
        joint's torque, and splits the demand over its muscles by least activation instead
        (:func:`fesgait.analysis.muscle_split.split_demand`).

        Parameters
        ----------
        tau_k, tau_h
            Net knee and hip torque the muscles must give [N m], flexion positive (eq. 3).
        """
        pairs = self.pairs()
        if pairs is None:
            raise ValueError("; ".join(self.problems_without_pairs(
                "splitting a joint's torque by its sign", "split it over the muscles by least activation")))
        out: list[Array] = [np.zeros(())] * self.n
        for tau, (flex, ext) in zip((tau_k, tau_h), pairs, strict=True):
            out[flex] = np.maximum(tau, 0.0)
            out[ext] = np.maximum(-tau, 0.0)
        return tuple(out)

    def pair_capacities(self, capacity: Sequence[Array]) -> tuple[Array, Array, Array, Array]:
        """``(knee flexor, knee extensor, hip flexor, hip extensor)`` capacities [N m]; needs :meth:`pairs`."""
        (kf, ke), (hf, he) = self.require_pairs()
        return capacity[kf], capacity[ke], capacity[hf], capacity[he]

    def pair_activations(self, u_kf: Array, u_ke: Array, u_hf: Array, u_he: Array) -> list[Array]:
        """Activations of the pairs (knee flexor, knee extensor, hip flexor, hip extensor) in data order."""
        (kf, ke), (hf, he) = self.require_pairs()
        out: list[Array] = [u_kf] * self.n
        out[kf], out[ke], out[hf], out[he] = u_kf, u_ke, u_hf, u_he
        return out

    def rate_columns(self, w: Sequence[Sequence[Array]], capacity: Sequence[Array], step_s: float,
                     arms: ArmFactors | None = None) -> Array:
        """``h d(phi'') / d(activation)`` ``(n_batch, 2, n)``: rows shank and thigh rate, columns the muscles.

        ``w[r][j]`` is ``W``'s entry of segment r (shank, thigh) and joint j (:data:`JOINTS`) [rad/s^2 per N m];
        column i is ``sum_j ((h W_rj) r_ij) F_i`` over the joints muscle i spans (``r_ij`` from ``arms``, the
        :meth:`arm_factors` at the state, when the set :attr:`reads_lengths`).
        """
        if arms is None and self.reads_lengths:
            raise ValueError(f"muscle set {self.name}: the torque columns need the arm factors at the state")
        cols = [np.stack([sum_in_order([step_s * w[r][JOINTS.index(joint)]
                                        * (arm if arms is None else arms[i][JOINTS.index(joint)]) * capacity[i]
                                        for joint, arm in m.arm]) for r in range(2)])
                for i, m in enumerate(self.muscles)]
        return np.transpose(np.stack(cols), (2, 1, 0))

    def lambdas(self, lambda_1: Array | float, lambda_2: Array | float) -> dict[str, Array | float]:
        """The weight of each cost group (:data:`COST_GROUPS`)."""
        return dict(zip(COST_GROUPS, (lambda_1, lambda_2), strict=True))

    def weights(self, lambda_1: Array | float, lambda_2: Array | float, n_batch: int) -> Array:
        """``(n, n_batch)`` activation weight of each muscle: its cost group's lambda."""
        lam = np.empty((self.n, n_batch))
        by_group = self.lambdas(lambda_1, lambda_2)
        for i, m in enumerate(self.muscles):
            lam[i] = np.asarray(by_group[m.cost_group], float)
        return lam

    def activation_cost(self, u: Array | Sequence[Array], lambda_1: Array | float, lambda_2: Array | float
                        ) -> Array:
        """``sum_g lambda_g sum_{i in g} u_i^2`` (A7's ``lambda_1 (u_1^2 + u_2^2) + lambda_2 (u_3^2 + u_4^2)``)."""
        by_group = self.lambdas(lambda_1, lambda_2)
        return sum_in_order([by_group[g] * sum_in_order([u[i] ** 2 for i in members])
                             for g, members in self.cost_groups()])

    # -- as a file records it ------------------------------------------------------------------------------------
    def describe(self) -> dict[str, Any]:
        """A JSON-ready description of the set, as result files record it (:func:`muscle_set_from`)."""
        return {"name": self.name, "muscles": [m.describe() for m in self.muscles]}


def sum_in_order(terms: Sequence[Any]) -> Array:
    """``terms[0] + terms[1] + ...`` left to right, starting with the first term (not with 0, which would turn a
    sum of -0.0 into +0.0)."""
    total = terms[0]
    for t in terms[1:]:
        total = total + t
    return total


def muscle_set_from(description: Mapping[str, Any]) -> MuscleSet:
    """The set :meth:`MuscleSet.describe` described; ValueError (saying what) for a description that is not one."""
    try:
        muscles = tuple(muscle_from(m) for m in description["muscles"])
        return MuscleSet(muscles, str(description["name"]))
    except (KeyError, TypeError, AttributeError) as exc:
        raise ValueError(f"not a muscle-set description ({exc!r} missing or malformed)") from None


def _single(name: str, label: str, joint: str, sign: float) -> Muscle:
    return Muscle(name, label, ((joint, sign),), joint, joint)


#: The paper's leg: four single-joint equivalent muscles (eqs. 3-9), knee and hip, flexor and extensor each;
#: activation weights lambda_1 on the knee pair, lambda_2 on the hip pair (A7).
PAPER_LEG = MuscleSet((
    _single("knee_flexor", "KF", "knee", 1.0),
    _single("knee_extensor", "KE", "knee", -1.0),
    _single("hip_flexor", "HF", "hip", 1.0),
    _single("hip_extensor", "HE", "hip", -1.0),
), "paper-leg")


#: Moment arms of the biarticular thigh muscles [m] against the joint angle [rad], flexion positive, from the
#: OpenSim gait2392 family (Delp et al. 1990) over the walking range, as quoted in ``docs/muscles.md`` (not
#: re-derived from the model's muscle paths): rectus femoris on the knee 5.0 cm at full extension falling to
#: 2.7 cm at 70 deg of flexion (a straight line; the 70 deg, the top of the walking range, assumed), on the hip
#: 2.9-5.4 cm (the middle, 4.15 cm, held); hamstrings on
#: the knee 3.2-4.0 cm (3.6 cm held), on the hip 3.3-5.7 cm (4.5 cm held).
RECTUS_FEMORIS_ARMS_M: tuple[tuple[str, tuple[float, ...]], ...] = (("knee", (-0.050, 0.0188)), ("hip", (0.0415,)))
HAMSTRINGS_ARMS_M: tuple[tuple[str, tuple[float, ...]], ...] = (("knee", (0.036,)), ("hip", (-0.045,)))


def _biarticular(name: str, label: str, arms_m: tuple[tuple[str, tuple[float, ...]], ...]) -> Muscle:
    """A thigh muscle of hip and knee whose capacity law reads the knee (its c row is a share of the knee pair's)
    and whose activation the knee's lambda weighs; ``arm`` holds the moment-arm ratio at every joint at 0."""
    r = dict(arms_m)
    knee0 = r["knee"][0]
    arm = (("knee", 1.0 if knee0 > 0 else -1.0), ("hip", r["hip"][0] / abs(knee0)))
    return Muscle(name, label, arm, "knee", "knee", arms_m)


#: The six-muscle leg: the paper's four equivalent muscles (now the single-joint remainder: biceps femoris short
#: head, vasti, iliopsoas, gluteus maximus and adductor magnus) and the biarticular hamstrings (hip extension and
#: knee flexion) and rectus femoris (hip flexion and knee extension); ``docs/muscles.md``.
SIX_MUSCLE_LEG = MuscleSet((
    *PAPER_LEG.muscles,
    _biarticular("hamstrings", "HAM", HAMSTRINGS_ARMS_M),
    _biarticular("rectus_femoris", "RF", RECTUS_FEMORIS_ARMS_M),
), "six-muscle-leg")


#: The sets fesgait ships, by name.
BUILT_IN_SETS: dict[str, MuscleSet] = {PAPER_LEG.name: PAPER_LEG, SIX_MUSCLE_LEG.name: SIX_MUSCLE_LEG}


def built_in_set(name: str) -> MuscleSet:
    """The built-in set called ``name``; KeyError naming the choices if there is none."""
    try:
        return BUILT_IN_SETS[name]
    except KeyError:
        raise KeyError(f"{name!r} is not a built-in muscle set; expected one of {', '.join(BUILT_IN_SETS)}"
                       ) from None


def label_of(name: str) -> str:
    """The short label of a muscle of a built-in set (``KF`` for ``knee_flexor``), else its name."""
    for muscles in BUILT_IN_SETS.values():
        if name in muscles:
            return muscles.labels[muscles.index(name)]
    return name
