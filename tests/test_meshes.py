"""The 3D view's meshes (issue 26, item 1) and the clipping words of its ellipsoids (item 2).

The placement is checked against Pinocchio's own geometry (``buildGeomFromUrdf`` with the visual
type, ``updateGeometryPlacements``: ``oMg``) applied to the vertices this file reads from the STL
text itself; the package folders against the fixture's layout.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pinocchio as pin
import pytest

import jacserve
from jacserve.model.registry import example_robot_data_dir
from jacserve.model.visuals import VisualSource, resolve_filename
from jacserve.present import meshes, plots, report, scene, view3d

from helpers import run_cli

# Two triangles, four distinct vertices [m] (the STL's own units).
STL_VERTICES = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.2, 0.0], [0.1, 0.2, 0.05]])
STL = """solid part
facet normal 0 0 1
outer loop
vertex 0 0 0
vertex 0.1 0 0
vertex 0 0.2 0
endloop
endfacet
facet normal 0 0 1
outer loop
vertex 0.1 0 0
vertex 0.1 0.2 0.05
vertex 0 0.2 0
endloop
endfacet
endsolid part
"""
URDF = """<robot name="meshed">
<link name="base"><visual><origin xyz="0 0 0.05" rpy="0 0 0.3"/><geometry><box size="0.2 0.3 0.1"/></geometry>
</visual></link>
<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
<origin xyz="0 0 0.1" rpy="0.1 0 0.2"/>
<axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
<link name="l1"><visual><origin xyz="0.05 0.02 0.3" rpy="0.3 -0.4 0.5"/>
<geometry><mesh filename="package://meshpkg/meshes/part.stl" scale="0.5 2 1.5"/></geometry></visual></link>
<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.4 0 0.2"/>
<axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
<link name="l2"><visual><geometry><mesh filename="package://meshpkg/meshes/L2FILE"/></geometry></visual></link>
</robot>
"""


@pytest.fixture
def meshed(tmp_path):
    """A package ``meshpkg`` (package.xml, meshes/part.stl) under ``pkgs/``, and URDFs in ``robot/``."""
    pkg = tmp_path / "pkgs" / "meshpkg"
    (pkg / "meshes").mkdir(parents=True)
    (pkg / "package.xml").write_text("<package format='2'><name>meshpkg</name></package>")
    (pkg / "meshes" / "part.stl").write_text(STL)
    (tmp_path / "robot").mkdir()
    whole = tmp_path / "robot" / "meshed.urdf"
    whole.write_text(URDF.replace("L2FILE", "part.stl"))
    broken = tmp_path / "robot" / "broken.urdf"
    broken.write_text(URDF.replace("L2FILE", "nothere.stl"))
    return tmp_path, whole, broken


def _stl_vertices(text: str) -> np.ndarray:
    """The distinct vertices of an ASCII STL, read here (not by trimesh)."""
    rows = [tuple(float(v) for v in m) for m in re.findall(r"vertex\s+(\S+)\s+(\S+)\s+(\S+)", text)]
    return np.array(sorted(set(rows)))


def _pinocchio_geometry(urdf, package_dir, q):
    """Pinocchio's visual geometry of ``urdf`` at q: per object, (link name, oMg, mesh scale)."""
    model = pin.buildModelFromUrdf(str(urdf))
    geom = pin.buildGeomFromUrdf(model, str(urdf), pin.GeometryType.VISUAL, package_dirs=[str(package_dir)])
    data, gdata = model.createData(), geom.createData()
    pin.forwardKinematics(model, data, q)
    pin.updateGeometryPlacements(model, data, geom, gdata)
    return [
        (model.frames[o.parentFrame].name, gdata.oMg[i], np.asarray(o.meshScale))
        for i, o in enumerate(geom.geometryObjects)
    ]


def _mesh_traces(page: str) -> int:
    """The meshes drawn by the report's 3D view (its figure's traces in the meshes' legend group)."""
    return page.count('"legendgroup":"meshes"')


