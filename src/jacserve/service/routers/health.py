"""``GET /health``: liveness, and the worker pool's counters (restarts, crashes, time-outs, audit)."""

from __future__ import annotations

import time

from fastapi import APIRouter, Request

from ... import __version__
from ..deps import PoolDep, StoreDep
from ..schemas import HealthOut

__all__ = ["router"]

router = APIRouter(tags=["health"])


@router.get("/health", response_model=HealthOut, summary="Liveness and worker counters")
def health(request: Request, pool: PoolDep, store: StoreDep) -> dict:
    """``status`` ok while the server answers; ``workers`` says how the sandbox has fared."""
    return {
        "status": "ok",
        "version": __version__,
        "uptime_s": round(time.monotonic() - request.app.state.started, 3),
        "models": store.count(),
        "workers": pool.health(),
    }
