"""Screenshots of the 3D view in headless Chromium (issue 26, item 2): measured from the PNG.

Each test draws the view as a browser does (the report's own page, or the live page of ``jacserve
view`` on loopback), takes a screenshot and measures its pixels: the arm (the meshes' and the
links' colours, fixed in :mod:`jacserve.present.view3d`) must span at least half of the plot's
width or height, and the UR5's meshes must show (pixels of the mesh colour; none with
``--no-meshes``). The plot's area is read from the figure's own layout (its scene's domain and
margins) and the page's geometry the test sets.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

import httpx
import numpy as np
import pytest

import jacserve
from chromium_support import needs_chromium, run_chromium
from jacserve.model.registry import example_robot_data_dir
from jacserve.present import report
from jacserve.present.view3d import LINK_COLOUR, MESH_COLOUR
from jacserve.usecases.analyze import analyze
from test_service_support import REPO, free_port

pytestmark = needs_chromium
needs_erd = pytest.mark.skipif(example_robot_data_dir() is None, reason="example-robot-data is not installed")

#: The report's 3D view alone, at the page's top-left, as wide as the window.
_ONLY_THE_VIEW = (
    "<style>body{margin:0!important;max-width:none!important}body>*{display:none!important}"
    "body>figure.view3d{display:block!important;margin:0!important}figcaption{display:none}</style>"
)
WINDOW = (1100, 640)


def _shot(target: str, tmp_path, size=WINDOW) -> np.ndarray:
    """Headless Chromium's screenshot of ``target`` (a URL), as RGB floats in [0, 1]."""
    shot = tmp_path / "shot.png"
    run_chromium(f"--window-size={size[0]},{size[1]}", f"--screenshot={shot}", target)
    import matplotlib.image as mpimg

    return mpimg.imread(shot)[..., :3]


def _rgb(colour: str) -> np.ndarray:
    return np.array([int(c) for c in colour[4:-1].split(",")]) / 255


def _hue(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hue [deg] and saturation of each pixel."""
    hi, lo = rgb.max(axis=-1), rgb.min(axis=-1)
    d = np.maximum(hi - lo, 1e-9)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    h = np.where(hi == r, ((g - b) / d) % 6, np.where(hi == g, (b - r) / d + 2, (r - g) / d + 4)) * 60
    return h, (hi - lo) / np.maximum(hi, 1e-9)


def mesh_pixels(img: np.ndarray) -> np.ndarray:
    """The pixels of the meshes: their colour's hue (shading keeps it; the translucent orange force
    ellipsoid in front pulls it by up to 35°, toward yellow), saturated enough."""
    h, s = _hue(img)
    target = float(_hue(_rgb(MESH_COLOUR)[None, None, :])[0][0, 0])
    return (h > target - 43) & (h < target + 17) & (s > 0.1) & (img.max(axis=-1) > 0.08)


def link_pixels(img: np.ndarray) -> np.ndarray:
    """The pixels of the links' sticks (their colour, which nothing else uses)."""
    return np.all(np.abs(img - _rgb(LINK_COLOUR)) < 0.12, axis=-1)


def plot_area(fig, left: float, width: float) -> tuple[slice, slice]:
    """The rows and columns of the scene: the figure's domain in x, its height below the top margin."""
    lo, hi = fig.layout.scene.domain.x
    top, height = fig.layout.margin.t, fig.layout.height
    return slice(int(top), int(height)), slice(int(left + lo * width), int(left + hi * width))


def arm_share(img: np.ndarray, rows: slice, cols: slice) -> float:
    """The larger of the arm's width share and height share of the plot area."""
    arm = (mesh_pixels(img) | link_pixels(img))[rows, cols]
    ys, xs = np.nonzero(arm)
    assert len(xs) > 50, "no arm in the plot"
    return max(np.ptp(xs) / arm.shape[1], np.ptp(ys) / arm.shape[0])


