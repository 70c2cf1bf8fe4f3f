"""The use cases, by their CLI names: what ``jacserve COMMAND`` and ``POST /v1/models/{id}/COMMAND`` run.

Each function takes the arguments as both front ends name them (the CLI's flags without ``--``,
the service's JSON fields), applies the rules that tie several arguments together — written
here once — and returns the typed result of :mod:`jacserve.core.results`, whose ``to_dict()`` is
the JSON both answer. Errors are :class:`~jacserve.core.errors.JacserveError` with ``field`` naming
the argument; each front end says it in its own words.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..core.conventions import Form, Order, parse_order, row_labels, wrench_labels
from ..core.errors import InputError
from ..core.results import (
    AccelerationResult,
    CapacityResult,
    CheckReport,
    InverseAccelerationResult,
    InverseStaticsResult,
    InverseVelocityResult,
    JacobianDotResult,
    JacobianResult,
    SingularityResult,
    StaticsResult,
    TransformResult,
    VelocityResult,
    WrenchGiven,
)
from ..core.spatial import as_pose, twist_transform, wrench_transform

if TYPE_CHECKING:  # pragma: no cover
    from ..robot import Robot

__all__ = [
    "acceleration",
    "check",
    "default_rows_kind",
    "inverse_acceleration",
    "inverse_velocity",
    "jacobian",
    "jacobian_dot",
    "rows_note",
    "singularity",
    "statics",
    "transform",
    "velocity",
]


def _checked(robot: Robot, result, wanted: bool):
    """``result`` with its warnings, and the native implementation's residual attached when ``wanted``."""
    from ..analysis import result_warnings  # Pinocchio-facing: imported on use, like the cross-check

    result = result_warnings.annotate(robot, result)  # q outside limits, near a singularity, damping
    if not wanted:
        return result
    from ..verify import crosscheck  # Pinocchio-facing: imported on use (the server process never does)

    return result.with_(crosscheck=crosscheck.verify(robot, result))


def jacobian(
    robot: Robot,
    q,
    frame=None,
    form="conventional",
    expressed_in=None,
    rows=None,
    crosscheck: bool = False,
    point=None,
    orientation=None,
) -> JacobianResult:
    """``jacserve jacobian``: the labelled Jacobian (optionally with its native residual).

    ``point`` (x, y, z [m] on ``frame``) gives a point's Jacobian; ``form="analytical"`` with an
    ``orientation`` the analytical Jacobian. The native residual covers the plain forms only.
    """
    if crosscheck and (point is not None or form == "analytical"):
        raise InputError(
            "crosscheck covers the conventional, screw and body Jacobians of a frame; for a point or "
            "the analytical form, jacserve check and the tests compare against finite differences",
            field="crosscheck",
        )
    J = robot.jacobian(q, frame, form, expressed_in, rows, point=point, orientation=orientation)
    return _checked(robot, J, crosscheck)


def velocity(
    robot: Robot, q, qdot, frame=None, form="conventional", crosscheck: bool = False
) -> VelocityResult:
    """``jacserve velocity``: the direct velocity problem."""
    qdot = robot.configuration(qdot, what="qdot")
    return _checked(robot, robot.velocity(q, qdot, frame, form), crosscheck)


def inverse_velocity(
    robot: Robot,
    q,
    twist,
    frame=None,
    form="conventional",
    rows=None,
    expressed_in=None,
    method: str = "auto",
    damping: float | None = None,
    secondary=None,
    tol: float | None = None,
    gain: float | None = None,
) -> InverseVelocityResult:
    """``jacserve inverse-velocity``: joint rates for a commanded twist, by the m-vs-n case.

    ``secondary`` is a joint motion or ``"manipulability"`` (then ``gain``, default 1, scales ∂w/∂q).
    """
    return robot.inverse_velocity(
        q,
        twist,
        frame=frame,
        form=form,
        rows=rows,
        expressed_in=expressed_in,
        method=method,
        damping=damping,
        secondary=secondary,
        tol=tol,
        gain=gain,
    )


