"""`jacserve analyze` and its HTML report: sections, numbers equal to the single commands, plots' data."""

from __future__ import annotations

import base64
import json
import re
import struct
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from chromium_support import needs_chromium, run_chromium
from jacserve import report as html_report
from jacserve.analyze import analyze
from jacserve.cli import main
from jacserve.present import plots

from helpers import assert_close

REPO = Path(__file__).resolve().parents[1]
SECTIONS = ("audit", "jacobians", "singularity", "nearest_singular", "velocity", "statics", "crosscheck")


def cli_json(capsys, *argv):
    assert main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_analyze_json_has_every_section_equal_to_the_single_commands(capsys):
    q, qd = "0.1,-1.0,1.2,-0.3,0.8,0.2", "0.1,0.2,-0.1,0.3,0.1,-0.2"
    rep = cli_json(capsys, "analyze", "ur5", "--q", q, "--qdot", qd, "--wrench", "1,2,3,0.1,0.2,0.3")
    for key in SECTIONS:
        assert rep[key] is not None, key
    for form in ("conventional", "screw", "body"):
        single = cli_json(capsys, "jacobian", "ur5", "--q", q, "--form", form)
        assert_close(rep["jacobians"][form]["matrix"], single["matrix"], 0.0, form)
        assert rep["jacobians"][form]["rows"] == single["rows"]
    sing = cli_json(capsys, "singularity", "ur5", "--q", q)
    assert_close(rep["singularity"]["singular_values"], sing["singular_values"], 0.0)
    assert rep["singularity"]["rank"] == sing["rank"]
    vel = cli_json(capsys, "velocity", "ur5", "--q", q, "--qdot", qd)
    assert_close(rep["velocity"]["twist"], vel["twist"], 0.0)
    st = cli_json(capsys, "statics", "ur5", "--q", q, "--wrench", "1,2,3,0.1,0.2,0.3")
    assert_close(rep["statics"]["wrench"]["tau"], st["tau"], 0.0)
    assert rep["crosscheck"]["passed"] and rep["audit"]["chain"][-1] == "tool0"


def test_default_statics_are_unit_forces_and_audit_notes(robot):
    r = robot("kinova")
    rep = analyze(r, r.neutral()).to_dict()  # the typed result, as its JSON
    J = r.jacobian(r.neutral()).matrix
    for k, name in enumerate(("fx", "fy", "fz")):
        assert_close(rep["statics"]["unit_forces"][name]["tau"], J[k], 1e-12, name)  # Jᵀ e_k
    assert any("continuous" in u for u in rep["audit"]["unusual"])
    assert rep["audit"]["active_rows"] == ["vx", "vy", "vz", "wx", "wy", "wz"]


def test_nearest_singular_along_each_joint_on_the_seed_arm(robot):
    rep = analyze(robot("planar-2r"), np.array([0.3, 0.9])).to_dict()
    by = {r["joint"]: r for r in rep["nearest_singular"]}
    assert by["joint1"]["distance"] is None  # θ1 never changes the singularity of the 2R arm
    assert by["joint2"]["distance"] == pytest.approx(-0.9, abs=1e-9) and by["joint2"]["kind"] == "boundary"
    assert rep["audit"]["task_rows"] == ["vx", "vy"] and rep["audit"]["active_rows"] == ["vx", "vy", "wz"]


def test_q_random_with_seed(capsys, robot):
    a = cli_json(capsys, "analyze", "planar-3r", "--q", "random:7")
    b = cli_json(capsys, "analyze", "planar-3r", "--q", "random:7")
    assert a["q"] == b["q"] and not robot("planar-3r").outside_limits(np.array(a["q"]))


