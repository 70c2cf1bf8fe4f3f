"""Shared helpers of the store tests (no tests here): a real PostgreSQL the suite starts, models to store.

PostgreSQL comes from the ``pgserver`` package (PyPI; it bundles the server binaries), in a
temporary directory, listening on a Unix socket only. If it cannot start, the fixtures using it
*fail* (no skip): the ``test`` extra installs it, so a CI without it is a broken CI.
"""

from __future__ import annotations

import itertools
import os
import shutil
import tempfile
import time
import uuid
from pathlib import Path

from jacserve.service.store import SQLiteStore, StoredModel, model_id

_databases = itertools.count()


class Postgres:
    """One PostgreSQL server (pgserver) in a fresh directory; :meth:`database` makes a fresh database.

    The data directory is a ``tempfile.mkdtemp`` of its own, not under pytest's temporary
    directory: run as root, pgserver runs postgres as an unprivileged user, and pytest resets its
    directory to mode 0700 whenever another session starts, which would lock postgres out.
    """

    def __init__(self) -> None:
        import pgserver  # a test dependency: an ImportError here fails the test, loudly

        self.root = Path(tempfile.mkdtemp(prefix="jacserve-pg-"))
        self.server = pgserver.get_server(str(self.root), cleanup_mode="stop")
        self.url = self.server.get_uri()

    def database(self) -> str:
        """A new, empty database on this server; its URL."""
        name = f"t{next(_databases)}_{uuid.uuid4().hex[:8]}"
        self.server.psql(f"CREATE DATABASE {name};")
        return self.server.get_uri(name)

    def stop(self) -> None:
        """Stop the server and delete its data."""
        self.server.cleanup()
        shutil.rmtree(self.root, ignore_errors=True)


def make_model(k: int = 0, name: str | None = None, source: str = "upload", size: int = 0) -> StoredModel:
    """A small (not buildable, never analysed) stored model; distinct ``k`` give distinct ids."""
    name = name if name is not None else f"m{k}"
    padding = "<!--" + "x" * size + "-->" if size else ""
    urdf = f'<robot name="{name}"><link name="l{k}"/></robot>\n' + padding
    info = {"n": k % 7, "joints": [], "frames": [{"name": f"l{k}", "kind": "link"}]}
    return StoredModel(model_id(urdf, name, None, None), name, urdf, None, None, info, source, time.time())


#: The ways :func:`damaged_store` spoils a file.
DAMAGES = ("garbage-header", "garbage-mid-file", "truncated")


def damaged_store(tmp_path: Path, how: str, n: int = 300) -> Path:
    """A SQLite store of ``n`` models, copied and spoilt ``how`` (one of :data:`DAMAGES`)."""
    good = tmp_path / "good.sqlite"
    store = SQLiteStore(good, create_parent=False)
    for k in range(n):
        store.put(make_model(k, size=3000))
    store.close()
    path = tmp_path / f"{how}.sqlite"
    shutil.copy(good, path)
    size = path.stat().st_size
    if how == "truncated":
        os.truncate(path, size // 2)
    else:
        with open(path, "r+b") as f:
            f.seek(0 if how == "garbage-header" else size // 2)
            f.write(os.urandom(8192))
    return path
