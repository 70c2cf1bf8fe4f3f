"""``/v1/debug/…``: test hooks that crash, stall or probe a worker — only with ``debug_hooks`` on.

They exist to prove the isolation: ``POST /v1/debug/crash`` makes the worker handling it call
``os.abort()`` (or read address 0: ``{"kind": "segfault"}``), ``/sleep`` outlasts the time limit,
``/open`` opens ``/dev/null`` inside a task (the audit hook must report it), ``/allocate``
reaches for memory past the worker's cap. With the setting off (the default) every one answers 404,
and the worker refuses the tasks too. None of them is in the OpenAPI schema.
"""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Request, Response
from pydantic import BaseModel, Field

from ..deps import PoolDep, SettingsDep
from ..errors import ServiceError
from .common import relay

__all__ = ["router"]

router = APIRouter(prefix="/v1/debug", tags=["debug"], include_in_schema=False)


class _NotFoundError(ServiceError):
    code = "not_found"
    status = 404


class CrashRequest(BaseModel):
    """How to crash."""

    kind: Literal["abort", "segfault"] = "abort"


class SleepRequest(BaseModel):
    """How long to sleep [s]."""

    seconds: float = Field(1.0, ge=0, le=600)


class AllocateRequest(BaseModel):
    """How much to allocate [MiB]."""

    megabytes: int = Field(1, ge=1, le=1 << 20)


def _debug(request: Request, pool, settings, task: dict) -> Response:
    if not settings.debug_hooks:
        raise _NotFoundError(f"no such endpoint: {request.method} {request.url.path} (see /openapi.json)")
    return relay(request, pool.run({"op": "debug", **task}))


@router.post("/crash")
def crash(body: CrashRequest, request: Request, pool: PoolDep, settings: SettingsDep) -> Response:
    """Crash the worker that takes this request."""
    return _debug(request, pool, settings, {"action": body.kind})


@router.post("/sleep")
def sleep(body: SleepRequest, request: Request, pool: PoolDep, settings: SettingsDep) -> Response:
    """Keep a worker busy for ``seconds``."""
    return _debug(request, pool, settings, {"action": "sleep", "seconds": body.seconds})


@router.post("/open")
def open_file(request: Request, pool: PoolDep, settings: SettingsDep) -> Response:
    """Open ``/dev/null`` in a worker task (the audit hook's positive control)."""
    return _debug(request, pool, settings, {"action": "open"})


@router.post("/allocate")
def allocate(body: AllocateRequest, request: Request, pool: PoolDep, settings: SettingsDep) -> Response:
    """Allocate ``megabytes`` in a worker."""
    return _debug(request, pool, settings, {"action": "allocate", "megabytes": body.megabytes})
