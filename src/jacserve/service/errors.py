"""Every error the service answers, in one shape: ``{"error": {"code", "message"}}``.

The one place where exceptions become HTTP answers (each front end formats user errors in one place):

* :class:`jacserve.core.errors.JacserveError` subclasses carry a ``code``; :data:`STATUS` maps it
  to the HTTP status (422 for a bad URDF, frame, configuration or input; 404 for an unknown
  model), and the error's ``field`` (the argument it is about) is answered as ``error.field``;
* :class:`ServiceError` subclasses are the service's own: worker crashed (503), pool busy (503),
  time limit (422), store full (409); a body over the size cap is answered 413
  ``request_too_large`` by :mod:`jacserve.service.middleware`, before any of this runs;
* :class:`jacserve.service.store.StoreError` subclasses carry their own ``code`` and status: store
  full (409), a key's quota (429, ``Retry-After``), a model over the per-model caps (422), the
  database unreachable or damaged (503 ``store_unavailable`` / ``store_corrupt``). Those two say
  only that the store is down or damaged: where the database is (its URL, a socket or file path)
  and what failed go to the server log, never to a client (:data:`STORE_DOWN`); the same failure
  repeated is logged once per 10 s, with the count of those not logged;
* request validation errors (pydantic) are ``422 invalid_request``, with ``details`` listing each
  problem's location and message (never the input, which may be megabytes);
* routing errors (unknown path 404, wrong method 405) keep their status; a body FastAPI cannot
  decode (400, e.g. not UTF-8) is a ``422 invalid_request`` like malformed JSON;
* anything else is ``500 internal_error`` with no traceback in the body.

The error code is also put in ``request.state.error_code`` for the access log.
"""

from __future__ import annotations

import logging
import math
import threading
import time

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from ..core.errors import JacserveError
from .codes import STATUS, status_of
from .store import QuotaExceededError, StoredTooLargeError, StoreError
from .store import StoreFullError as _StoreFull

__all__ = [
    "STATUS",
    "STORE_DOWN",
    "BusyError",
    "ServiceError",
    "StoreFullError",
    "TimeLimitError",
    "WorkerCrashedError",
    "error_response",
    "install_error_handlers",
    "status_of",
]

log = logging.getLogger("jacserve.service")

#: The answer to a store failure whose text names where the database is (503): code -> message.
STORE_DOWN = {
    "store_unavailable": "the model store is unavailable just now; try again shortly",
    "store_corrupt": "the model store could not read this data: it is damaged; the server's operator "
    "has the details in the server log",
}
_STORE_SAFE = (_StoreFull, QuotaExceededError, StoredTooLargeError)  # their text names no location
_STORE_LOG_EVERY_S = 10.0  # one failure's details logged at most this often [s], the repeats counted


class _StoreFailureLog:
    """Logs a store failure's details (where the database is, what failed) for the operator.

    The same failure repeated (a damaged row asked for in a loop) is one line per
    :data:`_STORE_LOG_EVERY_S`, which says how many were not logged since the last. Thread-safe.
    """

    def __init__(self) -> None:
        self._logged: dict[str, list] = {}  # the failure's text -> [when logged, repeats since]
        self._lock = threading.Lock()

    def __call__(self, request: Request, exc: StoreError) -> None:
        text = f"{exc.code}: {exc}"
        now = time.monotonic()
        with self._lock:
            last, repeats = self._logged.get(text, (-math.inf, 0))
            if now - last < _STORE_LOG_EVERY_S:
                self._logged[text][1] += 1
                return
            if len(self._logged) >= 1000:  # many distinct failures: forget the old ones
                self._logged.clear()
            self._logged[text] = [now, 0]
        more = f" (and {repeats} more like it in the last {now - last:.0f} s)" if repeats else ""
        log.warning("store failure on %s %s: %s%s", request.method, request.url.path, text, more)


_HTTP_CODES = {
    400: "bad_request",
    404: "not_found",
    405: "method_not_allowed",
    406: "not_acceptable",
    413: "request_too_large",
    415: "unsupported_media_type",
}


