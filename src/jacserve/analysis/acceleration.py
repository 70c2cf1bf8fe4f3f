r"""End-effector accelerations: ``[a; α] = J q̈ + J̇ q̇`` and its inverse, by the m-vs-n case.

Direct: ``J`` and ``J̇`` are the conventional form in {0} (:mod:`jacserve.kinematics.jacobian_dot`),
so ``J q̇ = [ṗ_n; ω]`` and its time derivative is ``[p̈_n; ω̇]``: ``a`` is the classical
acceleration of the origin of {n} (or of a point on it), the second derivative of its position,
and ``α = ω̇`` the angular acceleration. ``bias = J̇ q̇`` is the part the joint rates alone give
(centripetal and Coriolis terms). Pinocchio's ``getFrameClassicalAcceleration`` after
``forwardKinematics(q, q̇, q̈)`` is the same vector; its ``getFrameAcceleration`` is the spatial
acceleration, whose linear part lacks ``ω x v_n``.

With ``expressed_in`` {k} the same vectors are given in {k}'s axes, ``R_k_0 [a; α]`` and
``R_k_0 J̇_0 q̇``: the acceleration of {n} seen from the base, not the derivative of components
along {k}'s moving axes (which ``d/dt (J_k q̇)`` would be).

Inverse: ``J_k q̈ = [a; α] - bias`` for the commanded rows, solved by
:func:`jacserve.analysis.velocity.inverse` (exact, minimum-norm or least squares by case, damped
near a singularity, every decision on the scaled Jacobian): the minimum norm is the plain one,
``numpy.linalg.pinv(J) @ (a - J̇ q̇)``; least squares weighs the residual in the scaled rows. The
result's ``method`` says which was computed.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..core.conventions import Form, reference_point, select_rows
from ..core.errors import InputError
from ..core.results import AccelerationResult, InverseAccelerationResult
from ..kinematics.jacobian import natural_frame
from ..kinematics.jacobian_dot import conventional_dot
from ..kinematics.point import parse_point, point_words
from . import velocity

if TYPE_CHECKING:  # pragma: no cover
    from ..kinematics.state import KinematicState

__all__ = ["ACCELERATION_LABELS", "acceleration", "acceleration_rows", "inverse_acceleration"]

#: Components of ``[a; α]``: rows 0:3 linear acceleration [m/s²], rows 3:6 angular acceleration [rad/s²].
ACCELERATION_LABELS: tuple[str, ...] = ("ax", "ay", "az", "alphax", "alphay", "alphaz")
_TWIST_OF = dict(zip(ACCELERATION_LABELS, ("vx", "vy", "vz", "wx", "wy", "wz")))


def acceleration_rows(rows) -> tuple[tuple[int, ...], tuple[str, ...]]:
    """Indices into ``[a; α]`` and labels of a row selection.

    Labels ``ax … alphaz``, the twist labels they pair with (``vx`` is ``ax``, ``wz`` is ``alphaz``),
    or the groups ``all``, ``linear``, ``angular``, ``planar``; the order given is kept.
    """
    if rows is None:
        return tuple(range(6)), ACCELERATION_LABELS
    tokens = rows.split(",") if isinstance(rows, str) else [str(r) for r in rows]
    twist = [_TWIST_OF.get(t.strip().lower(), t.strip().lower()) for t in tokens]
    try:
        idx, _ = select_rows(",".join(twist), Form.CONVENTIONAL)
    except InputError as exc:
        raise InputError(
            f"{exc}; or acceleration rows {', '.join(ACCELERATION_LABELS)}".replace("task row", "row"),
            field="rows",
        ) from None
    return idx, tuple(ACCELERATION_LABELS[i] for i in idx)


def _frame_words(state: KinematicState, frame: str, expressed_in, r) -> tuple[str, str]:
    model = state.model
    natural = natural_frame(Form.CONVENTIONAL, frame, model.base_frame, expressed_in)
    model.frame_id(natural)
    words = (
        reference_point(Form.CONVENTIONAL, frame, model.base_frame) if r is None else point_words(frame, r)
    )
    return natural, words


def _parts(state: KinematicState, frame: str, qdot, natural: str, r) -> tuple[np.ndarray, np.ndarray]:
    """``J`` (conventional in {0}, or {k}'s axes) and the bias ``J̇_0 q̇`` in the same axes."""
    J_0, J_0_dot = conventional_dot(state, frame, qdot, r)
    bias = J_0_dot @ qdot
    if natural == state.model.base_frame:
        return J_0, bias
    R_k_0 = state.pose(natural).R.T
    # Re-express both blocks of J and of the bias in {k}'s axes (the vectors stay those of the base).
    return np.vstack((R_k_0 @ J_0[:3], R_k_0 @ J_0[3:])), np.r_[R_k_0 @ bias[:3], R_k_0 @ bias[3:]]


def acceleration(
    state: KinematicState,
    qdot,
    qddot,
    frame: str,
    expressed_in: str | None = None,
    rows=None,
    point=None,
) -> AccelerationResult:
    """``[a; α] = J q̈ + J̇ q̇`` of ``frame`` (or of ``point`` on it, [m] in its frame); module docstring."""
    model = state.model
    qdot = model.configuration(qdot, what="qdot")
    qddot = model.configuration(qddot, what="qddot")
    r = parse_point(point)
    natural, words = _frame_words(state, frame, expressed_in, r)
    idx, labels = acceleration_rows(rows)
    J, bias = _parts(state, frame, qdot, natural, r)
    acc = J @ qddot + bias
    return AccelerationResult(
        acceleration=acc[list(idx)],
        rows=labels,
        bias=bias[list(idx)],
        joints=model.joint_names,
        frame=frame,
        expressed_in=natural,
        reference_point=words,
        q=state.q.copy(),
        qdot=qdot.copy(),
        qddot=qddot.copy(),
        model=model.name,
        point=r,
    )


def inverse_acceleration(
    state: KinematicState,
    qdot,
    acceleration,
    frame: str,
    rows=None,
    expressed_in: str | None = None,
    method: str = "auto",
    damping: float | None = None,
    tol: float | None = None,
    point=None,
) -> InverseAccelerationResult:
    """Joint accelerations for a commanded ``[a; α]`` (selected ``rows``): ``J q̈ = [a; α] - J̇ q̇``.

    ``point`` [m, in ``frame``'s coordinates]: ``a`` is the classical acceleration of that point
    fixed on the frame, and J, J̇ are its Jacobian and J̇ (as :func:`acceleration` takes them).
    """
    model = state.model
    qdot = model.configuration(qdot, what="qdot")
    r = parse_point(point)
    natural, words = _frame_words(state, frame, expressed_in, r)
    idx, labels = acceleration_rows(rows)
    a = np.array(acceleration, dtype=float).reshape(-1)
    if a.shape != (len(idx),) or not np.all(np.isfinite(a)):
        raise InputError(
            f"the acceleration needs {len(idx)} finite values for rows {','.join(labels)}",
            field="acceleration",
        )
    _, bias = _parts(state, frame, qdot, natural, r)
    bias = bias[list(idx)]
    twist_rows = tuple(_TWIST_OF[label] for label in labels)
    # The same solver as inverse velocity, on J of these rows (of P), for the right-hand side a - J̇ q̇.
    sol = velocity.inverse(
        state,
        a - bias,
        frame,
        Form.CONVENTIONAL,
        twist_rows,
        expressed_in,
        method,
        damping,
        None,
        tol,
        point=r,
    )
    return InverseAccelerationResult(
        qddot=sol.qdot,
        joints=model.joint_names,
        acceleration=a,
        rows=labels,
        bias=bias,
        residual=sol.residual,
        residual_norm=sol.residual_norm,
        method=sol.method.replace("ẋ", "(a - J̇ q̇)"),
        case=sol.case,
        rank=sol.rank,
        condition_number=sol.condition_number,
        damping=sol.damping,
        null_space=sol.null_space,
        frame=frame,
        expressed_in=natural,
        reference_point=words,
        q=state.q.copy(),
        qdot=qdot.copy(),
        notes=sol.notes,
        model=model.name,
        point=r,
    )
