"""Routes that read the JSON body the guard parsed, and may answer by a fast path first.

:class:`~jacserve.service.jsonguard.JsonGuardMiddleware` parses every JSON body once to bound its
shape and leaves the value in the scope's ``state`` (:data:`~jacserve.service.jsonguard.PARSED_BODY`).
:class:`JsonBodyRoute` (an ``APIRoute``, FastAPI's documented way to give a route its own request
class) hands its handler a :class:`JsonBodyRequest`, whose ``json()`` is that value: FastAPI then
validates it as it would have validated ``json.loads(body)`` (the same values:
:func:`jacserve.service.jsonout.decode`), without a second parse. A body the guard did not parse
is parsed here, by :func:`~jacserve.service.jsonout.decode`.

An endpoint may carry a ``fast`` attribute: ``async fast(request) -> Response | None``, tried before
FastAPI's own parameter handling; ``None`` leaves the request to that (the same validation, the
same errors). :mod:`jacserve.service.routers.fastbatch` is the one in use.
"""

from __future__ import annotations

from collections.abc import Callable

from fastapi.routing import APIRoute
from starlette.requests import Request
from starlette.responses import Response

from ..jsonguard import PARSED_BODY
from ..jsonout import decode

__all__ = ["JsonBodyRequest", "JsonBodyRoute", "parsed_body"]

_ABSENT = object()


def parsed_body(request: Request):
    """The JSON value the guard parsed for this request, or ``None`` when it parsed none."""
    return request.scope.get("state", {}).get(PARSED_BODY)


class JsonBodyRequest(Request):
    """A request whose ``json()`` is the guard's parsed body (else :func:`decode` of the body)."""

    async def json(self):
        """The body's JSON value, as ``json.loads`` gives it."""
        if not hasattr(self, "_json"):
            value = self.scope.get("state", {}).pop(PARSED_BODY, _ABSENT)
            self._json = decode(await self.body()) if value is _ABSENT else value
        return self._json


class JsonBodyRoute(APIRoute):
    """An ``APIRoute`` whose handler reads :class:`JsonBodyRequest` and tries ``endpoint.fast`` first."""

    def get_route_handler(self) -> Callable:
        """FastAPI's handler, given a :class:`JsonBodyRequest`, after the endpoint's fast path."""
        original = super().get_route_handler()
        fast = getattr(self.endpoint, "fast", None)

        async def handler(request: Request) -> Response:
            request = JsonBodyRequest(request.scope, request.receive)
            if fast is not None:
                answer = await fast(request)
                if answer is not None:
                    return answer
            return await original(request)

        return handler
