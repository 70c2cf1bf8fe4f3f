"""Bound a JSON request body's shape before validation, off the event loop.

FastAPI validates a request body on the server's event loop, and pydantic's cost grows with the
number of *errors*: a 1.8 MB body ``{"q": [[""]*600]*1000}`` (600,000 strings where numbers
belong, each failing both members of a union) took seconds to reject, and every other request
waited. :class:`JsonGuardMiddleware` reads the body (already capped by the body-size limit),
parses it once (in a worker thread, but for bodies up to :data:`INLINE_BYTES`), and refuses in
one line (``422 invalid_request``), before any validation, a body that

* holds more than ``settings.max_json_elements`` values (numbers, strings, lists, objects) in all;
* nests deeper than :data:`MAX_DEPTH` (the API nests three levels: object, batch, vector);
* has an object with more than :data:`MAX_KEYS` keys;
* has a list of more than :data:`MAX_LABELS` items that are not all numbers or lists: every list
  in this API holds numbers (vectors, batches, matrices), except ``rows``, up to six labels.

Before parsing, a scan of the raw bytes at C speed refuses a body with more than
:data:`MAX_TOKENS` strings, ``null``/``true``/``false`` or objects, or more commas than values
allowed: no analysis request has that many, and a bomb of them is refused without a parse. (Not
for ``POST /v1/models``, whose URDF text may hold any words; its body is parsed and walked.)

A body that passes is handed on unchanged, so what pydantic then checks is small and well-formed
enough to be quick; its parsed value goes with it, in the scope's ``state`` under
:data:`PARSED_BODY`, so the app need not parse it again (:mod:`jacserve.service.routers.jsonbody`).
A list of numbers is counted at once (its item types found at C speed), not number by number.

Every body is inspected but an ``application/x-npy`` one (the reading of
``Content-Type`` the body cap makes, :func:`jacserve.service.middleware.is_npy`, so the two cannot
disagree: a body that gets the ``.npy`` cap is one FastAPI does not parse as JSON). Bodies that are
not JSON, or do not parse, are handed on as they are (FastAPI answers them).
"""

from __future__ import annotations

from itertools import chain

import anyio.to_thread
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from .jsonout import decode
from .middleware import is_npy, send_json_error

__all__ = [
    "MAX_DEPTH",
    "MAX_KEYS",
    "MAX_LABELS",
    "MAX_TOKENS",
    "NOT_JSON",
    "NUMERIC_BATCHES",
    "PARSED_BODY",
    "JsonGuardMiddleware",
    "inspect_body",
    "inspect_json",
    "scan_bytes",
]

#: Deepest nesting accepted (objects and lists) [levels].
MAX_DEPTH = 8
#: Most keys in one JSON object.
MAX_KEYS = 128
#: Longest list that may hold anything but numbers and lists (``rows`` labels).
MAX_LABELS = 8
#: Most strings, literals (``null``, ``true``, ``false``) and objects in one body, by the raw scan.
MAX_TOKENS = 2048

#: What :func:`inspect_body` gives for a body that is not JSON.
NOT_JSON = object()
#: The key of the parsed body in the ASGI scope's ``state`` (:attr:`starlette.requests.Request.state`).
PARSED_BODY = "jacserve.json_body"
#: The key of the ids of the parsed body's lists that the walk found to be batches of numbers
#: (lists of lists of ``int`` and ``float``): :mod:`jacserve.service.routers.fastbatch` need not
#: find their types again. The ids are those of objects the parsed body keeps alive.
NUMERIC_BATCHES = "jacserve.numeric_batches"
#: Bodies up to this size [bytes] are inspected on the event loop (a parse of a few µs costs less
#: than the hand-over to a thread); larger ones in a worker thread.
INLINE_BYTES = 8192

_NUMBERS = frozenset({int, float})  # exact types: a bool is no number here (type(True) is bool)
_NUMBERS_OR_LISTS = frozenset({int, float, list})
_LISTS = frozenset({list})


def scan_bytes(body: bytes, max_elements: int) -> str | None:
    """The raw-bytes pre-check (see the module docstring): a one-line message, or ``None``."""
    if body.count(b",") >= max_elements:
        return f"the body holds more than {max_elements} values; send smaller batches"
    # A count of a longer pattern is skipped where a byte it holds is absent (a search at memchr's
    # speed): a body of numbers has no backslash, no "u" (null, true) and no "a" (false).
    quotes = body.count(b'"') - (body.count(b'\\"') if b"\\" in body else 0)
    literals = (body.count(b"null") + body.count(b"true") if b"u" in body else 0) + (
        body.count(b"false") if b"a" in body else 0
    )
    tokens = quotes // 2 + literals + body.count(b"{")
    if tokens > MAX_TOKENS:
        return (
            f"the body holds more than {MAX_TOKENS} strings, literals or objects; the lists of this "
            "API hold numbers"
        )
    return None


def _where(path: tuple) -> str:
    return ".".join(str(p) for p in path) or "body"


