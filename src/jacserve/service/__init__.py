"""jacserve's HTTP service: the analyses over a versioned JSON API, safe against hostile uploads, durable.

Layout (one concept per module):

* :mod:`.app` — ``create_app()``: routers, error handlers, middleware, lifespan-owned state;
* :mod:`.routers` — ``/v1/models`` (upload, list, describe), ``/v1/models/{id}/…`` (jacobian,
  velocity, inverse-velocity, statics, singularity, check), ``/v1/transforms``, ``/v1/registry``,
  ``/health``; ``/v1/debug`` test hooks behind a setting;
* :mod:`.schemas` — request and response bodies; :mod:`.errors` — the one error shape;
* :mod:`.settings` — the injectable settings; :mod:`.store` — the model store (SQLite, or
  PostgreSQL shared by replicas); :mod:`.auth` — API keys, ownership, per-key limits;
  :mod:`.preflight` — start-up checks of the store and the keys file;
* :mod:`.pool`, :mod:`.worker`, :mod:`.analyses` — the isolated (resource-limited, audited; not
  sandboxed) worker processes in which every URDF is parsed and every analysis runs (the server
  process never imports Pinocchio);
* :mod:`.middleware` — body-size cap and JSON access log; :mod:`.server` — ``jacserve serve``.

Run it with ``python -m jacserve.service --port 8000`` (or ``jacserve serve``).
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["Settings", "add_arguments", "create_app", "get_settings", "run"]

# Imported on first use (PEP 562): ``jacserve serve --help`` and the worker processes (which import
# :mod:`.analyses`) need not load FastAPI.
_LAZY = {
    "Settings": "settings",
    "get_settings": "settings",
    "add_arguments": "server",
    "run": "server",
    "create_app": "app",
}


def __getattr__(name: str) -> Any:
    """Import the public names on first access."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'jacserve.service' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
