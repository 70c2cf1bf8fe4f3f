"""FastAPI dependencies: the settings, and the store and worker pool the lifespan put in ``app.state``.

The store a handler gets is the request owner's view of it (:class:`~jacserve.service.store.OwnedStore`):
the owner is the API key's hash set by :class:`~jacserve.service.auth.ApiKeyMiddleware` (``""``
without ``--api-keys``), with that key's model and byte quota.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from .pool import WorkerPool
from .settings import Settings, get_settings
from .store import OwnedStore, Quota

__all__ = ["PoolDep", "SettingsDep", "StoreDep", "get_pool", "get_store"]


def get_store(request: Request) -> OwnedStore:
    """The model store of this app, as the request's owner sees it."""
    owner = getattr(request.state, "owner", "")
    quota = None
    if owner:
        settings = request.app.state.settings
        quota = Quota(settings.key_max_models, settings.key_max_bytes)
    return OwnedStore(request.app.state.store, owner, quota)


def get_pool(request: Request) -> WorkerPool:
    """The worker pool of this app."""
    return request.app.state.pool


SettingsDep = Annotated[Settings, Depends(get_settings)]
StoreDep = Annotated[OwnedStore, Depends(get_store)]
PoolDep = Annotated[WorkerPool, Depends(get_pool)]
