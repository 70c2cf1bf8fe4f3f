"""A URDF arm loaded into Pinocchio: joints, frames, configurations, and the analyses on it.

``load(spec)`` resolves a MODEL spec (:mod:`jacserve.registry`), canonicalises the URDF
(:mod:`jacserve.urdf`) and builds the Pinocchio model from the canonical text. The public
configuration ``q`` has one entry per joint velocity variable, in the model's joint order
(depth-first from the root, Pinocchio's order): an angle [rad] for revolute and continuous
joints, a displacement [m] for prismatic ones. Pinocchio's own ``q`` stores a continuous joint
as ``(cos, sin)``; the conversion happens in :meth:`Robot.to_pinocchio` and nowhere else.
Mimic joints follow their primary (``q_m = multiplier * q_p + offset``) and have no column.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .analysis import singularity, statics, velocity
from .analysis.singularity import SingularityResult
from .core.conventions import Form
from .core.errors import (
    ConfigurationError,
    FrameError,
    InputError,
    UnsupportedModelError,
    URDFError,
    choices,
)
from .core.results import (
    InverseStaticsResult,
    InverseVelocityResult,
    JacobianResult,
    StaticsResult,
    VelocityResult,
)
from .core.spatial import Pose
from .kinematics import jacobian as forms
from .kinematics.state import KinematicState
from .model.registry import ModelEntry, resolve
from .model.urdf import CanonicalURDF, ParseLimits, canonicalize

__all__ = ["FAST_MIN_BATCH", "JointInfo", "Robot", "load", "load_urdf"]

_FLOAT64 = np.dtype(np.float64)
_frame_jacobian = pin.computeFrameJacobian
_PREFERRED_TIPS = ("tool0", "tcp", "tool", "flange", "ee_link", "end_effector", "eef", "tip")


@dataclass(frozen=True)
class JointInfo:
    """One joint velocity variable (one Jacobian column).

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


