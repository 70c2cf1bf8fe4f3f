"""Attacks on what the connection layer holds for its clients: unread answers, unread pipelines, slow
bodies at the connection cap, and error answers given before the request was read (issue 24).

Each test runs a real server process and attacks it over real loopback sockets from other loopback
addresses (127.0.0.x, so that the per-client limits see other clients than the valid one on
127.0.0.1). Every loop is bounded in count and time; nothing is timed: the tests count answers,
statuses and bytes.
"""

from __future__ import annotations

import io
import json
import os
import select
import socket
import struct
import threading
import time

import numpy as np
import pytest

from test_service_support import PLANAR_2R, ServerProcess, assert_error, client

NPY = {"content-type": "application/x-npy"}


def _npy(Q: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, np.ascontiguousarray(Q, dtype="<f8"))
    return buf.getvalue()


def _request(
    method: str, path: str, body: bytes = b"", ctype: str = "application/json", close: bool = False
) -> bytes:
    head = f"{method} {path} HTTP/1.1\r\nHost: 127.0.0.1\r\n" + ("Connection: close\r\n" if close else "")
    if body or method == "POST":
        head += f"Content-Type: {ctype}\r\nContent-Length: {len(body)}\r\n"
    return (head + "\r\n").encode() + body


def _non_reader(port: int, ip: str) -> socket.socket:
    """A connection with a tiny receive window that will not read (until the test does).

    A small segment size too: on loopback (64 KiB segments) the kernel would let the server queue
    megabytes before its send buffer is full; with 536-byte segments it stalls after a few KiB.
    """
    s = socket.socket()
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # before connecting: a small window
    s.setsockopt(socket.IPPROTO_TCP, socket.TCP_MAXSEG, 536)
    s.bind((ip, 0))
    s.settimeout(10)
    s.connect(("127.0.0.1", port))
    return s


def _read_all(sock: socket.socket, limit: float = 20.0) -> tuple[bytes, str]:
    """Everything the server sends until it closes: (bytes, "eof" | "reset" | "timeout")."""
    sock.settimeout(limit)
    chunks, deadline = [], time.monotonic() + limit
    while time.monotonic() < deadline:
        try:
            chunk = sock.recv(1 << 20)
        except ConnectionResetError:
            return b"".join(chunks), "reset"
        except TimeoutError:
            break
        if not chunk:
            return b"".join(chunks), "eof"
        chunks.append(chunk)
    return b"".join(chunks), "timeout"


def _status(data: bytes) -> int:
    return int(data.split(b" ", 2)[1]) if data.startswith(b"HTTP/1.1 ") else 0


def _json_body(data: bytes) -> dict:
    return json.loads(data.partition(b"\r\n\r\n")[2])


def _log_count(server: ServerProcess, path_part: str) -> int:
    """Access-log lines of requests whose path contains ``path_part`` (written when the app is done)."""
    return sum(
        1
        for line in server.log.read_text().splitlines()
        if '"event": "request"' in line and path_part in line
    )


def _wait_for_log(server: ServerProcess, path_part: str, count: int, limit: float = 20.0) -> int:
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline and _log_count(server, path_part) < count:
        time.sleep(0.1)
    return _log_count(server, path_part)


def _wait_until_stalled(server: ServerProcess, path_part: str, limit: float = 40.0) -> int:
    """Wait (bounded) until the pipelines have stalled: answers logged stop growing for 2 s."""
    last, same, deadline = -1, 0, time.monotonic() + limit
    while time.monotonic() < deadline and same < 4:
        count = _log_count(server, path_part)
        same = same + 1 if count == last else 0
        last = count
        time.sleep(0.5)
    return last


def _valid_ur5(server: ServerProcess, ur5: str) -> int:
    with server.client(timeout=10.0) as c:
        return c.post(f"/v1/models/{ur5}/jacobian", json={"q": [0.1, -1.0, 1.2, -0.3, 0.8, 0.2]}).status_code


