"""A lighter report (issue 26 item 4): plotly's gl3d partial bundle embedded compressed, compact PNGs.

The report stays one offline file. The checks: the vendored bundle is the published file; the UR5
report is under the issue's 2 MB (plotly's full bundle alone was 4.7 MB); every trace type of its
3D view is one the embedded bundle defines (read from the embedded bytes themselves); the figure's
JSON draws the scene's own points; the PNGs are indexed-colour and cropped as matplotlib's tight
box would crop them; and headless Chromium draws the 3D view with no script error.
"""

from __future__ import annotations

import base64
import gzip
import hashlib
import io
import json
import re
from pathlib import Path

import numpy as np
import pytest

from chromium_support import needs_chromium, run_chromium
from jacserve.cli import main
from jacserve.present import canvas, plotly_bundle, raster

REPO = Path(__file__).resolve().parents[1]
Q = "0.1,-1.0,1.2,-0.3,0.8,0.2"
VENDOR = REPO / "src" / "jacserve" / "present" / "vendor"


@pytest.fixture(scope="module")
def ur5_report(tmp_path_factory):
    path = tmp_path_factory.mktemp("light") / "ur5.html"
    assert main(["analyze", "ur5", "--q", Q, "--report", str(path)]) == 0
    return path


def _embedded(page: str, element_id: str) -> str:
    """The text of the ``<script id=element_id>`` element."""
    found = re.search(rf'<script type="[^"]+" id="{element_id}">(.*?)</script>', page, flags=re.S)
    assert found, element_id
    return found.group(1)


def _trace_modules(script: str) -> set[str]:
    """The trace types a plotly.js bundle registers (each trace module says its name)."""
    return set(re.findall(r'moduleType:"trace",name:"(\w+)"', script))


def test_the_vendored_bundle_is_the_published_gl3d_file():
    script = gzip.decompress((VENDOR / "plotly-gl3d-3.7.0.min.js.gz").read_bytes())
    readme = (VENDOR / "README.md").read_text()
    # The sha256 recorded from the npm tarball's file, the vendored bytes' and the module's agree.
    recorded = re.search(r"uncompressed `plotly-gl3d.min.js`:\s*`([0-9a-f]{64})`", readme).group(1)
    assert hashlib.sha256(script).hexdigest() == recorded == plotly_bundle.SHA256
    assert script.startswith(b"/**\n* plotly.js (gl3d - minified) v3.7.0\n")
    assert plotly_bundle.VERSION == "3.7.0" and "MIT" in (VENDOR / "plotly-LICENSE").read_text()
    assert _trace_modules(script.decode()) == set(plotly_bundle.TRACE_TYPES)
    assert plotly_bundle.javascript().encode() == script


def test_the_ur5_report_is_under_2_mb_and_its_3d_view_uses_bundled_traces_only(ur5_report):
    page = ur5_report.read_text(encoding="utf-8")
    assert len(page.encode()) <= 2_000_000, len(page.encode())  # issue 26: at most 2 MB for UR5
    bundle = gzip.decompress(base64.b64decode(_embedded(page, "jacserve-plotly-gz"))).decode()
    assert hashlib.sha256(bundle.encode()).hexdigest() == plotly_bundle.SHA256
    figure = json.loads(_embedded(page, "jacserve-3d-data"))
    used = {trace.get("type", "scatter") for trace in figure["data"]}
    assert used and used <= _trace_modules(bundle), used - _trace_modules(bundle)
    assert "scatter3d" in used and "surface" in used
    # Offline: no script loaded from anywhere, no plotly.js of the full bundle.
    assert not re.search(r"<script[^>]+src=", page) and "cdn.plot.ly" not in page


def _array(value) -> np.ndarray:
    """A plotly JSON array: a list, or a typed array ``{"dtype", "bdata"}``."""
    if isinstance(value, dict):
        return np.frombuffer(base64.b64decode(value["bdata"]), dtype=np.dtype(value["dtype"]))
    return np.asarray([np.nan if v is None else v for v in value], dtype=float)


def test_the_embedded_figure_draws_the_scene_in_single_precision(robot):
    from jacserve.analyze import analyze
    from jacserve.present import report

    r = robot("ur5")
    q = np.array([float(x) for x in Q.split(",")])
    page, data = report.build(r, analyze(r, q), steps=11)
    figure = json.loads(_embedded(page, "jacserve-3d-data"))
    links = next(t for t in figure["data"] if (t.get("name") or "").startswith("links"))
    drawn = np.c_[_array(links["x"]), _array(links["y"]), _array(links["z"])]
    points = data["scene"].links  # the forward kinematics the scene drew [m]
    assert drawn.shape == points.shape
    assert np.max(np.abs(drawn - points)) <= 1e-6 * max(1.0, np.max(np.abs(points)))
    ellipsoid = next(t for t in figure["data"] if t.get("name") == "velocity ellipsoid")
    assert ellipsoid["type"] == "surface" and ellipsoid["x"]["dtype"] == "f4"  # single precision
    built = data["view3d"].layout.scene  # the layout as plotly built it (equal scales: manual ratios)
    assert figure["layout"]["scene"]["aspectmode"] == built.aspectmode == "manual"
    assert figure["layout"]["scene"]["aspectratio"] == built.aspectratio.to_plotly_json()


