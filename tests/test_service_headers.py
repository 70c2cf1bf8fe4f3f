"""The request head on a real server (issue 24): one value per header, the Host forms, the targets.

* A single-valued header (Content-Type, Content-Length, Host, Authorization, Transfer-Encoding)
  sent twice is a JSON 400 naming it, on every route: with ``application/json`` and then
  ``application/x-npy`` FastAPI read the first, the body cap and the JSON guard the last, and the
  guard's own 1.8 MB bomb was validated on the event loop. A query parameter given twice too.
* ``Host`` must be ``name[:port]`` or ``[IPv6][:port]``: ``127.0.0.1:evil``, an empty port, user
  info, no Host at all (HTTP/1.0) are refused.
* An absolute-form target is served (its authority is the host checked), ``/v1/models/`` answers
  the listing (not a bodiless 307), ``HEAD /health`` answers (not 405).

One server with API keys on loopback; raw sockets where a client library would tidy the request.
"""

from __future__ import annotations

import asyncio
import json
import socket
import time
from types import SimpleNamespace

import pytest

from jacserve.service.middleware import HostCheckMiddleware
from test_service_support import PLANAR_2R, ServerProcess, assert_error

KEY_A = "a" * 20 + "-alice-key"
KEY_B = "b" * 20 + "-bob-key"
#: The JSON guard's example: 600,000 strings where numbers belong, 1.8 MB (under the 2 MB cap).
BOMB = json.dumps({"q": [[""] * 600] * 1000}, separators=(",", ":")).encode()


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    root = tmp_path_factory.mktemp("headers")
    keys = root / "keys.txt"
    keys.write_text(f"{KEY_A}\n{KEY_B}\n")
    with ServerProcess(root / "m.sqlite", root / "log", "--workers", "1", "--api-keys", str(keys)) as s:
        with s.client(headers={"Authorization": f"Bearer {KEY_A}"}) as c:
            s.planar = c.post("/v1/models", json={"urdf": PLANAR_2R, "frame": "link2"}).json()["id"]
        yield s


def _exchange(port: int, head: str, body: bytes = b"", limit: float = 30.0) -> tuple[int, dict | None, bytes]:
    """Send ``head`` (lines without the final blank line) and ``body``; (status, JSON or None, body bytes).

    A body waits for ``100 Continue``: a server that answers from the head alone (and closes
    without reading the body) is read before a reset could cut its answer off.
    """
    expect = "Expect: 100-continue\r\n" if body else ""
    with socket.create_connection(("127.0.0.1", port), timeout=limit) as sock:
        sock.sendall(f"{head}{expect}Connection: close\r\n\r\n".encode("latin-1"))
        data = b""
        deadline = time.monotonic() + limit
        while time.monotonic() < deadline:
            chunk = sock.recv(65536)
            if not chunk:
                break
            data += chunk
            if body and data.startswith(b"HTTP/1.1 100") and b"\r\n\r\n" in data:
                data = data.partition(b"\r\n\r\n")[2]
                sock.sendall(body)
                body = b""
    head_bytes, _, answer = data.partition(b"\r\n\r\n")
    status = int(head_bytes.split(b" ", 2)[1])
    try:
        return status, json.loads(answer), answer
    except ValueError:
        return status, None, answer


def _error(answer: tuple[int, dict | None, bytes], status: int, code: str) -> str:
    got, body, raw = answer
    assert got == status, (got, raw[:300])
    assert body is not None and set(body) == {"error"} and body["error"]["code"] == code, raw[:300]
    return body["error"]["message"]


def _post(path: str, body: bytes, *headers: str, key: str = KEY_A) -> str:
    lines = "".join(f"{h}\r\n" for h in headers)
    return (
        f"POST {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer {key}\r\n{lines}"
        f"Content-Length: {len(body)}\r\n"
    )


def _get(target: str, *headers: str, host: str | None = "127.0.0.1", version: str = "1.1") -> str:
    lines = "".join(f"{h}\r\n" for h in headers)
    host_line = f"Host: {host}\r\n" if host is not None else ""
    return f"GET {target} HTTP/{version}\r\n{host_line}Authorization: Bearer {KEY_A}\r\n{lines}"


# -- item 2: one value per header ------------------------------------------------------------------


