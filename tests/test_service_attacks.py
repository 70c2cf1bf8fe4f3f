"""Attacks on the connection layer, each against a real server process over real loopback sockets.

Each test reproduces one way a client could freeze, exhaust or poison ``jacserve serve`` (issue 13)
and checks the server's answer: idle sockets and slowloris headers cannot lock out other clients,
slow bodies and unread answers are cut off, protocol errors and foreign ``Host`` headers get the
service's JSON error, and a request carrying both Content-Length and Transfer-Encoding is refused.
Attack sockets come from 127.0.0.2 / 127.0.0.3 (the whole 127/8 is loopback) so that the per-client
limits see them as other clients than the valid one on 127.0.0.1. Every loop is bounded.
"""

from __future__ import annotations

import json
import socket
import time

import pytest

from test_service_support import PLANAR_2R, ServerProcess, assert_error, chain_urdf

ATTACKERS = ("127.0.0.2", "127.0.0.3")


def _connect(port: int, ip: str = "127.0.0.2", timeout: float = 10.0) -> socket.socket:
    return socket.create_connection(("127.0.0.1", port), timeout=timeout, source_address=(ip, 0))


def _read_answer(sock: socket.socket, limit: float = 15.0) -> tuple[int, dict | None, bytes]:
    """Read until the server closes: (status, JSON body or None, raw bytes)."""
    sock.settimeout(limit)
    data = b""
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        try:
            chunk = sock.recv(65536)
        except (ConnectionResetError, TimeoutError):
            break
        if not chunk:
            break
        data += chunk
    if not data:
        return 0, None, data
    head, _, body = data.partition(b"\r\n\r\n")
    status = int(head.split(b" ", 2)[1])
    try:
        return status, json.loads(body), data
    except ValueError:
        return status, None, data


def _assert_json_error(status: int, body: dict | None, expected: int, code: str) -> None:
    assert status == expected, (status, body)
    assert body is not None and set(body) == {"error"}, body
    assert body["error"]["code"] == code and body["error"]["message"], body


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("attacks")
    env = {
        "JACSERVE_HEADER_TIMEOUT_S": "1",
        "JACSERVE_BODY_TIMEOUT_S": "1",
        "JACSERVE_WRITE_TIMEOUT_S": "1",
        "JACSERVE_MAX_CONNECTIONS_PER_CLIENT": "20",
        "JACSERVE_MAX_REQUESTS_PER_CLIENT": "3",
        "JACSERVE_DEBUG_HOOKS": "1",
    }
    args = ("--workers", "1", "--max-connections", "60")
    with ServerProcess(tmp / "models.sqlite", tmp / "server.log", *args, env=env) as s:
        with s.client() as c:
            s.planar = c.post("/v1/models", json={"urdf": PLANAR_2R, "frame": "link2"}).json()["id"]
        yield s


def _valid(server) -> int:
    with server.client(timeout=10.0) as c:  # a new client: a fresh connection
        return c.post(f"/v1/models/{server.planar}/jacobian", json={"q": [0.1, 0.2]}).status_code


def test_idle_sockets_of_other_clients_do_not_lock_out_a_new_client(server):
    # uvicorn's own limit counted idle connections: 63 of them made every other request a 503.
    held = [_connect(server.port, ATTACKERS[k % 2]) for k in range(150)]
    try:
        time.sleep(0.2)
        assert _valid(server) == 200
        assert _valid(server) == 200
    finally:
        for s in held:
            s.close()


def test_a_client_over_its_connection_cap_loses_its_oldest_idle_connection(server):
    held = [_connect(server.port, "127.0.0.3") for _ in range(20)]
    try:
        newest = _connect(server.port, "127.0.0.3")  # the 21st: the oldest idle one is closed for it
        status, _, raw = _read_answer(held[0], limit=5)
        assert status == 0 and raw == b""  # closed without a word: it had sent nothing
        newest.sendall(b"GET /health HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n")
        status, body, _ = _read_answer(newest)
        assert status == 200 and body["status"] in ("ok", "degraded")
    finally:
        for s in held:
            s.close()


