"""The terminal text of each analysis: what ``jacserve COMMAND`` prints, for people.

Each ``*_text(result, robot, options)`` gives the text of one result: a header with the model, q
(in degrees under ``options.deg``, the CLI's ``--deg``) and the joints, the conventions (form,
frame, expressed-in frame, reference point), then labelled tables. The declarations of
:mod:`jacserve.usecases.catalog` name them; an analysis without one prints its result's labelled
table (``str(result)``). ``options`` is any object with the CLI's attribute names (``deg``,
``rows``); a missing attribute is its default.
"""

from __future__ import annotations

import numpy as np

from ..analysis.task_rows import default_rows_kind
from ..core.results import CapacityResult, InverseStaticsResult
from . import text as render

__all__ = [
    "acceleration_text",
    "angle_unit",
    "angles",
    "crosscheck_line",
    "header",
    "inverse_acceleration_text",
    "inverse_velocity_text",
    "jacobian_dot_text",
    "jacobian_text",
    "rows_line",
    "shown",
    "statics_text",
    "velocity_text",
]

#: The order of each form's rows, as the headers say it.
_ORDER = {"conventional": "[v; ω]", "screw": "[ω; v_o]", "body": "[ω_b; v_b]"}
_UNIT = {"revolute": "N·m", "continuous": "N·m", "prismatic": "N"}


# ---------------------------------------------------------------------------------------- units
def _deg(options) -> bool:
    return bool(getattr(options, "deg", False))


def _angular(robot) -> list[bool]:
    """Which joint variables are angles (revolute, continuous), not lengths (prismatic)."""
    return [j.type != "prismatic" for j in robot.joints]


def shown(options, robot, values, per_joint: bool = True) -> np.ndarray:
    """Joint values (positions, rates, accelerations) as shown: angles in degrees under ``--deg``.

    Prismatic joints stay in metres; with ``per_joint=False`` every value is an angle.
    """
    values = np.asarray(values, dtype=float)
    if not _deg(options):
        return values
    mask = np.array(_angular(robot)) if per_joint else np.ones(values.size, bool)
    return np.where(mask, np.rad2deg(values), values)


def angles(options, robot, values, digits: int = 6, per_joint: bool = True) -> str:
    """Joint values as text: ``(a, b)`` in rad|m, or with ``--deg`` the angles in degrees."""
    return render.vector(shown(options, robot, values, per_joint), digits)


def angle_unit(options) -> str:
    """``deg`` under ``--deg``, else ``rad``."""
    return "deg" if _deg(options) else "rad"


def header(robot, q, what: str, options=None) -> str:
    """The two header lines of a command's text: model, what, q (in ``--deg`` if asked) and the joints."""
    unit = angle_unit(options)
    values = angles(options, robot, q)
    return f"{robot.name} · {what}\nq = {values} [{unit}|m]  ({', '.join(robot.joint_names)})"


def rows_line(robot, rows, frame: str | None) -> str | None:
    """The line that says which default rows were used, and how to change them (CLI words)."""
    kind = default_rows_kind(robot, rows, frame)
    if kind == "model":
        return (
            f"rows {robot.default_rows}: the default of {robot.name} (its natural task); "
            "--rows all for all six"
        )
    if kind == "planar":
        return (
            "note: this arm is planar (it moves only vx, vy, wz) and all six rows are analysed; a "
            "singularity in its plane need not lower the rank. Add --rows vx,vy (the bundled planar "
            "arms' default) or --rows planar (vx,vy,wz)"
        )
    return None


def crosscheck_line(result) -> str:
    """The text line of an attached native residual (``--crosscheck``), or nothing."""
    c = getattr(result, "crosscheck", None)
    if c is None:
        return ""
    return (
        f"\ncross-check vs native: max abs error {c.max_abs_error:.2e} "
        f"(tolerance {c.tolerance:.0e} scaled) {'ok' if c.passed else 'FAILED'}"
    )


def _conventions(res) -> str:
    return f"frame {res.frame} · expressed in {res.expressed_in} · reference point: {res.reference_point}"


# ---------------------------------------------------------------------------------------- first order
def jacobian_text(J, robot, options) -> str:
    """``jacserve jacobian``: the labelled matrix under its conventions."""
    order = _ORDER.get(J.form) or f"[v; d/dt {J.orientation}]"
    text = "\n".join(
        [
            header(robot, J.q, f"Jacobian, {J.form} form {order}", options),
            _conventions(J),
            "",
            render.matrix_table(J.matrix, J.rows, J.joints),
        ]
    )
    return text + crosscheck_line(J)


def velocity_text(res, robot, options) -> str:
    """``jacserve velocity``: the twist, then every link's velocity."""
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
            header(robot, res.q, f"direct velocity, {res.form} form", options),
            f"qdot = {angles(options, robot, res.qdot)} [{angle_unit(options)}/s | m/s]",
            _conventions(res),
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
    return text + crosscheck_line(res)


