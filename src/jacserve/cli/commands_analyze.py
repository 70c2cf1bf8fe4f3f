"""``jacserve analyze``: everything at one configuration, as text (and ``--report FILE.html``)."""

from __future__ import annotations

import shlex
import sys

import numpy as np

from ..core.errors import InputError
from ..core.parsing import parse_vector
from ..present import text as render
from .common import angle_unit, angles, joint_positions, joint_rates, load_model, progress


def _q_or_random(args, robot) -> np.ndarray:
    if args.q is not None and args.q.strip().lower().startswith("random"):
        _, _, seed = args.q.partition(":")
        try:
            rng = np.random.default_rng(int(seed) if seed else 0)
        except ValueError:
            raise InputError(f"--q random:SEED needs an integer seed, got {seed!r}") from None
        return robot.random_configurations(1, rng)[0]
    return joint_positions(args, robot)


def cmd_analyze(args) -> tuple[dict, str, int]:
    """The main job: audit, Jacobians, singularity, velocity, statics and cross-check at q."""
    from ..usecases.analyze import analyze

    if args.report:  # before any work (cli/main.py has checked that its folder can be written)
        _check_report_path(args.report)
    robot = load_model(args)
    q = _q_or_random(args, robot)
    qdot = None if args.qdot is None else joint_rates(args, robot, args.qdot)
    wrench = None if args.wrench is None else parse_vector(args.wrench, "--wrench", 6)
    map_joints = _map_joints(args, robot)
    with progress(args, "analyze") as update:
        step = _Steps(update)
        rep = analyze(robot, q, args.frame, args.rows, qdot, wrench, progress=step)
        if args.report:
            _write_report(args, robot, rep, map_joints, step)
            rep = rep.with_(report=args.report)
    return (
        rep,
        _analyze_text(robot, q, rep, args),
        0 if rep["crosscheck"]["passed"] else 1,
    )


def _map_joints(args, robot) -> tuple[str, ...] | None:
    map_joints = None if args.map is None else tuple(t.strip() for t in args.map.split(","))
    if map_joints is not None and (
        len(map_joints) != 2 or any(j not in robot.joint_names for j in map_joints)
    ):
        raise InputError(f"--map takes two joint names, e.g. {','.join(robot.joint_names[:2])}")
    return map_joints


#: The report's one format and the file endings that say so.
REPORT_SUFFIXES = (".html", ".htm")


def _check_report_path(path: str) -> None:
    """The report is HTML: refuse, before any work, a path that says another format (``r.pdf``)."""
    if not path.lower().endswith(REPORT_SUFFIXES):
        raise InputError(
            f"--report writes a self-contained HTML page; give a FILE.html path (got {path!r}); "
            "print it to PDF from a browser if you need one"
        )


def _command_line(args) -> str:
    """The ``jacserve analyze`` command that made the report, rebuilt from its arguments."""
    parts = ["jacserve", "analyze", args.model]
    for flag in ("q", "frame", "rows", "qdot", "wrench", "map", "report"):
        value = getattr(args, flag, None)
        if value is not None:
            parts += [f"--{flag}", str(value)]
    if getattr(args, "deg", False):  # --q and --qdot above are in degrees
        parts.append("--deg")
    if getattr(args, "no_meshes", False):
        parts.append("--no-meshes")
    for flag, values in (("--xacro-arg", args.xacro_arg), ("--package-path", args.package_path)):
        for value in values or ():
            parts += [flag, value]
    return " ".join(shlex.quote(p) for p in parts)


class _Steps:
    """The analysis's ``progress(message)`` calls as steps of one progress bar (total unknown)."""

    def __init__(self, update) -> None:
        self.update, self.done = update, 0

    def __call__(self, message: str) -> None:
        self.update(self.done, None, message)
        self.done += 1


def _write_report(args, robot, rep, map_joints, step) -> None:
    from ..present import report as html_report

    page, data = html_report.build(
        robot,
        rep,
        map_joints,
        progress=step,
        command=_command_line(args),
        meshes=not getattr(args, "no_meshes", False),
    )
    sys.stderr.writelines(f"warning: {line}\n" for line in data["mesh_warnings"])  # each file once
    try:
        with open(args.report, "w", encoding="utf-8") as fh:
            fh.write(page)
    except OSError as exc:
        raise InputError(f"cannot write the report to {args.report}: {exc.strerror}") from None


def _analyze_text(robot, q, rep, args) -> str:
    """The text of ``jacserve analyze``: one section per part of the analysis."""
    unit = angle_unit(args)
    text = [f"{robot.name} · analysis at q = {angles(args, robot, q)} [{unit}|m]"]
    text += _audit_text(rep["audit"], args)
    text += _jacobians_text(rep["jacobians"])
    text += _singularity_text(rep["singularity"], _nearest_shown(args, robot, rep["nearest_singular"]), unit)
    text += _velocity_text(rep["velocity"], args, robot)
    text += _statics_text(rep["statics"])
    text += _crosscheck_text(rep["crosscheck"])
    if args.report:
        text += ["", f"report written to {args.report}"]
    return "\n".join(text)


