"""Every result type of jacserve by name: each matrix or 6-vector travels with its conventions.

Each result is a frozen dataclass whose field names are the JSON field names of the CLI's
``--json`` and of the HTTP service; :meth:`to_dict` gives that JSON form (NumPy arrays become
lists, infinities ``null``), and the service's OpenAPI schema is generated from these same
definitions (:mod:`jacserve.service.schemas`). Array fields say their shape in their type:
:data:`Vector` (a list of numbers) or :data:`Matrix` (a list of lists); optional extras whose
metadata says ``omit_none`` are left out of the JSON when unset (``crosscheck``, ``wrench_given``).

What every result is (``Result``, :func:`jsonable`) is :mod:`jacserve.core.result_base`; the result
types of the analyses, the checks and ``analyze`` are defined here; those of scans, sweeps,
regressions, snapshots and model diffs in :mod:`jacserve.core.report_results`, imported on their
first use by name here (``results.ScanResult``), so that a command at one configuration does not
define them at start-up.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .result_base import OMIT_NONE, Matrix, Result, Shown, Vector, jsonable

_Result = Result  # the base, by the name the definitions below (and older code) give it

#: Every result type by name; those marked are :mod:`jacserve.core.report_results`'s (:func:`__getattr__`).
__all__ = [
    "OMIT_NONE",
    "AccelerationResult",
    "AnalyzeResult",
    "Audit",
    "CapacityResult",
    "CheckReport",
    "ClosestToSingular",  # noqa: F822 (report_results, on first use)
    "CrosscheckSection",
    "Direction",
    "Ellipsoid",
    "FrameDiff",  # noqa: F822 (report_results, on first use)
    "InverseAccelerationResult",
    "InverseStaticsResult",
    "InverseVelocityResult",
    "JacobianDotResult",
    "JacobianResult",
    "JointChange",  # noqa: F822 (report_results, on first use)
    "LinkForce",
    "LinkVelocity",
    "Matrix",
    "Measures",
    "ModelChanges",  # noqa: F822 (report_results, on first use)
    "ModelDiffResult",  # noqa: F822 (report_results, on first use)
    "NearestSingular",
    "Quantity",
    "RegressCheck",  # noqa: F822 (report_results, on first use)
    "RegressReport",  # noqa: F822 (report_results, on first use)
    "Residual",
    "Result",
    "ScanResult",  # noqa: F822 (report_results, on first use)
    "SecondOrder",
    "SingularPoint",  # noqa: F822 (report_results, on first use)
    "SingularityResult",
    "SnapshotResult",  # noqa: F822 (report_results, on first use)
    "StaticsResult",
    "StaticsSection",
    "SweepSummary",  # noqa: F822 (report_results, on first use)
    "TransformResult",
    "Vector",
    "VelocityResult",
    "WorkspaceDiff",  # noqa: F822 (report_results, on first use)
    "WrenchGiven",
    "jsonable",
]


@dataclass(frozen=True, eq=False, repr=False)
class JacobianResult(_Result):
    """A Jacobian with its conventions.

    Attributes:
        matrix: ``(m, n)`` array; row i is the twist component ``rows[i]`` per unit rate of each joint.
        rows: row labels (``vx`` … ``wz``) in the order of ``matrix``'s rows.
        joints: column labels, the model's joint order.
        form: ``conventional``, ``screw`` or ``body``.
        frame: the end-effector frame {n}.
        expressed_in: the frame whose axes the rows are expressed in.
        reference_point: the point whose linear velocity the v rows give.
        q: the configuration [rad or m], one value per joint.
        model: the model's name.
        point: for a point Jacobian (``--point``), the point's coordinates in ``frame`` [m].
        orientation: for the analytical form, the representation whose rates the angular rows give
            (``rpy``, ``quaternion`` or ``exponential``).
    """

    matrix: Matrix
    rows: tuple[str, ...]
    joints: tuple[str, ...]
    form: str
    frame: str
    expressed_in: str
    reference_point: str
    q: Vector
    model: str = ""
    crosscheck: Quantity | None = field(default=None, metadata=OMIT_NONE)
    point: Vector | None = field(default=None, metadata=OMIT_NONE)
    orientation: str | None = field(default=None, metadata=OMIT_NONE)


@dataclass(frozen=True, eq=False, repr=False)
class LinkVelocity(_Result):
    """One link's velocity: origin linear velocity ``v`` [m/s] and angular velocity ``w`` [rad/s].

    ``v``/``w`` are expressed in the link's own frame (Craig's ``^i v_i``, ``^i w_i``);
    ``v_base``/``w_base`` are the same vectors in the base frame's axes.
    """

    name: str
    v: Vector
    w: Vector
    v_base: Vector
    w_base: Vector
    expressed_in: str


@dataclass(frozen=True, eq=False, repr=False)
class VelocityResult(_Result):
    """The direct velocity problem: the end-effector twist ``J q̇`` and every link's velocity."""

    twist: Vector
    rows: tuple[str, ...]
    form: str
    frame: str
    expressed_in: str
    reference_point: str
    q: Vector
    qdot: Vector
    joints: tuple[str, ...]
    links: tuple[LinkVelocity, ...] = field(default=())
    model: str = ""
    crosscheck: Quantity | None = field(default=None, metadata=OMIT_NONE)