def _nearest(points: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """For each target, the distance to the nearest of ``points``."""
    return np.min(np.linalg.norm(points[None, :, :] - targets[:, None, :], axis=-1), axis=1)


def test_a_mesh_vertex_is_placed_where_pinocchio_places_the_file_vertex(meshed):
    root, urdf, _ = meshed
    robot = jacserve.load(urdf, package_paths=[root / "pkgs"])
    arm = meshes.arm_meshes(robot)
    assert not arm.missing and {p.link for p in arm.parts} == {"base", "l1", "l2"}
    q = np.array([0.7, -0.4])
    placed = {p.link: p.vertices.astype(float) for p in arm.placed(robot.state(q))}
    file_vertices = _stl_vertices(STL)
    assert np.allclose(file_vertices, np.unique(STL_VERTICES, axis=0))
    checked = 0
    for link, oMg, scale in _pinocchio_geometry(urdf, root / "pkgs", q):
        if link == "base":  # the box: its 8 corners ±size/2 in the visual's frame
            half = np.array([0.2, 0.3, 0.1]) / 2
            local = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * half
        else:
            local = file_vertices * scale  # the URDF's scale, per axis, as Pinocchio reads it
        expected = local @ oMg.rotation.T + oMg.translation
        assert len(placed[link]) == len(expected), link
        assert np.max(_nearest(placed[link], expected)) < 1e-6, link
        checked += 1
    assert checked == 3


def test_a_missing_mesh_is_one_warning_naming_the_file_and_the_rest_is_drawn(meshed, tmp_path, capsys):
    root, _, broken = meshed
    robot = jacserve.load(broken, package_paths=[root / "pkgs"])
    arm = meshes.arm_meshes(robot)
    assert [p.link for p in arm.parts] == ["base", "l1"]  # l2: sticks only
    assert arm.warnings() == [
        "mesh package://meshpkg/meshes/nothere.stl not found: its link is drawn as sticks"
    ]
    out = tmp_path / "r.html"
    argv = ["analyze", str(broken), "--package-path", str(root / "pkgs"), "--report", str(out)]
    code, _, err = run_cli(capsys, *argv)
    assert code == 0, err
    warned = [line for line in err.splitlines() if line.startswith("warning:")]
    assert len(warned) == 1 and "nothere.stl" in warned[0], err
    page = out.read_text()
    assert _mesh_traces(page) == 2 and "nothere.stl not found" in page


def test_package_uris_resolve_through_package_path_then_ros_package_path(meshed, monkeypatch):
    root, urdf, _ = meshed
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    target = (root / "pkgs" / "meshpkg" / "meshes" / "part.stl").resolve()
    text = urdf.read_bytes()
    given = VisualSource(text, urdf, package_paths=(root / "pkgs",))
    assert resolve_filename("package://meshpkg/meshes/part.stl", given) == target
    assert resolve_filename("$(find meshpkg)/meshes/part.stl", given) == target
    alone = VisualSource(text, urdf)
    assert resolve_filename("package://meshpkg/meshes/part.stl", alone) is None  # nowhere to look
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(root / "pkgs"))
    assert resolve_filename("package://meshpkg/meshes/part.stl", alone) == target
    # file:// and a path relative to the URDF's folder
    assert resolve_filename(target.as_uri(), alone) == target
    assert resolve_filename("../pkgs/meshpkg/meshes/part.stl", alone).resolve() == target
    # Without a package path the CLI draws sticks and says which file it did not find.
    monkeypatch.delenv("ROS_PACKAGE_PATH")
    arm = meshes.arm_meshes(jacserve.load(urdf))
    assert [p.link for p in arm.parts] == ["base"] and len(arm.missing) == 1


@pytest.mark.skipif(example_robot_data_dir() is None, reason="example-robot-data is not installed")
def test_erd_names_find_their_meshes_in_example_robot_data():
    robot = jacserve.load("ur5")
    src = robot.visual_source
    files = {
        resolve_filename(f"package://example-robot-data/robots/ur_description/meshes/ur5/visual/{n}.dae", src)
        for n in ("base", "shoulder", "wrist3")
    }
    folder = example_robot_data_dir() / "ur_description" / "meshes" / "ur5" / "visual"
    assert files == {(folder / f"{n}.dae").resolve() for n in ("base", "shoulder", "wrist3")}
    arm = meshes.arm_meshes(robot)
    assert not arm.missing and len(arm.parts) == 7
    assert all(len(p.faces) <= meshes.FACES_PER_LINK for p in arm.parts)


def test_simplify_bounds_the_faces_and_keeps_the_shape():
    # A fine sphere (lat-long, 120 × 60): about 14 000 triangles.
    t, p = np.meshgrid(np.linspace(0, 2 * np.pi, 121)[:-1], np.linspace(0, np.pi, 61))
    V = np.c_[(np.sin(p) * np.cos(t)).ravel(), (np.sin(p) * np.sin(t)).ravel(), np.cos(p).ravel()]
    idx = np.arange(V.shape[0]).reshape(61, 120)
    a, b = idx[:-1], np.roll(idx, -1, axis=1)[:-1]
    c, d = idx[1:], np.roll(idx, -1, axis=1)[1:]
    F = np.r_[np.c_[a.ravel(), c.ravel(), d.ravel()], np.c_[a.ravel(), d.ravel(), b.ravel()]]
    Vs, Fs = meshes.simplify(V, F, 800)
    assert 200 < len(Fs) <= 800
    radius = np.linalg.norm(Vs, axis=1)
    assert np.all(radius < 1.0 + 1e-9) and np.all(radius > 0.8)  # still the unit sphere, inside it
    assert Fs.max() < len(Vs)


