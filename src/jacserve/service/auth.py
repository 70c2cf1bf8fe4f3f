"""Access control: API keys (``--api-keys FILE``), model ownership and per-key request limits.

With ``--api-keys FILE`` (one key per line; blank lines and lines starting with ``#`` are
ignored; a key is 16 or more visible ASCII characters, e.g. ``openssl rand -hex 32``) every
request must carry ``Authorization: Bearer KEY``; without it, or with a key not in the file, the
answer is ``401 unauthorized`` (JSON, ``WWW-Authenticate: Bearer``). ``GET /health`` alone also
answers without a key (for load-balancer probes), and then ``request.state.key_holder`` is false,
so it shows no internals.

The presented key is compared with every configured key in constant time: each key is kept only
as its SHA-256 digest and the digests are compared with :func:`hmac.compare_digest`, all of them,
with no early exit. A request's *owner* is a hash of its key (:func:`owner_of_key`, never the
key itself), stored with each model it uploads: another key's models are 404 to it
(:class:`jacserve.service.store.OwnedStore`). Per-key quotas: models and stored bytes (in the
store, atomically; 429 ``quota_exceeded``), and requests in flight on this server
(``key_max_concurrent``; 429 ``too_many_requests`` with ``Retry-After: 1``). Without
``--api-keys`` the service is open and every model belongs to the owner ``""``.
"""

from __future__ import annotations

import hashlib
import hmac
import json
from pathlib import Path

from starlette.types import ASGIApp, Receive, Scope, Send

__all__ = ["MIN_KEY_CHARS", "ApiKeyMiddleware", "ApiKeys", "AuthConfigError", "load_api_keys", "owner_of_key"]

#: Shortest key accepted in the keys file [characters].
MIN_KEY_CHARS = 16
#: Paths answered without a key (anonymously: ``key_holder`` false).
_OPEN_PATHS = ("/health",)


class AuthConfigError(Exception):
    """The API-keys file cannot be used (a one-line start-up error)."""

    def __init__(self, message: str) -> None:
        super().__init__(" ".join(str(message).split()))


def owner_of_key(key: str) -> str:
    """The owner id stored for a key: a SHA-256 of it (64 hex digits; the key is never stored)."""
    return hashlib.sha256(b"jacserve-owner/1\0" + key.encode()).hexdigest()


def _digest(key: bytes) -> bytes:
    return hashlib.sha256(key).digest()


class ApiKeys:
    """The configured keys, as digests; :meth:`owner` matches a presented key in constant time."""

    def __init__(self, keys: list[str]) -> None:
        self._entries = [(_digest(k.encode()), owner_of_key(k)) for k in dict.fromkeys(keys)]

    def __len__(self) -> int:
        return len(self._entries)

    def owner(self, presented: bytes) -> str | None:
        """The owner id of ``presented`` if it is a configured key, else ``None``."""
        digest = _digest(presented)
        found = None
        for known, owner in self._entries:  # every entry, no early exit
            if hmac.compare_digest(digest, known):
                found = owner
        return found


def load_api_keys(path: str | Path) -> ApiKeys:
    """Read a keys file: one key per line, blank and ``#`` lines ignored.

    Raises:
        AuthConfigError: the file cannot be read, holds no key, or a key is malformed (the
            message names the line, never the key).
    """
    path = Path(path).expanduser()
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else type(exc).__name__
        raise AuthConfigError(f"--api-keys {path}: cannot read the file ({reason})") from None
    keys = []
    for number, line in enumerate(text.splitlines(), start=1):
        key = line.strip()
        if not key or key.startswith("#"):
            continue
        if not (key.isascii() and key.isprintable()) or any(c.isspace() for c in key):
            raise AuthConfigError(
                f"--api-keys {path}: line {number} is not a key (keys are visible ASCII, no spaces)"
            )
        if len(key) < MIN_KEY_CHARS:
            raise AuthConfigError(
                f"--api-keys {path}: the key on line {number} has {len(key)} characters; "
                f"at least {MIN_KEY_CHARS} (e.g. openssl rand -hex 32)"
            )
        keys.append(key)
    if not keys:
        raise AuthConfigError(f"--api-keys {path}: the file holds no key (one per line; # starts a comment)")
    return ApiKeys(keys)


async def _refuse(scope: Scope, send: Send, status: int, code: str, message: str, headers: list) -> None:
    scope.setdefault("state", {})["error_code"] = code
    body = json.dumps({"error": {"code": code, "message": message}}).encode()
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [
                (b"content-type", b"application/json"),
                (b"content-length", str(len(body)).encode()),
                *headers,
            ],
        }
    )
    await send({"type": "http.response.body", "body": body})


class ApiKeyMiddleware:
    """401 without a valid key, 429 past the key's requests in flight; notes the owner in the scope.

    Reads ``app.state.api_keys`` (an :class:`ApiKeys`, or ``None``: open service) and
    ``app.state.settings.key_max_concurrent``, both set by the app's lifespan.
    """

    def __init__(self, app: ASGIApp) -> None:
        self.app = app
        self._in_flight: dict[str, int] = {}  # owner -> requests in flight (event loop only)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        """Authenticate, count the request against its key, pass it on."""
        state = getattr(scope.get("app"), "state", None)
        keys: ApiKeys | None = getattr(state, "api_keys", None)
        if scope["type"] != "http" or keys is None:
            await self.app(scope, receive, send)
            return
        presented = _bearer(scope)
        owner = keys.owner(presented) if presented is not None else None
        if owner is None:
            if presented is None and scope.get("path") in _OPEN_PATHS:
                await self.app(scope, receive, send)
                return
            message = (
                "this server needs an API key: send Authorization: Bearer KEY"
                if presented is None
                else "the API key is not valid on this server"
            )
            await _refuse(scope, send, 401, "unauthorized", message, [(b"www-authenticate", b"Bearer")])
            return
        request_state = scope.setdefault("state", {})
        request_state["owner"] = owner
        request_state["key_holder"] = True
        limit = state.settings.key_max_concurrent
        if self._in_flight.get(owner, 0) >= limit:
            await _refuse(
                scope,
                send,
                429,
                "too_many_requests",
                f"this API key already has {limit} requests in flight (its limit); "
                "retry when one is answered",
                [(b"retry-after", b"1")],
            )
            return
        self._in_flight[owner] = self._in_flight.get(owner, 0) + 1
        try:
            await self.app(scope, receive, send)
        finally:
            left = self._in_flight[owner] - 1
            if left:
                self._in_flight[owner] = left
            else:
                del self._in_flight[owner]


def _bearer(scope: Scope) -> bytes | None:
    """The key of an ``Authorization: Bearer KEY`` header, or ``None``.

    Two ``Authorization`` headers are no key (``b""``: 401), whichever of them is valid; the request
    layer refuses them before this (400 ``duplicate_header``).
    """
    values = [value for name, value in scope.get("headers", ()) if name == b"authorization"]
    if not values:
        return None
    scheme, _, token = values[0].strip().partition(b" ")
    if len(values) == 1 and scheme.lower() == b"bearer" and token.strip():
        return token.strip()
    return b""  # present but not one bearer token: a wrong key, not an anonymous request