@dataclass(frozen=True, eq=False, repr=False)
class LinkForce(_Result):
    """The wrench link i-1 exerts on link i across joint i (Craig's ``f_i``, ``n_i``).

    ``f`` [N] and ``n`` [N·m] (moment about the link frame's origin) are in the link's own
    frame; ``f_base``/``n_base`` the same vectors in base axes. ``tau`` is the joint's share:
    ``n · z`` for a revolute joint [N·m], ``f · z`` for a prismatic one [N].
    """

    name: str
    joint: str
    f: Vector
    n: Vector
    f_base: Vector
    n_base: Vector
    tau: float


@dataclass(frozen=True, eq=False, repr=False)
class StaticsResult(_Result):
    """Static joint torques ``tau = J^T F`` balancing a tip wrench (gravity excluded).

    Attributes:
        tau: joint torques [N·m] (revolute) and forces [N] (prismatic), in ``joints`` order.
        wrench: the wrench as given, components labelled by ``wrench_labels``.
        pairing: ``conventional`` (``[f; n]``, moment about the frame origin, in base axes) or
            ``screw`` (``[m_o; f]``, moment about the base origin).
        links: the inward link-by-link trace.
        gravity_tau: generalized gravity torques, reported apart, when asked for.
        gravity_vector: the gravity acceleration ``gravity_tau`` is for [m/s², base axes], when asked for.
    """

    tau: Vector
    joints: tuple[str, ...]
    wrench: Vector
    wrench_labels: tuple[str, ...]
    pairing: str
    frame: str
    expressed_in: str
    moment_about: str
    q: Vector
    links: tuple[LinkForce, ...] = field(default=())
    gravity_tau: Vector | None = None
    model: str = ""
    wrench_given: WrenchGiven | None = field(default=None, metadata=OMIT_NONE)
    crosscheck: Quantity | None = field(default=None, metadata=OMIT_NONE)
    gravity_vector: Vector | None = field(default=None, metadata=OMIT_NONE)


