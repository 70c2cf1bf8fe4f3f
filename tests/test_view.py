"""`jacserve view`: the live page, driven over HTTP against the real command on loopback.

The command runs as a subprocess (``python -m jacserve view``) on a free loopback port; the test
plays the page's part: it loads the page and plotly's script, moves the "sliders" (asks
``/api/state`` at several q), presses the report button (``POST /api/report``), sends a bad q, and
stops the server with SIGINT. Every number is checked against the seed arm's closed form.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time

import httpx
import numpy as np
import pytest

from chromium_support import needs_chromium, run_chromium
from test_service_support import REPO, free_port

from helpers import assert_close

L1, L2 = 0.5, 0.3  # the seed arm planar-2r [m]


def _closed_form(q):
    """Tip position and J (rows vx, vy) of the planar 2R arm."""
    t1, t12 = q[0], q[0] + q[1]
    tip = np.array([L1 * np.cos(t1) + L2 * np.cos(t12), L1 * np.sin(t1) + L2 * np.sin(t12), 0.0])
    J = np.array([[-tip[1], -L2 * np.sin(t12)], [tip[0], L2 * np.cos(t12)]])
    return tip, J


def _array(value) -> np.ndarray:
    """A plotly JSON array: a list, or plotly 6's typed array ``{"dtype", "bdata": base64}``."""
    if isinstance(value, dict):
        import base64

        return np.frombuffer(base64.b64decode(value["bdata"]), dtype=np.dtype(value["dtype"]))
    return np.asarray(value, dtype=float)


@pytest.fixture(scope="module")
def view(tmp_path_factory):
    """The running ``jacserve view planar-2r`` (its URL, report folder and process)."""
    reports = tmp_path_factory.mktemp("view-reports")
    port = free_port()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO / "src"), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "jacserve",
            "view",
            "planar-2r",
            "--port",
            str(port),
            "--report-dir",
            str(reports),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env=env,
    )
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:  # bounded wait for the server to answer
        assert proc.poll() is None, proc.stderr.read().decode()
        try:
            if httpx.get(url + "/", timeout=2).status_code == 200:
                break
        except httpx.TransportError:
            time.sleep(0.3)
    else:
        proc.kill()
        pytest.fail("jacserve view did not answer within 90 s")
    yield url, reports, proc
    if proc.poll() is None:
        proc.kill()
        proc.wait(timeout=30)


def test_the_page_has_a_slider_per_joint_and_its_own_plotly(view):
    url, _, _ = view
    with httpx.Client(base_url=url, timeout=30) as c:
        page = c.get("/").text
        sliders = re.findall(r'<input type="range" id="q-([\w-]+)" min="([^"]+)" max="([^"]+)"', page)
        assert [s[0] for s in sliders] == ["joint1", "joint2"]
        assert all(float(lo) < float(hi) for _, lo, hi in sliders)
        assert 'id="report"' in page and '<script src="plotly.js">' in page and "http" not in page
        js = c.get("/plotly.js")
        import hashlib

        from jacserve.present import plotly_bundle

        # The vendored gl3d partial bundle, as published (its sha256 in present/vendor/README.md).
        assert js.status_code == 200 and js.headers["content-type"].startswith("text/javascript")
        assert hashlib.sha256(js.content).hexdigest() == plotly_bundle.SHA256


def test_moving_the_sliders_updates_the_arm_and_the_measures(view):
    url, _, _ = view
    with httpx.Client(base_url=url, timeout=60) as c:
        for q in ([0.3, 0.9], [-1.0, 2.0], [0.7, -0.4]):
            s = c.get("/api/state", params={"q": ",".join(map(str, q))}).json()
            tip, J = _closed_form(q)
            sigma = np.linalg.svd(J, compute_uv=False)
            r = s["readouts"]
            assert_close(r["sigma_min"], sigma[-1], 1e-12, "σ_min")
            assert_close(r["manipulability"], L1 * L2 * abs(np.sin(q[1])), 1e-12, "w = L1 L2 |sin θ2|")
            assert r["singular"] == "no" and r["rank"] == 2 and s["q"] == q
            links = next(t for t in s["figure"]["data"] if (t.get("name") or "").startswith("links"))
            drawn = np.c_[_array(links["x"]), _array(links["y"]), _array(links["z"])]
            assert_close(drawn[-1], tip, 1e-12, "the arm's tip")
            assert_close(drawn[0], [0, 0, 0], 1e-12, "the base")
            names = [t.get("name") or "" for t in s["figure"]["data"]]
            assert "velocity ellipsoid" in names and any(n.startswith("force ellipsoid") for n in names)
        # Stretched out (θ2 = 0): singular, a boundary singularity, the lost direction drawn.
        s = c.get("/api/state", params={"q": "0.3,0"}).json()
        assert s["readouts"]["singular"] == "yes" and s["readouts"]["kind"] == "boundary"
        assert s["readouts"]["rank"] == 1 and abs(s["readouts"]["sigma_min"]) < 1e-12
        assert any((t.get("name") or "").startswith("lost direction") for t in s["figure"]["data"])


