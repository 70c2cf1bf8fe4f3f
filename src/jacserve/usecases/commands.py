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

from ..core.conventions import LINEAR_FIRST, Form, Order, parse_order, row_labels, wrench_labels
from ..core.errors import InputError
from ..core.results import (
    CheckReport,
    InverseStaticsResult,
    InverseVelocityResult,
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
    "check",
    "default_rows_kind",
    "inverse_velocity",
    "jacobian",
    "rows_note",
    "singularity",
    "statics",
    "transform",
    "velocity",
]


def _checked(robot: Robot, result, wanted: bool):
    """``result``, with the native implementation's residual attached when ``wanted``."""
    if not wanted:
        return result
    from ..verify import crosscheck  # Pinocchio-facing: imported on use (the server process never does)

    return result.with_(crosscheck=crosscheck.verify(robot, result))


def jacobian(
    robot: Robot, q, frame=None, form="conventional", expressed_in=None, rows=None, crosscheck: bool = False
) -> JacobianResult:
    """``jacserve jacobian``: the labelled Jacobian (optionally with its native residual)."""
    return _checked(robot, robot.jacobian(q, frame, form, expressed_in, rows), crosscheck)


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
) -> InverseVelocityResult:
    """``jacserve inverse-velocity``: joint rates for a commanded twist, by the m-vs-n case."""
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
) -> StaticsResult | InverseStaticsResult:
    """``jacserve statics``: ``tau = J^T F`` for a tip ``wrench``, or (``tau``) the wrench it balances.

    The rules: exactly one of ``wrench`` and ``tau``; ``rows`` selects the wrench components of
    inverse statics only (a wrench has all six); ``pairing``, ``gravity``, ``wrench_frame``,
    ``point`` and ``crosscheck`` apply to a wrench only.
    """
    if (wrench is None) == (tau is None):
        raise InputError(
            "give a wrench (torques for a tip wrench) or tau (the wrench they balance)", field="wrench"
        )
    if tau is not None:
        for name, value, default in (("pairing", pairing, "conventional"), ("gravity", gravity, False)):
            if value != default:
                raise InputError(
                    f"{name} applies to a wrench; inverse statics (tau) uses the conventional pairing",
                    field=name,
                )
        for name, value in (("wrench_frame", wrench_frame), ("point", point), ("crosscheck", crosscheck)):
            if value is not None and value is not False:
                raise InputError(f"{name} applies to a wrench, not to inverse statics (tau)", field=name)
        return robot.inverse_statics(q, robot.configuration(tau, what="tau"), frame=frame, rows=rows)
    if rows is not None:
        raise InputError(
            "rows selects the wrench components of inverse statics (tau); a wrench has all six", field="rows"
        )
    result = robot.statics(
        q, wrench, frame=frame, pairing=pairing, gravity=gravity, wrench_frame=wrench_frame, point=point
    )
    if wrench_frame is not None or point is not None:
        given = WrenchGiven(
            np.array(wrench, dtype=float), wrench_frame, None if point is None else np.array(point)
        )
        result = result.with_(wrench_given=given)
    return _checked(robot, result, crosscheck)


def singularity(robot: Robot, q, frame=None, rows=None, expressed_in=None, tol=None) -> SingularityResult:
    """``jacserve singularity``: rank, measures, lost directions, null motions, boundary or interior.

    Without ``rows``, the model's default rows (:func:`rows_note` says which, and hints at
    ``rows`` where a planar arm loaded from a path analyses all six).
    """
    result = robot.singularity(q, frame, rows, expressed_in, tol)
    note = rows_note(robot, rows, result.frame)
    return result.with_(notes=(*result.notes, note)) if note else result


_PLANAR_ROWS = ("vx", "vy", "wz")  # what an arm whose joint axes are all along base z can move
_ACTIVE = 1e-12  # a row whose entries stay below this [m/rad, rad/rad] on every sample never moves


def default_rows_kind(robot: Robot, rows, frame: str | None = None) -> str | None:
    """Which default the task rows are: ``model``, ``planar`` or ``None`` (``rows`` were given).

    A named planar arm analyses its bundled default rows (``vx,vy``): ``model``. The same URDF
    loaded from its path has no such default and analyses all six rows, where a singularity in
    its plane need not lower the rank: ``planar``, when the model has no default rows and its
    Jacobian only ever moves ``vx, vy, wz`` (judged on random configurations). ``None`` otherwise.
    """
    if rows is not None:
        return None
    if robot.default_rows is not None:
        return "model"
    # The rows any joint moves, on seeded random configurations (no import here: the service's
    # sandboxed workers run this after their imports are sealed).
    J = robot.jacobians(robot.random_configurations(16, np.random.default_rng(0)), frame)
    moving = tuple(r for r, k in zip(LINEAR_FIRST, np.max(np.abs(J), axis=(0, 2)) > _ACTIVE) if k)
    return "planar" if moving == _PLANAR_ROWS else None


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