@dataclass(frozen=True, eq=False, repr=False)
class InverseVelocityResult(_Result):
    """The inverse velocity problem: joint rates ``q̇`` for a commanded twist.

    Attributes:
        qdot: joint rates [rad/s or m/s], in ``joints`` order.
        twist: the commanded twist (selected ``rows`` of ``form``).
        residual: ``twist - J q̇``; ``residual_norm`` its norm.
        unreachable: the part of the twist outside the range of J (cannot be produced at this q).
        method: how q̇ was computed, with the damping when damped least squares was used.
        case: ``iso-constrained``, ``redundant`` or ``deficient``.
        null_space: joint motions that move nothing (basis vectors, labelled by ``joints``).
        amplification: ``|q̇| / |twist|`` for this command; ``max_amplification`` is ``1/sigma_min``
            (``inf`` where J is rank deficient, as ``condition_number``; ``null`` in the JSON).
        secondary_objective: what the secondary motion pursues when it is not a given joint motion:
            ``manipulability`` (``gain · ∂w/∂q``, climbing the manipulability of the task rows).
    """

    qdot: Vector
    joints: tuple[str, ...]
    twist: Vector
    rows: tuple[str, ...]
    residual: Vector
    residual_norm: float
    unreachable: Vector
    method: str
    case: str
    condition_number: float
    singular_values: Vector
    rank: int
    damping: float
    amplification: float
    max_amplification: float
    null_space: Matrix
    secondary: Vector | None
    form: str
    frame: str
    expressed_in: str
    reference_point: str
    q: Vector
    notes: tuple[str, ...] = field(default=())
    model: str = ""
    secondary_objective: str | None = field(default=None, metadata=OMIT_NONE)
    #: The joints that can move ``frame`` (its chain; all of them on a serial arm): the n of ``case``.
    moving_joints: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False, repr=False)
class InverseStaticsResult(_Result):
    """Which tip wrench a joint torque vector balances: least squares ``J^T F = tau``.

    Attributes:
        wrench: the (minimum-norm) balancing wrench, components ``wrench_labels`` (conventional
            pairing: force then moment about the frame origin, base axes).
        unbalanced_tau: ``tau - J^T F``: the torques no tip wrench can balance (non-zero when J^T is
            not onto, e.g. a redundant arm); ``unbalanced_norm`` its norm.
        structural_wrenches: wrench directions that need no joint torque (borne by the structure;
            the lost directions at a singularity).
    """

    wrench: Vector
    wrench_labels: tuple[str, ...]
    tau: Vector
    joints: tuple[str, ...]
    unbalanced_tau: Vector
    unbalanced_norm: float
    rank: int
    case: str
    structural_wrenches: Matrix
    frame: str
    expressed_in: str
    moment_about: str
    q: Vector
    model: str = ""

    @property
    def task_rows(self) -> tuple[str, ...]:
        """The twist rows that pair with the selected wrench components (fx <-> vx, nz <-> wz).

        (Its task rows: what the warnings judge.)
        """
        return _twist_rows(self.wrench_labels)


def _twist_rows(labels) -> tuple[str, ...]:
    """The conventional twist rows that pair with wrench or force labels (power: twistᵀ·wrench)."""
    return tuple(_TWIST_OF_WRENCH[label] for label in labels)


_TWIST_OF_WRENCH = {"fx": "vx", "fy": "vy", "fz": "vz", "nx": "wx", "ny": "wy", "nz": "wz"}


@dataclass(frozen=True, eq=False, repr=False)
class WrenchGiven(_Result):
    """A wrench as the user gave it, before it was moved to the end-effector frame.

    Attributes:
        wrench: ``[f; n]`` [N, N·m] as given.
        at_frame: the frame it was given at (its axes, moment about its origin), or ``None``.
        point: the point of the end-effector frame the force acts at [m], or ``None``.
    """

    wrench: Vector
    at_frame: str | None
    point: Vector | None


# ---------------------------------------------------------------------------------------- singularity
@dataclass(frozen=True, eq=False, repr=False)
class Direction(_Result):
    """A labelled unit direction: a task direction (``labels`` = rows) or a joint motion (joints)."""

    vector: Vector
    labels: tuple[str, ...]
    sigma: float
    text: str

    @property
    def components(self) -> dict[str, float]:
        """The direction as a labelled vector, ``{"vx": 0.96, "vy": 0.30, ...}`` (every label)."""
        return {name: float(x) for name, x in zip(self.labels, self.vector)}


