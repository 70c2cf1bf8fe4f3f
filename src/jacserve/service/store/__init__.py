"""The durable model store: SQLite (embedded, the default) or PostgreSQL (shared by replicas).

``--store`` picks the backend (:func:`parse_store`): a bare path or ``sqlite:///PATH`` is one
SQLite file (:mod:`.sqlite`); ``postgresql://…`` (or ``postgres://…``) is a PostgreSQL database
that several ``jacserve serve`` replicas may share (:mod:`.postgres`). Both keep the same three
tables and run the same SQL (:mod:`.base`, which also explains the ids, ownership and caps).
:func:`open_store` opens the one the settings name; :class:`OwnedStore` is the view of it that a
request gets, bound to the request's owner (its API key) and quota.

This package imports no FastAPI: the worker processes import :func:`model_id` from it.
"""

from __future__ import annotations

from pathlib import Path

from .base import (
    MAX_NAME_CHARS,
    SCHEMA_VERSION,
    ListedModel,
    ModelPage,
    Quota,
    QuotaExceededError,
    SQLStore,
    StoreConfigError,
    StoreCorruptError,
    StoredModel,
    StoredTooLargeError,
    StoreError,
    StoreFullError,
    StoreLimits,
    StoreUnavailableError,
    model_id,
)
from .sqlite import ModelStore, SQLiteStore

__all__ = [
    "MAX_NAME_CHARS",
    "SCHEMA_VERSION",
    "ListedModel",
    "ModelPage",
    "ModelStore",
    "OwnedStore",
    "Quota",
    "QuotaExceededError",
    "SQLStore",
    "SQLiteStore",
    "StoreConfigError",
    "StoreCorruptError",
    "StoreError",
    "StoreFullError",
    "StoreLimits",
    "StoreUnavailableError",
    "StoredModel",
    "StoredTooLargeError",
    "model_id",
    "open_store",
    "parse_store",
]

_PG_SCHEMES = ("postgresql://", "postgres://")


def parse_store(spec: str | Path) -> tuple[str, str | Path]:
    """``("sqlite", path)`` or ``("postgresql", url)`` for a ``--store`` value.

    Raises:
        StoreConfigError: an unknown URL scheme, or ``sqlite://`` without a path.
    """
    if isinstance(spec, Path):
        return "sqlite", spec
    text = str(spec).strip()
    if text.startswith(_PG_SCHEMES):
        return "postgresql", text
    if text.startswith("sqlite://"):
        path = text[len("sqlite://") :]
        if not path.startswith("/") or path == "/":
            raise StoreConfigError(
                f"--store {text!r}: write sqlite:///PATH with an absolute path (three slashes), "
                "or give the path alone"
            )
        return "sqlite", Path(path)
    if "://" in text:
        scheme = text.split("://", 1)[0]
        raise StoreConfigError(
            f"--store {scheme}://… is not a known store; valid: a path, sqlite:///PATH, postgresql://…"
        )
    return "sqlite", Path(text).expanduser()


def open_store(settings) -> SQLStore:
    """The store the settings name (``store_url`` if set, else the SQLite file ``store_path``).

    Args:
        settings: a :class:`~jacserve.service.settings.Settings`.

    Raises:
        StoreError: a one-line reason the store cannot be used (see the backends).
    """
    from ..settings import default_store_path

    limits = StoreLimits(
        max_models=settings.max_models,
        max_bytes=getattr(settings, "max_store_bytes", StoreLimits.max_bytes),
        max_model_bytes=max(StoreLimits.max_model_bytes, 8 * settings.max_urdf_bytes),
    )
    url = getattr(settings, "store_url", "") or ""
    kind, where = parse_store(url) if url else ("sqlite", Path(settings.store_path))
    if kind == "postgresql":
        from .postgres import PostgresStore

        return PostgresStore(str(where), limits)
    path = Path(where)
    return SQLiteStore(path, limits=limits, create_parent=path == default_store_path())


class OwnedStore:
    """The store as one request's owner sees it: only the owner's models, within the owner's quota.

    The routers call ``get``, ``list``, ``page``, ``put``, ``delete`` and ``count`` on it exactly as
    on a store; a model another owner holds is simply absent (``None``, hence 404; ``delete``
    answers ``False``).
    """

    def __init__(self, store: SQLStore, owner: str = "", quota: Quota | None = None) -> None:
        self.store = store
        self.owner = owner
        self.quota = quota

    def get(self, id: str) -> StoredModel | None:
        """The owner's model ``id``, or ``None``."""
        return self.store.get(id, self.owner)

    def list(self, limit: int = 100, offset: int = 0) -> tuple[list[ListedModel], int]:
        """A page of the owner's models and their total."""
        return self.store.list(limit, offset, self.owner)

    def page(self, limit: int = 100, *, offset: int = 0, after: tuple[float, str] | None = None) -> ModelPage:
        """A page of the owner's models, from ``offset`` or after a ``(created_at, id)``.

        See :meth:`SQLStore.page`.
        """
        return self.store.page(limit, self.owner, offset=offset, after=after)

    def delete(self, id: str) -> bool:
        """Delete the owner's model ``id``; whether the owner held it (another owner's copy stays)."""
        return self.store.delete(id, self.owner)

    def put(self, model: StoredModel) -> tuple[StoredModel, bool]:
        """Store ``model`` for the owner (within the quota); see :meth:`SQLStore.put`."""
        return self.store.put(model, self.owner, self.quota)

    def count(self) -> int:
        """How many models the owner holds."""
        return self.store.count(self.owner)