def test_an_html_name_in_the_model_cannot_close_the_figure_script():
    import plotly.graph_objects as go

    from jacserve.present.embed3d import html_fragment

    fig = go.Figure([go.Scatter3d(x=[0.0], y=[0.0], z=[0.0], name="</script><script>alert(1)</script>")])
    fragment = html_fragment(fig, "probe", include_js=False)
    assert fragment.count("</script>") == 2  # the figure's element and the loader's, nothing else
    assert json.loads(_embedded(fragment, "probe-data"))["data"][0]["name"].startswith("</script>")


def _figure(legend_below: bool):
    from jacserve.present.plots import pyplot

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.0, 3.0))
    ax.plot([0, 1, 2], [0, 1, 0], color="tab:blue", label="a line")
    ax.set_xlabel("x [m]")
    ax.set_title("a figure")
    if legend_below:  # below the figure's own canvas: savefig's tight box grows to hold it
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.25))
    return fig


@pytest.mark.parametrize("legend_below", [False, True])
def test_compact_png_is_indexed_and_cropped_like_matplotlibs_tight_box(legend_below):
    from PIL import Image

    reference = io.BytesIO()
    _figure(legend_below).savefig(reference, format="png", dpi=raster.DPI, bbox_inches="tight")
    expected = Image.open(reference)
    image = Image.open(io.BytesIO(raster.compact_png(_figure(legend_below))))
    assert image.mode == "P"  # indexed colour, 256 at most
    assert abs(image.width - expected.width) <= 3 and abs(image.height - expected.height) <= 3
    # The same picture: as many pixels of the line's colour (the quantizer moves colours a little).
    blue = np.array([31, 119, 180])

    def line_pixels(im) -> int:
        return int(np.sum(np.all(np.abs(np.asarray(im.convert("RGB"), dtype=float) - blue) < 30, axis=-1)))

    assert line_pixels(expected) > 100
    assert abs(line_pixels(image) - line_pixels(expected)) <= 0.1 * line_pixels(expected)


@pytest.mark.parametrize("background", [(255, 255, 255), (12, 200, 7)])
def test_the_crop_finds_the_drawing_as_a_channel_by_channel_comparison_does(background):
    """The crop's ink mask (one 32-bit comparison per pixel) is the per-channel comparison, alpha
    ignored: pixels that differ from the background in one channel only, or in alpha only."""
    rng = np.random.default_rng(0)
    bg = np.array(background, dtype=np.uint8)
    rgba = np.empty((40, 60, 4), dtype=np.uint8)
    rgba[..., :3], rgba[..., 3] = bg, rng.integers(0, 256, size=(40, 60))  # background, any alpha
    spots = rng.random((40, 60, 3)) < 0.02  # single channels off by one or more
    rgba[..., :3] = np.where(spots, (bg.astype(int) + rng.integers(1, 256, size=(40, 60, 3))) % 256, bg)
    expected = np.any(rgba[..., :3] != bg, axis=2)
    assert expected.any() and not expected.all()
    assert np.array_equal(raster._ink(rgba, bg), expected)
    fig = _figure(True)  # a real canvas: the drawing's pixels as matplotlib left them
    fig.canvas.draw()
    drawn = np.asarray(fig.canvas.buffer_rgba())
    white = np.array([255, 255, 255], dtype=np.uint8)
    assert np.array_equal(raster._ink(drawn, white), np.any(drawn[..., :3] != white, axis=2))
    canvas.close(fig)


def test_the_report_pngs_are_indexed_and_small(ur5_report):
    from PIL import Image

    page = ur5_report.read_text(encoding="utf-8")
    images = [base64.b64decode(b) for b in re.findall(r'src="data:image/png;base64,([^"]+)"', page)]
    assert len(images) == 4  # the drawing, the sweeps, the map, the force capacity
    for data in images:
        assert Image.open(io.BytesIO(data)).mode == "P" and len(data) < 120_000


@needs_chromium
def test_headless_chromium_draws_the_ur5_3d_view_with_no_script_error(ur5_report, tmp_path):
    done = run_chromium("--enable-logging=stderr", "--v=0", "--dump-dom", ur5_report.as_uri())
    dom = done.stdout
    assert 'data-jacserve-plot="drawn"' in dom, re.findall(r"could not be drawn[^<]*", dom)
    assert 'class="gl-container"' in dom  # plotly's WebGL scene
    console = [line for line in done.stderr.splitlines() if ":CONSOLE" in line]
    errors = [line for line in console if "Uncaught" in line or "Error" in line]
    assert not errors, errors
