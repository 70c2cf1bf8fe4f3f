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

``quantity`` picks what is computed (:data:`jacserve.service.npy.QUANTITIES`): ``jacobian`` (the
default: the body and answer above, unchanged for every existing client), ``jacobian_dot`` (the
body ``(N, 2n)``, each row ``[q | qdot]``; the answer the ``(N, m, n)`` J̇ of the form) or
``acceleration`` (``(N, 3n)``, ``[q | qdot | qddot]``; the answer ``(N, m)`` ``[a; α]`` [m/s², rad/s²],
rows ``ax … alphaz``). The second order also takes ``point=x,y,z`` [m] in the frame's coordinates;
``X-Jacserve-Quantity`` echoes the quantity.

The answer goes out in 1 MiB slices of the worker's buffer, each waiting for the socket to drain:
no copy of the whole array into the send buffer (measured about 1.3-1.8x the throughput of one
``Response`` on loopback), and a client that reads slowly holds at most a slice in the send buffer.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import anyio.to_thread
from fastapi import APIRouter, Query, Request, Response
from fastapi.responses import StreamingResponse

from ...core.errors import InputError
from ..deps import PoolDep, SettingsDep, StoreDep
from ..errors import ServiceError
from ..fairness import is_heavy
from ..npy import QUANTITIES, NpyError, label_headers, parse_request
from .common import ERRORS, NOT_FOUND, error_doc, relay
from .models import ModelId, lookup

__all__ = ["MEDIA_TYPE", "router"]

MEDIA_TYPE = "application/x-npy"

router = APIRouter(prefix="/v1/models/{model_id}", tags=["analyses"], responses={**ERRORS, **NOT_FOUND})


class _MediaTypeError(ServiceError):
    code = "unsupported_media_type"
    status = 415


_NAME = r"^[^\x00-\x1f]{1,256}$"
Quantity = Literal["jacobian", "jacobian_dot", "acceleration"]


def _point(text: str | None, quantity: str) -> list[float] | None:
    """The ``point`` query parameter as 3 finite numbers [m], checked before any work is queued."""
    if text is None:
        return None
    if quantity == "jacobian":
        raise InputError("point applies to quantity=jacobian_dot or quantity=acceleration", field="point")
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise InputError(
            f"point is 3 finite numbers x,y,z [m] in the frame's coordinates, got {text!r}", field="point"
        )
    return values


def _compute(request: Request, model_id: str, body: bytes, params: dict, store, pool, settings) -> Response:
    model = lookup(store, model_id)
    n = int(model.info.get("n") or 0)
    try:
        N, offset = parse_request(body, n, settings.max_npy_rows, params["quantity"])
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
    blocks = len(QUANTITIES[params["quantity"]])  # the second order costs about twice a Jacobian
    reply = pool.run(task, heavy=is_heavy(N, n * min(blocks, 2)), payload=body)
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
        200: {
            "content": {MEDIA_TYPE: {}},
            "description": "(N, m, n) float64 .npy array of J or J̇; (N, m) [a; α] with quantity=acceleration",
        },
        415: error_doc("the body is not application/x-npy"),
        422: error_doc("not an (N, n) float64 .npy array, N out of range, NaN or infinity"),
    },
    openapi_extra={
        "requestBody": {
            "required": True,
            "content": {MEDIA_TYPE: {"schema": {"type": "string", "format": "binary"}}},
            "description": "(N, n) little-endian float64 array in numpy.save's .npy format; (N, 2n) "
            "[q | qdot] with quantity=jacobian_dot, (N, 3n) [q | qdot | qddot] with quantity=acceleration",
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
    quantity: Annotated[
        Quantity,
        Query(
            description="jacobian (body (N, n)), jacobian_dot ((N, 2n) [q | qdot]) or acceleration "
            "((N, 3n) [q | qdot | qddot])"
        ),
    ] = "jacobian",
    point: Annotated[
        str | None, Query(max_length=128, description="second order: x,y,z [m] of a point fixed on the frame")
    ] = None,
) -> Response:
    """``(N, n)`` configurations in, ``(N, m, n)`` Jacobians out (or J̇, accelerations); labels in headers."""
    ctype = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if ctype != MEDIA_TYPE:
        raise _MediaTypeError(f"send the configurations as {MEDIA_TYPE} (numpy.save's format), not {ctype!r}")
    body = await request.body()
    params = {
        "form": form,
        "frame": frame,
        "rows_sel": rows,
        "expressed_in": expressed_in,
        "quantity": quantity,
    }
    if point is not None:
        params["point"] = _point(point, quantity)
    # The store lookup and the wait for a worker block: off the event loop.
    return await anyio.to_thread.run_sync(_compute, request, model_id, body, params, store, pool, settings)
