"""The durable model store: one SQLite file holding every uploaded or named model.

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
Each row is re-hashed when read, so a corrupted or edited row is refused, not served.

The connection is shared by the handler threads behind a lock (SQLite calls here take
microseconds); WAL journal with ``synchronous=FULL``: an acknowledged upload survives a crash.
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
import threading
import time
from dataclasses import dataclass
from pathlib import Path

__all__ = ["SCHEMA_VERSION", "ModelStore", "StoreFullError", "StoredModel", "model_id"]

#: ``PRAGMA user_version`` of the store's schema.
SCHEMA_VERSION = 1

_SCHEMA = """
CREATE TABLE IF NOT EXISTS models (
    id TEXT PRIMARY KEY,
    name TEXT NOT NULL,
    urdf TEXT NOT NULL,
    default_frame TEXT,
    default_rows TEXT,
    info TEXT NOT NULL,
    source TEXT NOT NULL,
    created_at REAL NOT NULL
)
"""


def model_id(urdf: str, name: str, default_frame: str | None, default_rows: str | None) -> str:
    """The content-hash id of a model (64 hex digits); see the module docstring."""
    h = hashlib.sha256(b"jacserve-model/1\0")
    for part in (name, default_frame or "", default_rows or ""):
        h.update(part.encode())
        h.update(b"\0")
    h.update(urdf.encode())
    return h.hexdigest()


class StoreFullError(Exception):
    """The store already holds ``max_models`` models."""


@dataclass(frozen=True)
class StoredModel:
    """One stored model.

    Attributes:
        id: content-hash id (:func:`model_id`).
        name: model name (registry name, or the URDF's robot name).
        urdf: the canonical URDF text.
        default_frame: end-effector frame used when a request names none (``None``: must be named).
        default_rows: task rows used when a request names none (``None``: all six).
        info: ``Robot.info()`` from the first load, JSON-ready.
        source: ``upload`` or ``registry``.
        created_at: when it was first stored [s since the epoch].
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


class ModelStore:
    """Models in one SQLite file (created, with its directory, on first use)."""

    def __init__(self, path: str | Path, max_models: int = 10_000) -> None:
        self.path = Path(path)
        self.max_models = max_models
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self._db = sqlite3.connect(str(self.path), check_same_thread=False, isolation_level=None)
        with self._lock:
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=FULL")
            self._db.execute(_SCHEMA)
            version = self._db.execute("PRAGMA user_version").fetchone()[0]
            if version == 0:
                self._db.execute(f"PRAGMA user_version={SCHEMA_VERSION}")
            elif version != SCHEMA_VERSION:
                raise RuntimeError(f"{self.path}: store schema version {version}, expected {SCHEMA_VERSION}")

    def put(self, model: StoredModel) -> tuple[StoredModel, bool]:
        """Store ``model`` unless its id is already there; return the stored one and whether it is new.

        Raises:
            StoreFullError: the store holds ``max_models`` models and this one is new.
        """
        with self._lock:
            existing = self._get(model.id)
            if existing is not None:
                return existing, False
            if self._count() >= self.max_models:
                raise StoreFullError(f"the model store is full ({self.max_models} models)")
            self._db.execute(
                "INSERT INTO models VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    model.id,
                    model.name,
                    model.urdf,
                    model.default_frame,
                    model.default_rows,
                    json.dumps(model.info, allow_nan=False),
                    model.source,
                    model.created_at or time.time(),
                ),
            )
            return self._get(model.id), True

    def get(self, id: str) -> StoredModel | None:
        """The model with this id, or ``None``."""
        with self._lock:
            return self._get(id)

    def list(self, limit: int = 100, offset: int = 0) -> tuple[list[StoredModel], int]:
        """Up to ``limit`` models, oldest first, from ``offset``; and how many there are in all."""
        with self._lock:
            rows = self._db.execute(
                "SELECT * FROM models ORDER BY created_at, id LIMIT ? OFFSET ?", (limit, offset)
            ).fetchall()
            return [self._row(r) for r in rows], self._count()

    def count(self) -> int:
        """How many models are stored."""
        with self._lock:
            return self._count()

    def close(self) -> None:
        """Close the database (idempotent)."""
        with self._lock:
            self._db.close()

    # ------------------------------------------------------------------ internals (lock held)
    def _count(self) -> int:
        return int(self._db.execute("SELECT COUNT(*) FROM models").fetchone()[0])

    def _get(self, id: str) -> StoredModel | None:
        row = self._db.execute("SELECT * FROM models WHERE id = ?", (id,)).fetchone()
        return None if row is None else self._row(row)

    def _row(self, row: tuple) -> StoredModel:
        id, name, urdf, frame, rows, info, source, created = row
        if model_id(urdf, name, frame, rows) != id:
            raise RuntimeError(f"{self.path}: stored model {id} does not match its content hash")
        return StoredModel(id, name, urdf, frame, rows, json.loads(info), source, created)
