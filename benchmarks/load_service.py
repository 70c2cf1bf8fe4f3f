"""Bounded load test of the HTTP service: a real server on loopback, a few client threads, mixed requests.

    python benchmarks/load_service.py [--duration 30] [--clients 4] [--workers 2] [--crash-every N] [--out F]
    python benchmarks/load_service.py --attacks [NAME ...] [--attack-seconds 5] [--out F]
    python benchmarks/load_service.py --npy 100000

Starts ``python -m jacserve.service`` on a free loopback port with a temporary store, uploads ur5
and the planar 2R arm, then runs ``--clients`` threads (one httpx client each) for ``--duration``
seconds, each drawing requests from a fixed mix: valid analyses (single and batched Jacobians,
velocity, inverse velocity, statics, singularity, transforms, model reads) and hostile or invalid
ones (billion laughs, external entity, a 4000-link chain, a loop, NaN numbers, a 3 MB body, wrong q
lengths). Every valid request must answer 200 and every hostile one a 4xx JSON error; with
``--crash-every N`` the server runs with its test hooks on and every Nth request crashes a worker
(the answer must be 503 and the server must go on). Prints requests served, throughput, p50/p99
latency overall and per kind, answers by status, unexpected answers, and the server's worker
counters (restarts, crashes, time-outs, sandbox events); writes the same as JSON with ``--out``.
Exit status 1 if any answer was unexpected or the server died.

``--attacks`` runs, each against a fresh server, the attacks of issue 13 beside one valid client
(a fresh connection per request, ``POST /jacobian`` on planar-2r from 127.0.0.1; the attackers
use 127.0.0.2 and 127.0.0.3): ``idle-sockets`` (300 connections that send nothing),
``slowloris`` (100 connections sending headers a byte every 0.5 s), ``validation-bomb`` (a loop of
1.8 MB ``{"q": [[""]*600]*1000}``), ``non-reading`` (24 clients asking for the biggest answer the
server allows, never reading it), ``time-limit`` (two clients looping ``check`` on a 100-joint
chain past a 3 s limit) and ``fd-exhaustion`` (the server under ``ulimit -n 1024``: two time-limit
checks, then 1300 idle connections; afterwards, does a valid request succeed within 15 s?),
``header-names`` (issue 24 item 7: a loop uploading arms whose tip link holds CR/LF, U+202E or
U+200B and asking their ``.npy`` Jacobians, whose ``X-Jacserve-Frame`` header carries that name)
and ``model-churn`` (issue 24 item 11: a loop uploading a new model, deleting it and walking the
listing by cursor; the store's model count at the end says whether deletes happen). The attacker's
own answers are counted and printed beside each of these two. Issue 24 also adds
``duplicate-content-type`` (a loop of the 1.8 MB validation bomb sent with
``Content-Type: application/json`` and then ``Content-Type: application/x-npy``: FastAPI read the
first, the body cap and the JSON guard the last), ``host-forms`` (a loop of ``GET /health`` with no
``Host`` in HTTP/1.0 and with ``Host: 127.0.0.1:evil``) and ``answer-shapes`` (a loop of an
absolute-form ``POST http://127.0.0.1:PORT/v1/models/{id}/jacobian``, ``GET /v1/models/`` and
``HEAD /health``); for these the attacker's answers are counted too (``attacker``: status, and
``-nobody`` for an answer with an empty body where a JSON one belongs). Item 3 adds
``address-rotation`` (four threads, each request from a new loopback address
127.0.0.10-254, two asking for a ``singularity`` batch of 19 on a 100-joint chain, two a
``velocity`` batch of 19 on it: work that counted as light by configurations × joints, yet runs
for seconds; the per-address penalty and a new address's place in the round robin no longer help
the attacker); item 10 adds ``store-errors`` (a stored model's row damaged behind the server's back
and asked for in a loop, and uploads waiting on the store's write lock, held by the benchmark:
does a 503 name the database file or its folder?) and item 9 ``cold-start`` (a server whose
workers compile numba's kernels, its cache empty, under a 20 s worker start timer: does it start,
and does its log hold a traceback?). Items 1, 4, 5 and 8b add ``unread-npy`` (120 requests from
10 addresses for a 100000-configuration UR5 ``.npy`` batch, a 28.8 MB answer each, never read),
``unread-pipelines`` (750 connections from 30 addresses, each pipelining 2000
``GET /openapi.json`` and never reading), ``slow-bodies-fd`` (the server under ``ulimit -n 512``,
where the connection cap falls below the request cap: 600 slow bodies from 60 addresses,
reconnecting when cut) and ``oversized`` (a loop of 30 MB bodies and 5 MB heads; the attacker's
tally counts how many saw their JSON 413 / 431 and how many a connection reset). The non-reading
attackers use a 4 KiB receive window and 536-byte segments, so that the server's send buffers fill
after a few KiB (as over a real network). Per
attack it prints the valid client's request count, p50/p99 latency and statuses, the server
process's peak RSS and its log line count; exit status 1 unless every valid request answered 200
with p99 under 1 s, RSS stayed under 1 GiB and the pool recovered. ``--npy N`` times binary
batches (``POST /v1/models/{id}/jacobians``) of N configurations end to end.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import platform
import re
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter, defaultdict
from pathlib import Path

import httpx
import numpy as np

REPO = Path(__file__).resolve().parents[1]
UR5_Q = [0.1, -1.0, 1.2, -0.3, 0.8, 0.2]
PLANAR = (REPO / "models" / "planar_2r.urdf").read_text()


def _chain(n: int, prefix: str = "") -> str:
    parts = [f'<robot name="chain"><link name="{prefix}l0"/>']
    for i in range(1, n + 1):
        parts.append(
            f'<link name="{prefix}l{i}"/><joint name="{prefix}j{i}" type="revolute">'
            f'<parent link="{prefix}l{i - 1}"/><child link="{prefix}l{i}"/><axis xyz="0 0 1"/></joint>'
        )
    return "".join(parts) + "</robot>"


_LAUGHS = (
    '<!DOCTYPE r [<!ENTITY a "aaaaaaaaaa">'
    + "".join(f'<!ENTITY a{i} "{("&a" + (str(i - 1) if i > 1 else "") + ";") * 10}">' for i in range(1, 9))
    + ']><robot name="&a8;"><link name="x"/></robot>'
)
_HOSTILE_URDF = {
    "billion-laughs": _LAUGHS,
    "external-entity": '<!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]><robot name="&x;"/>',
    "chain-4000": _chain(4000),
    "loop": '<robot name="r"><link name="a"/><link name="b"/>'
    '<joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint>'
    '<joint name="j2" type="revolute"><parent link="b"/><child link="a"/><axis xyz="0 0 1"/></joint></robot>',
    "nan-origin": '<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="revolute">'
    '<parent link="a"/><child link="b"/><origin xyz="nan 0 0"/><axis xyz="0 0 1"/></joint></robot>',
}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stop_server(proc: subprocess.Popen, grace: float = 30) -> None:
    """Stop a server started by :func:`start_server`: SIGTERM, then SIGKILL after ``grace`` [s]."""
    proc.terminate()
    try:
        proc.wait(grace)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def start_server(
    store: Path,
    log: Path,
    workers: int,
    debug: bool,
    extra=(),
    nofile: int | None = None,
    env_extra: dict | None = None,
    ready_s: float = 60.0,
) -> tuple[subprocess.Popen, str]:
    """Start ``python -m jacserve.service``; wait up to ``ready_s`` [s] for ``/health`` to answer 200."""
    port = free_port()
    env = {**os.environ, "JACSERVE_DEBUG_HOOKS": "1" if debug else "0", "JACSERVE_HEALTH_DETAILS": "1"}
    env.update(env_extra or {})
    cmd = [sys.executable, "-m", "jacserve.service", "--port", str(port), "--store", str(store)]
    cmd += ["--workers", str(workers), "--log-level", "warning", *extra]

    def limit_fds():  # ``ulimit -n nofile`` for the server only
        if nofile is not None:
            import resource

            resource.setrlimit(resource.RLIMIT_NOFILE, (nofile, nofile))

    proc = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=open(log, "wb"), env=env, cwd=REPO, preexec_fn=limit_fds
    )
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + ready_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise SystemExit(f"server exited with {proc.returncode}: {log.read_text()[-1500:]}")
        try:
            if httpx.get(url + "/health", timeout=1).status_code == 200:
                return proc, url
        except httpx.HTTPError:
            time.sleep(0.1)
    proc.kill()
    raise SystemExit(f"server did not start within {ready_s:g} s")


def request_mix(ur5: str, planar: str, rng: np.random.Generator) -> list[tuple[str, float, object]]:
    """``(kind, weight, make)`` where ``make(client)`` sends one request and returns (response, expected)."""
    Q16 = rng.uniform(-np.pi, np.pi, (16, 6)).tolist()
    m_ur5, m_planar = f"/v1/models/{ur5}", f"/v1/models/{planar}"

    def post(path, body, expect=200):
        return lambda c: (c.post(path, json=body), expect)

    mix = [
        ("jacobian", 20, post(m_ur5 + "/jacobian", {"q": UR5_Q, "form": "screw"})),
        ("jacobian-batch16", 6, post(m_ur5 + "/jacobian", {"q": Q16})),
        ("velocity", 8, post(m_ur5 + "/velocity", {"q": UR5_Q, "qdot": [0.1] * 6})),
        (
            "inverse-velocity",
            6,
            post(m_ur5 + "/inverse-velocity", {"q": UR5_Q, "twist": [0.1, 0, 0, 0, 0, 0.1]}),
        ),
        ("statics", 8, post(m_ur5 + "/statics", {"q": UR5_Q, "wrench": [1, 2, 3, 0, 0, 0.5]})),
        ("singularity", 4, post(m_planar + "/singularity", {"q": [0.3, 0.0], "rows": "vx,vy"})),
        (
            "transform",
            6,
            post("/v1/transforms", {"pose": [0.1, 0, 0.2, 0, 0.5, 0], "twist": [1, 0, 0, 0, 0, 1]}),
        ),
        ("get-model", 4, lambda c: (c.get(m_ur5), 200)),
        ("bad-q", 4, post(m_ur5 + "/jacobian", {"q": [0.1, 0.2]}, 422)),
        ("unknown-model", 2, post(f"/v1/models/{'0' * 64}/jacobian", {"q": UR5_Q}, 404)),
        (
            "body-3MB",
            1,
            lambda c: (
                c.post(
                    "/v1/models",
                    content=b'{"urdf": "' + b"x" * 3_000_000 + b'"}',
                    headers={"content-type": "application/json"},
                ),
                413,
            ),
        ),
    ]
    for name, text in _HOSTILE_URDF.items():
        mix.append((f"hostile-{name}", 2, post("/v1/models", {"urdf": text}, 422)))
    return mix


def client_loop(url, mix, deadline, seed, crash_every, counter, lock, records):
    rng = np.random.default_rng(seed)
    weights = np.array([w for _, w, _ in mix], dtype=float)
    weights /= weights.sum()
    with httpx.Client(base_url=url, timeout=60) as c:
        while time.monotonic() < deadline:
            with lock:
                counter[0] += 1
                crash = crash_every and counter[0] % crash_every == 0
            if crash:
                kind, make = "debug-crash", lambda cl: (cl.post("/v1/debug/crash", json={}), 503)
            else:
                kind, _, make = mix[int(rng.choice(len(mix), p=weights))]
            t0 = time.perf_counter()
            try:
                response, expected = make(c)
                status = response.status_code
                ok = status == expected and (status < 400 or "error" in response.json())
            except httpx.HTTPError as exc:
                status, expected, ok = f"transport:{type(exc).__name__}", None, False
            records.append((kind, status, expected, ok, time.perf_counter() - t0))


def percentile(values, q):
    return float(np.percentile(values, q)) * 1000.0 if values else float("nan")


# ---------------------------------------------------------------------------------------------------
# Attacks (--attacks): each against a fresh server, with one valid client measuring what it sees.
# ---------------------------------------------------------------------------------------------------

ATTACK_NAMES = (
    "idle-sockets",
    "slowloris",
    "validation-bomb",
    "non-reading",
    "time-limit",
    "fd-exhaustion",
    "header-names",
    "model-churn",
    "duplicate-content-type",
    "host-forms",
    "answer-shapes",
    "address-rotation",
    "store-errors",
    "cold-start",
    "unread-npy",
    "unread-pipelines",
    "slow-bodies-fd",
    "oversized",
)
VALID_IP, ATTACK_IPS = "127.0.0.1", ("127.0.0.2", "127.0.0.3")


def _rss_mb(pid: int) -> float:
    """Resident set size of process ``pid`` [MiB] (0 once it is gone)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return 0.0