def test_slowloris_headers_are_cut_at_the_header_timeout_with_a_json_408(server):
    s = _connect(server.port)
    head = b"POST /v1/transforms HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: " + b"a" * 100
    sent_until = time.monotonic() + 5  # one byte every 0.1 s would take 10 s; the cap is 1 s
    try:
        for i in range(len(head)):
            if time.monotonic() > sent_until:
                break
            s.sendall(head[i : i + 1])
            time.sleep(0.1)
    except OSError:  # the server closed the connection
        pass
    status, body, _ = _read_answer(s)
    s.close()
    _assert_json_error(status, body, 408, "header_timeout")
    assert _valid(server) == 200


def test_an_idle_connection_is_closed_at_the_header_timeout(server):
    s = _connect(server.port)
    status, _, raw = _read_answer(s, limit=10)  # returns when the server closes it (after ~1 s)
    s.close()
    assert status == 0 and raw == b""


def test_a_body_that_never_arrives_is_cut_at_the_body_timeout(server):
    s = _connect(server.port)
    s.sendall(
        b"POST /v1/transforms HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
        b'Content-Length: 1000\r\n\r\n{"pose": '
    )
    status, body, _ = _read_answer(s)
    s.close()
    _assert_json_error(status, body, 408, "body_timeout")


def _long_names_chain(n: int, prefix: str) -> str:
    text = chain_urdf(n).replace('name="l', f'name="{prefix}l').replace('link="l', f'link="{prefix}l')
    return text.replace('name="j', f'name="{prefix}j')


def test_slow_bodies_from_many_addresses_cannot_hold_the_request_cap(tmp_path):
    # Each slow body is a request in progress; from enough addresses they would fill the global cap
    # for the whole body timeout. At the cap the oldest one still arriving is cut instead.
    with ServerProcess(
        tmp_path / "m.sqlite", tmp_path / "log", "--workers", "1", "--limit-concurrency", "4"
    ) as s:
        slow = []
        for k in range(4):
            sock = _connect(s.port, f"127.0.0.{k + 2}")
            sock.sendall(
                b"POST /v1/transforms HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
                b"Content-Length: 1000\r\n\r\n{"
            )
            slow.append(sock)
        time.sleep(0.3)
        with s.client(timeout=10.0) as c:
            r = c.post("/v1/transforms", json={"pose": [0, 0, 0, 0, 0, 0]})
        assert r.status_code == 200, r.text
        status, body, _ = _read_answer(slow[0], limit=5)
        _assert_json_error(status, body, 503, "body_evicted")
        for sock in slow:
            sock.close()


def test_a_client_that_never_reads_its_answer_is_dropped(server):
    with server.client() as c:
        chain = c.post("/v1/models", json={"urdf": _long_names_chain(100, "n" * 200)}).json()["id"]
    body = json.dumps({"q": [[0.1] * 100] * 256}).encode()  # a ~7 MB answer
    request = (
        f"POST /v1/models/{chain}/jacobian HTTP/1.1\r\nHost: 127.0.0.1\r\n"
        f"Content-Type: application/json\r\nContent-Length: {len(body)}\r\n\r\n"
    ).encode() + body
    s = socket.socket()
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # before connecting: a small window
    s.bind(("127.0.0.2", 0))
    s.connect(("127.0.0.1", server.port))
    s.sendall(request)
    time.sleep(6)  # the answer (several MB) waits in the server's buffer; the write timeout is 1 s
    got = 0
    s.settimeout(5)
    try:
        while chunk := s.recv(1 << 20):
            got += len(chunk)
    except (ConnectionResetError, TimeoutError):
        pass
    s.close()
    with server.client() as c:
        answer = c.post(f"/v1/models/{chain}/jacobian", json=json.loads(body))
        assert answer.status_code == 200
        full = len(answer.content)
    assert got < full  # cut off: the server did not keep the rest for a client that does not read
    assert _valid(server) == 200