def _nearest_shown(args, robot, nearest) -> list[dict]:
    """The nearest singular configurations, their angle and distance in degrees under ``--deg``."""
    out = []
    for r in nearest:
        r = {key: r[key] for key in ("joint", "at", "distance", "kind")}
        angular = robot.joints[robot.joint_names.index(r["joint"])].type != "prismatic"
        for key in ("at", "distance"):
            if r[key] is not None and angular and getattr(args, "deg", False):
                r[key] = float(np.rad2deg(r[key]))
        out.append(r)
    return out


def _limits_shown(args, j) -> str:
    """A joint's limits as text: ``[lower, upper]`` in rad|m, angles in degrees under ``--deg``."""
    if j["limits"] is None:
        return "unlimited"
    lo, hi = j["limits"]
    if getattr(args, "deg", False) and j["type"] != "prismatic":
        lo, hi = np.rad2deg(lo), np.rad2deg(hi)
    return f"[{render.fmt(lo)}, {render.fmt(hi)}]"


def _audit_text(a, args) -> list[str]:
    return [
        "",
        "== model audit",
        f"n = {a['n']} · base {a['base_frame']} · frame {a['frame']} · chain {' → '.join(a['chain'])}",
        f"task rows {','.join(a['task_rows'])} · rows the arm moves at all: {','.join(a['active_rows'])}",
        render.table(
            ["joint", "type", "axis", f"limits [{angle_unit(args)}|m]"],
            [
                [
                    j["name"],
                    j["type"],
                    render.vector(j["axis"], 4),
                    _limits_shown(args, j),
                ]
                for j in a["joints"]
            ],
            align_right=False,
        ),
        "fixed joints kept as frames: " + (", ".join(f["joint"] for f in a["fixed_frames"]) or "none"),
        *[f"note: {u}" for u in a["unusual"]],
    ]


def _jacobians_text(jacobians) -> list[str]:
    text: list[str] = []
    for form in ("conventional", "screw", "body"):
        J = jacobians[form]
        text += [
            "",
            f"== Jacobian, {form} form (expressed in {J['expressed_in']}, reference point: "
            f"{J['reference_point']})",
            render.matrix_table(J["matrix"], J["rows"], J["joints"]),
        ]
    return text


def _singularity_text(s, nearest, unit: str = "rad") -> list[str]:
    return [
        "",
        f"== singularity (rows {','.join(s['rows'])}, {s['case']})",
        f"rank {s['rank']} · singular {s['singular']}"
        + (f" ({s['kind']})" if s["kind"] else "")
        + f" · σ = {render.vector(s['singular_values'])} · manipulability {render.fmt(s['manipulability'])}"
        + f" · condition {render.condition(s['condition_number'])}",
        *[f"lost direction: {d['text']}" for d in s["lost_directions"]],
        *[f"null motion: {d['text']}" for d in s["null_motions"]],
        "nearest singular configuration along each joint alone:",
        render.table(
            ["joint", f"at [{unit}|m]", f"distance [{unit}|m]", "kind"],
            [
                [
                    r["joint"],
                    render.fmt(r["at"]) if r["at"] is not None else "none in range",
                    render.fmt(r["distance"]) if r["distance"] is not None else "-",
                    r["kind"] or "-",
                ]
                for r in nearest
            ],
        ),
    ]


def _velocity_text(v, args, robot) -> list[str]:
    if v is None:
        return []
    return [
        "",
        "== velocity (conventional twist of the frame)",
        f"qdot = {angles(args, robot, v['qdot'])} [{angle_unit(args)}/s | m/s]; twist [m/s, rad/s]:",
        render.table(["row", "value"], [[r, render.fmt(x)] for r, x in zip(v["rows"], v["twist"])]),
    ]


def _statics_text(st) -> list[str]:
    text = ["", "== statics (gravity excluded)"]
    if st["wrench"] is not None:
        w = st["wrench"]
        text.append(
            render.table(["joint", "tau"], [[j, render.fmt(t)] for j, t in zip(w["joints"], w["tau"])])
        )
        return text
    text.append("joint torques balancing a unit tip force (1 N) along each base axis:")
    text.append(
        render.table(
            ["joint", "fx = 1", "fy = 1", "fz = 1"],
            [
                [j, *(render.fmt(st["unit_forces"][k]["tau"][i]) for k in ("fx", "fy", "fz"))]
                for i, j in enumerate(st["joints"])
            ],
        )
    )
    return text


def _crosscheck_text(cc) -> list[str]:
    worst = max(r["max_abs_error"] for r in cc["results"])
    return [
        "",
        "== cross-check against the native implementation",
        f"{len(cc['results'])} results, max abs error {worst:.2e}; check on 5 random configurations: "
        f"{'passed' if cc['check']['passed'] else 'FAILED'} → {'verified' if cc['passed'] else 'MISMATCH'}",
    ]