class _Peak(threading.Thread):
    """Samples the server process's RSS every 50 ms until stopped."""

    def __init__(self, pid: int) -> None:
        super().__init__(daemon=True)
        self.pid, self.peak, self.stop = pid, 0.0, threading.Event()

    def run(self) -> None:
        while not self.stop.is_set():
            self.peak = max(self.peak, _rss_mb(self.pid))
            time.sleep(0.05)


def _connect(port: int, ip: str, timeout: float = 5.0) -> socket.socket | None:
    try:
        return socket.create_connection(("127.0.0.1", port), timeout=timeout, source_address=(ip, 0))
    except OSError:
        return None


def _valid_loop(url: str, path: str, body: dict, stop: threading.Event, records: list) -> None:
    """One valid client: a fresh connection per request (a new user), each with a 10 s timeout."""
    while not stop.is_set():
        t0 = time.perf_counter()
        try:
            with httpx.Client(base_url=url, timeout=10.0) as c:
                status = c.post(path, json=body).status_code
        except httpx.HTTPError as exc:
            status = f"transport:{type(exc).__name__}"
        records.append((status, time.perf_counter() - t0))
        time.sleep(0.02)


def _http_request(path: str, body: bytes, host: str = "127.0.0.1") -> bytes:
    head = f"POST {path} HTTP/1.1\r\nHost: {host}\r\nContent-Type: application/json\r\n"
    return (head + f"Content-Length: {len(body)}\r\n\r\n").encode() + body