@dataclass(frozen=True, eq=False, repr=False)
class Ellipsoid(_Result):
    """Principal axes (unit vectors, one per row of ``axes``) and semi-axis lengths (``null``: infinite)."""

    rows: tuple[str, ...]
    axes: Matrix
    lengths: Vector


@dataclass(frozen=True, eq=False, repr=False)
class Measures(_Result):
    """SVD measures of a block of rows (all rows, translation rows or rotation rows)."""

    rows: tuple[str, ...]
    singular_values: Vector
    rank: int
    manipulability: float
    condition_number: float
    inverse_condition: float
    velocity_ellipsoid: Ellipsoid
    force_ellipsoid: Ellipsoid


@dataclass(frozen=True, eq=False, repr=False)
class SecondOrder(_Result):
    """The second-order test along one lost direction: eigenvalues of ``N^T H_u N`` and the verdict.

    ``verdict`` is ``semidefinite`` (one-sided: boundary), ``indefinite`` or ``zero`` (interior).
    The eigenvalues are of the scaled task (dimensionless, see :mod:`jacserve.core.numerics`).
    """

    direction: str
    eigenvalues: Vector
    verdict: str


@dataclass(frozen=True, eq=False, repr=False)
class SingularityResult(_Result):
    """The singularity report (definitions in :mod:`jacserve.analysis.singularity`).

    ``singular_values``, ``det``, ``manipulability`` and ``condition_number`` are those of the
    Jacobian itself (its own units); ``condition_number`` is ``inf`` wherever J is rank deficient
    (``rank`` below its size), ``null`` in the JSON, whatever round-off σ_min holds; ``rank``
    counts the ``scaled_singular_values`` (of the dimensionless ``J_s``,
    :mod:`jacserve.core.numerics`, with ``length_scale`` L [m]) above ``tolerance``.
    ``manipulability_gradient`` (when asked for) is ``∂w/∂q``, one entry per joint of
    ``joints`` [w per rad or m], analytic (:mod:`jacserve.analysis.manipulability`); ``null``
    entries at a singularity, where w is not differentiable.
    """

    rank: int
    singular: bool
    kind: str | None
    singular_values: Vector
    det: float | None
    manipulability: float
    condition_number: float
    inverse_condition: float
    case: str
    tolerance: float
    rows: tuple[str, ...]
    joints: tuple[str, ...]
    frame: str
    expressed_in: str
    q: Vector
    form: str = "conventional"
    reference_point: str = ""
    lost_directions: tuple[Direction, ...] = ()
    null_motions: tuple[Direction, ...] = ()
    second_order: tuple[SecondOrder, ...] = ()
    collinear_axes: tuple[tuple[str, str], ...] = ()
    parallel_axes: tuple[tuple[str, str], ...] = ()
    translation: Measures | None = None
    rotation: Measures | None = None
    velocity_ellipsoid: Ellipsoid | None = None
    force_ellipsoid: Ellipsoid | None = None
    kind_method: str = "second-order change of u_lost·x(q) along the null-space motions"
    notes: tuple[str, ...] = field(default=())
    model: str = ""
    length_scale: float = 1.0
    scaled_singular_values: Vector | None = None
    manipulability_gradient: Vector | None = field(default=None, metadata=OMIT_NONE)
    #: ``wrist``, ``elbow`` or ``shoulder`` (see :func:`jacserve.analysis.singularity.location`), or
    #: ``None`` (not singular, or no such name applies).
    location: str | None = None
    #: The smallest set of joints whose axes (Jacobian columns) are dependent here and not at every q.
    dependent_joints: tuple[str, ...] = ()
    #: The joints that can move ``frame`` (its chain; all of them on a serial arm): the n of ``case``.
    moving_joints: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False, repr=False)
