"""What the routers share: documented error responses and relaying a worker's reply."""

from __future__ import annotations

from fastapi import Request, Response

from ..pool import Reply
from ..schemas import ErrorOut

__all__ = ["ERRORS", "NOT_FOUND", "error_doc", "relay"]


def error_doc(description: str) -> dict:
    """An OpenAPI response entry with the error body."""
    return {"model": ErrorOut, "description": description}


#: Error answers every API route may give (documented in the OpenAPI schema).
ERRORS: dict[int | str, dict] = {
    400: error_doc("a header or query parameter given twice, or a malformed or foreign Host"),
    413: error_doc("request body over the size cap"),
    422: error_doc("invalid request, model, frame, configuration or input; or over a time or memory limit"),
    500: error_doc("internal error (a bug)"),
    503: error_doc("worker crashed (replaced; the request is not retried), or all workers busy"),
}
#: Also for routes naming a model.
NOT_FOUND: dict[int | str, dict] = {404: error_doc("no model with this id")}


def relay(request: Request, reply: Reply, headers: dict[str, str] | None = None) -> Response:
    """The worker's JSON body as the response, unparsed, with its status."""
    if reply.code is not None:
        request.state.error_code = reply.code
    body = reply.body if isinstance(reply.body, bytes) else memoryview(reply.body)  # a raw answer
    return Response(body, status_code=reply.status, media_type="application/json", headers=headers)
