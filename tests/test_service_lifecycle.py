"""The model lifecycle on real servers: ``DELETE /v1/models/{id}``, cursor paging, keys and replicas.

``DELETE`` answers 204 to the owning key (to anyone without ``--api-keys``), and from then on the
model is 404 to ``GET``, its URDF, every JSON analysis and the ``.npy`` batch, on this server and
on a replica sharing the store (SQLite file or PostgreSQL database), even on a replica whose
worker had built the model (the server reads the store before it asks a worker). Another key
gets the 404 of any model it does not hold, and keeps its own copy of the same URDF. ``GET
/v1/models`` walks by ``cursor`` to the end (``next_cursor`` null there), keeping its fields. A
key removed from the keys file loses access to its models, which stay in the store and come back
with the key.
"""

from __future__ import annotations

import io

import numpy as np
import pytest

from jacserve.service import create_app
from test_service_support import ServerProcess, assert_error

KEY_A = "a" * 20 + "-alice-key"
KEY_B = "b" * 20 + "-bob-key"
NPY = {"content-type": "application/x-npy"}


def _urdf(k: int) -> str:
    """A one-joint arm; distinct ``k`` give distinct models (the tip's offset differs)."""
    return f"""<robot name="arm{k}"><link name="base"/><link name="tip"/>
<joint name="j" type="revolute"><parent link="base"/><child link="tip"/><origin xyz="0 0 0.{k + 1}"/>
<axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint></robot>"""


def _npy() -> bytes:
    buf = io.BytesIO()
    np.save(buf, np.array([[0.2], [0.4]]))
    return buf.getvalue()


def _as(key: str) -> dict:
    return {"Authorization": f"Bearer {key}"}


def _assert_gone(c, id: str, headers: dict | None = None) -> None:
    """``id`` is 404 to every read and analysis, and absent from the listing."""
    headers = headers or {}
    base = f"/v1/models/{id}"
    for r in (
        c.get(base, headers=headers),
        c.get(f"{base}/urdf", headers=headers),
        c.post(f"{base}/jacobian", json={"q": [0.1]}, headers=headers),
        c.post(f"{base}/singularity", json={"q": [0.1]}, headers=headers),
        c.post(f"{base}/jacobians", content=_npy(), headers={**NPY, **headers}),
        c.delete(base, headers=headers),
    ):
        assert_error(r, 404, "model_not_found")
    assert id not in [m["id"] for m in c.get("/v1/models?limit=1000", headers=headers).json()["models"]]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    root = tmp_path_factory.mktemp("lifecycle")
    with ServerProcess(root / "m.sqlite", root / "log", "--workers", "1") as s:
        yield s


def test_delete_is_204_and_then_every_route_of_the_model_is_404(server):
    with server.client() as c:
        r = c.post("/v1/models", json={"urdf": _urdf(0)})
        id = r.json()["id"]
        assert c.post(f"/v1/models/{id}/jacobian", json={"q": [0.1]}).status_code == 200  # built, cached
        d = c.delete(f"/v1/models/{id}")
        assert d.status_code == 204 and d.content == b""
        _assert_gone(c, id)
        again = c.post("/v1/models", json={"urdf": _urdf(0)})
        assert again.status_code == 201 and again.json()["id"] == id  # new again
        assert c.post(f"/v1/models/{id}/jacobian", json={"q": [0.1]}).status_code == 200


def test_the_listing_walks_by_cursor_to_the_end(server):
    with server.client() as c:
        ids = {c.post("/v1/models", json={"urdf": _urdf(k)}).json()["id"] for k in range(1, 6)}
        first = c.get("/v1/models", params={"limit": 2}).json()
        assert set(first) == {"models", "total", "limit", "offset", "next_cursor"}
        seen, page = [], first
        while True:
            seen += [m["id"] for m in page["models"]]
            if page["next_cursor"] is None:
                break
            page = c.get("/v1/models", params={"limit": 2, "cursor": page["next_cursor"]}).json()
            assert page["total"] == first["total"] and page["offset"] == 0
        assert len(seen) == len(set(seen)) == first["total"] and ids <= set(seen)
        bad = c.get("/v1/models", params={"cursor": "bm90LWEtY3Vyc29y"})
        assert assert_error(bad, 422, "invalid_input").get("field") == "cursor"
        both = c.get("/v1/models", params={"cursor": first["next_cursor"], "offset": 1})
        assert assert_error(both, 422, "invalid_input").get("field") == "offset"


