"""The native kinematic tree, parsed with yourdfpy from the canonical URDF.

This module and the rest of :mod:`jacserve.native` never import Pinocchio nor jacserve's
Pinocchio-facing layer, so that the cross-check does not check itself. The canonical URDF
(validated once by :mod:`jacserve.model.urdf`) is read from memory: no file, mesh or network access.

Joint frames follow URDF: a joint's frame is its child link's frame, and
``T_parent_child(q) = T_origin · T_motion(q)`` with ``T_motion`` a rotation about (revolute,
continuous) or a translation along (prismatic) the joint axis, given in the joint frame.
"""

from __future__ import annotations

import io
import logging
from dataclasses import dataclass

import numpy as np

from ..core.errors import FrameError, URDFError, choices
from .yourdfpy_import import import_yourdfpy

__all__ = ["NativeJoint", "NativeTree", "parse"]

REVOLUTE, PRISMATIC, FIXED = 0, 1, 2
_TYPE_CODES = {"revolute": REVOLUTE, "continuous": REVOLUTE, "prismatic": PRISMATIC, "fixed": FIXED}


@dataclass(frozen=True)
class NativeJoint:
    """A joint of the native tree.

    Attributes:
        name: URDF joint name.
        kind: ``REVOLUTE`` (revolute or continuous), ``PRISMATIC`` or ``FIXED``.
        urdf_type: the URDF type string.
        parent, child: link names.
        R_origin, p_origin: the fixed part ``T_origin`` of ``T_parent_child`` (rotation, translation [m]).
        axis: unit axis in the joint frame.
        source: index of the public joint variable driving it (``-1`` for fixed joints).
        multiplier, offset: ``q_joint = multiplier * q[source] + offset`` (1, 0 unless a mimic joint).
    """

    name: str
    kind: int
    urdf_type: str
    parent: str
    child: str
    R_origin: np.ndarray
    p_origin: np.ndarray
    axis: np.ndarray
    source: int
    multiplier: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class NativeTree:
    """Links and joints in parent-before-child order, and the public joint variables.

    Attributes:
        name: robot name.
        root: the base link {0}.
        joints: every joint, parent before child.
        columns: names of the joint variables (Jacobian columns), in order.
        limits: ``(n, 2)`` lower/upper position limits, ``nan`` where unlimited.
    """

    name: str
    root: str
    joints: tuple[NativeJoint, ...]
    columns: tuple[str, ...]
    limits: np.ndarray

    @property
    def n(self) -> int:
        """Number of joint variables."""
        return len(self.columns)

    @property
    def links(self) -> tuple[str, ...]:
        """Every link, root first."""
        return (self.root, *(j.child for j in self.joints))

    def link_of(self, frame: str) -> str:
        """The link a frame name belongs to: a link itself, or a joint's child link."""
        if frame in self.links:
            return frame
        for j in self.joints:
            if j.name == frame:
                return j.child
        raise FrameError(f"unknown frame {frame!r}; frames: {choices(self.links)}")

    def path(self, frame: str) -> tuple[NativeJoint, ...]:
        """Joints from the root to ``frame``'s link, root first."""
        by_child = {j.child: j for j in self.joints}
        link = self.link_of(frame)
        out = []
        while link in by_child:
            out.append(by_child[link])
            link = by_child[link].parent
        return tuple(reversed(out))


def parse(xml: str) -> NativeTree:
    """Parse a canonical URDF (from memory) with yourdfpy into a :class:`NativeTree`."""
    yourdfpy = import_yourdfpy()  # imported on first use, without trimesh (.yourdfpy_import)

    logging.getLogger("yourdfpy").setLevel(logging.CRITICAL)  # its fallbacks log; we validate instead
    try:
        urdf = yourdfpy.URDF.load(
            io.BytesIO(xml.encode()),
            build_scene_graph=False,
            build_collision_scene_graph=False,
            load_meshes=False,
            load_collision_meshes=False,
        )
    except Exception as exc:
        raise URDFError(f"yourdfpy could not read the URDF: {exc}") from None
    robot = urdf.robot
    parents = {j.child for j in robot.joints}
    roots = [link.name for link in robot.links if link.name not in parents]
    if len(roots) != 1:
        raise URDFError(f"expected one root link, found {roots}")

    # Public joint variables: moving joints that mimic nothing, in file (canonical) order.
    moving = ("revolute", "continuous", "prismatic")
    columns = [j.name for j in robot.joints if j.type in moving and j.mimic is None]
    col = {name: k for k, name in enumerate(columns)}
    limits = np.full((len(columns), 2), np.nan)
    joints = []
    for j in robot.joints:
        if j.type not in _TYPE_CODES:
            raise URDFError(f"joint {j.name!r}: type {j.type!r} is not supported natively")
        T = np.eye(4) if j.origin is None else np.asarray(j.origin, dtype=float)
        axis = np.array([1.0, 0.0, 0.0]) if j.axis is None else np.asarray(j.axis, dtype=float)
        kind = _TYPE_CODES[j.type]
        source, mult, off = -1, 1.0, 0.0
        if kind != FIXED:
            norm = np.linalg.norm(axis)
            if not np.isfinite(norm) or norm < 1e-12:
                raise URDFError(f"joint {j.name!r}: axis must be a finite non-zero vector")
            axis = axis / norm
            if j.mimic is not None:
                source = col[j.mimic.joint]
                mult = 1.0 if j.mimic.multiplier is None else float(j.mimic.multiplier)
                off = 0.0 if j.mimic.offset is None else float(j.mimic.offset)
            else:
                source = col[j.name]
                if j.type != "continuous" and j.limit is not None and j.limit.lower is not None:
                    limits[source] = (j.limit.lower, j.limit.upper)
        joints.append(
            NativeJoint(
                j.name,
                kind,
                j.type,
                j.parent,
                j.child,
                T[:3, :3].copy(),
                T[:3, 3].copy(),
                axis,
                source,
                mult,
                off,
            )
        )
    # Order parent before child (the canonical file already is; this makes it a guarantee).
    placed, ordered, pending = {roots[0]}, [], list(joints)
    while pending:
        ready = [j for j in pending if j.parent in placed]
        if not ready:
            raise URDFError("the joints do not form a tree")
        for j in ready:
            ordered.append(j)
            placed.add(j.child)
        pending = [j for j in pending if j.child not in placed]
    return NativeTree(robot.name, roots[0], tuple(ordered), tuple(columns), limits)