def test_the_bomb_with_one_content_type_is_refused_by_the_guard(server):
    path = f"/v1/models/{server.planar}/jacobian"
    message = _error(
        _exchange(server.port, _post(path, BOMB, "Content-Type: application/json"), BOMB),
        422,
        "invalid_request",
    )
    assert "values" in message


@pytest.mark.parametrize(
    "first, second",
    [
        ("Content-Type: application/json", "Content-Type: application/x-npy"),
        ("Content-Type: application/x-npy", "Content-Type: application/json"),
        ("Content-Type: application/json", "content-type: application/x-npy"),  # letter case
        ("Content-Type: application/json", "CONTENT-TYPE: application/json"),  # the same value
    ],
)
def test_two_content_types_are_refused_naming_the_header(server, first, second):
    path = f"/v1/models/{server.planar}/jacobian"
    answer = _exchange(server.port, _post(path, BOMB, first, second), BOMB)
    message = _error(answer, 400, "duplicate_header")
    assert "2 Content-Type headers" in message
    with server.client() as c:  # and the loop is free: health answers
        assert c.get("/health").status_code == 200


@pytest.mark.parametrize(
    "method, route",
    [("GET", "/v1/models"), ("POST", "/v1/transforms"), ("POST", "/jacobians"), ("GET", "/health")],
)
def test_a_duplicate_header_is_refused_on_every_route(server, method, route):
    route = f"/v1/models/{server.planar}{route}" if route == "/jacobians" else route
    ctypes = ("Content-Type: application/x-npy", "Content-Type: application/json")
    head = _post(route, b"{}", *ctypes) if method == "POST" else _get(route, *ctypes)
    body = b"{}" if method == "POST" else b""
    assert "Content-Type" in _error(_exchange(server.port, head, body), 400, "duplicate_header")


@pytest.mark.parametrize("keys", [(KEY_A, KEY_B), (KEY_A, "c" * 30), ("c" * 30, KEY_A)])
def test_two_authorization_headers_are_refused_whichever_is_valid(server, keys):
    head = (
        "GET /v1/models HTTP/1.1\r\nHost: 127.0.0.1\r\n"
        f"Authorization: Bearer {keys[0]}\r\nauthorization: Bearer {keys[1]}\r\n"
    )
    assert "Authorization" in _error(_exchange(server.port, head), 400, "duplicate_header")
    with server.client(headers={"Authorization": f"Bearer {keys[0]}"}) as c:  # one key: as before
        assert c.get("/v1/models").status_code == (200 if keys[0] != "c" * 30 else 401)


@pytest.mark.parametrize(
    "target",
    ["/jacobians?form=screw&form=body", "/jacobians?form=screw&fo%72m=body", "?limit=1&limit=2"],
)
def test_a_query_parameter_given_twice_is_refused(server, target):
    route = f"/v1/models/{server.planar}{target}" if target.startswith("/") else f"/v1/models{target}"
    head = _post(route, b"x", "Content-Type: application/x-npy") if "jacobians" in target else _get(route)
    body = b"x" if "jacobians" in target else b""
    assert "2 times" in _error(_exchange(server.port, head, body), 400, "duplicate_parameter")


# -- item 6: the Host forms ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "host",
    [
        "127.0.0.1:evil",
        "127.0.0.1:",
        ":8000",
        "[::1]:x",
        "::1",
        "a@127.0.0.1",
        "127.0.0.1:99999",
        "127.0.0.1:0",
        "localhost..",
        "127.0.0.1:8000:8000",
        "[fe80::1%25lo]",
        "127.0.0.1 evil",
    ],
)
def test_a_malformed_host_is_refused(server, host):
    assert _exchange(server.port, _get("/health", host=host))[0] == 400
    _error(_exchange(server.port, _get("/v1/models", host=host)), 400, "invalid_host")


def test_a_request_without_host_is_refused(server):
    message = _error(_exchange(server.port, _get("/health", host=None, version="1.0")), 400, "invalid_host")
    assert "no Host" in message


@pytest.mark.parametrize(
    "host", ["127.0.0.1", "localhost:8000", "LOCALHOST", "localhost.", "[::1]:80", "[0:0::1]"]
)
def test_the_allowed_hosts_in_their_valid_forms_are_served(server, host):
    assert _exchange(server.port, _get("/v1/models", host=host))[0] == 200


