"""ASGI middleware: the request head, the ``Host`` check, the request-body cap and the JSON access log.

:class:`RequestHeadMiddleware` makes every layer read one value per header and one path:

* a request that carries a single-valued header (:data:`SINGLE_VALUED`: ``Host``,
  ``Content-Type``, ``Content-Length``, ``Authorization``, ``Transfer-Encoding``) more than once,
  in any letter case, is answered ``400 duplicate_header`` naming it. Layers that read the first
  copy (FastAPI's body parsing) and layers that read the last would otherwise disagree: with
  ``application/json`` and then ``application/x-npy`` the body cap was the ``.npy`` one and the
  JSON guard stood aside, while FastAPI validated the body as JSON on the event loop;
* a query parameter given twice (``?form=screw&form=body``) is ``400 duplicate_parameter``: each
  parameter of this API takes one value, and a proxy that reads the first would disagree with
  FastAPI, which reads the last;
* an absolute-form target (``POST http://host:8000/v1/...``, RFC 9112 section 3.2.2) is served as
  its path, and its authority replaces the ``Host`` header (the check below reads it);
* a path with trailing slashes (``/v1/models/``) is served as the path without them, so every
  route answers in the JSON shape instead of a bodiless redirect that a client must follow (and a
  ``POST`` would send its body twice); the answers' links are absolute paths, which a trailing
  slash does not change.

:class:`HostCheckMiddleware` answers ``400 invalid_host`` to a request whose ``Host`` header is
not an allowed name (``settings.allowed_hosts``; by default the address the connection came in on,
``localhost``, ``127.0.0.1`` and ``::1``): a page on another site that rebinds its DNS name to this
server's address (DNS rebinding) still sends its own name as ``Host``, and is refused. The header
must be ``name[:port]`` or ``[IPv6][:port]`` (:func:`parse_host`; a port is 1-65535, a name one
trailing dot at most, no user info); anything else is refused even with ``--allowed-hosts '*'``
(RFC 9112 section 3.2: an invalid ``Host`` is a 400), and so is a request with no ``Host`` at all
(HTTP/1.0) unless any host is allowed.

:class:`BodyLimitMiddleware` refuses a body over ``settings.max_body_bytes`` before it is read: at
once when ``Content-Length`` says so (nothing of the body is read), else while it streams (chunked
bodies are counted and cut off at the cap). Either way the answer is ``413 request_too_large`` in
the service's JSON error shape. Starlette's own body limit answers in plain text, hence this one.

:class:`AccessLogMiddleware` writes one JSON line per request to the ``jacserve.access`` logger
(:mod:`jacserve.service.server` sends it to stderr): time, request id, client, method, path,
status, error code, body bytes in and out, duration [ms]. The request id is the client's
``X-Request-ID`` when it is a short token, else a fresh one; it is echoed in the response.
"""

from __future__ import annotations

import ipaddress
import json
import logging
import re
import time
import uuid
from collections import Counter
from urllib.parse import parse_qsl, unquote

from starlette.exceptions import HTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from .fairness import current_client

__all__ = [
    "SINGLE_VALUED",
    "AccessLogMiddleware",
    "BodyLimitMiddleware",
    "HostCheckMiddleware",
    "RequestHeadMiddleware",
    "header",
    "is_npy",
    "parse_host",
    "send_json_error",
]

access_log = logging.getLogger("jacserve.access")
_REQUEST_ID = re.compile(r"^[A-Za-z0-9._-]{1,64}$")


class _TooLarge(HTTPException):
    def __init__(self, limit: int) -> None:
        super().__init__(413, f"the request body is over the {limit}-byte limit")


async def _send_json(send: Send, status: int, body: dict) -> None:
    data = json.dumps(body).encode()
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [
                (b"content-type", b"application/json"),
                (b"content-length", str(len(data)).encode()),
                (b"connection", b"close"),
            ],
        }
    )
    await send({"type": "http.response.body", "body": data})


async def send_json_error(send: Send, status: int, code: str, message: str) -> None:
    """Answer the service's JSON error ``{"error": {"code", "message"}}`` and close the connection."""
    await _send_json(send, status, {"error": {"code": code, "message": message}})


#: Headers a request may carry once (lower case): each holds one value that some layer acts on.
SINGLE_VALUED = (b"host", b"content-type", b"content-length", b"authorization", b"transfer-encoding")
_NPY = b"application/x-npy"


def header(scope: Scope, name: bytes) -> bytes | None:
    """The first value of header ``name`` (lower case) in ``scope``, or ``None``."""
    for key, value in scope.get("headers", ()):
        if key == name:
            return value
    return None


