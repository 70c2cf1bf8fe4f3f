"""The commands that answer one question at one configuration (and ``models``, ``transform``).

``models``, ``info``, ``jacobian``, ``velocity``, ``statics``, ``inverse-velocity`` and ``transform``.
"""

from __future__ import annotations

import numpy as np

from ..core.errors import JacserveError
from ..core.parsing import parse_vector
from ..model.registry import BUNDLED, EXAMPLE_ROBOT_DATA, NOT_ARMS
from ..present import text as render
from ..usecases import commands
from .common import (
    angle_unit,
    angles,
    crosscheck_line,
    header,
    joint_positions,
    joint_rates,
    load_model,
    rows_line,
    shown,
)


def cmd_models(args) -> tuple[dict, str]:
    """List the bundled and example-robot-data models."""
    from ..robot import load

    entries = []
    for entry in (*BUNDLED, *EXAMPLE_ROBOT_DATA):
        row = {"name": entry.name, "source": entry.source, "summary": entry.summary}
        try:
            robot = load(entry.name)
            row.update(n=robot.n, default_frame=robot.default_frame, available=True)
        except JacserveError as exc:
            row.update(n=None, default_frame=entry.default_frame, available=False, error=str(exc))
        entries.append(row)
    data = {"models": entries, "not_served": [{"name": k, "reason": v} for k, v in NOT_ARMS.items()]}
    rows = [
        [
            e["name"],
            e["source"],
            "-" if e["n"] is None else str(e["n"]),
            e["default_frame"] or "(choose)",
            e["summary"] if e["available"] else f"unavailable: {e['error']}",
        ]
        for e in entries
    ]
    text = render.table(["model", "source", "n", "default frame", "summary"], rows, align_right=False)
    text += (
        f"\n\nNot served by name (not fixed-base arms): {len(NOT_ARMS)} example-robot-data robots, "
        "e.g. " + ", ".join(list(NOT_ARMS)[:8]) + " (see --json)."
    )
    return data, text


def cmd_info(args) -> tuple[dict, str]:
    """Joints, frames and notes of a model."""
    robot = load_model(args)
    data = robot.info()
    rows = []
    deg = bool(getattr(args, "deg", False))
    for j in robot.joints:
        lo, hi = (
            (j.lower, j.upper)
            if not deg or j.type == "prismatic" or j.lower is None
            else (
                np.rad2deg(j.lower),
                np.rad2deg(j.upper),
            )
        )
        limits = "unlimited" if j.lower is None else f"[{render.fmt(lo)}, {render.fmt(hi)}]"
        rows.append([j.name, j.type, render.vector(j.axis, 4), limits, j.child, ", ".join(j.mimics) or "-"])
    text = [
        f"{robot.name}: n = {robot.n} joints, base frame {robot.base_frame!r}, "
        "default end-effector frame "
        + (repr(robot.default_frame) if robot.default_frame else "none (a tree: choose --frame)"),
        "",
        render.table(
            ["joint", "type", "axis", f"limits [{angle_unit(args)}|m]", "child link", "mimicked by"],
            rows,
            align_right=False,
        ),
        "",
        render.prose(f"frames ({len(data['frames'])}): " + ", ".join(f["name"] for f in data["frames"])),
        f"default task rows: {data['default_rows']}"
        + (" (the model's natural task)" if robot.default_rows else " (all six)"),
    ]
    if data["mimic_joints"]:
        text.append(
            "mimic joints: "
            + ", ".join(
                f"{m['name']} = {m['multiplier']:g}·{m['mimics']} + {m['offset']:g}"
                for m in data["mimic_joints"]
            )
        )
    for note in data["notes"]:
        text.append(f"note: {note}")
    return data, "\n".join(text)