def statics(
    robot: Robot,
    q,
    wrench=None,
    tau=None,
    frame=None,
    pairing="conventional",
    gravity: bool = False,
    wrench_frame=None,
    point=None,
    rows=None,
    crosscheck: bool = False,
    capacity: bool = False,
    direction=None,
    gravity_vector=None,
) -> StaticsResult | InverseStaticsResult | CapacityResult:
    """``jacserve statics``: ``tau = J^T F`` for a tip ``wrench``, the wrench ``tau`` balances, or capacity.

    With ``capacity``: the force capacity from the URDF effort limits (:mod:`jacserve.analysis.capacity`).

    The rules: exactly one of ``wrench``, ``tau`` and ``capacity``; ``rows`` selects the wrench
    components of inverse statics, or the force components of the capacity (a wrench has all
    six); ``direction`` applies to the capacity only; ``pairing``, ``gravity``, ``gravity_vector``
    (which implies ``gravity``), ``wrench_frame``, ``point`` and ``crosscheck`` to a wrench only.
    """
    if capacity:
        for name, value in (("wrench_frame", wrench_frame), ("point", point)):
            if value is not None:
                raise InputError(
                    f"{name} applies to a wrench; the force capacity is of the frame origin (capacity)",
                    field=name,
                )
        return _capacity(
            robot, q, wrench, tau, frame, direction, rows, pairing, gravity, gravity_vector, crosscheck
        )
    if direction is not None:
        raise InputError("direction applies to the force capacity (capacity)", field="direction")
    if (wrench is None) == (tau is None):
        raise InputError(
            "give a wrench (torques for a tip wrench), tau (the wrench they balance) or capacity",
            field="wrench",
        )
    if tau is not None:
        for name, value, default in (("pairing", pairing, "conventional"), ("gravity", gravity, False)):
            if value != default:
                raise InputError(
                    f"{name} applies to a wrench; inverse statics (tau) uses the conventional pairing",
                    field=name,
                )
        for name, value in (
            ("wrench_frame", wrench_frame),
            ("point", point),
            ("crosscheck", crosscheck),
            ("gravity_vector", gravity_vector),
        ):
            if value is not None and value is not False:
                raise InputError(f"{name} applies to a wrench, not to inverse statics (tau)", field=name)
        return robot.inverse_statics(q, robot.configuration(tau, what="tau"), frame=frame, rows=rows)
    if rows is not None:
        raise InputError(
            "rows selects the wrench components of inverse statics (tau); a wrench has all six", field="rows"
        )
    result = robot.statics(
        q,
        wrench,
        frame=frame,
        pairing=pairing,
        gravity=gravity,
        wrench_frame=wrench_frame,
        point=point,
        gravity_vector=gravity_vector,
    )
    if wrench_frame is not None or point is not None:
        given = WrenchGiven(
            np.array(wrench, dtype=float), wrench_frame, None if point is None else np.array(point)
        )
        result = result.with_(wrench_given=given)
    return _checked(robot, result, crosscheck)


def singularity(
    robot: Robot, q, frame=None, rows=None, expressed_in=None, tol=None, gradient: bool = False
) -> SingularityResult:
    """``jacserve singularity``: rank, measures, lost directions, null motions, boundary or interior.

    Without ``rows``, the model's default rows (:func:`rows_note` says which, and hints at
    ``rows`` where a planar arm loaded from a path analyses all six). ``gradient`` adds
    ``manipulability_gradient``, the analytic ``∂w/∂q`` of the task rows.
    """
    result = robot.singularity(q, frame, rows, expressed_in, tol, gradient=gradient)
    note = rows_note(robot, rows, result.frame)
    return result.with_(notes=(*result.notes, note)) if note else result


def _capacity(
    robot: Robot, q, wrench, tau, frame, direction, rows, pairing, gravity, gravity_vector, crosscheck
):
    """``statics --capacity``: the force capacity; a wrench, tau and their options do not apply."""
    given = {
        "wrench": wrench is not None,
        "tau": tau is not None,
        "pairing": pairing != "conventional",
        "gravity": bool(gravity),
        "gravity_vector": gravity_vector is not None,
    }
    for name, present in given.items():
        if present:
            raise InputError(
                f"{name} does not apply to the force capacity (capacity: from the effort limits alone)",
                field=name,
            )
    result = robot.force_capacity(q, frame=frame, direction=direction, rows=rows)
    return _checked(robot, result, crosscheck)


_PLANAR_ROWS = ("vx", "vy", "wz")  # what an arm whose joint axes are all along base z can move


def default_rows_kind(robot: Robot, rows, frame: str | None = None) -> str | None:
    """Which default the task rows are: ``model``, ``planar`` or ``None`` (``rows`` were given).

    A named planar arm analyses its bundled default rows (``vx,vy``): ``model``. The same URDF
    loaded from its path has no such default and analyses all six rows, where a singularity in
    its plane need not lower the rank: ``planar``, when the model has no default rows and its
    Jacobian only ever moves ``vx, vy, wz`` (from its joint axes, once per model:
    :meth:`~jacserve.kinematics.model.KinematicModel.moving_rows`). ``None`` otherwise.
    """
    if rows is not None:
        return None
    if robot.default_rows is not None:
        return "model"
    return "planar" if robot.moving_rows(robot.resolve_frame(frame)) == _PLANAR_ROWS else None


def rows_note(robot: Robot, rows, frame: str | None = None) -> str | None:
    """The note that makes the default task rows visible (see :func:`default_rows_kind`), or ``None``."""
    kind = default_rows_kind(robot, rows, frame)
    if kind == "model":
        return (
            f"rows {robot.default_rows}: the default of {robot.name!r} (its natural task); rows all for six"
        )
    if kind == "planar":
        return (
            "this arm is planar (it moves only vx, vy, wz) and all six rows are analysed, where a "
            "singularity in its plane need not lower the rank; for its plane use rows vx,vy (the "
            "bundled planar arms' default) or rows planar (vx,vy,wz)"
        )
    return None