class _Doc(HTMLParser):
    VOID = frozenset({"meta", "img", "br", "hr", "input", "link"})

    def __init__(self):
        super().__init__()
        self.stack, self.images, self.errors, self.tags = [], [], [], set()

    def handle_starttag(self, tag, attrs):
        self.tags.add(tag)
        if tag == "img":
            self.images.append(dict(attrs))
        if tag not in self.VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"unbalanced </{tag}> (open: {self.stack[-3:]})")
        else:
            self.stack.pop()


def png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


@pytest.fixture(scope="module")
def seed_report(tmp_path_factory):
    path = tmp_path_factory.mktemp("report") / "planar.html"
    assert main(["analyze", "planar-2r", "--q", "0.3,0.9", "--qdot", "0.1,0.2", "--report", str(path)]) == 0
    return path


def test_report_is_valid_self_contained_html_with_real_pngs(seed_report):
    text = seed_report.read_text()
    doc = _Doc()
    doc.feed(text)
    assert not doc.errors and not doc.stack, doc.errors
    assert (
        text.startswith("<!DOCTYPE html>") and {"html", "head", "body", "h1", "table", "figure"} <= doc.tags
    )
    assert len(doc.images) == 5  # arm drawing, sweeps, map, workspace (planar), force capacity
    for img in doc.images:
        assert img["src"].startswith("data:image/png;base64,")
        w, h = png_size(base64.b64decode(img["src"].split(",", 1)[1]))
        assert 300 <= w <= 3000 and 200 <= h <= 3000
    outside_scripts = re.sub(r"<script[^>]*>.*?</script>", "", text, flags=re.S)  # plotly.js holds URLs
    assert not re.search(r"(src|href)=\"(http|file|/)", outside_scripts)  # nothing outside the file
    # The 3D view: plotly's script embedded (compressed, no CDN), one plot div.
    assert 'id="jacserve-3d"' in text and "Plotly.newPlot" in text
    assert not re.search(r"<script[^>]+src=", text)
    assert text.count('<script type="application/gzip;base64" id="jacserve-plotly-gz">') == 1
    assert len(text.encode()) < 1_500_000  # plotly's full bundle alone was 4.7 MB (issue 26)


def _cells(page: str, heading: str) -> list[list[str]]:
    """The rows (cells as text) of the first table after ``<h2>heading</h2>`` or ``<h3>heading</h3>``."""
    at = re.search(rf"<h[23]>{re.escape(heading)}</h[23]>", page)
    assert at, heading
    table = page[at.end() :].split("<table>", 1)[1].split("</table>", 1)[0]
    body = table.split("<tbody>", 1)[1]
    return [
        [re.sub(r"<[^>]+>", "", c) for c in re.findall(r"<td>(.*?)</td>", row)]
        for row in re.findall(r"<tr>(.*?)</tr>", body)
    ]


def _planar_2r(q):
    """Closed form of the seed arm (L1 = 0.5 m, L2 = 0.3 m): joint origins, tip, J (rows vx, vy)."""
    t1, t12 = q[0], q[0] + q[1]
    elbow = np.array([0.5 * np.cos(t1), 0.5 * np.sin(t1), 0.0])
    tip = elbow + [0.3 * np.cos(t12), 0.3 * np.sin(t12), 0.0]
    J = np.array([[-tip[1], -0.3 * np.sin(t12)], [tip[0], 0.3 * np.cos(t12)]])
    return elbow, tip, J