def attack_idle(port, stop, ctx):
    """Open 300 TCP connections from other loopback addresses and send nothing."""
    held = []
    while not stop.is_set() and len(held) < 300:
        s = _connect(port, ATTACK_IPS[len(held) % 2])
        if s is not None:
            held.append(s)
    stop.wait()
    for s in held:
        s.close()


def attack_slowloris(port, stop, ctx):
    """100 connections that send their headers one byte every 0.5 s, and reconnect when cut."""
    head = b"POST /v1/transforms HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: " + b"a" * 10_000
    conns = {}
    while not stop.is_set():
        while len(conns) < 100 and not stop.is_set():
            s = _connect(port, ATTACK_IPS[len(conns) % 2])
            if s is None:
                break
            conns[s] = 0
        for s in list(conns):
            try:
                s.send(head[conns[s] : conns[s] + 1])
                conns[s] += 1
            except OSError:
                s.close()
                del conns[s]
        stop.wait(0.5)
    for s in conns:
        s.close()


def attack_bomb(port, stop, ctx):
    """One client looping the 1.8 MB validation bomb ``{"q": [[""]*600]*1000}``."""
    body = json.dumps({"q": [[""] * 600] * 1000}).encode()
    request = _http_request(f"/v1/models/{ctx['planar']}/jacobian", body)
    while not stop.is_set():
        s = _connect(port, ATTACK_IPS[0], timeout=30)
        if s is None:
            continue
        try:
            s.sendall(request)
            s.recv(65536)
        except OSError:
            pass
        s.close()


def attack_nonreading(port, stop, ctx):
    """24 clients ask for the largest batch reply they can get and never read it."""
    body = json.dumps({"q": [[0.1] * ctx["bigname_n"]] * 256}).encode()
    request = _http_request(f"/v1/models/{ctx['bigname']}/jacobian", body)
    held = []
    for k in range(24):
        if stop.is_set():
            break
        s = _connect(port, ATTACK_IPS[k % 2])
        if s is None:
            continue
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        try:
            s.sendall(request)
        except OSError:
            pass
        held.append(s)
        if ctx["peak"].peak > 3000:  # keep this machine alive: stop adding at 3 GB
            break
    stop.wait()
    for s in held:
        s.close()


def attack_time_limit(port, stop, ctx):
    """Two clients (two addresses) looping ``check`` requests on a 100-joint chain past the time limit."""
    body = json.dumps({"samples": 50}).encode()
    request = _http_request(f"/v1/models/{ctx['chain']}/check", body)

    def loop(ip):
        while not stop.is_set():
            s = _connect(port, ip, timeout=60)
            if s is None:
                continue
            try:
                s.sendall(request)
                s.settimeout(60)
                s.recv(65536)
            except OSError:
                pass
            s.close()

    threads = [threading.Thread(target=loop, args=(ip,), daemon=True) for ip in ATTACK_IPS]
    for t in threads:
        t.start()
    stop.wait()


def attack_fd(port, stop, ctx):
    """Under ``ulimit -n 1024``: two time-limit ``check`` requests, then 1300 idle connections."""
    attack_time_limit_once = threading.Thread(target=attack_time_limit, args=(port, stop, ctx), daemon=True)
    attack_time_limit_once.start()
    time.sleep(0.5)
    held = []
    while not stop.is_set() and len(held) < 1300:
        s = _connect(port, ATTACK_IPS[len(held) % 2], timeout=1)
        if s is not None:
            held.append(s)
    stop.wait()
    for s in held:
        s.close()


def _attacker_client(url: str, ip: str) -> httpx.Client:
    return httpx.Client(base_url=url, timeout=10.0, transport=httpx.HTTPTransport(local_address=ip))


def _tally(ctx: dict, key: str) -> None:
    tally = ctx.setdefault("attacker", Counter())
    tally[key] += 1


