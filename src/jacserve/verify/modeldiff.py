"""Two models compared: joint by joint, then their poses and Jacobians over a sampled workspace.

:func:`structure_diff` matches the joints of B to those of A (every URDF joint, fixed ones too): by
name, or — *renamed* — by place in the chain (the same parent joint), type, axis and origin under a
new name; A's joints left over were removed, B's added. For each matched pair it lists the fields
that differ with how far they moved: the origin's translation ``|Δxyz|`` [m], the angle between the
origin rotations and between the axes [rad], the limits, effort and velocity ``b - a``, the mimic,
the links.

:func:`workspace_diff` samples configurations uniformly in the union of both models' sampling
ranges (only when both have the same joint list, by position) and reports for each frame both have
the largest position, rotation and Jacobian (conventional, {0}) differences, where they occur, the
largest difference per column, and the joint that causes them: the changed joint (origin, axis or
type) nearest the base on the frame's chain — every pose and Jacobian column past it moves with it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..core.conventions import Form
from ..core.results import FrameDiff, JointChange, ModelChanges, WorkspaceDiff
from ..core.spatial import rpy_to_matrix
from ..kinematics.jacobian import batch_jacobians, batch_poses

if TYPE_CHECKING:  # pragma: no cover
    from ..kinematics.model import KinematicModel
    from ..model.urdf import JointSpec

__all__ = ["KINEMATIC_FIELDS", "SAME_RTOL", "structure_diff", "workspace_diff"]

#: Numbers closer than this [m, rad, or the field's unit] are the same (a URDF's printed digits).
SAME_RTOL = 1e-12
#: The fields whose change moves a frame (the others change limits or forces only).
KINEMATIC_FIELDS = ("type", "axis", "origin_xyz", "origin_rpy", "parent", "mimic")


def _angle(u, v) -> float:
    """The angle between two unit vectors [rad] (atan2 of the cross and dot products: exact near 0)."""
    u, v = np.asarray(u, dtype=float), np.asarray(v, dtype=float)
    return float(np.arctan2(np.linalg.norm(np.cross(u, v)), float(np.dot(u, v))))


def _rotation_angle(rpy_a, rpy_b) -> float:
    """The angle of ``R_a^T R_b`` [rad], from ``|R_a - R_b|_F = 2√2 sin(θ/2)`` (exact for small θ)."""
    d = np.linalg.norm(rpy_to_matrix(rpy_a) - rpy_to_matrix(rpy_b))
    return float(2.0 * np.arcsin(min(1.0, d / (2.0 * np.sqrt(2.0)))))


def _mimic(j: JointSpec):
    return None if j.mimic is None else [j.mimic.joint, j.mimic.multiplier, j.mimic.offset]


def _number_change(name: str, field: str, a, b, unit: str) -> JointChange | None:
    if a is None and b is None:
        return None
    if a is not None and b is not None and abs(b - a) <= SAME_RTOL * max(1.0, abs(a)):
        return None
    delta = None if a is None or b is None else float(b - a)
    return JointChange(name, field, a, b, delta, unit)


def _joint_changes(a: JointSpec, b: JointSpec) -> list[JointChange]:
    """The fields of one matched pair of joints that differ."""
    name, out = b.name, []
    if a.type != b.type:
        out.append(JointChange(name, "type", a.type, b.type))
    if a.type != "fixed" and b.type != "fixed" and (angle := _angle(a.axis, b.axis)) > SAME_RTOL:
        out.append(JointChange(name, "axis", list(a.axis), list(b.axis), angle, "rad"))
    moved = float(np.linalg.norm(np.subtract(b.xyz, a.xyz)))
    if moved > SAME_RTOL:
        out.append(JointChange(name, "origin_xyz", list(a.xyz), list(b.xyz), moved, "m"))
    if (turned := _rotation_angle(a.rpy, b.rpy)) > SAME_RTOL:
        out.append(JointChange(name, "origin_rpy", list(a.rpy), list(b.rpy), turned, "rad"))
    unit = "m" if "prismatic" in (a.type, b.type) else "rad"
    force = "N" if "prismatic" in (a.type, b.type) else "N·m"
    for field, u in (("lower", unit), ("upper", unit), ("effort", force), ("velocity", f"{unit}/s")):
        change = _number_change(name, field, getattr(a, field), getattr(b, field), u)
        if change is not None:
            out.append(change)
    if _mimic(a) != _mimic(b):
        out.append(JointChange(name, "mimic", _mimic(a), _mimic(b)))
    for field in ("parent", "child"):
        if getattr(a, field) != getattr(b, field):
            out.append(JointChange(name, field, getattr(a, field), getattr(b, field)))
    return out


def _parent_joint(joints) -> dict[str, str | None]:
    """Joint name -> the joint whose child link is its parent link (``None`` at the root)."""
    by_child = {j.child: j.name for j in joints}
    return {j.name: by_child.get(j.parent) for j in joints}


def _same_kinematics(a: JointSpec, b: JointSpec) -> bool:
    return (
        a.type == b.type
        and np.allclose(a.axis, b.axis, rtol=0, atol=SAME_RTOL)
        and np.allclose(a.xyz, b.xyz, rtol=0, atol=SAME_RTOL)
        and np.allclose(a.rpy, b.rpy, rtol=0, atol=SAME_RTOL)
    )


def _match(joints_a, joints_b) -> tuple[dict[str, str], list[dict]]:
    """A's joint name -> B's, by name, then renamed ones by parent joint, type, axis and origin."""
    names_b = {j.name for j in joints_b}
    match = {j.name: j.name for j in joints_a if j.name in names_b}
    parent_a, parent_b = _parent_joint(joints_a), _parent_joint(joints_b)
    free_b = [j for j in joints_b if j.name not in match.values()]
    renamed = []
    for ja in joints_a:  # depth-first: a parent is matched before its children
        if ja.name in match:
            continue
        pa = parent_a[ja.name]
        want = None if pa is None else match.get(pa, "\0unmatched")
        for jb in free_b:
            if parent_b[jb.name] == want and _same_kinematics(ja, jb):
                match[ja.name] = jb.name
                renamed.append({"from": ja.name, "to": jb.name})
                free_b.remove(jb)
                break
    return match, renamed


def structure_diff(a: KinematicModel, b: KinematicModel) -> ModelChanges:
    """How model ``b`` differs from model ``a``, joint by joint (module docstring)."""
    joints_a, joints_b = a.urdf.joints, b.urdf.joints
    match, renamed = _match(joints_a, joints_b)
    by_name_b = {j.name: j for j in joints_b}
    changes = [
        c for ja in joints_a if ja.name in match for c in _joint_changes(ja, by_name_b[match[ja.name]])
    ]
    added = tuple(j.name for j in joints_b if j.name not in match.values())
    removed = tuple(j.name for j in joints_a if j.name not in match)
    renamed_names = {r["from"]: r["to"] for r in renamed}
    frames_a, frames_b = set(a.frames), set(b.frames)
    # A renamed joint's frame is renamed with it: not a frame added and one removed.
    frames_added = tuple(f for f in b.frames if f not in frames_a and f not in renamed_names.values())
    frames_removed = tuple(f for f in a.frames if f not in frames_b and f not in renamed_names)
    identical = not (added or removed or renamed or changes or frames_added or frames_removed)
    return ModelChanges(
        model_a=a.name,
        model_b=b.name,
        identical=identical,
        joints_added=added,
        joints_removed=removed,
        joints_renamed=tuple(renamed),
        joint_changes=tuple(changes),
        frames_added=frames_added,
        frames_removed=frames_removed,
    )


def _cause(b: KinematicModel, frame: str, changes: ModelChanges) -> str | None:
    """The changed joint (a kinematic field) nearest the base on ``frame``'s chain in ``b``."""
    moved = {c.joint for c in changes.joint_changes if c.field in KINEMATIC_FIELDS}
    for joint in b.chain_joints(frame):  # base first
        if joint.name in moved:
            return joint.name
    return None