class NearestSingular(_Result):
    """The nearest singular configuration along one joint alone (the others at q).

    ``at`` [rad or m] is the joint's value there, ``distance`` its signed distance from q;
    all ``None`` when the joint's range holds no singular configuration.
    """

    joint: str
    distance: float | None
    at: float | None
    sigma_min: float | None
    kind: str | None


# ---------------------------------------------------------------------------------------- force capacity
@dataclass(frozen=True, eq=False, repr=False)
class CapacityResult(_Result):
    """The force capacity of the tip from the URDF effort limits (:mod:`jacserve.analysis.capacity`).

    A pure force ``f`` [N] at the origin of ``frame`` (no moment), base axes, needs ``tau = J_vᵀ f``;
    the arm can hold it while ``|tau_i| <= effort_limits_i`` for every joint.

    Attributes:
        max_force: the largest pure force along ``direction`` [N] (``null``: unbounded, the
            structure bears it); ``s = min_i tau_max_i / |(J_vᵀ d)_i|``.
        limiting_joint: the joint whose effort limit sets ``max_force`` (``null`` when unbounded).
        direction: the unit direction ``d`` (base axes, ``fx, fy, fz``) of ``max_force``.
        along: ``given`` (the direction asked for) or ``weakest`` (none was given: the direction in
            the force components where the arm is weakest, so ``max_force`` is the force it can
            exert in every direction of them).
        tau_at_max: the joint torques [N·m | N] at ``max_force`` along ``direction``.
        force_labels: the force components of the polytope and the ellipsoid (the linear task rows:
            ``fx fy`` for a planar arm).
        polytope_vertices: the vertices [N] of the force polytope ``{f : |J_vᵀ f| <= tau_max}`` in
            ``force_labels``, one per row (a planar arm's in counter-clockwise order); ``null`` when
            it is unbounded (a singular configuration: the structure bears some forces).
        ellipsoid: the effort-weighted force ellipsoid ``{f : |W⁻¹ J_vᵀ f| <= 1}``, ``W = diag(tau_max)``
            (inscribed in the polytope), semi-axes [N].
        effort_limits: ``tau_max`` per joint [N·m | N], from the URDF ``<limit effort>``.
        reference_point: where the force acts (``origin of <frame>``).
    """

    max_force: float
    limiting_joint: str | None
    direction: Vector
    along: str
    tau_at_max: Vector
    force_labels: tuple[str, ...]
    polytope_vertices: Matrix | None
    ellipsoid: Ellipsoid
    effort_limits: Vector
    joints: tuple[str, ...]
    frame: str
    expressed_in: str
    q: Vector
    notes: tuple[str, ...] = field(default=())
    model: str = ""
    crosscheck: Quantity | None = field(default=None, metadata=OMIT_NONE)
    #: Where the pure force acts: the origin of ``frame`` (the statics pairing's reference point).
    reference_point: str = ""

    @property
    def task_rows(self) -> tuple[str, ...]:
        """The twist rows that pair with the force components (``fx`` <-> ``vx``): its task rows."""
        return _twist_rows(self.force_labels)


# ---------------------------------------------------------------------------------------- transform
@dataclass(frozen=True, eq=False, repr=False)
class TransformResult(_Result):
    """A 6×6 twist or wrench transform of a pose ``T_a_b`` (frame b's vector into frame a's).

    Attributes:
        pose: ``{"matrix": 4×4, "xyz": [m], "rpy": URDF roll-pitch-yaw [rad]}`` of b in a.
        order: ``linear-first`` or ``angular-first``.
        kind: ``twist`` or ``wrench``.
        rows: the component labels of ``matrix``'s rows and columns.
        matrix: ``X`` with ``twist_a = X twist_b`` (or ``wrench_a = X wrench_b``).
        input, result: the vector given and ``X @ input``, when one was given.
    """

    pose: dict
    order: str
    kind: str
    rows: tuple[str, ...]
    matrix: Matrix
    input: Vector | None = field(default=None, metadata=OMIT_NONE)
    result: Vector | None = field(default=None, metadata=OMIT_NONE)


