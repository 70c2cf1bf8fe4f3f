"""Each result as a labelled :class:`~jacserve.core.display.Table` (``print(result)``, notebooks).

:func:`table_of` picks the table by the result's type: a Jacobian is its matrix with rows and joints
labelled, a twist or a wrench its labelled components, torques and rates one row per joint, a scan
one row per singular configuration; any other result is one row per scalar field. The title says the
conventions (form, frame, expressed-in frame, reference point) and the units. Results are read by
their fields, so this module imports nothing from :mod:`jacserve.core.results`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import fields, is_dataclass
from typing import Any

import numpy as np

from .display import Table

__all__ = ["change_lines", "has_table", "register_table", "table_of"]


def _conventions(r) -> str:
    return f"frame {r.frame} · expressed in {r.expressed_in} · reference point: {r.reference_point}"


def _model(r) -> str:
    return f"{r.model}: " if getattr(r, "model", "") else ""


def _jacobian(r) -> Table:
    return Table(
        f"{_model(r)}Jacobian, {r.form} form · {_conventions(r)} [m/s, rad/s per unit joint rate]",
        tuple(r.rows),
        tuple(r.joints),
        np.asarray(r.matrix).tolist(),
    )


def _velocity(r) -> Table:
    units = ["m/s" if row.startswith("v") else "rad/s" for row in r.rows]
    return Table(
        f"{_model(r)}twist J q̇, {r.form} form · {_conventions(r)}",
        tuple(r.rows),
        ("twist", "unit"),
        [[x, u] for x, u in zip(np.asarray(r.twist).tolist(), units)],
        notes=(f"q̇ = {np.asarray(r.qdot).tolist()} [rad/s or m/s], joints {', '.join(r.joints)}",),
    )


def _statics(r) -> Table:
    columns, cols = ["tau"], [np.asarray(r.tau).tolist()]
    if r.gravity_tau is not None:
        columns.append("gravity_tau")
        cols.append(np.asarray(r.gravity_tau).tolist())
    return Table(
        f"{_model(r)}joint torques τ = Jᵀ F [N·m or N], {r.pairing} pairing · frame {r.frame} · "
        f"moment about {r.moment_about}",
        tuple(r.joints),
        tuple(columns),
        [list(row) for row in zip(*cols)],
        index_name="joint",
        notes=(f"F = {np.asarray(r.wrench).tolist()} ({', '.join(r.wrench_labels)})",),
    )


def _inverse_velocity(r) -> Table:
    return Table(
        f"{_model(r)}joint rates q̇ [rad/s or m/s] for the twist ({', '.join(r.rows)}), {r.method}, {r.case}",
        tuple(r.joints),
        ("qdot",),
        [[x] for x in np.asarray(r.qdot).tolist()],
        index_name="joint",
        notes=(f"residual norm {r.residual_norm:.3g}",),
    )


def _inverse_statics(r) -> Table:
    return Table(
        f"{_model(r)}balancing tip wrench [N, N·m] · frame {r.frame} · moment about {r.moment_about}",
        tuple(r.wrench_labels),
        ("wrench",),
        [[x] for x in np.asarray(r.wrench).tolist()],
        notes=(f"unbalanced torque norm {r.unbalanced_norm:.3g}",),
    )


def _singularity(r) -> Table:
    rows = {
        "case": r.case,
        "rank": r.rank,
        "singular": r.singular,
        "kind": r.kind or "-",
        "singular values": np.asarray(r.singular_values),
        "manipulability": r.manipulability,
        "condition number": r.condition_number,
        "det": r.det,
    }
    rows.update({f"lost direction {k + 1}": d.text for k, d in enumerate(r.lost_directions)})
    rows.update({f"null motion {k + 1}": d.text for k, d in enumerate(r.null_motions)})
    return Table(
        f"{_model(r)}singularity of rows {','.join(r.rows)} · frame {r.frame} · "
        f"expressed in {r.expressed_in}",
        tuple(rows),
        ("value",),
        [[v] for v in rows.values()],
        index_name="measure",
    )


def _transform(r) -> Table:
    return Table(
        f"{r.kind} transform ({r.order})", tuple(r.rows), tuple(r.rows), np.asarray(r.matrix).tolist()
    )


def _scan(r) -> Table:
    return Table(
        f"{_model(r)}singular configurations ({r.mode} scan) · frame {r.frame} · rows {','.join(r.rows)}",
        tuple(str(k) for k in range(1, len(r.points) + 1)),
        (*r.joints, "sigma_min", "kind", "lost_direction"),
        [[*np.asarray(p.q).tolist(), p.sigma_min, p.kind, p.lost_direction] for p in r.points],
        index_name="#",
    )


def _check(r) -> Table:
    return Table(
        f"cross-check of {r.model}: {r.samples} samples, seed {r.seed} → "
        f"{'passed' if r.passed else 'FAILED'}",
        tuple(q.name for q in r.quantities),
        ("compared", "max_abs_error", "tolerance", "passed"),
        [[q.compared, q.max_abs_error, q.tolerance, q.passed] for q in r.quantities],
        index_name="quantity",
        scientific=("max_abs_error", "tolerance"),
    )


def _analyze(r) -> Table:
    s = r.singularity
    rows = {
        "q [rad or m]": np.asarray(r.q),
        "frame": r.frame,
        "end-effector position p_0_n [m]": None
        if r.end_effector is None
        else np.asarray(r.end_effector["xyz"]),
        "end-effector rpy [rad]": None if r.end_effector is None else np.asarray(r.end_effector["rpy"]),
        f"rank (rows {','.join(s.rows)})": s.rank,
        "singular": s.singular,
        "kind": s.kind or "-",
        "singular values": np.asarray(s.singular_values),
        "manipulability": s.manipulability,
        "gravity torques g(q)": r.statics.gravity_tau,
        "cross-check": "verified" if r.crosscheck.passed else "MISMATCH",
    }
    if r.report:
        rows["report"] = r.report
    return Table(f"{r.model}: analysis at q", tuple(rows), ("value",), [[v] for v in rows.values()])


def _jacobian_dot(r) -> Table:
    return Table(
        f"{_model(r)}J̇ = d/dt J along q̇, {r.form} form · {_conventions(r)} "
        "[m/s², rad/s² per unit joint rate]",
        tuple(r.rows),
        tuple(r.joints),
        np.asarray(r.matrix).tolist(),
        notes=(f"q̇ = {np.asarray(r.qdot).tolist()} [rad/s or m/s]",),
    )


def _acceleration(r) -> Table:
    # a (ax..az; vx..vz when asked by twist labels) in m/s², α (alphax..alphaz; wx..wz) in rad/s²
    units = ["rad/s²" if row.startswith(("alpha", "w")) else "m/s²" for row in r.rows]
    a, bias = np.asarray(r.acceleration).tolist(), np.asarray(r.bias).tolist()
    return Table(
        f"{_model(r)}acceleration [a; α] = J q̈ + J̇ q̇ · {_conventions(r)}",
        tuple(r.rows),
        ("acceleration", "bias J̇ q̇", "unit"),
        [[x, b, u] for x, b, u in zip(a, bias, units)],
    )


def _inverse_acceleration(r) -> Table:
    return Table(
        f"{_model(r)}joint accelerations q̈ [rad/s² or m/s²] for ({', '.join(r.rows)}), {r.method}, {r.case}",
        tuple(r.joints),
        ("qddot",),
        [[x] for x in np.asarray(r.qddot).tolist()],
        index_name="joint",
        notes=(f"residual norm {r.residual_norm:.3g}",),
    )


def _capacity(r) -> Table:
    limited = f"{r.max_force:.6g} N, limited by {r.limiting_joint}" if r.limiting_joint else "unbounded"
    e = r.ellipsoid
    notes = (
        f"max force along {np.asarray(r.direction).tolist()} (base axes): {limited}",
        "force ellipsoid semi-axes [N]: " + ", ".join(f"{x:.6g}" for x in np.asarray(e.lengths).tolist()),
    )
    if r.polytope_vertices is None:
        return Table(
            f"{_model(r)}force capacity of {r.frame} from the effort limits [N]",
            ("max force",),
            ("value",),
            [[r.max_force]],
            notes=notes,
        )
    vertices = np.asarray(r.polytope_vertices)
    return Table(
        f"{_model(r)}force polytope |J_vᵀ f| <= τ_max of {r.frame} [N], {len(vertices)} vertices",
        tuple(str(k) for k in range(1, len(vertices) + 1)),
        tuple(r.force_labels),
        vertices.tolist(),
        index_name="vertex",
        notes=notes,
    )


def _value(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, (list, tuple)):
        return "(" + ", ".join(_value(x) for x in v) + ")"
    return str(v)


def change_lines(c) -> tuple[str, ...]:
    """A model change report (``ModelChanges``) in sentences: joints added, removed, renamed, moved."""
    lines = [f"joint added: {name}" for name in c.joints_added]
    lines += [f"joint removed: {name}" for name in c.joints_removed]
    lines += [
        f"joint renamed: {r['from']} -> {r['to']} (same place, type, axis, origin)" for r in c.joints_renamed
    ]
    for j in c.joint_changes:
        moved = "" if j.delta is None else f" (by {j.delta:.3g} {j.unit})".replace("  ", " ")
        words = {"origin_xyz": "origin moved", "origin_rpy": "origin turned", "axis": "axis turned"}
        what = words.get(j.field, f"{j.field} changed")
        lines.append(f"joint {j.joint}: {what}{moved}: {_value(j.a)} -> {_value(j.b)}")
    for what, names in (("added", c.frames_added), ("removed", c.frames_removed)):
        if names:
            shown = ", ".join(names[:8]) + (f", … ({len(names) - 8} more)" if len(names) > 8 else "")
            lines.append(f"frame{'s' if len(names) > 1 else ''} {what}: {shown}")
    return tuple(lines)


def _changes(r) -> Table:
    lines = change_lines(r)
    return Table(
        f"changes from {r.model_a} to {r.model_b}" + (": none" if r.identical else ""),
        tuple(str(k) for k in range(1, len(lines) + 1)),
        ("change",),
        [[line] for line in lines],
        index_name="#",
    )


def _check_row(c) -> list:
    where = f"#{c.configuration} {c.label}"
    return [c.frame or "-", "ok" if c.passed else "FAILED", c.max_error, c.max_abs_error, c.tolerance, where]


def _worst_q(c) -> str:
    """Where a failed check is worst: the configuration's q [rad or m]."""
    q = ", ".join(f"{x:.6g}" for x in np.asarray(c.q).tolist())
    return f"{c.quantity} of {c.frame or 'the joints'} is worst at #{c.configuration} {c.label}: q = ({q})"