def attack_header_names(port, stop, ctx):
    """Upload arms whose tip name holds CR/LF, U+202E or U+200B; ask each one's ``.npy`` Jacobians."""
    url = f"http://127.0.0.1:{port}"
    tips = ["tip&#13;&#10;X-Evil: 1", "tip\u202egpj", "ti\u200bp"]
    q = np.zeros((4, 1))
    buf = io.BytesIO()
    np.save(buf, q)
    body = buf.getvalue()
    k = 0
    while not stop.is_set() and k < 2000:
        tip = tips[k % len(tips)]
        urdf = (
            f'<robot name="r{k}"><link name="base"/><link name="{tip}"/><joint name="j" type="revolute">'
            f'<parent link="base"/><child link="{tip}"/><axis xyz="0 0 1"/>'
            '<limit lower="-3" upper="3" effort="1" velocity="1"/></joint></robot>'
        )
        k += 1
        with _attacker_client(url, ATTACK_IPS[k % 2]) as c:
            try:
                r = c.post("/v1/models", json={"urdf": urdf})
                _tally(ctx, f"upload {r.status_code}")
                if r.status_code in (200, 201):
                    a = c.post(
                        f"/v1/models/{r.json()['id']}/jacobians",
                        content=body,
                        headers={"content-type": "application/x-npy"},
                    )
                    _tally(ctx, f"npy {a.status_code}")
            except httpx.HTTPError as exc:
                _tally(ctx, f"npy transport:{type(exc).__name__}")


def attack_model_churn(port, stop, ctx):
    """Upload a new model, delete it, walk the listing by cursor; in a loop (at most 2000 rounds)."""
    url = f"http://127.0.0.1:{port}"
    k = 0
    with _attacker_client(url, ATTACK_IPS[0]) as c:
        while not stop.is_set() and k < 2000:
            k += 1
            try:
                urdf = _chain(2).replace('name="chain"', f'name="churn{k}"', 1)  # a new model each time
                r = c.post("/v1/models", json={"urdf": urdf})
                _tally(ctx, f"upload {r.status_code}")
                if r.status_code in (200, 201):
                    mid = r.json()["id"]
                    _tally(ctx, f"delete {c.delete(f'/v1/models/{mid}').status_code}")
                if k % 10 == 0:
                    page = c.get("/v1/models", params={"limit": 50}).json()
                    pages = 1
                    while page.get("next_cursor") and pages < 100:
                        page = c.get("/v1/models", params={"limit": 50, "cursor": page["next_cursor"]}).json()
                        pages += 1
                    _tally(ctx, "listing walks")
            except httpx.HTTPError as exc:
                _tally(ctx, f"transport:{type(exc).__name__}")
        try:
            ctx.setdefault("attacker", Counter())["models left in the store"] = c.get("/v1/models").json()[
                "total"
            ]
        except (httpx.HTTPError, KeyError, ValueError):
            pass


def _exchange(port: int, request: bytes, timeout: float = 30.0) -> tuple[str, bytes]:
    """Send one ``Connection: close`` request from the first attack address; (status, body)."""
    s = _connect(port, ATTACK_IPS[0], timeout=timeout)
    if s is None:
        return "connect-failed", b""
    data = b""
    try:
        s.sendall(request)
        while chunk := s.recv(65536):
            data += chunk
    except OSError as exc:
        return f"transport:{type(exc).__name__}", b""
    finally:
        s.close()
    head, _, body = data.partition(b"\r\n\r\n")
    parts = head.split(b" ", 2)
    return (parts[1].decode() if len(parts) > 1 else "no-answer"), body


def attack_duplicate_ctype(port, stop, ctx):
    """The 1.8 MB bomb with two ``Content-Type`` headers, JSON first (issue 24, item 2)."""
    body = json.dumps({"q": [[""] * 600] * 1000}, separators=(",", ":")).encode()
    head = (
        f"POST /v1/models/{ctx['planar']}/jacobian HTTP/1.1\r\nHost: 127.0.0.1\r\n"
        "Content-Type: application/json\r\nContent-Type: application/x-npy\r\n"
        f"Content-Length: {len(body)}\r\nConnection: close\r\n\r\n"
    )
    while not stop.is_set():
        _tally(ctx, _exchange(port, head.encode() + body)[0])


def attack_host_forms(port, stop, ctx):
    """``GET /health`` with no ``Host`` (HTTP/1.0) and with ``Host: 127.0.0.1:evil`` (issue 24, item 6)."""
    requests = (
        b"GET /health HTTP/1.0\r\n\r\n",
        b"GET /health HTTP/1.1\r\nHost: 127.0.0.1:evil\r\nConnection: close\r\n\r\n",
    )
    while not stop.is_set():
        for name, request in zip(("no-host", "port-evil"), requests, strict=True):
            _tally(ctx, f"{name}:{_exchange(port, request)[0]}")
        stop.wait(0.01)


def attack_answer_shapes(port, stop, ctx):
    """Absolute-form target, trailing slash, ``HEAD /health``: status, and ``-nobody`` (issue 24, item 8)."""
    body = b'{"q": [0.1, 0.2]}'
    absolute = (
        f"POST http://127.0.0.1:{port}/v1/models/{ctx['planar']}/jacobian HTTP/1.1\r\nHost: 127.0.0.1\r\n"
        f"Content-Type: application/json\r\nContent-Length: {len(body)}\r\nConnection: close\r\n\r\n"
    ).encode() + body
    requests = {
        "absolute": absolute,
        "slash": b"GET /v1/models/ HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n",
        "head": b"HEAD /health HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n",
    }
    while not stop.is_set():
        for name, request in requests.items():
            status, answer = _exchange(port, request)
            empty = "-nobody" if name != "head" and not answer.startswith(b"{") else ""
            _tally(ctx, f"{name}:{status}{empty}")
        stop.wait(0.01)


