"""FastAPI dependencies: the settings, and the store and worker pool the lifespan put in ``app.state``."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from .pool import WorkerPool
from .settings import Settings, get_settings
from .store import ModelStore

__all__ = ["PoolDep", "SettingsDep", "StoreDep", "get_pool", "get_store"]


def get_store(request: Request) -> ModelStore:
    """The model store of this app."""
    return request.app.state.store


def get_pool(request: Request) -> WorkerPool:
    """The worker pool of this app."""
    return request.app.state.pool


SettingsDep = Annotated[Settings, Depends(get_settings)]
StoreDep = Annotated[ModelStore, Depends(get_store)]
PoolDep = Annotated[WorkerPool, Depends(get_pool)]
