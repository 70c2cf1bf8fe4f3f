"""The FastAPI application: routers, error handlers, middleware, and the lifespan that owns the state.

``create_app()`` follows the FastAPI docs' bigger-applications layout: one ``APIRouter`` per
concept (:mod:`jacserve.service.routers`), settings through the ``lru_cache``'d
:func:`~jacserve.service.settings.get_settings` dependency, state in ``app.state`` set up by the
lifespan hook (not in module globals): the store (:func:`~jacserve.service.store.open_store`), the
API keys (:mod:`jacserve.service.auth`) and the :class:`~jacserve.service.pool.WorkerPool`; with
the ``debug_hooks`` setting on it also mounts the test hooks of :mod:`jacserve.service.routers.debug`
(without it, ``/v1/debug/…`` does not exist). The lifespan resolves the settings through
``app.dependency_overrides`` too, so a test that overrides ``get_settings`` configures the store,
the pool, the handlers and the debug routes at once. On shutdown (uvicorn handles SIGTERM and SIGINT, lets the
requests in flight finish) the lifespan stops the workers and closes the store.

Handlers are plain ``def`` (run in the thread pool): each blocks on a worker's pipe while the
worker does the CPU-bound Pinocchio work. The server process itself never imports Pinocchio and
never parses untrusted XML.
"""

from __future__ import annotations

import asyncio
import time
from contextlib import asynccontextmanager

import anyio.to_thread
from fastapi import FastAPI

from .. import __version__
from .auth import ApiKeyMiddleware, load_api_keys
from .docs import install_docs, install_openapi
from .errors import install_error_handlers
from .jsonguard import JsonGuardMiddleware
from .middleware import AccessLogMiddleware, BodyLimitMiddleware, HostCheckMiddleware, RequestHeadMiddleware
from .pool import WorkerPool
from .protocol import loop_exception_handler
from .routers import analyses, batch, debug, health, models, registry, transforms
from .settings import Settings, get_settings
from .store import open_store

__all__ = ["create_app"]

_DESCRIPTION = """Velocity and static-force analysis of URDF arms (jacserve) over a versioned JSON API.

Upload a URDF or name a model (`POST /v1/models`), then ask for its Jacobian, velocities,
statics or singularities (`POST /v1/models/{id}/…`). Answers are the CLI's `--json` output;
every matrix or 6-vector carries its row labels, frame, expressed-in frame and reference point.
Errors are `{"error": {"code", "message"}}`. Conventions: docs/conventions.md.
"""


@asynccontextmanager
async def lifespan(app: FastAPI):
    """Open the store and start the workers; stop them on shutdown."""
    settings: Settings = app.dependency_overrides.get(get_settings, get_settings)()
    app.state.settings = settings
    app.state.api_keys = load_api_keys(settings.api_keys_file) if settings.api_keys_file else None
    app.state.store = open_store(settings)  # SQLite or PostgreSQL (--store)
    app.state.pool = WorkerPool(settings)
    app.state.started = time.monotonic()
    _mount_debug(app, settings)
    # Errors no task catches (accept() failing with EMFILE, ...): rate-limited JSON lines, not a
    # traceback per attempt.
    asyncio.get_running_loop().set_exception_handler(loop_exception_handler)
    try:
        await anyio.to_thread.run_sync(app.state.pool.start)
        yield
    finally:
        await anyio.to_thread.run_sync(app.state.pool.close)
        app.state.store.close()


def _mount_debug(app: FastAPI, settings: Settings) -> None:
    """Mount ``/v1/debug`` (:mod:`.routers.debug`) when ``debug_hooks`` is on, once per app.

    Done in the lifespan, where the settings are resolved (``dependency_overrides`` included): with
    the hooks off the routes do not exist at all (a plain 404 for every method and body), and they
    are never in the OpenAPI schema.
    """
    if settings.debug_hooks and not getattr(app.state, "debug_mounted", False):
        app.include_router(debug.router)
        app.state.debug_mounted = True


def create_app(settings: Settings | None = None) -> FastAPI:
    """The jacserve API.

    Args:
        settings: use these instead of :func:`get_settings` (the environment); equivalent to
            ``app.dependency_overrides[get_settings] = lambda: settings``.
    """
    app = FastAPI(
        title="jacserve",
        version=__version__,
        description=_DESCRIPTION,
        lifespan=lifespan,
        openapi_url=None,  # served by jacserve.service.docs.install_openapi (encoded once)
        docs_url=None,  # /docs is served from the package (no CDN): see jacserve.service.docs
        redoc_url=None,
    )
    app.router.redirect_slashes = False  # RequestHeadMiddleware serves /v1/models/ as /v1/models
    if settings is not None:
        app.dependency_overrides[get_settings] = lambda: settings
    install_error_handlers(app)
    for module in (health, registry, models, analyses, batch, transforms):
        app.include_router(module.router)  # /v1/debug: mounted by the lifespan, with debug_hooks only
    install_docs(app)
    install_openapi(app)
    app.add_middleware(JsonGuardMiddleware)  # inside the body cap: it reads capped bodies only
    app.add_middleware(BodyLimitMiddleware)
    app.add_middleware(ApiKeyMiddleware)  # outside the body cap: no key, no body read
    app.add_middleware(HostCheckMiddleware)
    app.add_middleware(RequestHeadMiddleware)  # duplicate headers, absolute-form targets, trailing /
    app.add_middleware(AccessLogMiddleware)  # added last: outermost, so it sees every answer
    return app