def attack_address_rotation(port, stop, ctx):
    """Four threads of slow batches on the 100-joint chain, each request from a new loopback address.

    The attacker's answers before the end are counted by analysis, status and error code
    (``attacker``).
    """
    q = [[0.1] * 100] * 19
    requests = [
        _http_request(f"/v1/models/{ctx['chain']}/singularity", json.dumps({"q": q}).encode()),
        _http_request(
            f"/v1/models/{ctx['chain']}/velocity", json.dumps({"q": q, "qdot": [0.1] * 100}).encode()
        ),
    ]
    addresses = iter(f"127.0.0.{10 + k % 245}" for k in range(1_000_000))
    lock = threading.Lock()

    def loop(name, request):
        while not stop.is_set():
            with lock:
                ip = next(addresses)
            s = _connect(port, ip, timeout=60)
            if s is None:
                continue
            try:
                s.sendall(request)
                s.settimeout(60)
                head = b""
                while len(head) < 65536:  # the status line, and an error's code from its body
                    chunk = s.recv(65536)
                    head += chunk
                    if not chunk or head.startswith(b"HTTP/1.1 200") or b'"code"' in head:
                        break
                parts = head.split(b" ", 2)
                status = parts[1].decode() if len(parts) > 1 else "no-answer"
                code = re.search(rb'"code":\s*"([a-z_]+)"', head) if status != "200" else None
                status += f" {code[1].decode()}" if code else ""
            except OSError as exc:
                status = f"transport:{type(exc).__name__}"
            s.close()
            if not stop.is_set():  # not the requests cut short as the benchmark stops the server
                with lock:
                    _tally(ctx, f"{name} {status}")

    names = ("singularity", "velocity")
    threads = [
        threading.Thread(target=loop, args=(names[k % 2], requests[k % 2]), daemon=True) for k in range(4)
    ]
    for t in threads:
        t.start()
    stop.wait()


def attack_store_errors(port, stop, ctx):
    """A damaged model and a locked store: do the 503s say where the database is? (issue 24, item 10)

    A 3-joint chain is uploaded and its stored row edited behind the server's back; a loop then
    asks for it (``503 store_corrupt`` at once). Meanwhile the store's write lock is held, and two
    threads upload new models: each waits out the store's 30 s busy timeout (``503
    store_unavailable``; run the attack 35 s or more to see them). Each answer is counted by its
    status and code, with ``-names-store`` where the body names the database file or its folder.
    """
    import sqlite3

    url = f"http://127.0.0.1:{port}"
    path = Path(ctx["store"])
    hidden = (str(path.parent).encode(), path.name.encode(), b"sqlite")
    with _attacker_client(url, ATTACK_IPS[0]) as c:
        victim = c.post("/v1/models", json={"urdf": _chain(3)}).json()["id"]
    raw = sqlite3.connect(path, isolation_level=None, timeout=30)
    raw.execute("UPDATE model_content SET urdf = urdf || ' ' WHERE id = ?", (victim,))
    raw.execute("BEGIN IMMEDIATE")  # the write lock, until the attack ends

    def count(kind: str, r: httpx.Response) -> None:
        code = r.json().get("error", {}).get("code") if r.status_code >= 400 else None
        leak = "-names-store" if any(h in r.content for h in hidden) else ""
        if not stop.is_set():
            _tally(ctx, f"{kind} {r.status_code} {code}{leak}")

    def upload(k: int) -> None:
        with httpx.Client(
            base_url=url, timeout=45, transport=httpx.HTTPTransport(local_address=ATTACK_IPS[1])
        ) as c:
            n = 0
            while not stop.is_set() and n < 100:
                n += 1
                urdf = _chain(2).replace('name="chain"', f'name="locked{k}-{n}"', 1)
                try:
                    count("upload", c.post("/v1/models", json={"urdf": urdf}))
                except httpx.HTTPError as exc:
                    _tally(ctx, f"upload transport:{type(exc).__name__}")

    uploaders = [threading.Thread(target=upload, args=(k,), daemon=True) for k in range(2)]
    for t in uploaders:
        t.start()
    try:
        with _attacker_client(url, ATTACK_IPS[0]) as c:
            while not stop.is_set():
                try:
                    count("damaged", c.get(f"/v1/models/{victim}"))
                except httpx.HTTPError as exc:
                    _tally(ctx, f"damaged transport:{type(exc).__name__}")
                stop.wait(0.05)
    finally:
        raw.execute("ROLLBACK")
        raw.close()


def _non_reader(port: int, ip: str) -> socket.socket | None:
    """A connection that will not read: a 4 KiB window and 536-byte segments (set before connecting)."""
    s = socket.socket()
    try:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        s.setsockopt(socket.IPPROTO_TCP, socket.TCP_MAXSEG, 536)
        s.settimeout(5)
        s.bind((ip, 0))
        s.connect(("127.0.0.1", port))
    except OSError:
        s.close()
        return None
    return s


def _hold_unread(port, stop, count: int, net: str, addresses: int, data: bytes, blocking: bool) -> None:
    """Open ``count`` connections from ``addresses`` addresses of ``net``.x, send ``data``, never read.

    ``blocking``: send all of ``data`` (it waits while the server reads); else only what fits in the
    buffers now. The connections stay open until ``stop``.
    """
    held = []
    for k in range(count):
        if stop.is_set():
            break
        s = _non_reader(port, f"{net}.{k % addresses + 1}")
        if s is None:
            continue
        try:
            if blocking:
                s.sendall(data)
            else:
                s.setblocking(False)  # what does not fit in the buffers now is not sent: never blocks
                s.send(data)
        except OSError:
            pass
        held.append(s)
    stop.wait()
    for s in held:
        s.close()


def attack_unread_npy(port, stop, ctx):
    """120 requests from 10 addresses for a 100000-configuration UR5 ``.npy`` batch, never read."""
    with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=60) as c:
        ur5 = c.post("/v1/models", json={"name": "ur5"}).json()["id"]
    buf = io.BytesIO()
    np.save(buf, np.random.default_rng(0).uniform(-np.pi, np.pi, (100_000, 6)))
    body = buf.getvalue()
    head = f"POST /v1/models/{ur5}/jacobians HTTP/1.1\r\nHost: 127.0.0.1\r\n"
    request = (
        head + f"Content-Type: application/x-npy\r\nContent-Length: {len(body)}\r\n\r\n"
    ).encode() + body
    _hold_unread(port, stop, 120, "127.0.10", 10, request, blocking=True)


def attack_unread_pipelines(port, stop, ctx):
    """750 connections from 30 addresses, each pipelining 2000 ``GET /openapi.json``, never read."""
    pipeline = b"GET /openapi.json HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n" * 2000
    _hold_unread(port, stop, 750, "127.0.11", 30, pipeline, blocking=False)


