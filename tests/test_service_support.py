"""Shared helpers of the service tests (no tests here): apps, a real server process, URDF builders."""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
import time
import warnings
from pathlib import Path

import httpx

with warnings.catch_warnings():  # starlette's TestClient warns that it prefers httpx2
    warnings.simplefilter("ignore")
    from fastapi.testclient import TestClient

from jacserve.service import Settings, create_app, get_settings

REPO = Path(__file__).resolve().parents[1]
UR5_Q = [0.1, -1.0, 1.2, -0.3, 0.8, 0.2]
PLANAR_2R = (REPO / "models" / "planar_2r.urdf").read_text()


def settings(tmp_path: Path, **changes) -> Settings:
    """Test settings: a store under ``tmp_path``, one worker unless asked, short limits."""
    base = {
        "store_path": tmp_path / "models.sqlite",
        "workers": 1,
        "request_timeout_s": 20.0,
        "health_details": True,  # the tests read worker pids and audit events from /health
    }
    base.update(changes)
    return Settings(**base)


@contextlib.contextmanager
def client(tmp_path: Path, **changes):
    """A TestClient on a fresh app whose ``get_settings`` dependency is overridden (lifespan run)."""
    app = create_app()
    app.dependency_overrides[get_settings] = lambda: settings(tmp_path, **changes)
    with TestClient(app, raise_server_exceptions=False) as c:
        yield c


def assert_error(response: httpx.Response, status: int, code: str | None = None) -> dict:
    """The response is the JSON error shape with this status (and code); return its ``error``."""
    assert response.status_code == status, (response.status_code, response.text[:500])
    assert response.headers["content-type"].startswith("application/json"), response.headers
    body = response.json()
    assert set(body) == {"error"}, body
    assert isinstance(body["error"]["code"], str) and isinstance(body["error"]["message"], str), body
    assert body["error"]["message"], body
    if code is not None:
        assert body["error"]["code"] == code, body
    return body["error"]


def free_port() -> int:
    """A TCP port free on the loopback interface (now)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class ServerProcess:
    """``python -m jacserve.service`` on loopback, in a subprocess; stderr (the JSON logs) to a file."""

    def __init__(self, store: Path, log: Path, *args: str, env: dict | None = None) -> None:
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.log = log
        cmd = [
            sys.executable,
            "-m",
            "jacserve.service",
            "--port",
            str(self.port),
            "--store",
            str(store),
            *args,
        ]
        full_env = {**os.environ, **(env or {})}
        self._log = open(log, "ab")
        self.process = subprocess.Popen(
            cmd, stdout=subprocess.DEVNULL, stderr=self._log, env=full_env, cwd=REPO
        )
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"server exited with {self.process.returncode}: {log.read_text()[-2000:]}")
            try:
                if httpx.get(self.url + "/health", timeout=1.0).status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            time.sleep(0.1)
        self.stop()
        raise RuntimeError(f"server did not answer /health within 60 s: {log.read_text()[-2000:]}")

    def client(self, **kwargs) -> httpx.Client:
        """An httpx client on this server."""
        return httpx.Client(base_url=self.url, timeout=kwargs.pop("timeout", 30.0), **kwargs)

    def stop(self, timeout: float = 30.0) -> int:
        """SIGTERM, wait, SIGKILL if need be; return the exit status."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(10)
        self._log.close()
        return self.process.returncode

    def __enter__(self) -> ServerProcess:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def chain_urdf(n: int, joint_type: str = "revolute") -> str:
    """A serial chain of ``n`` joints, compact text."""
    parts = ['<robot name="chain">', '<link name="l0"/>']
    for i in range(1, n + 1):
        parts.append(
            f'<link name="l{i}"/><joint name="j{i}" type="{joint_type}"><parent link="l{i - 1}"/>'
            f'<child link="l{i}"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/></joint>'
        )
    parts.append("</robot>")
    return "".join(parts)


def process_gone(pid: int) -> bool:
    """Whether process ``pid`` has exited (absent, or a zombie waiting to be reaped)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return True
    return "\nState:\tZ" in status or "\nState:\tX" in status