def test_parse_host_reads_the_name_of_each_form():
    from jacserve.service.middleware import parse_host  # new in issue 24: the rest runs on older trees

    assert parse_host(b"Example.ORG:8000") == "example.org"
    assert parse_host(b"example.org.") == "example.org"
    assert parse_host(b"[0:0:0:0:0:0:0:1]:65535") == "::1"
    assert parse_host(b"my_service") == "my_service"
    assert parse_host(b"[::1]") == "::1"
    for bad in (b"127.0.0.1:evil", b"127.0.0.1:", b"[::1", b"[::1]:", b"[::g]", b"", b"h\xe9", b"a b"):
        assert parse_host(bad) is None, bad


def _through_host_check(allowed: str, headers: list) -> tuple[bool, list]:
    """Run :class:`HostCheckMiddleware` on a bare ASGI scope: (whether the app was called, sent messages)."""
    called, sent = [], []

    async def app(scope, receive, send):
        called.append(True)

    async def send(message):
        sent.append(message)

    async def receive():
        return {"type": "http.request", "body": b""}

    scope = {
        "type": "http",
        "headers": headers,
        "server": ("127.0.0.1", 8000),
        "app": SimpleNamespace(state=SimpleNamespace(settings=SimpleNamespace(allowed_hosts=allowed))),
    }
    asyncio.run(HostCheckMiddleware(app)(scope, receive, send))
    return bool(called), sent


def test_any_host_allowed_still_refuses_a_malformed_one_and_takes_none():
    assert _through_host_check("*", [])[0]  # HTTP/1.0 without Host: nothing to check against
    assert _through_host_check("*", [(b"host", b"anything.example:1")])[0]
    called, sent = _through_host_check("*", [(b"host", b"x:evil")])
    assert not called and sent[0]["status"] == 400
    called, sent = _through_host_check("", [])
    assert not called and sent[0]["status"] == 400


# -- item 8: absolute-form targets, trailing slashes, HEAD -----------------------------------------


def test_an_absolute_form_target_is_served_as_its_path(server):
    path = f"/v1/models/{server.planar}/jacobian"
    body = b'{"q": [0.3, 0.4]}'
    origin = _exchange(server.port, _post(path, body, "Content-Type: application/json"), body)
    absolute = _post(f"http://127.0.0.1:{server.port}{path}", body, "Content-Type: application/json")
    answer = _exchange(server.port, absolute, body)
    assert origin[0] == answer[0] == 200 and answer[1] == origin[1]
    assert _exchange(server.port, _get(f"HTTP://localhost:{server.port}/v1/models?limit=1"))[0] == 200


def test_an_absolute_form_authority_is_the_host_checked(server):
    # RFC 9112 3.2.2: the target's authority is the host, the Host header is ignored.
    foreign = _get(f"http://evil.example:{server.port}/v1/models")
    assert "evil.example" in _error(_exchange(server.port, foreign), 400, "invalid_host")
    served = _get(f"http://127.0.0.1:{server.port}/v1/models", host="evil.example")
    assert _exchange(server.port, served)[0] == 200
    _error(_exchange(server.port, _get(f"http://a@127.0.0.1:{server.port}/v1/models")), 400, "invalid_host")
    _error(_exchange(server.port, _get("http:///v1/models")), 400, "invalid_host")


def test_a_trailing_slash_answers_the_route_in_json(server):
    with server.client(headers={"Authorization": f"Bearer {KEY_A}"}, follow_redirects=False) as c:
        listing = c.get("/v1/models")
        slashed = c.get("/v1/models/")
        assert slashed.status_code == 200 and slashed.json() == listing.json()
        assert c.get(f"/v1/models/{server.planar}/").json()["id"] == server.planar
        answer = c.post(f"/v1/models/{server.planar}/jacobian/", json={"q": [0.3, 0.4]})
        assert answer.json() == c.post(f"/v1/models/{server.planar}/jacobian", json={"q": [0.3, 0.4]}).json()
        assert_error(c.get("/v1//models"), 404, "not_found")


def test_head_health_answers_get_s_status_without_a_body(server):
    with server.client() as c:
        head, get = c.head("/health"), c.get("/health")
    assert head.status_code == get.status_code == 200
    assert head.content == b"" and head.headers["content-type"] == "application/json"
