"""``POST /v1/models/{id}/jacobians``: batched Jacobians as ``.npy`` arrays (``application/x-npy``).

The body is an ``(N, n)`` little-endian float64 array in NumPy's ``.npy`` format (``numpy.save``),
``N`` up to ``settings.max_npy_rows``; the answer is the ``(N, m, n)`` float64 array of Jacobians,
``.npy`` too, computed by the compiled batched path in a worker. The form, frame, rows and
expressed-in frame are query parameters (the names of ``POST /v1/models/{id}/jacobian``) and are
echoed in response headers, with the reference point and shape:
``X-Jacserve-Form``, ``X-Jacserve-Frame``, ``X-Jacserve-Rows``, ``X-Jacserve-Expressed-In``,
``X-Jacserve-Reference-Point``, ``X-Jacserve-Shape``, each value percent-encoded UTF-8
(:func:`jacserve.service.npy.header_value`: ``gelenk_ü`` is ``gelenk_%C3%BC``). A bad array
(wrong dtype, order, shape or length, NaN or infinity, too many rows) is a JSON ``422``, before
any work is queued.

The answer goes out in 1 MiB slices of the worker's buffer, each waiting for the socket to drain:
no copy of the whole array into the send buffer (measured about 1.3-1.8x the throughput of one
``Response`` on loopback), and a client that reads slowly holds at most a slice in the send buffer.
"""

from __future__ import annotations

from typing import Annotated, Literal

import anyio.to_thread
from fastapi import APIRouter, Query, Request, Response
from fastapi.responses import StreamingResponse

from ...core.errors import InputError
from ..deps import PoolDep, SettingsDep, StoreDep
from ..errors import ServiceError
from ..fairness import is_heavy
from ..npy import NpyError, label_headers, parse_request
from .common import ERRORS, NOT_FOUND, error_doc, relay
from .models import ModelId, lookup

__all__ = ["MEDIA_TYPE", "router"]

MEDIA_TYPE = "application/x-npy"

router = APIRouter(prefix="/v1/models/{model_id}", tags=["analyses"], responses={**ERRORS, **NOT_FOUND})


class _MediaTypeError(ServiceError):
    code = "unsupported_media_type"
    status = 415


_NAME = r"^[^\x00-\x1f]{1,256}$"


def _compute(request: Request, model_id: str, body: bytes, params: dict, store, pool, settings) -> Response:
    model = lookup(store, model_id)
    n = int(model.info.get("n") or 0)
    try:
        N, offset = parse_request(body, n, settings.max_npy_rows)
    except NpyError as exc:
        raise InputError(str(exc), field="body") from None
    if N * 6 * n * 8 > settings.max_reply_bytes:
        raise InputError(
            f"{N} Jacobians of {n} columns would be over this server's {settings.max_reply_bytes}-byte "
            f"answer limit; send at most {settings.max_reply_bytes // (48 * n)} configurations"
        )
    task = {
        "op": "jacobians",
        "model": model.task_model(),
        "params": {**params, "rows": N, "offset": offset},
    }
    reply = pool.run(task, heavy=is_heavy(N, n), payload=body)
    if reply.status != 200:
        return relay(request, reply)
    headers = label_headers(reply.headers or {})  # percent-encoded: a name never breaks the head
    headers["Content-Length"] = str(len(reply.body))
    return StreamingResponse(_chunks(memoryview(reply.body)), media_type=MEDIA_TYPE, headers=headers)


async def _chunks(view: memoryview, size: int = 1 << 20):
    """The answer in 1 MiB slices of its buffer (no copy; each waits for the socket to drain)."""
    for start in range(0, len(view), size):
        yield view[start : start + size]


@router.post(
    "/jacobians",
    summary="Batched Jacobians, .npy in and out",
    response_class=Response,
    responses={
        200: {"content": {MEDIA_TYPE: {}}, "description": "(N, m, n) float64 .npy array"},
        415: error_doc("the body is not application/x-npy"),
        422: error_doc("not an (N, n) float64 .npy array, N out of range, NaN or infinity"),
    },
    openapi_extra={
        "requestBody": {
            "required": True,
            "content": {MEDIA_TYPE: {"schema": {"type": "string", "format": "binary"}}},
            "description": "(N, n) little-endian float64 array in numpy.save's .npy format",
        }
    },
)
async def jacobians(
    model_id: ModelId,
    request: Request,
    store: StoreDep,
    pool: PoolDep,
    settings: SettingsDep,
    form: Annotated[Literal["conventional", "screw", "body"], Query()] = "conventional",
    frame: Annotated[str | None, Query(pattern=_NAME, description="end-effector frame {n}")] = None,
    rows: Annotated[str | None, Query(max_length=64, description="task rows, e.g. vx,vy")] = None,
    expressed_in: Annotated[str | None, Query(pattern=_NAME, description="conventional form only")] = None,
) -> Response:
    """``(N, n)`` configurations in, ``(N, m, n)`` Jacobians out; labels in ``X-Jacserve-*`` headers."""
    ctype = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if ctype != MEDIA_TYPE:
        raise _MediaTypeError(f"send the configurations as {MEDIA_TYPE} (numpy.save's format), not {ctype!r}")
    body = await request.body()
    params = {"form": form, "frame": frame, "rows_sel": rows, "expressed_in": expressed_in}
    # The store lookup and the wait for a worker block: off the event loop.
    return await anyio.to_thread.run_sync(_compute, request, model_id, body, params, store, pool, settings)
