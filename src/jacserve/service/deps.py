"""FastAPI dependencies: the settings, and the store and worker pool the lifespan put in ``app.state``.

The settings are those the lifespan resolved through :func:`~jacserve.service.settings.get_settings`
(or a test's ``app.dependency_overrides`` entry for it), kept in ``app.state.settings``.

The store a handler gets is the request owner's view of it (:class:`~jacserve.service.store.OwnedStore`):
the owner is the API key's hash set by :class:`~jacserve.service.auth.ApiKeyMiddleware` (``""``
without ``--api-keys``), with that key's model and byte quota.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from .pool import WorkerPool
from .settings import Settings
from .store import OwnedStore, Quota

__all__ = ["PoolDep", "SettingsDep", "StoreDep", "app_settings", "get_pool", "get_store"]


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


async def app_settings(request: Request) -> Settings:
    """The settings the lifespan resolved: :func:`get_settings`, or its ``dependency_overrides`` entry."""
    return request.app.state.settings


async def _store(request: Request) -> OwnedStore:
    return get_store(request)


async def _pool(request: Request) -> WorkerPool:
    return get_pool(request)


# Coroutines, not plain functions: FastAPI runs a plain dependency in its thread pool (a hand-over
# to a thread and back for each, per request), and looks up an overridden one anew for every
# request; these only read app.state.
SettingsDep = Annotated[Settings, Depends(app_settings)]
StoreDep = Annotated[OwnedStore, Depends(_store)]
PoolDep = Annotated[WorkerPool, Depends(_pool)]