def _report_view(robot, q, tmp_path, **options):
    """The report at q, its 3D view alone; the screenshot and the plot area's rows and columns."""
    page, data = report.build(robot, analyze(robot, q), steps=5, **options)
    tmp_path.mkdir(parents=True, exist_ok=True)
    path = tmp_path / "report.html"
    path.write_text(page.replace("</head>", _ONLY_THE_VIEW + "</head>", 1), encoding="utf-8")
    img = _shot(path.as_uri(), tmp_path)
    return img, plot_area(data["view3d"], 0, WINDOW[0])


@needs_erd
def test_the_ur5_report_shows_its_meshes_and_frames_the_arm(tmp_path):
    robot = jacserve.load("ur5")
    q = np.array([0.1, -1.0, 1.2, -0.3, 0.8, 0.2])
    img, (rows, cols) = _report_view(robot, q, tmp_path)
    area = (rows.stop - rows.start) * (cols.stop - cols.start)
    meshed = mesh_pixels(img)[rows, cols].sum()
    assert meshed > 0.05 * area, f"mesh pixels: {meshed} of {area}"
    assert arm_share(img, rows, cols) >= 0.5
    bare, _ = _report_view(robot, q, tmp_path / "bare", meshes=False)
    assert mesh_pixels(bare)[rows, cols].sum() < 0.002 * area  # --no-meshes: sticks only
    assert arm_share(bare, rows, cols) >= 0.5


@needs_erd
def test_the_panda_report_frames_the_arm(tmp_path):
    robot = jacserve.load("panda")
    img, (rows, cols) = _report_view(robot, robot.neutral(), tmp_path)
    assert mesh_pixels(img)[rows, cols].sum() > 0.03 * (rows.stop - rows.start) * (cols.stop - cols.start)
    assert arm_share(img, rows, cols) >= 0.5


def test_the_planar_report_frames_the_arm_seen_from_above(tmp_path):
    robot = jacserve.load("planar-2r")
    img, (rows, cols) = _report_view(robot, np.array([0.3, 0.9]), tmp_path)
    assert arm_share(img, rows, cols) >= 0.5


@needs_erd
def test_the_live_view_shows_the_ur5_meshes_and_frames_the_arm(tmp_path):
    port = free_port()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO / "src"), os.environ.get("PYTHONPATH", "")])}
    argv = [sys.executable, "-m", "jacserve", "view", "ur5", "--q", "0.1,-1.0,1.2,-0.3,0.8,0.2"]
    proc = subprocess.Popen(
        [*argv, "--port", str(port), "--report-dir", str(tmp_path)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env=env,
    )
    url = f"http://127.0.0.1:{port}/"
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:  # bounded wait for the server to answer
            assert proc.poll() is None, proc.stderr.read().decode()
            try:
                if httpx.get(url, timeout=2).status_code == 200:
                    break
            except httpx.TransportError:
                time.sleep(0.3)
        else:
            pytest.fail("jacserve view did not answer within 120 s")
        size = (1200, 700)
        img = _shot(url, tmp_path, size)
    finally:
        proc.kill()
        proc.wait(timeout=30)
    # The page: a 330 px side panel, then the view, 96 % of the window's height; the scene's domain
    # and top margin are the figure's (any figure's: the layout is one).
    from jacserve.present import scene, view3d

    planar = jacserve.load("planar-2r")
    layout = view3d.figure(scene.arm_scene(planar, planar.neutral(), "tip")).layout
    left, width = 330, size[0] - 330
    rows = slice(int(layout.margin.t), int(0.96 * size[1]))
    cols = slice(int(left + layout.scene.domain.x[0] * width), int(left + layout.scene.domain.x[1] * width))
    area = (rows.stop - rows.start) * (cols.stop - cols.start)
    assert mesh_pixels(img)[rows, cols].sum() > 0.05 * area
    assert arm_share(img, rows, cols) >= 0.5
