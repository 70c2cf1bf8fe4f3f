"""`jacserve view`: the live page, driven over HTTP against the real command on loopback.

The command runs as a subprocess (``python -m jacserve view``) on a free loopback port; the test
plays the page's part: it loads the page and plotly's script, moves the "sliders" (asks
``/api/state`` at several q), presses the report button (``POST /api/report``), sends a bad q, and
stops the server with SIGINT. Every number is checked against the seed arm's closed form.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time

import httpx
import numpy as np
import pytest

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
        from plotly.offline import get_plotlyjs

        assert js.status_code == 200 and js.text == get_plotlyjs()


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


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(
    not CHROMIUM and not os.environ.get("JACSERVE_REQUIRE_CHROMIUM"),
    reason="Chromium is not installed here (.ci/run installs it and requires this test)",
)
def test_the_page_in_headless_chromium_fills_its_readouts_from_the_server(view, tmp_path):
    """A real browser runs the page's script: it fetches the state and writes the readouts."""
    assert CHROMIUM, "JACSERVE_REQUIRE_CHROMIUM is set but chromium is missing"
    url, _, _ = view
    done = subprocess.run(
        [
            CHROMIUM,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            f"--user-data-dir={tmp_path / 'profile'}",
            "--virtual-time-budget=15000",
            "--dump-dom",
            url + "/",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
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