class Robot:
    """A fixed-base URDF arm on Pinocchio.

    Attributes:
        name: model name (registry name, or the URDF robot name).
        urdf: the canonical URDF both Pinocchio and the native path read.
        model: the Pinocchio model (never modified after loading).
        joints: one :class:`JointInfo` per column, in order.
        base_frame: name of {0}, the URDF root link.
        default_frame: the end-effector frame used when none is given, or ``None``.
        default_rows: the task rows singularity, inverse-velocity and analyze use when none are
            given (``None``: all six; the bundled planar arms: ``vx,vy``).
        source: the file the model came from (``None`` for text uploads).
    """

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
        has_mimic = any(j.mimic is not None for j in urdf.joints)
        try:
            self.model = pin.buildModelFromXML(urdf.xml, mimic=has_mimic)
        except Exception as exc:  # Pinocchio's parser errors come as RuntimeError/ValueError
            raise URDFError(f"Pinocchio could not build the model: {exc}") from None
        self._model_no_gravity = self.model.copy()
        self._model_no_gravity.gravity = pin.Motion.Zero()

        moving = [j for j in urdf.joints if j.moving and j.mimic is None]
        if not moving:
            raise UnsupportedModelError(f"model {self.name!r} has no moving joints to analyse")
        followers = {j.name: [] for j in moving}
        for j in urdf.joints:
            if j.mimic is not None and j.moving:
                followers[j.mimic.joint].append(j.name)
        self.joints = tuple(
            JointInfo(
                j.name, j.type, j.axis, j.lower, j.upper, j.parent, j.child, k, tuple(followers[j.name])
            )
            for k, j in enumerate(moving)
        )
        self._joint_names = tuple(j.name for j in self.joints)
        self._check_joint_order()
        self._frames = self._index_frames()
        self.default_frame = default_frame if default_frame is not None else self._guess_tip()
        if self.default_frame is not None and self.default_frame not in self._frames:
            raise FrameError(f"default frame {self.default_frame!r} is not a frame of {self.name!r}")
        self._local = threading.local()
        self._q_shape = (self.n,)
        self._native = None
        self._fast_plans: dict = {}  # frame -> jacserve.fast.ChainPlan, built on first use
        self._specs: dict = {}  # (frame, form, expressed_in, rows) -> forms.JacobianSpec
        self._last_request: tuple | None = None  # jacobian_matrix's previous request and its spec

    # ------------------------------------------------------------------ structure
    def _check_joint_order(self) -> None:
        """Map each column to Pinocchio's q/v indices and verify both agree on the joint order."""
        m = self.model
        pin_joints = [(m.names[i], m.joints[i]) for i in range(1, m.njoints) if m.joints[i].nv > 0]
        names = [n for n, _ in pin_joints]
        if names != [j.name for j in self.joints]:  # pragma: no cover - a canonicalisation bug
            raise URDFError(f"joint order mismatch between URDF and Pinocchio: {names}")
        idx_q, nq, idx_v = [], [], []
        for _, jm in pin_joints:
            idx_q.append(jm.idx_q)
            nq.append(jm.nq)
            idx_v.append(jm.idx_v)
        if idx_v != list(range(len(idx_v))) or m.nv != len(idx_v):  # pragma: no cover
            raise URDFError("unexpected Pinocchio velocity layout")
        self._idx_q = np.asarray(idx_q)
        self._nq = np.asarray(nq)
        one = self._nq == 1
        self._single_cols = np.flatnonzero(one)
        self._single_q = self._idx_q[one]
        self._circle_cols = np.flatnonzero(~one)  # continuous joints: (cos, sin) in Pinocchio's q
        self._circle_q = self._idx_q[~one]
        # Public q is Pinocchio's q as it is when every joint has one q entry, in column order.
        self._q_is_pin = bool(m.nq == len(idx_q) and np.array_equal(self._idx_q, np.arange(len(idx_q))))

    def _index_frames(self) -> dict[str, int]:
        """Frame name -> Pinocchio frame id; a link's frame wins over a same-named joint frame."""
        rank = {pin.FrameType.BODY: 0, pin.FrameType.FIXED_JOINT: 1, pin.FrameType.JOINT: 2}
        best: dict[str, tuple[int, int]] = {}
        for fid, frame in enumerate(self.model.frames):
            if frame.name == "universe" or frame.type not in rank:
                continue
            r = rank[frame.type]
            if frame.name not in best or r < best[frame.name][0]:
                best[frame.name] = (r, fid)
        return {name: fid for name, (_, fid) in best.items()}

    def _guess_tip(self) -> str | None:
        """The tip of a serial chain, if the moving joints form one; else ``None``."""
        u = self.urdf
        child_joints: dict[str, list] = {}
        for j in u.joints:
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
        last = [j for j in u.joints if j.moving][-1].child  # depth-first: the deepest moving joint
        # Descend through fixed joints to a conventionally named tool frame, if any.
        candidates, stack = [last], [last]
        while stack:
            for j in child_joints.get(stack.pop(), []):
                if j.type == "fixed":
                    candidates.append(j.child)
                    stack.append(j.child)
        for key in _PREFERRED_TIPS:
            for c in candidates:
                if key in c.lower():
                    return c
        leaves = [c for c in candidates if not child_joints.get(c)]
        return leaves[0] if len(leaves) == 1 else last

    # ------------------------------------------------------------------ names
    @property
    def n(self) -> int:
        """Number of joint velocity variables (Jacobian columns)."""
        return len(self.joints)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Column labels, in order."""
        return self._joint_names

    @property
    def frames(self) -> tuple[str, ...]:
        """Every frame name that can be chosen: links, then fixed-joint and joint frames."""
        return tuple(self._frames)

    def frame_id(self, frame: str) -> int:
        """Pinocchio frame id of ``frame``; raise :class:`FrameError` listing the valid names."""
        try:
            return self._frames[frame]
        except (KeyError, TypeError):
            raise FrameError(
                f"unknown frame {frame!r} in model {self.name!r}; frames: {choices(self.frames)}"
            ) from None

    def resolve_frame(self, frame: str | None) -> str:
        """``frame`` checked, or the default end-effector frame when ``frame`` is ``None``."""
        if frame is None:
            if self.default_frame is None:
                raise FrameError(
                    f"model {self.name!r} has no single tip; choose a frame (--frame) among: "
                    f"{choices(self.leaf_frames())}"
                )
            return self.default_frame
        self.frame_id(frame)
        return frame

    def leaf_frames(self) -> tuple[str, ...]:
        """Links with no child joint: the candidate end-effector frames of a tree."""
        parents = {j.parent for j in self.urdf.joints}
        return tuple(link.name for link in self.urdf.links if link.name not in parents)

    def chain(self, frame: str) -> tuple[str, ...]:
        """Links from the base to ``frame``'s link, base first."""
        link = self.link_of(frame)
        parent = {j.child: j.parent for j in self.urdf.joints}
        path = [link]
        while path[-1] in parent:
            path.append(parent[path[-1]])
        return tuple(reversed(path))

    def link_of(self, frame: str) -> str:
        """The URDF link a frame belongs to (a joint frame belongs to the joint's child link)."""
        self.frame_id(frame)
        for link in self.urdf.links:
            if link.name == frame:
                return frame
        return self.urdf.joint(frame).child

    # ------------------------------------------------------------------ configurations
    def configuration(self, q, *, what: str = "q") -> np.ndarray:
        """``q`` as a float array of length n, checked; raise :class:`ConfigurationError` otherwise."""
        arr = _as_float_array(q, what)
        if arr.ndim != 1 or arr.shape[0] != self.n:
            raise ConfigurationError(
                f"{what} has {arr.size if arr.ndim == 1 else arr.shape} values, model {self.name!r} "
                f"needs {self.n}: {', '.join(self.joint_names)}"
            )
        if not np.all(np.isfinite(arr)):
            bad = [self.joint_names[i] for i in np.flatnonzero(~np.isfinite(arr))]
            raise ConfigurationError(f"{what} is not finite for joint(s) {', '.join(bad)}")
        return arr

    def configurations(self, Q, *, what: str = "Q") -> np.ndarray:
        """A batch ``(N, n)`` of configurations, checked."""
        arr = _as_float_array(Q, what)
        if arr.ndim == 1 and arr.shape[0] == self.n:
            arr = arr[None, :]
        if arr.ndim != 2 or arr.shape[1] != self.n:
            raise ConfigurationError(
                f"{what} must have shape (N, {self.n}) for joints {', '.join(self.joint_names)}; "
                f"got {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            raise ConfigurationError(f"{what} contains non-finite values")
        return arr

    def limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper position limits per joint; ``-inf``/``inf`` when unlimited."""
        lo = np.array([-np.inf if j.lower is None else j.lower for j in self.joints])
        hi = np.array([np.inf if j.upper is None else j.upper for j in self.joints])
        return lo, hi

    def neutral(self) -> np.ndarray:
        """Zero, clipped into the limits (the limits' midpoint when zero is outside them)."""
        lo, hi = self.limits()
        q = np.zeros(self.n)
        outside = (q < lo) | (q > hi)
        q[outside] = 0.5 * (lo[outside] + hi[outside])
        return q

    def random_configurations(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """``(count, n)`` configurations uniform within the limits (unlimited: [-pi, pi] rad, [-1, 1] m)."""
        lo, hi = self.limits()
        prismatic = np.array([j.type == "prismatic" for j in self.joints])
        span = np.where(prismatic, 1.0, np.pi)
        lo = np.where(np.isfinite(lo), lo, -span)
        hi = np.where(np.isfinite(hi), hi, span)
        return lo + (hi - lo) * rng.random((count, self.n))

    def to_pinocchio(self, q: np.ndarray) -> np.ndarray:
        """Public ``q`` (n,) or (N, n) to Pinocchio's ``q`` (nq,) or (N, nq)."""
        q = np.asarray(q, dtype=float)
        out = np.zeros(q.shape[:-1] + (self.model.nq,))
        out[..., self._single_q] = q[..., self._single_cols]
        angles = q[..., self._circle_cols]
        out[..., self._circle_q] = np.cos(angles)  # continuous joint: (cos, sin) of its angle
        out[..., self._circle_q + 1] = np.sin(angles)
        return out

    def outside_limits(self, q: np.ndarray) -> tuple[str, ...]:
        """Names of the joints whose value in ``q`` is outside their limits."""
        lo, hi = self.limits()
        return tuple(self.joint_names[i] for i in np.flatnonzero((q < lo - 1e-12) | (q > hi + 1e-12)))

    # ------------------------------------------------------------------ analyses
    def state(self, q) -> KinematicState:
        """Kinematics at ``q``, computed once (joint Jacobians and every frame placement)."""
        return KinematicState(self, self.configuration(q))

    def pose(self, q, frame: str | None = None) -> Pose:
        """``T_0_frame``: pose of ``frame`` in the base frame at ``q``."""
        return self.state(q).pose(self.resolve_frame(frame))

    def jacobian(
        self,
        q,
        frame: str | None = None,
        form: str | Form = Form.CONVENTIONAL,
        expressed_in: str | None = None,
        rows=None,
    ) -> JacobianResult:
        """The Jacobian of ``frame`` at ``q`` in ``form`` (see :mod:`jacserve.conventions`).

        Args:
            q: joint positions [rad or m], one per joint.
            frame: end-effector frame {n} (default: :attr:`default_frame`).
            form: ``conventional`` ``[v; w]``, ``screw`` ``[w; v_o]`` or ``body`` ``[w_b; v_b]``.
            expressed_in: for the conventional form, the frame {k} whose axes the rows use
                (Craig's ``^kJ``; default the base). The screw form is always in {0}, the body in {n}.
            rows: task-row selection, e.g. ``"vx,vy"`` (default all six).
        """
        q = self._quick_configuration(q).copy()  # the result keeps its own q
        spec = self._jacobian_spec(frame, form, expressed_in, rows)
        return JacobianResult._build(  # all fields given: the frozen __init__ without its cost
            matrix=forms.pinocchio_matrix(self, self._data(), self._q_pin(q), spec),
            rows=spec.labels,
            joints=self.joint_names,
            form=spec.form.value,
            frame=spec.frame,
            expressed_in=spec.expressed_in,
            reference_point=spec.reference_point,
            q=q,
            model=self.name,
        )

    def jacobian_matrix(
        self,
        q,
        frame: str | None = None,
        form: str | Form = Form.CONVENTIONAL,
        expressed_in: str | None = None,
        rows=None,
    ) -> np.ndarray:
        """The bare ``(m, n)`` matrix of :meth:`jacobian` (same arguments), for tight loops.

        One Pinocchio ``computeFrameJacobian`` on this thread's ``pin.Data``; the request (frame id,
        reference frame, rows) is resolved once and cached. ``q`` is checked for its length and for
        being finite, like everywhere else (a float64 array of n finite values passes in one cheap test).
        """
        last = self._last_request
        if (
            last is not None
            and last[0] is frame
            and last[1] is form
            and last[2] is expressed_in
            and last[3] is rows
        ):
            spec = last[4]  # the same request as the previous call: skip hashing the key (~0.4 µs)
        else:
            try:
                spec = self._specs[(frame, form, expressed_in, rows)]
            except (KeyError, TypeError):  # not resolved yet, or row labels in a list
                spec = self._jacobian_spec(frame, form, expressed_in, rows)
            self._last_request = (frame, form, expressed_in, rows, spec)
        if type(q) is not np.ndarray or q.dtype is not _FLOAT64 or q.shape != self._q_shape:
            q = self.configuration(q)
        elif not math.isfinite(sum(q.tolist())):  # NaN or inf anywhere (an overflowing sum: checked fully)
            q = self.configuration(q)
        data = getattr(self._local, "data", None) or self._data()
        if self._q_is_pin and spec.bare:  # conventional in {0}, all rows: Pinocchio's matrix as it is
            return _frame_jacobian(self.model, data, q, spec.fid, spec.reference)
        return forms.pinocchio_matrix(self, data, self._q_pin(q), spec)

    def jacobians(
        self,
        Q,
        frame: str | None = None,
        form: str | Form = Form.CONVENTIONAL,
        expressed_in: str | None = None,
        rows=None,
        out: np.ndarray | None = None,
        method: str = "auto",
    ) -> np.ndarray:
        """Batched Jacobians: ``Q`` ``(N, n)`` -> ``(N, m, n)`` with the labels of :meth:`jacobian`.

        Args:
            Q: configurations ``(N, n)`` [rad or m] (one configuration ``(n,)`` is a batch of one).
            frame: end-effector frame {n} (default: :attr:`default_frame`).
            form: ``conventional``, ``screw`` or ``body`` (as for :meth:`jacobian`).
            expressed_in: conventional form only: the frame {k} whose axes the rows use.
            rows: task-row selection, e.g. ``"vx,vy"`` (default all six).
            out: optional float64 ``(N, m, n)`` buffer, overwritten and returned (reuse it across calls).
            method: ``fast`` (the compiled batched kernel of :mod:`jacserve.fast`; the NumPy native
                path where numba is unavailable), ``native`` (the NumPy native path,
                :func:`jacserve.native.jacobian`), ``pinocchio`` (one ``computeFrameJacobian`` per
                configuration) or ``auto``: ``fast`` from :data:`FAST_MIN_BATCH` configurations
                on, ``pinocchio`` below (where the kernel's fixed cost per call outweighs it).
        """
        Q = self._quick_configurations(Q)
        frame = self.resolve_frame(frame)
        method = _batch_method(method, Q.shape[0])
        if method == "pinocchio":
            return forms.jacobians(self, Q, frame, form, expressed_in, rows, out)
        from .kinematics import fast

        return fast.jacobians(self, Q, frame, form, expressed_in, rows, out, native=method == "native")

    def poses(self, Q, frame: str | None = None, method: str = "auto") -> tuple[np.ndarray, np.ndarray]:
        """Batched ``T_0_frame``: ``R_0_n`` ``(N, 3, 3)`` and ``p_0_n`` ``(N, 3)`` [m] for ``Q`` ``(N, n)``.

        ``method`` as for :meth:`jacobians` (``pinocchio``: one ``forwardKinematics`` per configuration).
        """
        Q = self._quick_configurations(Q)
        frame = self.resolve_frame(frame)
        method = _batch_method(method, Q.shape[0])
        if method != "pinocchio":
            from .kinematics import fast

            return fast.poses(self, Q, frame, native=method == "native")
        model, data, fid = self.model, self._data(), self.frame_id(frame)
        R, p = np.empty((Q.shape[0], 3, 3)), np.empty((Q.shape[0], 3))
        for i, q_pin in enumerate(self.to_pinocchio(Q)):
            pin.forwardKinematics(model, data, q_pin)
            oMf = pin.updateFramePlacement(model, data, fid)  # T_0_frame
            R[i], p[i] = oMf.rotation, oMf.translation
        return R, p

    def _jacobian_spec(self, frame, form, expressed_in, rows) -> forms.JacobianSpec:
        """The resolved request, cached per (frame, form, expressed_in, rows)."""
        try:
            key = (frame, form, expressed_in, rows if rows is None or isinstance(rows, str) else tuple(rows))
            spec = self._specs.get(key)
        except TypeError:  # unhashable row labels: resolve without the cache
            key, spec = None, None
        if spec is None:
            spec = forms.jacobian_spec(self, self.resolve_frame(frame), form, expressed_in, rows)
            if key is not None:
                if len(self._specs) >= 256:
                    self._specs.clear()
                self._specs[key] = spec
        return spec

    def _quick_configuration(self, q) -> np.ndarray:
        """:meth:`configuration`, with the common case (n finite floats) checked in one dot product."""
        if (
            type(q) is np.ndarray
            and q.dtype is _FLOAT64
            and q.shape == self._q_shape
            and math.isfinite(sum(q.tolist()))  # NaN/inf anywhere makes the sum non-finite
        ):
            return q
        return self.configuration(q)

    def _quick_configurations(self, Q) -> np.ndarray:
        """:meth:`configurations`, not copying ``Q`` when it is a finite float64 ``(N, n)`` array."""
        if type(Q) is np.ndarray and Q.dtype is _FLOAT64 and Q.ndim == 2 and Q.shape[1] == self.n:
            if np.isfinite(Q).all():
                return Q  # read only, never written
        return self.configurations(Q)

    def _q_pin(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's q for a checked public q (itself when no joint needs converting)."""
        return q if self._q_is_pin else self.to_pinocchio(q)

    def velocity(
        self, q, qdot, frame: str | None = None, form: str | Form = Form.CONVENTIONAL
    ) -> VelocityResult:
        """Direct velocity problem: the twist ``J(q) q̇`` of ``frame`` and every link's velocity."""
        st = self.state(q)
        return velocity.direct(st, self.configuration(qdot, what="qdot"), self.resolve_frame(frame), form)

    def inverse_velocity(
        self,
        q,
        twist,
        frame: str | None = None,
        form: str | Form = Form.CONVENTIONAL,
        rows=None,
        expressed_in: str | None = None,
        method: str = "auto",
        damping: float | None = None,
        secondary=None,
        tol: float | None = None,
    ) -> InverseVelocityResult:
        """Inverse velocity problem: joint rates [rad/s, m/s] producing ``twist`` (selected rows of ``form``).

        ``method`` is ``auto`` (by the m-vs-n case, damped near a singularity), ``exact``, ``pinv``
        or ``dls``; ``damping`` is λ for damped least squares; ``secondary`` a joint motion projected
        into the null space. See :mod:`jacserve.velocity`.
        """
        return velocity.inverse(
            self.state(q),
            twist,
            self.resolve_frame(frame),
            form,
            self.default_rows if rows is None else rows,
            expressed_in,
            method,
            damping,
            secondary,
            tol,
        )

    def singularity(
        self,
        q,
        frame: str | None = None,
        rows=None,
        expressed_in: str | None = None,
        tol: float | None = None,
    ) -> SingularityResult:
        """Singularity report: rank, measures, lost directions, null motions, boundary or interior.

        ``rows`` defaults to :attr:`default_rows` (the bundled planar arms analyse rows vx,vy).
        """
        rows = self.default_rows if rows is None else rows
        return singularity.analyze(
            self, self.configuration(q), self.resolve_frame(frame), rows, expressed_in, tol
        )

    def inverse_statics(self, q, tau, frame: str | None = None, rows=None) -> InverseStaticsResult:
        """The tip wrench (conventional pairing) balanced by joint torques ``tau`` (least squares)."""
        return statics.inverse_statics(self.state(q), tau, self.resolve_frame(frame), rows)

    def statics(
        self,
        q,
        wrench,
        frame: str | None = None,
        pairing: str | Form = Form.CONVENTIONAL,
        gravity: bool = False,
        wrench_frame: str | None = None,
        point=None,
    ) -> StaticsResult:
        """Joint torques ``tau = J^T F`` that balance the wrench the end effector exerts (gravity apart).

        Args:
            q: joint positions.
            wrench: 6 numbers. ``conventional`` pairing: ``[f; n]`` [N, N·m], moment about the
                origin of ``frame``, both in base axes. ``screw`` pairing: ``[m_o; f]``, moment
                about the base origin.
            frame: where the wrench acts (default the end-effector frame).
            pairing: ``conventional`` or ``screw``.
            gravity: also report the generalized gravity torques (separately, never added in).
            wrench_frame: the wrench is given at this frame instead (same body; its axes, its origin).
            point: the force acts at this point, in ``frame`` coordinates [m].
        """
        return statics.joint_torques(
            self.state(q), wrench, self.resolve_frame(frame), pairing, gravity, wrench_frame, point
        )

    @property
    def native(self):
        """The independent native model of the same canonical URDF (:class:`jacserve.native.NativeModel`)."""
        if self._native is None:
            from .native import NativeModel

            self._native = NativeModel(self.urdf.xml)
        return self._native

    # ------------------------------------------------------------------ per-thread Pinocchio data
    def _data(self) -> pin.Data:
        """A Pinocchio Data owned by the calling thread (never shared across threads)."""
        data = getattr(self._local, "data", None)
        if data is None:
            data = self._local.data = self.model.createData()
        return data

    def info(self) -> dict:
        """Joints, frames and the notes from canonicalisation, JSON-ready."""
        frame_kind = {}
        for link in self.urdf.links:
            frame_kind[link.name] = "link"
        for j in self.urdf.joints:
            frame_kind.setdefault(j.name, "fixed-joint" if j.type == "fixed" else "joint")
        mimic = [
            {
                "name": j.name,
                "mimics": j.mimic.joint,
                "multiplier": j.mimic.multiplier,
                "offset": j.mimic.offset,
            }
            for j in self.urdf.joints
            if j.mimic is not None and j.moving
        ]
        return {
            "model": self.name,
            "n": self.n,
            "joints": [j.to_dict() for j in self.joints],
            "mimic_joints": mimic,
            "frames": [{"name": f, "kind": frame_kind.get(f, "frame")} for f in self.frames],
            "base_frame": self.base_frame,
            "default_frame": self.default_frame,
            "default_rows": self.default_rows or "vx,vy,vz,wx,wy,wz",
            "notes": list(self.urdf.notes),
            "source": str(self.source) if self.source else None,
        }

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, n={self.n}, default_frame={self.default_frame!r})"


#: ``method="auto"`` runs the batched kernel from this many configurations on (by measurement: below
#: it, the kernel's fixed cost per call, a few microseconds, exceeds the Pinocchio loop's).
FAST_MIN_BATCH = 16
_METHODS = ("auto", "fast", "native", "pinocchio")


def _batch_method(method: str, N: int) -> str:
    if method not in _METHODS:
        raise InputError(f"unknown method {method!r}; valid methods: {', '.join(_METHODS)}")
    if method == "auto":
        return "fast" if N >= FAST_MIN_BATCH else "pinocchio"
    return method


def _as_float_array(value, what: str) -> np.ndarray:
    if isinstance(value, str):
        raise ConfigurationError(f"{what} must be numbers, got the string {value!r}")
    try:
        return np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigurationError(f"{what} must be a list of numbers") from None


def load_urdf(
    text: str | bytes,
    *,
    name: str | None = None,
    frame: str | None = None,
    lock: Mapping[str, float] | None = None,
    limits: ParseLimits | None = None,
    source: Path | None = None,
    rows: str | None = None,
) -> Robot:
    """Build a :class:`Robot` from URDF text (validated and canonicalised first)."""
    canonical = canonicalize(text, source=str(source or name or "URDF"), lock=lock, limits=limits)
    return Robot(canonical, name=name, default_frame=frame, source=source, default_rows=rows)


def load(spec: str | Path, *, frame: str | None = None, lock: Mapping[str, float] | None = None) -> Robot:
    """Load a MODEL: a URDF path, a bundled model name or an example-robot-data name.

    Args:
        spec: e.g. ``"ur5"``, ``"planar-2r"`` or ``"path/to/arm.urdf"``.
        frame: override the default end-effector frame.
        lock: joints to hold fixed, name -> value [rad or m] (added to the registry's own locks).
    """
    resolved = resolve(str(spec))
    entry: ModelEntry | None = resolved.entry
    locks = dict(entry.lock) if entry else {}
    locks.update(lock or {})
    try:
        text = resolved.path.read_bytes()
    except OSError as exc:
        raise URDFError(f"cannot read {resolved.path}: {exc.strerror}") from None
    return load_urdf(
        text,
        name=resolved.name,
        frame=frame if frame is not None else (entry.default_frame if entry else None),
        lock=locks,
        source=resolved.path,
        rows=entry.default_rows if entry else None,
    )