def inspect_json(body: bytes, max_elements: int) -> str | None:
    """What is wrong with the shape of JSON ``body`` (a one-line message), or ``None``.

    Args:
        body: the raw request body.
        max_elements: most values in all.
    """
    return inspect_body(body, max_elements)[0]


def inspect_body(body: bytes, max_elements: int) -> tuple[str | None, object]:
    """:func:`inspect_json`'s message, and the parsed body (:data:`NOT_JSON` if it does not parse).

    The value is what ``json.loads`` gives (:func:`jacserve.service.jsonout.decode`).
    """
    return _inspect(body, max_elements)[:2]


def _inspect(body: bytes, max_elements: int) -> tuple[str | None, object, frozenset]:
    """:func:`inspect_body`'s message and value, and the ids of its lists that are batches of numbers.

    A list among those ids holds lists only, and they hold ``int`` and ``float`` items only (no
    ``bool``): the walk found their types. :data:`NUMERIC_BATCHES` keeps them for the request.
    """
    try:
        data = decode(body)  # orjson, else json.loads: the values json.loads gives
    except (ValueError, RecursionError):
        return None, NOT_JSON, frozenset()  # not JSON: FastAPI answers it
    numeric: set[int] = set()
    return _walk(data, max_elements, numeric), data, frozenset(numeric)


def _walk(data, max_elements: int, numeric: set[int] | None = None) -> str | None:
    count = 0
    stack: list[tuple[object, tuple, int]] = [(data, (), 1)]
    while stack:
        value, path, depth = stack.pop()
        count += 1
        if count > max_elements:
            return f"the body holds more than {max_elements} values; send smaller batches"
        if depth > MAX_DEPTH:
            return f"{_where(path)}: nested deeper than {MAX_DEPTH} levels"
        if isinstance(value, dict):
            if len(value) > MAX_KEYS:
                return f"{_where(path)}: an object with {len(value)} keys (at most {MAX_KEYS})"
            stack.extend((v, (*path, k), depth + 1) for k, v in value.items())
        elif isinstance(value, list):
            types = set(map(type, value))  # at C speed: one pass, no Python step per item
            if types <= _NUMBERS and depth < MAX_DEPTH and count + len(value) <= max_elements:
                # A list of numbers (a vector): its items are leaves that pass every check here, so
                # counting them at once is the walk below without a step per number.
                count += len(value)
                continue
            if types == _LISTS and depth + 1 < MAX_DEPTH:  # a batch: are its vectors all numbers?
                size = len(value) + sum(map(len, value))
                if count + size <= max_elements and set(map(type, chain.from_iterable(value))) <= _NUMBERS:
                    count += size  # the vectors and their numbers, each passing every check
                    if numeric is not None:
                        numeric.add(id(value))
                    continue
            if len(value) > MAX_LABELS and not types <= _NUMBERS_OR_LISTS:
                for i, item in enumerate(value):
                    if isinstance(item, bool) or not isinstance(item, (int, float, list)):
                        return (
                            f"{_where((*path, i))}: a list of {len(value)} items holds a "
                            f"{type(item).__name__}; lists in this API hold numbers (or lists of numbers)"
                        )
            stack.extend((v, (*path, i), depth + 1) for i, v in enumerate(value))
    return None


class JsonGuardMiddleware:
    """422 for a JSON body whose shape :func:`inspect_json` refuses (limits: ``app.state.settings``)."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        """Read and inspect a JSON body in a thread, then replay it to the app."""
        if scope["type"] != "http" or scope.get("method") not in ("POST", "PUT", "PATCH"):
            await self.app(scope, receive, send)
            return
        if is_npy(scope):  # the one body FastAPI does not read as JSON that may be large
            await self.app(scope, receive, send)
            return
        chunks, more = [], True
        while more:
            message = await receive()
            if message["type"] != "http.request":
                await self.app(scope, _replay([message], receive), send)
                return
            chunks.append(message.get("body", b""))
            more = message.get("more_body", False)
        body = b"".join(chunks)
        settings = getattr(getattr(scope.get("app"), "state", None), "settings", None)
        limit = settings.max_json_elements if settings is not None else 200_000
        problem = scan_bytes(body, limit) if scope.get("path") != "/v1/models" else None
        data, numeric = NOT_JSON, frozenset()
        if problem is None and body:
            if len(body) <= INLINE_BYTES:
                problem, data, numeric = _inspect(body, limit)
            else:
                problem, data, numeric = await anyio.to_thread.run_sync(_inspect, body, limit)
        if problem is not None:
            scope.setdefault("state", {})["error_code"] = "invalid_request"
            await send_json_error(send, 422, "invalid_request", f"invalid request: {problem}")
            return
        if data is not NOT_JSON:  # parsed once: the app reads it from here (routers.jsonbody)
            state = scope.setdefault("state", {})
            state[PARSED_BODY] = data
            if numeric:
                state[NUMERIC_BATCHES] = numeric
        await self.app(
            scope, _replay([{"type": "http.request", "body": body, "more_body": False}], receive), send
        )


def _replay(messages: list[Message], receive: Receive) -> Receive:
    async def replay() -> Message:
        if messages:
            return messages.pop(0)
        return await receive()

    return replay