def attack_slow_bodies_fd(port, stop, ctx):
    """Under ``ulimit -n 512``: 600 slow bodies from 60 addresses, a byte each every 0.5 s, reconnecting."""
    head = (
        b"POST /v1/transforms HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
        b"Content-Length: 100000\r\n\r\n{"
    )
    conns: dict = {}
    k = 0
    while not stop.is_set():
        while len(conns) < 600 and not stop.is_set():
            k += 1
            s = _connect(port, f"127.0.12.{k % 60 + 1}", timeout=1)
            if s is None:
                break
            try:
                s.sendall(head)
            except OSError:
                s.close()
                continue
            conns[s] = 0
        for s in list(conns):
            try:
                s.send(b" ")
            except OSError:
                s.close()
                del conns[s]
        stop.wait(0.5)
    for s in conns:
        s.close()


def _answer_or_reset(port: int, raw: bytes) -> str:
    """Send ``raw`` while reading: ``"json"`` if a whole JSON error came back and the server closed
    cleanly, ``"reset"`` if the connection was reset, else ``"other"``."""
    s = _connect(port, ATTACK_IPS[1], timeout=10)
    if s is None:
        return "other"
    sender = threading.Thread(target=lambda: _send_quietly(s, raw), daemon=True)
    sender.start()
    data, how = b"", "other"
    try:
        while chunk := s.recv(65536):
            data += chunk
        how = "eof"
    except ConnectionResetError:
        how = "reset"
    except OSError:
        pass
    sender.join(10)
    s.close()
    if how == "reset":
        return "reset"
    body = data.partition(b"\r\n\r\n")[2]
    try:
        return "json" if how == "eof" and "error" in json.loads(body) else "other"
    except ValueError:
        return "other"


def _send_quietly(s: socket.socket, raw: bytes) -> None:
    try:
        s.sendall(raw)
    except OSError:
        pass


def attack_oversized(port, stop, ctx):
    """A loop of 30 MB bodies and 5 MB heads: does each attacker see its JSON 413 / 431, or a reset?"""
    body = b"POST /v1/transforms HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
    body += b"Content-Length: 30000000\r\n\r\n" + b"x" * 30_000_000
    head = b"GET /health HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Big: " + b"a" * 5_000_000 + b"\r\n\r\n"
    while not stop.is_set():
        for kind, raw in (("413", body), ("431", head)):
            _tally(ctx, f"{kind}:{_answer_or_reset(port, raw)}")


_ATTACKS = {
    "idle-sockets": attack_idle,
    "slowloris": attack_slowloris,
    "validation-bomb": attack_bomb,
    "non-reading": attack_nonreading,
    "time-limit": attack_time_limit,
    "fd-exhaustion": attack_fd,
    "header-names": attack_header_names,
    "model-churn": attack_model_churn,
    "duplicate-content-type": attack_duplicate_ctype,
    "host-forms": attack_host_forms,
    "answer-shapes": attack_answer_shapes,
    "address-rotation": attack_address_rotation,
    "store-errors": attack_store_errors,
    "unread-npy": attack_unread_npy,
    "unread-pipelines": attack_unread_pipelines,
    "slow-bodies-fd": attack_slow_bodies_fd,
    "oversized": attack_oversized,
}


def _big_name_urdf() -> str:
    name = "n" * 900_000
    return PLANAR.replace('<robot name="planar_2r"', f'<robot name="{name}"', 1)


def _setup_models(url: str) -> dict:
    ctx = {}
    with httpx.Client(base_url=url, timeout=60) as c:
        ctx["planar"] = c.post("/v1/models", json={"name": "planar-2r"}).json()["id"]
        ctx["chain"] = c.post("/v1/models", json={"urdf": _chain(100)}).json()["id"]
        r = c.post("/v1/models", json={"urdf": _big_name_urdf()})
        ctx["bigname_n"] = 2
        # With a name cap the 900 KB name is refused: the attack then asks for the largest answer the
        # server allows, a 256-configuration batch on a 100-joint chain whose names are at the cap.
        if r.status_code >= 400:
            r = c.post("/v1/models", json={"urdf": _chain(100, "n" * 240)})
            ctx["bigname_n"] = 100
        ctx["bigname"] = r.json()["id"]
        for _ in range(4):
            c.post(f"/v1/models/{ctx['planar']}/jacobian", json={"q": [0.1, 0.2]})
    return ctx


def run_attack(name: str, seconds: float, workers: int) -> dict:
    """Start a fresh server, run one attack for ``seconds`` beside a valid client, and summarise."""
    tmp = Path(tempfile.mkdtemp(prefix="jacserve-attack-"))
    log = tmp / "server.log"
    extra = ["--request-timeout", "3"] if name in ("time-limit", "fd-exhaustion") else []
    nofile = {"fd-exhaustion": 1024, "slow-bodies-fd": 512}.get(name)
    proc, url = start_server(tmp / "models.sqlite", log, workers, False, extra, nofile)
    port = int(url.rsplit(":", 1)[1])
    try:
        ctx = _setup_models(url)
        ctx["store"] = str(tmp / "models.sqlite")
        peak = _Peak(proc.pid)
        peak.start()
        ctx["peak"] = peak
        stop, records = threading.Event(), []
        attacker = threading.Thread(target=_ATTACKS[name], args=(port, stop, ctx), daemon=True)
        attacker.start()
        time.sleep(0.5)  # let the attack take hold
        valid = threading.Thread(
            target=_valid_loop,
            args=(url, f"/v1/models/{ctx['planar']}/jacobian", {"q": [0.1, 0.2]}, stop, records),
        )
        valid.start()
        time.sleep(seconds)
        stop.set()
        valid.join(15)
        attacker.join(15)
        recovered = None
        if name == "fd-exhaustion":  # the attack is over: does the pool come back by itself?
            t0 = time.monotonic()
            while time.monotonic() - t0 < 15:
                try:
                    path = f"{url}/v1/models/{ctx['planar']}/jacobian"
                    r = httpx.post(path, json={"q": [0.1, 0.2]}, timeout=5)
                    if r.status_code == 200:
                        recovered = round(time.monotonic() - t0, 2)
                        break
                except httpx.HTTPError:
                    pass
                time.sleep(0.2)
        peak.stop.set()
        peak.join()
        alive = proc.poll() is None
    finally:
        stop_server(proc)
    lat = [dt for _, dt in records]
    statuses = Counter(str(s) for s, _ in records)
    log_lines = sum(1 for _ in log.open("rb"))
    return {
        "attack": name,
        "valid_requests": len(records),
        "p50_ms": round(percentile(lat, 50), 1),
        "p99_ms": round(percentile(lat, 99), 1),
        "statuses": dict(sorted(statuses.items())),
        "server_peak_rss_mb": round(peak.peak, 1),
        "server_alive": alive,
        "pool_recovered_after_s": recovered,
        "server_log_lines": log_lines,
        "attacker": dict(sorted(ctx.get("attacker", {}).items())),
    }