def is_npy(scope: Scope) -> bool:
    """Whether the request's ``Content-Type`` is ``application/x-npy`` (parameters and case aside).

    The one reading of the media type for the body cap (the ``.npy`` cap) and the JSON guard
    (every other body): with duplicates refused, FastAPI reads the same header.
    """
    ctype = header(scope, b"content-type") or b""
    return ctype.split(b";")[0].strip().lower() == _NPY


_HOST = re.compile(r"(?:\[([0-9A-Fa-f:.]+)\]|((?:[A-Za-z0-9_-]+\.)*[A-Za-z0-9_-]+\.?))(?::([0-9]{1,5}))?")


def _canonical(name: str) -> str:
    """A host name as compared: lower case, no trailing dot, an IPv6 address compressed."""
    name = name.strip().lower().strip("[]").removesuffix(".")
    if ":" in name:
        try:
            return ipaddress.IPv6Address(name).compressed
        except ValueError:
            return name
    return name


def parse_host(value: bytes) -> str | None:
    """The host name of a ``Host`` value (:func:`_canonical`), or ``None`` if it is malformed.

    ``example.org:8000`` gives ``example.org``, ``[::1]:8000`` gives ``::1``; ``127.0.0.1:evil``,
    ``127.0.0.1:``, ``:8000``, ``[::1]:x``, a bare ``::1``, ``a@127.0.0.1``, a port over 65535 or
    ``0``, spaces and non-ASCII are malformed.
    """
    match = _HOST.fullmatch(value.decode("latin-1"))
    if match is None:
        return None
    v6, name, port = match.groups()
    if port is not None and not 0 < int(port) <= 65535:
        return None
    if v6 is not None:
        try:
            ipaddress.IPv6Address(v6)
        except ValueError:
            return None
        return _canonical(v6)
    return _canonical(name)


async def _refuse(scope: Scope, send: Send, status: int, code: str, message: str) -> None:
    scope.setdefault("state", {})["error_code"] = code
    await send_json_error(send, status, code, message)


_ABSOLUTE = re.compile(rb"(?i)https?://([^/]*)(.*)")


class RequestHeadMiddleware:
    """One value per single-valued header, absolute-form targets, trailing slashes (module docstring)."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        """Refuse a duplicate header; serve an absolute-form target or a trailing slash as its path."""
        if scope["type"] == "http":
            problem = self._duplicate(scope) or self._repeated_parameter(scope) or self._origin_form(scope)
            if problem is not None:
                await _refuse(scope, send, 400, *problem)
                return
            path = scope.get("path", "")
            if len(path) > 1 and path.endswith("/"):
                scope["path"] = path.rstrip("/") or "/"
                scope["raw_path"] = scope.get("raw_path", b"").rstrip(b"/") or b"/"
        await self.app(scope, receive, send)

    @staticmethod
    def _duplicate(scope: Scope) -> tuple[str, str] | None:
        counts: dict[bytes, int] = {}
        for name, _ in scope.get("headers", ()):
            if name in SINGLE_VALUED:
                counts[name] = counts.get(name, 0) + 1
        for name, count in counts.items():
            if count > 1:
                shown = name.decode().title()  # Content-Type
                return (
                    "duplicate_header",
                    f"the request carries {count} {shown} headers; send each of Host, Content-Type, "
                    "Content-Length, Authorization and Transfer-Encoding at most once",
                )
        return None

    @staticmethod
    def _repeated_parameter(scope: Scope) -> tuple[str, str] | None:
        """A query parameter given twice (every parameter of this API holds one value)."""
        query = scope.get("query_string", b"").decode("latin-1")
        counts = Counter(name for name, _ in parse_qsl(query, keep_blank_values=True))
        for name, count in counts.items():
            if count > 1:
                return (
                    "duplicate_parameter",
                    f"the query gives {name[:64]!r} {count} times; every parameter takes one value",
                )
        return None

    @staticmethod
    def _origin_form(scope: Scope) -> tuple[str, str] | None:
        """Turn an absolute-form target into its path, its authority into the ``Host`` header."""
        raw = scope.get("raw_path") or scope.get("path", "").encode("latin-1")
        match = _ABSOLUTE.fullmatch(raw) if not raw.startswith(b"/") else None
        if match is None:
            return None
        authority, rest = match.groups()
        if parse_host(authority) is None:
            shown = authority.decode("latin-1")[:100]
            return "invalid_host", f"the request target's host {shown!r} is not host[:port]"
        # RFC 9112 section 3.2.2: the target's authority is the host; any Host header is ignored.
        scope["headers"] = [(k, v) for k, v in scope.get("headers", ()) if k != b"host"]
        scope["headers"].append((b"host", authority))
        scope["raw_path"] = rest or b"/"
        scope["path"] = unquote(scope["raw_path"].decode("latin-1"))
        return None


_LOCAL_NAMES = ("localhost", "127.0.0.1", "::1")


class HostCheckMiddleware:
    """400 for a ``Host`` header that is malformed, absent or none of the allowed hosts (module docstring)."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    @staticmethod
    def allowed(scope: Scope) -> set[str] | None:
        """The allowed host names for this connection (``None``: any)."""
        settings = getattr(getattr(scope.get("app"), "state", None), "settings", None)
        given = (getattr(settings, "allowed_hosts", "") or "").strip()
        if given == "*":
            return None
        if given:
            return {_canonical(h) for h in given.split(",") if h.strip()}
        server = scope.get("server")
        return {*_LOCAL_NAMES, *([_canonical(str(server[0]))] if server else [])}

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        """Refuse a malformed, missing or foreign ``Host``; pass everything else on."""
        if scope["type"] == "http":
            problem = self._problem(scope)
            if problem is not None:
                await _refuse(scope, send, 400, "invalid_host", problem)
                return
        await self.app(scope, receive, send)

    def _problem(self, scope: Scope) -> str | None:
        allowed = self.allowed(scope)
        host = header(scope, b"host")
        names = f"allowed: {', '.join(sorted(allowed))} (the server's --allowed-hosts)" if allowed else ""
        if host is None:
            return None if allowed is None else f"the request has no Host header; send one ({names})"
        shown = host.decode("latin-1")[:100]
        name = parse_host(host)
        if name is None:
            return f"Host {shown!r} is not host[:port] or [IPv6][:port] (a port is 1-65535)"
        if allowed is not None and name not in allowed:
            return f"Host {shown!r} is not served here; {names}"
        return None


