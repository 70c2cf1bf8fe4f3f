"""`jacserve analyze` and its HTML report: sections, numbers equal to the single commands, plots' data."""

from __future__ import annotations

import base64
import json
import os
import re
import shutil
import struct
import subprocess
from html.parser import HTMLParser

import numpy as np
import pytest

from jacserve import report as html_report
from jacserve.analyze import analyze
from jacserve.cli import main

from helpers import assert_close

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
    assert len(doc.images) == 5  # arm, sweeps, map, workspace (planar), force capacity
    for img in doc.images:
        assert img["src"].startswith("data:image/png;base64,")
        w, h = png_size(base64.b64decode(img["src"].split(",", 1)[1]))
        assert 300 <= w <= 3000 and 200 <= h <= 3000
    assert not re.search(r"(src|href)=\"(http|file|/)", text)  # nothing outside the file


def test_report_plot_data_is_right(robot):
    r = robot("planar-2r")
    q = np.array([0.3, 0.9])
    rep = analyze(r, q)
    _, data = html_report.build(r, rep, steps=41)
    # The manipulability map's minimum lies on the seed arm's singular lines θ2 = 0 or ±π.
    t2 = data["map"].grid["min_manipulability_at"][1]
    assert min(abs(t2), abs(abs(t2) - np.pi)) < 1e-12
    # The drawn velocity ellipse axes are the singular vectors of J (rows vx, vy) times σ.
    J = r.jacobian(q, rows="vx,vy").matrix
    U, s, _ = np.linalg.svd(J)
    drawn = data["arm"]["xy"]["velocity_axes"]
    for k in range(2):
        assert abs(abs(drawn[:, k] @ U[:, k]) - s[k]) < 1e-12
        assert abs(abs(data["arm"]["xy"]["force_axes"][:, k] @ U[:, k]) - 1 / s[k]) < 1e-9
    # The sweep of joint 2 reaches σ_min = 0 at θ2 = 0; joint 1 changes nothing.
    values, S, _ = data["sweeps"]["joint2"]
    assert S[np.argmin(np.abs(values)), -1] < 1e-9
    _, S1, _ = data["sweeps"]["joint1"]
    assert np.ptp(S1[:, -1]) < 1e-12
    assert data["workspace"]["points"].shape[1] == 2


def test_report_of_a_spatial_arm_has_three_projections(robot, tmp_path):
    r = robot("spherical-wrist-6r")
    rep = analyze(r, np.array([0.3, 0.5, 0.8, 0.2, 0.6, -0.4]))
    page, data = html_report.build(r, rep, steps=21)
    assert set(data["arm"]) == {"xy", "xz", "yz"} and "workspace" not in data
    assert page.count("data:image/png;base64,") == 4  # arm, sweeps, map, force capacity


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(
    not CHROMIUM and not os.environ.get("JACSERVE_REQUIRE_CHROMIUM"),
    reason="Chromium is not installed here (.ci/run installs it and requires this test)",
)
def test_report_opens_in_headless_chromium_and_shows_the_first_plot(seed_report, tmp_path):
    assert CHROMIUM, "JACSERVE_REQUIRE_CHROMIUM is set but chromium is missing"
    shot = tmp_path / "shot.png"
    subprocess.run(
        [
            CHROMIUM,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            f"--user-data-dir={tmp_path / 'profile'}",
            "--hide-scrollbars",
            "--window-size=1200,900",
            f"--screenshot={shot}",
            seed_report.as_uri(),
        ],
        capture_output=True,
        timeout=120,
        check=True,
    )
    import matplotlib.image as mpimg

    img = mpimg.imread(shot)[..., :3]
    assert img.shape[0] == 900 and img.shape[1] == 1200
    # The first plot draws the velocity ellipse in matplotlib's tab:blue (31, 119, 180).
    blue = np.all(np.abs(img * 255 - [31, 119, 180]) < 40, axis=-1)
    assert blue.sum() > 200, "the first plot is not visible in the screenshot"