def cmd_jacobian(args) -> tuple[dict, str]:
    """The Jacobian in a chosen form, frame and expressed-in frame."""
    robot = load_model(args)
    q = joint_positions(args, robot)
    point = None if args.point is None else parse_vector(args.point, "--point", 3)
    J = commands.jacobian(
        robot,
        q,
        args.frame,
        args.form,
        args.expressed_in,
        args.rows,
        args.crosscheck,
        point,
        args.orientation,
    )
    extra = crosscheck_line(J)
    order = {
        "conventional": "[v; ω]",
        "screw": "[ω; v_o]",
        "body": "[ω_b; v_b]",
        "analytical": f"[v; d/dt {J.orientation}]",
    }[J.form]
    text = "\n".join(
        [
            header(robot, q, f"Jacobian, {J.form} form {order}", args),
            f"frame {J.frame} · expressed in {J.expressed_in} · reference point: {J.reference_point}",
            "",
            render.matrix_table(J.matrix, J.rows, J.joints),
        ]
    )
    return J, text + extra


def cmd_velocity(args) -> tuple[dict, str]:
    """The direct velocity problem."""
    robot = load_model(args)
    q = joint_positions(args, robot)
    qdot = joint_rates(args, robot, args.qdot)
    res = commands.velocity(robot, q, qdot, args.frame, args.form, args.crosscheck)
    extra = crosscheck_line(res)
    rows = [
        [
            lv.name,
            render.vector(lv.v),
            render.vector(lv.w),
            render.vector(lv.v_base),
            render.vector(lv.w_base),
        ]
        for lv in res.links
    ]
    text = "\n".join(
        [
            header(robot, q, f"direct velocity, {res.form} form", args),
            f"qdot = {angles(args, robot, qdot)} [{angle_unit(args)}/s | m/s]",
            f"frame {res.frame} · expressed in {res.expressed_in} · reference point: {res.reference_point}",
            "",
            render.table(
                ["row", "value"],
                [[r, render.fmt(x, 6, max(map(abs, res.twist)))] for r, x in zip(res.rows, res.twist)],
            ),
            "",
            "link velocities (v: origin of the link frame [m/s], ω [rad/s]):",
            render.table(["link", "v (own frame)", "ω (own frame)", "v (base axes)", "ω (base axes)"], rows),
        ]
    )
    return res, text + extra


def cmd_statics(args) -> tuple[dict, str]:
    """Static joint torques for a tip wrench, or (with --tau) the wrench a torque vector balances."""
    robot = load_model(args)
    q = joint_positions(args, robot)
    wrench = None if args.wrench is None else parse_vector(args.wrench, "--wrench", 6)
    tau = None if args.tau is None else parse_vector(args.tau, "--tau")
    point = None if args.point is None else parse_vector(args.point, "--point", 3)
    direction = None if args.direction is None else parse_vector(args.direction, "--direction", 3)
    gravity_vector = (
        None if args.gravity_vector is None else parse_vector(args.gravity_vector, "--gravity-vector", 3)
    )
    # One call for the three problems; the use case refuses the flags that do not apply to the one asked.
    res = commands.statics(
        robot,
        q,
        wrench=wrench,
        tau=tau,
        frame=args.frame,
        pairing=args.pairing,
        gravity=args.gravity,
        wrench_frame=args.wrench_frame,
        point=point,
        rows=args.rows,
        crosscheck=args.crosscheck,
        gravity_vector=gravity_vector,
        capacity=args.capacity,
        direction=direction,  # refused without --capacity
    )
    if args.capacity:
        return _capacity_text(args, robot, q, res)
    if tau is not None:
        return res, _inverse_statics_text(robot, q, res, args)
    extra = crosscheck_line(res)
    unit = {"revolute": "N·m", "continuous": "N·m", "prismatic": "N"}
    scale = float(np.max(np.abs(res.tau))) if len(res.tau) else 0.0
    rows = [[j.name, render.fmt(t, 6, scale), unit[j.type]] for j, t in zip(robot.joints, res.tau)]
    headers = ["joint", "tau", "unit"]
    if res.gravity_tau is not None:
        headers.append(f"gravity tau (apart; g = {render.vector(res.gravity_vector)} m/s²)")
        rows = [[*r, render.fmt(g)] for r, g in zip(rows, res.gravity_tau)]
    links = [
        [lf.name, lf.joint, render.vector(lf.f), render.vector(lf.n), render.fmt(lf.tau)] for lf in res.links
    ]
    text = [header(robot, q, f"statics, {res.pairing} pairing (gravity excluded from tau)", args)]
    if args.wrench_frame or point is not None:
        where = (
            f"at frame {args.wrench_frame}"
            if args.wrench_frame
            else f"at point {render.vector(point)} of {res.frame}"
        )
        text.append(f"wrench given {where}: {render.vector(wrench)}, converted with the wrench transform")
    text += [
        f"wrench exerted by {res.frame} on its environment: "
        + ", ".join(f"{k}={render.fmt(v)}" for k, v in zip(res.wrench_labels, res.wrench)),
        f"expressed in {res.expressed_in} axes · moment about the {res.moment_about}",
        "",
        render.table(headers, rows),
        "",
        "inward trace (wrench on each link from its parent, own frame; f [N], n [N·m] about its origin):",
        render.table(["link", "joint", "f", "n", "joint share"], links),
    ]
    return res, "\n".join(text) + extra


