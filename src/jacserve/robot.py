"""The public facade: ``jacserve.load(spec)`` and the :class:`Robot` it returns.

``load`` resolves a MODEL spec (:mod:`jacserve.model.registry`), canonicalises the URDF
(:mod:`jacserve.model.urdf`) and builds the model from the canonical text. A :class:`Robot` is a
:class:`~jacserve.kinematics.model.KinematicModel` (joints, frames, limits, configuration checks,
the Pinocchio model) with one thin method per analysis: each checks its arguments and calls the
analysis layer (:mod:`jacserve.analysis`, :mod:`jacserve.kinematics.jacobian`). It is the only
module that knows every analysis; nothing in the library imports it back.

The public configuration ``q`` has one entry per joint variable, in the model's joint order
(depth-first from the root, Pinocchio's order): an angle [rad] for revolute and continuous
joints, a displacement [m] for prismatic ones.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .analysis import acceleration as _acceleration
from .analysis import capacity, manipulability, result_warnings, singularity, statics, velocity
from .analysis.second_order import BatchedSecondOrder
from .core.conventions import Form
from .core.errors import InputError, URDFError
from .core.results import (
    AccelerationResult,
    CapacityResult,
    InverseAccelerationResult,
    InverseStaticsResult,
    InverseVelocityResult,
    JacobianDotResult,
    JacobianResult,
    SingularityResult,
    StaticsResult,
    VelocityResult,
)
from .kinematics import jacobian, single
from .kinematics.jacobian import FAST_MIN_BATCH
from .kinematics.model import KinematicModel
from .model import mjcf, xacro
from .model.registry import ModelEntry, resolve
from .model.tree import JointInfo
from .model.urdf import ParseLimits, canonicalize
from .model.visuals import VisualSource
from .verify import reference

__all__ = ["FAST_MIN_BATCH", "JointInfo", "Robot", "load", "load_urdf"]


class Robot(BatchedSecondOrder, KinematicModel):
    """A fixed-base URDF arm on Pinocchio, with every analysis one method away.

    The structure (``name``, ``joints``, ``joint_names``, ``n``, ``frames``, ``base_frame``,
    ``default_frame``, ``default_rows``, ``limits()``, ``chain(frame)``, ``configuration(q)``, …)
    and the Pinocchio handles (``model``, ``frame_id``, ``state(q)``, ``pose(q, frame)``) come from
    :class:`~jacserve.kinematics.model.KinematicModel`; ``native``, the independent native model, from
    :mod:`jacserve.verify.reference`. The batched second order, ``jacobians_dot(Q, Qdot, …)`` and
    ``accelerations(Q, Qdot, Qddot, …)``, from :class:`~jacserve.analysis.second_order.BatchedSecondOrder`.

    It pickles as its canonical URDF and options, so ``ProcessPoolExecutor().map(robot.jacobian, qs)`` works.
    """

    def __init__(self, urdf, **kwargs) -> None:
        super().__init__(urdf, **kwargs)
        self._single = single.SingleCalls(self, result_warnings.deferred_warnings, result_warnings.annotate)

    def jacobian(
        self,
        q,
        frame: str | None = None,
        form: str | Form = Form.CONVENTIONAL,
        expressed_in: str | None = None,
        rows=None,
        point=None,
        orientation: str | None = None,
    ) -> JacobianResult:
        """The Jacobian of ``frame`` at ``q`` in ``form`` (see :mod:`jacserve.core.conventions`).

        Args:
            q: joint positions [rad or m], one per joint.
            frame: end-effector frame {n} (default: :attr:`default_frame`).
            form: ``conventional`` ``[v; w]``, ``screw`` ``[w; v_o]``, ``body`` ``[w_b; v_b]``, or
                ``analytical``: linear rows, then the rates of ``orientation``
                (:mod:`jacserve.kinematics.analytical`).
            expressed_in: for the conventional form, the frame {k} whose axes the rows use
                (Craig's ``^kJ``; default the base). The screw form is always in {0}, the body in {n}.
            rows: task-row selection, e.g. ``"vx,vy"`` (default all six).
            point: the Jacobian of this point fixed on ``frame``, x, y, z [m] in ``frame``'s
                coordinates (:mod:`jacserve.kinematics.point`).
            orientation: with ``form="analytical"``: ``rpy``, ``quaternion`` or ``exponential``.
        """
        if point is None and orientation is None:  # one Pinocchio call, planned once per request
            return self._single.jacobian(q, frame, form, expressed_in, rows)
        return self._single.variant(q, frame, form, expressed_in, rows, point, orientation)

    def jacobian_dot(
        self,
        q,
        qdot,
        frame: str | None = None,
        form: str | Form = Form.CONVENTIONAL,
        expressed_in: str | None = None,
        rows=None,
        point=None,
        orientation: str | None = None,
    ) -> JacobianDotResult:
        """``J̇ = d/dt J_form(q + t q̇)`` at t = 0: the Jacobian's rate along the joint rates ``qdot``.

        Arguments as for :meth:`jacobian` (every form, the analytical one with its ``orientation``),
        with ``qdot`` the joint rates [rad/s or m/s]. See :mod:`jacserve.kinematics.jacobian_dot`.
        """
        return self._single.jacobian_dot(q, qdot, frame, form, expressed_in, rows, point, orientation)

    def acceleration(
        self, q, qdot, qddot, frame: str | None = None, expressed_in: str | None = None, rows=None, point=None
    ) -> AccelerationResult:
        """``[a; α] = J q̈ + J̇ q̇``: classical acceleration of ``frame``'s origin (or ``point``), and ``α``.

        Args:
            q: joint positions [rad or m].
            qdot: joint rates [rad/s or m/s].
            qddot: joint accelerations [rad/s² or m/s²].
            frame: the end-effector frame (default :attr:`default_frame`).
            expressed_in: the frame whose axes the result uses (default the base).
            rows: components, e.g. ``"ax,ay"`` (or the twist labels ``vx,vy``).
            point: a point fixed on ``frame``, x, y, z [m] in its coordinates.
        """
        st, frame = self.state(q), self.resolve_frame(frame)
        res = _acceleration.acceleration(st, qdot, qddot, frame, expressed_in, rows, point)
        return result_warnings.annotate(self, res)

    def inverse_acceleration(
        self,
        q,
        qdot,
        acceleration,
        frame: str | None = None,
        rows=None,
        expressed_in: str | None = None,
        method: str = "auto",
        damping: float | None = None,
        tol: float | None = None,
        point=None,
    ) -> InverseAccelerationResult:
        """Joint accelerations for a commanded ``[a; α]``: ``J q̈ = [a; α] - J̇ q̇`` by the m-vs-n case.

        ``rows`` defaults to :attr:`default_rows`; ``method``, ``damping`` and ``tol`` as for
        :meth:`inverse_velocity`; ``point`` x,y,z [m] in ``frame``'s coordinates: the commanded
        acceleration is that point's. See :mod:`jacserve.analysis.acceleration`.
        """
        st, frame, rows = self._task(q, frame, rows)
        args = (qdot, acceleration, frame, rows, expressed_in, method, damping, tol, point)
        res = _acceleration.inverse_acceleration(st, *args)
        return result_warnings.annotate(self, res)

    def jacobian_matrix(
        self,
        q,
        frame: str | None = None,
        form: str | Form = Form.CONVENTIONAL,
        expressed_in: str | None = None,
        rows=None,
    ) -> np.ndarray:
        """The bare ``(m, n)`` matrix of :meth:`jacobian` (same arguments), for tight loops.

        One Pinocchio ``computeFrameJacobian``, the request resolved once (:mod:`jacserve.kinematics.single`);
        ``q`` is checked for its length and for being finite, like everywhere else. A bare array
        carries no warnings: :meth:`jacobian`'s result does (q outside the limits, a singularity).
        """
        return self._single.matrix(q, frame, form, expressed_in, rows)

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
            out: optional float64 ``(N, m, n)`` buffer, overwritten and returned (reuse it across calls);
                if ``Q`` holds a non-finite value, :class:`~jacserve.ConfigurationError` (naming the first
                row and joint) is raised and ``out``'s contents are unspecified (the kernel checks
                ``Q`` as it computes, instead of a pass of its own over ``Q`` first).
            method: ``fast`` (the compiled batched kernel of :mod:`jacserve.kinematics.fast`; the NumPy
                native path where numba is unavailable), ``native`` (the NumPy native path,
                :func:`jacserve.native.jacobian`), ``pinocchio`` (one ``computeFrameJacobian`` per
                configuration) or ``auto``: ``fast`` from :data:`FAST_MIN_BATCH` configurations
                on, ``pinocchio`` below (:func:`jacserve.kinematics.jacobian.batch_method`).
        """
        Q, checked = self.shaped_configurations(Q)  # values checked on the way (by the kernel)
        frame = self.resolve_frame(frame)
        if method == "native":  # the independent reimplementation: verify/'s, no kinematics path
            return reference.jacobians(self, Q, frame, form, expressed_in, rows, out, checked)
        return jacobian.batch_jacobians(self, Q, frame, form, expressed_in, rows, out, method, checked)

    def poses(self, Q, frame: str | None = None, method: str = "auto") -> tuple[np.ndarray, np.ndarray]:
        """Batched ``T_0_frame``: ``R_0_n`` ``(N, 3, 3)`` and ``p_0_n`` ``(N, 3)`` [m] for ``Q`` ``(N, n)``.

        ``method`` as for :meth:`jacobians` (``pinocchio``: one ``forwardKinematics`` per configuration).
        """
        Q, frame = self.quick_configurations(Q), self.resolve_frame(frame)
        if method == "native":  # the independent reimplementation: verify/'s, no kinematics path
            return reference.poses(self, Q, frame)
        return jacobian.batch_poses(self, Q, frame, method)

    @property
    def native(self):
        """The independent native model of the same canonical URDF (:class:`jacserve.native.NativeModel`)."""
        return reference.native_model(self)

    # ------------------------------------------------------------------ analyses
    def _task(self, q, frame: str | None, rows) -> tuple:
        """The state at ``q``, the resolved ``frame`` and the task ``rows`` (default :attr:`default_rows`)."""
        return self.state(q), self.resolve_frame(frame), self.default_rows if rows is None else rows

    def velocity(
        self, q, qdot, frame: str | None = None, form: str | Form = Form.CONVENTIONAL
    ) -> VelocityResult:
        """Direct velocity problem: the twist ``J(q) q̇`` of ``frame`` and every link's velocity."""
        st, frame = self.state(q), self.resolve_frame(frame)
        res = velocity.direct(st, self.configuration(qdot, what="qdot"), frame, form)
        return result_warnings.annotate(self, res)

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
        gain: float | None = None,
    ) -> InverseVelocityResult:
        """Inverse velocity problem: joint rates [rad/s, m/s] producing ``twist`` (selected rows of ``form``).

        ``method`` is ``auto`` (by the m-vs-n case, damped near a singularity), ``exact``, ``pinv``
        or ``dls``; ``damping`` is λ for damped least squares; ``secondary`` a joint motion projected
        into the null space, or ``"manipulability"``: ``gain · ∂w/∂q`` (gain default 1), which climbs
        the task rows' manipulability. See :mod:`jacserve.analysis.velocity`.
        """
        st, frame, rows = self._task(q, frame, rows)
        res = velocity.inverse(
            st, twist, frame, form, rows, expressed_in, method, damping, secondary, tol, gain=gain
        )
        return result_warnings.annotate(self, res)

    def singularity(
        self,
        q,
        frame: str | None = None,
        rows=None,
        expressed_in: str | None = None,
        tol: float | None = None,
        gradient: bool = False,
    ) -> SingularityResult:
        """Singularity report: rank, measures, lost directions, null motions, boundary or interior.

        ``rows`` defaults to :attr:`default_rows` (the bundled planar arms analyse rows vx,vy);
        ``gradient`` adds ``manipulability_gradient``, ``∂w/∂q`` (:meth:`manipulability_gradient`).
        """
        q, frame = self.configuration(q), self.resolve_frame(frame)
        rows = self.default_rows if rows is None else rows
        res = singularity.analyze(self, q, frame, rows, expressed_in, tol)
        if gradient:
            grad = self.manipulability_gradient(q, frame, rows, expressed_in, tol)
            notes = res.notes + ((manipulability.SINGULAR_NOTE,) if np.isnan(grad).any() else ())
            res = res.with_(manipulability_gradient=grad, notes=notes)
        return result_warnings.annotate(self, res)

    def manipulability_gradient(
        self,
        q,
        frame: str | None = None,
        rows=None,
        expressed_in: str | None = None,
        tol: float | None = None,
    ) -> np.ndarray:
        """``∂w/∂q`` ``(n,)`` of the manipulability ``w = sqrt(det(J Jᵀ))`` of the task rows, analytic.

        J is the conventional Jacobian of ``frame`` (in {0}, or ``expressed_in``), ``rows`` selected
        (default :attr:`default_rows`). NaN entries at a singularity, where w is not differentiable.
        See :mod:`jacserve.analysis.manipulability`.
        """
        st, frame, rows = self._task(q, frame, rows)
        return manipulability.manipulability_gradient(st, frame, rows, expressed_in, tol)[1]

    def force_capacity(self, q, frame: str | None = None, direction=None, rows=None) -> CapacityResult:
        """The force capacity from the URDF effort limits (:mod:`jacserve.analysis.capacity`).

        Args:
            q: joint positions [rad or m].
            frame: the end-effector frame; the pure force acts at its origin.
            direction: ``(dx, dy, dz)`` in base axes: the largest force along it and the limiting
                joint; ``None``: the weakest direction (the force the arm can exert in every direction).
            rows: task rows whose linear labels are the force components of the polytope and the
                ellipsoid (default :attr:`default_rows`: ``fx, fy`` for the bundled planar arms).
        """
        res = capacity.force_capacity(self.state(q), self.resolve_frame(frame), direction, rows)
        return result_warnings.annotate(self, res)

    def inverse_statics(self, q, tau, frame: str | None = None, rows=None) -> InverseStaticsResult:
        """The tip wrench (conventional pairing) balanced by joint torques ``tau`` (least squares)."""
        res = statics.inverse_statics(self.state(q), tau, self.resolve_frame(frame), rows)
        return result_warnings.annotate(self, res)

    def statics(
        self,
        q,
        wrench,
        frame: str | None = None,
        pairing: str | Form = Form.CONVENTIONAL,
        gravity: bool = False,
        wrench_frame: str | None = None,
        point=None,
        gravity_vector=None,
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
            gravity_vector: the gravity of ``gravity``, ``(gx, gy, gz)`` [m/s²] in base axes
                (default ``(0, 0, -9.81)``; giving it implies ``gravity``), reported as ``gravity_vector``.
        """
        st, frame = self.state(q), self.resolve_frame(frame)
        res = statics.joint_torques(st, wrench, frame, pairing, gravity, wrench_frame, point, gravity_vector)
        return result_warnings.annotate(self, res)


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
    """Build a :class:`Robot` from URDF text (validated and canonicalised first).

    MJCF text (a ``<mujoco>`` root) is read too, as an upload: it may reference no file
    (:mod:`jacserve.model.mjcf`).
    """
    if mjcf.is_mjcf(text):
        canonical = mjcf.canonicalize_mjcf(
            text, source=str(source or name or "MJCF"), lock=lock, limits=limits
        )
        return Robot(canonical, name=name, default_frame=frame, source=source, default_rows=rows)
    canonical = canonicalize(text, source=str(source or name or "URDF"), lock=lock, limits=limits)
    robot = Robot(canonical, name=name, default_frame=frame, source=source, default_rows=rows)
    raw = text.encode() if isinstance(text, str) else bytes(text)
    robot.visual_source = VisualSource(raw, Path(source) if source is not None else None)
    return robot


def load(
    spec: str | Path,
    *,
    frame: str | None = None,
    lock: Mapping[str, float] | None = None,
    xacro_args=None,
    package_paths=None,
) -> Robot:
    """Load a MODEL: a URDF, ``.xacro`` or MJCF path, a bundled model name or an example-robot-data name.

    Args:
        spec: e.g. ``"ur5"``, ``"planar-2r"``, ``"path/to/arm.urdf"``, ``"path/to/arm.urdf.xacro"`` or
            ``"path/to/arm.xml"`` (MJCF, MuJoCo's XML: its includes and assets under its folder).
        frame: override the default end-effector frame.
        lock: joints to hold fixed, name -> value [rad or m] (added to the registry's own locks).
        xacro_args: a ``.xacro`` file's arguments: ``["name:=value", …]`` or a mapping.
        package_paths: folders where ``$(find PKG)`` / ``package://PKG`` look for PKG, before
            ``ROS_PACKAGE_PATH`` (:mod:`jacserve.model.xacro`): a ``.xacro`` file's includes, and
            the meshes of any MODEL's visuals (:mod:`jacserve.model.visuals`).
    """
    resolved = resolve(str(spec))
    entry: ModelEntry | None = resolved.entry
    locks = dict(entry.lock) if entry else {}
    locks.update(lock or {})
    name = resolved.name
    if xacro.is_xacro(resolved.path):  # expanded by the xacro package, then loaded as its URDF
        text = xacro.expand(resolved.path, xacro_args, package_paths).encode()
        name = name.removesuffix(".urdf")  # arm.urdf.xacro is the model "arm"
    elif xacro_args:
        raise InputError(f"xacro arguments apply to a .xacro MODEL, not to {spec}", field="xacro_args")
    else:
        xacro.package_roots(package_paths)  # each must be a folder: one line naming those that are not
        try:
            text = resolved.path.read_bytes()
        except OSError as exc:
            raise URDFError(f"cannot read {resolved.path}: {exc.strerror}") from None
        if mjcf.is_mjcf(text):  # MuJoCo's XML: compiled by MuJoCo's rules into a canonical URDF
            canonical = mjcf.canonicalize_mjcf(
                text, source=str(resolved.path), folder=resolved.path.resolve().parent, lock=locks
            )
            return Robot(canonical, name=name, default_frame=frame, source=resolved.path)
    robot = load_urdf(
        text,
        name=name,
        frame=frame if frame is not None else (entry.default_frame if entry else None),
        lock=locks,
        source=resolved.path,
        rows=entry.default_rows if entry else None,
    )
    robot.visual_source = VisualSource(
        text, resolved.path, tuple(Path(p).expanduser() for p in package_paths or ()), resolved.package_dirs
    )
    return robot
