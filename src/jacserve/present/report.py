"""The HTML report of ``jacserve analyze --report``: one self-contained file, images embedded.

Sections follow :func:`jacserve.usecases.analyze.analyze`; the figures are

1. the arm at q (links from forward kinematics, projected) with the translational velocity and
   force ellipses at the tip;
2. the singular values and manipulability along a sweep of each joint;
3. a manipulability map over two joints with the singular curves and refined singular points;
4. for planar arms, the workspace coloured by manipulability;
5. with effort limits, the force polytope and ellipsoid (:mod:`jacserve.present.capacity_plot`).

:func:`build` returns the HTML and the data each figure drew, so tests check numbers, not pixels.
"""

from __future__ import annotations

import base64
import html
from typing import TYPE_CHECKING

import numpy as np

from ..analysis.scan import scan
from . import capacity_plot, plots

if TYPE_CHECKING:  # pragma: no cover
    from ..core.results import AnalyzeResult
    from ..kinematics.model import KinematicModel as Robot

__all__ = ["build"]

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:2em auto;max-width:1100px;
color:#222;line-height:1.4}h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;
margin-top:1.8em}table{border-collapse:collapse;margin:.6em 0;font-size:.9em}td,th{border:1px solid #ddd;
padding:.25em .6em;text-align:right}th{background:#f4f4f4}td:first-child,th:first-child{text-align:left}
.ok{color:#1a7f37}.bad{color:#cf222e;font-weight:bold}figure{margin:1em 0}figcaption{font-size:.9em;
color:#555}img{max-width:100%;border:1px solid #eee}code{background:#f6f8fa;padding:0 .25em}
"""


def _f(x, digits: int = 6) -> str:
    if x is None:
        return "—"
    if isinstance(x, (int, float, np.floating)):
        x = float(x)
        if abs(x) < 1e-12:
            x = 0.0
        return f"{x:.{digits}g}"
    return html.escape(str(x))


def _table(headers, rows) -> str:
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in headers)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _matrix(d: dict) -> str:
    rows = [[html.escape(r), *(_f(v) for v in row)] for r, row in zip(d["rows"], d["matrix"])]
    caption = (
        f"<p>{html.escape(d['form'])} form · frame <code>{html.escape(d['frame'])}</code> · "
        f"expressed in <code>{html.escape(d['expressed_in'])}</code> · reference point: "
        f"{html.escape(d['reference_point'])}</p>"
    )
    return caption + _table(["", *d["joints"]], rows)


def _figure(title: str, caption: str, data: bytes) -> str:
    b64 = base64.b64encode(data).decode()
    return (
        f'<figure><img alt="{html.escape(title)}" src="data:image/png;base64,{b64}">'
        f"<figcaption><b>{html.escape(title)}.</b> {html.escape(caption)}</figcaption></figure>"
    )


def build(
    robot: Robot,
    report: AnalyzeResult,
    map_joints: tuple[str, str] | None = None,
    steps: int = 81,
    progress=None,
) -> tuple[str, dict]:
    """The report's HTML and the data behind each figure.

    Args:
        robot: the model analysed.
        report: the dict :func:`jacserve.usecases.analyze.analyze` returned.
        map_joints: the two joints of the manipulability map (default: the first two joints for a
            2-joint arm, else the second and third).
        steps: grid points per joint of the map.
        progress: called with a short message before each figure.
    """
    say = progress or (lambda _msg: None)
    q = np.asarray(report["q"], dtype=float)
    frame = report["frame"]
    rows = report["audit"]["task_rows"]
    planar = plots.is_planar(robot, q)
    figures, data = [], {}

    say("figure: arm and ellipses")
    planes = ("xy",) if planar else ("xy", "xz", "yz")
    axes, arm = plots.arm_figure(robot, q, frame, planes=planes)
    data["arm"] = arm
    figures.append(
        _figure(
            "The arm at q",
            "Links from forward kinematics, projected; the velocity ellipse "
            "{J_v q̇ : |q̇| ≤ 1} and the force ellipse {f : |J_vᵀ f| ≤ 1} at the tip, "
            "translational rows, scaled to the arm's size.",
            plots.png(axes[0].figure),
        )
    )

    say("figure: joint sweeps")
    fig, sweeps = plots.joint_sweep(robot, q, frame, rows=rows)
    data["sweeps"] = sweeps
    figures.append(
        _figure(
            "Singular values along each joint",
            f"Each joint swept over its range, the others "
            f"held at q; task rows {','.join(rows)}; the red line marks q.",
            plots.png(fig),
        )
    )

    if robot.n >= 2:
        say("figure: manipulability map")
        names = robot.joint_names
        pair = map_joints or ((names[0], names[1]) if robot.n == 2 else (names[1], names[2]))
        sc = scan(robot, q, frame, rows=rows, grid=pair, steps=steps, max_points=12)
        data["map"] = sc
        ax = plots.manipulability_map(sc, robot)
        figures.append(
            _figure(
                "Manipulability map",
                f"Manipulability over {pair[0]} × {pair[1]} (others at q), "
                "the singular curves in red and the refined singular configurations.",
                plots.png(ax.figure),
            )
        )

    if planar:
        say("figure: workspace")
        fig, ws = plots.workspace_map(robot, frame)
        data["workspace"] = ws
        figures.append(
            _figure(
                "Workspace",
                "Random reachable tip positions coloured by manipulability (rows vx, vy).",
                plots.png(fig),
            )
        )

    figures += _capacity_figure(robot, q, frame, rows, data, say)
    return _page(robot, report, figures), data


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


def _page(robot: Robot, report: AnalyzeResult, figures: list[str]) -> str:
    a = report["audit"]
    cc = report["crosscheck"]
    parts = [
        f"<h1>jacserve analysis: {html.escape(robot.name)}</h1>",
        f"<p>q = ({', '.join(_f(v) for v in report['q'])}) [rad | m] · end-effector frame "
        f"<code>{html.escape(report['frame'])}</code> · base <code>{html.escape(a['base_frame'])}</code> · "
        f"n = {a['n']}</p>",
    ]
    verdict = '<span class="ok">verified</span>' if cc["passed"] else '<span class="bad">MISMATCH</span>'
    parts.append(f"<p>Cross-check against the native implementation: {verdict}.</p>")
    parts.append("<h2>Figures</h2>" + "".join(figures))
    parts += _audit_section(a)
    parts += _jacobians_section(report)
    parts += _singularity_section(report)
    parts += _velocity_section(report)
    parts += _statics_section(report)
    parts += _crosscheck_section(cc)
    body = "\n".join(parts)
    return (
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>jacserve: {html.escape(robot.name)}</title><style>{_CSS}</style></head>"
        f"<body>\n{body}\n</body></html>\n"
    )


def _audit_section(a) -> list[str]:
    parts = ["<h2>Model audit</h2>"]
    parts.append(
        _table(
            ["joint", "type", "axis", "limits [rad | m]", "child link"],
            [
                [
                    html.escape(j["name"]),
                    j["type"],
                    _f(tuple(round(x, 4) for x in j["axis"])),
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


def _singularity_section(report: AnalyzeResult) -> list[str]:
    a, s = report["audit"], report["singularity"]
    parts = ["<h2>Singularity</h2>"]
    kind = f" — {s['kind']}" if s["kind"] else ""
    parts.append(
        _table(
            ["measure", "value"],
            [
                ["case", f"{s['case']} (m = {len(s['rows'])}, n = {a['n']})"],
                ["rank", f"{s['rank']} (tolerance {_f(s['tolerance'], 2)})"],
                ["singular", f"{s['singular']}{kind}"],
                ["singular values", ", ".join(_f(v) for v in s["singular_values"])],
                ["det J", "n/a (not square)" if s["det"] is None else _f(s["det"])],
                ["manipulability", _f(s["manipulability"])],
                ["condition number", "∞" if s["condition_number"] is None else _f(s["condition_number"])],
            ],
        )
    )
    for d in s["lost_directions"]:
        parts.append(f"<p>Lost task direction: {html.escape(d['text'])}</p>")
    for d in s["null_motions"]:
        parts.append(f"<p>Joint motion that moves nothing: {html.escape(d['text'])}</p>")
    parts.append(
        _table(
            ["joint", "nearest singular value of the joint", "distance", "kind"],
            [
                [html.escape(r["joint"]), _f(r["at"]), _f(r["distance"]), r["kind"] or "—"]
                for r in report["nearest_singular"]
            ],
        )
    )
    return parts


def _velocity_section(report: AnalyzeResult) -> list[str]:
    if report["velocity"] is None:
        return []
    v = report["velocity"]
    parts = ["<h2>Velocity</h2>"]
    parts.append(_table(["row", "twist"], [[r, _f(x)] for r, x in zip(v["rows"], v["twist"])]))
    parts.append(
        _table(
            ["link", "v (own frame) [m/s]", "ω (own frame) [rad/s]"],
            [
                [
                    html.escape(lv["name"]),
                    _f(tuple(round(x, 6) for x in lv["v"])),
                    _f(tuple(round(x, 6) for x in lv["w"])),
                ]
                for lv in v["links"]
            ],
        )
    )
    return parts


def _statics_section(report: AnalyzeResult) -> list[str]:
    parts = ["<h2>Statics</h2>"]
    st = report["statics"]
    if st["wrench"] is not None:
        w = st["wrench"]
        parts.append(
            _table(["joint", "tau"], [[html.escape(j), _f(t)] for j, t in zip(w["joints"], w["tau"])])
        )
        return parts
    joints = st["joints"]
    parts.append(
        "<p>Joint torques balancing a unit tip force (1 N) along each base axis (gravity excluded).</p>"
    )
    parts.append(
        _table(
            ["joint", "fx = 1 N", "fy = 1 N", "fz = 1 N"],
            [
                [html.escape(j), *(_f(st["unit_forces"][k]["tau"][i]) for k in ("fx", "fy", "fz"))]
                for i, j in enumerate(joints)
            ],
        )
    )
    return parts


def _crosscheck_section(cc) -> list[str]:
    parts = ["<h2>Cross-check</h2>"]
    parts.append(
        _table(
            ["result", "max abs error vs native", "tolerance", ""],
            [
                [
                    html.escape(r["of"]),
                    _f(r["max_abs_error"], 3),
                    _f(r["tolerance"], 1),
                    '<span class="ok">ok</span>' if r["passed"] else '<span class="bad">FAILED</span>',
                ]
                for r in cc["results"]
            ],
        )
    )
    parts.append(
        _table(
            ["check quantity (5 random configurations)", "max abs error"],
            [[html.escape(k), _f(v, 3)] for k, v in cc["check"]["max_abs_error"].items()],
        )
    )
    return parts
