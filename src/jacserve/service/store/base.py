"""What every model-store backend shares: the records, the ids, the errors and the SQL of the store.

A model is stored as its *canonical* URDF text (:mod:`jacserve.model.urdf`: validated, geometry
dropped, locked joints already folded in), its name, its default end-effector frame and default
task rows, and the JSON description built when it was first loaded (``Robot.info()``). Nothing
else is needed to rebuild it: after a restart a worker rebuilds the ``Robot`` from the canonical
text on first use (:mod:`jacserve.service.pool`). The user's original upload is never kept.

Model ids (:func:`model_id`) are content hashes, so the same upload twice is one model and an id
means the same thing on every server with the same jacserve: SHA-256 over a version tag, the
name, the default frame, the default rows and the canonical URDF. Locks need no field of their
own: a locked joint is written as a fixed joint in the canonical text. The name and the defaults
are hashed because they change answers (results carry ``model``; a request without ``frame``
uses the default frame). ``urdf_sha256`` (= ``CanonicalURDF.sha256``) is reported beside the id.

Three tables (schema version :data:`SCHEMA_VERSION`):

* ``model_index``: id, name, joint count, defaults, ``urdf_sha256`` and the stored size — the
  lightweight rows a listing reads (never the URDF, never a re-hash);
* ``model_content``: id, canonical URDF, info JSON — read for one model at a time, re-hashed
  when read, so a corrupted or edited row is refused (503 ``store_corrupt``), not served;
* ``model_owners``: who may see which model (owner, id, source, when *that owner* stored it).
  Without API keys every model belongs to the owner ``""``; with keys, to a hash of the key
  (:mod:`jacserve.service.auth`). The same URDF uploaded under two keys is one content row and
  two owner rows: each key sees its own ``201``/``200`` and its own ``created_at``, and a key
  never learns whether another key holds a model.

A model is deleted for one owner (:meth:`SQLStore.delete`): that owner's row goes, and the
content and index rows go with the last owner, in one write transaction, so every replica on the
database stops seeing it at once and a concurrent upload of the same URDF either finds it whole
or stores it anew. Listings page by ``offset`` or by a keyset cursor (:meth:`SQLStore.page`:
the ``(created_at, id)`` of the last row seen): a cursor page starts after that row whatever was
inserted or deleted meanwhile, so a model present throughout is listed exactly once.

Every upload is one transaction that first takes the store's write lock (SQLite ``BEGIN
IMMEDIATE``, PostgreSQL a transaction-scoped advisory lock), then checks the caps (models and
bytes in the store, models and bytes of the owner) and upserts (``INSERT … ON CONFLICT DO
NOTHING``). So two servers on one store never race: the same URDF uploaded concurrently is one
model, and a cap is never overshot.
"""

from __future__ import annotations

import hashlib
import json
import time
from contextlib import AbstractContextManager
from dataclasses import dataclass
from typing import ClassVar

__all__ = [
    "MAX_NAME_CHARS",
    "SCHEMA_VERSION",
    "ListedModel",
    "ModelPage",
    "Quota",
    "QuotaExceededError",
    "SQLStore",
    "StoreConfigError",
    "StoreCorruptError",
    "StoreError",
    "StoreFullError",
    "StoreLimits",
    "StoreUnavailableError",
    "StoredModel",
    "StoredTooLargeError",
    "model_id",
]

#: Schema version of the three-table store (1 was the single ``models`` table of jacserve 0.1).
SCHEMA_VERSION = 2

#: Longest model name the store keeps [characters] (the URDF validator refuses longer names too).
MAX_NAME_CHARS = 256


def model_id(urdf: str, name: str, default_frame: str | None, default_rows: str | None) -> str:
    """The content-hash id of a model (64 hex digits); see the module docstring."""
    h = hashlib.sha256(b"jacserve-model/1\0")
    for part in (name, default_frame or "", default_rows or ""):
        h.update(part.encode())
        h.update(b"\0")
    h.update(urdf.encode())
    return h.hexdigest()


class StoreError(Exception):
    """A store failure the service answers in its error shape: ``code``, HTTP ``status``, ``headers``."""

    code = "store_error"
    status = 503
    headers: dict[str, str] | None = None

    def __init__(self, message: str, headers: dict[str, str] | None = None) -> None:
        super().__init__(" ".join(str(message).split()))  # one line, always
        if headers is not None:
            self.headers = headers


class StoreFullError(StoreError):
    """The store already holds ``max_models`` models, or ``max_bytes`` bytes."""

    code = "store_full"
    status = 409


