"""Deleting models and paging the listing, on both backends: SQLite (a file) and PostgreSQL (a real server).

What is checked against an independent source: the rows left in the database are counted with the
database's own client (``sqlite3`` / ``psycopg``), the listing pages are compared with the set of
ids the test itself stored and deleted, and a quota's room is counted from the answers. "Two
replicas" are two store objects on one database, each with its own connections.
"""

from __future__ import annotations

import sqlite3
import threading

import pytest

from jacserve.service.store import ModelPage, Quota, QuotaExceededError, SQLiteStore
from jacserve.service.store.postgres import PostgresStore
from test_store_support import make_model


@pytest.fixture(params=["sqlite", "postgresql"])
def backend(request, tmp_path):
    """``(open, rows)``: ``open()`` a new store object on one database; ``rows(table)`` counts a table."""
    opened = []
    if request.param == "sqlite":
        path = tmp_path / "models.sqlite"

        def opener():
            opened.append(SQLiteStore(path, create_parent=False))
            return opened[-1]

        def rows(table: str) -> int:
            with sqlite3.connect(path) as db:
                return db.execute(f"SELECT COUNT(*) FROM {table}").fetchone()[0]
    else:
        import psycopg

        url = request.getfixturevalue("postgres").database()

        def opener():
            opened.append(PostgresStore(url))
            return opened[-1]

        def rows(table: str) -> int:
            with psycopg.connect(url) as db:
                return db.execute(f"SELECT COUNT(*) FROM {table}").fetchone()[0]

    yield opener, rows
    for store in opened:
        store.close()


def _ids(page: ModelPage) -> list[str]:
    return [m.id for m in page.models]


def test_delete_removes_the_model_and_its_rows_for_every_replica(backend):
    open_store, rows = backend
    a, b = open_store(), open_store()
    kept, gone = make_model(1), make_model(2)
    a.put(kept)
    a.put(gone)
    assert b.get(gone.id) is not None
    assert a.delete(gone.id) is True
    assert b.get(gone.id) is None and a.get(gone.id) is None  # the other replica's view too
    assert b.get(kept.id) is not None
    assert [m.id for m in b.list()[0]] == [kept.id]
    assert (rows("model_owners"), rows("model_index"), rows("model_content")) == (1, 1, 1)
    assert b.delete(gone.id) is False  # once only
    new = b.put(gone)[1]  # uploaded again: new, whole
    assert new and b.get(gone.id).urdf == gone.urdf


def test_delete_is_per_owner_and_the_content_goes_with_the_last_owner(backend):
    open_store, rows = backend
    store = open_store()
    model = make_model(7)
    store.put(model, owner="alice")
    store.put(model, owner="bob")
    assert store.delete(model.id, owner="carol") is False  # a key that never held it
    assert store.delete(model.id, owner="alice") is True
    assert store.get(model.id, "alice") is None
    assert store.get(model.id, "bob").urdf == model.urdf
    assert (rows("model_owners"), rows("model_content")) == (1, 1)
    assert store.delete(model.id, owner="bob") is True
    assert (rows("model_owners"), rows("model_index"), rows("model_content")) == (0, 0, 0)


def test_deleting_frees_the_owners_quota(backend):
    open_store, _ = backend
    store = open_store()
    quota = Quota(max_models=2)
    store.put(make_model(1), "alice", quota)
    store.put(make_model(2), "alice", quota)
    with pytest.raises(QuotaExceededError):
        store.put(make_model(3), "alice", quota)
    assert store.delete(make_model(1).id, "alice")
    assert store.put(make_model(3), "alice", quota)[1] is True


def _walk(store, limit: int, between=None) -> list[str]:
    """Every id of a cursor walk of the listing; ``between(k)`` runs after page ``k``."""
    seen, after, k = [], None, 0
    while True:
        page = store.page(limit, after=after)
        seen += _ids(page)
        if not page.more:
            return seen
        last = page.models[-1]
        after = (last.created_at, last.id)
        if between is not None:
            between(k)
        k += 1


def test_cursor_pages_list_every_surviving_model_once_while_others_come_and_go(backend):
    open_store, _ = backend
    reader, writer = open_store(), open_store()
    originals = [make_model(k) for k in range(25)]
    for m in originals:
        writer.put(m)
    first = _ids(reader.page(10))
    deleted = {first[0], first[3], originals[15].id, originals[20].id}  # seen ones and unseen ones

    def churn(k):
        if k == 0:
            for id in deleted:
                assert writer.delete(id)
            for j in range(100, 105):
                writer.put(make_model(j))

    seen = _walk(reader, 10, churn)
    assert len(seen) == len(set(seen)), "a model was listed twice"
    survivors = {m.id for m in originals} - deleted
    assert survivors <= set(seen), survivors - set(seen)
    unseen_deleted = {originals[15].id, originals[20].id}
    assert not unseen_deleted & set(seen)
    assert reader.page(10).total == 25 - 4 + 5


def test_cursor_walks_under_concurrent_uploads_and_deletes_never_repeat_or_lose_a_model(backend):
    open_store, _ = backend
    reader, writer = open_store(), open_store()
    stable = [make_model(k) for k in range(30)]
    for m in stable:
        writer.put(m)
    stop, errors = threading.Event(), []

    def churn():
        k = 1000
        try:
            while not stop.is_set() and k < 1400:  # bounded: at most 400 uploads and deletes
                m = make_model(k)
                writer.put(m)
                if k % 2:
                    writer.delete(m.id)
                k += 1
        except Exception as exc:  # pragma: no cover - reported below
            errors.append(exc)

    thread = threading.Thread(target=churn)
    thread.start()
    try:
        walks = [_walk(reader, 7) for _ in range(5)]
    finally:
        stop.set()
        thread.join(60)
    assert not errors, errors
    for seen in walks:
        assert len(seen) == len(set(seen)), "a model was listed twice"
        assert {m.id for m in stable} <= set(seen)


def test_offset_and_cursor_pages_agree_on_a_quiet_store(backend):
    open_store, _ = backend
    store = open_store()
    for k in range(12):
        store.put(make_model(k))
    by_offset = [id for o in range(0, 12, 5) for id in _ids(store.page(5, offset=o))]
    assert _walk(store, 5) == by_offset
    assert store.page(5, offset=10).more is False and store.page(5).more is True
    assert store.page(1000).total == 12 and store.list(5, 10)[1] == 12
