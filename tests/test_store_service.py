"""The store under real servers: replicas on one SQLite file and on one PostgreSQL, damaged stores.

Two ``python -m jacserve.service`` processes on one store (a file, or a database of a real
PostgreSQL started here) take concurrent uploads of the same URDF: every answer is 200 or 201,
exactly one 201, one id; with a model cap, concurrent distinct uploads across both replicas
fill it exactly and the rest are 409, never a 5xx. A damaged store, a missing directory or an
unknown ``--store`` scheme stop the server at start-up with one line on stderr, exit status 2.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from concurrent.futures import ThreadPoolExecutor

import pytest

from jacserve.service.store import SQLiteStore, model_id
from test_service_support import PLANAR_2R, ServerProcess, chain_urdf
from test_store_support import damaged_store


@pytest.fixture(params=["sqlite", "postgresql"])
def store(request, tmp_path):
    """A ``--store`` value two servers can share."""
    if request.param == "sqlite":
        return str(tmp_path / "shared.sqlite")
    return request.getfixturevalue("postgres").database()


def _replicas(store: str, tmp_path, env: dict | None = None) -> list[ServerProcess]:
    servers = []
    try:
        for k in range(2):
            servers.append(ServerProcess(store, tmp_path / f"replica{k}.log", "--workers", "1", env=env))
    except BaseException:
        for s in servers:
            s.stop()
        raise
    return servers


def _post_all(servers: list[ServerProcess], bodies: list[dict]) -> list:
    clients = [s.client() for s in servers]
    try:
        with ThreadPoolExecutor(max_workers=12) as pool:
            calls = [pool.submit(clients[k % 2].post, "/v1/models", json=b) for k, b in enumerate(bodies)]
            return [f.result(timeout=120) for f in calls]
    finally:
        for c in clients:
            c.close()


def _pairs(servers: list[ServerProcess], bodies: list[dict]) -> list[list]:
    """Each body posted to both servers at the same moment; the two answers per body."""
    clients = [s.client() for s in servers]

    def pair(body: dict) -> list:
        barrier = threading.Barrier(2)

        def one(c):
            barrier.wait(60)
            return c.post("/v1/models", json=body)

        with ThreadPoolExecutor(max_workers=2) as two:
            return list(two.map(one, clients))

    try:
        with ThreadPoolExecutor(max_workers=6) as pool:
            return [f.result(timeout=120) for f in [pool.submit(pair, b) for b in bodies]]
    finally:
        for c in clients:
            c.close()


def test_two_replicas_take_the_same_urdf_at_once_without_an_error(store, tmp_path):
    servers = _replicas(store, tmp_path)
    try:
        bodies = [{"urdf": PLANAR_2R.replace('name="planar_2r"', f'name="race{k}"')} for k in range(12)]
        answers = _pairs(servers, bodies)
        flat = [r for two in answers for r in two]
        assert all(r.status_code in (200, 201) for r in flat), [(r.status_code, r.text[:200]) for r in flat]
        for two in answers:  # each model: one 201, one 200, one id
            assert sorted(r.status_code for r in two) == [200, 201]
            assert two[0].json()["id"] == two[1].json()["id"]
        again = _post_all(servers, [{"urdf": PLANAR_2R, "frame": "link2"}] * 12)  # one URDF, 12 at once
        assert sorted(r.status_code for r in again) == [200] * 11 + [201]
        listed = [s.client().get("/v1/models").json() for s in servers]
        assert listed[0]["total"] == listed[1]["total"] == 13
    finally:
        for s in servers:
            s.stop()


def test_the_model_cap_holds_across_replicas(store, tmp_path):
    servers = _replicas(store, tmp_path, env={"JACSERVE_MAX_MODELS": "3"})
    try:
        bodies = [{"urdf": chain_urdf(n)} for n in range(1, 9)]  # 8 distinct models, cap 3
        answers = _post_all(servers, bodies)
        statuses = sorted(r.status_code for r in answers)
        assert statuses == [201] * 3 + [409] * 5, [(r.status_code, r.text[:200]) for r in answers]
        assert all(r.json()["error"]["code"] == "store_full" for r in answers if r.status_code == 409)
        stored = {r.json()["id"] for r in answers if r.status_code == 201}
        listed = {m["id"] for m in servers[1].client().get("/v1/models").json()["models"]}
        assert listed == stored
    finally:
        for s in servers:
            s.stop()


# ---------------------------------------------------------------------- start-up errors
def _serve(*args: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "jacserve.service", "--port", "1", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60, env={**os.environ})


@pytest.mark.parametrize("how", ["garbage-header", "garbage-mid-file", "truncated"])
def test_a_damaged_store_stops_the_server_with_one_line(tmp_path, how):
    path = damaged_store(tmp_path, how)
    run = _serve("--store", str(path))
    assert run.returncode == 2, run.stderr[-2000:]
    assert run.stderr.count("\n") == 1 and "Traceback" not in run.stderr, run.stderr
    assert str(path) in run.stderr and "backup" in run.stderr


@pytest.mark.parametrize(
    "value,words",
    [
        ("{tmp}/missing/dir/x.sqlite", "does not exist"),
        ("mysql://h/db", "valid: a path, sqlite:///PATH, postgresql://"),
        ("postgresql://u:s3cret@127.0.0.1:1/db", "cannot connect to postgresql://u:***@127.0.0.1:1/db"),
    ],
)
def test_an_unusable_store_value_stops_the_server_with_one_line(tmp_path, value, words):
    run = _serve("--store", value.format(tmp=tmp_path))
    assert run.returncode == 2 and run.stderr.count("\n") == 1, run.stderr
    assert words in run.stderr and "s3cret" not in run.stderr and "Traceback" not in run.stderr
    assert not (tmp_path / "missing").exists()


def test_sqlite_url_and_bare_path_name_the_same_store(tmp_path):
    path = tmp_path / "same.sqlite"
    with ServerProcess(path, tmp_path / "a.log", "--workers", "1") as a, a.client() as c:
        mid = c.post("/v1/models", json={"urdf": PLANAR_2R}).json()["id"]
    stored = SQLiteStore(path, create_parent=False)
    row = stored.get(mid)
    stored.close()
    assert model_id(row.urdf, row.name, row.default_frame, row.default_rows) == mid
    with ServerProcess(f"sqlite:///{path}", tmp_path / "b.log", "--workers", "1") as b, b.client() as c:
        assert c.get(f"/v1/models/{mid}").status_code == 200


def test_a_row_damaged_while_serving_is_a_503_json_not_a_500(tmp_path):
    import sqlite3

    from test_service_support import assert_error, client

    with client(tmp_path) as c:
        mid = c.post("/v1/models", json={"urdf": PLANAR_2R}).json()["id"]
        with sqlite3.connect(tmp_path / "models.sqlite") as raw:  # damage the row behind the server
            raw.execute("UPDATE model_content SET urdf = urdf || ' ' WHERE id = ?", (mid,))
        assert c.get("/v1/models").json()["total"] == 1  # the index still lists it
        err = assert_error(c.get(f"/v1/models/{mid}"), 503, "store_corrupt")
        assert str(tmp_path) not in err["message"]  # the log says where and which model (issue 24)
        assert_error(c.post(f"/v1/models/{mid}/jacobian", json={"q": [0.1, 0.2]}), 503, "store_corrupt")