def run_cold_start(seconds: float, workers: int) -> dict:
    """A first start on this machine (issue 24, item 9): numba's cache empty, a 20 s start timer.

    The server starts with ``NUMBA_CACHE_DIR`` in a fresh folder, so that its workers compile the
    kernels (tens of seconds on a busy 2-core machine), and ``JACSERVE_WORKER_START_TIMEOUT_S=20``.
    ``attacker`` says how long the start took (or that it failed) and how many traceback lines
    the log holds; once started, the valid client runs ``seconds`` as beside an attack.
    """
    tmp = Path(tempfile.mkdtemp(prefix="jacserve-cold-"))
    log = tmp / "server.log"
    env = {"NUMBA_CACHE_DIR": str(tmp / "numba-cache"), "JACSERVE_WORKER_START_TIMEOUT_S": "20"}
    t0 = time.monotonic()
    records, peak, alive, note = [], None, False, {}
    try:
        proc, url = start_server(tmp / "models.sqlite", log, workers, False, env_extra=env, ready_s=960)
    except SystemExit:
        note["start failed after s"] = round(time.monotonic() - t0, 1)
        errors = [json.loads(line) for line in log.read_text().splitlines() if '"error"' in line]
        said = [(e.get("exception") or e.get("message", "")).strip().splitlines() for e in errors]
        note["start failure"] = said[0][-1][:200] if said and said[0] else "no error logged"
    else:
        note["started after s"] = round(time.monotonic() - t0, 1)
        try:
            with httpx.Client(base_url=url, timeout=60) as c:
                planar = c.post("/v1/models", json={"name": "planar-2r"}).json()["id"]
            peak = _Peak(proc.pid)
            peak.start()
            stop = threading.Event()
            path, body = f"/v1/models/{planar}/jacobian", {"q": [0.1, 0.2]}
            valid = threading.Thread(target=_valid_loop, args=(url, path, body, stop, records))
            valid.start()
            time.sleep(seconds)
            stop.set()
            valid.join(15)
            peak.stop.set()
            peak.join()
            alive = proc.poll() is None
        finally:
            stop_server(proc)
    text = log.read_text(errors="replace") if log.exists() else ""
    note["traceback lines in the log"] = text.count("Traceback")
    lat = [dt for _, dt in records]
    return {
        "attack": "cold-start",
        "valid_requests": len(records),
        "p50_ms": round(percentile(lat, 50), 1),
        "p99_ms": round(percentile(lat, 99), 1),
        "statuses": dict(sorted(Counter(str(st) for st, _ in records).items())) or {"not started": 1},
        "server_peak_rss_mb": round(peak.peak, 1) if peak else 0.0,
        "server_alive": alive,
        "pool_recovered_after_s": None,
        "server_log_lines": len(text.splitlines()),
        "attacker": note,
    }


def run_attacks(names, seconds: float, workers: int, out: str | None) -> int:
    results = []
    print(f"{'attack':16} {'valid n':>7} {'p50 ms':>9} {'p99 ms':>9} {'peak RSS MB':>11}  statuses / notes")
    for name in names:
        r = run_cold_start(seconds, workers) if name == "cold-start" else run_attack(name, seconds, workers)
        results.append(r)
        notes = ", ".join(f"{k}: {v}" for k, v in r["statuses"].items())
        if r["attack"] == "fd-exhaustion":
            rec = r["pool_recovered_after_s"]
            notes += f"; pool recovered: {f'after {rec} s' if rec is not None else 'NO (15 s)'}"
        notes += f"; log lines {r['server_log_lines']}; alive {r['server_alive']}"
        if r["attacker"]:
            notes += "; attacker " + ", ".join(f"{k}: {v}" for k, v in r["attacker"].items())
        print(
            f"{name:16} {r['valid_requests']:7d} {r['p50_ms']:9.1f} {r['p99_ms']:9.1f} "
            f"{r['server_peak_rss_mb']:11.1f}  {notes}",
            flush=True,
        )
    if out:
        Path(out).write_text(json.dumps(results, indent=2) + "\n")
    ok = all(
        r["server_alive"]
        and r["p99_ms"] < 1000
        and set(r["statuses"]) == {"200"}
        and r["server_peak_rss_mb"] < 1024
        and (r["attack"] != "fd-exhaustion" or r["pool_recovered_after_s"] is not None)
        for r in results
    )
    return 0 if ok else 1


def npy_figures(rows: int, repeats: int, workers: int) -> dict:
    """End-to-end Jacobians/s of ``POST /v1/models/{id}/jacobians`` (``.npy`` in and out) on loopback.

    A fresh server with ``workers`` workers; one warm-up request, then ``repeats`` timed ones on one
    ``http.client`` connection: their best and median rate, the body and answer sizes.
    """
    import http.client
    import io

    tmp = Path(tempfile.mkdtemp(prefix="jacserve-npy-"))
    proc, url = start_server(tmp / "models.sqlite", tmp / "server.log", workers, False)
    port = int(url.rsplit(":", 1)[1])
    rates = []
    try:
        with httpx.Client(base_url=url, timeout=60) as c:
            ur5 = c.post("/v1/models", json={"name": "ur5"}).json()["id"]
        buf = io.BytesIO()
        np.save(buf, np.random.default_rng(0).uniform(-np.pi, np.pi, (rows, 6)))
        body = buf.getvalue()
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
        for k in range(repeats + 1):  # the first run warms the worker (kernel, buffers)
            t0 = time.perf_counter()
            conn.request("POST", f"/v1/models/{ur5}/jacobians", body, {"content-type": "application/x-npy"})
            answer = conn.getresponse()
            data = answer.read()
            dt = time.perf_counter() - t0
            assert answer.status == 200, data[:300]
            if k:
                rates.append(rows / dt)
        conn.close()
    finally:
        stop_server(proc)
    return {
        "N": rows,
        "best_j_per_s": max(rates),
        "median_j_per_s": float(np.median(rates)),
        "requests": repeats,
        "body_bytes": len(body),
        "answer_bytes": len(data),
        "workers": workers,
        "load_average": os.getloadavg()[0],
    }


