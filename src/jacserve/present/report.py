"""The HTML report of ``jacserve analyze --report``: one self-contained file, images and script embedded.

Sections follow :func:`jacserve.usecases.analyze.analyze`, after the end-effector pose:

1. the arm at q in 3D, interactive (:mod:`jacserve.present.view3d`: plotly, its JavaScript
   embedded so the file works offline) and as a static drawing (:func:`plots.arm_drawing`), both
   from one :class:`~jacserve.present.scene.ArmScene`: links, joint axes, {0} and {n}, the velocity
   and force ellipsoids at one stated scale, the lost direction at a singularity;
2. the singular values and manipulability along a sweep of each joint;
3. a manipulability map over two joints with the singular curves, the current q and the refined
   singular points numbered as in the table under it and coloured by kind;
4. for planar arms, the workspace coloured by manipulability;
5. with effort limits, the force polytope and ellipsoid (:mod:`jacserve.present.capacity_plot`);

then the audit, the Jacobians, the singularity (translation/rotation split, ellipsoid axes, singular
vectors), the velocity (input q̇, units), the statics (gravity torques apart), the cross-check
(residuals in scientific notation) and the provenance (version, command, URDF sha256, date).

:func:`build` returns the HTML and the data each figure drew, so tests check numbers, not pixels.
"""

from __future__ import annotations

import base64
import dataclasses
import hashlib
import html
import sys
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..analysis.scan import scan
from ..analysis.scan_curves import singular_curves
from . import capacity_plot, plots, raster, scene, view3d

if TYPE_CHECKING:  # pragma: no cover
    from ..core.results import AnalyzeResult
    from ..kinematics.model import KinematicModel as Robot

__all__ = ["build"]