class BodyLimitMiddleware:
    """413 for a request body over the limit (``scope["app"].state.settings.max_body_bytes``)."""

    def __init__(self, app: ASGIApp, max_bytes: int | None = None) -> None:
        self.app = app
        self.max_bytes = max_bytes

    def _limit(self, scope: Scope) -> int:
        if self.max_bytes is not None:
            return self.max_bytes
        settings = getattr(getattr(scope.get("app"), "state", None), "settings", None)
        if settings is None:
            return 2_000_000
        if is_npy(scope):  # binary batches
            return settings.max_npy_body_bytes
        return settings.max_body_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        """Answer 413 at once for a declared oversize body, else count the body as it streams."""
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        limit = self._limit(scope)
        error = {
            "error": {
                "code": "request_too_large",
                "message": f"the request body is over the {limit}-byte limit",
            }
        }
        for name, value in scope.get("headers", ()):
            if name == b"content-length":
                try:
                    declared = int(value)
                except ValueError:
                    declared = -1
                if declared > limit:
                    scope.setdefault("state", {})["error_code"] = "request_too_large"
                    await _send_json(send, 413, error)
                    return
        received = 0
        started = False

        async def limited_receive() -> Message:
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > limit:
                    raise _TooLarge(limit)
            return message

        async def tracking_send(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, limited_receive, tracking_send)
        except _TooLarge:
            if started:
                raise
            scope.setdefault("state", {})["error_code"] = "request_too_large"
            await _send_json(send, 413, error)


class AccessLogMiddleware:
    """One JSON line per HTTP request on the ``jacserve.access`` logger."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        """Pass the request on and log it when it is answered (or fails)."""
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        start = time.perf_counter()
        client = scope.get("client")
        current_client.set(client[0] if client else None)  # the pool's per-client shares read it
        given = (header(scope, b"x-request-id") or b"").decode("latin-1")
        request_id = given if _REQUEST_ID.match(given) else uuid.uuid4().hex[:16]
        status = 500
        bytes_in = bytes_out = 0

        async def counting_receive() -> Message:
            nonlocal bytes_in
            message = await receive()
            if message["type"] == "http.request":
                bytes_in += len(message.get("body", b""))
            return message

        async def logging_send(message: Message) -> None:
            nonlocal status, bytes_out
            if message["type"] == "http.response.start":
                status = message["status"]
                message = dict(message)
                message["headers"] = [*message.get("headers", []), (b"x-request-id", request_id.encode())]
            elif message["type"] == "http.response.body":
                bytes_out += len(message.get("body", b""))
            await send(message)

        try:
            await self.app(scope, counting_receive, logging_send)
        finally:
            record = {
                "ts": time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime()) + "Z",
                "event": "request",
                "request_id": request_id,
                "client": f"{client[0]}:{client[1]}" if client else None,
                "method": scope.get("method"),
                "path": scope.get("path"),
                "status": status,
                "error_code": scope.get("state", {}).get("error_code"),
                "bytes_in": bytes_in,
                "bytes_out": bytes_out,
                "duration_ms": round((time.perf_counter() - start) * 1000.0, 3),
            }
            access_log.info(json.dumps(record))