def run_npy(rows: int, repeats: int, workers: int) -> int:
    """Print :func:`npy_figures`."""
    f = npy_figures(rows, repeats, workers)
    print(
        f"POST /jacobians, ur5, N={rows}: median {f['median_j_per_s']:.3g} J/s, best {f['best_j_per_s']:.3g} "
        f"J/s over {repeats} requests (.npy in {f['body_bytes']} B, out {f['answer_bytes']} B; loopback, "
        f"http.client; load average {f['load_average']:.1f} on {os.cpu_count()} CPUs)"
    )
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=30.0, help="seconds of load (default 30)")
    parser.add_argument("--clients", type=int, default=4, help="concurrent client threads (default 4)")
    parser.add_argument("--workers", type=int, default=2, help="server worker processes (default 2)")
    parser.add_argument(
        "--crash-every", type=int, default=0, help="crash a worker every N requests (0: never)"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", help="write the results as JSON here")
    parser.add_argument(
        "--attacks",
        nargs="*",
        metavar="NAME",
        help=f"run these attacks (none named: all of {', '.join(ATTACK_NAMES)}) instead of the mix",
    )
    parser.add_argument("--attack-seconds", type=float, default=5.0, help="length of each attack [s]")
    parser.add_argument(
        "--npy", type=int, metavar="N", help="time binary batches of N configurations instead"
    )
    args = parser.parse_args(argv)
    if args.npy:
        return run_npy(args.npy, 10, args.workers)
    if args.attacks is not None:
        return run_attacks(args.attacks or ATTACK_NAMES, args.attack_seconds, args.workers, args.out)

    tmp = Path(tempfile.mkdtemp(prefix="jacserve-load-"))
    proc, url = start_server(tmp / "models.sqlite", tmp / "server.log", args.workers, args.crash_every > 0)
    try:
        with httpx.Client(base_url=url, timeout=60) as c:
            ur5 = c.post("/v1/models", json={"name": "ur5"}).json()["id"]
            planar = c.post("/v1/models", json={"name": "planar-2r"}).json()["id"]
            for _ in range(20):  # warm-up: every worker has built both models
                c.post(f"/v1/models/{ur5}/jacobian", json={"q": UR5_Q})
                c.post(f"/v1/models/{planar}/jacobian", json={"q": [0.1, 0.2]})
        mix = request_mix(ur5, planar, np.random.default_rng(args.seed))
        records: list = []
        counter, lock = [0], threading.Lock()
        start = time.monotonic()
        deadline = start + args.duration
        threads = [
            threading.Thread(
                target=client_loop,
                args=(url, mix, deadline, args.seed + k, args.crash_every, counter, lock, records),
            )
            for k in range(args.clients)
        ]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        elapsed = time.monotonic() - start
        with httpx.Client(base_url=url, timeout=30) as c:
            health = c.get("/health").json()
        alive = proc.poll() is None
    finally:
        stop_server(proc)

    latencies = [r[4] for r in records]
    by_kind = defaultdict(list)
    for kind, _, _, _, dt in records:
        by_kind[kind].append(dt)
    statuses = Counter(str(r[1]) for r in records)
    unexpected = Counter(f"{r[0]} -> {r[1]} (expected {r[2]})" for r in records if not r[3])
    result = {
        "duration_s": round(elapsed, 2),
        "clients": args.clients,
        "workers": args.workers,
        "crash_every": args.crash_every,
        "requests": len(records),
        "throughput_rps": round(len(records) / elapsed, 1),
        "latency_ms": {
            "p50": round(percentile(latencies, 50), 2),
            "p99": round(percentile(latencies, 99), 2),
        },
        "per_kind": {
            k: {"n": len(v), "p50_ms": round(percentile(v, 50), 2), "p99_ms": round(percentile(v, 99), 2)}
            for k, v in sorted(by_kind.items())
        },
        "statuses": dict(sorted(statuses.items())),
        "unexpected": dict(unexpected),
        "server_alive": alive,
        "workers_health": {
            k: health["workers"][k] for k in ("restarts", "crashes", "timeouts", "sandbox_events")
        },
        "machine": {
            "python": platform.python_version(),
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
            "numpy": np.__version__,
        },
    }
    print(
        f"{result['requests']} requests in {result['duration_s']} s from {args.clients} clients "
        f"({result['throughput_rps']} req/s), server workers {args.workers}"
    )
    print(f"latency p50 {result['latency_ms']['p50']} ms, p99 {result['latency_ms']['p99']} ms")
    print("answers by status: " + ", ".join(f"{k}: {v}" for k, v in result["statuses"].items()))
    print(f"{'kind':24} {'n':>6} {'p50 ms':>8} {'p99 ms':>8}")
    for kind, row in result["per_kind"].items():
        print(f"{kind:24} {row['n']:6d} {row['p50_ms']:8.2f} {row['p99_ms']:8.2f}")
    w = result["workers_health"]
    print(
        f"worker restarts {w['restarts']}, crashes {w['crashes']}, time-outs {w['timeouts']}, "
        f"sandbox events {len(w['sandbox_events'])}; server alive: {alive}"
    )
    print("unexpected answers: " + (", ".join(f"{k} ×{v}" for k, v in unexpected.items()) or "none"))
    if args.out:
        Path(args.out).write_text(json.dumps(result, indent=2) + "\n")
    return 0 if alive and not unexpected else 1


if __name__ == "__main__":
    raise SystemExit(main())