# ---------------------------------------------------------------------------------------- cross-check
@dataclass
class Quantity:
    """One compared quantity: the largest error seen, against its (scaled) tolerance."""

    name: str
    compared: str
    tolerance: float
    max_abs_error: float = 0.0
    max_scaled_error: float = 0.0

    def add(self, actual, reference, scale: float = 1.0) -> None:
        """Fold in one comparison: ``|actual - reference|`` scaled by ``max(1, |reference|, scale)``.

        ``scale`` is the comparison's own magnitude where its round-off outgrows ``|reference|``
        (a finite difference at a large q: :func:`jacserve.core.numerics.fd_scale`). A NaN
        error stays NaN (and never passes).
        """
        actual, reference = np.asarray(actual, dtype=float), np.asarray(reference, dtype=float)
        err = float(np.max(np.abs(actual - reference))) if actual.size else 0.0
        scale = max(1.0, float(scale), float(np.max(np.abs(reference))) if reference.size else 1.0)
        if err != err:  # NaN: kept from here on (max(nan, x) is nan, max(x, nan) would drop it)
            self.max_abs_error = self.max_scaled_error = err
        self.max_abs_error = max(self.max_abs_error, err)
        self.max_scaled_error = max(self.max_scaled_error, err / scale)

    def __getitem__(self, name: str) -> Any:
        """Field access by name (``quantity["max_abs_error"]``), as for its JSON form."""
        return self.to_dict()[name]

    @property
    def passed(self) -> bool:
        """Whether every comparison was within tolerance (NaN never passes)."""
        return bool(self.max_scaled_error <= self.tolerance)

    def to_dict(self) -> dict:
        """JSON form."""
        return {
            "name": self.name,
            "compared": self.compared,
            "max_abs_error": self.max_abs_error,
            "max_scaled_error": self.max_scaled_error,
            "tolerance": self.tolerance,
            "passed": self.passed,
        }


@dataclass
class CheckReport(Shown):
    """The outcome of a cross-check of one model (:func:`jacserve.verify.crosscheck.check`)."""

    model: str
    frames: tuple[str, ...]
    samples: int
    seed: int
    quantities: list[Quantity] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        """All quantities within tolerance."""
        return all(q.passed for q in self.quantities)

    def to_dict(self) -> dict:
        """JSON form: ``passed``, ``max_abs_error`` and ``tolerance`` per quantity, the details."""
        return {
            "model": self.model,
            "frames": list(self.frames),
            "samples": self.samples,
            "seed": self.seed,
            "passed": self.passed,
            "max_abs_error": {q.name: q.max_abs_error for q in self.quantities},
            "tolerance": {q.name: q.tolerance for q in self.quantities},
            "quantities": [q.to_dict() for q in self.quantities],
            "warnings": list(self.warnings),
        }


# ---------------------------------------------------------------------------------------- analyze
@dataclass(frozen=True, eq=False, repr=False)
class Audit(_Result):
    """The model audit of an analysis: structure, the chain to the frame, rows, anything unusual.

    Attributes:
        joints: each joint's JSON description (name, type, axis, limits, parent, child, mimics).
        fixed_frames: the fixed joints kept as frames (``joint``, ``parent``, ``child``).
        mimic_joints: the mimic joints (``name``, ``mimics``, ``multiplier``, ``offset``).
        chain: links from the base to the frame's link.
        task_rows: the rows the singularity analysis used; ``active_rows`` the rows the arm moves.
        unusual: notes on anything a careful reader should know (normalised axes, locks, limits).
    """

    joints: tuple[dict, ...]
    fixed_frames: tuple[dict, ...]
    mimic_joints: tuple[dict, ...]
    chain: tuple[str, ...]
    n: int
    base_frame: str
    frame: str
    task_rows: tuple[str, ...]
    active_rows: tuple[str, ...]
    unusual: tuple[str, ...]
    #: The joints that can move ``frame`` (on a tree, its branch): the n of the m-vs-n case.
    moving_joints: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False, repr=False)