def _frame_diff(a, b, Q: np.ndarray, frame: str, changes: ModelChanges) -> FrameDiff:
    R_a, p_a = batch_poses(a, Q, frame, "pinocchio")
    R_b, p_b = batch_poses(b, Q, frame, "pinocchio")
    J_a = batch_jacobians(a, Q, frame, Form.CONVENTIONAL, None, None, None, "pinocchio")
    J_b = batch_jacobians(b, Q, frame, Form.CONVENTIONAL, None, None, None, "pinocchio")
    dp = np.linalg.norm(p_b - p_a, axis=1)  # [m]
    dR = np.linalg.norm(R_b - R_a, axis=(1, 2))  # |R_a - R_b|_F = 2√2 sin(θ/2)
    angle = 2.0 * np.arcsin(np.minimum(1.0, dR / (2.0 * np.sqrt(2.0))))
    dJ = np.abs(J_b - J_a)
    per_q = dJ.reshape(len(Q), -1).max(axis=1) if dJ.size else np.zeros(len(Q))
    i_p, i_j = int(np.argmax(dp)), int(np.argmax(per_q))
    return FrameDiff(
        frame=frame,
        max_position_error=float(dp[i_p]),
        position_configuration=i_p,
        position_q=Q[i_p].copy(),
        max_rotation_error=float(np.max(angle)),
        max_jacobian_error=float(per_q[i_j]),
        jacobian_configuration=i_j,
        jacobian_q=Q[i_j].copy(),
        column_errors=dJ.max(axis=(0, 1)),
        joints=tuple(b.joint_names),
        cause=_cause(b, frame, changes),
    )


def workspace_diff(
    a: KinematicModel, b: KinematicModel, frames=None, samples: int = 256, seed: int = 0
) -> WorkspaceDiff:
    """The largest pose and Jacobian differences of ``a`` and ``b`` over a sampled workspace.

    Args:
        a: model A.
        b: model B.
        frames: the frames to compare (default: ``a``'s end-effector frame, else every frame both
            have that is a leaf of ``a``).
        samples: configurations, uniform in the union of both models' sampling ranges.
        seed: the random seed.
    """
    changes = structure_diff(a, b)
    if a.n != b.n or changes.joints_added or changes.joints_removed:
        note = "the joint lists differ (joints added or removed): no common configurations to compare"
        return WorkspaceDiff(compared=False, samples=0, seed=seed, note=note)
    lo_a, hi_a = a.sampling_range()
    lo_b, hi_b = b.sampling_range()
    lo, hi = np.minimum(lo_a, lo_b), np.maximum(hi_a, hi_b)
    Q = lo + (hi - lo) * np.random.default_rng(seed).random((int(samples), a.n))
    if frames is None:
        frames = [a.default_frame] if a.default_frame else list(a.leaf_frames())
    shared = [a.require_frame(f) for f in frames if f in b.frames or a.require_frame(f) in b.frames]
    missing = [f for f in frames if f not in shared]
    note = f"frames only in A, not compared: {', '.join(missing)}" if missing else ""
    diffs = tuple(_frame_diff(a, b, Q, f, changes) for f in shared)
    return WorkspaceDiff(compared=True, samples=int(samples), seed=int(seed), frames=diffs, note=note)
