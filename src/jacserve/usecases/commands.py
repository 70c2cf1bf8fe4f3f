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

from ..analysis.task_rows import default_rows_kind, rows_note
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
    "check_statics_request",
    "default_rows_kind",
    "force_capacity",
    "inverse_acceleration",
    "inverse_statics",
    "inverse_velocity",
    "jacobian",
    "jacobian_dot",
    "rows_note",
    "singularity",
    "statics",
    "statics_problem",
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
    frame=None,
    pairing="conventional",
    gravity: bool = False,
    wrench_frame=None,
    point=None,
    crosscheck: bool = False,
    gravity_vector=None,
    **problem,
) -> StaticsResult:
    """``jacserve statics --wrench``: ``tau = J^T F`` for a tip ``wrench`` (gravity apart, on request).

    ``wrench_frame`` or ``point`` say where the wrench is given; ``gravity_vector`` implies
    ``gravity``; ``crosscheck`` attaches the native implementation's residual.

    The keywords ``tau``, ``capacity``, ``direction`` and ``rows``, which the one statics use case
    took before it was split, are still taken (scripts call it so): the call then goes to
    :func:`statics_problem`, which picks :func:`inverse_statics` or :func:`force_capacity`.
    """
    legacy = set(problem) - {"tau", "capacity", "direction", "rows"}
    if legacy:
        raise TypeError(f"statics() got an unexpected keyword argument {sorted(legacy)[0]!r}")
    if problem or wrench is None:
        given = {"pairing": pairing, "gravity": gravity, "wrench_frame": wrench_frame, "point": point}
        given.update(crosscheck=crosscheck, gravity_vector=gravity_vector, **problem)
        return statics_problem(robot, q, frame=frame, wrench=wrench, **given)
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


def inverse_statics(robot: Robot, q, tau, frame=None, rows=None) -> InverseStaticsResult:
    """``jacserve statics --tau``: the tip wrench that joint torques ``tau`` balance.

    ``rows`` selects the wrench components, named by their twist rows (``vx`` <-> ``fx``).
    """
    return _checked(robot, robot.inverse_statics(q, robot.configuration(tau, what="tau"), frame, rows), False)


def force_capacity(
    robot: Robot, q, frame=None, direction=None, rows=None, crosscheck: bool = False
) -> CapacityResult:
    """``jacserve statics --capacity``: the force capacity of ``frame`` from the URDF effort limits.

    ``direction`` (base axes) asks the largest force along it; ``rows`` the force components.
    """
    return _checked(robot, robot.force_capacity(q, frame=frame, direction=direction, rows=rows), crosscheck)


#: The arguments each statics problem takes beyond q and frame (the others do not apply to it).
_STATICS_ARGUMENTS = {
    "statics": ("wrench", "pairing", "gravity", "wrench_frame", "point", "crosscheck", "gravity_vector"),
    "inverse statics": ("tau", "rows"),
    "force capacity": ("capacity", "direction", "rows", "crosscheck"),
}


def _not_for(problem: str, name: str) -> str:
    """Why argument ``name`` does not apply to ``problem`` (the words say which problem takes it)."""
    if name == "rows":
        return "rows selects the wrench components of inverse statics (tau); a wrench has all six"
    if name == "direction":
        return "direction applies to the force capacity (capacity)"
    if problem == "inverse statics":
        if name in ("pairing", "gravity"):
            return f"{name} applies to a wrench; inverse statics (tau) uses the conventional pairing"
        return f"{name} applies to a wrench, not to inverse statics (tau)"
    if problem == "force capacity" and name in ("wrench_frame", "point"):
        return f"{name} applies to a wrench; the force capacity is of the frame origin (capacity)"
    if problem == "force capacity":
        return f"{name} does not apply to the force capacity (capacity: from the effort limits alone)"
    return f"{name} does not apply to {problem}"


def check_statics_request(params) -> None:
    """The statics request asks exactly one problem: a ``wrench``, ``tau`` or ``capacity``.

    Raises:
        InputError: none or two of them (``capacity`` with a wrench or tau included).
    """
    wrench, tau = params.get("wrench") is not None, params.get("tau") is not None
    if not params.get("capacity") and params.get("direction") is not None:
        raise InputError(_not_for("statics", "direction"), field="direction")
    if params.get("capacity"):
        for name, given in (("wrench", wrench), ("tau", tau)):
            if given:
                raise InputError(_not_for("force capacity", name), field=name)
    elif wrench == tau:
        raise InputError(
            "give a wrench (torques for a tip wrench), tau (the wrench they balance) or capacity",
            field="wrench",
        )


def statics_problem(robot: Robot, q, frame=None, capacity: bool = False, **given):
    """``jacserve statics`` as its flags (and the HTTP fields) ask: one of the three statics problems.

    Exactly one of ``wrench`` (:func:`statics`), ``tau`` (:func:`inverse_statics`) and
    ``capacity`` (:func:`force_capacity`); an argument that the chosen problem does not take is
    refused, naming the problem and why.
    """
    given = {k: v for k, v in given.items() if v is not None and v is not False}
    if given.get("pairing") == "conventional":  # the default: every problem takes it
        del given["pairing"]
    if capacity:
        problem, run = "force capacity", force_capacity
    elif ("wrench" in given) == ("tau" in given):
        raise InputError(
            "give a wrench (torques for a tip wrench), tau (the wrench they balance) or capacity",
            field="wrench",
        )
    else:
        problem, run = ("statics", statics) if "wrench" in given else ("inverse statics", inverse_statics)
    allowed = _STATICS_ARGUMENTS[problem]
    for name in given:
        if name not in allowed:
            raise InputError(_not_for(problem, name), field=name)
    kwargs = {k: v for k, v in given.items() if k != "capacity"}
    return run(robot, q, frame=frame, **kwargs)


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
