"""A store failure answers that the store is down, never where the database is (issue 24, item 10).

The database's URL (even with its password masked), its socket directory and the SQLite file's path
are the operator's business: the server log has them, the 503 body does not, for a client with an
API key or without one.
"""

from __future__ import annotations

import logging
import sqlite3

from jacserve.service.store import StoreUnavailableError
from jacserve.service.store import sqlite as sqlite_store
from test_service_support import PLANAR_2R, assert_error, client

_KEY = "k" * 32
_WHERE = (
    'cannot connect to postgresql://jac:***@db.internal.example:5432/models: socket "/run/pg/.s.PGSQL.5432"'
)


def _assert_generic(err: dict, *hidden: str) -> None:
    assert "store" in err["message"]
    for word in (*hidden, "postgresql", "/run/pg", "db.internal", "5432", "sqlite"):
        assert word not in err["message"], err


def test_a_locked_sqlite_store_answers_503_without_its_path(tmp_path, monkeypatch, caplog):
    monkeypatch.setattr(sqlite_store, "BUSY_TIMEOUT_S", 0.2)  # give up on the lock at once
    with client(tmp_path) as c, caplog.at_level(logging.WARNING, logger="jacserve.service"):
        assert c.post("/v1/models", json={"urdf": PLANAR_2R}).status_code == 201
        raw = sqlite3.connect(tmp_path / "models.sqlite", isolation_level=None)
        raw.execute("BEGIN IMMEDIATE")  # another writer holds the store's write lock
        try:
            r = c.post("/v1/models", json={"name": "ur5"})
        finally:
            raw.execute("ROLLBACK")
            raw.close()
    _assert_generic(assert_error(r, 503, "store_unavailable"), str(tmp_path), "models.sqlite", "locked")
    assert str(tmp_path) in caplog.text and "locked" in caplog.text  # the operator sees where and why


def test_an_unreachable_database_names_no_url_to_key_holders_or_anonymous(tmp_path, monkeypatch, caplog):
    keys = tmp_path / "keys"
    keys.write_text(_KEY + "\n")
    with client(tmp_path, api_keys_file=str(keys), health_details=False) as c:

        def down(*args, **kwargs):
            raise StoreUnavailableError(_WHERE)

        store = c.app.state.store
        for name in ("count", "get", "list", "page", "delete"):
            monkeypatch.setattr(store, name, down)
        with caplog.at_level(logging.WARNING, logger="jacserve.service"):
            anonymous = c.get("/health")  # /health answers without a key
            holder = c.get("/health", headers={"Authorization": f"Bearer {_KEY}"})
            listing = c.get("/v1/models", headers={"Authorization": f"Bearer {_KEY}"})
            deleting = c.delete("/v1/models/" + "a" * 64, headers={"Authorization": f"Bearer {_KEY}"})
    for r in (anonymous, holder, listing, deleting):
        _assert_generic(assert_error(r, 503, "store_unavailable"))
    assert "db.internal.example" in caplog.text


def test_a_damaged_row_asked_for_in_a_loop_is_one_log_line_with_a_count(tmp_path, caplog):
    with client(tmp_path) as c, caplog.at_level(logging.WARNING, logger="jacserve.service"):
        mid = c.post("/v1/models", json={"urdf": PLANAR_2R}).json()["id"]
        with sqlite3.connect(tmp_path / "models.sqlite") as raw:  # damage the row behind the server
            raw.execute("UPDATE model_content SET urdf = urdf || ' ' WHERE id = ?", (mid,))
        answers = [c.get(f"/v1/models/{mid}") for _ in range(20)]
    for r in answers:
        _assert_generic(assert_error(r, 503, "store_corrupt"), str(tmp_path), mid)
    lines = [r.getMessage() for r in caplog.records if "store failure" in r.getMessage()]
    assert len(lines) == 1 and mid in lines[0], lines  # the operator is told which model, once