def test_report_sections_pose_velocity_units_gravity_and_provenance(seed_report):
    page = seed_report.read_text()
    q = np.array([0.3, 0.9])
    _, tip, _ = _planar_2r(q)
    pose = _cells(page, "End-effector pose")
    assert_close([float(r[4]) for r in pose[:3]], tip, 1e-6, "p_0_n")  # 6 significant digits
    assert_close(float(pose[0][1]), np.cos(1.2), 1e-6, "R_0_n[0,0] = cos(θ1+θ2)")
    qdot = _cells(page, "Velocity")
    assert [(r[0], float(r[1]), r[2]) for r in qdot] == [("joint1", 0.1, "rad/s"), ("joint2", 0.2, "rad/s")]
    assert "reference point" in page.split("<h2>Velocity</h2>", 1)[1][:600]
    gravity = _cells(page, "Gravity torques")  # every axis along gravity: g(q) = 0
    assert [r[0] for r in gravity] == ["joint1", "joint2"] and all(float(r[1]) == 0 for r in gravity)
    # Joint-space singular vectors: J v_i = σ_i u_i with the closed-form J (rows vx, vy).
    _, _, J = _planar_2r(q)
    vrows = _cells(page, "Joint-space singular vectors (right singular vectors v_i of J)")
    _, sigma, Vt = np.linalg.svd(J)
    for i, row in enumerate(vrows):
        assert abs(float(row[1]) - sigma[i]) < 1e-6
        assert abs(abs(np.array([float(x) for x in row[2:]]) @ Vt[i]) - 1) < 1e-5
    split = _cells(page, "Translation and rotation apart")
    assert split[0][0].startswith("translation (vx,vy)") and split[1][1] == "—"  # rows vx,vy: no rotation
    prov = dict((r[0], r[1]) for r in _cells(page, "Provenance"))
    import hashlib

    from jacserve import __version__

    model_file = REPO / "models" / "planar_2r.urdf"
    assert prov["jacserve version"] == __version__
    assert prov["URDF file sha256"] == hashlib.sha256(model_file.read_bytes()).hexdigest()
    assert prov["command"].startswith("jacserve analyze planar-2r --q 0.3,0.9 --qdot 0.1,0.2 --report ")
    assert re.fullmatch(r"\d{4}-\d\d-\d\d \d\d:\d\d:\d\d", prov["date (UTC)"])


def test_report_crosscheck_table_shows_tiny_residuals_and_tells_rows_apart(seed_report, capsys):
    page = seed_report.read_text()
    rows = _cells(page, "Cross-check")
    labels = [r[0] for r in rows]
    assert len(set(labels)) == len(labels) == 7, labels  # 3 Jacobian forms, the velocity, 3 unit forces
    assert "statics (conventional, fx = 1 N)" in labels
    assert "jacobian (body, expressed in tip)" in labels
    assert all(re.fullmatch(r"\d\.\d\de[+-]\d\d", r[2]) for r in rows), [r[2] for r in rows]
    # The JSON holds the same residuals, some of them round-off (not exactly 0).
    rep = cli_json(capsys, "analyze", "planar-2r", "--q", "0.3,0.9")
    shown = {r[0]: float(r[2]) for r in rows}
    for r in rep["crosscheck"]["results"]:
        assert abs(shown[r["of"]] - r["max_abs_error"]) <= 0.01 * r["max_abs_error"], r
    assert any(0 < r["max_abs_error"] < 1e-12 for r in rep["crosscheck"]["results"])


def test_report_3d_scene_is_the_closed_form_arm_with_one_ellipsoid_scale(robot):
    r = robot("planar-2r")
    q = np.array([0.3, 0.9])
    rep = analyze(r, q)
    page, data = html_report.build(r, rep, steps=41)
    elbow, tip, J = _planar_2r(q)
    sc = data["scene"]
    assert_close(sc.joint_origins, [[0, 0, 0], elbow], 1e-12, "joint origins")
    assert_close(sc.p_0_n, tip, 1e-12, "tip")
    assert_close(np.abs(sc.joint_axes[:, 2]), [1, 1], 1e-12, "joint axes along z")
    U, s, _ = np.linalg.svd(J)
    assert_close(sc.velocity.lengths, s, 1e-12, "σ")
    assert_close(sc.force.lengths, 1 / s, 1e-9, "1/σ")
    for k in range(2):  # semi-axes along the singular vectors of the closed-form J
        assert abs(abs(sc.velocity.directions[:2, k] @ U[:, k]) - 1) < 1e-12
    # One scale: velocity and force drawn with the same factor, in the 3D view and the drawing alike.
    v_drawn, f_drawn = data["arm"]["velocity_axes"], data["arm"]["force_axes"]
    assert_close(np.linalg.norm(v_drawn, axis=0) / s, [sc.scale] * 2, 1e-12, "velocity scale")
    assert_close(np.linalg.norm(f_drawn, axis=0) * s, [sc.scale] * 2, 1e-9, "force scale")
    assert f"{sc.scale:.3g} m drawn" in page
    # The plotly figure draws the links through the same points.
    links = next(t for t in data["view3d"].data if (t.name or "").startswith("links"))
    drawn = np.c_[links.x, links.y, links.z]
    assert_close(drawn[[0, -1]], [[0, 0, 0], tip], 1e-12, "plotly links: base and tip")
    assert np.min(np.linalg.norm(drawn - elbow, axis=1)) < 1e-12, "the elbow is a point of the links"


