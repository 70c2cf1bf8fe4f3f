"""ASGI middleware: the ``Host`` check, the request-body cap and the JSON access log.

:class:`HostCheckMiddleware` answers ``400 invalid_host`` to a request whose ``Host`` header is
not an allowed name (``settings.allowed_hosts``; by default the address the connection came in on,
``localhost``, ``127.0.0.1`` and ``::1``): a page on another site that rebinds its DNS name to this
server's address (DNS rebinding) still sends its own name as ``Host``, and is refused.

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

import json
import logging
import re
import time
import uuid

from starlette.exceptions import HTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from .fairness import current_client

__all__ = ["AccessLogMiddleware", "BodyLimitMiddleware", "HostCheckMiddleware", "send_json_error"]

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


_LOCAL_NAMES = ("localhost", "127.0.0.1", "::1")


def _host_name(value: bytes) -> str:
    """``example.org`` from ``example.org:8000``, ``::1`` from ``[::1]:8000``; lower case."""
    text = value.decode("latin-1").strip().lower()
    if text.startswith("["):
        return text[1 : text.find("]")] if "]" in text else text
    return text.rsplit(":", 1)[0] if text.count(":") == 1 else text


class HostCheckMiddleware:
    """400 for a ``Host`` header that names none of the allowed hosts (see the module docstring)."""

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
            return {h.strip().lower().strip("[]") for h in given.split(",") if h.strip()}
        server = scope.get("server")
        return {*_LOCAL_NAMES, *([str(server[0]).lower()] if server else [])}

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        """Refuse a foreign ``Host``; pass everything else on."""
        if scope["type"] == "http":
            allowed = self.allowed(scope)
            host = dict(scope.get("headers", ())).get(b"host")
            if allowed is not None and host is not None and _host_name(host) not in allowed:
                scope.setdefault("state", {})["error_code"] = "invalid_host"
                shown = host.decode("latin-1")[:100]
                await send_json_error(
                    send,
                    400,
                    "invalid_host",
                    f"Host {shown!r} is not served here; allowed: {', '.join(sorted(allowed))} "
                    "(the server's --allowed-hosts)",
                )
                return
        await self.app(scope, receive, send)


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
        ctype = dict(scope.get("headers", ())).get(b"content-type", b"")
        if ctype.split(b";")[0].strip().lower() == b"application/x-npy":  # binary batches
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
        headers = dict(scope.get("headers", ()))
        given = headers.get(b"x-request-id", b"").decode("latin-1")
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