def _regress(r) -> Table:
    notes = [*r.notes]
    if r.model_changes is not None:  # what changed in the model first: it explains the errors below
        notes += change_lines(r.model_changes)
    notes += [_worst_q(c) for c in r.checks if not c.passed]
    then, now = r.versions.get("snapshot", {}), r.versions.get("now", {})
    differ = [f"{k} {then.get(k)} -> {now.get(k)}" for k in now if then.get(k) != now.get(k)]
    if differ:
        notes.append("versions: " + ", ".join(differ))
    return Table(
        f"regression of {r.model} against {r.snapshot} → {'passed' if r.passed else 'FAILED'} "
        "(worst error per quantity and frame, scaled by max(1, |golden|))",
        tuple(c.quantity for c in r.checks),
        ("frame", "result", "scaled err", "abs err", "tol", "worst at"),
        [_check_row(c) for c in r.checks],
        index_name="quantity",
        scientific=("scaled err", "abs err", "tol"),
        notes=tuple(notes),
    )


def _snapshot(r) -> Table:
    counts = ", ".join(f"{v} {k}" for k, v in r.configurations.items())
    rows = {
        "file": r.path,
        "size [bytes]": r.bytes,
        "frames": ",".join(r.frames),
        "task rows": ",".join(r.rows),
        "configurations": counts,
        "quantities": len(r.quantities),
        "seed": r.seed,
        "canonical sha256": r.canonical_sha256,
    }
    return Table(
        f"snapshot of {r.model}", tuple(rows), ("value",), [[v] for v in rows.values()], index_name="field"
    )