def test_report_at_a_singularity_draws_the_lost_direction_and_numbers_singular_points(robot):
    r = robot("planar-2r")
    q = np.array([0.3, 0.0])  # stretched out: the radial direction is lost
    rep = analyze(r, q)
    page, data = html_report.build(r, rep, steps=41)
    sc = data["scene"]
    radial = np.array([np.cos(0.3), np.sin(0.3), 0.0])
    assert sc.lost is not None and abs(abs(sc.lost @ radial) - 1) < 1e-9
    assert sc.clipped and not np.isfinite(sc.force.lengths).all()
    assert any((t.name or "").startswith("lost direction") for t in data["view3d"].data)
    # The current q is starred on the map.
    ax = plots.manipulability_map(data["map"], r, q=q)
    star = next(line for line in ax.lines if line.get_label() == "the current q")
    assert_close(np.r_[star.get_xdata(), star.get_ydata()], q, 0.0, "q on the map")
    # Each singular point: a marker coloured by its kind, numbered 1, 2, … as in the table.
    import matplotlib.colors as mcolors

    markers = [line for line in ax.lines if line.get_marker() == "o" and len(line.get_xdata()) == 1]
    assert len(markers) == len(data["map"].points)
    for line, p in zip(markers, data["map"].points):
        assert mcolors.same_color(line.get_color(), plots.KIND_COLOURS[p.kind])
        assert_close([line.get_xdata()[0], line.get_ydata()[0]], p.q, 0.0, "marker at the point")
    assert [t.get_text() for t in ax.texts] == [str(k) for k in range(1, len(markers) + 1)]
    plots.pyplot().close(ax.figure)
    points = _cells(page, "Singular configurations on the map")
    assert len(points) == len(data["map"].points) >= 1
    assert [p[0] for p in points] == [str(k) for k in range(1, len(points) + 1)]
    for row, p in zip(points, data["map"].points):
        assert row[2] == (p.kind or "unclassified")
        assert min(abs(p.q[1]), abs(abs(p.q[1]) - np.pi)) < 1e-6  # on θ2 = 0 or ±π (closed form)


def test_report_plot_data_is_right(robot):
    r = robot("planar-2r")
    q = np.array([0.3, 0.9])
    rep = analyze(r, q)
    _, data = html_report.build(r, rep, steps=41)
    # The manipulability map's minimum lies on the seed arm's singular lines θ2 = 0 or ±π.
    t2 = data["map"].grid["min_manipulability_at"][1]
    assert min(abs(t2), abs(abs(t2) - np.pi)) < 1e-12
    # The sweep of joint 2 reaches σ_min = 0 at θ2 = 0; joint 1 changes nothing.
    values, S, _ = data["sweeps"]["joint2"]
    assert S[np.argmin(np.abs(values)), -1] < 1e-9
    _, S1, _ = data["sweeps"]["joint1"]
    assert np.ptp(S1[:, -1]) < 1e-12
    assert data["workspace"]["points"].shape[1] == 2