#: |x| below this shows as 0 in the result tables (SI units: m, rad, N, …): below what 6 significant
#: digits of the entries around it (of order 1) can show; errors and residuals are shown apart (_sci).
_ROUND_OFF = 1e-9

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:2em auto;max-width:1100px;
color:#222;line-height:1.4}h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;
margin-top:1.8em}table{border-collapse:collapse;margin:.6em 0;font-size:.9em}td,th{border:1px solid #ddd;
padding:.25em .6em;text-align:right}th{background:#f4f4f4}td:first-child,th:first-child{text-align:left}
.ok{color:#1a7f37}.bad{color:#cf222e;font-weight:bold}figure{margin:1em 0}figcaption{font-size:.9em;
color:#555}img{max-width:100%;border:1px solid #eee}code{background:#f6f8fa;padding:0 .25em}
"""


def _f(x, digits: int = 6) -> str:
    """A number for a table: ``digits`` significant digits, ``-0`` shown as 0 (not rounded away)."""
    if x is None:
        return "—"
    if isinstance(x, (int, float, np.floating)):
        x = float(x)
        if x == 0.0:
            x = 0.0  # -0.0 → 0
        elif not np.isfinite(x):
            return "∞" if x > 0 else ("−∞" if x < 0 else "NaN")
        return f"{x:.{digits}g}"
    return html.escape(str(x))


def _shown(x, digits: int = 6) -> str:
    """A result value: round-off below :data:`_ROUND_OFF` relative to 1 shown as 0."""
    if isinstance(x, (int, float, np.floating)) and abs(float(x)) < _ROUND_OFF:
        return "0"
    return _f(x, digits)


def _sci(x, digits: int = 2) -> str:
    """A residual or error in scientific notation: tiny values stay visible (1.1e-16, not 0)."""
    if x is None:
        return "—"
    return f"{float(x):.{digits}e}"


def _inverse(sigma) -> str:
    """``1/σ`` for a table: ∞ where σ itself shows as 0 (a direction of zero motion)."""
    return "∞" if abs(float(sigma)) < _ROUND_OFF else _f(1.0 / float(sigma))


def _condition(cond, singular_values) -> str:
    """The condition number: ∞ where σ_min shows as 0 (one rule for every table of the report)."""
    if cond is None or not np.isfinite(cond) or abs(float(singular_values[-1])) < _ROUND_OFF:
        return "∞"
    return _f(cond)


def _vec(v, digits: int = 6) -> str:
    return "(" + ", ".join(_shown(x, digits) for x in v) + ")"


def _table(headers, rows) -> str:
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in headers)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _matrix(d) -> str:
    rows = [[html.escape(r), *(_shown(v) for v in row)] for r, row in zip(d["rows"], d["matrix"])]
    caption = (
        f"<p><b>{html.escape(d['form'])} form</b> · frame <code>{html.escape(d['frame'])}</code> · "
        f"expressed in <code>{html.escape(d['expressed_in'])}</code> · reference point: "
        f"{html.escape(d['reference_point'])} · units: v rows [m/s], ω rows [rad/s] per unit joint rate</p>"
    )
    return caption + _table(["", *d["joints"]], rows)


def _figure(title: str, caption: str, data: bytes) -> str:
    b64 = base64.b64encode(data).decode()
    return (
        f'<figure><img alt="{html.escape(title)}" src="data:image/png;base64,{b64}">'
        f"<figcaption><b>{html.escape(title)}.</b> {html.escape(caption)}</figcaption></figure>"
    )


def _units(robot: Robot) -> list[tuple[str, str]]:
    """Per joint: (position unit, rate unit)."""
    return [("m", "m/s") if j.type == "prismatic" else ("rad", "rad/s") for j in robot.joints]


def build(
    robot: Robot,
    report: AnalyzeResult,
    map_joints: tuple[str, str] | None = None,
    steps: int = 81,
    progress=None,
    command: str | None = None,
    meshes: bool = True,
) -> tuple[str, dict]:
    """The report's HTML and the data behind each figure.

    Args:
        robot: the model analysed.
        report: the result :func:`jacserve.usecases.analyze.analyze` returned.
        map_joints: the two joints of the manipulability map (default: the first two joints for a
            2-joint arm, else the second and third).
        steps: grid points per joint of the map.
        progress: called with a short message before each figure.
        command: the command line that made the report, for its provenance (``None``: not stated).
        meshes: draw the links' meshes (the URDF's visuals) in the 3D view; ``False``: sticks only.

    Returns:
        ``(html, data)``; ``data`` holds ``scene`` (the :class:`~jacserve.present.scene.ArmScene`
        drawn), ``view3d`` (the plotly figure), ``arm`` (the static drawing's semi-axes),
        ``sweeps``, ``map`` (the scan, its points in curve order), ``curves`` (each point's singular
        curve: :func:`~jacserve.analysis.scan_curves.singular_curves`), ``mesh_warnings`` (one line
        per mesh file not drawn, naming it; also in the 3D view's caption) and, for planar arms,
        ``workspace``.
    """
    say = progress or (lambda _msg: None)
    q = np.asarray(report["q"], dtype=float)
    frame = report["frame"]
    rows = report["audit"]["task_rows"]
    planar = plots.is_planar(robot, q)
    figures, data = [], {}

    say("figure: the arm in 3D")
    interactive, arm_png = _arm(robot, q, frame, rows, data, meshes)
    figures.append(arm_png)

    say("figure: joint sweeps")
    fig, sweeps = plots.joint_sweep(robot, q, frame, rows=rows)
    data["sweeps"] = sweeps
    figures.append(
        _figure(
            "Singular values along each joint",
            f"Each joint swept over its range, the others "
            f"held at q; task rows {','.join(rows)}; the red line marks q.",
            raster.compact_png(fig),
        )
    )

    points = ""
    if robot.n >= 2:
        say("figure: manipulability map")
        names = robot.joint_names
        pair = map_joints or ((names[0], names[1]) if robot.n == 2 else (names[1], names[2]))
        sc, curves = _by_curve(robot, scan(robot, q, frame, rows=rows, grid=pair, steps=steps, max_points=12))
        data["map"], data["curves"] = sc, curves
        ax = plots.manipulability_map(sc, robot, q=q)
        figures.append(
            _figure(
                "Manipulability map",
                f"Manipulability over {pair[0]} × {pair[1]} (others at q), the singular curves in red, "
                "the current q as a white star and the refined singular configurations numbered as in "
                "the table below (curve by curve), coloured by kind (boundary red, interior orange).",
                raster.compact_png(ax.figure),
            )
        )
        points = _points_table(robot, sc, curves)

    if planar:
        figures.append(_workspace_figure(robot, frame, data, say))
    figures += _capacity_figure(robot, q, frame, rows, data, say)
    html_text = _page(robot, report, interactive, figures + [points], command)
    return html_text, data


def _moving_n(audit) -> str:
    """The n of the m-vs-n case: the joints that can move the frame (on a tree, its branch)."""
    moving = audit["moving_joints"] or ()
    n = len(moving) or audit["n"]
    return f"{n}" if n == audit["n"] else f"{n} joints that move the frame, of {audit['n']}"


def _workspace_figure(robot: Robot, frame: str, data: dict, say) -> str:
    """The planar arm's workspace coloured by manipulability (its data into ``data``)."""
    say("figure: workspace")
    fig, ws = plots.workspace_map(robot, frame)
    data["workspace"] = ws
    return _figure(
        "Workspace",
        "Random reachable tip positions coloured by manipulability (rows vx, vy).",
        raster.compact_png(fig),
    )


def _capacity_figure(robot: Robot, q, frame: str, rows, data: dict, say) -> list[str]:
    """The force-capacity figure (:mod:`jacserve.present.capacity_plot`); none without effort limits."""
    say("figure: force capacity")
    capacity = capacity_plot.report_figure(robot, q, frame, rows)
    if capacity is None:
        return []
    data["capacity"] = capacity[0]
    caption = (
        "Tip forces the effort limits allow (a polygon for a planar arm, else shadows), and the ellipsoid."
    )
    return [_figure("Force capacity", caption, capacity[1])]


def _arm(robot: Robot, q: np.ndarray, frame: str, rows, data: dict, meshes: bool) -> tuple[str, str]:
    """The interactive 3D view and the static drawing of the arm at q (their data into ``data``)."""
    from .meshes import arm_meshes  # reads no file for a model without visuals

    shapes = arm_meshes(robot) if meshes else None
    arm = scene.arm_scene(robot, q, frame, rows, shapes)
    data["scene"] = arm
    data["mesh_warnings"] = shapes.warnings() if shapes is not None else []
    missing = "".join(f"; {html.escape(w)}" for w in data["mesh_warnings"])
    data["view3d"] = view3d.figure(arm)
    interactive = (
        '<figure class="view3d">'
        + view3d.html_div(data["view3d"])
        + "<figcaption><b>The arm at q, in 3D (drag to turn, scroll to zoom; click a legend entry to "
        "hide or show it).</b> "
        + ("The links' meshes (the URDF's visuals) placed at q, " if arm.meshes else "")
        + "links from forward kinematics, joint axes z_i (names on hover), the base frame {0} and the "
        "end-effector frame {n} (x red, y green, z blue), the velocity ellipsoid {J_v q̇ : |q̇| ≤ 1} "
        f"(blue) and the force ellipsoid {{f : |J_vᵀ f| ≤ 1}} (orange), translucent at the tool, of "
        f"rows {','.join(arm.rows)} at one scale: {html.escape(arm.scale_text())}"
        + (f"; {html.escape(arm.force_label())}" if arm.clipped else "")
        + ("; the lost direction in red" if arm.lost is not None else "")
        + missing
        + ".</figcaption></figure>"
    )
    fig, data["arm"] = plots.arm_drawing(arm)
    drawing = _figure(
        "The arm at q",
        f"The same scene, static: ellipses/ellipsoids of rows {','.join(arm.rows)} at one scale, "
        f"{arm.scale_text()} (velocity [m/s per rad/s] blue, force [N per N·m] orange).",
        raster.compact_png(fig),
    )
    return interactive, drawing


def _by_curve(robot: Robot, sc):
    """The scan with its points in curve order (along each curve by the swept joints), and their curves."""
    if not sc.points:
        return sc, ()
    curves = singular_curves(robot, sc)
    ia, ib = (robot.joint_names.index(j) for j in sc.grid["joints"])
    order = sorted(range(len(sc.points)), key=lambda k: (curves[k], sc.points[k].q[ia], sc.points[k].q[ib]))
    points = tuple(sc.points[k] for k in order)
    return dataclasses.replace(sc, points=points), tuple(curves[k] for k in order)


def _points_table(robot: Robot, sc, curves: tuple[int, ...]) -> str:
    """The map's refined singular configurations, grouped by the singular curve they lie on.

    Numbered as on the map; the location (wrist, elbow, shoulder) is the one the CLI's scan shows.
    """
    if not sc.points:
        return "<p>No singular configuration found on the map's grid.</p>"
    groups = sorted(set(curves))
    numbers = {c: [k for k, on in enumerate(curves, 1) if on == c] for c in groups}  # consecutive
    spans = "; ".join(
        f"curve {c}: #{ks[0]}" + (f"–#{ks[-1]}" if len(ks) > 1 else "") for c, ks in numbers.items()
    )
    summary = (
        f"<p>{len(sc.points)} singular configuration{'s' if len(sc.points) != 1 else ''} on "
        f"{len(groups)} singular curve{'s' if len(groups) != 1 else ''} of the map's grid (a curve: one "
        f"connected red line; a joint swept over a full turn has its two ends joined): {spans}.</p>"
    )
    return (
        "<h3>Singular configurations on the map</h3>"
        + summary
        + _table(
            [
                "#",
                "curve",
                "kind",
                "location",
                f"q [{', '.join(u for u, _ in _units(robot))}]",
                "σ_min (scaled)",
                "lost direction",
            ],
            [
                [
                    str(k),
                    str(c),
                    f'<span style="color:{_KIND_CSS.get(p.kind, "#777")}">{p.kind or "unclassified"}</span>',
                    html.escape(p.location or "-"),
                    _vec(p.q, 4),
                    _sci(p.sigma_min),
                    html.escape(p.lost_direction),
                ]
                for k, (p, c) in enumerate(zip(sc.points, curves), 1)
            ],
        )
    )


_KIND_CSS = {"boundary": "#d62728", "interior": "#ff7f0e"}


def _page(robot: Robot, report: AnalyzeResult, interactive: str, figures: list[str], command) -> str:
    a = report["audit"]
    cc = report["crosscheck"]
    units = "/".join(dict.fromkeys(u for u, _ in _units(robot)))
    parts = [
        f"<h1>jacserve analysis: {html.escape(robot.name)}</h1>",
        f"<p>q = {_vec(report['q'])} [{units}] · end-effector frame "
        f"<code>{html.escape(report['frame'])}</code> · base <code>{html.escape(a['base_frame'])}</code> · "
        f"n = {a['n']}</p>",
    ]
    verdict = '<span class="ok">verified</span>' if cc["passed"] else '<span class="bad">MISMATCH</span>'
    parts.append(f"<p>Cross-check against the native implementation: {verdict}.</p>")
    parts += _pose_section(report)
    parts.append("<h2>The arm at q</h2>" + interactive)
    parts.append("<h2>Figures</h2>" + "".join(figures))
    parts += _audit_section(a)
    parts += _jacobians_section(report)
    parts += _singularity_section(report)
    parts += _velocity_section(robot, report)
    parts += _statics_section(robot, report)
    parts += _crosscheck_section(cc)
    parts += _provenance_section(robot, command)
    body = "\n".join(parts)
    return (
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>jacserve: {html.escape(robot.name)}</title><style>{_CSS}</style></head>"
        f"<body>\n{body}\n</body></html>\n"
    )


def _pose_section(report: AnalyzeResult) -> list[str]:
    pose = report["end_effector"]
    if pose is None:
        return []
    T = np.asarray(pose["matrix"], dtype=float)
    return [
        "<h2>End-effector pose</h2>",
        f"<p>T_0_n: the pose of <code>{html.escape(report['frame'])}</code> in the base frame "
        f"<code>{html.escape(report['audit']['base_frame'])}</code> · position p_0_n = "
        f"{_vec(pose['xyz'])} [m] · URDF roll-pitch-yaw {_vec(pose['rpy'])} [rad]</p>",
        _table(
            ["T_0_n", "x", "y", "z", "p [m]"],
            [[r, *(_shown(v) for v in T[i])] for i, r in enumerate(("row 1", "row 2", "row 3", "row 4"))],
        ),
    ]


def _provenance_section(robot: Robot, command: str | None) -> list[str]:
    # The package's version: jacserve/__init__.py is loaded whenever one of its submodules is (and
    # present/ may not import it: it sits above every layer).
    version = sys.modules["jacserve"].__version__
    source = getattr(robot, "source", None)
    rows = [["jacserve version", html.escape(version)]]
    rows.append(
        ["command", f"<code>{html.escape(command)}</code>" if command else "— (built from the library)"]
    )
    if source is not None and Path(source).is_file():
        digest = hashlib.sha256(Path(source).read_bytes()).hexdigest()
        rows.append(["URDF file", f"<code>{html.escape(Path(source).name)}</code>"])
        rows.append(["URDF file sha256", f"<code>{digest}</code>"])
    rows.append(["canonical URDF sha256 (the service's model id)", f"<code>{robot.urdf.sha256}</code>"])
    rows.append(["date (UTC)", datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M:%S")])
    return ["<h2>Provenance</h2>", _table(["", ""], rows)]


def _audit_section(a) -> list[str]:
    parts = ["<h2>Model audit</h2>"]
    parts.append(
        _table(
            ["joint", "type", "axis", "limits [rad | m]", "child link"],
            [
                [
                    html.escape(j["name"]),
                    j["type"],
                    _vec(tuple(round(x, 4) for x in j["axis"])),
                    "unlimited" if j["limits"] is None else f"[{_f(j['limits'][0])}, {_f(j['limits'][1])}]",
                    html.escape(j["child"]),
                ]
                for j in a["joints"]
            ],
        )
    )
    parts.append(f"<p>Chain: {' → '.join(html.escape(c) for c in a['chain'])}</p>")
    kept = ", ".join(html.escape(f["joint"]) for f in a["fixed_frames"]) or "none"
    parts.append(
        f"<p>Fixed joints kept as frames: {kept} · task rows: {','.join(a['task_rows'])} · "
        f"rows the arm moves: {','.join(a['active_rows'])}</p>"
    )
    if a["unusual"]:
        parts.append("<ul>" + "".join(f"<li>{html.escape(u)}</li>" for u in a["unusual"]) + "</ul>")
    return parts


def _jacobians_section(report: AnalyzeResult) -> list[str]:
    parts = ["<h2>Jacobians</h2>"]
    for form in ("conventional", "screw", "body"):
        parts.append(_matrix(report["jacobians"][form]))
    return parts


def _measures_rows(name: str, m) -> list[str]:
    if m is None:
        return [name, "—", "—", "—", "—"]
    cond = m["condition_number"]
    return [
        f"{name} ({','.join(m['rows'])})",
        _vec(m["singular_values"]),
        str(m["rank"]),
        _shown(m["manipulability"]),
        _condition(cond, m["singular_values"]),
    ]


def _singularity_section(report: AnalyzeResult) -> list[str]:
    a, s = report["audit"], report["singularity"]
    parts = ["<h2>Singularity</h2>"]
    kind = f" — {s['kind']}" if s["kind"] else ""
    cond = s["condition_number"]
    parts.append(
        _table(
            ["measure", "value"],
            [
                ["case", f"{s['case']} (m = {len(s['rows'])}, n = {_moving_n(a)})"],
                ["rank", f"{s['rank']} (tolerance {_f(s['tolerance'], 2)} on the scaled σ)"],
                ["singular", f"{s['singular']}{kind}"],
                ["singular values", _vec(s["singular_values"])],
                ["det J", "n/a (not square)" if s["det"] is None else _shown(s["det"])],
                ["manipulability", _shown(s["manipulability"])],
                ["condition number", _condition(cond, s["singular_values"])],
            ],
        )
    )
    parts.append("<h3>Translation and rotation apart</h3>")
    parts.append(
        _table(
            ["rows", "singular values", "rank", "manipulability", "condition number"],
            [_measures_rows("translation", s["translation"]), _measures_rows("rotation", s["rotation"])],
        )
    )
    ve = s["velocity_ellipsoid"]
    if ve is not None:
        parts.append(
            "<h3>Ellipsoid axes (left singular vectors u_i of J)</h3><p>Velocity ellipsoid "
            "{J q̇ : |q̇| ≤ 1}: semi-axis σ_i along u_i; force ellipsoid {F : |Jᵀ F| ≤ 1}: 1/σ_i along u_i "
            "(∞: a direction the structure bears without joint torque).</p>"
        )
        parts.append(
            _table(
                ["i", "velocity semi-axis σ_i", "force semi-axis 1/σ_i", *ve["rows"]],
                [
                    [
                        str(i + 1),
                        _shown(ve["lengths"][i]),
                        _inverse(ve["lengths"][i]),
                        *(_shown(x) for x in u),
                    ]
                    for i, u in enumerate(ve["axes"])
                ],
            )
        )
    parts += _joint_space_vectors(report)
    for d in s["lost_directions"]:
        parts.append(
            f"<p>Lost task direction ({html.escape(', '.join(d['labels']))}): {_vec(d['vector'], 4)}"
            f" — {html.escape(d['text'])}</p>"
        )
    for d in s["null_motions"]:
        parts.append(
            f"<p>Joint motion that moves nothing ({html.escape(', '.join(d['labels']))}): "
            f"{_vec(d['vector'], 4)} — {html.escape(d['text'])}</p>"
        )
    parts.append("<h3>Nearest singular configuration along each joint alone</h3>")
    parts.append(
        _table(
            ["joint", "singular at [rad | m]", "distance from q", "kind"],
            [
                [html.escape(r["joint"]), _f(r["at"]), _shown(r["distance"]), r["kind"] or "—"]
                for r in report["nearest_singular"]
            ],
        )
    )
    return parts


def _joint_space_vectors(report: AnalyzeResult) -> list[str]:
    """The right singular vectors v_i of the task Jacobian: the joint motions each σ_i belongs to."""
    s, J = report["singularity"], report["jacobians"]["conventional"]
    if s["expressed_in"] != J["expressed_in"]:
        return []
    task = np.asarray(J["matrix"])[[list(J["rows"]).index(r) for r in s["rows"]]]  # the task rows of J
    _, sigma, Vt = np.linalg.svd(task)
    return [
        "<h3>Joint-space singular vectors (right singular vectors v_i of J)</h3><p>The unit joint motion "
        "v_i moves the end effector by σ_i along u_i (J v_i = σ_i u_i); rows past the rank move nothing.</p>",
        _table(
            ["i", "σ_i", *J["joints"]],
            [
                [str(i + 1), _shown(sigma[i]) if i < len(sigma) else "0", *(_shown(x) for x in v)]
                for i, v in enumerate(Vt)
            ],
        ),
    ]


_ROW_UNITS = {"v": "m/s", "w": "rad/s"}


def _velocity_section(robot: Robot, report: AnalyzeResult) -> list[str]:
    if report["velocity"] is None:
        return []
    v = report["velocity"]
    units = _units(robot)
    parts = ["<h2>Velocity</h2>"]
    parts.append(
        f"<p>The twist J q̇ of <code>{html.escape(v['frame'])}</code> for the joint rates q̇ below: "
        f"{html.escape(v['form'])} form, expressed in <code>{html.escape(v['expressed_in'])}</code>, "
        f"reference point: {html.escape(v['reference_point'])}.</p>"
    )
    parts.append(
        _table(
            ["joint", "q̇ (input)", "unit"],
            [
                [html.escape(j), _shown(x), units[i][1]]
                for i, (j, x) in enumerate(zip(v["joints"], v["qdot"]))
            ],
        )
    )
    parts.append(
        _table(
            ["row", "twist", "unit"],
            [[r, _shown(x), _ROW_UNITS[r[0]]] for r, x in zip(v["rows"], v["twist"])],
        )
    )
    parts.append(
        _table(
            ["link", "v (own frame) [m/s]", "ω (own frame) [rad/s]"],
            [[html.escape(lv["name"]), _vec(lv["v"]), _vec(lv["w"])] for lv in v["links"]],
        )
    )
    return parts


def _torque_unit(robot: Robot, joint: str) -> str:
    j = robot.joints[robot.joint_names.index(joint)]
    return "N" if j.type == "prismatic" else "N·m"


def _statics_section(robot: Robot, report: AnalyzeResult) -> list[str]:
    parts = ["<h2>Statics</h2>"]
    st = report["statics"]
    joints = st["joints"]
    gravity = st["gravity_tau"]
    if st["wrench"] is not None:
        w = st["wrench"]
        parts.append(
            f"<p>Joint torques τ = Jᵀ F balancing the wrench F = {_vec(w['wrench'])} "
            f"({', '.join(w['wrench_labels'])}; {html.escape(w['pairing'])} pairing, moment about "
            f"{html.escape(w['moment_about'])}, expressed in <code>{html.escape(w['expressed_in'])}</code>) "
            "the end effector exerts, gravity excluded.</p>"
        )
        parts.append(
            _table(
                ["joint", "τ", "unit"],
                [[html.escape(j), _shown(t), _torque_unit(robot, j)] for j, t in zip(w["joints"], w["tau"])],
            )
        )
    else:
        parts.append(
            "<p>Joint torques balancing a unit tip force (1 N) along each base axis (gravity excluded).</p>"
        )
        parts.append(
            _table(
                ["joint", "fx = 1 N", "fy = 1 N", "fz = 1 N", "unit"],
                [
                    [
                        html.escape(j),
                        *(_shown(st["unit_forces"][k]["tau"][i]) for k in ("fx", "fy", "fz")),
                        _torque_unit(robot, j),
                    ]
                    for i, j in enumerate(joints)
                ],
            )
        )
    if gravity is not None:
        parts.append(
            "<h3>Gravity torques</h3><p>The generalized gravity torques g(q) of the URDF's masses "
            "(gravity 9.81 m/s² along −z of the base): the joint torques that hold the arm still at q, "
            "reported apart and never added into τ above.</p>"
        )
        parts.append(
            _table(
                ["joint", "g(q)", "unit"],
                [[html.escape(j), _shown(t), _torque_unit(robot, j)] for j, t in zip(joints, gravity)],
            )
        )
    return parts


def _crosscheck_section(cc) -> list[str]:
    parts = ["<h2>Cross-check</h2>"]
    parts.append(
        "<p>Each result above recomputed by the native implementation (NumPy, its own URDF parser, "
        "no Pinocchio) and compared entry by entry; errors in scientific notation.</p>"
    )
    parts.append(
        _table(
            [
                "result (form or pairing, frame or load)",
                "compared",
                "max abs error",
                "tolerance (scaled)",
                "",
            ],
            [
                [
                    html.escape(r["of"]),
                    html.escape(r["compared"]),
                    _sci(r["max_abs_error"]),
                    _sci(r["tolerance"], 0),
                    '<span class="ok">ok</span>' if r["passed"] else '<span class="bad">FAILED</span>',
                ]
                for r in cc["results"]
            ],
        )
    )
    parts.append(
        _table(
            [
                f"check quantity ({cc['check']['samples']} random q, seed {cc['check']['seed']})",
                "max abs error",
                "tolerance",
            ],
            [
                [html.escape(k), _sci(v), _sci(cc["check"]["tolerance"].get(k), 0)]
                for k, v in cc["check"]["max_abs_error"].items()
            ],
        )
    )
    return parts