def _workspace(r) -> Table:
    return Table(
        f"sampled workspace: {r.samples} configurations, seed {r.seed}"
        + ("" if r.compared else " (not compared)")
        + " · pose of each frame's origin in {0}; J conventional [v; ω] in {0} at that origin",
        tuple(f.frame for f in r.frames),
        ("max |Δp| [m]", "max rotation [rad]", "max |ΔJ|", "cause (joint)"),
        [
            [f.max_position_error, f.max_rotation_error, f.max_jacobian_error, f.cause or "-"]
            for f in r.frames
        ],
        index_name="frame",
        scientific=("max |Δp| [m]", "max rotation [rad]", "max |ΔJ|"),
        notes=(r.note,) if r.note else (),
    )


def _model_diff(r) -> Table:
    lines = change_lines(r.changes)
    w = r.workspace
    notes = tuple(
        f"{f.frame}: max |Δp| {f.max_position_error:.3g} m, rotation {f.max_rotation_error:.3g} rad, "
        f"|ΔJ| {f.max_jacobian_error:.3g}, cause {f.cause or '-'}"
        for f in w.frames
    ) + ((w.note,) if w.note else ())
    return Table(
        f"{r.model_a} vs {r.model_b}: "
        + ("identical" if r.identical else f"{len(lines)} joint/frame changes"),
        tuple(str(k) for k in range(1, len(lines) + 1)),
        ("change",),
        [[line] for line in lines],
        index_name="#",
        notes=notes,
    )


