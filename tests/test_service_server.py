"""The real server: ``python -m jacserve.service`` on loopback, restarted on the same store.

One server process answers the API, a 50 MB body (declared and streamed) is refused without
reading it, the access log is JSON lines on stderr, SIGTERM shuts it down with its workers, and a
second server on the same store serves the same models under the same ids.
"""

from __future__ import annotations

import json

import jacserve
from test_service_support import PLANAR_2R, UR5_Q, ServerProcess, assert_error, process_gone

from helpers import assert_close


def _stream(total: int, chunk: int = 1_000_000):
    sent = 0
    while sent < total:
        yield b"x" * chunk
        sent += chunk


def test_serve_restart_and_serve_the_same_models(tmp_path):
    store, log = tmp_path / "models.sqlite", tmp_path / "server.log"
    details = {"JACSERVE_HEALTH_DETAILS": "1"}  # this test reads the worker pids from /health
    with ServerProcess(store, log, "--workers", "1", env=details) as server, server.client() as c:
        ur5 = c.post("/v1/models", json={"name": "ur5"})
        assert ur5.status_code == 201, ur5.text
        upload = c.post("/v1/models", json={"urdf": PLANAR_2R, "frame": "link2"}).json()
        J = c.post(f"/v1/models/{ur5.json()['id']}/jacobian", json={"q": UR5_Q, "form": "body"}).json()
        assert_close(J["matrix"], jacserve.load("ur5").jacobian(UR5_Q, form="body").matrix, 1e-12)

        # 50 MB: declared in Content-Length, then streamed (chunked, no length): 413 JSON either way
        big = b'{"urdf": "' + b"x" * 50_000_000 + b'"}'
        r = c.post("/v1/models", content=big, headers={"content-type": "application/json"})
        assert_error(r, 413, "request_too_large")
        r = c.post("/v1/models", content=_stream(50_000_000), headers={"content-type": "application/json"})
        assert_error(r, 413, "request_too_large")
        health = c.get("/health").json()
        assert health["status"] == "ok" and health["models"] == 2
        pids = health["workers"]["pids"]
        status = server.stop()
    assert status in (0, -15), status  # uvicorn re-raises SIGTERM after its graceful shutdown
    assert all(process_gone(p) for p in pids), pids

    lines = [json.loads(line) for line in log.read_text().splitlines() if line.strip()]
    access = [rec for rec in lines if rec.get("event") == "request"]
    assert {"method", "path", "status", "duration_ms", "request_id", "error_code"} <= set(access[0])
    assert any(rec["status"] == 413 and rec["error_code"] == "request_too_large" for rec in access)
    assert any("shutdown complete" in rec.get("message", "").lower() for rec in lines)
    assert any("http://127.0.0.1:" in rec.get("message", "") for rec in lines)  # loopback by default

    with ServerProcess(store, log, "--workers", "1") as again, again.client() as c:
        listed = {m["id"] for m in c.get("/v1/models").json()["models"]}
        assert listed == {ur5.json()["id"], upload["id"]}
        assert c.get(f"/v1/models/{upload['id']}").json()["default_frame"] == "link2"
        same = c.post("/v1/models", json={"name": "ur5"})
        assert same.status_code == 200 and same.json()["id"] == ur5.json()["id"]  # one model, same id
        J2 = c.post(f"/v1/models/{ur5.json()['id']}/jacobian", json={"q": UR5_Q, "form": "body"}).json()
        assert J2 == J  # rebuilt from the stored canonical URDF, same answer


def test_bad_settings_fail_fast(tmp_path, monkeypatch, capsys):
    from jacserve.service.__main__ import main

    monkeypatch.setenv("JACSERVE_WORKERS", "zero")
    assert main(["--port", "1", "--store", str(tmp_path / "m.sqlite")]) == 2
    assert "JACSERVE_WORKERS" in capsys.readouterr().err
    monkeypatch.setenv("JACSERVE_WORKERS", "1")
    assert main(["--port", "1", "--request-timeout", "-3"]) == 2
    assert "request_timeout_s" in capsys.readouterr().err
