"""The result types of the commands over many configurations or models: scans, sweeps, regressions, diffs.

The singularity scan (:class:`ScanResult` of :class:`SingularPoint`), the sweep's summary
(:class:`SweepSummary`, :class:`ClosestToSingular`), regression checks and snapshots
(:class:`RegressReport` of :class:`RegressCheck`, :class:`SnapshotResult`, :class:`ModelChanges` of
:class:`JointChange`) and model diffs (:class:`ModelDiffResult`, :class:`FrameDiff`,
:class:`WorkspaceDiff`): frozen dataclasses on :class:`~jacserve.core.result_base.Result`, as every
result. :mod:`jacserve.core.results` names them too (``results.ScanResult``) and imports this module
on the first such use: a command at one configuration never builds these types, and defining them
(the dataclass decorator compiles each one's methods) is a part of every start-up it need not pay.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .result_base import OMIT_NONE, Result, Vector

__all__ = [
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
]


# ---------------------------------------------------------------------------------------- singularity scan
@dataclass(frozen=True, eq=False, repr=False)
class SingularPoint(Result):
    """One singular configuration found by a scan, refined and classified.

    Attributes:
        q: the refined configuration [rad or m].
        sigma_min: the smallest scaled singular value there (dimensionless).
        iterations: Newton steps the refinement took.
        kind: ``boundary`` or ``interior``.
        lost_direction, null_motion: the first lost task direction and joint motion, in words.
        collinear_axes: pairs of joints whose axes are collinear there.
        location: ``wrist``, ``elbow`` or ``shoulder`` (``None``: no such name applies).
        dependent_joints: the smallest set of joints whose axes are dependent there.
        lost_direction_vector: the lost task direction as a labelled vector ``{"vx": …, …}``.
        null_motion_vector: the joint motion as a labelled vector ``{"joint1": …, …}`` [unit norm].
    """

    q: Vector
    sigma_min: float
    iterations: int
    kind: str | None
    lost_direction: str
    null_motion: str
    collinear_axes: tuple[tuple[str, str], ...]
    location: str | None = None
    dependent_joints: tuple[str, ...] = ()
    lost_direction_vector: dict | None = None
    null_motion_vector: dict | None = None


@dataclass(frozen=True, eq=False, repr=False)
class ScanResult(Result):
    """Singular configurations found by a scan, refined and classified.

    Attributes:
        mode: ``grid`` (two joints swept, the others held at ``q``) or ``samples`` (random q).
        points: one record per distinct singular configuration.
        grid: for a grid scan, the swept joints and values and where manipulability is smallest;
            the full fields (``sigma_min``, ``manipulability``, ``det``) are kept on the object,
            not in JSON.
    """

    mode: str
    frame: str
    rows: tuple[str, ...]
    joints: tuple[str, ...]
    threshold: float
    candidates: int
    points: tuple[SingularPoint, ...]
    grid: dict | None = None
    samples: int = 0
    seed: int = 0
    model: str = ""

    def to_dict(self) -> dict:
        """JSON form (without the full grid fields)."""
        out = super().to_dict()
        if out.get("grid"):
            out["grid"] = {
                k: v for k, v in out["grid"].items() if k not in ("sigma_min", "manipulability", "det")
            }
        return out


# ---------------------------------------------------------------------------------------- sweep
@dataclass(frozen=True, eq=False, repr=False)
class ClosestToSingular(Result):
    """A swept configuration close to singular, refined onto the singularity nearby and classified.

    Attributes:
        index: its flat index in the sweep (the output file's ``index``).
        q: the swept configuration [rad or m]; ``sigma_min`` the smallest scaled singular value there.
        refined_q: the singular configuration refinement reached; ``refined_sigma_min`` its scaled σ_min.
        kind: ``boundary`` or ``interior`` at ``refined_q`` (``None``: not singular there).
        lost_direction: the lost task direction there, in words.
        lost_direction_vector: the same direction as a labelled vector ``{"vx": …, …}``.
        location: ``wrist``, ``elbow`` or ``shoulder`` at ``refined_q`` (``None``: no such name).
    """

    index: int
    q: Vector
    sigma_min: float
    refined_q: Vector
    refined_sigma_min: float
    kind: str | None
    lost_direction: str
    lost_direction_vector: dict | None = None
    location: str | None = None


@dataclass(frozen=True, eq=False, repr=False)
class SweepSummary(Result):
    """A sweep's summary (:func:`jacserve.analysis.sweep.run_sweep`), read back from its parts.

    The measures are of the conventional Jacobian ``[v; w]`` of ``frame``, expressed in
    ``expressed_in``, task ``rows``. ``measures`` maps each measure to ``{"min", "max", "quantiles"}``
    (exact min/max; quantiles exact when ``quantiles_exact``, else from a seeded sample; ``inf``
    where a singular configuration reaches them, e.g. the condition number; ``None`` for a measure
    with no value, NaN everywhere). ``out`` is
    the file written.
    """

    model: str
    frame: str
    form: str
    expressed_in: str
    rows: tuple[str, ...]
    configurations: int
    chunks: int
    chunk: int
    measures: dict
    quantiles_exact: bool
    closest_to_singular: tuple[ClosestToSingular, ...]
    out: str | None = field(default=None, metadata=OMIT_NONE)


# ---------------------------------------------------------------------------------------- regression
@dataclass(frozen=True, eq=False, repr=False)
class JointChange(Result):
    """One field of one joint that differs between model A and model B (:mod:`jacserve.verify.modeldiff`).

    Attributes:
        joint: the joint's name in B (in A for a renamed joint's old name, see ``ModelChanges``).
        field: ``type``, ``axis``, ``origin_xyz``, ``origin_rpy``, ``lower``, ``upper``, ``effort``,
            ``velocity``, ``mimic``, ``parent`` or ``child``.
        a: the value in A (JSON-ready: a number, a string, a list or ``None``).
        b: the value in B.
        delta: how far it moved: ``|Δxyz|`` [m] for ``origin_xyz``, the angle between the two
            [rad] for ``axis`` and ``origin_rpy`` (the origin rotations), ``b - a`` for a limit,
            an effort or a velocity; ``None`` where no number says it (type, mimic, links).
        unit: the unit of ``delta`` (``m``, ``rad``, ``rad or m``, ``N·m or N``, …; empty for none).
    """

    joint: str
    field: str
    a: Any
    b: Any
    delta: float | None = None
    unit: str = ""


@dataclass(frozen=True, eq=False, repr=False)
class ModelChanges(Result):
    """How model B differs from model A, joint by joint (:func:`jacserve.verify.modeldiff.structure_diff`).

    A joint of B is the same joint as one of A when it has the same name, or, *renamed*, when it
    has the same place in the chain (its parent joint is the same), type, axis and origin under a new
    name; the joints of A left over were removed, those of B added.

    Attributes:
        model_a, model_b: the two models' names.
        identical: no joint or frame differs in any field compared.
        joints_added: joints only in B; ``joints_removed``: only in A (every joint, fixed ones too).
        joints_renamed: ``{"from": name in A, "to": name in B}`` per renamed joint.
        joint_changes: the fields that differ in the joints both models have.
        frames_added, frames_removed: the frames (links, joint frames) only in B / only in A.
    """

    model_a: str
    model_b: str
    identical: bool
    joints_added: tuple[str, ...] = ()
    joints_removed: tuple[str, ...] = ()
    joints_renamed: tuple[dict, ...] = ()
    joint_changes: tuple[JointChange, ...] = ()
    frames_added: tuple[str, ...] = ()
    frames_removed: tuple[str, ...] = ()

    @property
    def structural(self) -> bool:
        """Whether joints were added, removed or renamed (the configurations no longer match by name)."""
        return bool(self.joints_added or self.joints_removed or self.joints_renamed)


@dataclass(frozen=True, eq=False, repr=False)
class RegressCheck(Result):
    """One quantity at one frame recomputed against a golden snapshot (:mod:`jacserve.verify.regress`).

    Attributes:
        quantity: the quantity's name (``jacobian``, ``pose``, ``gravity``, …: the ``--tol`` names).
        frame: the frame it is of (``None`` for a quantity of the whole arm: the gravity torques).
        max_error: the worst scaled error over the configurations: ``|now - golden|`` (largest entry;
            for ``position`` the distance) divided by ``max(1, |golden|)`` at that configuration
            (dimensionless; see docs/snapshot-format.md).
        tolerance: the scaled error allowed (dimensionless).
        passed: ``max_error <= tolerance`` (NaN never passes).
        configuration: the index of the configuration where ``max_error`` occurs (into the snapshot's ``q``).
        q: that configuration [rad or m].
        label: its kind: ``seeded``, ``neutral``, ``corner`` or ``singular``.
        max_abs_error: the unscaled error there, in ``unit``.
        unit: the quantity's unit.
        key: the array's key in the snapshot file.
    """

    quantity: str
    frame: str | None
    max_error: float
    tolerance: float
    passed: bool
    configuration: int
    q: Vector
    label: str
    max_abs_error: float = 0.0
    unit: str = ""
    key: str = ""


@dataclass(frozen=True, eq=False, repr=False)
class RegressReport(Result):
    """A golden snapshot recomputed and compared (:func:`jacserve.verify.regress.compare`).

    Attributes:
        passed: every check passed and no joint was added, removed or renamed.
        model: the model compared (its name).
        snapshot: the golden file (its path, or its model's name when it was made in memory).
        checks: one per quantity and frame, in the snapshot's order.
        model_changes: how the model compared differs from the snapshot's (``None``: the snapshot's own).
        versions: ``{"snapshot": {...}, "now": {...}}``: jacserve, Pinocchio, NumPy and Python then and now.
        notes: one-line notes (a frame the model lacks, numbers not compared because the joints differ, …).
    """

    passed: bool
    model: str
    snapshot: str
    checks: tuple[RegressCheck, ...]
    model_changes: ModelChanges | None
    versions: dict
    notes: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False, repr=False)
class SnapshotResult(Result):
    """A golden snapshot written (:func:`jacserve.verify.snapshot.save`): what it holds.

    Attributes:
        path: the file written.
        model: the model's name.
        frames: the frames recorded.
        rows: the task rows of the singular values, manipulability and force capacity.
        configurations: how many configurations, by label (``seeded``, ``neutral``, ``corner``, ``singular``).
        quantities: the quantity keys recorded.
        bytes: the file's size [bytes].
        canonical_sha256: the sha256 of the canonical URDF text.
        seed: the random seed.
    """

    path: str
    model: str
    frames: tuple[str, ...]
    rows: tuple[str, ...]
    configurations: dict
    quantities: tuple[str, ...]
    bytes: int
    canonical_sha256: str
    seed: int


@dataclass(frozen=True, eq=False, repr=False)
class FrameDiff(Result):
    """The largest differences of one frame between two models over a sampled workspace.

    Attributes:
        frame: the frame.
        max_position_error: the largest ``|p_B - p_A|`` of the frame's origin [m].
        position_configuration: the sample where it occurs; ``position_q`` that configuration [rad or m].
        max_rotation_error: the largest angle between the frame's orientations [rad].
        max_jacobian_error: the largest entry of ``|J_B - J_A|`` (conventional, {0}) [m/rad, rad/rad, …].
        jacobian_configuration: the sample where it occurs; ``jacobian_q`` that configuration.
        column_errors: the largest ``|J_B - J_A|`` of each column (joint), over the samples.
        cause: the joint that causes the differences: the changed joint (origin, axis or type)
            nearest the base on the frame's chain; ``None`` when no joint on it changed.
    """

    frame: str
    max_position_error: float
    position_configuration: int
    position_q: Vector
    max_rotation_error: float
    max_jacobian_error: float
    jacobian_configuration: int
    jacobian_q: Vector
    column_errors: Vector
    joints: tuple[str, ...]
    cause: str | None = None


@dataclass(frozen=True, eq=False, repr=False)
class WorkspaceDiff(Result):
    """Two models' poses and Jacobians over one sampled workspace (:mod:`jacserve.verify.modeldiff`).

    Attributes:
        compared: whether they were compared (only when both have the same joint list).
        samples: the configurations sampled, uniform in the union of both models' sampling ranges.
        seed: the random seed.
        frames: one :class:`FrameDiff` per frame both models have (of those asked).
        note: why nothing was compared, or an empty string.
    """

    compared: bool
    samples: int
    seed: int
    frames: tuple[FrameDiff, ...] = ()
    note: str = ""


@dataclass(frozen=True, eq=False, repr=False)
class ModelDiffResult(Result):
    """``jacserve diff A B``: two models joint by joint, then over a sampled workspace.

    Attributes:
        model_a, model_b: the names (or paths) of the two models.
        identical: no joint or frame differs and no sampled pose or Jacobian differs.
        changes: the joint-by-joint differences.
        workspace: the sampled differences (``compared`` false when the joint lists differ).
    """

    model_a: str
    model_b: str
    identical: bool
    changes: ModelChanges
    workspace: WorkspaceDiff