class ServiceError(Exception):
    """A service-level failure with its ``code`` and HTTP ``status``."""

    code = "service_error"
    status = 503

    def __init__(self, message: str, headers: dict[str, str] | None = None) -> None:
        super().__init__(" ".join(str(message).split()))
        self.headers = headers


class WorkerCrashedError(ServiceError):
    """The worker process handling the request died; it has been replaced."""

    code = "worker_crashed"
    status = 503


class BusyError(ServiceError):
    """No worker became free within the queue timeout."""

    code = "busy"
    status = 503


class TimeLimitError(ServiceError):
    """The request ran past the per-request time limit; its worker was killed and replaced."""

    code = "time_limit_exceeded"
    status = 422


class StoreFullError(ServiceError):
    """The model store holds as many models as it may."""

    code = "store_full"
    status = 409


def error_response(
    request: Request | None, status: int, code: str, message: str, headers: dict | None = None, **extra
) -> JSONResponse:
    """The JSON error answer; notes ``code`` for the access log."""
    if request is not None:
        request.state.error_code = code
    return JSONResponse(
        {"error": {"code": code, "message": message, **extra}}, status_code=status, headers=headers
    )


def _location(loc) -> str:
    """``q.0`` from pydantic's ``("body", "q", "list[constrained-float]", 0)``: union-member tags dropped."""
    parts = [str(p) for p in loc[1:] if not (isinstance(p, str) and ("[" in p or "-" in p))]
    return ".".join(parts) or str(loc[0] if loc else "body")


def _summary(details: list[dict]) -> str:
    """One line: each location once, with its first message."""
    seen: dict[str, str] = {}
    for d in details:
        seen.setdefault(_location(d["loc"]), d["msg"])
    shown = "; ".join(f"{loc}: {msg}" for loc, msg in list(seen.items())[:5])
    more = f" (and {len(seen) - 5} more)" if len(seen) > 5 else ""
    return f"invalid request: {shown}{more}"


def install_error_handlers(app: FastAPI) -> None:
    """Register the handlers above on ``app``."""
    store_failure = _StoreFailureLog()

    @app.exception_handler(JacserveError)
    async def _jacserve(request: Request, exc: JacserveError) -> JSONResponse:
        extra = {"field": exc.field} if exc.field else {}
        return error_response(request, status_of(exc), exc.code, str(exc), **extra)

    @app.exception_handler(ServiceError)
    async def _service(request: Request, exc: ServiceError) -> JSONResponse:
        return error_response(request, exc.status, exc.code, str(exc), exc.headers)

    @app.exception_handler(StoreError)
    async def _store(request: Request, exc: StoreError) -> JSONResponse:
        if isinstance(exc, _STORE_SAFE):
            return error_response(request, exc.status, exc.code, str(exc), exc.headers)
        store_failure(request, exc)  # the database's URL, socket or file path: for the log only
        message = STORE_DOWN.get(exc.code, STORE_DOWN["store_unavailable"])
        return error_response(request, exc.status, exc.code, message, exc.headers)

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        details = [
            {
                "loc": [str(p) for p in err.get("loc", ())],
                "msg": str(err.get("msg", "")),
                "type": str(err.get("type", "")),
            }
            for err in exc.errors()[:20]
        ]
        return error_response(request, 422, "invalid_request", _summary(details)[:2000], details=details)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        if exc.status_code == 400:  # FastAPI's "error parsing the body" (e.g. not UTF-8): like bad JSON
            return error_response(
                request, 422, "invalid_request", "invalid request: the body is not UTF-8 JSON"
            )
        code = _HTTP_CODES.get(exc.status_code, "http_error")
        message = exc.detail if isinstance(exc.detail, str) else code.replace("_", " ")
        if exc.status_code == 404 and message == "Not Found":
            message = f"no such endpoint: {request.method} {request.url.path} (see /openapi.json)"
        return error_response(request, exc.status_code, code, message, getattr(exc, "headers", None))

    @app.exception_handler(Exception)
    async def _internal(request: Request, exc: Exception) -> JSONResponse:
        log.exception("internal error on %s %s", request.method, request.url.path)
        return error_response(
            request, 500, "internal_error", f"internal error ({type(exc).__name__}); see the server log"
        )