def test_report_of_a_spatial_arm_has_one_3d_drawing_and_gravity_torques(robot):
    import pinocchio as pin

    r = robot("ur5")
    q = np.array([0.1, -1.0, 1.2, -0.3, 0.8, 0.2])
    rep = analyze(r, q)
    page, data = html_report.build(r, rep, steps=21)
    assert not data["arm"]["planar"] and "workspace" not in data
    assert page.count('<img alt="') == 4  # drawing, sweeps, map, force capacity
    # g(q) by Pinocchio's RNEA at rest (a different algorithm from computeGeneralizedGravity).
    g = pin.rnea(r.model, r.model.createData(), r.to_pinocchio(q), np.zeros(r.n), np.zeros(r.n))
    assert_close(rep.statics.gravity_tau, g, 1e-9, "gravity torques")
    shown = [float(row[1]) for row in _cells(page, "Gravity torques")]
    assert_close(shown, g, 1e-5 * max(1, np.max(np.abs(g))), "shown")
    assert len(data["scene"].joint_names) == 6 and data["scene"].rows == ("vx", "vy", "vz")


def test_report_refuses_a_path_that_is_not_html(tmp_path, capsys):
    out = tmp_path / "r.pdf"
    assert main(["analyze", "planar-2r", "--q", "0.3,0.9", "--report", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "FILE.html" in err and "r.pdf" in err
    assert not out.exists()


def _screenshot(page, tmp_path, size=(1200, 900)) -> np.ndarray:
    shot = tmp_path / "shot.png"
    run_chromium(
        "--disable-quic",
        f"--window-size={size[0]},{size[1]}",
        f"--screenshot={shot}",
        page.as_uri(),
        budget_ms=60000,
    )
    import matplotlib.image as mpimg

    return mpimg.imread(shot)[..., :3]


@needs_chromium
def test_report_opens_in_headless_chromium_and_renders_the_3d_view_and_the_drawing(seed_report, tmp_path):
    from jacserve.present.view3d import LINK_COLOUR

    img = _screenshot(seed_report, tmp_path, (1200, 2000))
    assert img.shape[0] == 2000 and img.shape[1] == 1200
    # The 3D view (WebGL) draws the links in a colour nothing else uses; its legend swatch sits at
    # the left (x < 300 px), so pixels right of it come from the rendered scene itself.
    purple = np.array([int(c) for c in LINK_COLOUR[4:-1].split(",")])
    scene = np.all(np.abs(img[:, 300:] * 255 - purple) < 30, axis=-1)
    assert scene.sum() > 300, "the plotly 3D view did not render (no link pixels)"
    # The static drawing below it: the velocity ellipse in matplotlib's tab:blue (31, 119, 180).
    blue = np.all(np.abs(img * 255 - [31, 119, 180]) < 40, axis=-1)
    assert blue.sum() > 200, "the arm drawing is not visible in the screenshot"


def test_report_at_the_ur5_wrist_singularity_shows_infinity_and_no_round_off(robot):
    r = robot("ur5")
    q = np.array([0.1, -1.0, 1.2, -0.3, 0.0, 0.2])  # wrist_2 = 0: joints 4 and 6 line up
    page, _ = html_report.build(r, analyze(r, q), steps=11)
    measures = dict((row[0], row[1]) for row in _cells(page, "Singularity"))
    assert measures["singular"] == "True — interior" and measures["condition number"] == "∞"
    axes = _cells(page, "Ellipsoid axes (left singular vectors u_i of J)")
    assert axes[-1][1] == "0" and axes[-1][2] == "∞"  # σ_6 = 0: no motion, unbounded force
    jac = page.split("<h2>Jacobians</h2>", 1)[1].split("<h2>Singularity</h2>", 1)[0]
    cells = re.findall(r"<td>([^<]*)</td>", jac)
    assert cells and not [c for c in cells if re.search(r"e-\d", c)]  # 4.9e-12 round-off shows as 0