def test_a_client_over_its_request_cap_gets_a_json_429(server):
    body = b'{"seconds": 0.8}'
    sleeper = (
        b"POST /v1/debug/sleep HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
        b"Content-Length: " + str(len(body)).encode() + b"\r\n\r\n" + body
    )
    busy = [_connect(server.port, "127.0.0.3") for _ in range(3)]
    for s in busy:  # three requests in progress (one runs, two wait for the worker)
        s.sendall(sleeper)
    time.sleep(0.3)
    extra = _connect(server.port, "127.0.0.3")
    extra.sendall(sleeper)
    status, body_json, raw = _read_answer(extra)
    extra.close()
    _assert_json_error(status, body_json, 429, "too_many_requests")
    assert b"retry-after: 1" in raw.lower()
    assert _valid(server) == 200  # another client is not affected
    for s in busy:
        s.close()


def test_content_length_with_transfer_encoding_is_refused(server):
    s = _connect(server.port)
    s.sendall(
        b"POST /v1/transforms HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
        b"Content-Length: 4\r\nTransfer-Encoding: chunked\r\n\r\n0\r\n\r\n"
    )
    status, body, _ = _read_answer(s)
    s.close()
    _assert_json_error(status, body, 400, "bad_http_request")
    assert "Transfer-Encoding" in body["error"]["message"]


@pytest.mark.parametrize(
    "raw,status,code",
    [
        (b"GARBAGE\r\n\r\n", 400, "bad_http_request"),
        (
            b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Big: " + b"a" * 40_000 + b"\r\n\r\n",
            431,
            "headers_too_large",
        ),
    ],
    ids=["bad-request-line", "oversize-headers"],
)
def test_the_servers_own_protocol_errors_are_json(server, raw, status, code):
    s = _connect(server.port)
    try:
        s.sendall(raw)
    except OSError:
        pass
    got, body, _ = _read_answer(s)
    s.close()
    _assert_json_error(got, body, status, code)


def test_a_foreign_host_header_is_refused(server):
    with server.client(headers={"Host": "evil.example"}) as c:  # DNS rebinding sends its own name
        err = assert_error(c.get("/health"), 400, "invalid_host")
        assert "evil.example" in err["message"]
    with server.client(headers={"Host": f"localhost:{server.port}"}) as c:
        assert c.get("/health").status_code == 200


def test_allowed_hosts_option(tmp_path):
    with ServerProcess(
        tmp_path / "m.sqlite", tmp_path / "log", "--workers", "1", "--allowed-hosts", "api.example,127.0.0.1"
    ) as s:
        with s.client(headers={"Host": "api.example:443"}) as c:
            assert c.get("/health").status_code == 200
        with s.client(headers={"Host": "localhost"}) as c:  # the named hosts only, once given
            assert_error(c.get("/health"), 400, "invalid_host")


def test_docs_work_offline(server):
    with server.client() as c:
        page = c.get("/docs")
        assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
        text = page.text.lower()
        assert "<script src" not in text and "cdn" not in text and "https://" not in text
        assert "/openapi.json" in text and c.get("/openapi.json").status_code == 200


def test_health_hides_worker_internals_by_default(server):
    with server.client() as c:
        workers = c.get("/health").json()["workers"]
    assert workers["pids"] is None and workers["sandbox_events"] is None and workers["last_failure"] is None
    assert workers["size"] == 1 and workers["alive"] == 1


def test_the_log_is_not_flooded(server):
    lines = server.log.read_text().splitlines()
    assert all(line.startswith("{") for line in lines if line.strip()), "every log line is JSON"
    assert len(lines) < 400, len(lines)  # one access line per request, rate-limited warnings