def _capacity_text(args, robot, q, res) -> tuple[object, str]:
    """``statics --capacity``: the force capacity from the effort limits, and its text."""
    force = (
        "unbounded (the structure bears it)"
        if res.limiting_joint is None
        else f"{render.fmt(res.max_force)} N"
    )
    along = "along" if res.along == "given" else "in every direction; weakest along"
    limits = ", ".join(
        f"{j} {render.fmt(t)}" for j, t in zip(res.joints, res.effort_limits) if t != float("inf")
    )
    text = [
        header(
            robot,
            q,
            f"force capacity of {res.frame} from the URDF effort limits (pure force at its origin)",
            args,
        ),
        f"effort limits [N·m | N]: {limits}",
        "",
        f"max force {along} {render.vector(res.direction)} (base axes): {force}"
        + (f", limited by {res.limiting_joint}" if res.limiting_joint else ""),
    ]
    if res.limiting_joint:
        text.append(f"joint torques at that force: {render.vector(res.tau_at_max)}")
    if res.polytope_vertices is not None:
        text += [
            "",
            f"force polytope |J_vᵀ f| <= tau_max in ({', '.join(res.force_labels)}) [N], "
            f"{len(res.polytope_vertices)} vertices:",
            render.table(list(res.force_labels), [[render.fmt(x) for x in v] for v in res.polytope_vertices]),
        ]
    e = res.ellipsoid
    text += [
        "",
        "effort-weighted force ellipsoid |W⁻¹ J_vᵀ f| <= 1 (inside the polytope): semi-axes [N] "
        + "; ".join(
            f"{render.fmt(length)} along {render.vector(axis)}" for axis, length in zip(e.axes, e.lengths)
        ),
    ]
    text += [f"note: {n}" for n in res.notes]
    return res, "\n".join(text) + crosscheck_line(res)


def _inverse_statics_text(robot, q, res, args=None) -> str:
    tau = res.tau
    return "\n".join(
        [
            header(robot, q, f"inverse statics: the tip wrench that tau balances ({res.case})", args),
            f"tau = {render.vector(tau)} [N·m | N]",
            f"frame {res.frame} · expressed in {res.expressed_in} axes · moment about the {res.moment_about}",
            "",
            render.table(
                ["component", "wrench"], [[k, render.fmt(v)] for k, v in zip(res.wrench_labels, res.wrench)]
            ),
            "",
            f"unbalanced torque (no tip wrench can balance it): {render.vector(res.unbalanced_tau)}"
            f"  (norm {render.fmt(res.unbalanced_norm)})",
            f"rank {res.rank}; wrench directions borne by the structure: {len(res.structural_wrenches)}",
        ]
    )