def check(robot: Robot, samples: int = 20, seed: int = 0) -> CheckReport:
    """``jacserve check``: Pinocchio vs native vs finite differences on seeded random configurations."""
    from ..verify import crosscheck

    return crosscheck.check(robot, int(samples), int(seed))


def transform(pose=None, matrix=None, twist=None, wrench=None, order="linear-first") -> TransformResult:
    """``jacserve transform``: the 6×6 twist or wrench transform of a pose ``T_a_b``, optionally applied.

    Args:
        pose: ``x, y, z`` [m], ``roll, pitch, yaw`` [rad] (URDF rpy) of frame b in frame a.
        matrix: or the 4×4 homogeneous ``T_a_b``.
        twist: a twist of frame b, in ``order`` (``[v; w]`` linear-first, ``[w; v]`` angular-first).
        wrench: or a wrench at frame b, in ``order`` (``[f; n]`` linear-first, ``[n; f]`` angular-first).
        order: ``linear-first`` or ``angular-first``.
    """
    if (pose is None) == (matrix is None):
        raise InputError(
            "give the pose T_a_b as x,y,z,roll,pitch,yaw or as a 4×4 matrix, exactly one", field="pose"
        )
    if twist is not None and wrench is not None:
        raise InputError("transform either a twist or a wrench, not both", field="wrench")
    T = _pose(pose, matrix)
    order = parse_order(order)
    ordering = Form.CONVENTIONAL if order is Order.LINEAR_FIRST else Form.SCREW  # [v; w] or [w; v]
    if wrench is not None:
        X, kind, vec = wrench_transform(T, order), "wrench", _six(wrench, "wrench")
        labels = wrench_labels(ordering)
    else:
        X, kind, vec = twist_transform(T, order), "twist", None if twist is None else _six(twist, "twist")
        labels = row_labels(ordering)
    return TransformResult(
        pose={"matrix": T.matrix(), "xyz": T.p, "rpy": T.xyz_rpy()[1]},
        order=order.value,
        kind=kind,
        rows=labels,
        matrix=X,
        input=vec,
        result=None if vec is None else X @ vec,
    )


def _pose(pose, matrix):
    """The pose of six numbers ``x,y,z,roll,pitch,yaw`` or of 16 (a row-major 4×4 matrix)."""
    try:
        values = np.asarray(matrix if matrix is not None else pose, dtype=float)
    except (TypeError, ValueError):
        raise InputError("a pose is numbers: x,y,z,roll,pitch,yaw or a 4×4 matrix", field="pose") from None
    if matrix is not None:
        if values.size != 16:
            raise InputError(f"a pose matrix is 4×4 (16 numbers), got {values.size}", field="matrix")
        return as_pose(values.reshape(4, 4))
    values = values.reshape(-1)
    if values.size != 6:
        raise InputError(f"a pose is 6 numbers x,y,z,roll,pitch,yaw, got {values.size}", field="pose")
    return as_pose(values)


def _six(values, what: str) -> np.ndarray:
    try:
        v = np.array(values, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(f"a {what} is 6 numbers", field=what) from None
    if v.shape != (6,) or not np.all(np.isfinite(v)):
        raise InputError(f"a {what} is 6 finite numbers, got {v.size}", field=what)
    return v


# ---------------------------------------------------------------------------------------- second order
def jacobian_dot(
    robot: Robot,
    q,
    qdot,
    frame=None,
    form="conventional",
    expressed_in=None,
    rows=None,
    point=None,
    orientation=None,
) -> JacobianDotResult:
    """``jacserve jacobian-dot``: ``J̇ = d/dt J_form(q + t q̇)`` at t = 0, labelled like the Jacobian."""
    return robot.jacobian_dot(q, qdot, frame, form, expressed_in, rows, point, orientation)


def acceleration(
    robot: Robot, q, qdot, qddot, frame=None, expressed_in=None, rows=None, point=None
) -> AccelerationResult:
    """``jacserve acceleration``: ``[a; α] = J q̈ + J̇ q̇`` (classical acceleration of the frame origin)."""
    return robot.acceleration(q, qdot, qddot, frame, expressed_in, rows, point)


def inverse_acceleration(
    robot: Robot,
    q,
    qdot,
    acceleration,
    frame=None,
    rows=None,
    expressed_in=None,
    method: str = "auto",
    damping: float | None = None,
    tol: float | None = None,
    point=None,
) -> InverseAccelerationResult:
    """``jacserve inverse-acceleration``: ``q̈`` for a commanded ``[a; α]``, by the m-vs-n case."""
    return robot.inverse_acceleration(
        q,
        qdot,
        acceleration,
        frame=frame,
        rows=rows,
        expressed_in=expressed_in,
        method=method,
        damping=damping,
        tol=tol,
        point=point,
    )