def _planar_scene(q2):
    robot = jacserve.load("planar-2r")
    return scene.arm_scene(robot, np.array([0.3, q2]), robot.default_frame)


def _legend(fig) -> list[str]:
    return [t.name for t in fig.data if t.showlegend is not False and t.name]


def test_a_long_bounded_force_ellipse_says_clipped_and_never_unbounded():
    # planar-2r (links 0.5 m and 0.3 m) at q2 = 0.05: J_v's σ, from the arm's Jacobian written here.
    q1, q2, l1, l2 = 0.3, 0.05, 0.5, 0.3
    J = np.array(
        [
            [-l1 * np.sin(q1) - l2 * np.sin(q1 + q2), -l2 * np.sin(q1 + q2)],
            [l1 * np.cos(q1) + l2 * np.cos(q1 + q2), l2 * np.cos(q1 + q2)],
        ]
    )
    sigma = np.linalg.svd(J, compute_uv=False)
    assert 0 < sigma[-1] < 0.05 * sigma[0]  # bounded, and 1/σ_2 far longer than 1/σ_1
    sc = _planar_scene(q2)
    assert np.allclose(np.sort(sc.velocity.lengths), np.sort(sigma), atol=1e-9)
    reach = np.hypot(l1 + l2 * np.cos(q2), l2 * np.sin(q2))  # the tip's distance from the base
    limit = scene.CLIP * reach
    assert sc.clip == pytest.approx(limit, rel=0.01)
    label = f"force ellipsoid, clipped (longer than {sc.clip:.2g} m)"
    legend = _legend(view3d.figure(sc))
    assert label in legend and not [t for t in legend if "unbounded" in t]
    fig, _ = plots.arm_drawing(sc)
    texts = [t.get_text() for t in fig.legends[0].get_texts()]
    assert any("clipped (longer than" in t for t in texts) and not any("unbounded" in t for t in texts)


def test_unbounded_is_said_only_where_a_semi_axis_is_infinite():
    stretched = _planar_scene(0.0)  # q2 = 0: σ_2 = 0, the force ellipse is unbounded along the arm
    assert np.isinf(stretched.force.lengths).any()
    assert any("unbounded" in t for t in _legend(view3d.figure(stretched)))
    folded = _planar_scene(2.0)  # well-conditioned (σ_1/σ_2 = 1.6): nothing clipped
    assert np.all(np.isfinite(folded.force.lengths))
    assert "force ellipsoid" in _legend(view3d.figure(folded))
    assert not [t for t in _legend(view3d.figure(folded)) if "clipped" in t or "unbounded" in t]


def test_joint_names_are_on_hover_never_written_in_the_scene():
    robot = jacserve.load("planar-2r")
    fig = view3d.figure(scene.arm_scene(robot, np.array([0.3, 0.9]), robot.default_frame))
    assert not [t for t in fig.data if "text" in (getattr(t, "mode", None) or "")]  # no text in the scene
    hovered = [h for t in fig.data if t.hovertext is not None for h in t.hovertext]
    assert {"joint1", "joint2"} <= {h.split()[1] for h in hovered}


def test_no_meshes_draws_sticks_only(tmp_path, capsys):
    robot = jacserve.load("ur5")
    from jacserve.usecases.analyze import analyze

    rep = analyze(robot, robot.neutral())
    with_meshes, data = report.build(robot, rep, steps=5)
    sticks, bare = report.build(robot, rep, steps=5, meshes=False)
    assert _mesh_traces(with_meshes) == 7 and _mesh_traces(sticks) == 0
    assert data["scene"].meshes and not bare["scene"].meshes and bare["mesh_warnings"] == []
    out = tmp_path / "r.html"
    code, _, err = run_cli(capsys, "analyze", "ur5", "--no-meshes", "--report", out)
    assert code == 0, err
    page = out.read_text()
    assert _mesh_traces(page) == 0 and "--no-meshes" in page  # also in its command line


def test_the_view_draws_meshes_unless_told_not_to():
    from jacserve.view.app import ViewSession

    robot = jacserve.load("ur5")
    state = ViewSession(robot, None, None, ".").state(robot.neutral())
    kinds = [t["type"] for t in json.loads(json.dumps(state["figure"]))["data"]]
    assert kinds.count("mesh3d") == 7
    bare = ViewSession(robot, None, None, ".", meshes=False).state(robot.neutral())
    assert [t["type"] for t in bare["figure"]["data"]].count("mesh3d") == 0


def test_the_service_never_reads_a_visual():
    """The service's layers import neither the visuals reader nor the meshes (local use only)."""
    from pathlib import Path

    service = Path(jacserve.__file__).parent / "service"
    sources = "\n".join(p.read_text() for p in service.rglob("*.py"))
    assert "visuals" not in sources and "meshes" not in sources and "trimesh" not in sources