class QuotaExceededError(StoreError):
    """The owner (an API key) already holds its quota of models or bytes."""

    code = "quota_exceeded"
    status = 429
    headers: ClassVar[dict[str, str]] = {"Retry-After": "60"}


class StoredTooLargeError(StoreError):
    """A model over the per-model caps (name length, stored bytes)."""

    code = "invalid_input"
    status = 422


class StoreUnavailableError(StoreError):
    """The database cannot be reached or read."""

    code = "store_unavailable"
    status = 503


class StoreCorruptError(StoreUnavailableError):
    """The database is damaged (not a database, truncated, a page or row that fails its check)."""

    code = "store_corrupt"


class StoreConfigError(StoreError):
    """The ``--store`` value or the store's location is unusable (a start-up error)."""

    code = "store_config"


@dataclass(frozen=True)
class StoredModel:
    """One stored model, as seen by one owner.

    Attributes:
        id: content-hash id (:func:`model_id`).
        name: model name (registry name, or the URDF's robot name).
        urdf: the canonical URDF text.
        default_frame: end-effector frame used when a request names none (``None``: must be named).
        default_rows: task rows used when a request names none (``None``: all six).
        info: ``Robot.info()`` from the first load, JSON-ready.
        source: ``upload`` or ``registry``.
        created_at: when this owner first stored it [s since the epoch].
    """

    id: str
    name: str
    urdf: str
    default_frame: str | None
    default_rows: str | None
    info: dict
    source: str
    created_at: float

    @property
    def urdf_sha256(self) -> str:
        """SHA-256 of the canonical URDF text alone."""
        return hashlib.sha256(self.urdf.encode()).hexdigest()

    def task_model(self) -> dict:
        """What a worker needs to rebuild the model."""
        return {
            "id": self.id,
            "urdf": self.urdf,
            "name": self.name,
            "default_frame": self.default_frame,
            "default_rows": self.default_rows,
        }


@dataclass(frozen=True)
class ListedModel:
    """One row of a listing, read from the lightweight index (no URDF, no info).

    Attributes:
        id: content-hash id.
        name: model name.
        n: joint variables.
        default_frame: default end-effector frame, or ``None``.
        source: ``upload`` or ``registry``.
        created_at: when this owner first stored it [s since the epoch].
        urdf_sha256: SHA-256 of the canonical URDF.
        size_bytes: what the model costs the store (URDF, info and name, UTF-8) [bytes].
    """

    id: str
    name: str
    n: int
    default_frame: str | None
    source: str
    created_at: float
    urdf_sha256: str
    size_bytes: int


@dataclass(frozen=True)
class ModelPage:
    """One page of an owner's listing.

    Attributes:
        models: the page, oldest first (by ``created_at``, then id).
        total: how many models the owner holds in all.
        more: whether models follow the page (ask again after its last row).
    """

    models: list[ListedModel]
    total: int
    more: bool


@dataclass(frozen=True)
class StoreLimits:
    """Caps the store enforces itself, in the same transaction as the upload.

    Attributes:
        max_models: models in the whole store.
        max_bytes: stored bytes in the whole store [bytes].
        max_model_bytes: stored bytes of one model (canonical URDF + info + name) [bytes].
    """

    max_models: int = 10_000
    max_bytes: int = 2_000_000_000
    max_model_bytes: int = 8_000_000


@dataclass(frozen=True)
class Quota:
    """What one owner may hold: models, and stored bytes [bytes]; ``None``: no quota."""

    max_models: int | None = None
    max_bytes: int | None = None


def _size(model: StoredModel, info_json: str) -> int:
    return len(model.urdf.encode()) + len(info_json.encode()) + len(model.name.encode())