def statics_text(res, robot, options) -> str:
    """``jacserve statics``: torques for a wrench, the wrench a τ balances, or the force capacity."""
    if isinstance(res, CapacityResult):
        return _capacity_text(res, robot, options)
    if isinstance(res, InverseStaticsResult):
        return _inverse_statics_text(res, robot, options)
    scale = float(np.max(np.abs(res.tau))) if len(res.tau) else 0.0
    rows = [[j.name, render.fmt(t, 6, scale), _UNIT[j.type]] for j, t in zip(robot.joints, res.tau)]
    headers = ["joint", "tau", "unit"]
    if res.gravity_tau is not None:
        headers.append(f"gravity tau (apart; g = {render.vector(res.gravity_vector)} m/s²)")
        rows = [[*r, render.fmt(g)] for r, g in zip(rows, res.gravity_tau)]
    links = [
        [lf.name, lf.joint, render.vector(lf.f), render.vector(lf.n), render.fmt(lf.tau)] for lf in res.links
    ]
    text = [header(robot, res.q, f"statics, {res.pairing} pairing (gravity excluded from tau)", options)]
    given = res.wrench_given
    if given is not None:
        where = (
            f"at frame {given.at_frame}"
            if given.at_frame
            else f"at point {render.vector(given.point)} of {res.frame}"
        )
        text.append(
            f"wrench given {where}: {render.vector(given.wrench)}, converted with the wrench transform"
        )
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
    return "\n".join(text) + crosscheck_line(res)


def _capacity_text(res, robot, options) -> str:
    """``statics --capacity``: the force capacity from the effort limits."""
    force = (
        "unbounded (the structure bears it)"
        if res.limiting_joint is None
        else f"{render.fmt(res.max_force)} N"
    )
    along = "along" if res.along == "given" else "in every direction; weakest along"
    limits = ", ".join(
        f"{j} {render.fmt(t)}" for j, t in zip(res.joints, res.effort_limits) if t != float("inf")
    )
    what = f"force capacity of {res.frame} from the URDF effort limits (pure force at its origin)"
    text = [
        header(robot, res.q, what, options),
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
    return "\n".join(text) + crosscheck_line(res)


def _inverse_statics_text(res, robot, options) -> str:
    """``statics --tau``: the tip wrench a torque vector balances."""
    return "\n".join(
        [
            header(robot, res.q, f"inverse statics: the tip wrench that tau balances ({res.case})", options),
            f"tau = {render.vector(res.tau)} [N·m | N]",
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


def _label(vector, names) -> str:
    from ..analysis.singularity import label

    return label(vector, names)  # the analysis layer's wording of a direction


def inverse_velocity_text(res, robot, options) -> str:
    """``jacserve inverse-velocity``: the joint rates, the residual, the case and the method."""
    qd = shown(options, robot, res.qdot)
    rows = [[j, render.fmt(v, 6, float(np.max(np.abs(qd))))] for j, v in zip(res.joints, qd)]
    n = len(res.moving_joints) or robot.n
    moving = "" if n == robot.n else f" joints that move {res.frame}"
    note = rows_line(robot, getattr(options, "rows", None), res.frame)
    text = [
        header(robot, res.q, f"inverse velocity, {res.form} form, rows {','.join(res.rows)}", options),
        *([render.prose(note)] if note else []),
        _conventions(res),
        f"case: {res.case} (m = {len(res.rows)}, n = {n}{moving}) · rank {res.rank} · "
        f"condition number {render.condition(res.condition_number, 4)}",
        f"method: {res.method}",
        "",
        render.table(["joint", f"qdot [{angle_unit(options)}/s | m/s]"], rows),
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
    return "\n".join(text)


# ---------------------------------------------------------------------------------------- second order
def jacobian_dot_text(res, robot, options) -> str:
    """``jacserve jacobian-dot``: J̇ with the Jacobian's labels."""
    form = res.form if res.orientation is None else f"{res.form} ({res.orientation})"
    order = _ORDER.get(res.form, "[v; φ̇]")
    return "\n".join(
        [
            header(robot, res.q, f"J̇, {form} form {order}", options),
            f"along qdot = {angles(options, robot, res.qdot)} [{angle_unit(options)}/s | m/s]",
            _conventions(res),
            "",
            render.matrix_table(res.matrix, res.rows, res.joints),
        ]
    )


def acceleration_text(res, robot, options) -> str:
    """``jacserve acceleration``: ``[a; α]``, the bias ``J̇ q̇`` and ``J q̈`` per row."""
    rows = [
        [label, render.fmt(a), render.fmt(b), render.fmt(a - b)]
        for label, a, b in zip(res.rows, res.acceleration, res.bias)
    ]
    unit = angle_unit(options)
    return "\n".join(
        [
            header(
                robot,
                res.q,
                "acceleration [a; α] = J q̈ + J̇ q̇ (a: classical, of the reference point)",
                options,
            ),
            f"qdot = {angles(options, robot, res.qdot)} [{unit}/s | m/s] · "
            f"qddot = {angles(options, robot, res.qddot)} [{unit}/s² | m/s²]",
            _conventions(res),
            "",
            render.table(["row", "acceleration", "bias J̇ q̇", "J q̈"], rows),
            "",
            "units: a [m/s²], α [rad/s²]",
        ]
    )


def inverse_acceleration_text(res, robot, options) -> str:
    """``jacserve inverse-acceleration``: the joint accelerations and the residual."""
    text = [
        header(robot, res.q, f"inverse acceleration, rows {','.join(res.rows)}", options),
        _conventions(res),
        f"case: {res.case} (m = {len(res.rows)}, n = {robot.n}) · rank {res.rank} · "
        f"condition number {render.condition(res.condition_number, 4)}",
        f"method: {res.method}",
        f"bias J̇ q̇ = {render.vector(res.bias)}",
        "",
        render.table(
            ["joint", f"qddot [{angle_unit(options)}/s² | m/s²]"],
            [[j, render.fmt(v)] for j, v in zip(res.joints, shown(options, robot, res.qddot))],
        ),
        "",
        f"residual a - (J q̈ + J̇ q̇): {render.vector(res.residual)} (norm {render.fmt(res.residual_norm, 3)})",
    ]
    text += [f"note: {n}" for n in res.notes]
    return "\n".join(text)