class StaticsSection(_Result):
    """Statics in an analysis: the given wrench's result, or unit tip forces along the base axes.

    ``unit_forces`` maps ``fx``/``fy``/``fz`` to ``{"tau": τ for a 1 N force, "wrench": F}``;
    ``gravity_tau`` is the generalized gravity torque g(q) [N·m or N] (the torque that holds the arm
    still against gravity is +g(q)), reported apart, never added into τ.
    """

    wrench: StaticsResult | None
    unit_forces: dict | None
    joints: tuple[str, ...]
    gravity_tau: Vector | None = field(default=None, metadata=OMIT_NONE)


@dataclass(frozen=True, eq=False, repr=False)
class Residual(_Result):
    """The native residual of one result of an analysis: ``of`` names the result."""

    of: str
    name: str
    compared: str
    max_abs_error: float
    max_scaled_error: float
    tolerance: float
    passed: bool


@dataclass(frozen=True, eq=False, repr=False)
class CrosscheckSection(_Result):
    """The analysis's cross-check: each result's native residual and a short check of the model."""

    results: tuple[Residual, ...]
    check: dict
    passed: bool


@dataclass(frozen=True, eq=False, repr=False)
class AnalyzeResult(_Result):
    """Everything at one configuration (:func:`jacserve.analysis.analyze.analyze`), typed.

    ``jacobians`` maps each form to its :class:`JacobianResult`; ``velocity`` is ``None`` without
    joint rates; ``report`` is the HTML report's path when one was written; ``end_effector`` is the
    pose ``T_0_n`` of the frame: ``{"xyz": p_0_n [m], "rpy": URDF roll-pitch-yaw [rad], "matrix": 4×4}``.
    """

    model: str
    q: Vector
    frame: str
    audit: Audit
    jacobians: dict[str, JacobianResult]
    singularity: SingularityResult
    nearest_singular: tuple[NearestSingular, ...]
    velocity: VelocityResult | None
    statics: StaticsSection
    crosscheck: CrosscheckSection
    report: str | None = field(default=None, metadata=OMIT_NONE)
    end_effector: dict | None = field(default=None, metadata=OMIT_NONE)


# ---------------------------------------------------------------------------------------- second order
@dataclass(frozen=True, eq=False, repr=False)
class JacobianDotResult(_Result):
    """The time derivative ``J̇ = d/dt J_form(q + t q̇)`` at t = 0 of a Jacobian, with its conventions.

    Attributes:
        matrix: ``(m, n)`` array J̇ [the units of J per second]; row i is the rate of row ``rows[i]``.
        rows: row labels, as for the Jacobian of the same form.
        joints: column labels, the model's joint order.
        form: ``conventional``, ``screw``, ``body`` or ``analytical``.
        frame: the end-effector frame {n} (for a point Jacobian, the link the point is fixed on).
        expressed_in: the frame whose axes the rows are expressed in.
        reference_point: the point whose linear velocity the v rows give.
        q: the configuration [rad or m]; qdot: the joint rates [rad/s or m/s] J̇ is taken along.
        model: the model's name.
        point: for a point Jacobian, the point's coordinates in ``frame`` [m].
        orientation: for the analytical form, the representation (``rpy``, ``quaternion``, ``exponential``).
    """

    matrix: Matrix
    rows: tuple[str, ...]
    joints: tuple[str, ...]
    form: str
    frame: str
    expressed_in: str
    reference_point: str
    q: Vector
    qdot: Vector
    model: str = ""
    point: Vector | None = field(default=None, metadata=OMIT_NONE)
    orientation: str | None = field(default=None, metadata=OMIT_NONE)