def _scalars(r) -> Table:
    """Any other result: one row per field that is a number, a string or a short vector."""
    rows = {}
    for f in fields(r):
        value = getattr(r, f.name)
        if isinstance(value, (str, int, float, bool, np.floating, np.integer)) or value is None:
            rows[f.name] = value
        elif isinstance(value, np.ndarray) and value.ndim == 1 and value.size <= 12:
            rows[f.name] = value
        elif isinstance(value, tuple) and all(isinstance(v, str) for v in value):
            rows[f.name] = ",".join(value)
    return Table(type(r).__name__, tuple(rows), ("value",), [[v] for v in rows.values()], index_name="field")


_TABLES: dict[str, Callable[[Any], Table]] = {
    "JacobianResult": _jacobian,
    "VelocityResult": _velocity,
    "StaticsResult": _statics,
    "InverseVelocityResult": _inverse_velocity,
    "InverseStaticsResult": _inverse_statics,
    "SingularityResult": _singularity,
    "TransformResult": _transform,
    "ScanResult": _scan,
    "CheckReport": _check,
    "AnalyzeResult": _analyze,
    "JacobianDotResult": _jacobian_dot,
    "AccelerationResult": _acceleration,
    "InverseAccelerationResult": _inverse_acceleration,
    "CapacityResult": _capacity,
    "ModelChanges": _changes,
    "RegressReport": _regress,
    "SnapshotResult": _snapshot,
    "WorkspaceDiff": _workspace,
    "ModelDiffResult": _model_diff,
}


def register_table(cls: type, build: Callable[[Any], Table]) -> None:
    """Make ``build`` the table of results of type ``cls`` (a result declared outside this module)."""
    _TABLES[cls.__name__] = build


def has_table(cls: type) -> bool:
    """Whether results of type ``cls`` have a table of their own (not the generic field table)."""
    return cls.__name__ in _TABLES


def table_of(result) -> Table:
    """The labelled table of a result (see the module docstring)."""
    build = _TABLES.get(type(result).__name__)
    if build is not None:
        return build(result)
    if is_dataclass(result):
        return _scalars(result)
    raise TypeError(f"no table for {type(result).__name__}")