def test_the_report_button_writes_the_report_at_the_current_q(view):
    url, reports, _ = view
    with httpx.Client(base_url=url, timeout=120) as c:
        r = c.post("/api/report", json={"q": [0.3, 0.9]})
        assert r.status_code == 200, r.text
        path = r.json()["path"]
        assert os.path.dirname(path) == str(reports) and path.endswith(".html")
        text = open(path, encoding="utf-8").read()
        assert "q = (0.3, 0.9) [rad]" in text and "jacserve view planar-2r" in text
        assert 'id="jacserve-3d"' in text


def test_bad_input_is_a_one_line_error_and_the_server_goes_on(view):
    url, _, _ = view
    with httpx.Client(base_url=url, timeout=30) as c:
        for bad in ({"q": "0.3"}, {"q": "0.3,abc"}, {"q": "nan,0"}):
            r = c.get("/api/state", params=bad)
            assert r.status_code == 422 and "\n" not in r.json()["error"]["message"], r.text
        r = c.post("/api/report", content=b"not json", headers={"content-type": "application/json"})
        assert r.status_code == 422 and "JSON" in r.json()["error"]["message"]
        r = c.post("/api/report", json={"q": [1, 2, 3]})
        assert r.status_code == 422 and "joint1, joint2" in r.json()["error"]["message"]
        assert c.get("/api/state", params={"q": "0.1,0.2"}).status_code == 200


@needs_chromium
def test_the_page_in_headless_chromium_fills_its_readouts_from_the_server(view, tmp_path):
    """A real browser runs the page's script: it fetches the state and writes the readouts."""
    url, _, _ = view
    done = run_chromium("--dump-dom", url + "/")
    cells = dict(re.findall(r'<td id="r-(\w+)"[^>]*>([^<]*)</td>', done.stdout))
    # planar-2r starts at its neutral q = (0, 0): stretched out, singular, boundary, rank 1.
    assert cells.get("singular") == "yes" and cells.get("kind") == "boundary", cells
    assert cells.get("rank") == "1", cells
    assert 'class="plot-container' in done.stdout  # plotly drew its plot into the page


def test_ctrl_c_stops_the_view(view):
    _, _, proc = view
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=30) == 0


def test_an_unknown_model_is_a_one_line_error(capsys):
    from jacserve.cli import main

    assert main(["view", "no-such-arm", "--port", str(free_port())]) == 1
    err = capsys.readouterr().err
    assert err.startswith("jacserve view: error:") and err.count("\n") == 1


