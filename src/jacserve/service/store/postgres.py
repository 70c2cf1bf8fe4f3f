"""The shared model store: one PostgreSQL database (``--store postgresql://…``) for several replicas.

Every ``jacserve serve`` replica pointed at the same database sees the same models. Race-free:

* an upload is one transaction that first takes a transaction-scoped advisory lock
  (``pg_advisory_xact_lock``, :data:`WRITE_LOCK`), so the cap checks and the upsert of every
  replica are serialised and a cap is never overshot; the lock is released by the commit;
* rows are written with ``INSERT … ON CONFLICT DO NOTHING``: the same URDF uploaded by two
  replicas at once is one model, answered ``201`` to one and ``200`` to the other, never a
  unique-violation error;
* creating the schema takes the same lock, so replicas starting together do not collide.

Reads take no lock. Each replica keeps a small pool of connections (:class:`_Pool`, at most
``max_connections``); a connection that fails is dropped and the next request opens a fresh one,
so a database restart costs the requests in flight (503 ``store_unavailable``), not the server.
Needs the ``psycopg`` driver (``pip install 'jacserve[postgres]'``).
"""

from __future__ import annotations

import queue
import re
import threading
from contextlib import contextmanager

from .base import (
    SCHEMA_VERSION,
    SQLStore,
    StoreConfigError,
    StoreCorruptError,
    StoreLimits,
    StoreUnavailableError,
)

__all__ = ["WRITE_LOCK", "PostgresStore", "redact"]

#: The advisory-lock key every replica's upload transactions take (any fixed 64-bit number).
WRITE_LOCK = 0x6A61637365727665  # "jacserve"

_SCHEMA = (
    """CREATE TABLE IF NOT EXISTS jacserve_meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)""",
    """CREATE TABLE IF NOT EXISTS model_index (
        id TEXT PRIMARY KEY, name TEXT NOT NULL, n INTEGER NOT NULL, default_frame TEXT,
        default_rows TEXT, urdf_sha256 TEXT NOT NULL, size_bytes BIGINT NOT NULL,
        created_at DOUBLE PRECISION NOT NULL)""",
    "CREATE TABLE IF NOT EXISTS model_content (id TEXT PRIMARY KEY, urdf TEXT NOT NULL, info TEXT NOT NULL)",
    """CREATE TABLE IF NOT EXISTS model_owners (
        owner TEXT NOT NULL, model_id TEXT NOT NULL, source TEXT NOT NULL,
        created_at DOUBLE PRECISION NOT NULL, PRIMARY KEY (owner, model_id))""",
    "CREATE INDEX IF NOT EXISTS model_owners_by_time ON model_owners (owner, created_at, model_id)",
    "CREATE INDEX IF NOT EXISTS model_owners_by_model ON model_owners (model_id)",  # delete's last-owner test
)


def redact(url: str) -> str:
    """``url`` with any password replaced by ``***`` (for messages and logs)."""
    url = re.sub(r"(://[^:/@?#]*:)[^@/?#]*@", r"\1***@", url)
    return re.sub(r"(password=)[^&\s]*", r"\1***", url)


class _Pool:
    """At most ``size`` connections, reused last-in first-out; broken ones are dropped."""

    def __init__(self, connect, size: int, timeout_s: float) -> None:
        self._connect = connect
        self._idle: queue.LifoQueue = queue.LifoQueue()
        self._slots = threading.BoundedSemaphore(size)
        self._timeout_s = timeout_s
        self._all: set = set()
        self._lock = threading.Lock()  # guards _all only
        self.closed = False

    @contextmanager
    def connection(self):
        if not self._slots.acquire(timeout=self._timeout_s):
            raise StoreUnavailableError("every database connection is busy; try again")
        conn = None
        try:
            try:
                conn = self._idle.get_nowait()
            except queue.Empty:
                conn = self._connect()
                with self._lock:
                    self._all.add(conn)
            yield conn
        except BaseException:
            if conn is not None and (conn.closed or conn.broken):
                self._drop(conn)
                conn = None
            raise
        finally:
            if conn is not None and not self.closed and not conn.closed:
                self._idle.put(conn)
            elif conn is not None:
                self._drop(conn)
            self._slots.release()

    def _drop(self, conn) -> None:
        with self._lock:
            self._all.discard(conn)
        try:
            conn.close()
        except Exception:  # pragma: no cover - closing a broken connection
            pass

    def close(self) -> None:
        self.closed = True
        with self._lock:
            conns, self._all = list(self._all), set()
        for conn in conns:
            try:
                conn.close()
            except Exception:  # pragma: no cover
                pass


class PostgresStore(SQLStore):
    """Models in a PostgreSQL database, shared by every replica that names it.

    Args:
        url: a libpq connection URI (``postgresql://user:password@host:port/dbname``; a Unix
            socket directory as ``?host=/path``).
        limits: the store's caps.
        max_connections: connections this replica opens at most.
        connect_timeout_s: how long to wait for the database, at start-up and per connection [s].

    Raises:
        StoreConfigError: the driver is not installed.
        StoreUnavailableError: the database cannot be reached (one line, password redacted).
        StoreCorruptError: the database holds a store of an unknown schema version.
    """

    def __init__(
        self,
        url: str,
        limits: StoreLimits | None = None,
        *,
        max_connections: int = 8,
        connect_timeout_s: float = 10.0,
    ) -> None:
        super().__init__(limits or StoreLimits())
        try:
            import psycopg
        except ImportError:
            raise StoreConfigError(
                "--store postgresql://… needs the psycopg driver: pip install 'jacserve[postgres]'"
            ) from None
        self._psycopg = psycopg
        self.url = url
        self.location = redact(url)
        timeout = max(1, round(connect_timeout_s))

        def connect():
            try:
                return psycopg.connect(url, connect_timeout=timeout, autocommit=True)
            except psycopg.Error as exc:
                reason = _first_line(exc)
                raise StoreUnavailableError(f"cannot connect to {self.location}: {reason}") from None

        self._pool = _Pool(connect, max_connections, connect_timeout_s)
        try:
            self._create_schema()
        except BaseException:
            self._pool.close()
            raise

    def _create_schema(self) -> None:
        with self._transaction(write=True) as execute:
            for statement in _SCHEMA:
                execute(statement)
            rows = execute("SELECT value FROM jacserve_meta WHERE key = 'schema_version'")
            if not rows:
                execute("INSERT INTO jacserve_meta VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),))
            elif rows[0][0] != str(SCHEMA_VERSION):
                raise StoreCorruptError(
                    f"database {self.location} holds a jacserve store of schema version {rows[0][0]}; "
                    f"this jacserve reads {SCHEMA_VERSION}"
                )

    @contextmanager
    def _transaction(self, write: bool = False):
        psycopg = self._psycopg
        try:
            with self._pool.connection() as conn:
                with conn.transaction():  # BEGIN … COMMIT (ROLLBACK on an exception)
                    cur = conn.cursor()

                    def execute(sql: str, params=()) -> list[tuple]:
                        cur.execute(sql.replace("?", "%s"), params)
                        return cur.fetchall() if cur.description is not None else []

                    if write:  # every replica's writers queue here; released at commit
                        cur.execute("SELECT pg_advisory_xact_lock(%s)", (WRITE_LOCK,))
                    yield execute
        except psycopg.Error as exc:
            raise StoreUnavailableError(f"database {self.location} failed: {_first_line(exc)}") from None

    def close(self) -> None:
        """Close every connection (idempotent)."""
        self._pool.close()


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__