def test_the_openapi_documents_delete_and_the_cursor():
    spec = create_app().openapi()
    delete = spec["paths"]["/v1/models/{model_id}"]["delete"]
    assert {"204", "404"} <= set(delete["responses"])
    listing = spec["paths"]["/v1/models"]["get"]
    assert "cursor" in [p["name"] for p in listing["parameters"]]
    assert "next_cursor" in spec["components"]["schemas"]["ModelList"]["properties"]


@pytest.mark.parametrize("backend", ["sqlite", "postgresql"])
def test_a_delete_on_one_replica_is_seen_by_the_other_and_its_warm_worker(backend, tmp_path, request):
    store = (
        tmp_path / "shared.sqlite" if backend == "sqlite" else request.getfixturevalue("postgres").database()
    )
    with ServerProcess(store, tmp_path / "a.log", "--workers", "1") as a:
        with ServerProcess(store, tmp_path / "b.log", "--workers", "1") as b:
            with a.client() as ca, b.client() as cb:
                id = ca.post("/v1/models", json={"urdf": _urdf(9)}).json()["id"]
                for _ in range(2):  # b's worker builds the model and keeps it
                    assert cb.post(f"/v1/models/{id}/jacobian", json={"q": [0.3]}).status_code == 200
                assert cb.post(f"/v1/models/{id}/jacobians", content=_npy(), headers=NPY).status_code == 200
                assert ca.delete(f"/v1/models/{id}").status_code == 204
                _assert_gone(cb, id)
                _assert_gone(ca, id)


def test_keys_own_their_deletes_and_a_removed_keys_models_wait_for_it(tmp_path):
    keys = tmp_path / "keys.txt"
    keys.write_text(f"{KEY_A}\n{KEY_B}\n")
    store = tmp_path / "m.sqlite"
    with ServerProcess(store, tmp_path / "1.log", "--workers", "1", "--api-keys", str(keys)) as s:
        with s.client() as c:
            shared = c.post("/v1/models", json={"urdf": _urdf(0)}, headers=_as(KEY_A)).json()["id"]
            assert c.post("/v1/models", json={"urdf": _urdf(0)}, headers=_as(KEY_B)).status_code == 201
            own = c.post("/v1/models", json={"urdf": _urdf(1)}, headers=_as(KEY_A)).json()["id"]
            assert_error(c.delete(f"/v1/models/{own}"), 401)
            assert_error(c.delete(f"/v1/models/{own}", headers=_as(KEY_B)), 404, "model_not_found")
            assert c.get(f"/v1/models/{own}", headers=_as(KEY_A)).status_code == 200
            assert c.delete(f"/v1/models/{shared}", headers=_as(KEY_A)).status_code == 204
            _assert_gone(c, shared, _as(KEY_A))
            assert (
                c.post(f"/v1/models/{shared}/jacobian", json={"q": [0.1]}, headers=_as(KEY_B)).status_code
                == 200
            )
    keys.write_text(f"{KEY_B}\n")  # A is removed: its model stays in the store, unreachable
    with ServerProcess(store, tmp_path / "2.log", "--workers", "1", "--api-keys", str(keys)) as s:
        with s.client() as c:
            assert_error(c.get(f"/v1/models/{own}", headers=_as(KEY_A)), 401)
            assert_error(c.get(f"/v1/models/{own}", headers=_as(KEY_B)), 404)
    keys.write_text(f"{KEY_A}\n{KEY_B}\n")  # A is back, and so is its model
    with ServerProcess(store, tmp_path / "3.log", "--workers", "1", "--api-keys", str(keys)) as s:
        with s.client() as c:
            assert c.get(f"/v1/models/{own}", headers=_as(KEY_A)).status_code == 200
            assert [m["id"] for m in c.get("/v1/models", headers=_as(KEY_A)).json()["models"]] == [own]