def test_a_port_in_use_is_a_one_line_error(capsys):
    import socket

    from jacserve.cli import main

    with socket.create_server(("127.0.0.1", 0)) as busy:
        port = busy.getsockname()[1]
        assert main(["view", "planar-2r", "--port", str(port)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"127.0.0.1:{port}" in err and "--port" in err


# ------------------------------------------------------------------ issue 23, part A
XACRO = REPO / "tests" / "fixtures" / "xacro"
TWO_LINK = XACRO / "two_link_description" / "urdf" / "two_link.urdf.xacro"
ONE_LINK = XACRO / "workspace" / "one_link.urdf.xacro"


@pytest.fixture
def served(monkeypatch):
    """``jacserve view`` run in-process up to uvicorn, whose ``run`` hands the app to the test instead."""
    import uvicorn

    apps = []

    def run(self):
        apps.append(self.config.app)
        self.started = True

    monkeypatch.setattr(uvicorn.Server, "run", run)
    return apps


def _sliders(page: str) -> dict:
    pattern = r'<label for="q-([\w-]+)">[\w-]+ \[(\w+)\]: .*?min="([^"]+)" max="([^"]+)" [^>]*value="([^"]+)"'
    return {m[0]: (m[1], *map(float, m[2:])) for m in re.findall(pattern, page)}


def test_view_takes_the_xacro_options_and_deg(capsys, served, tmp_path):
    from fastapi.testclient import TestClient

    from jacserve.cli import main

    l1, l2 = 0.7, 0.25  # the xacro arguments: a planar 2R arm of these link lengths [m]
    argv = ["view", TWO_LINK, "--xacro-arg", "l1:=0.7", "--xacro-arg", "l2:=0.25", "--package-path", XACRO]
    code = main(
        [
            str(a)
            for a in [
                *argv,
                "--deg",
                "--q",
                "30,45",
                "--rows",
                "vx,vy",
                "--port",
                "0",
                "--json",
                "--report-dir",
                tmp_path,
            ]
        ]
    )
    out, err = capsys.readouterr()
    assert code == 0, err
    announced = json.loads(out)
    assert announced["model"] == "two_link" and announced["degrees"] is True
    assert re.fullmatch(r"http://127\.0\.0\.1:[1-9]\d*/", announced["url"]), (
        announced
    )  # --port 0: a real port
    with TestClient(served[0]) as c:
        page = c.get("/").text
        # --deg: the sliders in degrees over ±180° (the unlimited joints' ±π), starting at --q 30,45.
        sliders = _sliders(page)
        assert set(sliders) == {"link1_joint", "link2_joint"}, page
        for name, start in (("link1_joint", 30.0), ("link2_joint", 45.0)):
            unit, lo, hi, value = sliders[name]
            assert unit == "deg" and lo == pytest.approx(-180.0) and hi == pytest.approx(180.0)
            assert value == start  # shown as given, not 29.999999999999996 from the radians
        joints = json.loads(re.search(r"const joints = (\[.*?\]);", page).group(1))
        assert all(j["si"] == pytest.approx(np.pi / 180) for j in joints)  # the script asks in rad
        # The arm at the start q is the xacro-argument arm: σ_min of its closed-form J.
        s = c.get("/api/state").json()
        q = np.deg2rad([30.0, 45.0])
        assert_close(s["q"], q, 1e-12, "start q in rad")
        t1, t12 = q[0], q[0] + q[1]
        J = np.array(
            [
                [-l1 * np.sin(t1) - l2 * np.sin(t12), -l2 * np.sin(t12)],
                [l1 * np.cos(t1) + l2 * np.cos(t12), l2 * np.cos(t12)],
            ]
        )
        assert_close(s["readouts"]["sigma_min"], np.linalg.svd(J, compute_uv=False)[-1], 1e-12, "σ_min")
        assert_close(s["readouts"]["manipulability"], l1 * l2 * abs(np.sin(q[1])), 1e-12, "w")


def test_view_without_deg_keeps_radians(capsys, served):
    from fastapi.testclient import TestClient

    from jacserve.cli import main

    assert main(["view", "planar-2r", "--q", "0.3,0.9", "--port", "0"]) == 0, capsys.readouterr().err
    with TestClient(served[0]) as c:
        sliders = _sliders(c.get("/").text)
    assert sliders["joint1"] == ("rad", pytest.approx(-np.pi), pytest.approx(np.pi), pytest.approx(0.3))
    assert sliders["joint2"][0] == "rad" and sliders["joint2"][3] == pytest.approx(0.9)


def test_view_package_path_finds_the_packages_and_its_absence_is_one_line(capsys, served):
    from jacserve.cli import main

    assert main(["view", str(ONE_LINK), "--port", "0"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--package-path" in err and "common_macros" in err, err
    paths = ["--package-path", str(XACRO / "pkgs"), "--package-path", str(XACRO)]
    assert main(["view", str(ONE_LINK), *paths, "--port", "0"]) == 0
    assert "one_link at http://127.0.0.1:" in capsys.readouterr().err
    assert served[0].title == "jacserve view: one_link"
    assert main(["view", "planar-2r", "--xacro-arg", "a:=1", "--port", "0"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and ".xacro MODEL" in err, err


@pytest.mark.parametrize("command", ["view", "serve"])
@pytest.mark.parametrize("port", ["99999", "-1", "65536", "abc"])
def test_a_bad_port_is_one_line(capsys, served, command, port):
    from jacserve.cli import main

    argv = [command, "planar-2r", f"--port={port}"] if command == "view" else [command, f"--port={port}"]
    if port == "abc":  # argparse's own one line, exit status 2
        with pytest.raises(SystemExit) as ended:
            main(argv)
        code = ended.value.code
    else:
        code = main(argv)
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith(f"jacserve {command}: error:") and "--port" in err, err
    assert port == "abc" or "1-65535" in err, err
    assert not served  # no server was started
