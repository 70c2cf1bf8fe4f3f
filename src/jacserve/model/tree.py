"""The kinematic tree of a canonical URDF: joints, frames, chains, limits and configurations.

Everything here is structure, read from the canonical URDF (:mod:`jacserve.model.urdf`) with no
Pinocchio: the joint variables (one per moving joint that mimics nothing, in the model's joint
order: depth-first from the root, siblings by joint name — Pinocchio's order), the frames a user
may name (links, fixed-joint frames, joint frames), the chain from the base to a frame, the
limits, the checks every configuration passes, sampling, and the arm's characteristic length
(the scale of :mod:`jacserve.core.numerics`).

The public configuration ``q`` has one entry per joint variable: an angle [rad] for revolute
and continuous joints, a displacement [m] for prismatic ones. Mimic joints follow their primary
(``q_m = multiplier * q_p + offset``) and have no entry.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core import numerics
from ..core.errors import ConfigurationError, FrameError, UnsupportedModelError, choices
from .urdf import CanonicalURDF

__all__ = ["PREFERRED_TIPS", "JointInfo", "KinematicTree", "frame_kinds", "tip_of"]

#: Substrings of a tool frame's name, in order of preference, for the default end-effector frame.
PREFERRED_TIPS = ("tool0", "tcp", "tool", "flange", "ee_link", "end_effector", "eef", "tip")


@dataclass(frozen=True)
class JointInfo:
    """One joint variable (one Jacobian column).

    Attributes:
        name: URDF joint name.
        type: ``revolute``, ``continuous`` or ``prismatic``.
        axis: unit axis in the joint frame.
        lower, upper: position limits [rad or m]; ``None`` when unlimited.
        parent, child: URDF links the joint connects (the child link's frame is the joint frame).
        column: index of the joint's column in every Jacobian and entry in ``q``.
        mimics: names of the mimic joints that follow this one.
    """

    name: str
    type: str
    axis: tuple[float, float, float]
    lower: float | None
    upper: float | None
    parent: str
    child: str
    column: int
    mimics: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        """JSON form."""
        return {
            "name": self.name,
            "type": self.type,
            "axis": list(self.axis),
            "limits": None if self.lower is None else [self.lower, self.upper],
            "parent": self.parent,
            "child": self.child,
            "mimics": list(self.mimics),
        }


class KinematicTree:
    """The structure of a fixed-base URDF arm (see the module docstring).

    Attributes:
        name: model name (registry name, or the URDF robot name).
        urdf: the canonical URDF.
        joints: one :class:`JointInfo` per column, in order.
        base_frame: name of {0}, the URDF root link.
        default_frame: the end-effector frame used when none is given, or ``None`` (a tree).
        default_rows: the task rows the task-level analyses use when none are given (``None``: all six).
        source: the file the model came from (``None`` for text uploads).
        visual_source: where the 3D view's meshes come from (:class:`~jacserve.model.visuals.VisualSource`:
            the URDF text and its package folders), set by ``jacserve.load``; ``None``: none (not pickled).
    """

    visual_source = None

    def __init__(
        self,
        urdf: CanonicalURDF,
        *,
        name: str | None = None,
        default_frame: str | None = None,
        source: Path | None = None,
        default_rows: str | None = None,
    ) -> None:
        self.urdf = urdf
        self.name = name or urdf.name
        self.source = source
        self.base_frame = urdf.root
        self.default_rows = default_rows
        self.joints = self._joint_variables()
        self.joint_names = tuple(j.name for j in self.joints)
        self._frame_kinds = frame_kinds(urdf)
        self._parent_link = {j.child: j.parent for j in urdf.joints}
        self._lengths: dict[str | None, float] = {}
        self.default_frame = default_frame if default_frame is not None else tip_of(urdf)
        if self.default_frame is not None and self.default_frame not in self._frame_kinds:
            raise FrameError(f"default frame {self.default_frame!r} is not a frame of {self.name!r}")

    def _joint_variables(self) -> tuple[JointInfo, ...]:
        moving = [j for j in self.urdf.joints if j.moving and j.mimic is None]
        if not moving:
            raise UnsupportedModelError(f"model {self.name!r} has no moving joints to analyse")
        followers: dict[str, list[str]] = {j.name: [] for j in moving}
        for j in self.urdf.joints:
            if j.mimic is not None and j.moving:
                followers[j.mimic.joint].append(j.name)
        return tuple(
            JointInfo(
                j.name, j.type, j.axis, j.lower, j.upper, j.parent, j.child, k, tuple(followers[j.name])
            )
            for k, j in enumerate(moving)
        )

    # ------------------------------------------------------------------ names
    @property
    def n(self) -> int:
        """Number of joint variables (Jacobian columns)."""
        return len(self.joints)

    @property
    def frames(self) -> tuple[str, ...]:
        """Every frame name that can be chosen: links, fixed-joint and joint frames."""
        return tuple(self._frame_kinds)

    def frame_kind(self, frame: str) -> str:
        """``link``, ``fixed-joint`` or ``joint``."""
        return self._frame_kinds[self.require_frame(frame)]

    def require_frame(self, frame: str) -> str:
        """``frame`` as the model spells it; else :class:`FrameError` with the closest names.

        An exact name wins; otherwise a name that matches ignoring case is taken when exactly one
        frame does (``Tool0`` -> ``tool0``). Anything else is an error that suggests the closest
        names (:mod:`difflib`) before listing the valid ones.
        """
        if isinstance(frame, str) and frame in self._frame_kinds:
            return frame
        if isinstance(frame, str):
            folded = [f for f in self._frame_kinds if f.casefold() == frame.casefold()]
            if len(folded) == 1:
                return folded[0]
            from difflib import get_close_matches  # on use: only an unknown frame needs suggestions

            close = folded or get_close_matches(frame, self.frames, n=3, cutoff=0.6)
            if close:
                raise FrameError(
                    f"unknown frame {frame!r} in model {self.name!r}; did you mean "
                    f"{' or '.join(map(repr, close))}? (all frames: jacserve info {self.name})",
                    field="frame",
                )
        raise FrameError(
            f"unknown frame {frame!r} in model {self.name!r}; frames: {choices(self.frames)}",
            field="frame",
        )

    def resolve_frame(self, frame: str | None) -> str:
        """``frame`` checked, or the default end-effector frame when ``frame`` is ``None``."""
        if frame is None:
            if self.default_frame is None:
                raise FrameError(
                    f"model {self.name!r} has no single tip; choose an end-effector frame among: "
                    f"{choices(self.leaf_frames())}",
                    field="frame",
                )
            return self.default_frame
        return self.require_frame(frame)

    def leaf_frames(self) -> tuple[str, ...]:
        """Links with no child joint: the candidate end-effector frames of a tree."""
        parents = {j.parent for j in self.urdf.joints}
        return tuple(link.name for link in self.urdf.links if link.name not in parents)

    def link_of(self, frame: str) -> str:
        """The URDF link a frame belongs to (a joint frame belongs to the joint's child link)."""
        if self.frame_kind(frame) == "link":
            return frame
        return self.urdf.joint(frame).child

    def chain(self, frame: str) -> tuple[str, ...]:
        """Links from the base to ``frame``'s link, base first."""
        path = [self.link_of(frame)]
        while path[-1] in self._parent_link:
            path.append(self._parent_link[path[-1]])
        return tuple(reversed(path))

    def chain_joints(self, frame: str) -> tuple:
        """The URDF joints (:class:`~jacserve.model.urdf.JointSpec`) from the base to ``frame``'s link."""
        links = set(self.chain(frame)[1:])
        return tuple(j for j in self.urdf.joints if j.child in links)

    def moving_columns(self, frame: str) -> tuple[int, ...]:
        """The columns (joint variables) that can move ``frame``: those on its chain from the base.

        A joint on the chain counts, and so does the primary of a mimic joint on the chain (it
        moves the frame through its follower). On a serial arm that is every column; on a tree
        (two arms and a head) only the branch the frame is on, e.g. 7 of baxter's 17 for
        ``left_hand_link``. The m-vs-n case counts these columns only.
        """
        names = set()
        for j in self.chain_joints(self.require_frame(frame)):
            if j.moving:
                names.add(j.mimic.joint if j.mimic is not None else j.name)
        return tuple(k for k, name in enumerate(self.joint_names) if name in names)

    # ------------------------------------------------------------------ scale
    def characteristic_length(self, frame: str | None = None) -> float:
        """The arm's characteristic length ``L`` [m] (:func:`jacserve.core.numerics.characteristic_length`).

        The joint-to-joint distances along the chain to ``frame`` from the first moving joint on
        (where the arm is mounted does not count), plus the stroke of each limited prismatic joint
        after it; without a frame, the longest chain to any leaf.
        """
        if frame not in self._lengths:
            if frame is None:
                value = max(self.characteristic_length(f) for f in self.leaf_frames())
            else:
                joints = self.chain_joints(frame)
                first = next((k for k, j in enumerate(joints) if j.moving), len(joints))
                joints = joints[first + 1 :]  # the offsets up to the first moving joint only mount the arm
                travels = [j.upper - j.lower for j in joints if j.type == "prismatic" and j.lower is not None]
                value = numerics.characteristic_length(
                    [float(np.linalg.norm(j.xyz)) for j in joints], travels
                )
            self._lengths[frame] = value
        return self._lengths[frame]

    def scaling(self, rows, frame: str | None) -> numerics.Scaling:
        """The :class:`~jacserve.core.numerics.Scaling` of a Jacobian of ``frame`` with these row labels."""
        prismatic = [j.type == "prismatic" for j in self.joints]
        return numerics.Scaling.of(rows, prismatic, self.characteristic_length(frame))

    # ------------------------------------------------------------------ configurations
    def configuration(self, q, *, what: str = "q") -> np.ndarray:
        """``q`` as a float array of length n, checked; raise :class:`ConfigurationError` otherwise."""
        arr = _as_float_array(q, what)
        if arr.ndim != 1 or arr.shape[0] != self.n:
            raise ConfigurationError(
                f"{what} has {arr.size if arr.ndim == 1 else arr.shape} values, model {self.name!r} "
                f"needs {self.n}: {', '.join(self.joint_names)}",
                field=what,
            )
        if not np.all(np.isfinite(arr)):
            bad = [self.joint_names[i] for i in np.flatnonzero(~np.isfinite(arr))]
            raise ConfigurationError(f"{what} is not finite for joint(s) {', '.join(bad)}", field=what)
        return arr

    def configurations(self, Q, *, what: str = "Q") -> np.ndarray:
        """A batch ``(N, n)`` of configurations, checked."""
        arr = _as_float_array(Q, what)
        if arr.ndim == 1 and arr.shape[0] == self.n:
            arr = arr[None, :]
        if arr.ndim != 2 or arr.shape[1] != self.n:
            raise ConfigurationError(
                f"{what} must have shape (N, {self.n}) for joints {', '.join(self.joint_names)}; "
                f"got {arr.shape}",
                field=what,
            )
        finite = np.isfinite(arr)
        if not finite.all():
            rows, cols = np.nonzero(~finite)
            raise ConfigurationError(
                f"{what} contains non-finite values in {rows.size} place(s), the first at row "
                f"{rows[0]}, joint {self.joint_names[cols[0]]} ({arr[rows[0], cols[0]]}); every value "
                "must be a finite number",
                field=what,
            )
        return arr

    def limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper position limits per joint; ``-inf``/``inf`` when unlimited."""
        lo = np.array([-np.inf if j.lower is None else j.lower for j in self.joints])
        hi = np.array([np.inf if j.upper is None else j.upper for j in self.joints])
        return lo, hi

    def sampling_range(self) -> tuple[np.ndarray, np.ndarray]:
        """Finite bounds per joint: its limits, or ±π rad / ±L m when unlimited (core.numerics)."""
        lo, hi = self.limits()
        prismatic = np.array([j.type == "prismatic" for j in self.joints])
        return numerics.sampling_range(lo, hi, prismatic, self.characteristic_length(None))

    def neutral(self) -> np.ndarray:
        """Zero, clipped into the limits (the limits' midpoint when zero is outside them)."""
        lo, hi = self.limits()
        q = np.zeros(self.n)
        outside = (q < lo) | (q > hi)
        q[outside] = 0.5 * (lo[outside] + hi[outside])
        return q

    def random_configurations(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """``(count, n)`` configurations uniform within :meth:`sampling_range`."""
        lo, hi = self.sampling_range()
        return lo + (hi - lo) * rng.random((count, self.n))

    def outside_limits(self, q: np.ndarray) -> tuple[str, ...]:
        """Names of the joints whose value in ``q`` is outside their limits."""
        lo, hi = self.limits()
        slack = numerics.LIMIT_SLACK
        return tuple(self.joint_names[i] for i in np.flatnonzero((q < lo - slack) | (q > hi + slack)))

    def wrap(self, dq: np.ndarray) -> np.ndarray:
        """Joint differences with revolute and continuous angles wrapped into [-π, π)."""
        angular = np.array([j.type != "prismatic" for j in self.joints])
        return np.where(angular, (dq + np.pi) % (2 * np.pi) - np.pi, dq)

    # ------------------------------------------------------------------ description
    def mimic_joints(self) -> list[dict]:
        """The mimic joints: ``name``, ``mimics`` (the primary), ``multiplier``, ``offset``."""
        return [
            {
                "name": j.name,
                "mimics": j.mimic.joint,
                "multiplier": j.mimic.multiplier,
                "offset": j.mimic.offset,
            }
            for j in self.urdf.joints
            if j.mimic is not None and j.moving
        ]

    def info(self) -> dict:
        """Joints, frames and the notes from canonicalisation, JSON-ready."""
        return {
            "model": self.name,
            "n": self.n,
            "joints": [j.to_dict() for j in self.joints],
            "mimic_joints": self.mimic_joints(),
            "frames": [{"name": f, "kind": k} for f, k in self._frame_kinds.items()],
            "base_frame": self.base_frame,
            "default_frame": self.default_frame,
            "default_rows": self.default_rows or "vx,vy,vz,wx,wy,wz",
            "notes": list(self.urdf.notes),
            "source": str(self.source) if self.source else None,
        }


def frame_kinds(urdf: CanonicalURDF) -> dict[str, str]:
    """Frame name -> kind (``link``, ``fixed-joint``, ``joint``), in Pinocchio's frame order.

    Pinocchio adds the root link, then each joint's frame and its child link's, depth-first;
    where a link and a joint share a name, the link's frame is the one the name chooses.
    """
    rank = {"link": 0, "fixed-joint": 1, "joint": 2}
    kinds: dict[str, str] = {urdf.root: "link"}
    for j in urdf.joints:
        for name, kind in ((j.name, "fixed-joint" if j.type == "fixed" else "joint"), (j.child, "link")):
            if name not in kinds or rank[kind] < rank[kinds[name]]:
                kinds[name] = kind
    return kinds


def tip_of(urdf: CanonicalURDF) -> str | None:
    """The tip of a serial chain, if the moving joints of ``urdf`` form one; else ``None``.

    The deepest moving joint's child link, or below it through fixed joints a conventionally
    named tool frame (:data:`PREFERRED_TIPS`), or the one leaf there.
    """
    child_joints: dict[str, list] = {}
    for j in urdf.joints:
        child_joints.setdefault(j.parent, []).append(j)

    def moving_below(link: str) -> bool:
        stack = [link]
        while stack:
            for j in child_joints.get(stack.pop(), []):
                if j.moving:  # mimic joints move too
                    return True
                stack.append(j.child)
        return False

    # The chain must not branch into two moving sub-chains anywhere.
    for joints in child_joints.values():
        if sum(1 for j in joints if j.moving or moving_below(j.child)) > 1:
            return None
    last = [j for j in urdf.joints if j.moving][-1].child  # depth-first: the deepest moving joint
    # Descend through fixed joints to a conventionally named tool frame, if any.
    candidates, stack = [last], [last]
    while stack:
        for j in child_joints.get(stack.pop(), []):
            if j.type == "fixed":
                candidates.append(j.child)
                stack.append(j.child)
    for key in PREFERRED_TIPS:
        for c in candidates:
            if key in c.lower():
                return c
    leaves = [c for c in candidates if not child_joints.get(c)]
    return leaves[0] if len(leaves) == 1 else last


def _as_float_array(value, what: str) -> np.ndarray:
    if isinstance(value, str):
        raise ConfigurationError(f"{what} must be numbers, got the string {value!r}", field=what)
    try:
        return np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigurationError(f"{what} must be a list of numbers", field=what) from None
