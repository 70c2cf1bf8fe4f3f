"""The main job: everything the seeds teach about an arm at one configuration, in one report.

:func:`analyze` gathers, for a model, a configuration q and an end-effector frame:

* ``audit``: joints (type, axis, limits), the fixed joints that became frames, mimic joints, the
  chain from the base to the frame, n, the task rows used and the rows the arm can move at all,
  and anything unusual (normalised axes, missing limits, locked, continuous or unaligned joints);
* ``jacobians``: the conventional, screw and body forms, labelled;
* ``singularity``: the singularity report on the task rows, and ``nearest_singular``: the
  nearest singular configuration along each joint alone;
* ``velocity`` (when q̇ is given) and ``statics`` (the given wrench, or a unit tip force along each
  base axis);
* ``crosscheck``: the native residual of every result above and a short Pinocchio-vs-native check.

Every number comes from the same functions the single-purpose commands call.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..core.results import jsonable
from ..verify.crosscheck import check, verify
from .singularity import nearest_along_joints

if TYPE_CHECKING:  # pragma: no cover
    from collections.abc import Callable

    from ..robot import Robot

__all__ = ["active_rows", "analyze", "audit"]

_ROWS = ("vx", "vy", "vz", "wx", "wy", "wz")


def active_rows(robot: Robot, frame: str, samples: int = 32, seed: int = 0) -> tuple[str, ...]:
    """Rows of the conventional Jacobian that are not zero everywhere (random configurations)."""
    Q = robot.random_configurations(samples, np.random.default_rng(seed))
    J = robot.jacobians(Q, frame)
    moving = np.max(np.abs(J), axis=(0, 2)) > 1e-12
    return tuple(r for r, m in zip(_ROWS, moving) if m)


def audit(robot: Robot, q: np.ndarray, frame: str, rows) -> dict:
    """The model audit section (see the module docstring)."""
    info = robot.info()
    fixed = [
        {"joint": j.name, "parent": j.parent, "child": j.child}
        for j in robot.urdf.joints
        if j.type == "fixed"
    ]
    unusual = list(robot.urdf.notes)
    for j in robot.joints:
        if j.type == "continuous":
            unusual.append(f"joint {j.name!r} is continuous: one angle in q, (cos, sin) in Pinocchio's q")
        axis = np.abs(np.asarray(j.axis))
        if np.max(axis) < 1 - 1e-12:
            unusual.append(f"joint {j.name!r} has an axis not aligned with its frame: {tuple(j.axis)}")
    for m in info["mimic_joints"]:
        unusual.append(f"mimic joint {m['name']!r} = {m['multiplier']:g}·{m['mimics']} + {m['offset']:g}")
    outside = robot.outside_limits(q)
    if outside:
        unusual.append("q is outside the limits of " + ", ".join(outside))
    return {
        "joints": info["joints"],
        "fixed_frames": fixed,
        "mimic_joints": info["mimic_joints"],
        "chain": list(robot.chain(frame)),
        "n": robot.n,
        "base_frame": robot.base_frame,
        "frame": frame,
        "task_rows": list(rows),
        "active_rows": list(active_rows(robot, frame)),
        "unusual": unusual,
    }


def analyze(
    robot: Robot,
    q,
    frame: str | None = None,
    rows=None,
    qdot=None,
    wrench=None,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """Run every analysis at ``q`` and return the JSON-ready report (sections in the module docstring).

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
    from ..core.conventions import Form, select_rows

    task_rows = select_rows(rows, Form.CONVENTIONAL)[1]
    say("audit")
    report: dict = {"model": robot.name, "q": q, "frame": frame, "audit": audit(robot, q, frame, task_rows)}
    say("jacobians")
    jac = {form: robot.jacobian(q, frame, form) for form in ("conventional", "screw", "body")}
    report["jacobians"] = {form: J.to_dict() for form, J in jac.items()}
    say("singularity")
    sing = robot.singularity(q, frame, rows=rows)
    report["singularity"] = sing.to_dict()
    say("nearest singular configuration along each joint")
    report["nearest_singular"] = nearest_along_joints(robot, q, frame, rows)
    results = list(jac.values())
    if qdot is not None:
        vel = robot.velocity(q, robot.configuration(qdot, what="qdot"), frame)
        report["velocity"] = vel.to_dict()
        results.append(vel)
    else:
        report["velocity"] = None
    say("statics")
    if wrench is not None:
        st = robot.statics(q, wrench, frame)
        report["statics"] = {"wrench": st.to_dict(), "unit_forces": None}
        results.append(st)
    else:
        unit = {}
        for k, name in enumerate(("fx", "fy", "fz")):
            F = np.zeros(6)
            F[k] = 1.0
            st = robot.statics(q, F, frame)
            unit[name] = {"tau": st.tau, "wrench": F}
            results.append(st)
        report["statics"] = {"wrench": None, "unit_forces": unit, "joints": list(robot.joint_names)}
    say("cross-check against the native implementation")
    residuals = []
    for res in results:
        entry = verify(robot, res)
        kind = type(res).__name__.replace("Result", "").lower()
        entry["of"] = f"{kind} ({getattr(res, 'form', None) or getattr(res, 'pairing', '')})"
        residuals.append(entry)
    summary = check(robot, samples=5, seed=0).to_dict()
    report["crosscheck"] = {
        "results": residuals,
        "check": {k: summary[k] for k in ("passed", "samples", "seed", "max_abs_error", "tolerance")},
        "passed": all(r["passed"] for r in residuals) and summary["passed"],
    }
    return jsonable(report)
