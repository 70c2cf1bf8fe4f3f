"""The main job: everything the seeds teach about an arm at one configuration, in one report.

:func:`analyze` gathers, for a model, a configuration q and an end-effector frame:

* ``audit``: joints (type, axis, limits), the fixed joints that became frames, mimic joints, the
  chain from the base to the frame, n, the task rows used and the rows the arm can move at all,
  and anything unusual (normalised axes, missing limits, locked, continuous or unaligned joints);
* ``jacobians``: the conventional, screw and body forms, labelled;
* ``singularity``: the singularity report on the task rows, and ``nearest_singular``: the
  nearest singular configuration along each joint alone;
* ``velocity`` (when q̇ is given) and ``statics`` (the given wrench, or a unit tip force along each
  base axis; the gravity torques g(q) apart);
* ``end_effector``: the pose ``T_0_n`` of the frame;
* ``crosscheck``: the native residual of every result above and a short Pinocchio-vs-native check.

Every number comes from the same functions the single-purpose commands call; the result is an
:class:`~jacserve.core.results.AnalyzeResult` (its ``to_dict()`` is the CLI's ``--json``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..analysis.scan import nearest_along_joints
from ..core.conventions import LINEAR_FIRST, Form, select_rows
from ..core.results import AnalyzeResult, Audit, CrosscheckSection, Residual, StaticsSection
from ..verify.crosscheck import check, verify

if TYPE_CHECKING:  # pragma: no cover
    from collections.abc import Callable

    from ..robot import Robot

__all__ = ["active_rows", "analyze", "audit"]

_ACTIVE = 1e-12  # a row whose entries stay below this on every sample [m/rad, rad/rad] never moves


def active_rows(robot: Robot, frame: str, samples: int = 32, seed: int = 0) -> tuple[str, ...]:
    """Rows of the conventional Jacobian that are not zero everywhere (random configurations)."""
    Q = robot.random_configurations(samples, np.random.default_rng(seed))
    J = robot.jacobians(Q, frame)
    moving = np.max(np.abs(J), axis=(0, 2)) > _ACTIVE
    return tuple(r for r, m in zip(LINEAR_FIRST, moving) if m)


def audit(robot: Robot, q: np.ndarray, frame: str, rows) -> Audit:
    """The model audit section (see the module docstring)."""
    fixed = tuple(
        {"joint": j.name, "parent": j.parent, "child": j.child}
        for j in robot.urdf.joints
        if j.type == "fixed"
    )
    mimic = robot.mimic_joints()
    unusual = list(robot.urdf.notes)
    for j in robot.joints:
        if j.type == "continuous":
            unusual.append(f"joint {j.name!r} is continuous: one angle in q, (cos, sin) in Pinocchio's q")
        if np.max(np.abs(np.asarray(j.axis))) < 1 - 1e-12:
            unusual.append(f"joint {j.name!r} has an axis not aligned with its frame: {tuple(j.axis)}")
    for m in mimic:
        unusual.append(f"mimic joint {m['name']!r} = {m['multiplier']:g}·{m['mimics']} + {m['offset']:g}")
    outside = robot.outside_limits(q)
    if outside:
        unusual.append("q is outside the limits of " + ", ".join(outside))
    return Audit(
        joints=tuple(j.to_dict() for j in robot.joints),
        fixed_frames=fixed,
        mimic_joints=tuple(mimic),
        chain=robot.chain(frame),
        n=robot.n,
        base_frame=robot.base_frame,
        frame=frame,
        task_rows=tuple(rows),
        active_rows=active_rows(robot, frame),
        unusual=tuple(unusual),
        moving_joints=tuple(robot.joint_names[i] for i in robot.moving_columns(frame)),
    )


def _statics(robot: Robot, q, frame: str, wrench) -> tuple[StaticsSection, list]:
    """The statics section: the given wrench, or a unit tip force along each base axis; gravity apart."""
    gravity = robot.statics(q, np.zeros(6), frame, gravity=True).gravity_tau
    if wrench is not None:
        st = robot.statics(q, wrench, frame)
        return StaticsSection(st, None, robot.joint_names, gravity), [(st, "given wrench")]
    unit, results = {}, []
    for k, name in enumerate(("fx", "fy", "fz")):
        F = np.zeros(6)
        F[k] = 1.0
        st = robot.statics(q, F, frame)
        unit[name] = {"tau": st.tau, "wrench": F}
        results.append((st, f"{name} = 1 N"))
    return StaticsSection(None, unit, robot.joint_names, gravity), results


def _label(res, detail: str | None = None) -> str:
    """A row label that tells the cross-checked results apart: what, which form, which frame or load."""
    kind = type(res).__name__.replace("Result", "").lower()
    if kind == "statics":
        return f"statics ({res.pairing}, {detail})"
    return f"{kind} ({res.form}, expressed in {res.expressed_in})"


def _end_effector(robot: Robot, q, frame: str) -> dict:
    """The pose T_0_n of the end-effector frame: position [m], URDF rpy [rad] and the 4×4 matrix."""
    pose = robot.pose(q, frame)
    xyz, rpy = pose.xyz_rpy()
    return {"xyz": xyz, "rpy": rpy, "matrix": pose.matrix()}


def _crosscheck(robot: Robot, results: list) -> CrosscheckSection:
    """Each result's native residual, and a short check of the model on 5 random configurations.

    ``results`` holds results, or ``(result, detail)`` pairs whose detail tells statics rows apart.
    """
    residuals = []
    for item in results:
        res, detail = item if isinstance(item, tuple) else (item, None)
        residuals.append(Residual(of=_label(res, detail), **verify(robot, res).to_dict()))
    summary = check(robot, samples=5, seed=0).to_dict()
    return CrosscheckSection(
        results=tuple(residuals),
        check={k: summary[k] for k in ("passed", "samples", "seed", "max_abs_error", "tolerance")},
        passed=all(r.passed for r in residuals) and summary["passed"],
    )


def analyze(
    robot: Robot,
    q,
    frame: str | None = None,
    rows=None,
    qdot=None,
    wrench=None,
    progress: Callable[[str], None] | None = None,
) -> AnalyzeResult:
    """Run every analysis at ``q`` (sections in the module docstring).

    Args:
        robot: the model.
        q: joint positions [rad or m].
        frame: end-effector frame (default the model's).
        rows: task rows for the singularity analysis (default the model's default rows).
        qdot: joint rates [rad/s or m/s] for the velocity section (omitted when ``None``).
        wrench: ``[f; n]`` [N, N·m] the end effector exerts (default: a unit force along each base axis).
        progress: called with a short message before each long step.
    """
    say = progress or (lambda _msg: None)
    q = robot.configuration(q)
    frame = robot.resolve_frame(frame)
    rows = rows if rows is not None else robot.default_rows
    task_rows = select_rows(rows, Form.CONVENTIONAL)[1]
    say("audit")
    section = audit(robot, q, frame, task_rows)
    say("jacobians")
    jac = {form.value: robot.jacobian(q, frame, form) for form in Form}
    say("singularity")
    sing = robot.singularity(q, frame, rows=rows)
    say("nearest singular configuration along each joint")
    nearest = tuple(nearest_along_joints(robot, q, frame, rows))
    vel = None if qdot is None else robot.velocity(q, robot.configuration(qdot, what="qdot"), frame)
    say("statics")
    statics, static_results = _statics(robot, q, frame, wrench)
    say("cross-check against the native implementation")
    checked = [*jac.values(), *([vel] if vel is not None else []), *static_results]
    pose = _end_effector(robot, q, frame)
    return AnalyzeResult(
        model=robot.name,
        q=q,
        frame=frame,
        audit=section,
        jacobians=jac,
        singularity=sing,
        nearest_singular=nearest,
        velocity=vel,
        statics=statics,
        crosscheck=_crosscheck(robot, checked),
        warnings=sing.warnings,  # q outside the limits, near a singularity: those of the analysis's task
        end_effector=pose,
    )
