"""``GET /health``: liveness, and the worker pool's counters (restarts, crashes, time-outs, audit).

``HEAD /health`` answers the same status and headers with no body (load-balancer probes).

``status`` is ``ok`` when every worker slot holds a live worker; ``degraded`` when a slot is being
refilled (200) or no worker is alive (503, so that a load balancer stops sending requests until
the pool has refilled itself). Worker process ids, the last failure's text and the workers' audit
events name processes and paths: they are shown only to a privileged request — one whose
``request.state.key_holder`` is true (set by the access-control layer for a client that presented
an API key) — or to every client with the ``health_details`` setting; others get ``null`` there.
"""

from __future__ import annotations

import time

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse

from ... import __version__
from ..deps import PoolDep, SettingsDep, StoreDep
from ..schemas import HealthOut

__all__ = ["is_privileged", "router"]

router = APIRouter(tags=["health"])

_PRIVATE = ("pids", "last_failure", "sandbox_events")


def is_privileged(request: Request, settings) -> bool:
    """Whether the request may see internals: a key holder, or ``health_details`` on."""
    return bool(getattr(request.state, "key_holder", False) or settings.health_details)


@router.get(
    "/health",
    response_model=HealthOut,
    summary="Liveness and worker counters",
    responses={503: {"model": HealthOut, "description": "no worker alive (the pool is refilling)"}},
)
def health(request: Request, pool: PoolDep, store: StoreDep, settings: SettingsDep) -> JSONResponse:
    """``status`` ok, or degraded while the pool refills; ``workers`` how the workers have fared."""
    serving = pool.serving()
    workers = pool.health()
    workers["sandbox_event_count"] = len(workers["sandbox_events"])
    if not is_privileged(request, settings):
        workers.update(dict.fromkeys(_PRIVATE))
    body = {
        "status": "ok" if serving == "ok" else "degraded",
        "version": __version__,
        "uptime_s": round(time.monotonic() - request.app.state.started, 3),
        "models": store.count(),
        "workers": workers,
    }
    return JSONResponse(body, status_code=503 if serving == "down" else 200)


@router.head(
    "/health",
    summary="Liveness only: GET /health's status and headers, no body",
    responses={503: {"description": "no worker alive (the pool is refilling)"}},
)
def health_head(request: Request, pool: PoolDep, store: StoreDep, settings: SettingsDep) -> JSONResponse:
    """``GET /health`` for probes that send ``HEAD``: the same status (200, or 503) and headers."""
    return health(request, pool, store, settings)
