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

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pinocchio as pin

from .analysis import singularity, statics, velocity
from .core.conventions import Form
from .core.errors import URDFError
from .core.results import (
    InverseStaticsResult,
    InverseVelocityResult,
    JacobianResult,
    SingularityResult,
    StaticsResult,
    VelocityResult,
)
from .kinematics import jacobian
from .kinematics.jacobian import FAST_MIN_BATCH
from .kinematics.model import KinematicModel
from .model.registry import ModelEntry, resolve
from .model.tree import JointInfo
from .model.urdf import ParseLimits, canonicalize

__all__ = ["FAST_MIN_BATCH", "JointInfo", "Robot", "load", "load_urdf"]

_FLOAT64 = np.dtype(np.float64)
_isfinite = math.isfinite  # on a Python float: ~20x cheaper than np.isfinite
_new_result = object.__new__
_set_fields = object.__setattr__  # a frozen dataclass refuses setattr; object's own one does not
_frame_jacobian = pin.computeFrameJacobian
_LOCAL_WORLD_ALIGNED = pin.LOCAL_WORLD_ALIGNED  # Pinocchio's reference of the conventional form in {0}
_CACHED_SPECS = 256  # resolved Jacobian requests kept per robot


class Robot(KinematicModel):
    """A fixed-base URDF arm on Pinocchio, with every analysis one method away.

    The structure (``name``, ``joints``, ``joint_names``, ``n``, ``frames``, ``base_frame``,
    ``default_frame``, ``default_rows``, ``limits()``, ``chain(frame)``, ``configuration(q)``, …)
    and the Pinocchio handles (``model``, ``frame_id``, ``state(q)``, ``pose(q, frame)``,
    ``native``) come from :class:`~jacserve.kinematics.model.KinematicModel`.
    """

    def __init__(self, urdf, **kwargs) -> None:
        super().__init__(urdf, **kwargs)
        self._specs: dict = {}  # (frame, form, expressed_in, rows) -> jacobian.JacobianSpec
        self._last_request: tuple | None = None  # jacobian_matrix's previous request and its spec
        self._last_labelled: tuple | None = None  # jacobian's previous request, its spec and labels
        self._labels: dict = {}  # id(spec) -> (spec, the label fields of its JacobianResult)

    # ------------------------------------------------------------------ Jacobians
    def jacobian(
        self,
        q,
        frame: str | None = None,
        form: str | Form = Form.CONVENTIONAL,
        expressed_in: str | None = None,
        rows=None,
    ) -> JacobianResult:
        """The Jacobian of ``frame`` at ``q`` in ``form`` (see :mod:`jacserve.core.conventions`).

        Args:
            q: joint positions [rad or m], one per joint.
            frame: end-effector frame {n} (default: :attr:`default_frame`).
            form: ``conventional`` ``[v; w]``, ``screw`` ``[w; v_o]`` or ``body`` ``[w_b; v_b]``.
            expressed_in: for the conventional form, the frame {k} whose axes the rows use
                (Craig's ``^kJ``; default the base). The screw form is always in {0}, the body in {n}.
            rows: task-row selection, e.g. ``"vx,vy"`` (default all six).
        """
        # q checked as in jacobian_matrix (inlined: a method call is a tenth of the whole), then copied:
        # the result keeps its own q.
        if (
            type(q) is not np.ndarray
            or q.dtype is not _FLOAT64
            or q.shape != self._q_shape
            or not _isfinite(sum(q.tolist()))  # NaN or inf anywhere (an overflowing sum: checked fully)
        ):
            q = self.configuration(q)
        q = q.copy()
        last = self._last_labelled
        if (  # the same request as the previous call (see jacobian_matrix)
            last is not None
            and last[0] is frame
            and last[1] is form
            and last[2] is expressed_in
            and last[3] is rows
            and (rows is None or type(rows) is str)
        ):
            spec, labelled, direct = last[4], last[5], last[6]
        else:
            spec, labelled = self._labelled_request(frame, form, expressed_in, rows)
            direct = spec.fid if self.q_is_pinocchio and spec.bare else None  # as in jacobian_matrix
            self._last_labelled = (frame, form, expressed_in, rows, spec, labelled, direct)
        try:
            data = self._local.data  # this thread's pin.Data (self.data(), without the call)
        except AttributeError:
            data = self.data()
        if direct is not None:
            matrix = _frame_jacobian(self.model, data, q, direct, _LOCAL_WORLD_ALIGNED)
        else:
            matrix = jacobian.pinocchio_matrix(self, data, self.q_pin(q), spec)
        # Every field given (the labels precomputed per request): the frozen __init__ without its cost.
        values = labelled.copy()  # (a copy and two stores: half the cost of a {**labelled, ...} display)
        values["matrix"] = matrix
        values["q"] = q
        result = _new_result(JacobianResult)
        _set_fields(result, "__dict__", values)
        return result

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
        if (  # the same request as the previous call, by identity of immutable arguments (~0.4 µs saved)
            last is not None
            and last[0] is frame
            and last[1] is form
            and last[2] is expressed_in
            and last[3] is rows
            and (rows is None or type(rows) is str)  # a list may have changed in place since
        ):
            spec, direct = last[4], last[5]
        else:
            spec = self._jacobian_spec(frame, form, expressed_in, rows)
            # conventional in {0}, all rows, q as Pinocchio's: Pinocchio's matrix as it is, for this frame id
            direct = spec.fid if self.q_is_pinocchio and spec.bare else None
            self._last_request = (frame, form, expressed_in, rows, spec, direct)
        if (
            type(q) is not np.ndarray
            or q.dtype is not _FLOAT64
            or q.shape != self._q_shape
            or not _isfinite(sum(q.tolist()))  # NaN or inf anywhere (an overflowing sum: checked fully)
        ):
            q = self.configuration(q)
        try:
            data = self._local.data  # this thread's pin.Data (self.data(), without the call)
        except AttributeError:
            data = self.data()
        if direct is not None:
            return _frame_jacobian(self.model, data, q, direct, _LOCAL_WORLD_ALIGNED)
        return jacobian.pinocchio_matrix(self, data, self.q_pin(q), spec)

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
            method: ``fast`` (the compiled batched kernel of :mod:`jacserve.kinematics.fast`; the NumPy
                native path where numba is unavailable), ``native`` (the NumPy native path,
                :func:`jacserve.native.jacobian`), ``pinocchio`` (one ``computeFrameJacobian`` per
                configuration) or ``auto``: ``fast`` from :data:`FAST_MIN_BATCH` configurations
                on, ``pinocchio`` below (where the kernel's fixed cost per call outweighs it).
        """
        Q = self.quick_configurations(Q)
        frame = self.resolve_frame(frame)
        return jacobian.batch_jacobians(self, Q, frame, form, expressed_in, rows, out, method)

    def poses(self, Q, frame: str | None = None, method: str = "auto") -> tuple[np.ndarray, np.ndarray]:
        """Batched ``T_0_frame``: ``R_0_n`` ``(N, 3, 3)`` and ``p_0_n`` ``(N, 3)`` [m] for ``Q`` ``(N, n)``.

        ``method`` as for :meth:`jacobians` (``pinocchio``: one ``forwardKinematics`` per configuration).
        """
        return jacobian.batch_poses(self, self.quick_configurations(Q), self.resolve_frame(frame), method)

    def _labelled_request(self, frame, form, expressed_in, rows) -> tuple[jacobian.JacobianSpec, dict]:
        """The resolved request and the label fields of its :class:`JacobianResult` (cached with it)."""
        spec = self._jacobian_spec(frame, form, expressed_in, rows)
        cached = self._labels.get(id(spec))
        if cached is None or cached[0] is not spec:
            fields = {
                "rows": spec.labels,
                "joints": self.joint_names,
                "form": spec.form.value,
                "frame": spec.frame,
                "expressed_in": spec.expressed_in,
                "reference_point": spec.reference_point,
                "model": self.name,
                "crosscheck": None,
            }
            if len(self._labels) >= _CACHED_SPECS:
                self._labels.clear()
            cached = self._labels[id(spec)] = (spec, fields)  # the spec is kept: its id stays unique
        return spec, cached[1]

    def _jacobian_spec(self, frame, form, expressed_in, rows) -> jacobian.JacobianSpec:
        """The resolved request, cached by value per (frame, form, expressed_in, rows)."""
        try:
            key = (frame, form, expressed_in, rows if rows is None or isinstance(rows, str) else tuple(rows))
            spec = self._specs.get(key)
        except TypeError:  # unhashable row labels: resolve without the cache
            key, spec = None, None
        if spec is None:
            spec = jacobian.jacobian_spec(self, self.resolve_frame(frame), form, expressed_in, rows)
            if key is not None:
                if len(self._specs) >= _CACHED_SPECS:
                    self._specs.clear()
                self._specs[key] = spec
        return spec

    # ------------------------------------------------------------------ analyses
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
        into the null space. See :mod:`jacserve.analysis.velocity`.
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
