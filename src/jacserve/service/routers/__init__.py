"""The API's routers, one per concept: models, analyses, transforms, registry, health, debug hooks."""

from __future__ import annotations

from . import analyses, debug, health, models, registry, transforms

__all__ = ["analyses", "debug", "health", "models", "registry", "transforms"]
