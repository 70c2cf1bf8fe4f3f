"""The embedded model store: one SQLite file (the default; ``--store sqlite:///PATH`` or a bare path).

Each handler thread has its own connection (WAL journal: readers never wait for each other or
for a writer), so no Python lock is held across a query. Uploads are ``BEGIN IMMEDIATE``
transactions: SQLite's write lock is taken first and held to the commit, across threads *and*
processes, so two servers on one file serialise their uploads (each waits up to
:data:`BUSY_TIMEOUT_S` for the other) and the caps are checked and the row inserted atomically.
``synchronous=FULL``: an acknowledged upload survives a crash.

Opening checks the file before anything is served: a file that is not an SQLite database
(garbage header), a truncated or damaged one (``PRAGMA quick_check``), or one from a newer
jacserve is refused with one line that names the file and what to do. A store of the 0.1 layout
(schema 1, one ``models`` table) is migrated in place, each row re-hashed on the way.
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
import threading
from contextlib import contextmanager
from pathlib import Path

from .base import (
    SCHEMA_VERSION,
    SQLStore,
    StoreConfigError,
    StoreCorruptError,
    StoreLimits,
    StoreUnavailableError,
    model_id,
)

__all__ = ["BUSY_TIMEOUT_S", "ModelStore", "SQLiteStore"]

#: How long an upload waits for another writer (thread or process) to commit [s].
BUSY_TIMEOUT_S = 30.0

_SCHEMA = (
    """CREATE TABLE IF NOT EXISTS model_index (
        id TEXT PRIMARY KEY, name TEXT NOT NULL, n INTEGER NOT NULL, default_frame TEXT,
        default_rows TEXT, urdf_sha256 TEXT NOT NULL, size_bytes INTEGER NOT NULL,
        created_at REAL NOT NULL)""",
    "CREATE TABLE IF NOT EXISTS model_content (id TEXT PRIMARY KEY, urdf TEXT NOT NULL, info TEXT NOT NULL)",
    """CREATE TABLE IF NOT EXISTS model_owners (
        owner TEXT NOT NULL, model_id TEXT NOT NULL, source TEXT NOT NULL, created_at REAL NOT NULL,
        PRIMARY KEY (owner, model_id))""",
    "CREATE INDEX IF NOT EXISTS model_owners_by_time ON model_owners (owner, created_at, model_id)",
    "CREATE INDEX IF NOT EXISTS model_owners_by_model ON model_owners (model_id)",  # delete's last-owner test
)


def _advice(path: Path) -> str:
    return f"move {path} away (jacserve then starts an empty store) or restore it from a backup"


class SQLiteStore(SQLStore):
    """Models in one SQLite file.

    Args:
        path: the database file.
        max_models: models the store may hold (kept for the 0.1 signature; also in ``limits``).
        limits: the store's caps (:class:`~jacserve.service.store.base.StoreLimits`).
        create_parent: create the file's directory if missing (the default store location only);
            otherwise a missing directory is a :class:`StoreConfigError`.

    Raises:
        StoreConfigError: the directory is missing or the path is a directory.
        StoreCorruptError: the file is not an SQLite database, is damaged, or has an unknown schema.
    """

    def __init__(
        self,
        path: str | Path,
        max_models: int | None = None,
        *,
        limits: StoreLimits | None = None,
        create_parent: bool = True,
    ) -> None:
        limits = limits or StoreLimits()
        if max_models is not None:
            limits = StoreLimits(max_models, limits.max_bytes, limits.max_model_bytes)
        super().__init__(limits)
        self.path = Path(path)
        self.max_models = limits.max_models
        self.location = str(self.path)
        self._local = threading.local()
        self._all: list[sqlite3.Connection] = []
        self._all_lock = threading.Lock()  # guards the list of connections only, never a query
        self._closed = False
        self._check_location(create_parent)
        try:
            self._open_checked()
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ opening
    def _check_location(self, create_parent: bool) -> None:
        parent = self.path.parent
        if self.path.is_dir():
            raise StoreConfigError(f"store {self.path} is a directory; give a file path (…/models.sqlite)")
        if not parent.is_dir():
            if not create_parent:
                raise StoreConfigError(
                    f"store directory {parent} does not exist; create it first (the store file is created)"
                )
            parent.mkdir(parents=True, exist_ok=True)

    def _open_checked(self) -> None:
        where = f"store {self.path}"
        try:
            db = self._connection()
            db.execute("PRAGMA journal_mode=WAL").fetchone()
            problems = [r[0] for r in db.execute("PRAGMA quick_check(5)").fetchall()]
            if problems != ["ok"]:
                raise StoreCorruptError(
                    f"{where} is damaged ({'; '.join(p.splitlines()[0] for p in problems[:2])}); "
                    + _advice(self.path)
                )
            self._migrate(db)
        except sqlite3.DatabaseError as exc:
            first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise StoreCorruptError(
                f"{where} cannot be read as a jacserve store ({first}); " + _advice(self.path)
            ) from None

    def _migrate(self, db: sqlite3.Connection) -> None:
        """Create the schema, or migrate a schema-1 store, under the write lock."""
        db.execute("BEGIN IMMEDIATE")
        try:
            version = db.execute("PRAGMA user_version").fetchone()[0]
            if version > SCHEMA_VERSION or version < 0:
                raise StoreCorruptError(
                    f"store {self.path} has schema version {version}; this jacserve reads "
                    f"{SCHEMA_VERSION} and older (a newer jacserve wrote it?)"
                )
            for statement in _SCHEMA:
                db.execute(statement)
            if version == 1:
                self._migrate_v1(db)
            db.execute(f"PRAGMA user_version={SCHEMA_VERSION}")
            db.execute("COMMIT")
        except BaseException:
            db.execute("ROLLBACK")
            raise

    def _migrate_v1(self, db: sqlite3.Connection) -> None:
        """Copy the 0.1 ``models`` rows into the three tables (owner ``""``), checking each hash."""
        rows = db.execute(
            "SELECT id, name, urdf, default_frame, default_rows, info, source, created_at FROM models"
        )
        for id, name, urdf, frame, rows_, info, source, created in rows.fetchall():
            if model_id(urdf, name, frame, rows_) != id:
                raise StoreCorruptError(
                    f"store {self.path}: model {id} does not match its content hash; " + _advice(self.path)
                )
            n = int(json.loads(info).get("n", 0) or 0)
            size = len(urdf.encode()) + len(info.encode()) + len(name.encode())
            sha = hashlib.sha256(urdf.encode()).hexdigest()
            db.execute(
                "INSERT OR IGNORE INTO model_index VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                (id, name, n, frame, rows_, sha, size, created),
            )
            db.execute("INSERT OR IGNORE INTO model_content VALUES (?, ?, ?)", (id, urdf, info))
            db.execute("INSERT OR IGNORE INTO model_owners VALUES ('', ?, ?, ?)", (id, source, created))
        db.execute("DROP TABLE models")

    # ------------------------------------------------------------------ connections
    def _connection(self) -> sqlite3.Connection:
        db = getattr(self._local, "db", None)
        if db is None:
            if self._closed:
                raise StoreUnavailableError(f"store {self.path} is closed")
            db = sqlite3.connect(
                str(self.path), check_same_thread=False, isolation_level=None, timeout=BUSY_TIMEOUT_S
            )
            db.execute("PRAGMA synchronous=FULL")
            self._local.db = db
            with self._all_lock:
                self._all.append(db)
        return db

    @contextmanager
    def _transaction(self, write: bool = False):
        try:
            db = self._connection()
            db.execute("BEGIN IMMEDIATE" if write else "BEGIN")
        except sqlite3.DatabaseError as exc:
            raise self._failure(exc) from None

        def execute(sql: str, params=()) -> list[tuple]:
            return db.execute(sql, params).fetchall()

        try:
            yield execute
            db.execute("COMMIT")
        except BaseException as exc:
            if db.in_transaction:
                db.execute("ROLLBACK")
            if isinstance(exc, sqlite3.DatabaseError):
                raise self._failure(exc) from None
            raise

    def _failure(self, exc: sqlite3.DatabaseError) -> StoreUnavailableError:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if isinstance(exc, sqlite3.OperationalError) and "malformed" not in first:
            return StoreUnavailableError(f"store {self.path} is unavailable ({first}); try again")
        return StoreCorruptError(f"store {self.path} is damaged ({first}); " + _advice(self.path))

    def close(self) -> None:
        """Close every connection (idempotent)."""
        self._closed = True
        with self._all_lock:
            connections, self._all = self._all, []
        for db in connections:
            try:
                db.close()
            except sqlite3.Error:  # pragma: no cover - closing a broken handle
                pass
        self._local = threading.local()


#: The 0.1 name of the SQLite store, kept for scripts that import it.
ModelStore = SQLiteStore