def _valid(server: ServerProcess, planar: str) -> int:
    with server.client(timeout=10.0) as c:  # a new client: a fresh connection from 127.0.0.1
        return c.post(f"/v1/models/{planar}/jacobian", json={"q": [0.1, 0.2]}).status_code


# ------------------------------------------------------------------ 1. unread answers are counted
ROWS = 40_000  # a (40000, 6, 6) float64 answer: 11.5 MB
ANSWER = ROWS * 36 * 8


@pytest.fixture(scope="module")
def budget_server(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("answers")
    env = {
        "JACSERVE_MAX_BUFFERED_REPLY_BYTES": str(int(2.5 * ANSWER)),  # room for two such answers
        "JACSERVE_WRITE_TIMEOUT_S": "600",  # no client is let go for the write timeout in these tests
    }
    with ServerProcess(tmp / "m.sqlite", tmp / "log", "--workers", "1", env=env) as s:
        with s.client() as c:
            s.ur5 = c.post("/v1/models", json={"name": "ur5"}).json()["id"]
            s.planar = c.post("/v1/models", json={"urdf": PLANAR_2R, "frame": "link2"}).json()["id"]
        yield s


def test_answers_nobody_reads_are_held_only_up_to_the_answer_memory(budget_server):
    # Before issue 24 only the send buffers were counted: each unread answer waited whole in the
    # streaming generator until the write timeout (30 s), so six of them held 6 x 11.5 MB.
    s = budget_server
    body = _npy(np.random.default_rng(1).uniform(-3, 3, (ROWS, 6)))
    request = _request("POST", f"/v1/models/{s.ur5}/jacobians", body, "application/x-npy")
    before = _log_count(s, "/jacobians")
    socks = [_non_reader(s.port, f"127.0.1.{k + 2}") for k in range(6)]
    for sock in socks:
        sock.sendall(request)
    # The answers that did not fit are let go (their clients dropped, or 503): the app logs them.
    assert _wait_for_log(s, "/jacobians", before + 4) >= before + 4
    assert _valid(s, s.planar) == 200  # a small answer beside them goes out
    results = [_read_all(sock) for sock in socks]
    for sock in socks:
        sock.close()
    complete = [data for data, _ in results if _status(data) == 200 and len(data) > ANSWER]
    busy = [data for data, _ in results if _status(data) == 503]
    for data in busy:
        assert _json_body(data)["error"]["code"] == "busy" and b"retry-after: 1" in data.lower()
    assert 1 <= len(complete) <= 2, [(len(d), how) for d, how in results]  # the budget holds two
    with s.client(timeout=30.0) as c:  # a client that reads gets the whole answer
        r = c.post(f"/v1/models/{s.ur5}/jacobians", content=body, headers=NPY)
    assert r.status_code == 200 and len(r.content) == len(complete[0].partition(b"\r\n\r\n")[2])


def test_a_client_gone_mid_answer_costs_no_log_lines(tmp_path):
    # When a client reset its connection in the middle of a streaming answer, the answer's
    # remaining 1 MiB chunks were written to the dead transport (the app learns of the loss one
    # loop iteration later) and asyncio logged a plain-text line for each: 20-odd per client,
    # 900 in the unread-npy attack.
    with ServerProcess(tmp_path / "m.sqlite", tmp_path / "log", "--workers", "1") as s:
        with s.client(timeout=30.0) as c:
            ur5 = c.post("/v1/models", json={"name": "ur5"}).json()["id"]
        body = _npy(np.random.default_rng(3).uniform(-3, 3, (100_000, 6)))  # a 28.8 MB answer
        for _ in range(4):
            sock = socket.create_connection(("127.0.0.1", s.port), timeout=30)
            sock.sendall(_request("POST", f"/v1/models/{ur5}/jacobians", body, "application/x-npy"))
            got = 0
            while got < 2 << 20:  # the first 2 MiB, then a reset (SO_LINGER 0)
                chunk = sock.recv(1 << 16)
                if not chunk:
                    break
                got += len(chunk)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
            sock.close()
        assert _wait_for_log(s, "/jacobians", 4) == 4
        assert _valid_ur5(s, ur5) == 200
        log = s.log.read_text()
    assert "socket.send() raised exception" not in log
    assert all(line.startswith("{") for line in log.splitlines()), log[-2000:]


def test_an_answer_larger_than_the_answer_memory_is_a_json_503(tmp_path):
    env = {"JACSERVE_MAX_BUFFERED_REPLY_BYTES": str(ANSWER // 2)}
    with ServerProcess(tmp_path / "m.sqlite", tmp_path / "log", "--workers", "1", env=env) as s:
        with s.client(timeout=30.0) as c:
            ur5 = c.post("/v1/models", json={"name": "ur5"}).json()["id"]
            Q = np.zeros((ROWS, 6))
            r = c.post(f"/v1/models/{ur5}/jacobians", content=_npy(Q), headers=NPY)
            assert_error(r, 503, "busy")
            assert r.headers["retry-after"] == "1"
            small = c.post(f"/v1/models/{ur5}/jacobians", content=_npy(Q[:100]), headers=NPY)
            assert small.status_code == 200 and len(small.content) > 100 * 36 * 8


def test_request_bodies_count_against_the_body_memory(tmp_path):
    # Request bodies were not counted: many large bodies (120 x 4.8 MB .npy batches waiting for a
    # worker or for their answers to be read) took the server past 1 GB. Two clients each send
    # 5 MB of an 8 MB body and stop; with room for 6 MB, the second is cut with a JSON 503.
    env = {"JACSERVE_MAX_BUFFERED_REPLY_BYTES": str(6_000_000)}
    with ServerProcess(tmp_path / "m.sqlite", tmp_path / "log", "--workers", "1", env=env) as s:
        with s.client() as c:
            planar = c.post("/v1/models", json={"urdf": PLANAR_2R, "frame": "link2"}).json()["id"]
        head = (
            f"POST /v1/models/{planar}/jacobians HTTP/1.1\r\nHost: 127.0.0.1\r\n"
            f"Content-Type: application/x-npy\r\nContent-Length: 8000000\r\n\r\n"
        ).encode()
        socks = []
        for k in range(2):
            sock = socket.create_connection(
                ("127.0.0.1", s.port), timeout=10, source_address=(f"127.0.5.{k + 2}", 0)
            )
            sock.sendall(head + b"\0" * 5_000_000)
            socks.append(sock)
        ready, _, _ = select.select(socks, [], [], 20)  # bounded: whichever is answered first
        assert ready, "neither body was cut"
        data, how = _read_all(ready[0], limit=10)
        assert _status(data) == 503 and how == "eof", data[:300]
        assert _json_body(data)["error"]["code"] == "busy" and b"retry-after: 1" in data.lower()
        assert _valid(s, planar) == 200  # small bodies always go through
        for sock in socks:
            sock.close()


def _rss_mb(pid: int) -> float:
    for line in open(f"/proc/{pid}/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return 0.0


@pytest.mark.skipif(
    not hasattr(socket, "TCP_MAXSEG") or not os.path.exists("/proc/self/status"), reason="Linux"
)
def test_the_memory_of_a_burst_of_large_answers_goes_back_to_the_os(tmp_path):
    # glibc raised its mmap threshold as the first large answers were freed, so later ones came
    # from the heap and stayed in the process once freed: after a burst held by clients that did
    # not read, the RSS stayed at the burst's peak (900 MB after the unread-npy attack, idle).
    with ServerProcess(tmp_path / "m.sqlite", tmp_path / "log", "--workers", "1") as s:
        with s.client(timeout=30.0) as c:
            ur5 = c.post("/v1/models", json={"name": "ur5"}).json()["id"]
            body = _npy(np.random.default_rng(2).uniform(-3, 3, (ROWS, 6)))
            assert c.post(f"/v1/models/{ur5}/jacobians", content=body, headers=NPY).status_code == 200
        baseline = _rss_mb(s.process.pid)
        request = _request("POST", f"/v1/models/{ur5}/jacobians", body, "application/x-npy", close=True)
        socks = [_non_reader(s.port, f"127.0.8.{k + 2}") for k in range(12)]
        for sock in socks:
            sock.sendall(request)
        peak, deadline = baseline, time.monotonic() + 60
        while time.monotonic() < deadline and peak < baseline + 100:  # the answers pile up
            time.sleep(0.2)
            peak = max(peak, _rss_mb(s.process.pid))
        results = [_read_all(sock) for sock in socks]
        for sock in socks:
            sock.close()
        _wait_for_log(s, "/jacobians", 13)  # every answer is done
        after = _rss_mb(s.process.pid)
    assert peak >= baseline + 100, (baseline, peak)  # the burst did hold its answers
    assert sum(len(d) > ANSWER for d, _ in results) == 12
    assert after < baseline + 0.25 * (peak - baseline), (baseline, peak, after)


# ------------------------------------------------------------------ 4. unread pipelines and the request cap
def test_pipelines_nobody_reads_cannot_hold_the_request_cap(tmp_path):
    # Each connection pipelines requests and never reads: once its buffers are full, the answer in
    # progress waits for the write timeout (30 s) holding a request slot. At the cap the one
    # stalled longest is dropped to make room.
    args = ("--workers", "1", "--limit-concurrency", "4")
    with ServerProcess(tmp_path / "m.sqlite", tmp_path / "log", *args) as s:
        with s.client() as c:
            planar = c.post("/v1/models", json={"urdf": PLANAR_2R, "frame": "link2"}).json()["id"]
        pipeline = _request("GET", "/openapi.json") * 200
        socks = [_non_reader(s.port, f"127.0.2.{k + 2}") for k in range(4)]
        for sock in socks:
            sock.sendall(pipeline)
        last = _wait_until_stalled(s, "/openapi.json")
        assert last < 4 * 200  # the pipelines did stall
        statuses = [_valid(s, planar) for _ in range(4)]
        for sock in socks:
            sock.close()
    assert statuses == [200] * 4


def test_a_pipeline_nobody_reads_holds_no_request_slot_and_resumes_when_read(tmp_path):
    # An answer waiting in a full send buffer held its request slot, and the next pipelined request
    # started anyway: four such pipelines filled a request cap of 4. Now they hold none (the valid
    # client is served without dropping anyone), and each gets every answer once it reads.
    args = ("--workers", "1", "--limit-concurrency", "4")
    per = 40
    with ServerProcess(tmp_path / "m.sqlite", tmp_path / "log", *args) as s:
        with s.client() as c:
            planar = c.post("/v1/models", json={"urdf": PLANAR_2R, "frame": "link2"}).json()["id"]
        pipeline = _request("GET", "/openapi.json") * (per - 1) + _request("GET", "/openapi.json", close=True)
        socks = [_non_reader(s.port, f"127.0.6.{k + 2}") for k in range(4)]
        for sock in socks:
            sock.sendall(pipeline)
        stalled = _wait_until_stalled(s, "/openapi.json")
        assert stalled < 4 * per  # the pipelines did stall
        statuses = [_valid(s, planar) for _ in range(4)]
        answers = []
        for sock in socks:
            data, how = _read_all(sock, limit=60)
            answers.append((data.count(b"HTTP/1.1 200 OK\r\n"), how))
            sock.close()
        log = s.log.read_text()
    assert statuses == [200] * 4
    assert answers == [(per, "eof")] * 4, answers
    assert "does not read its answers" not in log


def test_the_openapi_schema_is_encoded_once_not_per_request(tmp_path, monkeypatch):
    # FastAPI's /openapi.json encodes the 100 KB schema for every request (about 1 ms of the event
    # loop each): 750 pipelines asking for it kept the loop busy for seconds.
    import starlette.responses

    encoded = []
    dumps = starlette.responses.json.dumps

    def counting_dumps(obj, *args, **kwargs):
        out = dumps(obj, *args, **kwargs)
        if isinstance(obj, dict) and "paths" in obj:
            encoded.append(len(out))
        return out

    monkeypatch.setattr(starlette.responses.json, "dumps", counting_dumps)
    with client(tmp_path) as c:
        answers = [c.get("/openapi.json") for _ in range(3)]
        schema = c.app.openapi()
    assert [r.status_code for r in answers] == [200] * 3
    assert all(r.headers["content-type"] == "application/json" for r in answers)
    assert all(r.json() == schema for r in answers)  # the schema itself, unchanged
    assert len(encoded) == 1, encoded


# ------------------------------------------------------------------ 5. the connection cap
def _slow_body(port: int, ip: str) -> socket.socket:
    sock = socket.create_connection(("127.0.0.1", port), timeout=10, source_address=(ip, 0))
    sock.sendall(
        b"POST /v1/transforms HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
        b"Content-Length: 1000\r\n\r\n{"
    )
    return sock


def test_slow_bodies_cannot_hold_a_connection_cap_below_the_request_cap(tmp_path):
    # Under a small descriptor limit the connection cap is below the request cap (256), so cutting
    # slow bodies at the request cap never happened: the slow bodies held every connection.
    args = ("--workers", "1", "--max-connections", "6")
    with ServerProcess(tmp_path / "m.sqlite", tmp_path / "log", *args) as s:
        with s.client() as c:
            planar = c.post("/v1/models", json={"urdf": PLANAR_2R, "frame": "link2"}).json()["id"]
        slow = [_slow_body(s.port, f"127.0.3.{k + 2}") for k in range(6)]
        time.sleep(0.3)
        statuses = [_valid(s, planar) for _ in range(3)]
        data, _ = _read_all(slow[0], limit=5)
        for sock in slow:
            sock.close()
    assert statuses == [200] * 3
    assert _status(data) in (0, 503)  # cut to make room: a 503 body_evicted if it got through
    if data:
        assert _json_body(data)["error"]["code"] == "body_evicted"


def test_at_the_connection_cap_the_client_holding_most_makes_room(tmp_path):
    # A fresh connection has no request yet, so it looked idle: at the cap the next attacker's
    # connection evicted the valid client's fresh one (the only "idle" one) rather than one of the
    # attacker's slow bodies. Now room is made at the expense of the client holding the most.
    args = ("--workers", "1", "--max-connections", "6")
    with ServerProcess(tmp_path / "m.sqlite", tmp_path / "log", *args) as s:
        with s.client() as c:
            planar = c.post("/v1/models", json={"urdf": PLANAR_2R, "frame": "link2"}).json()["id"]
        slow = [_slow_body(s.port, f"127.0.7.{k % 2 + 2}") for k in range(6)]  # 3 each from 2 addresses
        time.sleep(0.3)  # pacing only: the server has admitted them all
        valid = socket.create_connection(("127.0.0.1", s.port), timeout=10)  # connected, no request yet
        time.sleep(0.3)
        slow.append(_slow_body(s.port, "127.0.7.2"))  # the cap again: one of the attacker's must go
        time.sleep(0.3)
        body = json.dumps({"q": [0.1, 0.2]}).encode()
        valid.sendall(_request("POST", f"/v1/models/{planar}/jacobian", body, close=True))
        data, how = _read_all(valid, limit=15)
        valid.close()
        for sock in slow:
            sock.close()
    assert _status(data) == 200 and how == "eof", (how, data[:300])


def test_unread_answers_cannot_hold_the_connection_cap(tmp_path):
    args = ("--workers", "1", "--max-connections", "4")
    with ServerProcess(tmp_path / "m.sqlite", tmp_path / "log", *args) as s:
        with s.client() as c:
            planar = c.post("/v1/models", json={"urdf": PLANAR_2R, "frame": "link2"}).json()["id"]
        socks = [_non_reader(s.port, f"127.0.4.{k + 2}") for k in range(4)]
        for sock in socks:
            sock.sendall(_request("GET", "/openapi.json") * 200)
        _wait_until_stalled(s, "/openapi.json")
        statuses = [_valid(s, planar) for _ in range(3)]
        for sock in socks:
            sock.close()
    assert statuses == [200] * 3


# ------------------------------------------------------------------ 8b. errors before the request was read
@pytest.fixture(scope="module")
def linger_server(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("linger")
    env = {"JACSERVE_LINGER_S": "2", "JACSERVE_LINGER_BYTES": str(48 * 1024 * 1024)}
    with ServerProcess(tmp / "m.sqlite", tmp / "log", "--workers", "1", env=env) as s:
        yield s


def _send_and_read(port: int, raw: bytes) -> tuple[bytes, str, str | None]:
    """Send ``raw`` in a thread while reading the answer: (answer bytes, how it ended, send error)."""
    sock = socket.create_connection(("127.0.0.1", port), timeout=10, source_address=("127.0.0.5", 0))
    sent: dict = {}

    def send() -> None:
        try:
            sock.sendall(raw)
        except OSError as exc:
            sent["error"] = type(exc).__name__

    writer = threading.Thread(target=send, daemon=True)
    writer.start()
    data, how = _read_all(sock, limit=15)
    writer.join(15)
    sock.close()
    return data, how, sent.get("error")


@pytest.mark.parametrize(
    "raw,status,code",
    [
        (_request("POST", "/v1/transforms", b"x" * 30_000_000), 413, "request_too_large"),
        (b"GET /health HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Big: " + b"a" * 5_000_000 + b"\r\n\r\n", 431, None),
    ],
    ids=["body-30MB", "head-5MB"],
)
def test_an_oversized_request_gets_its_json_answer_not_a_reset(linger_server, raw, status, code):
    # The server answered and closed with the rest of the request unread: the kernel then resets
    # the connection, and the client lost the answer it had been sent.
    data, how, send_error = _send_and_read(linger_server.port, raw)
    assert how == "eof" and send_error is None, (how, send_error, data[:200])
    assert _status(data) == status, data[:300]
    error = _json_body(data)["error"]
    assert error["message"] and (code is None or error["code"] == code), error


def test_lingering_is_bounded_in_bytes(linger_server):
    # A client that goes on sending after its 413 is cut once 48 MiB were discarded.
    sock = socket.create_connection(("127.0.0.1", linger_server.port), timeout=10)
    head = b"POST /v1/transforms HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: 1000000000\r\n\r\n"
    sock.sendall(head)
    sent, block, cut = 0, b"x" * (1 << 20), False
    while sent < 200 * (1 << 20):  # at most 200 MiB; the server stops reading at 48 MiB
        try:
            sock.sendall(block)
        except OSError:
            cut = True
            break
        sent += len(block)
    sock.close()
    assert cut and sent < 100 * (1 << 20), sent


def test_lingering_is_bounded_in_time(linger_server):
    # After its 431 (and the server's FIN) a client that keeps the connection open and sends a byte
    # now and then is still read for linger_s (2 s), then closed: its sends start to fail.
    sock = socket.create_connection(("127.0.0.1", linger_server.port), timeout=10)
    sock.sendall(b"GET /health HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Big: " + b"a" * 40_000)
    data, how = _read_all(sock, limit=15)
    assert _status(data) == 431 and how == "eof"
    closed = False
    for _ in range(60):  # at most 30 s; the linger ends after 2 s
        try:
            sock.send(b"a")
        except OSError:
            closed = True
            break
        time.sleep(0.5)
    sock.close()
    assert closed