class SQLStore:
    """The store's logic over a DB-API connection; a backend supplies the connection and the lock.

    Subclasses implement :meth:`_transaction` (a context manager yielding an ``execute(sql,
    params) -> list of rows`` callable, committing on success; ``write=True`` takes the
    store-wide write lock first and holds it to the commit), :meth:`close` and :attr:`location`
    (what to call the store in messages, without secrets). SQL here uses ``?`` placeholders.
    """

    location: str = "store"

    def __init__(self, limits: StoreLimits) -> None:
        self.limits = limits

    # ------------------------------------------------------------------ backend hooks
    def _transaction(self, write: bool = False) -> AbstractContextManager:  # pragma: no cover - abstract
        raise NotImplementedError

    def close(self) -> None:  # pragma: no cover - abstract
        """Close the connections (idempotent)."""
        raise NotImplementedError

    # ------------------------------------------------------------------ the store
    def put(
        self, model: StoredModel, owner: str = "", quota: Quota | None = None
    ) -> tuple[StoredModel, bool]:
        """Store ``model`` for ``owner`` unless that owner has it; return it and whether it is new to them.

        Raises:
            StoredTooLargeError: the name or the stored size is over the per-model caps.
            QuotaExceededError: the owner holds its quota and this model is new to it.
            StoreFullError: the store is at ``max_models`` or ``max_bytes`` and this model is new.
        """
        info_json = json.dumps(model.info, allow_nan=False)
        size = self._check_size(model, info_json)
        created = model.created_at or time.time()
        with self._transaction(write=True) as execute:  # locked to commit: checks + insert are atomic
            mine = execute(
                "SELECT source, created_at FROM model_owners WHERE owner = ? AND model_id = ?",
                (owner, model.id),
            )
            if mine:
                return self._with(model, mine[0][0], mine[0][1]), False
            self._check_quota(execute, owner, quota, size)
            if not execute("SELECT 1 FROM model_index WHERE id = ?", (model.id,)):
                self._check_caps(execute, size)
                self._insert(execute, model, info_json, size, created)
            execute(
                "INSERT INTO model_owners (owner, model_id, source, created_at) VALUES (?, ?, ?, ?) "
                "ON CONFLICT DO NOTHING",
                (owner, model.id, model.source, created),
            )
        return self._with(model, model.source, created), True

    def get(self, id: str, owner: str = "") -> StoredModel | None:
        """The model ``id`` if ``owner`` holds it, else ``None``; refuses a row that fails its hash."""
        with self._transaction() as execute:
            rows = execute(
                "SELECT i.name, i.default_frame, i.default_rows, c.urdf, c.info, o.source, o.created_at "
                "FROM model_owners o JOIN model_index i ON i.id = o.model_id "
                "JOIN model_content c ON c.id = o.model_id WHERE o.owner = ? AND o.model_id = ?",
                (owner, id),
            )
        if not rows:
            return None
        name, frame, default_rows, urdf, info, source, created = rows[0]
        if model_id(urdf, name, frame, default_rows) != id:
            raise StoreCorruptError(
                f"{self.location}: stored model {id} does not match its content hash; the store is "
                "damaged or was edited by hand — restore it from a backup or upload the model again"
            )
        try:
            info_dict = json.loads(info)
        except ValueError:
            raise StoreCorruptError(
                f"{self.location}: stored model {id} has an unreadable info record"
            ) from None
        return StoredModel(id, name, urdf, frame, default_rows, info_dict, source, float(created))

    def list(self, limit: int = 100, offset: int = 0, owner: str = "") -> tuple[list[ListedModel], int]:
        """Up to ``limit`` of the owner's models, oldest first, from ``offset``; and how many in all.

        Reads the index only: the cost is the page, not the models' sizes.
        """
        page = self.page(limit, owner, offset=offset)
        return page.models, page.total

    def page(
        self, limit: int = 100, owner: str = "", *, offset: int = 0, after: tuple[float, str] | None = None
    ) -> ModelPage:
        """Up to ``limit`` of the owner's models, oldest first: from ``offset``, or after a row.

        Args:
            limit: page size (clamped to 1..1000).
            owner: whose models.
            offset: rows to skip (with ``after``: skipped after that row).
            after: ``(created_at, id)`` of the last row of the previous page (keyset paging:
                stable under concurrent inserts and deletes).

        Reads the index only: the cost is the page, not the models' sizes.
        """
        limit = max(1, min(int(limit), 1000))  # bounded page, whatever the caller asks
        where, params = "o.owner = ?", [owner]
        if after is not None:
            where += " AND (o.created_at > ? OR (o.created_at = ? AND o.model_id > ?))"
            params += [float(after[0]), float(after[0]), str(after[1])]
        with self._transaction() as execute:
            rows = execute(
                "SELECT i.id, i.name, i.n, i.default_frame, o.source, o.created_at, i.urdf_sha256, "
                f"i.size_bytes FROM model_owners o JOIN model_index i ON i.id = o.model_id WHERE {where} "
                "ORDER BY o.created_at, o.model_id LIMIT ? OFFSET ?",
                (*params, limit + 1, int(offset)),  # one more row: whether another page follows
            )
            total = execute("SELECT COUNT(*) FROM model_owners WHERE owner = ?", (owner,))[0][0]
        listed = [
            ListedModel(r[0], r[1], int(r[2]), r[3], r[4], float(r[5]), r[6], int(r[7])) for r in rows[:limit]
        ]
        return ModelPage(listed, int(total), len(rows) > limit)

    def delete(self, id: str, owner: str = "") -> bool:
        """Delete ``owner``'s model ``id``; whether the owner held it.

        The owner's row goes; the content and index rows go too when no other owner holds the
        model. One write transaction: a replica's concurrent upload waits for it and then finds
        the model whole or absent, never half-deleted.
        """
        with self._transaction(write=True) as execute:
            held = execute("SELECT 1 FROM model_owners WHERE owner = ? AND model_id = ?", (owner, id))
            if not held:
                return False
            execute("DELETE FROM model_owners WHERE owner = ? AND model_id = ?", (owner, id))
            if not execute("SELECT 1 FROM model_owners WHERE model_id = ? LIMIT 1", (id,)):
                execute("DELETE FROM model_content WHERE id = ?", (id,))
                execute("DELETE FROM model_index WHERE id = ?", (id,))
        return True

    def count(self, owner: str | None = None) -> int:
        """How many models ``owner`` holds (``None``: distinct models in the whole store)."""
        with self._transaction() as execute:
            if owner is None:
                return int(execute("SELECT COUNT(*) FROM model_index", ())[0][0])
            return int(execute("SELECT COUNT(*) FROM model_owners WHERE owner = ?", (owner,))[0][0])

    def usage(self, owner: str) -> tuple[int, int]:
        """``(models, bytes)`` that ``owner`` holds."""
        with self._transaction() as execute:
            return self._usage(execute, owner)

    # ------------------------------------------------------------------ internals
    def _check_size(self, model: StoredModel, info_json: str) -> int:
        if len(model.name) > MAX_NAME_CHARS:
            raise StoredTooLargeError(
                f"the model name is {len(model.name)} characters; at most {MAX_NAME_CHARS} are stored"
            )
        size = _size(model, info_json)
        if size > self.limits.max_model_bytes:
            raise StoredTooLargeError(
                f"the model would take {size} bytes of store; at most {self.limits.max_model_bytes} "
                "per model (a smaller URDF, or fewer links)"
            )
        return size

    @staticmethod
    def _usage(execute, owner: str) -> tuple[int, int]:
        row = execute(
            "SELECT COUNT(*), COALESCE(SUM(i.size_bytes), 0) FROM model_owners o "
            "JOIN model_index i ON i.id = o.model_id WHERE o.owner = ?",
            (owner,),
        )[0]
        return int(row[0]), int(row[1])

    def _check_quota(self, execute, owner: str, quota: Quota | None, size: int) -> None:
        if quota is None or (quota.max_models is None and quota.max_bytes is None):
            return
        models, used = self._usage(execute, owner)
        if quota.max_models is not None and models + 1 > quota.max_models:
            raise QuotaExceededError(
                f"this API key holds {models} models, its quota is {quota.max_models}; "
                "ask the operator for a larger quota"
            )
        if quota.max_bytes is not None and used + size > quota.max_bytes:
            raise QuotaExceededError(
                f"this API key holds {used} bytes of models and this one takes {size}; its quota is "
                f"{quota.max_bytes} bytes"
            )

    def _check_caps(self, execute, size: int) -> None:
        models, used = execute("SELECT COUNT(*), COALESCE(SUM(size_bytes), 0) FROM model_index", ())[0]
        if int(models) >= self.limits.max_models:
            raise StoreFullError(f"the model store is full ({self.limits.max_models} models)")
        if int(used) + size > self.limits.max_bytes:
            raise StoreFullError(f"the model store is full ({self.limits.max_bytes} bytes)")

    @staticmethod
    def _insert(execute, model: StoredModel, info_json: str, size: int, created: float) -> None:
        execute(
            "INSERT INTO model_index (id, name, n, default_frame, default_rows, urdf_sha256, size_bytes, "
            "created_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?) ON CONFLICT DO NOTHING",
            (
                model.id,
                model.name,
                int(model.info.get("n", 0) or 0),
                model.default_frame,
                model.default_rows,
                model.urdf_sha256,
                size,
                created,
            ),
        )
        execute(
            "INSERT INTO model_content (id, urdf, info) VALUES (?, ?, ?) ON CONFLICT DO NOTHING",
            (model.id, model.urdf, info_json),
        )

    @staticmethod
    def _with(model: StoredModel, source: str, created: float) -> StoredModel:
        return StoredModel(
            model.id,
            model.name,
            model.urdf,
            model.default_frame,
            model.default_rows,
            model.info,
            source,
            float(created),
        )