def cmd_inverse_velocity(args) -> tuple[dict, str]:
    """The inverse velocity problem."""
    robot = load_model(args)
    q = joint_positions(args, robot)
    twist = parse_vector(args.twist, "--twist")
    secondary = args.secondary
    if secondary is not None and secondary.strip().lower() != "manipulability":  # else a joint motion
        secondary = joint_rates(args, robot, secondary, "--secondary", "secondary")
    res = commands.inverse_velocity(
        robot,
        q,
        twist,
        frame=args.frame,
        form=args.form,
        rows=args.rows,
        expressed_in=args.expressed_in,
        method=args.method,
        damping=args.damping,
        secondary=secondary,
        tol=args.tol,
        gain=args.gain,
    )
    data = res.to_dict()
    qd = shown(args, robot, res.qdot)
    rows = [[j, render.fmt(v, 6, float(np.max(np.abs(qd))))] for j, v in zip(res.joints, qd)]
    n = len(res.moving_joints) or robot.n
    moving = "" if n == robot.n else f" joints that move {res.frame}"
    note = rows_line(robot, args.rows, res.frame)
    text = [
        header(robot, q, f"inverse velocity, {res.form} form, rows {','.join(res.rows)}", args),
        *([render.prose(note)] if note else []),
        f"frame {res.frame} · expressed in {res.expressed_in} · reference point: {res.reference_point}",
        f"case: {res.case} (m = {len(res.rows)}, n = {n}{moving}) · rank {res.rank} · "
        f"condition number {render.condition(res.condition_number, 4)}",
        f"method: {res.method}",
        "",
        render.table(["joint", f"qdot [{angle_unit(args)}/s | m/s]"], rows),
        "",
        f"residual ẋ - J q̇: {render.vector(res.residual)} (norm {render.fmt(res.residual_norm, 3)})",
        f"amplification |q̇|/|ẋ| = {render.fmt(res.amplification, 4)} · worst case 1/σ_min = "
        f"{render.condition(res.max_amplification, 4)}",
    ]
    if any(abs(x) > 1e-12 for x in res.unreachable):
        text.append(f"unreachable part of the twist: {render.vector(res.unreachable)}")
    if len(res.null_space):
        text.append(
            f"null space ({len(res.null_space)}): " + "; ".join(_label(v, res.joints) for v in res.null_space)
        )
    if res.secondary is not None:
        what = f" ({res.secondary_objective}: gain · ∂w/∂q)" if res.secondary_objective else ""
        text.append(
            f"secondary motion added{what} (projected into the null space): {render.vector(res.secondary)}"
        )
    text += [f"note: {n}" for n in res.notes]
    return data, "\n".join(text)


def _label(vector, names) -> str:
    from ..analysis.singularity import label

    return label(vector, names)  # the analysis layer's wording of a direction


def cmd_transform(args) -> tuple[object, str]:
    """6×6 twist or wrench transform from a pose T_a_b."""
    res = commands.transform(
        pose=None if args.pose is None else parse_vector(args.pose, "--pose", 6),
        matrix=None if args.matrix is None else parse_vector(args.matrix, "--matrix", 16),
        twist=None if args.twist is None else parse_vector(args.twist, "--twist", 6),
        wrench=None if args.wrench is None else parse_vector(args.wrench, "--wrench", 6),
        order=args.order,
    )
    kind = res.kind
    text = [
        f"pose T_a_b: xyz = {render.vector(res.pose['xyz'])} m, rpy = {render.vector(res.pose['rpy'])} rad",
        f"order: {res.order}",
        "",
        f"{kind} transform X (frame b's {kind} -> frame a's): {kind}_a = X {kind}_b",
        "",
        render.matrix_table(res.matrix, res.rows, res.rows),
    ]
    if res.input is not None:
        text += [
            "",
            render.table(
                ["row", f"{kind}_b", f"{kind}_a"],
                [[lab, render.fmt(a), render.fmt(b)] for lab, a, b in zip(res.rows, res.input, res.result)],
            ),
        ]
    return res, "\n".join(text)
