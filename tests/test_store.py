"""The model store on both backends: SQLite (a file) and PostgreSQL (a real server the suite starts).

Every check is against an independent source: ids and hashes recomputed with hashlib, sizes
counted here, rows read back with the database's own client, caps counted from the answers of
concurrent uploads. "Two servers" are two store objects on one database (own connections),
exactly what two ``jacserve serve`` replicas hold; tests/test_store_replicas.py does the same
with real server processes.
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
import threading
from pathlib import Path

import pytest

from jacserve.service.store import (
    MAX_NAME_CHARS,
    Quota,
    QuotaExceededError,
    SQLiteStore,
    StoreConfigError,
    StoreCorruptError,
    StoredTooLargeError,
    StoreFullError,
    StoreLimits,
    StoreUnavailableError,
    model_id,
    parse_store,
)
from jacserve.service.store.postgres import PostgresStore, redact
from test_store_support import damaged_store, make_model


@pytest.fixture(params=["sqlite", "postgresql"])
def open_store(request, tmp_path):
    """``open_store(limits)``: a new store object on one database per test (call twice: two servers)."""
    opened = []
    if request.param == "sqlite":
        path = tmp_path / "models.sqlite"

        def opener(limits=None):
            opened.append(SQLiteStore(path, limits=limits, create_parent=False))
            return opened[-1]
    else:
        url = request.getfixturevalue("postgres").database()

        def opener(limits=None):
            opened.append(PostgresStore(url, limits))
            return opened[-1]

    yield opener
    for store in opened:
        store.close()


def _concurrently(calls, threads: int = 8) -> list:
    """Run the callables on ``threads`` threads; each result or the exception it raised, in order."""
    results: list = [None] * len(calls)
    start = threading.Barrier(min(threads, len(calls)))
    lock = threading.Lock()
    pending = list(enumerate(calls))

    def work():
        try:
            start.wait(10)
        except threading.BrokenBarrierError:
            pass
        while True:
            with lock:
                if not pending:
                    return
                k, call = pending.pop()
            try:
                results[k] = call()
            except Exception as exc:
                results[k] = exc

    pool = [threading.Thread(target=work) for _ in range(min(threads, len(calls)))]
    for t in pool:
        t.start()
    for t in pool:
        t.join(60)
    return results


def test_put_is_idempotent_and_rows_round_trip(open_store):
    store = open_store()
    model = make_model(3)
    stored, new = store.put(model)
    assert new and stored.id == model.id
    again, new = store.put(make_model(3))
    assert not new and again.created_at == stored.created_at
    got = store.get(model.id)
    assert got.urdf == model.urdf and got.info == model.info and got.name == "m3"
    assert got.id == model_id(model.urdf, "m3", None, None)
    (listed,), total = store.list()
    assert total == 1 and listed.id == model.id and listed.n == 3
    assert listed.urdf_sha256 == hashlib.sha256(model.urdf.encode()).hexdigest()
    expected_size = len(model.urdf.encode()) + len(json.dumps(model.info).encode()) + len(b"m3")
    assert listed.size_bytes == expected_size
    assert store.get("0" * 64) is None


def test_same_model_from_two_servers_at_once_is_one_model_and_no_error(open_store):
    a, b = open_store(), open_store()
    calls = [(lambda s=s: s.put(make_model(7))) for s in [a, b] * 12]
    results = _concurrently(calls)
    assert not [r for r in results if isinstance(r, Exception)], results
    assert sum(new for _, new in results) == 1  # exactly one upload created it
    assert {m.id for m, _ in results} == {make_model(7).id}
    assert a.count() == b.count() == 1 and a.count(None) == 1


def test_model_cap_holds_under_concurrent_uploads_from_two_servers(open_store):
    limits = StoreLimits(max_models=5)
    a, b = open_store(limits), open_store(limits)
    calls = [(lambda k=k, s=s: s.put(make_model(k))) for k, s in zip(range(20), [a, b] * 10)]
    results = _concurrently(calls)
    full = [r for r in results if isinstance(r, StoreFullError)]
    stored = [r for r in results if isinstance(r, tuple)]
    assert len(stored) == 5 and len(full) == 15, results
    assert "5 models" in str(full[0])
    assert a.count(None) == 5
    assert a.put(stored[0][0])[1] is False  # a stored model may still be uploaded again: 200


def test_byte_cap_and_per_model_caps(open_store):
    one = make_model(0, size=1000)
    size = len(one.urdf.encode()) + len(json.dumps(one.info).encode()) + len(one.name.encode())
    store = open_store(StoreLimits(max_models=100, max_bytes=2 * size + 10, max_model_bytes=5000))
    store.put(one)
    store.put(make_model(1, size=1000))
    with pytest.raises(StoreFullError, match="bytes"):
        store.put(make_model(2, size=1000))
    with pytest.raises(StoredTooLargeError, match=f"at most {MAX_NAME_CHARS}"):
        store.put(make_model(3, name="n" * (MAX_NAME_CHARS + 1)))
    with pytest.raises(StoredTooLargeError, match="at most 5000 per model"):
        store.put(make_model(4, size=6000))
    assert store.count(None) == 2


def test_owners_see_only_their_models_and_the_same_urdf_is_one_content_row(open_store):
    store = open_store()
    model = make_model(1)
    mine, new = store.put(model, owner="alice")
    assert new
    assert store.get(model.id, owner="bob") is None
    assert store.list(owner="bob") == ([], 0)
    _, new = store.put(model, owner="bob")
    assert new  # new to bob: he is not told alice holds it
    assert store.get(model.id, owner="alice").created_at == mine.created_at
    assert store.count("alice") == store.count("bob") == 1 and store.count(None) == 1
    assert store.get(model.id, owner="") is None  # the open service's owner holds nothing here


def test_per_owner_quota_holds_under_concurrency(open_store):
    a, b = open_store(), open_store()
    quota = Quota(max_models=3)
    calls = [(lambda k=k, s=s: s.put(make_model(k), "carol", quota)) for k, s in zip(range(12), [a, b] * 6)]
    results = _concurrently(calls)
    refused = [r for r in results if isinstance(r, QuotaExceededError)]
    assert len(refused) == 9 and sum(isinstance(r, tuple) for r in results) == 3, results
    assert refused[0].status == 429 and refused[0].headers["Retry-After"]
    assert a.usage("carol")[0] == 3
    assert a.put(make_model(100), "dave", quota)[1]  # another owner's quota is its own
    model = make_model(0)
    byte_quota = Quota(max_bytes=10)
    with pytest.raises(QuotaExceededError, match="quota is 10 bytes"):
        a.put(model, "erin", byte_quota)


def test_listing_reads_the_index_not_the_models_and_a_bad_row_is_refused_on_read(tmp_path):
    path = tmp_path / "models.sqlite"
    store = SQLiteStore(path, create_parent=False)
    for k in range(3):
        store.put(make_model(k))
    bad = make_model(1).id
    with sqlite3.connect(path) as raw:  # edit a stored URDF behind the store's back
        raw.execute("UPDATE model_content SET urdf = urdf || ' ' WHERE id = ?", (bad,))
    listed, total = store.list()
    assert total == 3 and [m.name for m in listed] == ["m0", "m1", "m2"]  # no re-hash when listing
    with pytest.raises(StoreCorruptError, match=f"{bad} does not match its content hash"):
        store.get(bad)
    assert store.get(make_model(2).id).name == "m2"
    store.close()


def test_a_page_is_at_most_1000_models(tmp_path):
    store = SQLiteStore(tmp_path / "m.sqlite", create_parent=False)
    rows = [make_model(k) for k in range(1005)]
    with sqlite3.connect(tmp_path / "m.sqlite") as raw:  # fast bulk insert, the store's own columns
        index = [(m.id, m.name, k) for k, m in enumerate(rows)]
        raw.executemany("INSERT INTO model_index VALUES (?, ?, 0, NULL, NULL, '', 1, ?)", index)
        owners = [(m.id, k) for k, m in enumerate(rows)]
        raw.executemany("INSERT INTO model_owners VALUES ('', ?, 'upload', ?)", owners)
    listed, total = store.list(limit=5000)
    assert total == 1005 and len(listed) == 1000
    assert [m.id for m in store.list(limit=10, offset=1000)[0]] == [m.id for m in rows[1000:]]
    store.close()


# ---------------------------------------------------------------------- damaged SQLite files
@pytest.mark.parametrize("how", ["garbage-header", "garbage-mid-file", "truncated"])
def test_a_damaged_file_is_one_line_naming_it_at_open(tmp_path, how):
    path = damaged_store(tmp_path, how)
    with pytest.raises(StoreCorruptError) as info:
        SQLiteStore(path, create_parent=False)
    message = str(info.value)
    assert str(path) in message and "\n" not in message and "backup" in message


def test_a_missing_directory_is_refused_not_created(tmp_path):
    with pytest.raises(StoreConfigError, match="does not exist"):
        SQLiteStore(tmp_path / "nope" / "x.sqlite", create_parent=False)
    assert not (tmp_path / "nope").exists()
    with pytest.raises(StoreConfigError, match="is a directory"):
        SQLiteStore(tmp_path, create_parent=False)
    SQLiteStore(tmp_path / "yes" / "x.sqlite", create_parent=True).close()  # the default location
    assert (tmp_path / "yes" / "x.sqlite").is_file()


def test_a_store_of_the_01_layout_is_migrated(tmp_path):
    path = tmp_path / "old.sqlite"
    model = make_model(4, source="registry")
    with sqlite3.connect(path) as raw:  # the 0.1 schema, written by hand
        raw.execute(
            "CREATE TABLE models (id TEXT PRIMARY KEY, name TEXT NOT NULL, urdf TEXT NOT NULL, "
            "default_frame TEXT, default_rows TEXT, info TEXT NOT NULL, source TEXT NOT NULL, "
            "created_at REAL NOT NULL)"
        )
        raw.execute(
            "INSERT INTO models VALUES (?, ?, ?, NULL, NULL, ?, ?, 12.5)",
            (model.id, model.name, model.urdf, json.dumps(model.info), "registry"),
        )
        raw.execute("PRAGMA user_version=1")
    store = SQLiteStore(path, create_parent=False)
    got = store.get(model.id)
    assert got.urdf == model.urdf and got.source == "registry" and got.created_at == 12.5
    assert store.list()[1] == 1
    store.close()
    with sqlite3.connect(path) as raw:
        assert raw.execute("PRAGMA user_version").fetchone()[0] == 2


def test_a_newer_schema_is_refused(tmp_path):
    path = tmp_path / "new.sqlite"
    with sqlite3.connect(path) as raw:
        raw.execute("PRAGMA user_version=9")
    with pytest.raises(StoreCorruptError, match="schema version 9"):
        SQLiteStore(path, create_parent=False)


# ---------------------------------------------------------------------- --store values, PostgreSQL errors
def test_store_values_parse():
    assert parse_store("sqlite:///var/x.sqlite") == ("sqlite", Path("/var/x.sqlite"))
    assert parse_store("models.sqlite") == ("sqlite", Path("models.sqlite"))
    assert parse_store("postgresql://u@h/db") == ("postgresql", "postgresql://u@h/db")
    assert parse_store("postgres://h/db")[0] == "postgresql"
    with pytest.raises(StoreConfigError, match="valid: a path, sqlite:///PATH, postgresql://"):
        parse_store("mysql://h/db")
    with pytest.raises(StoreConfigError, match="three slashes"):
        parse_store("sqlite://relative.sqlite")


def test_an_unreachable_database_is_one_line_without_the_password():
    assert redact("postgresql://u:s3cret@h:5/db") == "postgresql://u:***@h:5/db"
    with pytest.raises(StoreUnavailableError) as info:
        PostgresStore("postgresql://u:s3cret@127.0.0.1:1/db", connect_timeout_s=2)
    message = str(info.value)
    assert "s3cret" not in message and "127.0.0.1:1" in message and "\n" not in message
