"""``jacserve serve`` listens before its workers start; a request sent meanwhile is answered (issue 25).

The port is opened (:func:`jacserve.core.listening.listen_early`) before the application is imported
and the workers start; the kernel completes the handshake of a client that connects meanwhile, and
its request is answered once the server serves, as any other.
"""

from __future__ import annotations

import asyncio
import json
import os
import socket
import subprocess
import sys
import threading
import time

import pytest
import uvicorn

from jacserve.core.listening import listen_early
from test_service_support import REPO, free_port


def _read_answer(conn: socket.socket, limit: float) -> bytes:
    conn.settimeout(limit)
    data = b""
    while b"\r\n\r\n" not in data:
        chunk = conn.recv(65536)
        if not chunk:
            break
        data += chunk
    head, _, body = data.partition(b"\r\n\r\n")
    lines = head.split(b"\r\n")
    length = next((int(x.split(b":")[1]) for x in lines if x.lower().startswith(b"content-length")), 0)
    while len(body) < length:
        chunk = conn.recv(65536)
        if not chunk:
            break
        body += chunk
    return head + b"\r\n\r\n" + body


def test_a_client_that_connects_before_the_app_serves_is_answered():
    sockets = listen_early("127.0.0.1", 0, 16)
    assert sockets and len(sockets) == 1
    port = sockets[0].getsockname()[1]
    client = socket.create_connection(("127.0.0.1", port), timeout=5)  # nothing serves yet
    client.sendall(b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")

    async def app(scope, receive, send):
        if scope["type"] != "http":
            return
        await send({"type": "http.response.start", "status": 200, "headers": [(b"content-length", b"2")]})
        await send({"type": "http.response.body", "body": b"ok"})

    server = uvicorn.Server(uvicorn.Config(app, lifespan="off", log_level="warning"))
    thread = threading.Thread(target=lambda: asyncio.run(server.serve(sockets=sockets)), daemon=True)
    time.sleep(0.3)  # the request waits in the backlog meanwhile
    thread.start()
    try:
        answer = _read_answer(client, 10)
        assert answer.startswith(b"HTTP/1.1 200") and answer.endswith(b"ok"), answer
    finally:
        client.close()
        server.should_exit = True
        thread.join(10)
        for sock in sockets:
            sock.close()


@pytest.mark.parametrize("host", ["localhost", "not-an-address"])
def test_host_names_are_left_to_the_server(host):
    assert listen_early(host, 0, 16) is None


def test_a_port_in_use_is_left_to_the_server():
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        assert listen_early("127.0.0.1", busy.getsockname()[1], 16) is None


def test_serve_answers_a_request_on_the_first_connection_it_accepts(tmp_path):
    port = free_port()
    cmd = [sys.executable, "-m", "jacserve", "serve", "--port", str(port), "--workers", "1"]
    cmd += ["--store", str(tmp_path / "m.sqlite"), "--log-level", "warning"]
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=os.environ)
    try:
        deadline = time.monotonic() + 60
        while True:  # the first connection the port accepts (bounded: 60 s)
            assert proc.poll() is None and time.monotonic() < deadline, "serve did not listen"
            try:
                conn = socket.create_connection(("127.0.0.1", port), timeout=1)
                break
            except OSError:
                time.sleep(0.01)
        with conn:
            body = json.dumps({"name": "ur5"}).encode()
            conn.sendall(
                b"POST /v1/models HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
                + f"Content-Length: {len(body)}\r\n\r\n".encode()
                + body
            )
            answer = _read_answer(conn, 120)
        status = answer.split(b" ", 2)[1]
        assert status in (b"200", b"201"), answer[:500]
        assert json.loads(answer.partition(b"\r\n\r\n")[2])["n"] == 6
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=60)
    assert b"Traceback" not in err, err[-2000:]