@dataclass(frozen=True, eq=False, repr=False)
class AccelerationResult(_Result):
    """The end-effector acceleration ``[a; α] = J q̈ + J̇ q̇`` (conventional form).

    Attributes:
        acceleration: ``a`` [m/s²], the classical (second time derivative) acceleration of the
            reference point, and ``α`` [rad/s²], the angular acceleration; components ``rows``.
        rows: labels ``ax ay az alphax alphay alphaz`` (or the selected ones).
        bias: the velocity-product part ``J̇ q̇`` (the acceleration at ``q̈ = 0``), same rows; in a
            frame {k} other than the base it is ``R_k_0 J̇_0 q̇``, the base's bias re-expressed.
        frame: the end-effector frame {n}; expressed_in: the frame whose axes the rows use.
        reference_point: the point whose acceleration ``a`` is.
        q, qdot, qddot: the configuration [rad or m], joint rates [/s] and accelerations [/s²].
        point: for a point on ``frame``, its coordinates there [m].
    """

    acceleration: Vector
    rows: tuple[str, ...]
    bias: Vector
    joints: tuple[str, ...]
    frame: str
    expressed_in: str
    reference_point: str
    q: Vector
    qdot: Vector
    qddot: Vector
    model: str = ""
    #: The Jacobian form the rows follow: always ``conventional`` (``[a; α]``, linear first, {0} axes or
    #: ``expressed_in``, the classical acceleration of ``reference_point``).
    form: str = "conventional"
    point: Vector | None = field(default=None, metadata=OMIT_NONE)


@dataclass(frozen=True, eq=False, repr=False)
class InverseAccelerationResult(_Result):
    """Joint accelerations ``q̈`` for a commanded ``[a; α]``: ``J q̈ = [a; α] - J̇ q̇``, by the m-vs-n case.

    Attributes:
        qddot: joint accelerations [rad/s² or m/s²], in ``joints`` order.
        acceleration: the commanded acceleration (components ``rows``).
        bias: ``J̇ q̇`` in the same rows (the part of the acceleration the joint rates already give).
        residual: ``acceleration - (J q̈ + J̇ q̇)``; ``residual_norm`` its norm.
        method, case, rank, condition_number, damping, null_space, notes: as for inverse velocity
            (the same solver on ``J`` of the selected rows).
        point: for a point on ``frame``, its coordinates there [m] (``a`` is that point's).
    """

    qddot: Vector
    joints: tuple[str, ...]
    acceleration: Vector
    rows: tuple[str, ...]
    bias: Vector
    residual: Vector
    residual_norm: float
    method: str
    case: str
    rank: int
    condition_number: float
    damping: float
    null_space: Matrix
    frame: str
    expressed_in: str
    reference_point: str
    q: Vector
    qdot: Vector
    notes: tuple[str, ...] = field(default=())
    model: str = ""
    #: The Jacobian form the rows follow: always ``conventional`` (``[a; α]``, linear first, {0} axes or
    #: ``expressed_in``, the classical acceleration of ``reference_point``).
    form: str = "conventional"
    point: Vector | None = field(default=None, metadata=OMIT_NONE)


#: The result types of :mod:`jacserve.core.report_results`, imported on their first use here.
_REPORT_TYPES = frozenset(
    {
        "ClosestToSingular",
        "FrameDiff",
        "JointChange",
        "ModelChanges",
        "ModelDiffResult",
        "RegressCheck",
        "RegressReport",
        "ScanResult",
        "SingularPoint",
        "SnapshotResult",
        "SweepSummary",
        "WorkspaceDiff",
    }
)


def __getattr__(name: str) -> Any:
    """A result type of :mod:`jacserve.core.report_results`, imported on first use (PEP 562)."""
    if name not in _REPORT_TYPES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from . import report_results

    globals().update({n: getattr(report_results, n) for n in _REPORT_TYPES})
    return globals()[name]


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
